"""`slab`: CRTS II-type slab track - slab beams with joints, CA mortar, a base beam, the subgrade.

Slabs of pitch `length` (a multiple of the fastener spacing) are Euler-Bernoulli beams with
nodes at their fasteners and ends; the joints sit at mid-bay between slabs, where neighbouring
slabs are connected by a shear spring (on z) and a bending spring (on theta). The CA mortar is a
distributed spring-damper between slab and base (consistent Winkler matrices coupling the slab
element and the base element below it), the base a continuous beam with nodes at all slab node
positions, the subgrade a distributed spring-damper under the base. Per rail: half the slab and
base of the double-track section's one track.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..beam import beam_stiffness, line_matrix
from ..params import FastenerParams
from ..schema import non_negative, param, positive, problem
from .base import Context, Support, beam_elements, beam_probe, spring_force


@dataclass
class SlabParams:
    """CRTS II-type slab track below the fasteners, per rail (half of the slab and base).

    Slab: C55 precast slab 6.45 m x 2.55 m x 0.2 m (Hindawi Shock Vib. 2021, 5562152, Table 3:
    E 3.6e10 Pa, I 1.7e-3 m4, A 0.51 m2, 2500 kg/m3), per rail half of I and of the mass
    (2500 * 0.51 / 2 = 637.5 kg/m). Joint: CRTS II slabs are connected in the 0.05 m joint, so it
    is a 0.05 m piece of the slab section (shear G*A/l with G = E/2.4, bending E*I/l); 0 and 0 for
    free slab ends (CRTS I-like). CA mortar 3.79e11 N/m2 for the slab width (same table), loss
    factor 0.2 as viscous damping at the slab's bounce frequency on the mortar
    (0.2 * sqrt(k * slab mass)). Base 3.25 m x 0.3 m (same table: E 3.0e10 Pa, I 7.3125e-3 m4,
    A 0.975 m2). Subgrade K30 = 190 MPa/m (TB 10621 minimum for high-speed subgrade beds) times
    half the base width 1.625 m; loss factor 0.1 at the bounce frequency of rail + slab + base.
    """

    E: float = param(3.6e10, "Pa", "Young's modulus of the slab", positive)
    I: float = param(8.5e-4, "m4", "second moment of area of the slab, per rail", positive)
    mass: float = param(637.5, "kg/m", "slab mass per length, per rail", positive)
    length: float = param(6.5, "m", "slab pitch (6.45 m slab + 0.05 m joint), a multiple of the "
                          "fastener spacing", positive)
    joint_shear: float = param(7.65e10, "N/m", "shear spring of the joint between slabs", non_negative)
    joint_bending: float = param(6.12e8, "N.m/rad", "bending spring of the joint between slabs",
                                 non_negative)
    mortar_stiffness: float = param(1.895e11, "N/m2", "CA mortar stiffness per metre of track",
                                    positive)
    mortar_damping: float = param(2.2e6, "N.s/m2", "CA mortar damping per metre of track", non_negative)
    base_E: float = param(3.0e10, "Pa", "Young's modulus of the base layer", positive)
    base_I: float = param(3.65625e-3, "m4", "second moment of area of the base, per rail", positive)
    base_mass: float = param(1218.75, "kg/m", "base mass per length, per rail", positive)
    subgrade_stiffness: float = param(3.0875e8, "N/m2", "subgrade stiffness per metre of track",
                                      positive)
    subgrade_damping: float = param(7.7e4, "N.s/m2", "subgrade damping per metre of track",
                                    non_negative)

    def check(self, fastener: FastenerParams, path: str, problems: list) -> None:
        ratio = self.length / fastener.spacing
        if not (abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1):
            problems.append(problem(f"{path}.length", f"must be an integer multiple of "
                                    f"fastener.spacing = {fastener.spacing} m", self.length))


class Slab:
    kind = "slab"
    Params = SlabParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        return FastenerParams()

    @staticmethod
    def check(section, problems) -> None:
        section.params.check(section.fastener, f"section[{section.index}]", problems)

    @staticmethod
    def monitor_layers(params) -> tuple:
        """slab, base and the Winkler subgrade (its surface moves with the base)."""
        return ("slab", "base", "subgrade")

    @staticmethod
    def build(ctx: Context) -> Support:
        asm, sec, xf = ctx.asm, ctx.section, ctx.fasteners
        sl = sec.params
        s = sec.fastener.spacing
        n_s = int(round(sl.length / s))
        x0, x1 = sec.x0, sec.x1
        # segments of n_s fasteners; joints at mid-bay between segments
        cuts = [x0]
        k = 1
        while x0 + (k * n_s - 0.5) * s < x1 - 1e-9 * s:
            cuts.append(x0 + (k * n_s - 0.5) * s)
            k += 1
        cuts.append(x1)
        seg_nodes = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            inside = xf[(xf > a + 1e-9 * s) & (xf < b - 1e-9 * s)]
            seg_nodes.append(np.concatenate([[a], inside, [b]]))
        base_x = x0 + np.unique(np.round((np.concatenate(seg_nodes) - x0) / s, 9)) * s
        base = asm.beam_dofs(base_x, 2)
        le_base = np.diff(base_x)
        base_el = beam_elements(base)
        asm.add("K", base_el, beam_stiffness(sl.base_E * sl.base_I, le_base))
        asm.add("M", base_el, line_matrix(sl.base_mass, le_base))
        asm.add("K", base_el, line_matrix(sl.subgrade_stiffness, le_base), ground=True)
        asm.add("C", base_el, line_matrix(sl.subgrade_damping, le_base), ground=True)
        base_index = {round((x - x0) / s, 6): i for i, x in enumerate(base_x)}

        under = np.full(xf.size, -1)
        fastener_index = {round((x - x0) / s, 6): j for j, x in enumerate(xf)}
        el_x0, el_le, el_dofs = [], [], []
        prev_end = None
        for nodes in seg_nodes:
            d = asm.beam_dofs(nodes, 1)
            le = np.diff(nodes)
            sel = beam_elements(d)
            asm.add("K", sel, beam_stiffness(sl.E * sl.I, le))
            asm.add("M", sel, line_matrix(sl.mass, le))
            bi = np.array([base_index[round((x - x0) / s, 6)] for x in nodes])
            bel = np.stack([base[bi[:-1], 0], base[bi[:-1], 1], base[bi[1:], 0], base[bi[1:], 1]], -1)
            pair = np.concatenate([sel, bel], -1)
            for which, q in (("K", sl.mortar_stiffness), ("C", sl.mortar_damping)):
                W = line_matrix(q, le)
                asm.add(which, pair, np.block([[W, -W], [-W, W]]))
            for i, x in enumerate(nodes):
                j = fastener_index.get(round((x - x0) / s, 6))
                if j is not None and under[j] < 0:
                    under[j] = d[i, 0]
            if prev_end is not None:  # joint springs to the previous slab
                asm.spring("K", np.array([prev_end[0]]), np.array([d[0, 0]]), sl.joint_shear)
                asm.spring("K", np.array([prev_end[1]]), np.array([d[0, 1]]), sl.joint_bending)
            prev_end = d[-1]
            el_x0.append(nodes[:-1])
            el_le.append(le)
            el_dofs.append(sel)
        el_x0, el_le, el_dofs = map(np.concatenate, (el_x0, el_le, el_dofs))

        def slab_at(x, depth=0.0):
            return beam_probe(el_x0, el_le, el_dofs, x)

        def base_at(x, depth=0.0):
            return beam_probe(base_x[:-1], le_base, base_el, x)

        def subgrade_force(x, depth=0.0):  # N/m: the subgrade springs under the base
            return spring_force(base_at(x), None, sl.subgrade_stiffness, sl.subgrade_damping)

        return Support(below=under,
                       probes={"layer": slab_at, "base": base_at, "subgrade": base_at,
                               "slab.F": lambda x, depth: spring_force(
                                   slab_at(x), base_at(x), sl.mortar_stiffness, sl.mortar_damping),
                               "base.F": subgrade_force, "subgrade.F": subgrade_force})
