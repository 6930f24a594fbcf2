"""`continuum`: the layers below the fasteners as plane-strain quadrilaterals (PLANE42-type).

The track bed, base and subgrade layers of a section form one structured mesh of QM6 quads
(`quad`, `quad_mesh`): vertical grid lines at every fastener and between them at most
`element_length` apart, each layer split into `elements` rows over its thickness. The fasteners
attach to the vertical displacement of the top nodes (the rail stays a beam). Everything is per
rail: each layer has the out-of-plane `width` of one rail's share, so its forces are per rail.

Interfaces between layers are bonded (shared nodes) or tensionless: the nodes are doubled and the
two copies are joined by compression-only normal springs (`interface_stiffness` per contact area)
and either the same horizontal displacement (`interface_shear = "tied"`) or a linear shear spring
(`"spring"`, acting open or closed). A tensionless interface marked `surface` is the subgrade
surface: a settlement `at = "surface"` opens it by s(x).

Boundaries: the base is fixed (it follows a settlement `at = "base"`) or absorbing: Lysmer
dashpots rho Vp (normal) and rho Vs (tangential) per area, in parallel with springs M/base_depth
and G/base_depth per area that stand for the ground below the model (a column of the bottom
material, constrained modulus M, shear modulus G, down to a rigid stratum base_depth deeper): a
dashpot alone gives no static support. Section ends at a track end or next to a non-continuum
section: side rollers (u_x = 0) or Lysmer dashpots (`ends`). Next to a continuum-like section
(continuum, transition) the end nodes are shared (`Support.ends` keys ("ux" | "uz", depth, copy)),
so their layer stacks must meet at equal depths (`check_pair`).

Damping: Rayleigh C_e = alpha M_e + beta K_e per element, from each layer's damping ratio at two
frequencies or its alpha and beta. Monitors: "layer" = u_z of the top surface; "stress" = the
stresses [sxx, szz, sxz, syy] at (x, depth) of the element holding the point, incompatible modes
recovered (an element row boundary belongs to the element below it); the monitor layers (see
`monitor_tops`): base and subgrade = u_z of a layer's top nodes, <layer>.F = -sigma_zz x width
just below the layer [N/m]. `fields["stress"]`: nodes,
elements and centroid stresses with von Mises, for contour plots.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import quad
from ..params import FastenerParams
from ..schema import (boolean, integer_at_least, non_negative, one_of, param, poisson, positive,
                      problem, raise_if, read, warning)
from .base import Context, ForceProbe, OutsideError, Probe, Support
from .double_block import double_block_fastener

MAX_ASPECT = 10.0  # element aspect ratio above which a warning is given
INTERFACES = ("bonded", "tensionless")
SHEAR = ("tied", "spring")
BASES = ("fixed", "absorbing")
ENDS = ("rollers", "absorbing")


def _optional(rule):
    return lambda v: None if v is None else rule(v)


def _two_frequencies(v):
    ok = (isinstance(v, (list, tuple)) and len(v) == 2 and not any(positive(f) for f in v)
          and v[0] != v[1])
    return None if ok else "must be [f1, f2]: two different frequencies > 0 (Hz)"


def _text(v):
    return None if isinstance(v, str) else "must be a string"


@dataclass
class MaterialParams:
    """An isotropic elastic material with Rayleigh damping."""

    E: float = param(1.2e8, "Pa", "Young's modulus", positive)
    nu: float = param(0.3, "1", "Poisson's ratio (plane strain: < 0.5)", poisson)
    rho: float = param(2000.0, "kg/m3", "density", positive)
    damping: float = param(0.05, "1", "Rayleigh damping ratio, exact at the two frequencies",
                           non_negative)
    frequencies: list = param([2.0, 100.0], "Hz", "[f1, f2]: where the damping ratio holds",
                              _two_frequencies)
    alpha: float | None = param(None, "1/s", "Rayleigh mass coefficient; with beta it replaces "
                                "damping and frequencies", _optional(non_negative))
    beta: float | None = param(None, "s", "Rayleigh stiffness coefficient (with alpha)",
                               _optional(non_negative))

    def rayleigh(self) -> tuple[float, float]:
        """(alpha [1/s], beta [s]) of C = alpha M + beta K."""
        if self.alpha is not None and self.beta is not None:
            return float(self.alpha), float(self.beta)
        return quad.rayleigh_coefficients(self.damping, *map(float, self.frequencies))

    def check(self, path: str, problems: list) -> None:
        if (self.alpha is None) != (self.beta is None):
            problems.append(problem(f"{path}.alpha", "give both alpha and beta, or neither (then "
                                    "damping and frequencies set them)", self.alpha))


@dataclass
class LayerParams(MaterialParams):
    """One layer of a continuum section (a table in `layers`, from the top down)."""

    name: str = param("layer", "", "label in messages and outputs", _text)
    thickness: float = param(1.0, "m", "thickness", positive)
    width: float = param(2.5, "m", "out-of-plane width of the layer per rail (one rail's share "
                         "of the layer)", positive)
    elements: int = param(1, "", "elements over the thickness", integer_at_least(1))
    interface: str = param("bonded", "", "contact with the layer above: bonded (shared nodes) | "
                           "tensionless (compression-only springs)", one_of(*INTERFACES))
    interface_stiffness: float = param(1.0e11, "N/m3", "normal stiffness per contact area of a "
                                       "tensionless interface", positive)
    interface_shear: str = param("tied", "", "tangential contact of a tensionless interface: tied "
                                 "(same u_x) | spring", one_of(*SHEAR))
    interface_shear_stiffness: float = param(1.0e9, "N/m3", "tangential stiffness per contact "
                                             "area (interface_shear = spring)", positive)
    surface: bool = param(False, "", "the interface above this layer is the subgrade surface "
                          "(a settlement at = surface opens it)", boolean)


def _layer(name, thickness, E, nu, rho, width, elements, damping, **more) -> dict:
    return dict(name=name, thickness=thickness, E=E, nu=nu, rho=rho, width=width,
                elements=elements, damping=damping, **more)


# The study's case: double-block ballastless track on a high-speed subgrade (per rail).
# Track bed: CRTS I double-block concrete bed 2.8 m x 0.26 m, C40; support layer 3.4 m x 0.3 m
# (hydraulically bound, taken as C15): E of C40 and C15 from GB 50010-2010 Table 4.1.5
# (3.25e4, 2.20e4 N/mm2), nu 0.2, rho 2500 / 2400 kg/m3; per rail half the widths. Subgrade bed
# for ballastless track (TB 10621-2014, as tabulated in Adv. Civ. Eng. 2022, 2014376, Table 8):
# surface layer 0.4 m graded crushed stone, bottom layer 2.3 m group A/B fill; materials from the
# same paper's Table 1 (graded broken stone 2200 kg/m3, 140 MPa, 0.25; gravelly soil 2000 kg/m3,
# 120 MPa, 0.3; embankment soil 1850 kg/m3, 70 MPa, 0.35; foundation soil 1700 kg/m3, 120 MPa,
# 0.35). Widths below the support layer: the 2:1 load spread B(z) = 3.4 m + z at each layer's
# mid-depth z below the support layer, halved per rail. Damping ratio 3 % for the concrete
# (Newmark & Hall's 2-5 % for reinforced concrete at working stress, Chopra, Dynamics of
# Structures, Table 11.2.1, as recalled) and 5 % for the soils (small-strain damping of compacted
# granular soils at 1e-5..1e-4 shear strain, Seed & Idriss 1970 curves, as recalled), both exact
# at 2 and 100 Hz (car body and bogie modes to the wheelset passing frequencies at 350 km/h).
# Embankment 3 m and foundation 4 m: an assumed 10.26 m deep model.
DEFAULT_LAYERS = [
    _layer("track bed", 0.26, 3.25e10, 0.2, 2500.0, 1.4, 1, 0.03),
    _layer("support layer", 0.30, 2.20e10, 0.2, 2400.0, 1.7, 1, 0.03),
    _layer("surface layer", 0.40, 1.4e8, 0.25, 2200.0, 1.8, 1, 0.05,
           interface="tensionless", surface=True),
    _layer("bottom layer", 2.30, 1.2e8, 0.3, 2000.0, 2.5, 3, 0.05),
    _layer("embankment", 3.00, 7.0e7, 0.35, 1850.0, 3.8, 3, 0.05),
    _layer("foundation", 4.00, 1.2e8, 0.35, 1700.0, 5.6, 3, 0.05),
]


def _layer_tables(v):
    ok = isinstance(v, list) and len(v) > 0 and all(isinstance(t, (dict, LayerParams)) for t in v)
    return None if ok else "must be a non-empty array of layer tables (thickness, E, nu, rho, width, ...)"


@dataclass
class ContinuumParams:
    """A continuum section below the fasteners (per rail); layer defaults: `DEFAULT_LAYERS`.

    element_length 0.65 m (one element per 0.65 m fastener bay): for the default stack under a
    70 kN wheel the rail deflection is within 0.1 % and szz in the subgrade within 3 % of a mesh
    8 times finer each way (benchmarks/continuum_step.py has the cost); S waves in the softest
    layer (Vs ~ 120 m/s) are resolved with 10 elements per wavelength up to ~18 Hz, so halve it
    for wave content above that (0.325 m still lies on the rail nodes of the default
    elements_per_bay = 2).
    """

    layers: list = param(DEFAULT_LAYERS, "", "the layers from the top down (tables of the layer "
                         "keys below)", _layer_tables)
    element_length: float = param(0.65, "m", "largest element length along x (grid lines at "
                                  "every fastener and between them)", positive)
    base: str = param("fixed", "", "fixed | absorbing (Lysmer dashpots with springs for the "
                      "ground below)", one_of(*BASES))
    base_depth: float = param(20.0, "m", "absorbing base: depth of the ground below the model "
                              "down to a rigid stratum (springs M/base_depth, G/base_depth per "
                              "area)", positive)
    ends: str = param("rollers", "", "at a track end or next to a non-continuum section: rollers "
                      "(u_x = 0) | absorbing (Lysmer dashpots)", one_of(*ENDS))


# --------------------------------------------------------------------------- geometry
def grid_x(x0: float, x1: float, spacing: float, element_length: float) -> np.ndarray:
    """Grid lines of a section: x0, every fastener x0 + j*spacing inside it, x1, and equal
    subdivisions at most element_length long between them [m]."""
    n = int(math.floor((x1 - x0) / spacing + 1e-9))
    stops = x0 + spacing * np.arange(n + 1)
    stops = np.unique(np.concatenate([stops[stops < x1 - 1e-9 * spacing], [x1]]))
    out = [stops[:1]]
    for a, b in zip(stops[:-1], stops[1:]):
        k = max(1, int(math.ceil((b - a) / element_length - 1e-9)))
        out.append(a + (b - a) * np.arange(1, k + 1) / k)
    g = np.concatenate(out)
    g[-1] = x1
    return g


def node_rows(layers) -> list[tuple[float, str, int]]:
    """The nodes of one grid line from the top down: (depth [m], copy, layer). At a tensionless
    interface the row is doubled: copy "upper" (the bottom of the layer above, `layer` = that
    layer) before copy "" (the top of the layer below). For copy "" `layer` is the layer of the
    element below the node (-1 for the base row)."""
    rows = [(0.0, "", 0)]
    top = 0.0
    for k, lay in enumerate(layers):
        if k > 0 and lay.interface == "tensionless":
            d, _, _ = rows.pop()
            rows += [(d, "upper", k - 1), (d, "", k)]
        n = int(lay.elements)
        for i in range(1, n + 1):
            rows.append((top + lay.thickness * i / n, "", k + 1 if i == n else k))
        top += lay.thickness
    rows[-1] = (rows[-1][0], "", -1)
    return rows


def end_keys(layers) -> list[tuple[str, float, str]]:
    """The `Support.ends` keys of one grid line's DOFs, in node-row order."""
    return [(c, round(d, 6), copy) for d, copy, _ in node_rows(layers) for c in ("ux", "uz")]


def monitor_tops(layers) -> dict:
    """Which layer's top surface each monitor layer is (layer tables or LayerParams, top down):
    slab = the top layer; subgrade = the first layer below it marked `surface` (the subgrade
    surface), else the third layer; base = the second layer if it lies above the subgrade.
    A monitor layer the stack does not have is left out."""
    def flag(lay):
        return bool(lay.get("surface", False) if isinstance(lay, dict) else lay.surface)

    n = len(layers)
    marked = [k for k in range(1, n) if flag(layers[k])]
    sub = marked[0] if marked else (2 if n >= 3 else None)
    out = {"slab": 0}
    if n >= 2 and (sub is None or sub > 1):
        out["base"] = 1
    if sub is not None:
        out["subgrade"] = sub
    return out


def is_continuum(section) -> bool:
    """Continuum-like sections share their end nodes with each other."""
    return section is not None and issubclass(section.substructure, Continuum)


def read_layers(raw, path: str, problems: list, cls=LayerParams) -> list:
    """Layer tables as `cls` instances, every problem appended (path.layers[k].key)."""
    out = []
    for k, t in enumerate(raw):
        where = f"{path}.layers[{k}]"
        lay = t if isinstance(t, cls) else read(cls, t, where, problems)
        lay.check(where, problems)
        if k == 0 and lay.interface != "bonded":
            problems.append(problem(f"{where}.interface", "the top layer has no layer above: it "
                                    "must be bonded", lay.interface))
        if lay.surface and lay.interface != "tensionless":
            problems.append(problem(f"{where}.surface", "the subgrade surface must be a "
                                    "tensionless interface (a surface settlement opens its gap)",
                                    lay.surface))
        out.append(lay)
    return out


# --------------------------------------------------------------------------- the block
@dataclass
class Block:
    """The meshed continuum of one section: nodes, elements, materials, raw DOFs.

    nodes (N, 2) [x, depth] [m]; elements (M, 4) node indices (quad order); ux, uz (N,) raw
    DOFs; grid (nx,) grid line x [m]; rows: node_rows; column (nx, R) node index of grid line
    i, row r; zone (M,) index into zone_names of each element (the layers, then e.g. the
    transition's wedge); E, nu, rho,
    width, alpha, beta (M,) per element; D (M, 3, 3) [Pa]; dofs (M, 8) raw element DOFs.
    """

    nodes: np.ndarray
    elements: np.ndarray
    grid: np.ndarray
    rows: list
    column: np.ndarray
    element_rows: np.ndarray   # (n_el_rows + 1,) depth of the element row boundaries [m]
    zone: np.ndarray
    E: np.ndarray
    nu: np.ndarray
    rho: np.ndarray
    width: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    zone_names: list
    ux: np.ndarray = None
    uz: np.ndarray = None

    @property
    def xz(self) -> np.ndarray:
        return self.nodes[self.elements]

    @property
    def D(self) -> np.ndarray:
        c = self.E / ((1 + self.nu) * (1 - 2 * self.nu))
        D = np.zeros((self.E.size, 3, 3))
        D[:, 0, 0] = D[:, 1, 1] = c * (1 - self.nu)
        D[:, 0, 1] = D[:, 1, 0] = c * self.nu
        D[:, 2, 2] = c * (0.5 - self.nu)
        return D

    @property
    def dofs(self) -> np.ndarray:
        return np.stack([self.ux[self.elements], self.uz[self.elements]], -1).reshape(-1, 8)

    @property
    def depth(self) -> float:
        return float(self.element_rows[-1])

    def element_at(self, x: float, depth: float) -> tuple[int, float, float]:
        """Element index and local (xi, eta) of the point (x, depth) (clipped onto the block)."""
        n_rows = self.element_rows.size - 1
        i = int(np.clip(np.searchsorted(self.grid, x, side="right") - 1, 0, self.grid.size - 2))
        j = int(np.clip(np.searchsorted(self.element_rows, depth, side="right") - 1, 0, n_rows - 1))
        xi = 2 * (x - self.grid[i]) / (self.grid[i + 1] - self.grid[i]) - 1
        eta = 2 * (depth - self.element_rows[j]) / (self.element_rows[j + 1] - self.element_rows[j]) - 1
        return i * n_rows + j, float(np.clip(xi, -1, 1)), float(np.clip(eta, -1, 1))


def mesh_block(x_grid: np.ndarray, layers) -> Block:
    """Nodes, elements and the layers' materials of a section (DOFs not yet made)."""
    rows = node_rows(layers)
    nx, R = x_grid.size, len(rows)
    column = np.arange(nx * R).reshape(nx, R)  # column by column: a small bandwidth
    depth = np.array([d for d, _, _ in rows])
    nodes = np.column_stack([np.repeat(x_grid, R), np.tile(depth, nx)])
    # element row k spans node row `top[k]` (the layer's own copy) down to `bottom[k]`
    top, bottom, layer_of = [], [], []
    for r, (d, copy, below) in enumerate(rows[:-1]):
        if copy == "upper":
            continue
        top.append(r)
        bottom.append(r + 1)
        layer_of.append(below)
    top, bottom = np.array(top), np.array(bottom)
    i = np.arange(nx - 1)[:, None]
    elements = np.stack([column[i, top], column[i + 1, top], column[i + 1, bottom],
                         column[i, bottom]], -1).reshape(-1, 4)
    zone = np.tile(np.array(layer_of), nx - 1)
    mat = {k: np.array([float(getattr(layers[z], k)) for z in zone]) for k in ("E", "nu", "rho", "width")}
    ab = np.array([layers[z].rayleigh() for z in range(len(layers))])[zone]
    return Block(nodes, elements, x_grid, rows, column,
                 np.concatenate([[0.0], depth[bottom]]), zone, mat["E"], mat["nu"], mat["rho"],
                 mat["width"], ab[:, 0], ab[:, 1], [lay.name for lay in layers])


def set_material(block: Block, which: np.ndarray, material: MaterialParams, name: str) -> None:
    """Give the elements `which` (bool or index) the material (E, nu, rho, damping; the width
    stays the layer's) as a new zone `name`."""
    a, b = material.rayleigh()
    for k, v in (("E", material.E), ("nu", material.nu), ("rho", material.rho), ("alpha", a), ("beta", b)):
        getattr(block, k)[which] = float(v)
    block.zone[which] = len(block.zone_names)
    block.zone_names.append(name)


# --------------------------------------------------------------------------- building
def build_block(ctx: Context, block: Block, layers, base: str, base_depth: float,
                end_conditions: dict) -> Support:
    """Add the block to the assembler with its boundaries and interfaces; the Support.

    end_conditions {"left": c, "right": c}: "rollers" | "absorbing" | "fixed" | "shared" (the
    end nodes are tied to a continuum-like neighbour through `Support.ends`).
    """
    asm, label = ctx.asm, ctx.label
    nx, R = block.column.shape
    ux = np.empty(block.nodes.shape[0], dtype=int)
    uz = np.empty_like(ux)
    for r, (d, copy, _) in enumerate(block.rows):
        rank = 2 * r + (0 if copy == "upper" else 1)  # the rail has rank 0; deeper rows rank higher
        nodes = block.column[:, r]
        ux[nodes] = asm.dofs(block.grid, rank, "x")
        uz[nodes] = asm.dofs(block.grid, rank, "z")
    block.ux, block.uz = ux, uz

    xz, D = block.xz, block.D
    Ke = quad.stiffness(xz, D, block.width)
    Me = quad.mass(xz, block.rho, block.width)
    dofs = block.dofs
    asm.add("K", dofs, Ke)
    asm.add("M", dofs, Me)
    asm.add("C", dofs, block.alpha[:, None, None] * Me + block.beta[:, None, None] * Ke)

    trib = np.zeros(nx)  # tributary length of each grid line [m]
    h = np.diff(block.grid)
    trib[:-1] += h / 2
    trib[1:] += h / 2
    held = [0 if side == "left" else nx - 1 for side, c in end_conditions.items() if c == "fixed"]
    _interfaces(asm, block, layers, trib, label, held)
    _base(asm, block, base, base_depth)
    for side, cond in end_conditions.items():
        _end(asm, block, side, cond)

    fasteners = ctx.fasteners
    i_f = np.searchsorted(block.grid, fasteners - 1e-9)
    if not np.allclose(block.grid[np.minimum(i_f, nx - 1)], fasteners, atol=1e-9):
        raise AssertionError(f"{label}: a fastener is not on a grid line")
    top = block.column[:, 0]
    keys = [(c, round(d, 6), copy) for d, copy, _ in block.rows for c in ("ux", "uz")]

    def end(i):
        col = block.column[i]
        return dict(zip(keys, np.stack([ux[col], uz[col]], -1).ravel().tolist()))

    S0 = quad.stress_matrix(xz, D, 0.0, 0.0)  # centroid stresses for the snapshot

    def layer_probe(x, depth):
        i = int(np.clip(np.searchsorted(block.grid, x, side="right") - 1, 0, nx - 2))
        t = float(np.clip((x - block.grid[i]) / (block.grid[i + 1] - block.grid[i]), 0.0, 1.0))
        return Probe(uz[top[[i, i + 1]]], np.array([1.0 - t, t]))

    def stress_probe(x, depth):
        if depth > block.depth * (1 + 1e-12):
            raise OutsideError(f"lies below the bottom of {label}, which is {block.depth:g} m deep")
        e, xi, eta = block.element_at(x, depth)
        S = quad.stress_matrix(xz[e:e + 1], D[e], xi, eta)[0]
        return Probe(dofs[e], np.vstack([S, block.nu[e] * (S[0] + S[1])]))

    def stress_field(U):
        s = np.einsum("nij,nj->ni", S0, U[dofs])
        syy = block.nu * (s[:, 0] + s[:, 1])
        return {"nodes": block.nodes.tolist(), "ux": U[ux].tolist(), "uz": U[uz].tolist(),
                "elements": block.elements.tolist(), "zone": block.zone.tolist(),
                "zones": list(block.zone_names),
                "sxx": s[:, 0].tolist(), "szz": s[:, 1].tolist(), "sxz": s[:, 2].tolist(),
                "syy": syy.tolist(),
                "mises": quad.von_mises(s[:, 0], s[:, 1], s[:, 2], block.nu).tolist()}

    bottoms = np.cumsum([lay.thickness for lay in layers])  # depth of each layer's bottom [m]

    def surface_probe(k):  # u_z of the top of layer k (the lower copy at an interface)
        d = 0.0 if k == 0 else float(bottoms[k - 1])
        r = next(r for r, (dr, copy, _) in enumerate(block.rows) if copy == "" and abs(dr - d) < 1e-9)

        def probe(x, depth=0.0):
            i = int(np.clip(np.searchsorted(block.grid, x, side="right") - 1, 0, nx - 2))
            t = float(np.clip((x - block.grid[i]) / (block.grid[i + 1] - block.grid[i]), 0.0, 1.0))
            return Probe(uz[block.column[[i, i + 1], r]], np.array([1.0 - t, t]))
        return probe

    def traction(d):
        """-sigma_zz * width [N/m] (compression positive) at depth d, in the element below it
        (the bottom element at the base), with the stiffness-proportional damping's share."""
        def probe(x, depth=0.0):
            e, xi, eta = block.element_at(x, d)
            w = -block.width[e] * quad.stress_matrix(xz[e:e + 1], D[e], xi, eta)[0][1]
            return ForceProbe(dofs[e], w, block.beta[e] * w)
        return probe

    tops = monitor_tops(layers)
    probes = {"layer": layer_probe, "stress": stress_probe}
    for name, k in tops.items():
        if name != "slab":
            probes[name] = surface_probe(k)
        # the force below the layer: at its bottom; the subgrade's: on its surface
        probes[name + ".F"] = traction(float(bottoms[k] if name != "subgrade" else
                                             (bottoms[k - 1] if k > 0 else 0.0)))
    return Support(below=uz[top[i_f]], probes=probes,
                   ends={"left": end(0), "right": end(nx - 1)}, fields={"stress": stress_field})


def _interfaces(asm, block: Block, layers, trib, label, held=()) -> None:
    """Tensionless interfaces: compression-only springs on u_z, tied or sprung u_x. Grid lines
    `held` (fixed at a rough wall) have both copies fixed: no spring there."""
    keep = np.setdiff1d(np.arange(block.grid.size), held)
    for r, (d, copy, above) in enumerate(block.rows):
        if copy != "upper":
            continue
        lay = layers[above + 1]  # the layer below the interface holds its keys
        upper, lower = block.column[keep, r], block.column[keep, r + 1]
        area = trib[keep] * layers[above].width  # contact area of the upper layer [m2]
        asm.tensionless(block.uz[upper], block.uz[lower], lay.interface_stiffness * area,
                        where=f"{label} interface above {lay.name}", surface=bool(lay.surface))
        if lay.interface_shear == "tied":
            asm.tie(block.ux[lower], block.ux[upper])
        else:
            asm.spring("K", block.ux[upper], block.ux[lower], lay.interface_shear_stiffness * area)


def _edge_nodes(block: Block, side: str) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) node pairs of the element edges on a boundary (base, left or right) and the (n,)
    elements they belong to."""
    n_rows = block.element_rows.size - 1
    el = block.elements.reshape(-1, n_rows, 4)
    if side == "base":
        return el[:, -1][:, [3, 2]], np.arange(el.shape[0]) * n_rows + n_rows - 1
    i = 0 if side == "left" else -1
    pair = [0, 3] if side == "left" else [1, 2]
    first = (0 if side == "left" else el.shape[0] - 1) * n_rows
    return el[i][:, pair], first + np.arange(n_rows)


def _edge_dofs(block: Block, pairs: np.ndarray) -> np.ndarray:
    return np.stack([block.ux[pairs], block.uz[pairs]], -1).reshape(-1, 4)


def _lysmer(asm, block: Block, side: str) -> None:
    pairs, els = _edge_nodes(block, side)
    D = block.D[els]
    vp, vs = np.sqrt(D[:, 0, 0] / block.rho[els]), np.sqrt(D[:, 2, 2] / block.rho[els])
    C = quad.lysmer_edge(block.nodes[pairs], block.rho[els], vp, vs, block.width[els])
    asm.add("C", _edge_dofs(block, pairs), C, ground=True)


def _base(asm, block: Block, base: str, base_depth: float) -> None:
    bottom = block.column[:, -1]
    if base == "fixed":
        asm.fix(np.concatenate([block.ux[bottom], block.uz[bottom]]))
        return
    _lysmer(asm, block, "base")
    pairs, els = _edge_nodes(block, "base")
    D = block.D[els]
    # the same edge lumping as the dashpots, with the springs per area in place of rho V
    Kb = quad.lysmer_edge(block.nodes[pairs], 1.0, D[:, 0, 0] / base_depth, D[:, 2, 2] / base_depth,
                          block.width[els])
    asm.add("K", _edge_dofs(block, pairs), Kb, ground=True)


def _end(asm, block: Block, side: str, cond: str) -> None:
    col = block.column[0 if side == "left" else -1]
    if cond == "rollers":
        asm.fix(block.ux[col])
    elif cond == "fixed":
        asm.fix(np.concatenate([block.ux[col], block.uz[col]]))
    elif cond == "absorbing":
        _lysmer(asm, block, side)
    elif cond != "shared":
        raise ValueError(f"unknown end condition {cond!r}")


# --------------------------------------------------------------------------- the kind
class Continuum:
    kind = "continuum"
    Params = ContinuumParams
    Layer = LayerParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        """The WJ-8 fastener of the double-block track the default stack models (the
        `double_block` kind's: 3.75e7 N/m, 4.77e4 N.s/m, 0.65 m)."""
        return double_block_fastener()

    @classmethod
    def monitor_layers(cls, params) -> tuple:
        """The monitor layers of its stack: the top surfaces of `monitor_tops`."""
        return tuple(monitor_tops(params.layers))

    @classmethod
    def layers(cls, params, path: str = "layers") -> list:
        """The checked layer list of a params instance (tables read on the fly)."""
        problems: list = []
        out = read_layers(params.layers, path, problems, cls.Layer)
        raise_if(problems, "continuum layers")
        return out

    @classmethod
    def check(cls, section, problems) -> None:
        p, path = section.params, f"section[{section.index}]"
        if _layer_tables(p.layers):
            return  # reported by the reader
        p.layers = read_layers(p.layers, path, problems, cls.Layer)
        s = section.fastener.spacing
        grid = grid_x(section.x0, section.x1, s, p.element_length)
        _check_aspect(grid, p.layers, path, problems)
        per_bay = int(math.ceil(s / p.element_length - 1e-9))
        if per_bay > section.elements_per_bay:
            # DOFs are ordered by x: a rail element spanning k grid lines puts k columns of
            # continuum DOFs inside the band
            problems.append(warning(f"{path}.element_length", f"gives {per_bay} elements per "
                                    f"fastener bay but the rail has elements_per_bay = "
                                    f"{section.elements_per_bay}: each rail element spans several "
                                    f"grid lines and the bandwidth grows with them (set "
                                    f"elements_per_bay = {per_bay})", p.element_length))

    @classmethod
    def check_pair(cls, left, right, problems) -> None:
        """Continuum-like neighbours share their end nodes: their stacks must meet at equal depths."""
        if not (is_continuum(left) and is_continuum(right)):
            return
        if cls is not left.substructure:  # both classes are asked: the left one reports
            return
        a, b = left.params.layers, right.params.layers
        if _layer_tables(a) or _layer_tables(b) or not all(isinstance(t, LayerParams) for t in a + b):
            return
        ka, kb = node_rows(a), node_rows(b)
        same = len(ka) == len(kb) and all(abs(p[0] - q[0]) < 1e-6 and p[1] == q[1] for p, q in zip(ka, kb))
        if not same:
            def show(rows):
                return [round(d, 6) if not c else f"{round(d, 6)} (tensionless)" for d, c, _ in rows]
            problems.append(problem(f"section[{right.index}].layers", f"must meet section["
                                    f"{left.index}] at equal node depths to share its end nodes: "
                                    f"{show(ka)} there, {show(kb)} here (m; thicknesses, elements "
                                    f"and tensionless interfaces must match)"))

    @classmethod
    def end_conditions(cls, ctx: Context) -> dict:
        p = ctx.section.params
        return {side: "shared" if is_continuum(nb) else p.ends
                for side, nb in (("left", ctx.left), ("right", ctx.right))}

    @classmethod
    def materials(cls, block: Block, layers, section) -> None:
        """Change element materials beyond the layers' (a transition's wedge, graded layers)."""

    @classmethod
    def build(cls, ctx: Context) -> Support:
        sec = ctx.section
        p = sec.params
        layers = cls.layers(p, f"section[{sec.index}].layers")
        block = mesh_block(grid_x(sec.x0, sec.x1, sec.fastener.spacing, p.element_length), layers)
        cls.materials(block, layers, sec)
        return build_block(ctx, block, layers, p.base, p.base_depth, cls.end_conditions(ctx))


def _check_aspect(grid, layers, path, problems) -> None:
    dx_max, dx_min = float(np.diff(grid).max()), float(np.diff(grid).min())
    for k, lay in enumerate(layers):
        if not isinstance(lay, LayerParams) or positive(lay.thickness) or integer_at_least(1)(lay.elements):
            continue
        dz = lay.thickness / int(lay.elements)
        ratio = max(dx_max / dz, dz / dx_min)
        if ratio > MAX_ASPECT:
            problems.append(warning(f"{path}.layers[{k}].elements", f"element aspect ratio "
                                    f"{ratio:.1f} > {MAX_ASPECT:g} (element {dz:g} m thick, "
                                    f"{dx_min:g}..{dx_max:g} m long): stresses lose accuracy; "
                                    f"adjust elements or element_length", lay.elements))
