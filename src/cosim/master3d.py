"""Compose a 3D run (`simulation.model = "3d"`): vehicle3d cars, the track3d FMU, the 3D force
law and scheme; the plan checks everything first, as the 2D master does (master.py, the one
dispatch point, calls `plan_run3d` and `run3d`).

What the 3D plan adds to the 2D one: the contact table of the [wheelrail] pair (built once
per process and pair: profiles that do not cover the table range are refused here), the
force law with μ and the running speed, the lateral track parameters (`track.lateral`, set
as `lateral.<name>` on the track FMU), the 3D irregularity (a 2D [irregularity] table is the
vertical profile of both rails).
"""
from __future__ import annotations

import time as _time
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import CosimError, ParameterError, RunStopped, ScenarioError
from .scenario import Scenario

if TYPE_CHECKING:  # master imports this module (the circle issue 17 removes)
    from .master import Outcome


@dataclass
class Plan3D:
    """Everything decided before the first step of a 3D run."""

    scenario: Scenario
    vehicle_fmu: Path
    track_fmu: Path
    n_wheelsets: int
    x_start: float
    n_steps: int
    end_time: float
    law: object            # contact3d.WheelRailContact
    irregularity: object   # (x, s) -> (eta, lat) [m], each (m, 2), m = k·n (entry i: wheelset i mod n)
    wheel_radius: float
    monitor_names: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    vehicle: dict = field(default_factory=dict)
    scheme: str = "exact"
    track_layout: dict = field(default_factory=dict)
    model: str = "3d"
    # train.parameters under the 3D car's names (`vehicle_parameters3d`); None: as given
    vehicle_parameters: dict | None = None
    notes: list[str] = field(default_factory=list)  # what the summary reports as "notes"

    @property
    def n_wheels(self) -> int:
        return 2 * self.n_wheelsets

    @property
    def contact(self):
        """The law when [contact] set its G (provenance reads plan.contact.G); else None (the
        3D law then has G per point, from the profiles)."""
        return self.law if getattr(self.law, "G", None) is not None else None


@lru_cache(maxsize=8)
def _table(key: tuple):
    """The contact table of a [wheelrail] pair (a few seconds for S1002/UIC60: built once)."""
    from .wheelrail.geometry import WheelRailPair, contact_table
    from .wheelrail.profiles import arc_rail, conical_wheel, s1002, uic60

    w = dict(key)
    wheel = s1002() if w["wheel"] == "s1002" else conical_wheel(w["conicity"])
    rail = uic60() if w["rail"] == "uic60" else arc_rail(w["crown_radius"])
    pair = WheelRailPair(wheel, rail, r0=w["r0"], flange_back_spacing=w["flange_back_spacing"],
                         gauge=w["gauge"], gauge_depth=0.014 if w["rail"] == "uic60" else None,
                         cant=w["cant"])
    return contact_table(pair, y_max=w["table_range"], step=w["table_step"])


def normal_G(sc: Scenario, wheel_radius: float, problems: list[str], notes: list[str]):
    """The Hertz constant G [m/N^{2/3}] a [contact] table gives the 3D law: a 2D study
    repeated in 3D keeps its contact stiffness. G as in 2D: `contact.G`, else Zhai's fit at
    the wheel radius with `contact.tread` (`contact.contact_from_spec`). None (the profiles'
    curvatures give G per point) without G or tread: `law = "hertz"` alone is the 3D law
    already (and the default scenario's); None also with a problem."""
    from .contact import contact_from_spec

    spec = sc.contact_spec or {}
    if spec.get("law") == "linear-hertz":
        problems.append("contact.law = 'linear-hertz': the linearised law is 2D only (the 3D "
                        "model's normal law is Hertz, F = (δ/G)^1.5); give law = 'hertz' or "
                        "set simulation.model = \"2d\"")
        return None
    if spec.get("G") is None and spec.get("tread") is None:
        return None
    law = contact_from_spec(spec, wheel_radius, problems)
    if law is None:
        return None
    given = "contact.G" if spec.get("G") is not None else \
        f"contact.tread = {spec['tread']!r} (Zhai's fit at r0 = {wheel_radius:g} m)"
    notes.append(f"{given}: G = {law.G:.4g} m/N^(2/3) is the normal contact stiffness of every "
                 "wheel-rail point, N = (δ/G)^1.5, in place of the profiles' curvatures "
                 "(the creep ellipses keep them; docs/3d.md)")
    return law.G


def force_law(sc: Scenario, wheel_radius: float, problems: list[str], G: float | None = None):
    """The WheelRailContact of the scenario's [wheelrail] table (None with a problem); G
    [m/N^{2/3}] the normal stiffness of every point (`normal_G`), None: the profiles'."""
    from .contact3d import WheelRailContact

    w = sc["wheelrail"]
    geometry = ("wheel", "rail", "conicity", "crown_radius", "gauge", "flange_back_spacing", "cant",
                "table_range", "table_step")  # what the table depends on (not mu, E, nu)
    key = tuple(sorted({**{k: w[k] for k in geometry}, "r0": wheel_radius}.items()))
    try:
        table = _table(key)
        return WheelRailContact(table, sc["train"]["speed"], w["mu"], w["young"], w["poisson"],
                                G=G)
    except ParameterError as e:
        problems.append(f"wheelrail: the profiles {w['wheel']}/{w['rail']} do not give a contact "
                        f"table over ±{w['table_range']:g} m ({e}); reduce wheelrail.table_range")
        return None


def irregularity3d(sc: Scenario, n: int, run_range, wheel_radius, warnings, problems):
    """(x, s) -> (eta, lat) per rail (m, 2) [m] at m = k·n positions (entry i: wheelset
    i mod n; `rails` below), from the [irregularity] table
    (`IrregularitySet3D`: a 2D term is the vertical profile of both rails, docs/irregularities.md)."""
    from .irregularity import irregularity_from_spec

    sim, track = sc["simulation"], sc["track"]
    irr = irregularity_from_spec(sc.irregularity_spec, problems, track_range=(0.0, track["length"]),
                                 wheel_radius=wheel_radius, n_wheels=n, base_dir=sc.base_dir,
                                 run_range=run_range, limits=sc.limits, warnings=warnings,
                                 step_travel=sc["train"]["speed"] * sim["dt"], model="3d")
    if irr is None:
        return None
    defects = bool(irr.wheel_terms)  # per-wheelset terms: the copies are told apart

    def rails(x, s):
        """(eta, lat) (m, 2) at m = k·n positions, entry i for wheelset i mod n (k copies of
        the train stacked, as Interaction3D.irregularity asks for x and x ± h at once)."""
        x, s = np.asarray(x, dtype=float), np.asarray(s, dtype=float)
        m = x.shape[0]
        if defects:  # (n, k): a wheelset's defects are indexed along the first axis; the
            k = m // n  # contiguous copies take the floating-point paths of one copy at a time
            r = [a.T.ravel() for a in irr.at_wheels(np.ascontiguousarray(x.reshape(k, n).T),
                                                    np.ascontiguousarray(s.reshape(k, n).T))]
        else:  # every term acts per position
            r = irr.at_wheels(x, s)
        out = np.empty((2, m, 2))  # (eta | lat, position, side)
        out[0, :, 0], out[0, :, 1], out[1, :, 0], out[1, :, 1] = r
        return out[0], out[1]
    return rails


def plan_run3d(sc: Scenario, problems: list[str]) -> Plan3D:
    """Size and check a 3D run; every problem at once (ScenarioError)."""
    from .build import build_fmu
    from .limits import check_steps
    from .system3d import RECORD_CHANNELS_PER_WHEEL_3D
    from .master import _open, _probe_track, _probe_vehicle, run_range_problems
    from .system import NameMap

    train, track, sim = sc["train"], sc["track"], sc["simulation"]
    if sc.missing or sc.too_big:
        raise ScenarioError(problems, sc.source)
    per_car = train["wheels"]  # wheelsets per car (the half model's wheels per car)
    n = train["cars"] * per_car
    vpath = sc.path(train["fmu"]) if train["fmu"] else build_fmu("vehicle3d")
    tpath = sc.path(track["fmu"]) if track["fmu"] else \
        build_fmu("track3d", n_contacts=max(16, n), n_monitors=max(8, len(track["monitors"])))
    vfmu, tfmu = _open(vpath, sc.limits), _open(tpath, sc.limits)
    names = NameMap(train["map"])
    warnings = list(sc.warnings)
    contract = _contract(vfmu, "vehicle3d", "train.fmu" if train["fmu"] else "built-in vehicle3d FMU",
                         train["map"] or None) + \
        _contract(tfmu, "track3d", "track.fmu" if track["fmu"] else "built-in track3d FMU", None)
    if not contract:
        contract = _wheelset_problems(vfmu, per_car, "train.fmu" if train["fmu"] else
                                      "the built-in vehicle3d FMU", train["map"] or None)
    problems += contract
    if contract:  # the probes below need the contract's names
        raise ScenarioError(problems, sc.source)
    two_d_only(sc, problems, warnings)
    params3d = vehicle_parameters3d(train["parameters"], vfmu, problems)
    lateral = _lateral_values(sc)
    n0 = len(problems)
    vehicle = _probe_vehicle(_RunView(sc, params3d, {}), vfmu, names, problems)
    problems[n0:] = [vehicle_key_hint(p, "3d") for p in problems[n0:]]
    for name in sorted(set(lateral) & set(track["parameters"])):
        warnings.append(f"track.parameters.\"{name}\" and track.lateral.\"{name[8:]}\" both given: "
                        f"track.lateral's {lateral[name]!r} is used")
    layout: dict = {}
    n0 = len(problems)
    _probe_track(_RunView(sc, None, lateral), tfmu, problems, warnings, layout)
    problems[n0:] = [_lateral_key(p) for p in problems[n0:]]
    r0 = vehicle.get("wheel_radius")
    if r0 is None:  # a third-party vehicle without wheelset.radius: the built-in car's value
        r0 = 0.46
        warnings.append("the vehicle FMU has no wheel_radius: the contact table, the creepages "
                        "and wheel defects use r0 = 0.46 m (the built-in CRH3-type wheel)")
    lc, lt = vehicle.get("bogie_half_spacing"), vehicle.get("axle_half_spacing")
    wheelbase = 2 * (lc + lt) if lc is not None and lt is not None else train["car_spacing"]
    train_length = (train["cars"] - 1) * train["car_spacing"] + wheelbase
    run_in = sim["run_in"] if sim["start"] == "run-in" else 0.0  # as in 2D: the same start
    x_start = train["x_start"] if train["x_start"] is not None else \
        track["margin"] + train_length + run_in
    speed = train["speed"]
    if speed <= 0:
        problems.append(f"train.speed = {speed:g}: the 3D model needs a running speed > 0 "
                        "(creepages are slip per running speed)")
    end_time = sim["end_time"] if sim["end_time"] is not None else \
        (sim["distance"] if sim["distance"] is not None
         else track["length"] - track["margin"] - x_start) / max(speed, 1e-9)
    steps = end_time / sim["dt"]
    n0 = len(problems)
    check_steps(steps, sim["record_every"], 2 * n, train["cars"], len(track["monitors"]),
                sc.limits, problems, per_wheel=RECORD_CHANNELS_PER_WHEEL_3D)
    n_steps = int(round(steps)) if len(problems) == n0 else 0
    if len(problems) == n0 and n_steps < 1:
        problems.append(f"simulation: the run has no step (end_time = {end_time:.4g} s)")
    rear_start, lead_end = run_range_problems(sc, x_start, end_time, vehicle, problems,
                                              train_length, "wheelset")
    notes: list[str] = []
    G = normal_G(sc, r0, problems, notes)
    law = force_law(sc, r0, problems, G) if speed > 0 else None
    irr = irregularity3d(sc, n, (rear_start, lead_end), r0, warnings, problems)
    # a point: each rail's z, y and roll; a point with a layer: that layer's z, v, a, F per rail
    wanted = [[f"{mon['layer']}.{q}" for q in ("z", "v", "a", "F")] if mon.get("layer")
              else [f"rail.{q}" for q in ("z", "y", "roll")] for mon in track["monitors"]]
    monitors = [f"monitor[{m}].{s}.{q}" for m, qs in enumerate(wanted, 1)
                for s in ("left", "right") for q in qs
                if tfmu and _has(tfmu, f"monitor[{m}].{s}.{q}")]
    if problems:
        raise ScenarioError(problems + [f"(warning) {w}" for w in warnings], sc.source)
    scheme = sim["scheme"]
    if scheme == "exact" and not layout.pop("_exact", False):
        scheme = "iterative"
        warnings.append("simulation.scheme = 'exact': the track3d FMU cannot predict its step "
                        "exactly: running the iterative scheme")
    return Plan3D(sc, vpath, tpath, n, x_start, n_steps, end_time, law, irr, r0, monitors,
                  warnings, vehicle, scheme, layout, vehicle_parameters=params3d, notes=notes)


# keys the 3D run does not use: (section, key, what the 2D run does with it)
_2D_ONLY_WARN = (("simulation", "relaxation", "the 2D iterative scheme's Newton factor"),
                 ("simulation", "max_ringing", "the 2D ringing detector"),
                 ("simulation", "max_contact_losses", "the 2D contact-chatter detector"))


def two_d_only(sc: Scenario, problems: list[str], warnings: list[str]) -> None:
    """2D-only keys given (not at their defaults) in a 3D run: a warning where the run is
    the same without them (a 2D check or tuning), a problem where it would silently differ."""
    from .scenario import SIMULATION, TRAIN
    from .schema import Report

    defaults = {"simulation": SIMULATION.check({}, "simulation", Report([])),
                "train": TRAIN.check({}, "train", Report([]))}
    for section, key, what in _2D_ONLY_WARN:
        value = sc[section][key]
        if value != defaults[section][key]:
            warnings.append(f"{section}.{key} = {value!r}: not used by the 3D run ({what}, "
                            "2D only; the 3D run's divergence checks still apply)")
    if sc["train"]["force_scale"] != defaults["train"]["force_scale"]:
        problems.append(f"train.force_scale = {sc['train']['force_scale']!r}: 2D only (a 2D "
                        "vehicle FMU's force per wheel); a vehicle3d FMU takes the wheelset "
                        "wrench of contract v2 unscaled: leave it out")


# 2D vehicle parameter names whose 3D counterpart is named otherwise (same meaning and unit):
# in 3D the 2D name sets the 3D one, so that a 2D study runs in 3D unchanged
NAMES_2D_TO_3D = {"primary.stiffness": "primary.stiffness_z",
                  "primary.damping": "primary.damping_z",
                  "secondary.stiffness": "secondary.stiffness_z",
                  "secondary.damping": "secondary.damping_z",
                  "wheel_radius": "wheelset.radius"}


def vehicle_parameters3d(values: dict, vfmu, problems: list[str]) -> dict:
    """train.parameters for the 3D car: a 2D name (NAMES_2D_TO_3D) the vehicle FMU does not
    can set sets its 3D name; both given with different values is a problem naming both keys."""
    variables = vfmu.model_description.modelVariables if vfmu else []
    has = {v.name for v in variables}
    settable = {v.name for v in variables if getattr(v, "causality", "parameter") in
                ("parameter", "input")}  # (the 3D car computes its wheel_radius: not settable)
    out = dict(values)
    for two, three in NAMES_2D_TO_3D.items():
        if two not in values or two in settable or three not in has:
            continue  # (an FMU that takes the 2D name gets it as given)
        value = out.pop(two)
        if three in values and values[three] != value:
            problems.append(f"train.parameters.{two} = {value!r} and train.parameters.{three} = "
                            f"{values[three]!r}: the same value given twice, differently (in 3D "
                            f"{two!r} is {three!r}); give one of them")
        out.setdefault(three, value)
    return out


def vehicle_key_hint(problem: str, model: str) -> str:
    """A vehicle parameter the built-in car of `model` ("2d" or "3d") does not have: the
    problem, with the model whose car has it (and the name it has here, if any)."""
    head = "train.parameters."
    if not problem.startswith(head) or ": the FMU has no variable of that name" not in problem:
        return problem
    name = problem[len(head):].split(":", 1)[0]
    names2d, names3d = _car_parameter_names()
    if model == "2d" and name in names3d:
        here = {three: two for two, three in NAMES_2D_TO_3D.items()}.get(name)
        also = f"; the 2D car's is {here!r}" if here else ""
        return f"{problem} (it is a parameter of the 3D car, simulation.model = \"3d\"{also})"
    if model == "3d" and name in names2d:
        return f"{problem} (it is a parameter of the 2D car, simulation.model = \"2d\")"
    return problem


@lru_cache(maxsize=1)
def _car_parameter_names() -> tuple[frozenset, frozenset]:
    """The car parameter names of the built-in 2D and 3D vehicle FMUs (their parameter
    tables, tti_vehicle_params and tti_vehicle3d_params)."""
    import sys

    from .build import sources_root

    path = str(sources_root() / "vehicle")
    if path not in sys.path:
        sys.path.insert(0, path)
    import tti_vehicle3d_params
    import tti_vehicle_params

    return (frozenset(n for n, *_ in tti_vehicle_params.CAR_PARAMETERS),
            frozenset(n for n, *_ in tti_vehicle3d_params.CAR_PARAMETERS_3D))


def _lateral_key(problem: str) -> str:
    """A track FMU message about `lateral.<name>` as the scenario key track.lateral."<name>"."""
    import re

    if problem.startswith("track.parameters.lateral."):  # a name the track FMU does not have
        return "track.lateral." + problem[len("track.parameters.lateral."):]
    m = re.search(r"lateral\.([A-Za-z0-9_.]+) = (.*)$", problem, re.S)
    return f'track.lateral."{m.group(1)}" = {m.group(2).strip()}' if m else problem


def _contract(fmu, role: str, where: str, name_map) -> list[str]:
    """Contract v2 problems of an FMU (`cosim check --role vehicle3d|track3d`), once the
    contract tables are in cosim.interface."""
    from .check import check_model_description
    from .interface import ROLES

    if role not in ROLES:
        return []
    return [f"{where}: {p}" for p in check_model_description(fmu.model_description, role, name_map)]


def _wheelset_problems(fmu, per_car: int, where: str, name_map) -> list[str]:
    """The vehicle FMU must have the contract's variables of wheelsets 1..train.wheels, and no
    more wheelsets (one without contact would fall): problems naming the missing variables."""
    from .check import detect_slots, fmu_name
    from .interface import VEHICLE_3D

    names = {v.name for v in fmu.model_description.modelVariables}
    has = detect_slots(names, VEHICLE_3D, name_map)
    missing = [fmu_name(v.name, b, name_map) for v in VEHICLE_3D if v.required and "{i}" in v.name
               for b in v.bindings(per_car)]
    missing = [m for m in missing if m not in names]
    head = f"train.wheels = {per_car}: {where} has {has} wheelsets"
    if missing:
        hint = f"set train.wheels = {has}, or map the names in [train.map]"
        return [f"{head}; it lacks {', '.join(missing)} ({hint})"]
    if has > per_car:
        last = fmu_name("wheelset[{i}].x", has, name_map)
        return [f"{head} (up to {last}): each needs its contact, set train.wheels = {has}"]
    return []


def _has(fmu, name: str) -> bool:
    return any(v.name == name for v in fmu.model_description.modelVariables)


def _lateral_values(sc) -> dict:
    """The lateral track parameters (`track.lateral`) under their track3d FMU names."""
    return {f"lateral.{k}": v for k, v in sc["track"]["lateral"].items()}


class _RunView:
    """The scenario as the 2D helpers (`vehicle_values`, `_probe_track`) see it in 3D: the
    train parameters under the 3D names (None: as given), the lateral track parameters added."""

    def __init__(self, sc, train_parameters: dict | None, lateral: dict):
        self._sc, self._train, self._lateral = sc, train_parameters, lateral

    def __getattr__(self, name):
        return getattr(self._sc, name)

    def __getitem__(self, key):
        if key == "train" and self._train is not None:
            return {**self._sc["train"], "parameters": self._train}
        if key == "track":
            t = dict(self._sc["track"])
            # track.lateral over track.parameters, as instantiate3d sets them
            t["parameters"] = {**t["parameters"], **self._lateral}
            t["window"] = None  # 2D only: refused by the scenario check, not probed again
            return t
        return self._sc[key]


def instantiate3d(plan: Plan3D, stack: ExitStack):
    """The cars and the track, parameters set; freed by `stack`."""
    from .master import _open, _set, track_values, vehicle_values
    from .slave import Slave
    from .system import NameMap
    from .system3d import Car3D, System3D, Track3D

    sc = plan.scenario
    names = NameMap(sc["train"]["map"])
    vfmu, tfmu = _open(plan.vehicle_fmu, sc.limits), _open(plan.track_fmu, sc.limits)
    cars = []
    for c in range(sc["train"]["cars"]):
        slave = stack.enter_context(Slave(vfmu, f"car{c + 1}"))
        _set(slave, vehicle_values(_RunView(sc, plan.vehicle_parameters, {}), names, c,
                                   plan.x_start), "train.parameters")
        w = sc["train"]["wheels"]  # wheelsets per car
        cars.append(Car3D(f"car{c + 1}", slave, np.arange(w * c, w * (c + 1)), names))
    tslave = stack.enter_context(Slave(tfmu, "track"))
    _set(tslave, {**track_values(sc), **_lateral_values(sc)}, "track.parameters")
    return System3D(cars, Track3D(tslave, plan.n_wheelsets, plan.monitor_names))


def run3d(plan: Plan3D, out_dir: Path, progress: bool, write: bool, stop) -> Outcome:
    """Run a 3D plan; write results (also after a failure); return the outcome."""
    from .coupling3d import Interaction3D, make_scheme3d
    from .execution import Limits, run_loop
    from .execution3d import check_state3d, initialize3d
    from .master import Outcome, _progress
    from .results import CsvStream, write_results
    from .system3d import Recorder3D

    sc = plan.scenario
    sim = sc["simulation"]
    with ExitStack() as stack:
        system = instantiate3d(plan, stack)
        stack.callback(system.free)
        plan.law.labels = system.labels
        io = Interaction3D(system, plan.law, _faded_lateral(plan.irregularity, sim["run_in"]),
                           sc["train"]["speed"], np.zeros(plan.n_wheelsets))
        limits = Limits(sim["max_force"], sim["max_displacement"])
        now = initialize3d(io, sim["start"] == "static")
        static = {}
        P = system.static_loads()
        if P is not None:
            for car in system.cars:
                for i, w in enumerate(car.wheelsets, 1):
                    for s, side in enumerate(("left", "right")):
                        static[f"{car.name}.wheel[{i}].{side}"] = float(P[w, s])
        P_ref = float(np.mean(list(static.values()))) if static else 1e5
        opts = dict(tolerance=sim["tolerance"], force_scale=P_ref,
                    max_iterations=sim["max_iterations"])
        scheme = make_scheme3d(plan.scheme, **opts)
        rec = Recorder3D(system, plan.n_steps // sim["record_every"] + 1, sim["record_every"])
        stream = CsvStream(out_dir, rec) if write else None
        observers = [rec] + ([stream] if stream else []) + [stop]
        bar = _progress(plan.n_steps, sim["dt"]) if progress else None
        error = None
        t0 = _time.perf_counter()
        try:
            run_loop(io, scheme, now, sim["dt"], plan.n_steps, observers, limits,
                     progress=bar.update_to if bar else None, check=check_state3d)
        except CosimError as e:
            error = e
        except KeyboardInterrupt:
            error = RunStopped("interrupted by the user", reason="interrupted")
        finally:
            if bar:
                bar.close()
        wall = _time.perf_counter() - t0
    from .summary3d import summarize3d

    summary = summarize3d(plan, rec, scheme, static, wall, now.static, error)
    files = []
    if write:
        from .plots3d import write_plots3d

        def extras(out):
            return write_plots3d(out, rec, summary) if sc["output"]["plots"] and rec.count > 1 else []

        files = write_results(out_dir, rec, summary, hdf5=sc["output"]["hdf5"], stream=stream,
                              extra=extras)
        if error is None and not summary["completed"]:
            error = RunStopped(summary["error"], reason=summary["reason"])
    return Outcome(rec, summary, files, error)


def _faded_lateral(irr, run_in: float):
    """The lateral irregularity faded in over the first `run_in` metres each wheelset rolls:
    the vehicle starts centred (contract v2 has no lateral start position), so a lateral
    offset at the start would hit it at once."""
    if run_in <= 0:
        return irr

    def f(x, s):
        eta, lat = irr(x, s)
        s = np.asarray(s)
        if s.min() >= run_in:  # faded in: the factor is 1 (most of the run)
            return eta, lat
        return eta, lat * np.clip(s / run_in, 0.0, 1.0)[:, None]
    return f

