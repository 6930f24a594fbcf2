"""Build an IrregularitySet from the scenario's [irregularity] table, listing every problem.

TOML shape (every key, unit and default: docs/irregularities.md):

    [[irregularity.random]]        spectrum, components, seed, wavelength = [min, max],
                                   x_range, dx, method, scale, taper
    [[irregularity.harmonic]]      component, wavelength, amplitude, phase, x_range
    [[irregularity.dip]]           position, length, depth
    [[irregularity.welded_joint]]  position, depth, length, short_length, short_depth
    [[irregularity.joint]]         position, depth, angle, angle_after, step
    [[irregularity.measured]]      file, position_column, elevation_column, scale,
                                   x_offset, convention, dx
    [[irregularity.measured3d]]    file, components, scale, x_offset, convention, dx
    [[irregularity.wheel_flat]]    wheel, length, depth, shape, phase
    [[irregularity.out_of_round]]  wheel, order, amplitude, phase
    [[irregularity.roughness]]     file, wavelength_unit, wavelength, offset, join, seed,
                                   x_range, dx, contact_filter, patch_length, wheel_load
    [[irregularity.wheel_roughness]]  wheel, file, wavelength_unit, wavelength, offset, seed,
                                   contact_filter, patch_length, wheel_load

Each kind is an array of tables (a single table is accepted too), declared once below with
the schema engine (`cosim.schema`). Problems are "key.path = value: rule", e.g.
"irregularity.random[0].spectrum = 'x': must be one of german-low, german-high,
fra-1..fra-6, chinese-ballastless".

The model (`model = "2d"` or `"3d"`) decides what is built: an IrregularitySet (vertical
only: a lateral component is a problem naming its key) or an IrregularitySet3D (2D kinds
lifted to both rails, plus the lateral components).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ParameterError
from ..files import check_input
from ..limits import DEFAULT
from ..schema import (REQUIRED, Array, Choice, Either, Flag, Integer, Key, Number, Pair, Report, Rule,
                      Table, Tables, Text, ge, non_negative, positive)
from .collection import IrregularitySet
from .collection3d import IrregularitySet3D
from .component_term import ComponentTerm
from .dips import CosineDip, WeldedJoint
from .harmonic import Harmonic
from .joint import MAX_ANGLE, RailJoint
from .measured import CONVENTIONS, MeasuredProfile
from .measured3d import MeasuredTrack3D
from .out_of_round import OutOfRound
from .psd_profile import GRID_POINTS_PER_WAVELENGTH, METHODS, PSDProfile
from .rails import COMPONENTS, LATERAL, TrackIrregularity3D
from .random3d import RandomTrack3D
from . import roughness as rough
from .spectra import SPECTRA, SPECTRUM_NAMES_TEXT
from .spectra3d import TRACK_SPECTRA
from .wheel_flat import SHAPES, WheelFlat


PLAUSIBLE_DEPTH = 0.05  # m: no rail or wheel defect is deeper (and 50 mm is the divergence limit)
UNUSUAL_DEPTH = 0.01  # m: deeper than this is worth a warning
_DEPTH_RULE = Rule(lambda v: abs(v) <= PLAUSIBLE_DEPTH,
                   f"must be within +-{PLAUSIBLE_DEPTH:g} (no rail or wheel defect is that deep; "
                   "the unit is m, not mm)")
_DEPTH_WARN = Rule(lambda v: abs(v) <= UNUSUAL_DEPTH,
                   f"is more than {UNUSUAL_DEPTH * 1e3:g} mm: unusual for a rail or wheel defect "
                   "(the unit is m)")


def _depth(*rules):
    """A depth or amplitude [m]: refused beyond PLAUSIBLE_DEPTH, a warning beyond UNUSUAL_DEPTH."""
    return Number("m", (*rules, _DEPTH_RULE), warn=(_DEPTH_WARN,))


_SCALE = Number("1", (Rule(lambda v: abs(v) <= 100, "must be within +-100 (a factor on the "
                           "spectrum's amplitudes)"),), warn=(
    Rule(lambda v: abs(v) <= 10, "is a factor above 10 on the spectrum's amplitudes"),))
_ANGLE = Number("rad", (Rule(lambda v: 0 < v < MAX_ANGLE, f"must be in (0, {MAX_ANGLE:.4f})"),))
_COMPONENTS = Array(Choice(COMPONENTS), min_len=1)
MODELS = ("2d", "3d")
_WHEEL_NUMBER = Integer((ge(1),))
_WHEELS = Either((Choice(("all",)), _WHEEL_NUMBER, Array(_WHEEL_NUMBER, min_len=1)),
                 'must be a wheel number >= 1, a list of them, or "all"',
                 name='a wheel number, a list of them or "all"')


# --- rules that need the track or the train (ctx), on the keys that passed their own check ---
def _track(c):
    return c.ctx.get("track_range") if c.ctx else None


def _resolved(c, name: str, length, what: str = "") -> None:
    """A feature of this length [m] must span more than one step of the train's travel."""
    step = (c.ctx or {}).get("step_travel")
    if not step or length is None or not c.ok(name):
        return
    text = f"{what or name} = {length:.4g} m"
    if length < step:
        c.fail(name, c[name], f"{text} is shorter than the train's travel in one step "
               f"(speed x dt = {step:.3g} m): the run cannot resolve it")
    elif length < 4 * step:
        c.warn(name, c[name], f"{text} spans fewer than 4 steps of the train's travel "
               f"({step:.3g} m each): barely resolved")


def _longer_than_track(c, name: str, length) -> None:
    tr = _track(c)
    if tr is not None and length is not None and c.ok(name) and length > tr[1] - tr[0]:
        c.fail(name, c[name], f"gives a feature {length:.4g} m long, longer than the track "
               f"({tr[1] - tr[0]:g} m)")


def _components_rules(c, key: str) -> None:
    """A component list (or one component) names each once, and laterals only in a 3D run."""
    if not c.ok(key):
        return
    names = c[key] if isinstance(c[key], list) else [c[key]]
    if len(set(names)) < len(names):
        c.fail(key, c[key], "names a component twice")
    lateral = [n for n in names if n in LATERAL]
    if lateral and (c.ctx or {}).get("model", "2d") == "2d":
        c.fail(key, c[key], f"the lateral component(s) {', '.join(lateral)} need simulation.model "
               '= "3d" (a 2D run models the vertical profile only)')


def _random_rules(c) -> None:
    _components_rules(c, "components")
    if not c.ok("spectrum"):
        return
    spec, tr = SPECTRA[c["spectrum"]], _track(c)
    family = TRACK_SPECTRA[c["spectrum"]]
    if c.ok("components") and any(n not in family for n in c["components"]):
        c.fail("components", c["components"], f"{c['spectrum']} defines {', '.join(family)} only")
    if c.ok("x_range"):
        if c["x_range"] is None and tr is None:
            c.fail_key("x_range", "missing (required when the track range is not known)")
        elif c["x_range"] is not None and tr is not None and (
                c["x_range"][0] < tr[0] or c["x_range"][1] > tr[1]):
            c.fail("x_range", c["x_range"], f"must lie within the track [{tr[0]:g}, {tr[1]:g}] m")
    valid = spec.valid_wavelengths
    if c.ok("wavelength") and c["wavelength"] is not None and valid is not None and (
            c["wavelength"][0] < valid[0] or c["wavelength"][1] > valid[1]):
        c.fail("wavelength", c["wavelength"], f"must lie within [{valid[0]:g}, {valid[1]:g}] m, "
               f"where {spec.name} is defined")
    lmin = (c["wavelength"] or spec.default_wavelengths)[0]
    if c.ok("wavelength", "dx") and c["dx"] is not None and c["dx"] > lmin / 8:
        c.fail("dx", c["dx"], f"must be <= wavelength min / 8 = {lmin / 8:g} m to resolve "
               "the shortest wave")
    x_range = c["x_range"] or tr
    lmax = (c["wavelength"] or spec.default_wavelengths)[1]
    if c.ok("wavelength"):
        _resolved(c, "wavelength", lmin, "wavelength min")
    if c["x_range"] is not None and c.ok("x_range", "wavelength"):
        span = c["x_range"][1] - c["x_range"][0]
        if span < lmin:
            c.fail("x_range", c["x_range"], f"spans {span:g} m, less than the shortest "
                   f"wavelength {lmin:g} m: no wave fits")
        elif span < lmax:
            c.warn("x_range", c["x_range"], f"spans {span:g} m, less than the longest "
                   f"wavelength {lmax:g} m")
    limits = (c.ctx or {}).get("limits")
    if limits is not None and x_range is not None and c.ok("wavelength", "dx", "x_range"):
        n = (x_range[1] - x_range[0]) / (c["dx"] or lmin / GRID_POINTS_PER_WAVELENGTH)
        if n > limits.profile_samples:
            c.fail("dx" if c["dx"] else "wavelength", c["dx"] or c["wavelength"], f"gives {n:.3g} grid points over {x_range[1] - x_range[0]:g} m, "
                   f"at most limits.profile_samples = {limits.profile_samples}")


def _on_track(c) -> None:
    tr = _track(c)
    if c.ok("position") and tr is not None and not tr[0] <= c["position"] <= tr[1]:
        c.fail("position", c["position"], f"must lie on the track [{tr[0]:g}, {tr[1]:g}] m")


def _dip_rules(c) -> None:
    _on_track(c)
    for k in ("length", "short_length"):
        if k in c.values:
            _resolved(c, k, c[k])
            _longer_than_track(c, k, c[k])


def _joint_rules(c) -> None:
    _on_track(c)
    for k, depth in (("angle", c["depth"]), ("angle_after", (c["depth"] or 0) + (c["step"] or 0))):
        if c[k] is not None and c.ok(k, "depth", "step") and depth:
            with np.errstate(over="ignore"):  # a tiny angle: an infinite ramp, refused below
                ramp = depth / np.tan(c[k])
            _longer_than_track(c, k, ramp)
            _resolved(c, k, ramp, "the ramp depth / tan(angle)")


def _harmonic_rules(c) -> None:
    _components_rules(c, "component")
    _resolved(c, "wavelength", c["wavelength"])
    tr = _track(c)
    if c.ok("x_range") and c["x_range"] is not None and tr is not None and (
            c["x_range"][1] < tr[0] or c["x_range"][0] > tr[1]):
        c.fail("x_range", c["x_range"], f"must overlap the track [{tr[0]:g}, {tr[1]:g}] m")


def _measured3d_rules(c) -> None:
    _components_rules(c, "components")


def _wheel_rules(c) -> None:
    ctx = c.ctx or {}
    R, n = ctx.get("wheel_radius"), ctx.get("n_wheels")
    if not (isinstance(R, (int, float)) and np.isfinite(R) and R > 0):
        c.report.bad(c.path, R, "a wheel defect needs the wheel radius > 0 [m]")
        c.bad.add("wheel_radius")
    if not c.ok("wheel"):
        return
    if "order" in c.values and c.ok("order") and "wheel_radius" not in c.bad:
        _resolved(c, "order", 2 * np.pi * R / c["order"], "the wavelength 2 pi R / order")
    if "shape" in c.values and c["length"] is not None:
        _resolved(c, "length", c["length"])
    if not c.ok("wheel"):
        return
    w = c["wheel"]
    if w == "all" and n is None:
        c.fail_key("wheel", "\"all\" needs the number of wheels of the train")
    elif w != "all" and n is not None:
        for i in (w if isinstance(w, list) else [w]):
            if i > n:
                c.fail("wheel", i, f"must be a wheel of this train (wheels 1..{n})")


ROUGHNESS_RANGE = (0.002, 5.0)  # m: shorter, the contact patch removes it; longer is track geometry


def _roughness_rules(c) -> None:
    """Levels from the file or ISO 3095; the contact filter's patch; Δt and mesh vs λ_min."""
    if "wavelength_unit" in c.given and c["file"] is None:
        c.fail_key("wavelength_unit", "only used with `file` (a measured one-third-octave spectrum)")
    lo, hi = ROUGHNESS_RANGE
    if c.ok("wavelength") and (c["wavelength"][0] < lo or c["wavelength"][1] > hi):
        c.fail("wavelength", c["wavelength"], f"must lie within [{lo:g}, {hi:g}] m (shorter "
               "roughness is removed by the contact patch; longer is track geometry: "
               "[[irregularity.random]])")
    if c.ok("contact_filter", "patch_length", "wheel_load"):
        if c["contact_filter"] and c["patch_length"] is None and c["wheel_load"] is None:
            c.fail_key("wheel_load", "needed for contact_filter = true without patch_length "
                       "(the Hertz patch follows from the static wheel load [N])")
        for k in ("patch_length", "wheel_load"):
            if not c["contact_filter"] and c[k] is not None:
                c.fail_key(k, "only used with contact_filter = true")
    if "x_range" in c.values and c.ok("x_range") and c["x_range"] is not None and \
            _track(c) is not None:
        tr = _track(c)
        if c["x_range"][0] < tr[0] or c["x_range"][1] > tr[1]:
            c.fail("x_range", c["x_range"], f"must lie within the track [{tr[0]:g}, {tr[1]:g}] m")
    if c.ok("wavelength"):
        rough.resolution_rules(c, c["wavelength"][0])


def _wheel_roughness_rules(c) -> None:
    _wheel_rules(c)
    _roughness_rules(c)


@dataclass
class Kind:
    """One [[irregularity.<name>]] table: its schema and how to build it from checked values.

    per_wheel: build once per wheel named (ctx["wheel"] is its number), not one object for all.
    """

    table: Table
    build: Callable[[dict, dict], Any]
    wheel_fixed: bool = False
    per_wheel: bool = False


def _build_random(v, ctx):
    """A 2D PSDProfile for the vertical profile alone, else a RandomTrack3D (same vertical)."""
    spec = SPECTRA[v["spectrum"]]
    lmin, lmax = v["wavelength"] if v["wavelength"] is not None else spec.default_wavelengths
    x0, x1 = v["x_range"] if v["x_range"] is not None else ctx["track_range"]
    args = dict(dx=v["dx"], method=v["method"], scale=v["scale"], taper=v["taper"])
    if v["components"] == ["vertical"]:
        return PSDProfile(v["spectrum"], v["seed"], lmin, lmax, x0, x1, **args)
    return RandomTrack3D(v["spectrum"], v["components"], v["seed"], lmin, lmax, x0, x1, **args)


def _build_harmonic(v, ctx):
    x0, x1 = v["x_range"] if v["x_range"] is not None else (None, None)
    h = Harmonic(v["wavelength"], v["amplitude"], x_min=x0, x_max=x1, phase=v["phase"])
    return h if v["component"] == "vertical" else ComponentTerm(v["component"], h)


def _csv_path(v, ctx) -> Path:
    """The file's path (relative to the scenario's directory), a regular file within the size limit."""
    path = Path(v["file"])
    if not path.is_absolute() and ctx.get("base_dir") is not None:
        path = Path(ctx["base_dir"]) / path
    bound = _max_bytes(ctx)  # read_rows reads at most as much: the file cannot grow past it
    return check_input(path, "file", bound, f"limits.profile_file_bytes = {bound}")


def _max_bytes(ctx) -> int:
    return (ctx.get("limits") or DEFAULT).profile_file_bytes


def _max_samples(ctx):
    limits = ctx.get("limits")
    return limits.profile_samples if limits is not None else None


def _build_measured(v, ctx):
    profile = MeasuredProfile.from_csv(
        _csv_path(v, ctx), position_column=v["position_column"],
        elevation_column=v["elevation_column"], scale=v["scale"], x_offset=v["x_offset"],
        convention=v["convention"], dx=v["dx"], max_samples=_max_samples(ctx),
        max_bytes=_max_bytes(ctx))
    _check_record(profile.x, {"a profile": profile.eta}, v, ctx, " deep")
    return profile


def _build_measured3d(v, ctx):
    """A MeasuredTrack3D; its vertical MeasuredProfile alone when that is all (a 2D run)."""
    track = MeasuredTrack3D.from_csv(
        _csv_path(v, ctx), components=v["components"], scale=v["scale"], x_offset=v["x_offset"],
        convention=v["convention"], dx=v["dx"], max_samples=_max_samples(ctx),
        max_bytes=_max_bytes(ctx))
    _check_record(track.x, {f"the {n} column": p.eta for n, p in track.profiles.items()}, v, ctx)
    return track.profiles["vertical"] if v["components"] == ["vertical"] else track


def _check_record(x, columns: dict, v, ctx, deep: str = "") -> None:
    """Units (no value beyond PLAUSIBLE_DEPTH: a record in mm without scale) and coverage of
    a measured record on grid x [m]: off the track is refused, short of the run a warning."""
    for what, values in columns.items():
        peak = float(np.max(np.abs(values)))
        if peak > PLAUSIBLE_DEPTH:
            raise ParameterError("scale", v["scale"], f"gives {what} up to {peak:.3g} m{deep}, "
                                 f"implausible for a rail (at most {PLAUSIBLE_DEPTH:g} m): a "
                                 "record in mm needs scale = 1e-3")
    x0, x1 = float(x[0]), float(x[-1])
    track, run = ctx.get("track_range"), ctx.get("run_range")
    if track is not None and (x1 < track[0] or x0 > track[1]):
        raise ParameterError("x_offset", v["x_offset"], f"puts the profile at [{x0:g}, {x1:g}] m, "
                             f"entirely off the track [{track[0]:g}, {track[1]:g}] m")
    if run is not None and (x0 > run[0] + 1e-9 or x1 < run[1] - 1e-9):
        ctx["warnings"].append(f"{ctx['path']}: the profile covers [{x0:g}, {x1:g}] m, the "
                               f"wheels run over [{run[0]:g}, {run[1]:g}] m (eta = 0 outside)")


def _roughness_spectrum(v, ctx):
    return rough.spectrum_from_spec(v, ctx, None if v["file"] is None else _csv_path(v, ctx))


def _build_roughness(v, ctx):
    x0, x1 = v["x_range"] if v["x_range"] is not None else ctx["track_range"]
    return rough.RailRoughness(_roughness_spectrum(v, ctx), v["seed"], x0, x1, dx=v["dx"],
                               max_samples=_max_samples(ctx))


def _build_wheel_roughness(v, ctx):
    """One wheel's roughness: each wheel its own random stream (the wheel number) of `seed`."""
    return rough.WheelRoughness(_roughness_spectrum(v, ctx), ctx["wheel_radius"], v["seed"],
                                stream=ctx["wheel"])


_ROUGHNESS_KEYS = [
    Key("file", Text(non_empty=True), None),
    Key("wavelength_unit", Choice(tuple(rough.WAVELENGTH_UNITS)), "m"),
    Key("wavelength", Pair("m", min_positive=True), [0.01, 1.0], "m"),
    Key("offset", Number("dB"), 0.0, "dB"),
    Key("seed", Integer((ge(0),)), 0),
    Key("contact_filter", Flag(), False),
    Key("patch_length", Number("m", (positive,)), None, "m"),
    Key("wheel_load", Number("N", (positive,)), None, "N"),
]

KINDS: dict[str, Kind] = {
    "random": Kind(Table([
        Key("spectrum", Choice(tuple(SPECTRA), SPECTRUM_NAMES_TEXT), REQUIRED),
        Key("components", _COMPONENTS, ["vertical"]),
        Key("seed", Integer((ge(0),)), 0),
        Key("wavelength", Pair("m", min_positive=True), None, "m"),
        Key("x_range", Pair("m"), None, "m"),
        Key("dx", Number("m", (positive,)), None, "m"),
        Key("method", Choice(METHODS), "ifft"),
        Key("scale", _SCALE, 1.0),
        Key("taper", Number("m", (non_negative,)), 0.0, "m"),
    ], checks=(_random_rules,)), _build_random),
    "harmonic": Kind(Table([
        Key("component", Choice(COMPONENTS), "vertical"),
        Key("wavelength", Number("m", (positive,)), REQUIRED, "m"),
        Key("amplitude", _depth(), REQUIRED, "m"),
        Key("phase", Number("rad"), 0.0, "rad"),
        Key("x_range", Pair("m"), None, "m"),
    ], checks=(_harmonic_rules,)), _build_harmonic),
    "dip": Kind(Table([
        Key("position", Number("m"), REQUIRED, "m"),
        Key("length", Number("m", (positive,)), REQUIRED, "m"),
        Key("depth", _depth(), REQUIRED, "m"),
    ], checks=(_dip_rules,)), lambda v, ctx: CosineDip(v["position"], v["length"], v["depth"])),
    "welded_joint": Kind(Table([
        Key("position", Number("m"), REQUIRED, "m"),
        Key("depth", _depth(), REQUIRED, "m"),
        Key("length", Number("m", (positive,)), 1.0, "m"),
        Key("short_length", Number("m", (positive,)), None, "m"),
        Key("short_depth", _depth(), 0.0, "m"),
    ], checks=(_dip_rules,)), lambda v, ctx: WeldedJoint(v["position"], v["length"], v["depth"],
                                                        v["short_length"], v["short_depth"])),
    "joint": Kind(Table([
        Key("position", Number("m"), REQUIRED, "m"),
        Key("depth", _depth(non_negative), REQUIRED, "m"),
        Key("angle", _ANGLE, REQUIRED, "rad"),
        Key("angle_after", _ANGLE, None, "rad"),
        Key("step", _depth(), 0.0, "m"),
    ], checks=(_joint_rules,)), lambda v, ctx: RailJoint(v["position"], v["angle"], v["depth"],
                                                      v["angle_after"], v["step"])),
    "measured": Kind(Table([
        Key("file", Text(non_empty=True), REQUIRED),
        Key("position_column", Integer((ge(0),)), 0),
        Key("elevation_column", Integer((ge(0),)), 1),
        Key("scale", Number("m per file unit"), 1.0),
        Key("x_offset", Number("m"), 0.0, "m"),
        Key("convention", Choice(CONVENTIONS), "elevation"),
        Key("dx", Number("m", (positive,)), None, "m"),
    ]), _build_measured),
    "measured3d": Kind(Table([
        Key("file", Text(non_empty=True), REQUIRED),
        Key("components", _COMPONENTS, list(COMPONENTS)),
        Key("scale", Number("m per file unit"), 1.0),
        Key("x_offset", Number("m"), 0.0, "m"),
        Key("convention", Choice(CONVENTIONS), "elevation"),
        Key("dx", Number("m", (positive,)), None, "m"),
    ], checks=(_measured3d_rules,)), _build_measured3d),
    "wheel_flat": Kind(Table([
        Key("wheel", _WHEELS, REQUIRED),
        Key("length", Number("m", (positive,)), None, "m"),
        Key("depth", _depth(positive), None, "m"),
        Key("shape", Choice(SHAPES), "fresh"),
        Key("phase", Number("rad"), float(np.pi), "rad"),
    ], checks=(_wheel_rules,)), lambda v, ctx: WheelFlat(v["length"], v["depth"],
                                                         wheel_radius=ctx["wheel_radius"],
                                                         shape=v["shape"], phase=v["phase"]),
        wheel_fixed=True),
    "out_of_round": Kind(Table([
        Key("wheel", _WHEELS, REQUIRED),
        Key("order", Integer((ge(1),)), REQUIRED),
        Key("amplitude", _depth(), REQUIRED, "m"),
        Key("phase", Number("rad"), 0.0, "rad"),
    ], checks=(_wheel_rules,)), lambda v, ctx: OutOfRound(v["order"], v["amplitude"],
                                                          ctx["wheel_radius"], v["phase"]),
        wheel_fixed=True),
    "roughness": Kind(Table(_ROUGHNESS_KEYS + [
        Key("join", Choice(tuple(SPECTRA), SPECTRUM_NAMES_TEXT), None),
        Key("x_range", Pair("m"), None, "m"),
        Key("dx", Number("m", (positive,)), None, "m"),
    ], checks=(_roughness_rules,)), _build_roughness),
    "wheel_roughness": Kind(Table([Key("wheel", _WHEELS, REQUIRED)] + _ROUGHNESS_KEYS,
                                  checks=(_wheel_roughness_rules,)), _build_wheel_roughness,
                            wheel_fixed=True, per_wheel=True),
}

TABLE = Table([Key(name, Tables(kind.table), None) for name, kind in KINDS.items()])
"""The [irregularity] table: one array of tables per kind."""


def irregularity_from_spec(spec: dict | None, problems: list[str], key: str = "irregularity",
                           track_range: tuple[float, float] | None = None,
                           wheel_radius: float | None = None, n_wheels: int | None = None,
                           base_dir: str | Path | None = None, run_range=None, limits=None,
                           warnings: list[str] | None = None,
                           step_travel: float | None = None,
                           model: str = "2d", dt: float | None = None,
                           rail_mesh: dict | None = None) -> IrregularitySet | IrregularitySet3D | None:
    """Build the irregularities from the scenario table at `key`; append every problem.

    spec: the [irregularity] table (None or {} = smooth track and round wheels).
    track_range: (x0, x1) [m] of the modelled track: the default range of random
        profiles, and local features must lie on it.
    wheel_radius: R [m] of every wheel (wheel defects need it).
    n_wheels: number of wheels of the train (wheel numbers must be 1..n_wheels).
    base_dir: directory relative `file` paths are resolved against (the scenario's).
    run_range: (x0, x1) [m] the wheels run over (a measured profile not covering it: warning).
    limits: cosim.limits.SizeLimits (profile sizes); warnings: list for plausibility warnings.
    step_travel: speed x dt [m]: features shorter than it cannot be resolved (refused).
    model: "2d" (an IrregularitySet; lateral components are problems) or "3d" (an
        IrregularitySet3D: vertical terms on both rails, lateral components as given).
    dt: the macro step [s] (with step_travel: the speed, for the roughness's mesh rule).
    rail_mesh: {"element", "spacing" [m], "EI" [N·m²], "mass" [kg/m]} of the rail, for the
        roughness's mesh rule (None: not checked).
    Returns None if anything was wrong (then `problems` says what).
    """
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: must be one of {', '.join(MODELS)}")
    n0 = len(problems)
    warnings = [] if warnings is None else warnings
    ctx = {"track_range": track_range, "wheel_radius": wheel_radius, "n_wheels": n_wheels,
           "base_dir": base_dir, "run_range": run_range, "limits": limits, "warnings": warnings,
           "step_travel": step_travel, "model": model, "dt": dt, "rail_mesh": rail_mesh,
           "speed": step_travel / dt if step_travel is not None and dt else None}
    checked = TABLE.check({} if spec is None else spec, key, Report(problems, warnings), ctx)
    if not isinstance(checked, dict):
        return None
    rail, wheel = [], {}
    for name, kind in KINDS.items():
        for path, values, ok in checked[name] or []:
            if not ok:
                continue
            try:
                if kind.per_wheel:
                    obj = {w: kind.build(values, {**ctx, "path": path, "wheel": w})
                           for w in _wheel_numbers(values["wheel"], n_wheels)}
                else:
                    obj = kind.build(values, {**ctx, "path": path})
            except ParameterError as e:  # cross-field rules and file problems, named by the class
                problems.append(e.within(path))
                continue
            if kind.per_wheel:
                for w, one in obj.items():
                    wheel.setdefault(w, []).append(one)
            elif kind.wheel_fixed:
                for w in _wheel_numbers(values["wheel"], n_wheels):
                    wheel.setdefault(w, []).append(obj)
            else:
                rail.append(obj)
    if len(problems) > n0:
        return None
    if model == "2d":  # the rules refused every lateral component: all terms are 2D
        return IrregularitySet(rail, wheel)
    return IrregularitySet3D([r if isinstance(r, TrackIrregularity3D) else ComponentTerm("vertical", r)
                              for r in rail], wheel)


def _wheel_numbers(w, n_wheels) -> list[int]:
    if w == "all":
        return list(range(1, n_wheels + 1))
    return sorted(set(w if isinstance(w, list) else [w]))
