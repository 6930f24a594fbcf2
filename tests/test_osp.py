"""OSP libcosim: a scenario exported with `cosim export osp` runs in libcosim's own fixed-step
algorithm and agrees with `cosim run` to the accuracy of libcosim's coupling.

libcosim runs in a subprocess (`python -m cosim.osp`): it loads its own extraction of the same
pythonfmu binaries, which should not share a process with the fmpy-loaded ones of this test
session, and a crash there must show as a failed exit code, not take pytest down.

Case: default-like (CRH3 at 350 km/h on slab track, German low-interference irregularity and
the 0.3 mm welded joint), 0.03 s across the weld. libcosim's exchange is explicit with one
step more delay than the project's `lagged` scheme; at dt = 5e-5 s it rings on this stiff
track (observed peak 174 kN against 108 kN), so the case runs at dt = 2.5e-5 s and 1.25e-5 s.
Over the whole default scenario 2.5e-5 s rings too (from 0.8 s on), so the export accepts
1.25e-5 s at most (`STABLE_DT`); the 0.03 s case is exported at 2.5e-5 s by lifting that bound,
to measure the coupling error's order.
"""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from contextlib import ExitStack

import libcosimpy  # noqa: F401  the interop issue requires it: a missing install fails loudly
import numpy as np
import pytest

from cosim import osp
from cosim.cli import main
from cosim.coupling import CouplingScheme, Interaction
from cosim.errors import CosimError
from cosim.execution import initialize, run_loop
from cosim.master import instantiate, prepare, run_scenario
from cosim.observer import Recorder
from cosim.osp import OSP_NAMESPACE, export_osp, read_irregularity_csv

CASE = """
[simulation]
end_time = 0.03
dt = {dt}
[train]
x_start = 97.0
[[irregularity.random]]
spectrum = "german-low"
wavelength = [1.0, 80.0]
seed = 1
[[irregularity.welded_joint]]
position = 100.0
depth = 3.0e-4
length = 1.0
[output]
plots = false
hdf5 = false
"""
DTS = (2.5e-5, 1.25e-5)


class LibcosimDataFlow(CouplingScheme):
    """libcosim's fixed-step data flow written as a master scheme, to check it (test only).

    Every FMU steps t_n -> t_n+1 with what it received after the previous step: the track its
    loads at the wheel positions of t_n, vehicle and track the contact force the contact FMU
    computed from the kinematics of t_n-1 (of t_0 on the first step).
    """

    name = "libcosim-data-flow"

    def prepare(self, io, now, dt):
        self.F_prev = now.F.copy()

    def advance(self, io, n, t, dt, now):
        F, self.F_prev = self.F_prev, now.F.copy()
        x_n = now.x.copy()
        x, z_w, v_w = io.step_vehicles(t, dt, F)
        z_r, v_r = io.step_track(t, dt, x_n, F)
        self.iterations.append(1)
        return io.exchange(x, z_w, v_w, z_r, v_r)


def wheel_forces(recorder, car: int = 1) -> np.ndarray:
    return np.column_stack([recorder.channel(f"car{car}.wheel[{i}].F") for i in range(1, 5)])


def run_data_flow(plan, export_dir):
    """The master run with LibcosimDataFlow and the irregularity table the contact FMUs read;
    returns (recorder, static wheel loads)."""
    x_tab, eta_tab = read_irregularity_csv(export_dir / "irregularity.csv")
    with ExitStack() as stack:
        system = instantiate(plan, stack)
        stack.callback(system.free)
        io = Interaction(system, plan.contact, lambda x, s: np.interp(x, x_tab, eta_tab),
                         np.zeros(plan.n_wheels))
        sc = plan.scenario
        now = initialize(io, True, sc["train"]["speed"], sc["simulation"]["dt"])  # as cosim run
        static = np.concatenate([car.static_loads() for car in system.cars])
        rec = Recorder(system, plan.n_steps + 1)
        run_loop(io, LibcosimDataFlow(), now, plan.scenario["simulation"]["dt"], plan.n_steps, [rec])
    return rec, static


def run_libcosim(export_dir, tmp_path) -> dict[str, np.ndarray]:
    out = tmp_path / "libcosim.csv"
    proc = subprocess.run([sys.executable, "-m", "cosim.osp", str(export_dir), "-o", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"libcosim run failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
    data = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    return {name: data[name] for name in data.dtype.names}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Per dt: the export, libcosim's samples and the master's runs of the same case."""
    results = {}
    for dt in DTS:
        tmp = tmp_path_factory.mktemp(f"osp-{dt:g}")
        scenario = tmp / "case.toml"
        scenario.write_text(CASE.format(dt=dt))
        plan = prepare(scenario)
        with pytest.MonkeyPatch.context() as m:  # 2.5e-5 s: stable over these 0.03 s only
            m.setattr(osp, "STABLE_DT", max(dt, osp.STABLE_DT))
            structure = export_osp(plan, tmp / "export")
        lib = run_libcosim(structure.parent, tmp)
        # the contact FMU's output observed at t_n+1 is the force of the kinematics at t_n
        lib_F = np.column_stack([lib[f"contact1.wheel[{i}].F"] for i in range(1, 5)])
        master = {}
        for scheme in ("lagged", "iterative"):
            o = run_scenario(prepare(scenario, {"simulation": {"scheme": scheme}}),
                             tmp / scheme, write=False)
            master[scheme] = wheel_forces(o.recorder)
        rec, static = run_data_flow(plan, structure.parent)
        master["libcosim-data-flow"] = wheel_forces(rec)
        n = plan.n_steps
        results[dt] = {"plan": plan, "structure": structure, "lib": lib, "lib_F": lib_F,
                       "n": n, "static": static,
                       **{k: v[:n] for k, v in master.items()}}  # forces at t_0 .. t_n-1
    return results


@pytest.mark.slow
def test_export_writes_the_system_structure(runs):
    r = runs[DTS[0]]
    root = ET.parse(r["structure"]).getroot()
    ns = {"osp": OSP_NAMESPACE}
    sims = {s.get("name"): s for s in root.iterfind("osp:Simulators/osp:Simulator", ns)}
    assert set(sims) == {"car1", "contact1", "track"}
    for s in sims.values():
        assert (r["structure"].parent / s.get("source")).is_file()
    assert float(root.find("osp:BaseStepSize", ns).text) == DTS[0]
    # every input is fed by exactly one connection: 4 wheels x (x, z, rail z into the contact;
    # F into car and track; x into the track)
    targets = [tuple(v.get(k) for k in ("simulator", "name"))
               for c in root.iterfind("osp:Connections/osp:VariableConnection", ns)
               for v in c.findall("osp:Variable", ns)[1:]]
    assert len(targets) == len(set(targets)) == 24
    values = {(s, iv.get("variable")): float(iv[0].get("value"))
              for s, el in sims.items() for iv in el.iterfind("osp:InitialValues/osp:InitialValue", ns)
              if iv[0].tag.endswith("Real")}
    # the static start is carried by start values: the contact FMU's start force is the static load
    assert [values[("contact1", f"wheel[{i}].F_init")] for i in range(1, 5)] == list(r["static"])


def test_libcosim_starts_in_static_equilibrium(runs):
    r = runs[DTS[0]]
    # the contact force of t_0 in libcosim is the static wheel load: the track's static solve
    # and the support heights agree with the master's (1e-9: round-off of the static solves)
    np.testing.assert_allclose(r["lib_F"][0], r["static"], rtol=1e-9)


@pytest.mark.parametrize("dt", DTS)
def test_libcosim_is_the_jacobi_exchange_found(runs, dt):
    """libcosim reproduces the data flow written down in LibcosimDataFlow to round-off: vehicle
    and track step with the force of t_n-1, the track with the loads at the positions of t_n."""
    r = runs[dt]
    err = np.max(np.abs(r["lib_F"] - r["libcosim-data-flow"]))
    # 1e-3 N: same FMUs, same arithmetic; only t from integer nanoseconds vs n*dt differs in the
    # last bits (observed 1e-7 N on ~1e5 N)
    assert err < 1e-3, err


def test_libcosim_agrees_with_cosim_run_to_its_coupling_error(runs):
    """The figure: libcosim's run against `cosim run` (iterative: converged coupling) and
    against `cosim run` with the lagged scheme, on the same case and dt."""
    errors = {}
    for dt in DTS:
        r = runs[dt]
        peak = r["iterative"].max()
        errors[dt] = {"iterative": np.max(np.abs(r["lib_F"] - r["iterative"])) / peak,
                      "lagged": np.max(np.abs(r["lib_F"] - r["lagged"])) / peak,
                      "lagged_coupling": np.max(np.abs(r["lagged"] - r["iterative"])) / peak}
    fine, coarse = errors[DTS[1]], errors[DTS[0]]
    # explicit exchange with two steps of force delay: first order; observed 3.8 % of the peak
    # force at 2.5e-5 s and 1.8 % at 1.25e-5 s (the irregularity table adds < 1 N)
    assert coarse["iterative"] < 0.05, errors
    assert fine["iterative"] < 0.025, errors
    assert 1.7 < coarse["iterative"] / fine["iterative"] < 2.6, errors  # observed 2.15
    # one more step of delay than `lagged`: about twice its coupling error (observed 2.2x)
    for e in errors.values():
        assert 1.5 < e["iterative"] / e["lagged_coupling"] < 3.0, errors
    # hence libcosim and `cosim run` with the lagged scheme differ by about one lagged error
    assert fine["lagged"] < 2 * fine["lagged_coupling"], errors


@pytest.mark.slow
def test_a_train_of_two_cars_uses_one_contact_fmu_and_four_track_slots_per_car(tmp_path):
    scenario = tmp_path / "two.toml"
    scenario.write_text(CASE.format(dt=1.25e-5).replace("x_start = 97.0", "cars = 2\nx_start = 110.0")
                        .replace("end_time = 0.03", "end_time = 0.005"))
    plan = prepare(scenario)
    structure = export_osp(plan, tmp_path / "export")
    lib = run_libcosim(structure.parent, tmp_path)
    rec, static = run_data_flow(plan, structure.parent)
    for car in (1, 2):
        lib_F = np.column_stack([lib[f"contact{car}.wheel[{i}].F"] for i in range(1, 5)])
        # each car's forces match the data flow at its own wheels (observed 7e-9 N): the
        # second car's wheels sit in track slots 5-8
        assert np.max(np.abs(lib_F - wheel_forces(rec, car)[:plan.n_steps])) < 1e-3
        np.testing.assert_allclose(lib_F[0], static[4 * (car - 1):4 * car], rtol=1e-9)
    assert np.all(lib["track.contact[5].z"] > 0)  # loaded: the rail under car 2 deflects


def _export_problem(tmp_path, extra: str, **over) -> str:
    scenario = tmp_path / "bad.toml"
    scenario.write_text(CASE.format(dt=1.25e-5) + extra)
    with pytest.raises(CosimError) as info:
        export_osp(prepare(scenario, over or None), tmp_path / "export")
    assert not (tmp_path / "export" / "OspSystemStructure.xml").exists()
    return str(info.value)


def test_export_refuses_wheel_defects(tmp_path):
    msg = _export_problem(tmp_path, "[[irregularity.wheel_flat]]\nwheel = 2\nlength = 0.05\n")
    assert "wheel defects (WheelFlat on wheel(s) 2)" in msg and "rail irregularity only" in msg


def test_export_refuses_every_unsupported_feature_at_once(tmp_path):
    msg = _export_problem(tmp_path, '[contact]\nlaw = "linear-hertz"\n',
                          simulation={"start": "run-in"})
    assert "contact.law" in msg and "simulation.start = 'run-in'" in msg


def test_export_refuses_a_step_that_is_no_whole_nanosecond(tmp_path):
    msg = _export_problem(tmp_path, "", simulation={"dt": 1e-4 / 3})
    assert "whole number of nanoseconds" in msg


def test_cli_export(tmp_path, capsys):
    scenario = tmp_path / "case.toml"
    scenario.write_text(CASE.format(dt=1.25e-5))
    assert main(["export", "osp", str(scenario), "-o", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "OspSystemStructure.xml").is_file()
    assert "python -m cosim.osp" in capsys.readouterr().out
    scenario.write_text(CASE.format(dt=1.25e-5) + "[[irregularity.wheel_flat]]\nwheel = 1\nlength = 0.05\n")
    assert main(["export", "osp", str(scenario), "-o", str(tmp_path / "bad")]) == 2
    assert "wheel defects" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_export_of_an_unstable_step_writes_the_stable_one_and_libcosim_stays_physical(
        tmp_path, capsys):
    """The README's route with the project's usual dt = 1e-4 s (which rings in libcosim to
    42 678 kN over the default scenario, and 2.5e-5 s to 626 kN): the export writes dt/8 =
    1.25e-5 s and says so, and libcosim's peak force is that of `cosim run` (exact scheme,
    1e-4 s) within 3 %: libcosim's first-order coupling error at 1.25e-5 s (1.8 % at worst in
    the case above)."""
    scenario = tmp_path / "case.toml"
    scenario.write_text(CASE.format(dt=1e-4))
    assert main(["export", "osp", str(scenario), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "libcosim step 1.25e-05 s: simulation.dt = 0.0001 s rings" in err
    manifest = __import__("json").loads((tmp_path / "out" / "export.json").read_text())
    assert manifest["dt_ns"] == 12_500 and manifest["n_steps"] == 2400
    lib = run_libcosim(tmp_path / "out", tmp_path)
    lib_peak = max(lib[f"contact1.wheel[{i}].F"].max() for i in range(1, 5))
    ref = wheel_forces(run_scenario(prepare(scenario), tmp_path / "run", write=False).recorder)
    assert abs(lib_peak / ref.max() - 1) < 0.03, (lib_peak, ref.max())
    assert min(lib[f"contact1.wheel[{i}].F"].min() for i in range(1, 5)) > 0  # no ringing


def test_export_refuses_a_step_above_the_stable_one_naming_it(tmp_path, capsys):
    from cosim.osp import STABLE_DT, stable_step

    assert stable_step(1e-4) == 1.25e-5 and stable_step(3e-5) == 1e-5 and stable_step(1e-5) == 1e-5
    assert STABLE_DT == 1.25e-5
    msg = _export_problem(tmp_path, "", simulation={"dt": 2.5e-5})
    assert "simulation.dt = 2.5e-05 s: libcosim's explicit exchange rings above 1.25e-05 s" in msg
    assert "use simulation.dt = 1.25e-05" in msg
    scenario = tmp_path / "case.toml"
    scenario.write_text(CASE.format(dt=1e-4))
    assert main(["export", "osp", str(scenario), "-o", str(tmp_path / "o"), "--dt", "5e-5"]) == 2
    assert "--dt 5e-05: libcosim's explicit exchange rings above 1.25e-05 s" in capsys.readouterr().err


def test_export_into_a_file_is_a_clean_error(tmp_path, capsys):
    """`cosim export osp -o afile` raised FileExistsError (a traceback)."""
    target = tmp_path / "afile"
    target.write_text("mine\n")
    scenario = tmp_path / "case.toml"
    scenario.write_text(CASE.format(dt=1.25e-5))
    assert main(["export", "osp", str(scenario), "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert f"export folder {target}: not writable (File exists: a file is in the way)" in err
    assert "Traceback" not in err and target.read_text() == "mine\n"


@pytest.mark.parametrize("error", [OSError(30, "Read-only file system"),  # EROFS
                                   PermissionError(13, "Permission denied")])
def test_export_into_a_folder_that_cannot_be_written_is_a_clean_error(tmp_path, monkeypatch,
                                                                      capsys, error):
    """Tests run as root: the read-only folder is simulated by mkdir raising its OSError."""
    import pathlib

    from cosim.build import build_fmu

    build_fmu("contact", n_wheels=4)  # cached before the file system turns read-only
    prepare(None)  # (and the FMUs of the default scenario)
    scenario = tmp_path / "case.toml"
    scenario.write_text(CASE.format(dt=1.25e-5))

    def refuse(self, *args, **kwargs):
        raise error

    monkeypatch.setattr(pathlib.Path, "mkdir", refuse)
    assert main(["export", "osp", str(scenario), "-o", str(tmp_path / "ro")]) == 2
    err = capsys.readouterr().err
    assert f"export folder {tmp_path / 'ro'}: not writable ({error.strerror})" in err
    assert "Traceback" not in err


def test_libcosim_runner_on_a_missing_or_garbage_export_is_a_clean_error(tmp_path, capsys):
    from cosim import osp

    def problem(path) -> str:
        assert osp.main([str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("cosim.osp: error: ") and "Traceback" not in err
        return err

    assert "no such folder" in problem(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    assert "not an OSP export, export.json and OspSystemStructure.xml missing" in problem(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "export.json").write_text("{")
    (bad / "OspSystemStructure.xml").write_text("<x")
    assert "export.json: unreadable" in problem(bad)
    (bad / "export.json").write_text('{"n_steps": "many"}')
    assert "not the manifest of an OSP export" in problem(bad)
    (bad / "export.json").write_text('{"n_steps": 3, "dt_ns": 25000, "track": "track", "cars": '
                                     '[{"vehicle": "car1", "contact": "contact1", "track_slots": [1]}]}')
    assert "libcosim refused" in problem(bad)  # the XML is no system structure
