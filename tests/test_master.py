"""The co-simulation master end to end: static start, schemes against the monolithic reference,
time-step convergence, divergence handling, results and the CLI.

Scenarios are kept short (a few thousand steps) so the module runs in well under a minute;
they cross a welded-joint dip so that the contact force really varies.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.cli import main
from cosim.master import prepare, run_scenario
from cosim.reference import Monolithic

WELD = """
[simulation]
end_time = 0.03
[train]
x_start = 97.0
[[irregularity.welded_joint]]
position = 100.0
depth = 3.0e-4
length = 1.0
"""
SMOOTH = """
[simulation]
distance = 6.0
"""


@pytest.fixture
def scenario(tmp_path):
    def write(text: str, name: str = "s.toml"):
        p = tmp_path / name
        p.write_text(text)
        return p
    return write


def forces(outcome) -> np.ndarray:
    """(steps, wheels) contact forces after t = 0, from the recorder."""
    r = outcome.recorder
    return np.column_stack([r.channel(f"car1.wheel[{i}].F") for i in range(1, 5)])[1:]


def reference_forces(plan) -> np.ndarray:
    m = Monolithic.from_plan(plan)
    m.initialize()
    out = []
    m.run(plan.n_steps, record=lambda s: out.append(s.F.copy()))
    return np.array(out)


def run(path, tmp_path, **sections):
    plan = prepare(path, sections)
    return plan, run_scenario(plan, tmp_path / "out", write=False)


def test_static_start_is_equilibrium(scenario, tmp_path):
    """At rest on a smooth track the static start must not move: no drop transient at all."""
    plan, o = run(scenario(SMOOTH), tmp_path, train={"speed": 0.0},
                  simulation={"end_time": 0.1, "distance": None})
    F = forces(o)
    P = np.array([o.summary["wheels"][f"car1.wheel[{i}]"]["static_load_N"] for i in range(1, 5)])
    # 1e-8: only round-off of the static solves (observed ~1e-10); a drop transient would be ~1e-2
    assert np.max(np.abs(F / P - 1)) < 1e-8
    # the static loads read from the FMU sum to the half car's weight, recomputed here from the
    # published whole-car masses in the model description (1e-12: exact arithmetic)
    from cosim.fmufile import open_fmu

    start = {v.name: v.start for v in open_fmu(plan.vehicle_fmu).model_description.modelVariables}
    m = float(start["carbody.mass"]) + 2 * float(start["bogie.mass"]) + 4 * float(start["wheelset.mass"])
    assert P.sum() == pytest.approx(m * float(start["gravity"]) / 2, rel=1e-12)


@pytest.mark.slow
def test_smooth_track_force_varies_only_at_support_passing(scenario, tmp_path):
    """On a smooth, discretely supported track the wheel sees the fastener spacing: the force
    varies periodically at V/spacing and nowhere else; the variation grows with speed."""
    plan, o = run(scenario(SMOOTH), tmp_path, train={"speed": 30.0},
                  simulation={"distance": 6.0})
    F = forces(o)[:, 0]
    P = o.summary["wheels"]["car1.wheel[1]"]["static_load_N"]
    dt, spacing = plan.scenario["simulation"]["dt"], 0.65
    spectrum = np.abs(np.fft.rfft(F - F.mean()))
    freqs = np.fft.rfftfreq(len(F), dt)
    # the dominant line is the support-passing frequency 30/0.65 = 46.2 Hz (one FFT bin = 5 Hz)
    assert abs(freqs[np.argmax(spectrum)] - 30.0 / spacing) <= freqs[1]
    # a few per cent at 108 km/h on this slab track (observed 2.1 %): parametric excitation
    # (the moving static start leaves no start transient to speak of, docs/design-notes.md)
    assert np.max(np.abs(F / P - 1)) < 0.03
    _, slow = run(scenario(SMOOTH), tmp_path, train={"speed": 10.0},
                  simulation={"distance": 2.0})
    # quasi-static regime: the variation falls with speed (observed 0.4 % at 10 m/s)
    assert np.max(np.abs(forces(slow)[:, 0] / P - 1)) < 0.006


def test_iterative_matches_monolithic(scenario, tmp_path):
    path = scenario(WELD)
    plan, o = run(path, tmp_path)
    R = reference_forces(plan)
    F = forces(o)
    # issue requirement: 0.1 % of the peak wheel force; the iteration tolerance (1e-5 x static
    # load = 0.76 N) bounds what remains (observed ~0.05 N)
    assert np.max(np.abs(F - R)) < 1e-3 * R.max()
    assert np.max(np.abs(F - R)) < 1.0
    assert o.summary["scheme"]["iterations_mean"] < 4


def observed_rate(errors: list[float]) -> float:
    return float(np.mean(np.log2(np.array(errors[:-1]) / np.array(errors[1:]))))


@pytest.mark.slow
def test_explicit_schemes_converge_at_their_order(scenario, tmp_path):
    """Coupling error against the monolithic reference at the same dt: lagged O(dt), Gauss-Seidel
    (linear-track predictor) O(dt^2). Steps within their stability limit (~3e-5 s here: both are
    explicit in the stiff contact, see docs/coupling.md)."""
    path = scenario(WELD)
    errors = {"lagged": [], "gauss-seidel": []}
    for dt in (2.5e-5, 1.25e-5, 6.25e-6):
        plan = prepare(path, {"simulation": {"dt": dt}})
        R = reference_forces(plan)
        for scheme in errors:
            _, o = run(path, tmp_path, simulation={"dt": dt, "scheme": scheme})
            errors[scheme].append(np.max(np.abs(forces(o) - R)))
    # orders 1 and 2 (observed values in docs/coupling.md); margins for the pre-asymptotic range
    assert observed_rate(errors["lagged"]) == pytest.approx(1.0, abs=0.25), errors
    assert observed_rate(errors["gauss-seidel"]) == pytest.approx(2.0, abs=0.3), errors
    assert errors["gauss-seidel"][-1] < errors["lagged"][-1]


def test_dt_halving_changes_peak_force_little(scenario, tmp_path):
    """Iterative scheme on a rough track with the weld: dt = 1e-4 is converged to < 1 %."""
    text = WELD + """
[[irregularity.random]]
spectrum = "german-low"
wavelength = [1.0, 80.0]
seed = 1
"""
    path = scenario(text)
    peaks = []
    for dt in (1e-4, 5e-5):
        _, o = run(path, tmp_path, simulation={"dt": dt})
        peaks.append(o.summary["max_force_N"])
    # issue requirement 1 %; observed ~0.1 %
    assert abs(peaks[0] - peaks[1]) / peaks[1] < 0.01, peaks


@pytest.mark.slow
def test_divergence_stops_with_names_and_keeps_results(scenario, tmp_path, capsys):
    """Lagged coupling at a large step on a rough track rings up; a tight force limit makes that a
    divergence: stopped, named, results written, non-zero exit."""
    path = scenario(WELD + """
[[irregularity.random]]
spectrum = "german-high"
seed = 3
""")
    out = tmp_path / "diverged"
    code = main(["run", str(path), "-o", str(out), "-q"])
    assert code == 0  # the iterative default survives the same case
    text = path.read_text().replace("end_time = 0.03", "end_time = 0.03\nscheme = \"lagged\"\n"
                                    "max_force = 90000.0")
    path.write_text(text)
    code = main(["run", str(path), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 3
    assert "diverged at t = " in err and "car1, wheel" in err and "wheel-rail force" in err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and "diverged" in summary["error"]
    rows = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert 1 < len(rows) < 301  # stopped before the end, the steps up to the failure kept
    assert np.nanmax(rows[:, 1:5]) > 90000.0  # the offending value itself is recorded


@pytest.mark.slow
def test_results_files(scenario, tmp_path):
    import h5py

    path = scenario(WELD + '\n[track]\nmonitors = [100.0]\n')
    out = tmp_path / "res"
    assert main(["run", str(path), "-o", str(out), "-q"]) == 0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    # every column is "name [unit]" (issue 11 item 7)
    for name in ("time [s]", "car1.wheel[1].F [N]", "car1.wheel[1].z [m]", "car1.rail[1].z [m]",
                 "car1.irregularity[1] [m]", "car1.carbody.a [m/s2]", "monitor[1].rail.a [m/s2]",
                 "coupling.track_steps [1]"):
        assert name in header
    header = [h.rsplit(" [", 1)[0] for h in header]
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 301  # t = 0 and 300 steps of 1e-4 s
    with h5py.File(out / "timeseries.h5") as f:
        assert f["channels"]["car1.wheel[1].F"].attrs["unit"] == "N"
        assert f["channels"]["monitor[1].rail.a"].attrs["unit"] == "m/s2"
        np.testing.assert_allclose(f["channels"]["car1.wheel[1].F"][:],
                                   data[:, header.index("car1.wheel[1].F")], rtol=1e-8)
    s = json.loads((out / "summary.json").read_text())
    F1 = data[:, header.index("car1.wheel[1].F")]
    w1 = s["wheels"]["car1.wheel[1]"]
    assert w1["max_force_N"] == pytest.approx(F1.max(), rel=1e-8)
    # wheel-load reduction rate recomputed independently from the time series
    assert w1["max_load_reduction_rate"] == pytest.approx(
        (w1["static_load_N"] - F1.min()) / w1["static_load_N"], rel=1e-6)
    for key in ("scheme", "dt_s", "steps", "wall_time_s", "versions", "max_carbody_acceleration_m_s2",
                "max_rail_displacement_m"):
        assert key in s
    a = data[:, header.index("car1.carbody.a")]
    assert s["rms_carbody_acceleration_m_s2"] == pytest.approx(np.sqrt(np.mean(a ** 2)), rel=1e-6)
    for png in ("wheel_forces", "displacements", "carbody", "irregularity"):
        assert (out / "plots" / f"{png}.png").stat().st_size > 10_000


def test_validate_lists_problems_without_traceback(scenario, capsys):
    path = scenario("""
[simulation]
dt = -1.0
scheme = "jacobi"
[train]
speed = 97.0
x_start = 5.0
colour = "red"
""")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    for fragment in ("simulation.dt = -1.0: must be > 0", "simulation.scheme = 'jacobi'",
                     "train.colour: unknown key", "train.x_start = 5"):
        assert fragment in err
    assert "Traceback" not in err
    assert main(["validate", str(scenario(WELD, "ok.toml"))]) == 0


def test_train_leaving_the_track_is_refused(scenario):
    from cosim.errors import ScenarioError

    with pytest.raises(ScenarioError) as e:
        prepare(scenario(WELD), {"simulation": {"end_time": 2.0}})
    assert any("leaves the modelled track" in p for p in e.value.problems)


def test_dt_above_the_vehicle_stability_limit_is_refused(scenario):
    """The vehicle FMU reports its explicit limit (including the contact stiffness) before a run."""
    from cosim.errors import ScenarioError

    with pytest.raises(ScenarioError) as e:
        prepare(scenario(WELD), {"simulation": {"dt": 5e-4},
                                 "train": {"parameters": {"contact_stiffness": 1e11}}})
    msg = [p for p in e.value.problems if "stability limit" in p]
    # 2/omega with a 1e11 N/m spring on a ~1 t half wheelset: ~2e-4 s, named in the message
    assert msg and "simulation.dt = 0.0005" in msg[0] and "largest stable step" in msg[0]


def test_explicit_scheme_with_a_large_step_is_warned(scenario, capsys):
    assert main(["validate", str(scenario(WELD.replace("end_time = 0.03",
                                                       "end_time = 0.03\nscheme = \"lagged\"")))]) == 0
    err = capsys.readouterr().err
    assert "warning: simulation.scheme = 'lagged' with dt = 0.0001 s" in err


def test_parameter_set_geometry_reaches_the_plan(scenario):
    """The contact constant, wheel defects and start position use the chosen car's values, not
    the FMU's start values (those are CRH3's)."""
    from cosim.contact import hertz_G

    plan = prepare(scenario(WELD), {"train": {"vehicle": "CRH2"}})
    assert plan.wheel_radius == 0.43  # CRH2 (fmus/vehicle/tti_vehicle_params.py)
    assert plan.contact.G == pytest.approx(hertz_G(0.43), rel=1e-12)
    assert plan.vehicle["bogie_half_spacing"] == 8.75
    crh3 = prepare(scenario(WELD, "crh3.toml"))
    assert crh3.wheel_radius == 0.46 and crh3.contact.G == pytest.approx(hertz_G(0.46), rel=1e-12)


def test_validate_checks_fmu_parameters_by_name_and_value(scenario):
    from cosim.errors import ScenarioError

    path = scenario(WELD + """
[train.parameters]
"carbody.mas" = 1.0
"bogie.mass" = -5.0
[track.parameters]
"fastener.stifness" = 1.0
"rail.E" = -1.0
""")
    with pytest.raises(ScenarioError) as e:
        prepare(path)
    text = "\n".join(e.value.problems)
    for fragment in ("train.parameters.carbody.mas: the FMU has no variable",
                     "bogie.mass = -5.0: must be > 0",  # still checked despite the unknown name
                     "track.parameters.fastener.stifness: the FMU has no variable",
                     "rail.E = -1.0: must be a finite number > 0"):
        assert fragment in text, text


@pytest.mark.slow
def test_more_monitors_than_the_default_build(scenario, tmp_path):
    """Nine monitor points: the master builds a track variant with enough monitor slots."""
    path = scenario(WELD.replace("end_time = 0.03", "end_time = 0.002")
                    + "\n[track]\nmonitors = [96, 97, 98, 99, 100, 101, 102, 103, 104]\n")
    plan, o = run(path, tmp_path)
    z = [o.recorder.channel(f"monitor[{m}].rail.z")[-1] for m in (1, 9)]
    assert all(v != 0.0 for v in z)  # real rail points, not the pinned end


def test_cli_set_overrides(scenario, capsys):
    path = scenario(WELD)
    assert main(["validate", str(path), "--set", "simulation.scheme=lagged",
                 "--set", "simulation.dt=2e-5", "--set", "train.parameters.carbody.mass=40000.0"]) == 0
    assert "1500 steps of 2e-05 s" in capsys.readouterr().out  # 0.03 s / 2e-5 s
    assert main(["validate", str(path), "--set", "simulation.dtt=1"]) == 2
    assert "simulation.dtt: unknown key" in capsys.readouterr().err
    assert main(["validate", str(path), "--set", "oops"]) == 2
