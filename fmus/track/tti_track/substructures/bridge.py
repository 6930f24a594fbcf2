"""`bridge`: the track on bridge girders - simply supported or continuous spans on bearings on piers.

Per rail, from the top:

    fasteners -> track bed (a beam per girder: the double-block bed, or any bed given by bed.*)
              -> interface bed/girder: bonded or tensionless
              -> girder: a beam per girder, spanning `girder.spans` spans (1: simply supported)
              -> bearings (vertical spring-dampers) under the girder at every support
              -> supports: the abutments at the section's ends are rigid ground; the piers in
                 between are rigid, or elastic (a mass on a spring-damper to the ground)

Along x the section is a row of equal cells, one girder each: a half gap, the girder (overhang,
the spans, overhang), a half gap. Neighbouring girders share the pier between them (each rests on
its own bearing on it). Girder and bed have nodes at the fasteners, the bearings and the girder
ends, every bay divided into the section's `elements_per_bay` elements. The rail runs on over the
gaps between girders: a fastener in a gap sits on the end node of its cell's bed (at most half a
gap, a few cm, from the girder end).

Precamber (with gravity): a girder is cast cambered by its dead-load deflection, so that under its
own weight and the bed's it is level and the track on it straight (the track is laid and adjusted
on the loaded girder). The camber is the initial shape -w of the girder's elements, w the
deflection of the girder alone on its bearings (in series with elastic piers; a pier shared by
two girders counted for each) under the dead load q = (girder + bed + blocks) g: the load
-K_girder w that comes with the self-weight (Assembler.dead_load). It cancels the girder's bending
under q; the bearings still compress, and the rail's own weight (not known here, 0.7 % of q by
default) still bends it a little. A continuous girder also follows its bearings' unequal
compression (a middle support carries more): with the defaults and two spans 0.37 mm at midspan,
7.5 % of the straight girder's sag. Without gravity nothing changes.

Girder damping: stiffness-proportional, C = (2 zeta / omega_1) K on the girder's and the bed's
elements (the span's damping, bed included), with
omega_1 the closed-form first bending frequency of one span with its bed on it,
(pi / span)^2 sqrt((EI_girder + EI_bed) / (m_girder + m_bed)) (equal continuous spans have the same
first frequency): zeta in that mode, zeta * omega / omega_1 in the others. The rail's mass and the
bearings' compliance lower the real first frequency (by 0.3 % and 4 % with the defaults: 5.02 Hz
instead of 5.26 Hz), and the mode's damping ratio with it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..beam import beam_stiffness, line_matrix
from ..params import FastenerParams
from ..schema import (boolean, group, integer_at_least, non_negative, one_of, param, positive,
                      problem)
from .base import Context, ForceProbe, Support
from .double_block import double_block_fastener
from .layers import (BedParams, Layer, contact, fastener_nodes, grid, interface, layer,
                     support_force)


def _ratio(v):
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v < 1.0
    return None if ok else "must be a number in [0, 1) (a damping ratio)"


@dataclass
class GirderParams:
    """Girder, per rail: a quarter of a double-track girder (two tracks, two rails each).

    Default: the Chinese standard 32 m simply supported prestressed-concrete box girder of
    350 km/h double-track lines (32.6 m girder, 31.5 m calculation span, 3.05 m deep single-cell
    box, 12 m deck; standard drawing Tongqiao (2008) 2322A, dimensions as recalled). C50 concrete,
    E = 3.55e10 Pa (TB 10092-2017, railway bridge concrete). Mid-span section about A = 8.9 m2,
    I = 10.9 m4 (estimated here from those dimensions with the webs and haunches; train-bridge
    studies of this girder use 10-11 m4): EI = 3.55e10 * 10.9 / 4 = 9.67e10 N.m2 per rail. Mass:
    the girder 8.9 m2 * 2600 kg/m3 (prestressed concrete, 26 kN/m3 in TB 10002) = 23.1 t/m plus
    the deck equipment besides the modelled track beds (parapets, cable troughs, protective
    layer: about 8 t/m, the 120-140 kN/m second-stage dead load of these girders less the two
    track beds), per rail (23.1 + 8) / 4 = 7785 kg/m. With the bed and the rail the span's first
    frequency is 5.26 Hz, inside the EN 1991-2 (Fig. 6.10) range 3.06-7.17 Hz for 31.5 m.
    Damping ratio 0.02 as used for Chinese PC box girders in train-bridge analyses (Xia & Zhang;
    EN 1991-2 Table 6.6 gives 1 % as the design lower bound for prestressed spans >= 20 m).
    """

    EI: float = param(9.67e10, "N.m2", "bending stiffness per rail", positive)
    mass: float = param(7785.0, "kg/m", "mass per length per rail (with the deck equipment that is "
                        "not modelled as track)", positive)
    damping_ratio: float = param(0.02, "1", "damping ratio at the first bending frequency "
                                 "(stiffness-proportional damping)", _ratio)
    spans: int = param(1, "1", "spans per girder: 1 = simply supported, n > 1 = continuous over n "
                       "spans", integer_at_least(1))
    overhang: float = param(0.55, "m", "girder end beyond its end bearing", non_negative)
    precamber: bool = param(True, "", "cast with a camber equal to its dead-load deflection, so that "
                            "with gravity it is level under its own and the bed's weight (false: "
                            "a straight girder that sags)", boolean)


@dataclass
class BearingParams:
    """Vertical bearing under a girder end, per rail: half a bearing (a double-track box girder
    end stands on two bearings, shared by four rails). Pot bearing of the 5000 kN class: TB/T
    2331-2013 allows at most 2 mm vertical compression under the design load, so at least
    5e6 / 2e-3 = 2.5e9 N/m per bearing, 1.25e9 N/m per rail (as recalled). Damping: loss factor
    0.1 of the elastomer at the girder's first frequency 5.26 Hz, 0.1 * k / (2 pi 5.26)
    = 3.78e6 N.s/m (an estimate: no published value found)."""

    stiffness: float = param(1.25e9, "N/m", "vertical bearing stiffness per rail", positive)
    damping: float = param(3.78e6, "N.s/m", "vertical bearing damping per rail", non_negative)


@dataclass
class PierParams:
    """Elastic pier (piers = "elastic"), per rail: a quarter of a pier carrying a double-track
    girder end on each side. Estimates for a 10 m solid pier of 7 m2 in C35 (E = 3.3e10 Pa,
    TB 10092-2017): axial stiffness E A / h = 2.31e10 N/m, a quarter 5.78e9 N/m; a third of its
    mass (Rayleigh, first axial mode) 2500 * 70 / 3 = 58.3 t, a quarter 14583 kg; damping ratio
    0.05 in that mode, 2 * 0.05 * sqrt(k m) = 9.18e5 N.s/m. Foundation compliance not included."""

    stiffness: float = param(5.78e9, "N/m", "pier stiffness to the ground per rail", positive)
    mass: float = param(14583.0, "kg", "pier mass at its top per rail", positive)
    damping: float = param(9.18e5, "N.s/m", "pier damping to the ground per rail", non_negative)


@dataclass
class BridgeParams:
    """Bridge girders with the track on them, per rail (see the groups for the sources).

    Defaults: 31.5 m spans (the 32 m standard span: 32.6 m girders with 0.55 m overhangs), 0.1 m
    between girder ends, so one girder per 32.7 m. The track on the girder: the CRTS I double-block
    bed (BedParams) on a 0.1 m C40 protective layer: the layer's compressibility E / h = 3.25e10 /
    0.1 = 3.25e11 N/m3 over half the bed width 1.4 m = 4.55e11 N/m2; damping loss factor 0.1 at
    the bed's bounce frequency, 0.1 * sqrt(k * bed.mass) = 2.03e6 N.s/m2 (an assumption).
    """

    span: float = param(31.5, "m", "span: distance between the bearings of a span", positive)
    gap: float = param(0.1, "m", "gap between neighbouring girder ends (half of it at each "
                       "abutment)", non_negative)
    girder: GirderParams = group(GirderParams, "the girder")
    bearing: BearingParams = group(BearingParams, "the bearings")
    piers: str = param("rigid", "", "rigid | elastic (pier.* below)", one_of("rigid", "elastic"))
    pier: PierParams = group(PierParams, "elastic piers")
    block_mass: float = param(0.0, "kg", "mass lumped at each rail seat beyond the bed's own",
                              non_negative)
    bed: BedParams = group(BedParams, "the track bed on the girder")
    interface: str = param("bonded", "", "bed on the girder: bonded | tensionless", contact)
    interface_stiffness: float = param(4.55e11, "N/m2", "bed/girder interface stiffness per metre "
                                       "of track", positive)
    interface_damping: float = param(2.03e6, "N.s/m2", "bed/girder interface damping per metre of "
                                     "track", non_negative)

    @property
    def cell(self) -> float:
        """Length of track per girder [m]."""
        return self.girder.spans * self.span + 2 * self.girder.overhang + self.gap

    def first_frequency(self, spacing: float) -> float:
        """Closed-form first bending frequency [rad/s] of one span with its track bed (girder
        and bed bending together, the block masses spread over the fastener spacing [m])."""
        EI = self.girder.EI + self.bed.E * self.bed.I
        mass = self.girder.mass + self.bed.mass + self.block_mass / spacing
        return (np.pi / self.span) ** 2 * np.sqrt(EI / mass)


class Bridge:
    kind = "bridge"
    Params = BridgeParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        return double_block_fastener()

    @staticmethod
    def check(section, problems) -> None:
        p, path = section.params, f"section[{section.index}]"
        length = section.x1 - section.x0
        n = length / p.cell
        if not (abs(n - round(n)) < 1e-6 and round(n) >= 1):
            problems.append(problem(f"{path}.x", f"the bridge ({length:g} m) must hold a whole "
                                    f"number of girders of girder.spans * span + 2 * "
                                    f"girder.overhang + gap = {p.cell:g} m",
                                    [section.x0, section.x1]))
        if p.span < section.fastener.spacing:
            problems.append(problem(f"{path}.span", "must be at least one fastener bay "
                                    f"(fastener.spacing = {section.fastener.spacing:g} m)", p.span))

    @staticmethod
    def monitor_layers(params) -> tuple:
        """slab = the track bed on the girder, girder (its bearings below it)."""
        return ("slab", "girder")

    @staticmethod
    def build(ctx: Context) -> Support:
        asm, sec, xf = ctx.asm, ctx.section, ctx.fasteners
        p, g = sec.params, sec.params.girder
        h = sec.fastener.spacing / sec.elements_per_bay
        n = int(round((sec.x1 - sec.x0) / p.cell))
        beta = 2.0 * g.damping_ratio / p.first_frequency(sec.fastener.spacing)
        n_supports = n * g.spans + 1
        pier = {}  # support index -> its DOF (abutments and rigid piers: fixed to the ground)

        def support(i: int, x: float) -> int:
            if i not in pier:
                d = asm.dofs([x], 3)
                if p.piers == "elastic" and 0 < i < n_supports - 1:
                    asm.spring("M", d, None, p.pier.mass)
                    asm.spring_damper(d, None, p.pier.stiffness, p.pier.damping)
                else:
                    asm.fix(d)
                pier[i] = int(d[0])
            return pier[i]

        cells, beds, girders, bearings = [], [], [], []
        below = np.full(xf.size, -1)
        for c in range(n):
            c0 = sec.x0 + c * p.cell
            c1 = sec.x1 if c == n - 1 else c0 + p.cell
            g0, g1 = c0 + 0.5 * p.gap, c1 - 0.5 * p.gap
            xb = g0 + g.overhang + p.span * np.arange(g.spans + 1)
            own = (xf >= c0 - 1e-9) & ((xf < c1 - 1e-9) | (c == n - 1))
            x = grid(g0, g1, np.concatenate([np.clip(xf[own], g0, g1), xb]), h)
            bed = layer(asm, x, 1, p.bed.E * p.bed.I, p.bed.mass, beta)
            girder = layer(asm, x, 2, g.EI, g.mass, beta)
            interface(asm, bed, girder, p.interface_stiffness, p.interface_damping, p.interface,
                      f"{ctx.label} bed/girder")
            if g.precamber:  # supports: bearing, in series with an elastic pier
                on_pier = [p.piers == "elastic" and 0 < c * g.spans + j < n_supports - 1
                           for j in range(g.spans + 1)]
                k_s = [1.0 / (1.0 / p.bearing.stiffness + (1.0 / p.pier.stiffness if e else 0.0))
                       for e in on_pier]
                _precamber(asm, girder, g.EI, p, sec.fastener.spacing, xb, np.array(k_s))
            for j, xj in enumerate(xb):
                i = c * g.spans + j
                at = girder.nodes[girder.node([xj])[0], 0]
                # a pier between two girders stands in the middle of the gap
                xs = c0 if (j == 0 and c > 0) else c1 if (j == g.spans and c < n - 1) else xj
                s = support(i, xs)
                asm.spring_damper(np.array([at]), np.array([s]), p.bearing.stiffness,
                                  p.bearing.damping)
                bearings.append((xj, at, s))
            below[own] = fastener_nodes(bed, xf[own])
            cells.append(c0)
            beds.append(bed)
            girders.append(girder)
        if p.block_mass > 0:
            asm.spring("M", below, None, p.block_mass)
        cells = np.array(cells)

        def cell_of(xq: float) -> int:
            return int(np.clip(np.searchsorted(cells, xq, side="right") - 1, 0, n - 1))

        bx = np.array([b[0] for b in bearings])
        top = np.array([b[1] for b in bearings])
        foot = np.array([b[2] for b in bearings])

        def bearing_forces(U):
            """Spring force of every bearing [N], compression positive."""
            return {"x": bx.tolist(), "force": (p.bearing.stiffness * (U[top] - U[foot])).tolist()}

        def bearing_force(xq, depth=0.0):
            """The nearest bearing [N] (per support): k (z_girder - z_pier) + c (v - v_pier)."""
            j = int(np.argmin(np.abs(bx - xq)))
            w = np.array([1.0, -1.0])
            return ForceProbe(np.array([top[j], foot[j]]), p.bearing.stiffness * w,
                              p.bearing.damping * w)

        return Support(below=below,
                       probes={"layer": lambda xq, depth: beds[cell_of(xq)].probe(xq),
                               "bridge": lambda xq, depth: girders[cell_of(xq)].probe(xq),
                               "slab.F": lambda xq, depth: support_force(
                                   beds[cell_of(xq)], girders[cell_of(xq)], p.interface_stiffness,
                                   p.interface_damping, p.interface, xq),
                               "girder.F": bearing_force},
                       fields={"bearings": bearing_forces})


def _precamber(asm, girder: Layer, EI: float, p: BridgeParams, spacing: float, xb,
               k_support: np.ndarray) -> None:
    """The camber's load -K w on the girder (with gravity only): w is the girder's deflection on
    its supports at xb [m] (springs k_support [N/m] to the ground) under its dead load (girder,
    bed and blocks per length). K w has no part from a rigid motion of the girder, so the
    supports only matter where they give way unequally (continuous girders)."""
    from ..layout import GRAVITY  # the layout imports the kinds

    q = GRAVITY * (p.girder.mass + p.bed.mass + p.block_mass / spacing)
    n, le, el = girder.x.size, girder.le, np.arange(girder.x.size - 1)
    idx = np.stack([2 * el, 2 * el + 1, 2 * el + 2, 2 * el + 3], -1)  # local (z, theta) numbering
    Ke = beam_stiffness(EI, le)
    K = np.zeros((2 * n, 2 * n))
    f = np.zeros(2 * n)
    for e in range(n - 1):
        K[np.ix_(idx[e], idx[e])] += Ke[e]
    np.add.at(f, idx, line_matrix(q, le) @ np.array([1.0, 0.0, 1.0, 0.0]))  # consistent q
    Ks = K.copy()
    zs = 2 * girder.node(xb)
    Ks[zs, zs] += k_support
    w = np.linalg.solve(Ks, f)
    asm.dead_load(girder.nodes.ravel(), -K @ w)
