"""Export a scenario as an OSP system structure for libcosim (`cosim export osp`), and run it.

libcosim (the Open Simulation Platform's co-simulation library) connects FMU outputs to FMU
inputs one to one; it cannot evaluate the wheel–rail contact, which needs outputs of both
vehicle and track. The export therefore adds one contact FMU per car (`fmus/contact`, built
by the project like the other two) between the car and the track:

    car{c}.wheel[i].x ──> contact{c}.wheel[i].x, track.contact[k].x
    car{c}.wheel[i].z ──> contact{c}.wheel[i].z
    track.contact[k].z ─> contact{c}.rail[i].z
    contact{c}.wheel[i].F ──> car{c}.wheel[i].F, track.contact[k].F     (k = 4(c − 1) + i)

Static start. libcosim has no step in which a master can compute the support heights: the
track solves its static state only when it leaves initialization mode, and libcosim
exchanges values in initialization mode and then takes every FMU out of it together, too late
for the vehicle's `z_init`. So `export_osp` does the static start with the
project's own machinery (`cosim.execution.initialize`: static wheel loads onto the track,
static solve, support heights) and writes the results as start values: `wheel[i].z_init` of
each car and `wheel[i].F_init` of each contact FMU (the force it reports until its first step,
which is what the track's static solve in libcosim then sees). The libcosim run starts in the
same equilibrium as `cosim run`.

The rail irregularity is tabulated into `irregularity.csv` (every `dx` along the wheels'
path, linear in between) and read by the contact FMUs. Wheel defects (flats, out-of-round, wheel
roughness) depend on each wheel's rolled distance and are not supported; neither are other contact laws,
third-party vehicles or the run-in start. Each is refused with a CosimError.

Timing in libcosim's fixed-step algorithm (a Jacobi exchange): every FMU steps t_n -> t_n+1
with the inputs it got after the previous step, then outputs are transferred. The contact FMU
has direct feedthrough but is stepped like the others, so its output after the step is the
force of the kinematics at t_n, and the vehicle and track step t_n -> t_n+1 with the force of
t_n-1: the project's `lagged` scheme with one more step of delay (see docs/fmi-tools.md).
"""
from __future__ import annotations

import errno
import json
import shutil
import xml.etree.ElementTree as ET
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from .errors import CosimError

OSP_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
STRUCTURE_FILE = "OspSystemStructure.xml"
MANIFEST_FILE = "export.json"
IRREGULARITY_FILE = "irregularity.csv"
WHEELS_PER_CAR = 4  # the project's vehicle FMU; the contact FMU is built with as many
STABLE_DT = 1.25e-5
"""Largest step [s] the export accepts. libcosim's exchange is explicit (two steps of force
delay) and rings with loss of contact above a limit set by the stiff contact and the track.
Over 0.1 s of the default case (CRH3 at 350 km/h, German low-interference irregularity and a
0.3 mm weld), measured with `python -m cosim.osp`: slab track ringing at 5e-5 s (1086 kN),
ballasted track at 4e-5 s (313 kN). Over the whole default scenario (1.54 s) 2.5e-5 s rings
too, slowly: the force's spread grows from 0.8 s on to a peak of 626 kN with contact lost
(issue 23). 1.25e-5 s follows `cosim run` within 0.55 kN over the whole run (docs/fmi-tools.md)."""
_NOT_WRITABLE = (errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT,
                 errno.EEXIST, errno.ENOTDIR)  # the last two: a file where a folder should be


def stable_step(dt: float) -> float:
    """The step [s] for libcosim: dt itself when it is at most STABLE_DT, else dt/k with the
    smallest integer k that brings it there (so every scenario step is a communication point)."""
    if dt <= STABLE_DT * (1 + 1e-12):
        return dt
    k = int(np.ceil(dt / STABLE_DT * (1 - 1e-12)))
    return dt / k


def export_osp(plan, out_dir, *, dx: float = 1e-3) -> Path:
    """Write `out_dir/OspSystemStructure.xml` (with the FMUs and the irregularity table beside
    it) for the scenario `plan` (`cosim.master.Plan`); return the path of the XML file.

    dx: spacing of the tabulated rail irregularity [m]. Linear interpolation errs by at most
        dx²/8 · max|η''| (0.7 nm for the default 0.3 mm, 1 m welded joint at 1 mm).
    """
    _refuse_unsupported(plan)
    dt_ns = step_in_nanoseconds(plan.scenario["simulation"]["dt"])
    out = Path(out_dir)
    from .build import build_fmu

    contact_fmu = build_fmu("contact", n_wheels=WHEELS_PER_CAR)  # (its own error for the cache)
    try:
        out.mkdir(parents=True, exist_ok=True)
        csv = out / IRREGULARITY_FILE
        write_irregularity_csv(csv, *tabulate_irregularity(plan, dx))
        x_table, eta_table = read_irregularity_csv(csv)  # the rounded numbers the contact FMU reads
        start = static_start(plan, _interp_eta(x_table, eta_table))
        sources = {"vehicle": plan.vehicle_fmu, "track": plan.track_fmu, "contact": contact_fmu}
        copied = {}
        for role, src in sources.items():
            target = out / Path(src).name
            if target.name in (p.name for p in copied.values()):
                target = out / f"{role}-{Path(src).name}"
            shutil.copyfile(src, target)
            copied[role] = target
        root = system_structure(plan, start, copied, csv.resolve(), dt_ns)
        ET.indent(root, space="  ")
        path = out / STRUCTURE_FILE
        path.write_bytes(ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        manifest = _manifest(plan, start, dt_ns, x_table, dx)
        (out / MANIFEST_FILE).write_text(json.dumps(manifest, indent=2))
    except OSError as e:
        if e.errno not in _NOT_WRITABLE:
            raise
        clash = ": a file is in the way" if e.errno in (errno.EEXIST, errno.ENOTDIR) else ""
        raise CosimError(f"export folder {out}: not writable ({e.strerror or e}{clash}); choose "
                         "another with -o") from None
    return path


# --- checks ---------------------------------------------------------------------------------
def _refuse_unsupported(plan) -> None:
    from .contact import HertzContact

    sc = plan.scenario
    problems = []
    wheel_terms = plan.irregularity.wheel_terms
    if wheel_terms:
        kinds = sorted({type(d).__name__ for ds in wheel_terms.values() for d in ds})
        problems.append(f"irregularity: wheel defects ({', '.join(kinds)} on wheel(s) "
                        f"{', '.join(map(str, sorted(wheel_terms)))}) are not supported: the contact "
                        "FMU knows the rail irregularity only (remove [[irregularity.wheel_flat]], "
                        "[[irregularity.out_of_round]] and [[irregularity.wheel_roughness]])")
    if not isinstance(plan.contact, HertzContact):
        problems.append(f"contact.law: only 'hertz' is supported by the contact FMU "
                        f"(the scenario uses {plan.contact!r})")
    if sc["train"]["fmu"]:
        problems.append(f"train.fmu = {sc['train']['fmu']!r}: the export supports the project's "
                        "vehicle FMU only (a third-party vehicle needs its name map and force scale)")
    if sc["simulation"]["start"] != "static":
        problems.append("simulation.start = 'run-in': the export supports the static start only")
    if sc["train"]["wheels"] != WHEELS_PER_CAR:
        problems.append(f"train.wheels = {sc['train']['wheels']}: the project's vehicle has "
                        f"{WHEELS_PER_CAR} wheels")
    dt = sc["simulation"]["dt"]
    if dt > STABLE_DT * (1 + 1e-12):
        problems.append(f"simulation.dt = {dt:g} s: libcosim's explicit exchange rings above "
                        f"{STABLE_DT:g} s (cosim.osp.STABLE_DT); use simulation.dt = "
                        f"{stable_step(dt):g} (`cosim export osp` chooses it by itself)")
    try:
        step_in_nanoseconds(dt)
    except CosimError as e:
        problems.append(str(e))
    if problems:
        raise CosimError("cannot export this scenario to OSP libcosim:\n"
                         + "\n".join(f"  - {p}" for p in problems))


def step_in_nanoseconds(dt: float) -> int:
    """dt [s] as an integer number of nanoseconds (libcosim's time unit); CosimError if dt is
    not a whole number of nanoseconds."""
    ns = int(round(dt * 1e9))
    if ns <= 0 or abs(ns - dt * 1e9) > 1e-6 * max(ns, 1):
        raise CosimError(f"simulation.dt = {dt!r} s: libcosim counts time in whole nanoseconds; "
                         "choose a step that is a whole number of nanoseconds")
    return ns


# --- static start and irregularity -----------------------------------------------------------
def tabulate_irregularity(plan, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """Rail irregularity η [m] every ~dx [m] over the stretch the wheels run on (plus 1 m).

    The grid also holds every breakpoint of the piecewise-linear terms (random profiles and
    measured records are interpolated linearly between their own grid points) and the
    position of every local feature (a joint's kink), so those are represented exactly;
    smooth shapes err by at most dx²/8 · max|η''|.
    """
    if not (np.isfinite(dx) and dx > 0):
        raise CosimError(f"dx = {dx!r}: the irregularity table spacing must be > 0 [m]")
    sc = plan.scenario
    train = sc["train"]
    length = sc["track"]["length"]
    lc, lt = _vehicle_geometry(plan)
    rear = plan.x_start - (train["cars"] - 1) * train["car_spacing"] - 2 * (lc + lt)
    front = plan.x_start + train["speed"] * plan.end_time
    x0, x1 = max(0.0, rear - 1.0), min(length, front + 1.0)
    n = int(np.ceil((x1 - x0) / dx)) + 1
    x = np.linspace(x0, x1, n)
    for term in plan.irregularity.rail_terms:
        points = np.atleast_1d(np.asarray(getattr(term, "x", getattr(term, "position", [])), dtype=float))
        x = np.union1d(x, points[(points > x0) & (points < x1)])
    return x, plan.irregularity.rail_profile(x)


def _vehicle_geometry(plan) -> tuple[float, float]:
    """Half bogie and half axle spacing [m] of the planned vehicle (after its parameter set)."""
    return plan.vehicle["bogie_half_spacing"], plan.vehicle["axle_half_spacing"]


def write_irregularity_csv(path: Path, x: np.ndarray, eta: np.ndarray) -> None:
    lines = ["# rail irregularity for the contact FMU: x [m], eta [m] (positive = running "
             "surface lower), linear in between", "x,eta"]
    lines += [f"{a:.12g},{b:.10e}" for a, b in zip(x, eta)]
    path.write_text("\n".join(lines) + "\n")


def read_irregularity_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The table as the contact FMU reads it (same parsing, so the same numbers)."""
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    return data[:, 0], data[:, 1]


def _interp_eta(x_table, eta_table):
    return lambda x, s: np.interp(x, x_table, eta_table)


def static_start(plan, eta) -> dict:
    """The master's static start (cosim.execution.initialize) for `plan` with irregularity
    callable eta(x, s): wheel positions x0, static loads, rail deflections and support heights,
    each a list over the train's wheels."""
    from .coupling import Interaction
    from .execution import initialize
    from .master import instantiate

    n = plan.n_wheels
    with ExitStack() as stack:
        system = instantiate(plan, stack)
        stack.callback(system.free)
        io = Interaction(system, plan.contact, eta, np.zeros(n))
        sc = plan.scenario
        now = initialize(io, True, sc["train"]["speed"], sc["simulation"]["dt"])
        if not now.static:
            raise CosimError("the vehicle FMU offers no static start (wheel[i].F_static, z_init)")
        F_static, z_init, v_init = np.zeros(n), np.zeros(n), np.zeros(n)
        for car in system.cars:
            F_static[car.wheels] = car.static_loads()
            z_init[car.wheels] = car.slave.get_real(
                [f"wheel[{i}].z_init" for i in range(1, len(car.wheels) + 1)])
            if car.slave.has("wheel[1].v_init"):  # the wheels start with their moving supports
                v_init[car.wheels] = car.slave.get_real(
                    [f"wheel[{i}].v_init" for i in range(1, len(car.wheels) + 1)])
    return {"x0": now.x.tolist(), "F_static": F_static.tolist(), "z_rail": now.z_r.tolist(),
            "z_init": z_init.tolist(), "v_init": v_init.tolist(), "eta": now.eta.tolist(),
            "F0": now.F.tolist()}


# --- the system structure --------------------------------------------------------------------
def system_structure(plan, start: dict, fmus: dict[str, Path], irregularity_csv: Path,
                     dt_ns: int) -> ET.Element:
    """The <OspSystemStructure> element (schema version 0.1 of libcosim's OspSystemStructure.xsd).

    fmus: role (vehicle, track, contact) -> FMU file beside the XML (named relative to it).
    """
    from fmpy import read_model_description

    sc = plan.scenario
    train = sc["train"]
    ET.register_namespace("", OSP_NAMESPACE)
    q = lambda tag: f"{{{OSP_NAMESPACE}}}{tag}"  # noqa: E731 - qualified tag
    root = ET.Element(q("OspSystemStructure"), version="0.1")
    ET.SubElement(root, q("StartTime")).text = "0.0"
    ET.SubElement(root, q("EndTime")).text = repr(plan.n_steps * dt_ns * 1e-9)
    ET.SubElement(root, q("BaseStepSize")).text = repr(dt_ns * 1e-9)
    ET.SubElement(root, q("Algorithm")).text = "fixedStep"
    sims = ET.SubElement(root, q("Simulators"))
    types_of: dict[str, dict[str, str]] = {}  # role -> {variable: FMI type}

    def simulator(name: str, role: str, values: dict, optional: dict | None = None) -> None:
        """A <Simulator> with `values` as initial values; `optional` ones only if the FMU has
        them (as the master does for a third-party track)."""
        if role not in types_of:
            md = read_model_description(str(fmus[role]), validate=False)
            types_of[role] = {v.name: v.type for v in md.modelVariables}
        types = types_of[role]
        el = ET.SubElement(sims, q("Simulator"), name=name, source=fmus[role].name)
        init = ET.SubElement(el, q("InitialValues"))
        values = {**{k: v for k, v in (optional or {}).items() if k in types}, **values}
        for var, value in values.items():
            if var not in types:
                raise CosimError(f"{name}: the {role} FMU has no variable {var!r}")
            iv = ET.SubElement(init, q("InitialValue"), variable=var)
            ET.SubElement(iv, q(types[var]), value=_xml_value(types[var], value))

    w = WHEELS_PER_CAR
    for c in range(train["cars"]):
        wheels = range(c * w, (c + 1) * w)
        values = {"speed": train["speed"], "x_start": plan.x_start - c * train["car_spacing"],
                  "parameter_set": train["vehicle"], **train["parameters"]}
        values.update({f"wheel[{i + 1}].z_init": start["z_init"][g] for i, g in enumerate(wheels)})
        simulator(f"car{c + 1}", "vehicle", values,
                  optional={f"wheel[{i + 1}].v_init": start["v_init"][g] for i, g in enumerate(wheels)})
        values = {"G": plan.contact.G, "irregularity_file": str(irregularity_csv)}
        values.update({f"wheel[{i + 1}].F_init": start["F_static"][g] for i, g in enumerate(wheels)})
        simulator(f"contact{c + 1}", "contact", values)
    from .master import track_values

    simulator("track", "track", track_values(sc))  # the same values `cosim run` sets

    conns = ET.SubElement(root, q("Connections"))

    def connect(a: tuple[str, str], b: tuple[str, str]) -> None:
        vc = ET.SubElement(conns, q("VariableConnection"))
        for sim, var in (a, b):
            ET.SubElement(vc, q("Variable"), simulator=sim, name=var)

    for c in range(train["cars"]):
        car, contact = f"car{c + 1}", f"contact{c + 1}"
        for i in range(1, w + 1):
            k = c * w + i  # track contact slot of this wheel
            connect((car, f"wheel[{i}].x"), (contact, f"wheel[{i}].x"))
            connect((car, f"wheel[{i}].z"), (contact, f"wheel[{i}].z"))
            connect((car, f"wheel[{i}].x"), ("track", f"contact[{k}].x"))
            connect(("track", f"contact[{k}].z"), (contact, f"rail[{i}].z"))
            connect((contact, f"wheel[{i}].F"), (car, f"wheel[{i}].F"))
            connect((contact, f"wheel[{i}].F"), ("track", f"contact[{k}].F"))
    return root


def _xml_value(typ: str, value) -> str:
    if typ == "Real":
        return repr(float(value))
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _manifest(plan, start: dict, dt_ns: int, x_table: np.ndarray, dx: float) -> dict:
    sc = plan.scenario
    cars = [{"vehicle": f"car{c + 1}", "contact": f"contact{c + 1}",
             "track_slots": list(range(c * WHEELS_PER_CAR + 1, (c + 1) * WHEELS_PER_CAR + 1))}
            for c in range(sc["train"]["cars"])]
    return {"structure": STRUCTURE_FILE, "scenario": sc.source, "dt_s": sc["simulation"]["dt"],
            "dt_ns": dt_ns, "n_steps": plan.n_steps, "end_time_ns": plan.n_steps * dt_ns,
            "cars": cars, "track": "track", "static_start": start,
            "irregularity": {"file": IRREGULARITY_FILE, "dx_m": dx,
                             "x_range_m": [float(x_table[0]), float(x_table[-1])]},
            "timing": "libcosim fixed-step (Jacobi): contact{c}.wheel[i].F observed at t_n+1 is "
                      "the force of the kinematics at t_n; vehicle and track step t_n -> t_n+1 "
                      "with the force of t_n-1 (the force of t_0 on the first step)"}


# --- running an exported system in libcosim --------------------------------------------------
def wheel_channels(manifest: dict) -> list[tuple[str, str]]:
    """(simulator, variable) pairs the runner observes: forces, compressions, wheel and rail
    displacements and wheel positions of every wheel."""
    out = []
    for car in manifest["cars"]:
        for i, k in enumerate(car["track_slots"], 1):
            out += [(car["contact"], f"wheel[{i}].F"), (car["contact"], f"wheel[{i}].delta"),
                    (car["vehicle"], f"wheel[{i}].z"), (car["vehicle"], f"wheel[{i}].x"),
                    (manifest["track"], f"contact[{k}].z")]
    return out


def run_libcosim(export_dir, n_steps: int | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Run an exported system with libcosim's fixed-step algorithm (needs `libcosimpy`).

    Returns (time [s] of every communication point from the first step on, {"sim.variable":
    samples}) for `wheel_channels`. Times are integer nanoseconds inside libcosim.
    """
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError as e:
        raise CosimError(f"running in libcosim needs libcosimpy (pip install libcosimpy): {e}") from None
    from .fmufile import _register_exit_hook

    export_dir = Path(export_dir)
    manifest = read_manifest(export_dir)
    _register_exit_hook()  # pythonfmu's exit-time use-after-free (docs/fmi-tools.md)
    n = manifest["n_steps"] if n_steps is None else int(n_steps)
    if n < 1:
        raise CosimError(f"steps = {n}: must be >= 1")
    dt_ns = int(manifest["dt_ns"])
    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_osp_config_file(str((export_dir / STRUCTURE_FILE).resolve()))
    except AssertionError as e:  # libcosimpy reports a failed creation with assert
        raise CosimError(f"libcosim refused {export_dir / STRUCTURE_FILE}: {e}") from None
    observer = CosimObserver.create_time_series(buffer_size=n + 1)
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {}
    for sim, var in wheel_channels(manifest):
        if sim not in index:
            raise CosimError(f"{export_dir}: export.json names simulator {sim!r}, "
                             f"{STRUCTURE_FILE} has {', '.join(sorted(index))}")
        names = {v.name.decode(): v.reference for v in execution.slave_variables(index[sim])
                 if v.type == CosimVariableType.REAL.value}
        if var not in names:
            raise CosimError(f"{export_dir}: simulator {sim!r} has no real variable {var!r}")
        refs[f"{sim}.{var}"] = (index[sim], names[var])
        observer.start_time_series(index[sim], names[var], CosimVariableType.REAL)
    if not execution.simulate_until(n * dt_ns):
        raise CosimError(f"libcosim stopped before {n} steps: {_last_error()}")
    status = execution.status()
    if status.current_time != n * dt_ns:
        raise CosimError(f"libcosim ended at {status.current_time} ns instead of {n * dt_ns} ns")
    series, time = {}, None
    for key, (si, vr) in refs.items():
        t_ns, steps, values = observer.time_series_real_samples(si, vr, from_step=1, sample_count=n)
        if len(values) != n or list(steps) != list(range(1, n + 1)):
            raise CosimError(f"libcosim observer returned {len(values)} samples of {key} "
                             f"(steps {steps[:1]}..{steps[-1:]}) instead of steps 1..{n}")
        series[key] = np.array(values)
        time = np.array(t_ns, dtype=np.int64)
    del execution, observer
    return time * 1e-9, series


def read_manifest(export_dir: Path) -> dict:
    """`export.json` of an export folder, checked: CosimError naming the folder and what is
    missing or malformed (a folder that `cosim export osp` did not write)."""
    hint = "(write one with `cosim export osp [SCENARIO] -o DIR`)"
    if not export_dir.is_dir():
        raise CosimError(f"{export_dir}: no such folder {hint}")
    missing = [f for f in (MANIFEST_FILE, STRUCTURE_FILE) if not (export_dir / f).is_file()]
    if missing:
        raise CosimError(f"{export_dir}: not an OSP export, {' and '.join(missing)} missing {hint}")
    try:
        manifest = json.loads((export_dir / MANIFEST_FILE).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise CosimError(f"{export_dir / MANIFEST_FILE}: unreadable ({e}) {hint}") from None
    ok = (isinstance(manifest, dict) and all(isinstance(manifest.get(k), int) and manifest[k] > 0
                                             for k in ("n_steps", "dt_ns"))
          and isinstance(manifest.get("track"), str) and isinstance(manifest.get("cars"), list)
          and manifest["cars"]
          and all(isinstance(c, dict) and isinstance(c.get("vehicle"), str)
                  and isinstance(c.get("contact"), str) and isinstance(c.get("track_slots"), list)
                  and all(isinstance(k, int) for k in c["track_slots"]) for c in manifest["cars"]))
    if not ok:
        raise CosimError(f"{export_dir / MANIFEST_FILE}: not the manifest of an OSP export (needs "
                         f"n_steps, dt_ns > 0, track and cars with vehicle, contact, track_slots) {hint}")
    return manifest


def _last_error() -> str:
    try:
        from libcosimpy._internal import get_last_error_message

        return get_last_error_message()
    except Exception:  # noqa: BLE001 - only for the message
        return "(no message)"


def main(argv=None) -> int:
    """`python -m cosim.osp DIR [-o results.csv]`: run an export in libcosim, write the samples."""
    import argparse
    import gc
    import sys

    p = argparse.ArgumentParser(prog="python -m cosim.osp", description=main.__doc__)
    p.add_argument("directory", help="directory written by `cosim export osp`")
    p.add_argument("-o", "--output", help="CSV file for the samples (default: DIR/libcosim.csv)")
    p.add_argument("-n", "--steps", type=int, help="steps to run (default: the whole scenario)")
    args = p.parse_args(argv)
    try:
        time, series = run_libcosim(args.directory, args.steps)
    except CosimError as e:
        print(f"cosim.osp: error: {e}", file=sys.stderr)
        return 2
    gc.collect()  # free the FMU instances now, then drop pythonfmu's global handles
    from .fmufile import release_pythonfmu_globals

    release_pythonfmu_globals()
    out = Path(args.output) if args.output else Path(args.directory) / "libcosim.csv"
    names = list(series)
    table = np.column_stack([time] + [series[k] for k in names])
    try:
        np.savetxt(out, table, delimiter=",", header=",".join(["time"] + names), comments="",
                   fmt="%.17g")
    except OSError as e:
        print(f"cosim.osp: error: {out}: not writable ({e.strerror or e}); choose another with -o",
              file=sys.stderr)
        return 2
    forces = np.array([v for k, v in series.items() if k.endswith(".F")])
    print(f"libcosim: {len(time)} steps to t = {time[-1]:.6f} s -> {out}")
    print(f"wheel-rail forces: min {forces.min() / 1e3:.2f} kN, max {forces.max() / 1e3:.2f} kN"
          + (" (contact lost: if unexpected, the exchange rings; reduce dt)" if forces.min() <= 0 else ""))
    return 0


if __name__ == "__main__":
    import os
    import sys

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # Leave without running native destructors: libcosim and pythonfmu's binaries free shared
    # state in an order that sometimes corrupts the heap at process exit ("corrupted double-linked
    # list", seen ~1 run in 3 under load) after all results are written.
    os._exit(code)
