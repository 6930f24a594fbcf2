"""`double_block`: CRTS I double-block ballastless track on subgrade.

The rail seats sit on sleeper blocks cast into a concrete track bed; the bed rests on a
hydraulically bound supporting layer (the base), the base on the subgrade. Per rail, from the top:

    fasteners -> block masses (lumped at the rail seats, on the bed's nodes)
              -> track bed: a beam (with joints if the design has them, see joint_pitch)
              -> interface bed/base: distributed spring-damper, bonded or tensionless
              -> base: a beam
              -> subgrade: distributed spring-damper to the ground, bonded or tensionless

Bed and base have nodes at the fasteners and at the section ends, every bay divided into the
section's `elements_per_bay` elements. The bed and the base are continuous into a neighbouring
`double_block` section (their end nodes are tied). A tensionless subgrade is the subgrade
surface: a settlement `at = "surface"` opens it by s(x); `at = "base"` moves the ground under it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import FastenerParams
from ..schema import group, non_negative, param, positive, problem
from .base import Context, Support
from .layers import (BedParams, contact, fastener_nodes, foundation, grid, interface, layer,
                     support_force)


def double_block_fastener() -> FastenerParams:
    """WJ-8 fastener of CRTS I double-block track: static node stiffness 25 kN/mm (the middle of
    the 20-30 kN/mm TB/T 3395.5 gives for WJ-8 with the type B pad under the base plate, lines
    for passenger trains only) times the dynamic-to-static ratio 1.5 the same standard allows, so
    3.75e7 N/m; damping 4.77e4 N.s/m (the project's CRTS fastener, Zhai's group); blocks at
    0.65 m (TB 10621-2014: double-block sleepers at 650 mm). Values as recalled, not re-checked in
    this project."""
    return FastenerParams(stiffness=3.75e7, damping=4.77e4, spacing=0.65)


@dataclass
class BaseParams:
    """Hydraulically bound supporting layer (HGT) under the bed, per rail (half of it).

    3.4 m wide x 0.3 m thick (CRTS I double-block track on subgrade, TB 10621-2014, as recalled):
    I = 3.4 * 0.3^3 / 12 / 2 = 3.825e-3 m4; E = 5.0e9 Pa (the HGT modulus of the German
    ballastless-track design, Eisenmann & Leykauf, Betonkalender 2000, as recalled); density
    2300 kg/m3 (cement-bound crushed stone; an assumption): 2300 * 3.4 * 0.3 / 2 = 1173 kg/m."""

    E: float = param(5.0e9, "Pa", "Young's modulus of the supporting layer", positive)
    I: float = param(3.825e-3, "m4", "second moment of area of the supporting layer, per rail",
                     positive)
    mass: float = param(1173.0, "kg/m", "supporting layer mass per length, per rail", positive)


@dataclass
class DoubleBlockParams:
    """CRTS I double-block ballastless track on subgrade, per rail.

    block_mass: the blocks are cast into the bed section, whose mass (bed.mass) already counts
    their concrete, so 0 by default; give the part of a block outside the bed section.
    Bed: see BedParams (continuous: on subgrade the CRTS I bed is cast continuously, its transverse
    false joints leave the reinforcement continuous; joint_pitch > 0 models free joints).
    Interface bed/base: the compressibility of the supporting layer through its thickness,
    E_base / h_base = 5.0e9 / 0.3 = 1.667e10 N/m3, over half the bed width 1.4 m = 2.333e10 N/m2;
    damping: loss factor 0.1 at the bed's bounce frequency on it, 0.1 * sqrt(k * bed.mass)
    (an assumption for a cement-bound layer). Subgrade: K30 = 190 MPa/m (TB 10621-2014 minimum for
    the subgrade bed of ballastless track) times half the base width 1.7 m = 3.23e8 N/m2; damping:
    loss factor 0.1 at the bounce frequency of rail + bed + base on it, 0.1 * sqrt(k * 2143.6 kg/m)
    = 8.32e4 N.s/m2 (as the slab kind).
    """

    block_mass: float = param(0.0, "kg", "mass lumped at each rail seat beyond the bed's own "
                              "(the part of a sleeper block outside the bed section)", non_negative)
    bed: BedParams = group(BedParams, "the concrete track bed")
    joint_pitch: float = param(0.0, "m", "distance between bed joints, a multiple of the fastener "
                               "spacing (joints at mid-bay); 0 = a continuous bed", non_negative)
    joint_shear: float = param(0.0, "N/m", "shear spring across a bed joint (0: free joint)",
                               non_negative)
    joint_bending: float = param(0.0, "N.m/rad", "bending spring across a bed joint (0: free joint)",
                                 non_negative)
    interface: str = param("bonded", "", "bed on the base: bonded | tensionless (the bed may lift "
                           "off the base)", contact)
    interface_stiffness: float = param(2.333e10, "N/m2", "bed/base interface stiffness per metre of "
                                       "track", positive)
    interface_damping: float = param(4.61e5, "N.s/m2", "bed/base interface damping per metre of "
                                     "track", non_negative)
    base: BaseParams = group(BaseParams, "the hydraulically bound supporting layer")
    subgrade: str = param("bonded", "", "base on the subgrade: bonded | tensionless (the subgrade "
                          "surface: the base may lift off; a settlement at = surface opens it)",
                          contact)
    subgrade_stiffness: float = param(3.23e8, "N/m2", "subgrade stiffness per metre of track",
                                      positive)
    subgrade_damping: float = param(8.32e4, "N.s/m2", "subgrade damping per metre of track",
                                    non_negative)


class DoubleBlock:
    kind = "double_block"
    Params = DoubleBlockParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        return double_block_fastener()

    @staticmethod
    def check(section, problems) -> None:
        p, s = section.params, section.fastener.spacing
        ratio = p.joint_pitch / s
        if p.joint_pitch > 0 and not (abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio)
                                      and round(ratio) >= 1):
            problems.append(problem(f"section[{section.index}].joint_pitch", "must be 0 (continuous "
                                    f"bed) or an integer multiple of fastener.spacing = {s:g} m",
                                    p.joint_pitch))

    @staticmethod
    def monitor_layers(params) -> tuple:
        """slab = the track bed, base = the supporting layer, subgrade = the foundation under it
        (its surface moves with the base)."""
        return ("slab", "base", "subgrade")

    @staticmethod
    def build(ctx: Context) -> Support:
        asm, sec, xf = ctx.asm, ctx.section, ctx.fasteners
        p, s = sec.params, sec.fastener.spacing
        x0, x1 = sec.x0, sec.x1
        cuts = [x0]
        if p.joint_pitch > 0:  # joints at mid-bay after every joint_pitch of fasteners
            n = int(round(p.joint_pitch / s))
            k = 1
            while x0 + (k * n - 0.5) * s < x1 - 1e-9 * s:
                cuts.append(x0 + (k * n - 0.5) * s)
                k += 1
        cuts.append(x1)
        x = grid(x0, x1, np.concatenate([xf, cuts]), s / sec.elements_per_bay)
        base = layer(asm, x, 2, p.base.E * p.base.I, p.base.mass)
        foundation(asm, base, p.subgrade_stiffness, p.subgrade_damping, p.subgrade,
                   f"{ctx.label} base/subgrade")
        beds = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            bed = layer(asm, x[(x >= a - 1e-9) & (x <= b + 1e-9)], 1, p.bed.E * p.bed.I, p.bed.mass)
            interface(asm, bed, base, p.interface_stiffness, p.interface_damping, p.interface,
                      f"{ctx.label} bed/base")
            if beds:  # the joint to the previous bed unit
                for dof, k_joint in ((0, p.joint_shear), (1, p.joint_bending)):
                    if k_joint > 0:
                        asm.spring("K", beds[-1].nodes[-1:, dof], bed.nodes[:1, dof], k_joint)
            beds.append(bed)
        starts = np.array([bed.x[0] for bed in beds])

        def bed_at(xq: float):
            return beds[int(np.clip(np.searchsorted(starts, xq, side="right") - 1, 0, len(beds) - 1))]

        below = np.array([fastener_nodes(bed_at(xi), np.array([xi]))[0] for xi in xf], dtype=int)
        if p.block_mass > 0:
            asm.spring("M", below, None, p.block_mass)

        def ends(bed, base_node):
            return {("bed", "z"): bed[0], ("bed", "r"): bed[1],
                    ("base", "z"): base_node[0], ("base", "r"): base_node[1]}

        def subgrade_force(xq, depth=0.0):
            return support_force(base, None, p.subgrade_stiffness, p.subgrade_damping,
                                 p.subgrade, xq)

        return Support(below=below,
                       probes={"layer": lambda xq, depth: bed_at(xq).probe(xq),
                               "base": lambda xq, depth: base.probe(xq),
                               "subgrade": lambda xq, depth: base.probe(xq),
                               "slab.F": lambda xq, depth: support_force(
                                   bed_at(xq), base, p.interface_stiffness, p.interface_damping,
                                   p.interface, xq),
                               "base.F": subgrade_force, "subgrade.F": subgrade_force},
                       ends={"left": ends(beds[0].nodes[0], base.nodes[0]),
                             "right": ends(beds[-1].nodes[-1], base.nodes[-1])})
