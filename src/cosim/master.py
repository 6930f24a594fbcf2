"""Compose a run from a scenario: FMUs -> slaves -> system -> scheme -> execution -> results.

This is the library entry point behind `cosim run` (`run_scenario`) and `cosim validate`
(`prepare` without stepping). It knows FMI only through `Slave`/`System` and the physics not at all.
"""
from __future__ import annotations

import json
import time as _time
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .coupling import Interaction, make_scheme
from .errors import CosimError, DivergenceError, RunStopped, ScenarioError
from .execution import Limits, check_state, initialize, run_loop
from .observer import Recorder
from .ringing import RingingDetector
from .scenario import Scenario
from .system import Car, NameMap, System, Track


EXPLICIT_DT_LIMIT = 2.5e-5
TENSIONLESS_CHANNELS = ("tensionless.open", "tensionless.iterations")  # track FMU outputs  # s: measured stability limit of lagged/gauss-seidel (docs/coupling.md)


@dataclass
class Plan:
    """Everything decided before the first step (the checked, sized run)."""

    scenario: Scenario
    vehicle_fmu: Path
    track_fmu: Path
    n_wheels: int
    x_start: float
    n_steps: int
    end_time: float
    contact: object
    irregularity: object
    wheel_radius: float
    monitor_names: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    vehicle: dict = field(default_factory=dict)  # effective vehicle values read from the FMU
    track_layout: dict = field(default_factory=dict)  # the sections as the track FMU used them
    scheme: str = "iterative"  # the coupling scheme that runs (exact falls back to iterative)


def _fmu_paths(sc: Scenario, n_wheels: int) -> tuple[Path, Path]:
    from .build import build_fmu

    vehicle = sc.path(sc["train"]["fmu"]) if sc["train"]["fmu"] else build_fmu("vehicle")
    if sc["track"]["fmu"]:
        track = sc.path(sc["track"]["fmu"])
    else:  # the default build has 32 contact and 8 monitor slots; bigger cases get their own
        track = build_fmu("track", n_contacts=max(32, n_wheels),
                          n_monitors=max(8, len(sc["track"]["monitors"])))
    return vehicle, track


_OPENED: dict = {}


def _open(path: Path, limits=None):
    """Open (check, extract) an FMU once per process and file version: validation is costly."""
    from .fmufile import open_fmu

    st = Path(path).stat()
    key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size, limits)
    if key not in _OPENED:
        _OPENED[key] = open_fmu(path, limits=limits)
    return _OPENED[key]


def _has(fmu, name: str) -> bool:
    return any(v.name == name for v in fmu.model_description.modelVariables)


def vehicle_values(sc: Scenario, names: "NameMap", car: int = 0, x_start: float = 0.0) -> dict:
    """FMU variable values of car `car` (0-based): speed, start position, parameter set, user's."""
    train = sc["train"]
    values = {names("speed"): train["speed"], names("x_start"): x_start - car * train["car_spacing"]}
    if not train["fmu"]:
        values["parameter_set"] = train["vehicle"]
    values.update(train["parameters"])
    return values


def track_values(sc: Scenario, problems: list[str] | None = None) -> dict:
    """Track FMU variable values: the layout (sections as JSON) or preset, length and mesh,
    monitor positions and depths, the user's parameters."""
    from .layout import layout_json

    track = sc["track"]
    if track["section"]:
        values = {"layout": layout_json(sc, [] if problems is None else problems)}
    else:
        values = {"preset": track["preset"], "length": track["length"],
                  "elements_per_bay": track["elements_per_bay"]}
    if sc["simulation"]["start"] == "static":  # the static field moves with the train at t = 0
        values["static_start.speed"] = sc["train"]["speed"]
    values["coupling.step_size"] = sc["simulation"]["dt"]  # for the prediction outputs
    if track["fmu"] and not track["section"]:  # a third-party track need not have our parameters
        values = {}
    window = track["window"]
    if window is not None and window["length"] is not None:  # the moving window (docs/window.md);
        values["window.length"] = float(window["length"])      # a missing length is a problem already
        values["window.margin"] = float(window["margin"])
    for m, mon in enumerate(track["monitors"], 1):
        values[f"monitor[{m}].x"] = float(mon["x"])
        if mon["depth"] is not None:
            values[f"monitor[{m}].depth"] = float(mon["depth"])
    values.update(track["parameters"])
    return values


_FMI_TYPES = {"Real": ((int, float), "a number"), "Integer": ((int,), "an integer"),
              "Boolean": ((bool,), "true or false"), "String": ((str,), "a string")}


def _unknown(fmu, values: dict, where: str, problems: list[str]) -> dict:
    """Report names the FMU does not have and values of the wrong FMI type; return the rest."""
    from .schema import join, problem

    types = {v.name: v.type for v in fmu.model_description.modelVariables}
    causality = {v.name: v.causality for v in fmu.model_description.modelVariables}
    known = {}
    for k, v in values.items():
        if k in types and causality[k] not in ("parameter", "input"):
            # setting it would call a setter the FMU does not have (fatal in pythonfmu)
            problems.append(problem(join(where, k), v, f"cannot be set: the FMU computes it "
                                    f"(causality {causality[k]})"))
        elif k in types:
            ok, text = _FMI_TYPES.get(types[k], ((object,), ""))
            if isinstance(v, ok) and (types[k] == "Boolean" or not isinstance(v, bool)):
                known[k] = v
            else:
                problems.append(problem(join(where, k), v, f"must be {text} (the FMU variable "
                                        f"is of type {types[k]})"))
        elif k.startswith("monitor["):
            problems.append(f"track.monitors: {k} does not exist in the track FMU "
                            "(too many monitor points for it)")
        else:
            problems.append(f"{where}.{k}: the FMU has no variable of that name")
    return known


def _probe_vehicle(sc: Scenario, vfmu, names: "NameMap", problems: list[str]) -> dict:
    """Instantiate one car with the scenario's values and read what the plan needs from it.

    Returns the effective wheel_radius, bogie_half_spacing, axle_half_spacing and
    zhai.max_stable_step (those the FMU has): effective means after `parameter_set` and the
    user's parameters, so a CRH2 run gets CRH2's geometry, not the FMU's start values.
    """
    from .slave import Slave

    values = _unknown(vfmu, vehicle_values(sc, names), "train.parameters", problems)
    wanted = [q for q in ("wheel_radius", "bogie_half_spacing", "axle_half_spacing",
                          "zhai.max_stable_step") if _has(vfmu, names(q))]
    try:
        with Slave(vfmu, "vehicle-check") as probe:
            probe.set_values(values)
            read = probe.get_real([names(q) for q in wanted]) if wanted else []
    except CosimError as e:
        problems.append(f"train.parameters: the vehicle FMU refused them: {e}")
        return {}
    out = {q: float(v) for q, v in zip(wanted, read)}
    bad = [q for q, v in out.items() if not np.isfinite(v)]  # the FMU logs why (bad parameter)
    if bad:
        problems.append(f"train.parameters: the vehicle FMU reports {', '.join(bad)} = NaN: "
                        "a parameter breaks its rules (its log says which)")
    return {q: v for q, v in out.items() if np.isfinite(v)}


def _probe_track(sc: Scenario, tfmu, problems: list[str], warnings: list[str],
                 resolved: dict) -> None:
    """Set the track's values and initialize it once: the FMU's own rules are checked now."""
    from .slave import Slave

    values = _unknown(tfmu, track_values(sc, problems), "track.parameters", problems)
    probe = None
    try:
        with Slave(tfmu, "track-check") as probe:
            probe.set_values(values)
            probe.setup(0.0)
            probe.enter_initialization()
            probe.exit_initialization()
            if probe.has("coupling.exact"):
                resolved["_exact"] = bool(probe.get_real(["coupling.exact"])[0])
            rail = [n for n in RAIL_MESH_NAMES if probe.has(n)]  # the roughness's mesh rule
            if len(rail) == len(RAIL_MESH_NAMES) and not sc["track"]["section"]:
                resolved["_rail"] = dict(zip(rail, probe.get_real(rail)))
            if sc["track"]["section"] and probe.has("layout.resolved"):
                text = probe.get_string("layout.resolved")
                resolved.update(json.loads(text) if text else {})
    except CosimError as e:
        layout = _layout_messages(probe, "problem")
        problems += layout or [f"track.parameters: the track FMU refused them: {e}"]
    warnings += _layout_messages(probe, "warning")


RAIL_MESH_NAMES = ("rail.E", "rail.I", "rail.mass", "fastener.spacing")


def _rail_mesh(rail: dict | None, elements_per_bay: int | None) -> dict | None:
    """The rail's element length, fastener spacing [m], EI [N m²] and mass [kg/m] (one preset)."""
    if not rail or not elements_per_bay:
        return None
    spacing = rail["fastener.spacing"]
    return {"element": spacing / elements_per_bay, "spacing": spacing,
            "EI": rail["rail.E"] * rail["rail.I"], "mass": rail["rail.mass"]}


_LAYOUT_LOG = "track layout {}: "  # how the track FMU logs each layout problem (tti_track_fmu.py)


def _layout_messages(probe, kind: str) -> list[str]:
    """The layout problems (or warnings) the track FMU logged, as scenario key paths: the layout's
    own keys under `track.`, a monitor slot (1-based in the FMU) as `track.monitors[i]` (0-based,
    as the scenario's messages), anything else a `track.parameters` name."""
    head = _LAYOUT_LOG.format(kind)
    out = []
    for m in (probe.messages if probe is not None else []):
        _, _, text = m.partition("] ")
        if not text.startswith(head):
            continue
        text = text[len(head):]
        name = text.split(" ", 1)[0].split(":", 1)[0]
        if text.startswith(("section[", "settlement", "gravity", "z_from", "layout")):
            out.append("track." + text)
        elif text.startswith("monitor["):
            slot = int(text[len("monitor["):text.index("]")])
            out.append(f"track.monitors[{slot - 1}]" + text[text.index("]") + 1:])
        else:
            out.append(f'track.parameters."{name}"' + text[len(name):])
    return out


def prepare(path=None, overrides: dict | None = None) -> Plan:
    """Load, check and plan a scenario file; every problem of every stage in one ScenarioError."""
    from .scenario import load_scenario

    problems: list[str] = []
    sc = load_scenario(path, overrides, problems)
    return plan_run(sc, problems)


def run_range_problems(sc: Scenario, x_start: float, end_time: float, vehicle: dict,
                       problems: list[str], train_length: float,
                       axle: str = "wheel") -> tuple[float, float]:
    """Where the train runs (track margins, the evaluation window) and the step against the
    vehicle's stability limit: the checks the 2D and the 3D plan share (`axle`: "wheel" or
    "wheelset" in the messages). Returns the run's range (rear start, leading end) [m]."""
    track, sim = sc["track"], sc["simulation"]
    lead_end = x_start + sc["train"]["speed"] * end_time
    rear_start = x_start - train_length
    if rear_start < track["margin"] - 1e-9:
        problems.append(f"train.x_start = {x_start:g}: the last {axle} starts at {rear_start:g} m, "
                        f"closer than track.margin = {track['margin']:g} m to the track start")
    if lead_end > track["length"] - track["margin"] + 1e-9:
        problems.append(f"simulation.end_time = {end_time:g} s: the leading {axle} reaches "
                        f"{lead_end:g} m, past track.length - track.margin = "
                        f"{track['length'] - track['margin']:g} m (the train leaves the modelled track)")
    window = sc["output"]["evaluate"]
    if window is not None and (window[1] < x_start or window[0] > lead_end):
        problems.append(f"output.evaluate = {window}: outside the leading {axle}'s run "
                        f"[{x_start:g}, {lead_end:g}] m")
    limit = vehicle.get("zhai.max_stable_step")
    if limit is not None and sim["dt"] >= limit:
        problems.append(f"simulation.dt = {sim['dt']:g}: above the vehicle's explicit stability "
                        f"limit (largest stable step {limit:.4g} s, including the contact stiffness)")
    return rear_start, lead_end


def plan_run(sc: Scenario, problems: list[str] | None = None) -> Plan:
    """Size the run and check what needs the FMUs; every problem at once (ScenarioError)."""
    problems = [] if problems is None else problems
    if sc["simulation"]["model"] == "3d":  # the one dispatch point of the 3D model
        from .master3d import plan_run3d

        return plan_run3d(sc, problems)
    train, track, sim = sc["train"], sc["track"], sc["simulation"]
    n_wheels = train["cars"] * train["wheels"]
    if sc.missing or sc.too_big:  # the rules below need the FMUs: report what we have so far
        raise ScenarioError(problems, sc.source)
    vehicle_path, track_path = _fmu_paths(sc, n_wheels)
    vfmu, tfmu = _open(vehicle_path, sc.limits), _open(track_path, sc.limits)
    names = NameMap(train["map"])
    warnings = list(sc.warnings)

    from .check import check_model_description

    where = "train.fmu" if train["fmu"] else "built-in vehicle FMU"
    contract = check_model_description(vfmu.model_description, "vehicle", train["map"] or None)
    hint = " (name it in [train.map])" if train["fmu"] else ""
    problems += [f"{where}: {p}{hint}" for p in contract]
    n0 = len(problems)
    vehicle = {} if contract else _probe_vehicle(sc, vfmu, names, problems)
    if not train["fmu"]:  # a 3D car's parameter given to the 2D car: say which model has it
        from .master3d import vehicle_key_hint

        problems[n0:] = [vehicle_key_hint(p, "2d") for p in problems[n0:]]
    track_layout: dict = {}
    track_contract = check_model_description(tfmu.model_description, "track")
    problems += [f"track.fmu: {p}" for p in track_contract]
    if not track_contract:
        _probe_track(sc, tfmu, problems, warnings, track_layout)
    for key, path, role, ok in (("train.fmu", vehicle_path, "vehicle", vehicle and not contract),
                                ("track.fmu", track_path, "track", not track_contract)):
        if ok and sc[key.split(".")[0]]["fmu"]:  # a third-party FMU: run it as `cosim check` does
            from .check import run_probe

            problems += [f"{key}: {p}" for p in run_probe(Path(path), role,
                                                          train["map"] if role == "vehicle" else None, [])]

    wheel_radius = vehicle.get("wheel_radius")
    if wheel_radius is None:
        wheel_radius = 0.43
        if not sc.contact_spec.get("G"):
            warnings.append("the vehicle FMU has no wheel_radius: the Hertz constant G and wheel "
                            "defects use R = 0.43 m; give [contact] G for another value")
    # car length between first and last wheel, for the default start position
    lc, lt = vehicle.get("bogie_half_spacing"), vehicle.get("axle_half_spacing")
    wheelbase = 2 * (lc + lt) if lc is not None and lt is not None else train["car_spacing"]
    train_length = (train["cars"] - 1) * train["car_spacing"] + wheelbase
    if train["cars"] > 1 and train["car_spacing"] <= wheelbase:
        problems.append(f"train.car_spacing = {train['car_spacing']:g}: must be > the wheelbase of "
                        f"one car ({wheelbase:g} m, first to last wheel): the cars would overlap")
    win = track["window"]
    if win is not None and None not in (win["length"], win["margin"]) and \
            win["length"] < train_length + 2 * win["margin"] + 2.0:
        problems.append(f"track.window.length = {win['length']:g}: must be at least "
                        f"{train_length + 2 * win['margin'] + 2.0:g} m (the train's "
                        f"{train_length:g} m + 2 x track.window.margin = {win['margin']:g} m + "
                        f"2 m to move)")
    has_z_init = _has(vfmu, names("wheel[1].z_init"))
    run_in = sim["run_in"] if (sim["start"] == "run-in" or not has_z_init) else 0.0
    x_start = train["x_start"] if train["x_start"] is not None else \
        track["margin"] + train_length + run_in
    speed = train["speed"]
    if speed > 150.0:
        warnings.append(f"train.speed = {speed:g} m/s ({speed * 3.6:.4g} km/h): speeds are in m/s "
                        "(350 km/h = 97.22 m/s)")
    if sim["end_time"] is not None:
        end_time = sim["end_time"]
    else:
        distance = sim["distance"] if sim["distance"] is not None else \
            track["length"] - track["margin"] - x_start
        end_time = distance / speed if speed > 0 else 0.0
        if distance <= 0 or speed == 0:
            problems.append(f"simulation.distance: the train cannot run: leading wheel at "
                            f"{x_start:g} m, track end margin at {track['length'] - track['margin']:g} m"
                            + (", speed = 0 needs simulation.end_time" if speed == 0 else ""))
    from .limits import check_steps

    steps = end_time / sim["dt"]  # a float: may be huge before it is bounded
    n0 = len(problems)
    check_steps(steps, sim["record_every"], n_wheels, train["cars"], len(track["monitors"]),
                sc.limits, problems)
    n_steps = int(round(steps)) if len(problems) == n0 else 0
    if len(problems) == n0 and n_steps < 1:
        problems.append(f"simulation: the run has no step (end_time = {end_time:.4g} s, "
                        f"dt = {sim['dt']:g} s)")
    elif len(problems) == n0 and sim["record_every"] > n_steps:
        problems.append(f"simulation.record_every = {sim['record_every']}: more than the "
                        f"{n_steps} steps of the run, only t = 0 would be recorded")
    rear_start, lead_end = run_range_problems(sc, x_start, end_time, vehicle, problems,
                                              train_length, "wheel")
    from .contact import contact_from_spec
    from .irregularity import irregularity_from_spec

    contact = contact_from_spec(sc.contact_spec, wheel_radius, problems)
    irregularity = irregularity_from_spec(sc.irregularity_spec, problems,
                                          track_range=(0.0, track["length"]),
                                          wheel_radius=wheel_radius, n_wheels=n_wheels,
                                          base_dir=sc.base_dir, run_range=(rear_start, lead_end),
                                          limits=sc.limits, warnings=warnings,
                                          step_travel=speed * sim["dt"], dt=sim["dt"],
                                          rail_mesh=_rail_mesh(track_layout.pop("_rail", None),
                                                               track["elements_per_bay"]))
    from .layout import monitor_quantities

    monitors = [f"monitor[{m}].{q}" for m, mon in enumerate(track["monitors"], 1)
                for q in monitor_quantities(sc, mon) if _has(tfmu, f"monitor[{m}].{q}")]
    if track["section"]:  # the supports that lift off: how many, and the active-set iterations
        monitors += [n for n in TENSIONLESS_CHANNELS if _has(tfmu, n)]
    if problems:  # warnings ride along: a speed in km/h may be the cause of other problems
        raise ScenarioError(problems + [f"(warning) {w}" for w in warnings], sc.source)
    if sim["scheme"] in ("lagged", "gauss-seidel") and sim["dt"] > EXPLICIT_DT_LIMIT:
        warnings.append(f"simulation.scheme = {sim['scheme']!r} with dt = {sim['dt']:g} s: "
                        "explicit in the stiff contact, this scheme is only conditionally stable; "
                        f"on slab track at 350 km/h it rings up above dt = {EXPLICIT_DT_LIMIT:g} s "
                        "(docs/coupling.md). Use a smaller dt or the iterative scheme")
    scheme = sim["scheme"]
    if scheme == "exact" and not track_layout.pop("_exact", False):
        scheme = "iterative"
        warnings.append("simulation.scheme = 'exact': the track FMU cannot predict its step "
                        "exactly (tensionless supports, or no prediction outputs): running the "
                        "iterative scheme")
    return Plan(sc, vehicle_path, track_path, n_wheels, x_start, n_steps, end_time, contact,
                irregularity, wheel_radius, monitors, warnings, vehicle, track_layout, scheme)


def instantiate(plan: Plan, stack: ExitStack) -> System:
    """Slaves for every car and the track, parameters set; freed by `stack` whatever happens."""
    from .slave import Slave

    sc = plan.scenario
    train = sc["train"]
    vfmu, tfmu = _open(plan.vehicle_fmu, sc.limits), _open(plan.track_fmu, sc.limits)
    names = NameMap(train["map"])
    cars = []
    for c in range(train["cars"]):
        slave = stack.enter_context(Slave(vfmu, f"car{c + 1}"))
        _set(slave, vehicle_values(sc, names, c, plan.x_start), "train.parameters")
        w = train["wheels"]
        cars.append(Car(f"car{c + 1}", slave, np.arange(c * w, (c + 1) * w), names,
                        force_scale=train["force_scale"]))
    tslave = stack.enter_context(Slave(tfmu, "track"))
    _set(tslave, track_values(sc), "track.parameters")
    return System(cars, Track(tslave, plan.n_wheels, plan.monitor_names))


def _set(slave, values: dict, where: str) -> None:
    unknown = [k for k in values if not slave.has(k)]
    if unknown:
        raise ScenarioError([f"{where}.{k}: the FMU has no variable of that name" for k in unknown])
    slave.set_values(values)


@dataclass
class Outcome:
    """What a run produced (also when it failed: `error` is set and results are partial)."""

    recorder: Recorder
    summary: dict
    files: list[Path]
    error: CosimError | None = None


def run_scenario(plan: Plan | Scenario, out_dir: Path | None = None, progress: bool = False,
                 write: bool = True, resume: dict | None = None) -> Outcome:
    """Run a plan (from `prepare`; a Scenario is planned first); write results into out_dir
    (also after a divergence); return the outcome. `resume`: a checkpoint from
    `cosim.checkpoint.load` to continue from (checkpoints are written into out_dir).
    One run per folder: out_dir is locked (`cosim.folder_lock`) before anything is cleared."""
    if not write:
        return _run_scenario(plan, out_dir, progress, write, resume)
    from .folder_lock import locked

    sc = plan if isinstance(plan, Scenario) else plan.scenario
    folder = Path(out_dir or sc["output"]["directory"])
    with locked(folder, f"cosim run {sc.source}"):
        return _run_scenario(plan, folder, progress, write, resume)


def _run_scenario(plan: Plan | Scenario, out_dir: Path | None, progress: bool, write: bool,
                  resume: dict | None) -> Outcome:
    if isinstance(plan, Scenario):
        plan = plan_run(plan)
    sc = plan.scenario
    out_dir = Path(out_dir or sc["output"]["directory"])
    from .results import prepare_directory

    if write:  # before anything is computed: a folder that cannot take the results is refused
        prepare_directory(out_dir, sc.source)
    try:
        return _run(plan, out_dir, progress, write, resume)
    except BaseException as e:  # failed before the first step (FMU, static start) or at exit
        if write:
            from .results import write_failure

            write_failure(out_dir, sc.source, e)
        raise


def _run(plan: Plan, out_dir: Path, progress: bool, write: bool, resume) -> Outcome:
    from .interrupt import StopRequest, catching

    stop = StopRequest()
    with catching(stop):  # SIGINT/SIGTERM/SIGHUP: stop at the next step, never mid-write
        if getattr(plan, "model", "2d") == "3d":
            from .master3d import run3d

            if resume is not None:
                raise CosimError("checkpoints of 3D runs are not supported yet (docs/3d.md)")
            return run3d(plan, out_dir, progress, write, stop)
        return _run_caught(plan, out_dir, progress, write, stop, resume)


def _run_caught(plan: Plan, out_dir: Path, progress: bool, write: bool, stop,
                resume=None) -> Outcome:
    from .results import CsvStream, write_results

    sc = plan.scenario
    sim = sc["simulation"]
    with ExitStack() as stack:
        system = instantiate(plan, stack)
        stack.callback(system.free)
        eta = plan.irregularity.eta
        static = sim["start"] == "static"
        run_in = sim["run_in"]
        if not static or not all(c.has_z_init for c in system.cars):
            eta = _ramped(eta, run_in)
        io = Interaction(system, plan.contact, eta, np.zeros(plan.n_wheels))
        from .layout import settlement_extent

        # a settled track lies that much lower from the start: not a divergence
        limits = Limits(sim["max_force"], sim["max_displacement"] + settlement_extent(sc))
        now = initialize(io, static, sc["train"]["speed"], sim["dt"])
        snaps = _start_snapshots(system, sc)
        static_loads = {}
        for car in system.cars:  # reported whenever the vehicle offers them, started static or not
            loads = car.static_loads()
            for i, P in enumerate(loads if loads is not None else [], 1):
                static_loads[f"{car.name}.wheel[{i}]"] = float(P)
        opts = {}
        # tolerances are relative to the mean static wheel load (or 100 kN without one)
        P_ref = float(np.mean(list(static_loads.values()))) if static_loads else 1e5
        if plan.scheme == "iterative":
            opts = dict(tolerance=sim["tolerance"], force_scale=P_ref,
                        max_iterations=sim["max_iterations"], relaxation=sim["relaxation"])
        elif plan.scheme == "exact":  # Newton on the predicted rail: converged far below tolerance
            opts = dict(tolerance=min(sim["tolerance"], 1e-9), force_scale=P_ref)
        scheme = make_scheme(plan.scheme, **opts)
        check_state(io, 0.0, now, limits)
        n_points = plan.n_steps // sim["record_every"] + 1
        rec = Recorder(system, n_points, sim["record_every"])
        ringing = RingingDetector(_wheel_labels(system), sim["dt"], sim["max_ringing"],
                                  sim["max_contact_losses"], _static_array(system, static_loads))
        from .checkpoint import FILE, Checkpointer, restore

        start, wall_before, started_static = 0, 0.0, now.static
        if resume is not None:  # the state after step `start` of the interrupted run
            start, now, wall_before = restore(resume, io, rec, scheme, ringing)
        every = sc["output"]["checkpoint_every"]
        ckpt = Checkpointer(out_dir / FILE if write else None, plan, system, scheme, rec, ringing,
                            stop, max(1, round(every / sim["dt"])) if every else None,
                            wall_before, _time.perf_counter())
        stream = CsvStream(out_dir, rec) if write else None
        # the checkpointer before the stop request: a signal writes the final checkpoint first
        observers = [rec] + ([stream] if stream else []) + [ringing, ckpt, stop]
        bar = _progress(plan.n_steps, sim["dt"]) if progress else None
        error = None
        t0 = _time.perf_counter()
        try:
            run_loop(io, scheme, now, sim["dt"], plan.n_steps, observers, limits,
                     progress=bar.update_to if bar else None, start=start)
            ckpt.finish()
        except CosimError as e:
            error = e
        except KeyboardInterrupt:  # Ctrl-C outside the stepping (e.g. in the progress bar)
            error = RunStopped(f"interrupted by the user at t = {rec.time[rec.count - 1]:.6f} s",
                               reason="interrupted")
        finally:
            if bar:
                bar.close()
        wall = wall_before + _time.perf_counter() - t0
        if snaps is not None:
            snaps.take_peak(system.track.slave)
    summary = _summary(plan, rec, scheme, static_loads, wall, started_static, error)
    summary["coupling_ringing"] = ringing.summary()
    if TENSIONLESS_CHANNELS[0] in rec.names:
        summary["tensionless"] = _tensionless_summary(rec)
    files = []
    if write:
        from .plots import write_plots

        def extras(out):  # plots and snapshots, written before the summary
            files = snaps.write(out) if snaps is not None else []
            if sc["output"]["plots"] and rec.count > 1:
                files += write_plots(out, rec, summary, plan, sc["output"]["filter_cutoff"])
                if sc["track"]["section"]:
                    from .structure_plots import write_structure_plots

                    files += write_structure_plots(out, rec, sc, snaps)
            return files

        files = write_results(out_dir, rec, summary, hdf5=sc["output"]["hdf5"], stream=stream,
                              extra=extras)
        if error is None and not summary["completed"]:  # the run ended, its results did not
            error = RunStopped(summary["error"], reason=summary["reason"])
    return Outcome(rec, summary, files, error)


def _wheel_labels(system) -> list[str]:
    return [f"{car.name}.wheel[{i}]" for car in system.cars for i in range(1, len(car.wheels) + 1)]


def _static_array(system, static_loads: dict):
    """Static load per wheel in global wheel order, or None if a car does not report them."""
    labels = _wheel_labels(system)
    return [static_loads[w] for w in labels] if all(w in static_loads for w in labels) else None


def _tensionless_summary(rec) -> dict:
    """Open supports and active-set iterations over the run (tensionless supports)."""
    _, rows = rec.table()
    n_open, it = (rows[:, rec.names.index(n)] for n in TENSIONLESS_CHANNELS)
    return {"max_open": int(np.nanmax(n_open)), "open_at_start": int(n_open[0]),
            "iterations_max": int(np.nanmax(it)), "iterations_mean": float(np.nanmean(it[1:]))
            if it.size > 1 else 0.0}


def _start_snapshots(system, sc):
    """The track's snapshot at t = 0 (a run with sections on a track FMU that offers it)."""
    from .snapshots import Snapshots

    slave = system.track.slave
    if not sc["track"]["section"] or not Snapshots.available(slave):
        return None
    snaps = Snapshots()
    snaps.take_start(slave)
    return snaps


def _ramped(eta, run_in: float):
    """Irregularity faded in over the first `run_in` metres each wheel rolls (run-in start)."""
    if run_in <= 0:
        return eta

    def f(x, s):
        return eta(x, s) * np.clip(s / run_in, 0.0, 1.0)

    return f


def _summary(plan, rec, scheme, static_loads, wall, static, error) -> dict:
    from .indices import START_SETTLING_TIME, evaluation_window, summarize

    sc = plan.scenario
    time, rows = rec.table()
    # a static start still influences the first metres, a run-in start its run-in distance
    settle = START_SETTLING_TIME * sc["train"]["speed"] if static else sc["simulation"]["run_in"]
    mask, window, notes = evaluation_window(rows[:, rec.names.index("car1.wheel[1].x")],
                                            plan.x_start, settle, sc["output"]["evaluate"])
    s = summarize(rec.names, time, rows, static_loads, mask, sc["output"]["filter_cutoff"],
                  bands=sc["output"]["bands"], quantile=sc["output"]["quantile"])
    s["evaluation"] = window
    s["warnings"] = notes + s["warnings"]
    s.update(run_facts(plan, rec, scheme, wall, static, error))
    return s


def run_facts(plan, rec, scheme, wall: float, static: bool, error) -> dict:
    """The summary's account of the run, 2D or 3D (summary3d): the scheme's statistics, steps,
    times [s], the start, how it ended (completed, error, reason) and the provenance."""
    from .provenance import fmu_hashes, resolved_scenario
    from .results import versions

    sc = plan.scenario
    time = rec.table()[0]
    steps = max(rec.count - 1, 0) * sc["simulation"]["record_every"]
    return {"scheme": scheme.statistics(), "dt_s": sc["simulation"]["dt"], "steps": steps,
            "end_time_s": float(time[-1]) if len(time) else 0.0, "wall_time_s": wall,
            "real_time_factor": (float(time[-1]) / wall) if wall > 0 and len(time) else None,
            "start": "static" if static else "run-in",
            "completed": error is None, "error": str(error) if error else None,
            "reason": None if error is None else getattr(error, "reason", "diverged" if
                                                          isinstance(error, DivergenceError)
                                                          else "failed"),
            "scenario": sc.source, "versions": versions(),
            "resolved_scenario": resolved_scenario(plan), "fmus": fmu_hashes(plan)}


def _progress(n_steps: int, dt: float):
    from .progress import progress_bar  # a bar on a terminal or in a notebook, lines otherwise

    bar = progress_bar(n_steps, "step")
    t_start = _time.perf_counter()

    def update_to(n):
        if n % 200 and n != n_steps:
            return  # progress bars are costly: refresh every 200 steps
        wall = _time.perf_counter() - t_start
        bar.set_postfix_str(f"t={n * dt:.3f} s, RTF={n * dt / wall:.2g}" if wall > 0 else "")
        bar.update(n - bar.n)

    bar.update_to = update_to
    return bar
