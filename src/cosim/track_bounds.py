"""Bounds the master puts on a track's numbers before the track FMU assembles them.

The FMU checks each parameter's type and sign; these rules catch values that are positive but
absurd, the same for a `[[track.section]]` as for the single preset's `track.parameters`:

- a stiffness must lie within `STIFFNESS_FACTOR` of its typical value (the FMU's default for
  that kind, cited in fmus/track/tti_track/substructures/*.py). A support far stiffer than the
  rail clamps it and the assembled matrix loses the rail's own bending terms to rounding: at
  1e30 N/m the slab preset's static solve finds it singular, at 1e300 a section ran on to
  220 kN wheel forces and loss of contact. Three decades either way spans every real pad,
  ballast and subgrade (rail pads 2e7-5e8 N/m); the stiffest fastener allowed, 6e10 N/m, is
  2.5e3 x the rail's bending stiffness over one bay (EI/s^3 = 2.41e7 N/m, CHN60 on 0.65 m), and
  there the static rail still matches an independent flexibility solution to 2.5e-10 (1.6e-4
  at 1e16; tests/test_hostile_scenarios.py).
- an element must be at least `MIN_ELEMENT` long: the rail's (fastener spacing /
  elements_per_bay) and a continuum's (`element_length`). The element count is bounded
  separately (`cosim.limits`, limits.track_elements).

Only numbers are checked here; a value of another type is the FMU's to refuse.
"""
from __future__ import annotations

from .schema import join, problem

STIFFNESS_FACTOR = 1e3
# m: 65 x finer than the continuum's default 0.65 m, itself within 0.1 % (rail deflection) of a
# mesh 8 x finer (ContinuumParams); a shorter element is a typo in units, not a study
MIN_ELEMENT = 0.01

FASTENER = 6.0e7  # N/m per rail seat: the CRTS II fastener (slab; double block 3.75e7, ballast 7.8e7)
TYPICAL = {  # kind -> {key path in the section: (typical value, unit)}
    "slab": {"mortar_stiffness": (1.895e11, "N/m2"), "subgrade_stiffness": (3.0875e8, "N/m2")},
    "ballast": {"ballast_stiffness": (1.8e8, "N/m"), "shear_stiffness": (7.84e7, "N/m"),
                "subgrade_stiffness": (6.5e7, "N/m")},
    "double_block": {"interface_stiffness": (2.333e10, "N/m2"),
                     "subgrade_stiffness": (3.23e8, "N/m2")},
    "bridge": {"bearing.stiffness": (1.25e9, "N/m"), "pier.stiffness": (5.78e9, "N/m"),
               "interface_stiffness": (4.55e11, "N/m2")},
}
CONTINUUM_KINDS = ("continuum", "transition")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _get(table: dict, dotted: str):
    """table["a"]["b"] for "a.b" (or the literal key "a.b"); None if absent."""
    if dotted in table:
        return table[dotted]
    v = table
    for part in dotted.split("."):
        if not isinstance(v, dict) or part not in v:
            return None
        v = v[part]
    return v


def stiffness_rule(value, typical: float, unit: str) -> str | None:
    """Why a stiffness [unit] breaks the bound around `typical`, or None."""
    lo, hi = typical / STIFFNESS_FACTOR, typical * STIFFNESS_FACTOR
    if _number(value) and value > 0 and not lo <= value <= hi:
        return (f"must be in [{lo:.3g}, {hi:.3g}] {unit} ({STIFFNESS_FACTOR:g} x either side of "
                f"the typical {typical:.4g} {unit}: a stiffer support clamps the rail, whose "
                "bending is then lost to rounding; a softer one barely holds it)")
    return None


def _element_rule(value, what: str) -> str | None:
    if _number(value) and 0 < value < MIN_ELEMENT:
        return (f"gives {what} of {value:.3g} m, at least {MIN_ELEMENT:g} m (65 x finer than the "
                "default 0.65 m, which is within 0.1 % of a mesh 8 x finer; limits.track_elements "
                "bounds their number)")
    return None


def _rail_rule(spacing, epb) -> str | None:
    """The element rule of the rail: fastener spacing [m] / elements per bay."""
    if _number(spacing) and isinstance(epb, int) and not isinstance(epb, bool) and epb >= 1:
        return _element_rule(spacing / epb, "rail elements (fastener.spacing / elements_per_bay)")
    return None


def section_problems(sec: dict, path: str) -> list[str]:
    """Stiffness problems of one checked `[[track.section]]` table at `path`."""
    out = []
    fastener = sec.get("fastener") if isinstance(sec.get("fastener"), dict) else {}
    checks = [("fastener.stiffness", fastener.get("stiffness"), FASTENER, "N/m")]
    checks += [(k, _get(sec, k), t, u) for k, (t, u) in TYPICAL.get(sec.get("kind"), {}).items()]
    for key, value, typical, unit in checks:
        if (rule := stiffness_rule(value, typical, unit)):
            out.append(problem(f"{path}.{key}", value, rule))
    return out


def mesh_problems(track: dict, path: str = "track") -> list[str]:
    """Elements shorter than MIN_ELEMENT in a checked [track] table (sections or the preset):
    a size problem, so nothing is built for it."""
    out = []
    if not track.get("section"):
        params = track.get("parameters") or {}
        spacing, epb = params.get("fastener.spacing"), params.get("elements_per_bay",
                                                                   track.get("elements_per_bay"))
        if (rule := _rail_rule(spacing, epb)):
            out.append(problem(f"{path}.parameters.\"fastener.spacing\"", spacing, rule))
        return out
    for i, sec in enumerate(track["section"]):
        if not isinstance(sec, dict):
            continue
        p = f"{path}.section[{i}]"
        fastener = sec.get("fastener") if isinstance(sec.get("fastener"), dict) else {}
        spacing, epb = fastener.get("spacing"), sec.get("elements_per_bay") or 2
        if (rule := _rail_rule(spacing, epb)):
            out.append(problem(f"{p}.fastener.spacing", spacing, rule))
        if sec.get("kind") in CONTINUUM_KINDS and \
                (rule := _element_rule(sec.get("element_length"), "continuum elements")):
            out.append(problem(f"{p}.element_length", sec.get("element_length"), rule))
    return out


def preset_problems(preset: str, parameters: dict, path: str = "track.parameters") -> list[str]:
    """The same stiffness bounds on the single preset's FMU parameters ("fastener.stiffness",
    "<preset>.<key>")."""
    out = []
    checks = [("fastener.stiffness", FASTENER, "N/m")]
    checks += [(f"{preset}.{k}", t, u) for k, (t, u) in TYPICAL.get(preset, {}).items()]
    for name, typical, unit in checks:
        value = parameters.get(name)
        if (rule := stiffness_rule(value, typical, unit)):
            out.append(problem(join(path, name), value, rule))
    return out
