"""Scenario files: TOML, checked against one schema that also generates docs/scenario.md.

`load_scenario(path)` returns a `Scenario` (plain nested dicts with defaults filled in, plus
the contact law and irregularity objects built from their tables) or raises a
`ScenarioError` listing every problem with its key path and the rule it breaks.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from string import Formatter

from .errors import ParameterError, ScenarioError
from .files import MAX_SCENARIO_BYTES, check_input, read_input
from .limits import TABLE as LIMITS
from .limits import SizeLimits, check_sizes
from .schema import (INVALID, REQUIRED, Array, Choice, Either, Flag, Integer, Key, Number, Pair,
                     Report, Rule, Scalar, Table, Tables, Text, Type, at_least_one, between, ge,
                     join, le, markdown, non_negative, positive)
from .track_bounds import mesh_problems, preset_problems, section_problems

SCHEMES = ("lagged", "gauss-seidel", "iterative", "exact")
MODELS = ("2d", "3d")
SCHEMES_3D = ("iterative", "exact")  # the one-pass schemes have no 3D counterpart
VEHICLES = ("CRH3", "CRH2")


def _k(name, type_, default, unit, doc, *rules, choices=()) -> Key:
    """A scenario key; `type_` float/int/str/bool/dict/list or a schema Type."""
    if choices:
        t = Choice(tuple(choices))
    elif isinstance(type_, Type):
        t = type_
    else:
        t = {float: lambda: Number(unit, rules), int: lambda: Integer(rules),
             str: lambda: Text(), bool: lambda: Flag()}[type_]()
    return Key(name, t, default, unit, doc)


def _placeholders(text: str) -> str | None:
    """A name pattern may use only the `{i}` placeholder (wheel number)."""
    try:
        fields = [(f, spec, conv) for _, f, spec, conv in Formatter().parse(text) if f is not None]
    except ValueError as e:
        return f"is not a valid name pattern ({e}; write a literal brace as {{{{ or }}}})"
    bad = [f for f, _, _ in fields if f != "i"]
    if bad or any(spec or conv for _, spec, conv in fields):
        return "may use only the placeholder {i} (the wheel number)" + (
            f", not {{{bad[0]}}}" if bad else "")
    return None


class _Pattern(Text):
    """A name pattern (train.map values)."""

    def check(self, value, path, report, ctx=None):
        v = super().check(value, path, report, ctx)
        if v is not INVALID and (rule := _placeholders(v)):
            return report.bad(path, v, rule)
        return v


class Deferred(Type):
    """A table checked later by its own builder (it needs the FMUs: contact law, irregularity).

    table: a function returning that builder's schema Table (imported late: the builders
    import more than a scenario check needs).
    """

    name = "a table"

    def __init__(self, table):
        self.table = table

    def check(self, value, path, report, ctx=None):
        return value if isinstance(value, dict) else report.bad(path, value, "must be a table")


class Nested(Type):
    """Numbers, strings, true/false, and arrays and tables of them: a value another component
    checks in depth (the track FMU checks a layout section's parameters); here only that every
    number is finite and every item is one of those types."""

    name = "a value"

    def check(self, value, path, report, ctx=None):
        stack, ok = [(value, path)], True
        while stack:
            v, p = stack.pop()
            if isinstance(v, dict):
                stack.extend((w, f"{p}.{k}") for k, w in v.items())
            elif isinstance(v, list):
                stack.extend((w, f"{p}[{i}]") for i, w in enumerate(v))
            elif isinstance(v, float) and not math.isfinite(v):
                report.bad(p, v, "must be finite")
                ok = False
            elif not isinstance(v, (bool, int, float, str)):
                report.bad(p, v, "must be a number, a string, true/false, an array or a table")
                ok = False
        return value if ok else INVALID


PARAMETERS = Table(extra=Scalar())  # FMU variable name -> value; the FMU checks name and value
# One section of the track along x; the kind's own keys are checked by the track FMU
# (docs/structures.md lists them).
SECTION = Table([
    Key("kind", Text(non_empty=True), REQUIRED, "", "substructure kind: rigid, slab, ballast, "
        "double_block, bridge, continuum, transition (docs/structures.md)"),
    Key("x", Pair("m"), REQUIRED, "m", "[x0, x1]: where the section lies; sections follow each "
        "other from x = 0 without gaps"),
    Key("name", Text(), None, "", "label in plots and messages"),
    Key("elements_per_bay", Integer((at_least_one,)), None, "", "rail elements per fastener bay "
        "(default 2)"),
    Key("fastener", Table(extra=Nested()), None, "", "`stiffness` [N/m], `damping` [N.s/m], "
        "`spacing` [m] per rail seat (default: the kind's fastener); stiffness in [6e4, 6e10] "
        "N/m, spacing / elements_per_bay at least 1 cm (src/cosim/track_bounds.py)"),
], extra=Nested())  # + the kind's own keys, checked by the track FMU (docs/structures.md)
SETTLEMENT = Table([
    Key("shape", Choice(("linear", "cosine", "points")), None, "", "profile shape (default "
        "cosine; points when points or file is given)"),
    Key("x", Pair("m"), None, "m", "[x0, x1]: where the settlement changes (linear, cosine: "
        "required with value)"),
    Key("value", Array(Number("m"), max_len=2, min_len=2), None, "m", "[s0, s1]: settlement at "
        "x0 and x1, downward positive (constant beyond; required with x)"),
    Key("points", Array(Array(Number(), max_len=2, min_len=2)), None, "m", "[[x, s], ...] for "
        "shape = points (linear between, constant beyond); not with file, x or value"),
    Key("file", Text(non_empty=True), None, "", "CSV of the settlement profile: columns x [m] "
        "and s [m] (downward positive), a header line allowed; relative to the scenario file "
        "(then shape = \"points\"); a regular file of at most 64 MiB; not with points, x or value"),
    Key("at", Choice(("base", "surface")), None, "", "base: the ground moves (every connection "
        "to it); surface: the tensionless supports on the subgrade surface open by s (default "
        "base)"),
], checks=(lambda c: _settlement(c),))
MONITOR = Either((Number("m"), Table([
    Key("x", Number("m"), REQUIRED, "m", "position along the track"),
    Key("depth", Number("m", (non_negative,)), None, "m", "depth below the top of a continuum "
        "section: its stresses are recorded too"),
    Key("layer", Choice(("rail", "slab", "base", "subgrade", "girder")), None, "", "record this "
        "layer's z, v, a and the force in the springs below it (docs/structures.md)"),
])), "must be a position x [m] or a table {x = ..., depth = ...} or {x = ..., layer = ...}",
    name="a number or a table")
WINDOW_MARGIN_WARN = 20.0  # m: 0.34 % wheel-force error there, ~1 % at 0 m (docs/window.md)
WINDOW = Table([
    Key("length", Number("m", (positive,)), REQUIRED, "m", "window length: at least the "
        "train's length (first to last wheel) + 2 x margin + 2 m; at or above the track's "
        "length the whole track is integrated"),
    Key("margin", Number("m", (non_negative,), (Rule(
        lambda v: v >= WINDOW_MARGIN_WARN, f"is below {WINDOW_MARGIN_WARN:g} m: the wheel forces "
        "differ from a whole-line run by more than 0.3 % of the peak (about 1 % at 0 m; 40 m: "
        "0.075 %, docs/window.md)"),)), 40.0, "m", "every wheel stays at least this "
        "far from the window's ends (40 m: wheel forces within 0.1 % of the peak of a whole-line "
        f"run on slab track, docs/window.md); below {WINDOW_MARGIN_WARN:g} m a warning"),
])
NAME_MAP = Table(extra=_Pattern(non_empty=True), key_check=_placeholders)

SIMULATION = Table([
    _k("model", str, "2d", "", "the model: `2d` (one rail, vertical) or `3d` (35-DOF car on two "
       "rails, wheel–rail geometry and creep: docs/3d.md); every 2D key keeps its meaning in 3D",
       choices=MODELS),
    _k("dt", float, 1e-4, "s", "macro (communication) step; both FMUs step with it", positive,
       ge(1e-7)),
    _k("end_time", float, None, "s", "simulated time; default: the time the leading wheel "
       "needs to run `distance`", positive),
    _k("distance", float, None, "m", "distance run by the train (used when end_time is "
       "not given); default: as far as the track allows with `track.margin` at both ends",
       positive),
    _k("scheme", str, "exact", "", "coupling scheme: exact (one track step with the track's "
       "own compliance; a track that cannot give it, e.g. with tensionless supports, runs "
       "iterative), iterative, gauss-seidel, lagged (docs/coupling.md)", choices=SCHEMES),
    _k("tolerance", float, 1e-5, "1", "iterative scheme: converged when every wheel force "
       "changes by less than tolerance x static wheel load", positive, ge(1e-12)),
    _k("max_iterations", int, 30, "", "iterative scheme: iterations per step before giving "
       "up with an error", at_least_one, le(1000)),
    _k("relaxation", float, 1.0, "1", "iterative scheme: factor on the Newton update "
       "(1 = plain Newton)", between(0.01, 1.0)),
    _k("start", str, "static", "", "initial state: `static` (equilibrium under the static "
       "wheel loads, the track's static field moving with the train) or `run-in` (start "
       "unloaded, irregularity ramped in over `run_in`)",
       choices=("static", "run-in")),
    _k("run_in", float, 10.0, "m", "run-in distance (start = run-in, or a vehicle without "
       "z_init); excluded from the summary; 3d: the lateral irregularity is faded in over it "
       "(the car starts centred)", non_negative),
    _k("record_every", int, 1, "", "record every n-th macro step", at_least_one),
    _k("max_force", float, 2e6, "N", "a wheel force above this is treated as divergence",
       positive, ge(1e4)),
    _k("max_displacement", float, 0.05, "m", "a wheel or rail displacement above this (plus "
       "the largest imposed settlement) is treated as divergence", positive, ge(1e-4)),
    _k("max_ringing", float, 0.25, "1", "a wheel force oscillating at the Nyquist frequency "
       "1/(2 dt) with more than this x its static load (over 32 steps) is a coupling "
       "instability: the run stops (0 = no check)", non_negative),
    _k("max_contact_losses", int, 5, "", "a wheel losing contact more often than this in "
       "each of two 10 ms windows in a row is a coupling instability (contact chatter): the "
       "run stops (0 = no check)", ge(0)),
])
TRAIN = Table([
    _k("vehicle", str, "CRH3", "", "parameter set of the built-in vehicle FMU "
       "(CRH3, CRH2); ignored when `fmu` is given"),
    _k("fmu", str, None, "", "path to a third-party vehicle FMU (relative to the scenario "
       "file); needs `map` unless it uses the contract names"),
    _k("cars", int, 1, "", "number of cars (instances of the vehicle FMU)", at_least_one),
    _k("car_spacing", float, 25.0, "m", "distance between wheel 1 of neighbouring cars",
       positive),
    _k("speed", float, 97.2222222, "m/s", "running speed (350 km/h = 97.22 m/s)",
       non_negative),
    _k("x_start", float, None, "m", "position of the leading wheel at t = 0; default: "
       "`track.margin` + the train's length (+ `simulation.run_in` for a run-in start)",
       non_negative),
    _k("wheels", int, 4, "", "wheelsets per car: the wheels on the one rail of the 2D half "
       "model, the `wheelset[i]` of a 3D car; the vehicle FMU's own count (4 for the built-in "
       "cars, a third-party FMU's may differ)", at_least_one),
    _k("force_scale", float, 1.0, "1", "third-party FMU: its force input = force_scale x "
       "the per-wheel contact force (2 for a per-wheelset model on the one-rail track)",
       positive),
    _k("parameters", PARAMETERS, {}, "", "vehicle FMU parameters by name, e.g. "
       "`\"carbody.mass\" = 40000.0` (SI; masses and inertias of one body, primary suspension "
       "per axle box, secondary per bogie side: fmus/vehicle/README.md)"),
    _k("map", NAME_MAP, {}, "", "third-party FMU: contract name pattern -> FMU name pattern, "
       "`{i}` = wheel number, e.g. `\"wheel[{i}].F\" = \"F_contact_{i}\"`"),
])
TRACK = Table([
    _k("preset", str, "slab", "", "track type", choices=("slab", "ballast", "rigid")),
    _k("length", float, 200.0, "m", "modelled track length (from x = 0)", positive),
    _k("margin", float, 15.0, "m", "every wheel stays at least this far from the track "
       "ends (end effects of the finite track)", non_negative),
    _k("elements_per_bay", int, 2, "", "rail elements per fastener bay", at_least_one),
    _k("parameters", PARAMETERS, {}, "", "track FMU parameters by name, e.g. "
       "`\"fastener.stiffness\" = 6.0e7` (SI, per rail)"),
    _k("monitors", Array(MONITOR), [], "m", "monitor points: positions x [m] (rail/slab "
       "response, fastener force, girder on a bridge) or tables {x, depth} (also the "
       "continuum stresses at that depth) or {x, layer} (layer = rail, slab, base, subgrade or "
       "girder: its z, v, a and the force below it; docs/scenario.md#monitor-layers)"),
    Key("section", Tables(SECTION), None, "", "the track along x, one entry per section "
        "(`[[track.section]]`); replaces `preset`, `length` and `elements_per_bay`"),
    _k("gravity", bool, False, "", "self-weight of the track and structures (with sections): "
       "in stresses, support preloads and forces; displacements from `z_from`"),
    _k("z_from", str, "as-built", "", "with gravity, displacements are measured from the "
       "as-built state (the structure under its own weight, on which the track is laid and "
       "adjusted) or from the weightless geometry", choices=("as-built", "weightless")),
    Key("settlement", SETTLEMENT, None, "", "imposed settlement of the ground: shape (linear, "
        "cosine or points), x = [x0, x1], value = [s0, s1] (m, down), points = [[x, s], ...] or "
        "file, at (base or surface); docs/structures.md"),
    Key("window", WINDOW, None, "", "moving track window: only the track within `length` "
        "around the train is integrated (cost per step independent of the line's length); "
        "docs/window.md"),
    _k("fmu", str, None, "", "path to another track FMU (default: the built-in one)"),
    _k("lateral", PARAMETERS, {}, "", "3d: lateral and torsional parameters of the two-rail "
       "track FMU by name, e.g. `\"fastener.stiffness\" = 2.94e7` (set as `lateral.<name>`; "
       "fmus/track/README.md lists them and their defaults)"),
], checks=(lambda c: _track_layout(c),))
WHEELRAIL = Table([
    _k("wheel", str, "s1002", "", "wheel profile: `s1002` (EN 13715) or `cone` (`conicity`)",
       choices=("s1002", "cone")),
    _k("rail", str, "uic60", "", "rail profile: `uic60` (60E1) or `arc` (one crown arc of "
       "`crown_radius`, no gauge face: the gauge is then between the heads' centrelines)",
       choices=("uic60", "arc")),
    _k("conicity", float, None, "1", "cone: its conicity λ (0.025 = 1:40)", positive,
       Rule(lambda v: v < 0.5, "must be < 0.5")),
    _k("crown_radius", float, None, "m", "arc: the crown radius (more than the 36 mm half width "
       "of the head)", positive, Rule(lambda v: v > 0.036, "must be > 0.036 (the head's half width)")),
    _k("mu", float, 0.3, "1", "wheel–rail friction coefficient (Shen–Hedrick–Elkins limit μN)",
       positive, le(1.0)),
    _k("gauge", float, 1.435, "m", "track gauge (uic60: between the gauge faces 14 mm below the "
       "head tops; arc: between the head centrelines)", positive, between(1.0, 1.7)),
    _k("flange_back_spacing", float, 1.360, "m", "between the wheels' flange backs (tape circles "
       "70 mm outside them)", positive, between(1.0, 1.7)),
    _k("cant", float, 0.025, "1", "rail inclination (1/40 = 0.025; 0 upright)", non_negative,
       le(0.1)),
    _k("table_range", float, 0.012, "m", "the contact table covers lateral shifts of a wheel on "
       "its rail within ± this; a wheel beyond it stops the run (flange climb)", positive,
       le(0.05)),
    _k("table_step", float, 1e-4, "m", "contact table resolution", positive, between(1e-5, 1e-3)),
    _k("young", float, 2.1e11, "Pa", "Young's modulus of wheel and rail steel", positive),
    _k("poisson", float, 0.3, "1", "Poisson's ratio of wheel and rail steel (Hertz, Kalker)",
       between(0.0, 0.49)),
], checks=(lambda c: _wheelrail(c),))
OUTPUT = Table([
    _k("directory", Text(non_empty=True), "results", "", "results directory (the CLI's -o "
       "overrides it)"),
    _k("plots", bool, True, "", "write plots/*.png"),
    _k("hdf5", bool, True, "", "write timeseries.h5 (self-describing, with units)"),
    _k("filter_cutoff", float, 20.0, "Hz", "summary: wheel-force indices also from forces "
       "low-pass filtered at this frequency (raw peaks include the ~50 Hz P2 resonance)",
       positive, ge(0.1)),
    _k("evaluate", Pair("m"), None, "m", "summary window [x0, x1]: positions of the leading "
       "wheel between which the indices are evaluated; default: the whole run after the "
       "start's settling distance (the summary reports the window used)"),
    _k("bands", Array(Pair("Hz")), [], "Hz", "summary: frequency bands [[lo, hi], ...] in which "
       "each monitor channel's max abs(x), RMS and quantile are also given (zero-phase Butterworth "
       "band-pass; lo = 0: low-pass; docs/validation.md)"),
    _k("quantile", float, 0.99, "1", "summary: the quantile of abs(x) given for each monitor "
       "channel, raw and per band (0.99: exceeded 1 % of the time)",
       between(0.5, 0.9999)),
    _k("checkpoint_every", float, None, "s", "write DIR/checkpoint.npz every this many "
       "simulated seconds (SIGINT/SIGTERM always write one); `cosim run --resume` continues "
       "from it", positive),
])
# Tables handed whole to their own builders (see docs/contact.md, docs/irregularities.md).
DELEGATED = ("contact", "irregularity")


def _track_layout(c) -> None:
    """Monitors as tables {x, depth}; with sections: the track is as long as they reach, and
    the single-preset keys are not given (each section has its own)."""
    c.values["monitors"] = [m if isinstance(m, dict) else {"x": m, "depth": None, "layer": None}
                            for m in c["monitors"]]
    sections = c["section"]
    if sections is None:
        if c.ok("preset"):
            _monitor_layers(c, lambda x: (None, c["preset"], None))
        # these describe structures: a single preset has none of them
        for name, default in (("gravity", False), ("settlement", None), ("z_from", "as-built")):
            if c.ok(name) and c[name] not in (default, {}):
                c.fail_key(name, "needs [[track.section]] (give the preset as one section, e.g. "
                           "kind = \"slab\", x = [0.0, 200.0])")
        if c.ok("preset", "parameters"):
            c.report.problems += preset_problems(c["preset"], c["parameters"])
        for i, m in enumerate(c["monitors"]):
            if m["depth"] is not None:
                c.report.bad(f"{c.path}.monitors[{i}].depth", m["depth"], "a depth is for "
                             "continuum sections (needs [[track.section]] with kind continuum or "
                             "transition)")
        return
    if not sections:
        c.fail_key("section", "an empty array: give at least one [[track.section]] or leave it out")
        c.values["section"] = None
        return
    # an entry that is not a table is reported and left out (the others still reach the FMU)
    c.values["section"] = [t for _, t, _ in sections if t is not INVALID] or None
    if not all(ok for _, _, ok in sections):
        return
    for name in ("preset", "elements_per_bay"):
        if name in c.given:
            c.fail_key(name, "not used with [[track.section]]: each section has its own kind "
                       "and elements_per_bay")
    for i, sec in enumerate(c.values["section"]):
        c.report.problems += section_problems(sec, f"{c.path}.section[{i}]")
    end = c.values["section"][-1]["x"][1]
    from .layout import CONTINUUM_KINDS, SectionSpan, section_at

    spans = [SectionSpan(i, t["kind"], *t["x"]) for i, t in enumerate(c.values["section"])]

    def where(x):
        here = section_at(spans, x)
        return (None, None, None) if here is None else \
            (here.index, here.kind, c.values["section"][here.index])

    _monitor_layers(c, where)
    for i, m in enumerate(c["monitors"]):
        here = section_at(spans, m["x"])
        if m["depth"] is not None and here is not None and here.kind not in CONTINUUM_KINDS:
            c.report.bad(f"{c.path}.monitors[{i}].depth", m["depth"], f"at x = {m['x']:g} m the "
                         f"track is section[{here.index}] ({here.kind}); stresses at a depth need "
                         f"a {' or '.join(CONTINUUM_KINDS)} section")
    if c["settlement"] is not None and not c["gravity"]:
        c.report.warnings.append(f"{join(c.path, 'settlement')}: without track.gravity: "
                                 "supports that lift off need the self-weight's preload (set "
                                 "gravity = true)")
    if "length" not in c.given:
        c.values["length"] = end
    elif abs(c["length"] - end) > 1e-9 * max(1.0, end):
        c.fail("length", c["length"], f"must equal the end of the last section ({end:g} m), or "
               "be left out")


def _monitor_layers(c, where) -> None:
    """A monitor's layer must be one the track has at its x (where(x): section index or None,
    kind, section table)."""
    from .layout import KIND_LAYERS, kind_layers

    for i, m in enumerate(c["monitors"]):
        if m.get("layer") is None:
            continue
        index, kind, table = where(m["x"])
        if kind not in KIND_LAYERS:
            continue  # off the track or an unknown kind: reported by their own checks
        has = kind_layers(kind, table)
        if m["layer"] not in has:
            at = f"section[{index}] ({kind})" if index is not None else f"preset {kind!r}"
            kinds = [k for k, layers in KIND_LAYERS.items() if m["layer"] in layers]
            c.report.bad(f"{c.path}.monitors[{i}].layer", m["layer"], f"at x = {m['x']:g} m the "
                         f"track is {at}, which has the layers {', '.join(has)}; "
                         f"{m['layer']!r} is a layer of {', '.join(kinds)}"
                         + (" (a continuum: if its layer stack has it, docs/structures.md)"
                            if kind in ("continuum", "transition") else ""))


# A cone's conicity or an arc's radius stands in for a missing or bad one (reported) so that
# the later stages (the contact table, the FMU probes) still run and report their problems.
_STAND_IN = {"conicity": 0.025, "crown_radius": 0.3}


def _wheelrail(c) -> None:
    """A cone needs its conicity, an arc its crown radius; neither is used otherwise."""
    for key, profile, value in (("conicity", "wheel", "cone"), ("crown_radius", "rail", "arc")):
        if not c.ok(profile):
            continue
        if c[profile] == value and c[key] is None:
            if c.ok(key):  # a bad value was reported by its own rule
                c.fail_key(key, f"needed for {profile} = {value!r}")
            c.values[key] = _STAND_IN[key]
        elif c[profile] != value and c[key] is not None:
            c.fail_key(key, f"only used with {profile} = {value!r}")


def _settlement(c) -> None:
    """One profile: x and value (linear, cosine), or points, or file (points); nothing unused."""
    # written, and not None (the Python API's "not given"); a bad value counts as written
    given = {k for k in ("x", "value", "points", "file")
             if k in c.given and (c[k] is not None or k in c.bad)}
    table = given & {"points", "file"}
    if table == {"points", "file"}:
        c.fail_key("file", "give points or file, not both (the file would replace the points)")
    shape = c["shape"] if c.ok("shape") else None
    if table:
        if shape in ("linear", "cosine"):
            c.fail("shape", shape, f"{' and '.join(sorted(table))} need{'s' if len(table) == 1 else ''} shape = \"points\" (or no "
                   "shape): a linear or cosine profile is given by x and value")
        for k in sorted(given & {"x", "value"}):
            c.fail_key(k, f"not used with {' and '.join(sorted(table))} (the profile is the "
                       "table of points)")
        c.values["shape"] = "points"
        return
    if shape == "points":
        c.fail_key("points", "needed for shape = \"points\" (or give file)")
        return
    for k, what in (("x", "where the settlement changes, [x0, x1] in m"),
                    ("value", "the settlement at x0 and x1, [s0, s1] in m")):
        if k not in given:
            c.fail_key(k, f"needed for shape = {shape or 'cosine'!r}: {what} (or give points "
                       "or file)")


def _consistency(c) -> None:
    """Rules across keys that do not need the FMUs (train inside the track, step size)."""
    report = c.report
    sim, train, track = c["simulation"], c["train"], c["track"]
    length = track["length"]
    for i, m in enumerate(track["monitors"]):
        if not 0 <= m["x"] <= length:
            report.bad(f"track.monitors[{i}]", m["x"], f"must lie on the track [0, {length}] m")
    if sim["end_time"] is not None and sim["distance"] is not None:
        report.key("simulation.end_time and simulation.distance", "give one of them, not both")
    if sim["dt"] > 1e-3:
        report.bad("simulation.dt", sim["dt"], "must be <= 1e-3 s (wheel-rail contact "
                   "dynamics need steps well below 1 ms; typically 1e-4 s)")
    if c["output"]["filter_cutoff"] >= 0.5 / sim["dt"]:
        report.warn("output.filter_cutoff", c["output"]["filter_cutoff"], "is at or above the "
                    f"Nyquist frequency 1/(2 dt) = {0.5 / sim['dt']:g} Hz: nothing is filtered")
    # the bands are evaluated on the recorded samples: every record_every-th step
    recorded_nyquist = 0.5 / (sim["dt"] * sim["record_every"])
    for i, (lo, hi) in enumerate(c["output"]["bands"]):
        if lo < 0 or hi > recorded_nyquist:
            report.bad(f"output.bands[{i}]", [lo, hi], "must lie within [0, Nyquist frequency "
                       f"of the record 1/(2 dt record_every) = {recorded_nyquist:g} Hz]")
    if train["fmu"] is None and train["force_scale"] != 1.0:
        report.key("train.force_scale", "only for a third-party vehicle FMU (train.fmu)")
    if sim["model"] == "2d":
        wheelrail_defaults = WHEELRAIL.check({}, "wheelrail", Report())
        for section, key, given in (("wheelrail", "", c["wheelrail"] != wheelrail_defaults),
                                    ("track", "lateral", bool(track["lateral"]))):
            if given:
                report.key(f"{section}{'.' + key if key else ''}", "only used by the 3D model "
                           "(set simulation.model = \"3d\")")
    else:
        if sim["scheme"] not in SCHEMES_3D:
            report.bad("simulation.scheme", sim["scheme"], "the 3D model runs 'exact' or "
                       "'iterative' (the one-pass schemes are explicit in the stiff contact)")
        if track["window"] is not None:
            report.key("track.window", "the moving track window is 2D only: the track3d FMU "
                       "integrates the whole line (docs/window.md)")
        # [contact] sets the 3D law's normal stiffness: the 3D plan checks it (master3d.normal_G)
        if c["output"]["checkpoint_every"] is not None:
            report.warn("output.checkpoint_every", c["output"]["checkpoint_every"], "no checkpoint "
                        "is written: 3D runs do not support checkpoints yet (docs/3d.md)")
    if train["fmu"] is None and train["vehicle"] not in VEHICLES:
        report.bad("train.vehicle", train["vehicle"], f"must be one of {', '.join(VEHICLES)}")


def _late(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(f"cosim.{module}"), name)


SCHEMA = Table([
    Key("simulation", SIMULATION, {}),
    Key("train", TRAIN, {}),
    Key("track", TRACK, {}),
    Key("output", OUTPUT, {}),
    Key("limits", LIMITS, {}),
    Key("wheelrail", WHEELRAIL, {}),
    Key("contact", Deferred(lambda: _late("contact", "TABLE")), {}),
    Key("irregularity", Deferred(lambda: _late("irregularity.spec", "TABLE")), {}),
], checks=(_consistency,), noun="section")


@dataclass
class Scenario:
    """A checked scenario: `data[section][key]` with defaults filled in."""

    data: dict
    source: str = "<default>"
    base_dir: Path = field(default_factory=Path.cwd)
    contact_spec: dict = field(default_factory=dict)
    irregularity_spec: dict = field(default_factory=dict)
    missing: set = field(default_factory=set)  # sections whose FMU file is missing
    warnings: list = field(default_factory=list)  # plausibility warnings naming the key
    limits: SizeLimits = field(default_factory=SizeLimits.from_table)
    too_big: bool = False  # a size bound is broken: nothing may be built for it

    def __getitem__(self, section: str) -> dict:
        return self.data[section]

    def path(self, value: str) -> Path:
        """A file named in the scenario, relative to the scenario file."""
        p = Path(value).expanduser()
        return p if p.is_absolute() else self.base_dir / p


def check_tables(raw: dict, report: Report | None = None) -> tuple[dict, list[str]]:
    """Schema check: fill defaults, collect every problem (unknown key, type, rule)."""
    report = report or Report()
    data = SCHEMA.check(raw, "", report)
    if data is INVALID:
        data = SCHEMA.check({}, "", Report())
    return data, report.problems


def read_toml(path: str | Path | None) -> tuple[dict, str, Path]:
    """(tables, source name, base directory) of a scenario file (None = the embedded default)."""
    if path is None:
        text = resources.files("cosim").joinpath("data/default.toml").read_text()
        return tomllib.loads(text), "<default scenario>", Path.cwd()
    p = Path(path)
    try:  # a FIFO or /dev/zero would block or never end: refused unread
        data = read_input(p, "scenario file", MAX_SCENARIO_BYTES)
    except ParameterError as e:
        raise ScenarioError([f"cannot read the scenario file: {e.rule}" + (
            " (a scenario is a short text file)" if "bytes" in e.rule else "")], str(p)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        hint = " (it looks like UTF-16: save it as UTF-8)" if data[:2] in (b"\xff\xfe", b"\xfe\xff") \
            else " (a binary file, or text in another encoding: save it as UTF-8)"
        raise ScenarioError([f"not UTF-8 text: byte {e.start} is 0x{data[e.start]:02x}{hint}"],
                            str(p)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"not valid TOML: {e}"], str(p)) from None
    except RecursionError:
        raise ScenarioError(["not valid TOML: nested too deeply"], str(p)) from None
    return raw, str(p), p.resolve().parent


def load_scenario(path: str | Path | None = None, overrides: dict | None = None,
                  problems: list[str] | None = None) -> Scenario:
    """Read and check a scenario file (None = the embedded default scenario).

    overrides: nested tables ({"simulation": {"dt": 5e-5}}) or `--set` items
        ("irregularity.random[0].seed=3", see `cosim.overrides`), merged into the file's
        tables (a table value merges into the table, it does not replace it).
    With a `problems` list, schema problems are appended there (and the returned scenario has
    defaults in place of the bad values) so that later checks can add theirs; without it they
    raise ScenarioError at once.
    """
    raw, source, base = read_toml(path)
    found: list[str] = [] if problems is None else problems
    if overrides:
        from .overrides import apply_overrides

        raw = apply_overrides(raw, overrides, found)
    sc = check_scenario(raw, source, base, found)
    if problems is None and found:
        raise ScenarioError(found, source)
    return sc


def check_scenario(raw: dict, source: str = "<scenario>", base_dir: Path | None = None,
                   problems: list[str] | None = None) -> Scenario:
    """Check parsed tables; raise ScenarioError with every problem found (see load_scenario)."""
    collect = problems is not None
    problems = problems if collect else []
    report = Report(problems)
    data, _ = check_tables(raw, report)
    sc = Scenario(data, source, base_dir or Path.cwd(),
                  contact_spec=data["contact"], irregularity_spec=data["irregularity"],
                  warnings=report.warnings, limits=SizeLimits.from_table(data["limits"]))
    n0 = len(problems)
    check_sizes(data, sc.limits, problems)
    problems += mesh_problems(data["track"])
    sc.too_big = len(problems) > n0  # nothing may be built for it
    for section in ("train", "track"):
        value = data[section]["fmu"]
        if value is None:
            continue
        try:  # a regular file within limits.fmu_bytes (a zip is at most its contents' size)
            check_input(sc.path(value), f"{section}.fmu", sc.limits.fmu_bytes,
                        f"limits.fmu_bytes = {sc.limits.fmu_bytes}")
        except ParameterError as e:
            found = "file not found" if e.rule == "does not exist" else e.rule
            problems.append(f"{section}.fmu = {value!r}: {found} (looked for {sc.path(value)})")
            sc.missing.add(section)
    if problems and not collect:
        raise ScenarioError(problems, source)
    return sc


def schema_markdown() -> str:
    """The key tables of docs/scenario.md, generated from SCHEMA (a test keeps them in sync)."""
    return markdown(SCHEMA, skip=DELEGATED)
