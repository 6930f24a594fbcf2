"""The track laid out in sections, as the master sees it: the scenario's `[[track.section]]`,
`track.gravity` and `track.settlement` written as the track FMU's `layout` parameter (JSON).

The FMU checks every section in depth (kinds, parameters, ranges); the master only reads the
settlement CSV a scenario names (the FMU cannot see the scenario's directory) and knows where
the sections lie, for the monitor channels and the plots. It never imports the physics.
"""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass

from .errors import ParameterError
from .files import read_text

# Monitor quantities of the track FMU by what a monitor point has (docs/structures.md).
RAIL_QUANTITIES = ("rail.z", "rail.v", "rail.a", "slab.z", "slab.a", "fastener.F")
STRESS_QUANTITIES = ("stress.xx", "stress.zz", "stress.xz", "stress.mises")
BRIDGE_QUANTITIES = ("bridge.z", "bridge.a")
BRIDGE_KINDS = ("bridge",)
CONTINUUM_KINDS = ("continuum", "transition")  # sections with stresses at a depth
# The monitor layers (`monitors = [{x, layer}]`) each kind has, from the top down: the track FMU's
# substructures say the same in their `monitor_layers` (tests/test_monitor_layers.py checks it).
# A continuum's stack decides which it has (continuum_layers).
LAYERS = ("rail", "slab", "base", "subgrade", "girder")
KIND_LAYERS = {"rigid": ("rail",), "slab": ("rail", "slab", "base", "subgrade"),
               "ballast": ("rail", "slab", "base", "subgrade"),
               "double_block": ("rail", "slab", "base", "subgrade"),
               "bridge": ("rail", "slab", "girder"),
               "continuum": ("rail", "slab", "base", "subgrade"),
               "transition": ("rail", "slab", "base", "subgrade")}
LAYER_QUANTITIES = ("z", "v", "a", "F")  # monitor[k].<layer>.<q>


@dataclass(frozen=True)
class SectionSpan:
    """Where a section lies: for plots and for the monitor channels."""

    index: int
    kind: str
    x0: float
    x1: float
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or self.kind


def sections(sc) -> list[SectionSpan]:
    """The scenario's sections (empty for a single-preset track)."""
    return [SectionSpan(i, s["kind"], s["x"][0], s["x"][1], s.get("name") or "")
            for i, s in enumerate(sc["track"]["section"] or [])
            if isinstance(s.get("x"), list) and isinstance(s.get("kind"), str)]


def layout_json(sc, problems: list[str]) -> str:
    """The FMU's `layout` text for a scenario with sections; a settlement CSV is read into
    points here (problems: what is wrong with the file, named by key)."""
    track = sc["track"]
    out = {"sections": [{k: v for k, v in s.items() if v is not None} for s in track["section"]],
           "gravity": bool(track["gravity"]), "z_from": track["z_from"]}
    st = track["settlement"]
    if st is not None:
        st = {k: v for k, v in st.items() if v is not None}
        if "file" in st:
            n0 = len(problems)
            points = read_settlement_csv(sc.path(st.pop("file")), problems)
            st.update(shape="points", points=points)
            if len(problems) > n0:  # reported by the file's name: not again as points
                st = None
        if st is not None:
            out["settlement"] = st
    return json.dumps(out)


def read_settlement_csv(path, problems: list[str]) -> list[list[float]]:
    """[[x, s], ...] from a CSV with columns x [m], s [m] (a non-numeric first line is a header)."""
    where = "track.settlement.file"
    try:  # a regular file of at most MAX_INPUT_BYTES: a FIFO or /dev/zero is refused unread
        rows = list(csv.reader(read_text(path, where).splitlines()))
    except ParameterError as e:
        problems.append(str(e))
        return []
    points = []
    for n, row in enumerate(rows, 1):
        if not row or not "".join(row).strip():
            continue
        try:
            x, s = float(row[0]), float(row[1])
        except (ValueError, IndexError):
            if n == 1:
                continue  # a header
            problems.append(f"{where}: line {n} = {row!r}: must be two numbers x [m], s [m]")
            return []
        points.append([x, s])
    if len(points) < 2:
        problems.append(f"{where} = {str(path)!r}: needs at least two points")
    return points


def settlement_extent(sc) -> float:
    """The largest imposed settlement [m] (0 without one): displacements of that size are the
    track's static shape, not a divergence."""
    st = sc["track"]["settlement"]
    if not st:
        return 0.0
    if st.get("file"):
        values = [s for _, s in read_settlement_csv(sc.path(st["file"]), [])]
    elif st.get("points"):
        values = [p[1] for p in st["points"] if isinstance(p, list) and len(p) == 2]
    else:
        values = st.get("value") or []
    numbers = [abs(float(v)) for v in values if isinstance(v, (int, float))]
    return max(numbers, default=0.0)


def section_at(spans: list[SectionSpan], x: float) -> SectionSpan | None:
    """The section holding position x (at a boundary: the one that starts there)."""
    inside = [s for s in spans if s.x0 <= x <= s.x1]
    return inside[-1] if inside else None


def continuum_layers(layers) -> tuple[str, ...]:
    """The monitor layers of a continuum stack (its `layers` tables, top down): slab = the top
    layer, subgrade = the first layer below it with `surface = true`, else the third layer, base
    = the second layer if it lies above the subgrade (as the FMU's continuum.monitor_tops)."""
    n = len(layers)
    marked = [k for k in range(1, n) if isinstance(layers[k], dict) and layers[k].get("surface")]
    sub = marked[0] if marked else (2 if n >= 3 else None)
    out = ("rail", "slab")
    if n >= 2 and (sub is None or sub > 1):
        out += ("base",)
    return out + (("subgrade",) if sub is not None else ())


def kind_layers(kind: str, section: dict | None = None) -> tuple[str, ...]:
    """The monitor layers of a section of `kind` (its scenario table for a continuum's stack;
    the default stack has them all)."""
    if kind in CONTINUUM_KINDS and section is not None and isinstance(section.get("layers"), list):
        return continuum_layers(section["layers"])
    return KIND_LAYERS.get(kind, ())


def monitor_quantities(sc, m: dict) -> tuple[str, ...]:
    """The quantities recorded at monitor point m ({x, depth, layer}) of the scenario: with a
    layer its z, v, a, F (and the stresses with a depth), else the rail, the structure under the
    fastener and the fastener force (and the stresses, the girder where there are any)."""
    here = section_at(sections(sc), m["x"])
    if m.get("layer") is not None:
        q = tuple(f"{m['layer']}.{k}" for k in LAYER_QUANTITIES)
        if m.get("depth") is not None and here is not None and here.kind in CONTINUUM_KINDS:
            q += STRESS_QUANTITIES
        return q
    q = RAIL_QUANTITIES
    if m.get("depth") is not None and here is not None and here.kind in CONTINUUM_KINDS:
        q += STRESS_QUANTITIES
    if here is not None and here.kind in BRIDGE_KINDS:
        q += BRIDGE_QUANTITIES
    return q
