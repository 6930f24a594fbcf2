"""`ballast`: ballasted track - Zhai's five-parameter model below each rail seat.

One sleeper mass per fastener (half sleeper, 1 DOF) on a ballast spring-damper to a ballast mass,
a subgrade spring-damper from the ballast mass to the ground, and shear spring-dampers between
neighbouring ballast masses (the interlocking of the ballast).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..params import FastenerParams, preset_fastener
from ..schema import non_negative, param, positive
from .base import Context, Support, nearest_probe, spring_force


@dataclass
class BallastParams:
    """Ballasted track below the fasteners, per rail seat (half sleeper), Zhai's five-parameter
    model: a typical Chinese ballasted line with concrete sleepers at 0.6 m (Zhai, Wang & Lin,
    J. Sound Vib. 270 (2004) 673-683; Zhai, Vehicle-Track Coupled Dynamics, Springer 2020, ch. 2),
    quoted from those tables as recalled, not re-checked in this project. Ballast mass: Zhai's
    pyramid formula rho*h*(le*lb + (le+lb)*h*tan(a) + 4/3*h^2*tan(a)^2) with rho 1800 kg/m3,
    h 0.35 m, le 0.95 m, lb 0.273 m, a 35 deg."""

    sleeper_mass: float = param(125.5, "kg", "half-sleeper mass", positive)
    ballast_stiffness: float = param(1.8e8, "N/m", "sleeper -> ballast mass stiffness", positive)
    ballast_damping: float = param(5.88e4, "N.s/m", "sleeper -> ballast mass damping", non_negative)
    ballast_mass: float = param(402.0, "kg", "vibrating ballast mass per rail seat", positive)
    shear_stiffness: float = param(7.84e7, "N/m", "shear stiffness between neighbouring ballast "
                                   "masses", non_negative)
    shear_damping: float = param(8.0e4, "N.s/m", "shear damping between neighbouring ballast masses",
                                 non_negative)
    subgrade_stiffness: float = param(6.5e7, "N/m", "ballast mass -> ground stiffness", positive)
    subgrade_damping: float = param(3.115e4, "N.s/m", "ballast mass -> ground damping", non_negative)


class Ballast:
    kind = "ballast"
    Params = BallastParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        return preset_fastener("ballast")

    @staticmethod
    def check(section, problems) -> None:
        pass

    @staticmethod
    def monitor_layers(params) -> tuple:
        """slab = the sleeper, base = the ballast mass, subgrade = its spring to the ground
        (the subgrade's surface moves with the ballast mass)."""
        return ("slab", "base", "subgrade")

    @staticmethod
    def build(ctx: Context) -> Support:
        asm, b, xf = ctx.asm, ctx.section.params, ctx.fasteners
        sleeper = asm.dofs(xf, 1)
        ballast = asm.dofs(xf, 2)
        asm.spring("M", sleeper, None, b.sleeper_mass)
        asm.spring("M", ballast, None, b.ballast_mass)
        asm.spring("K", sleeper, ballast, b.ballast_stiffness)
        asm.spring("C", sleeper, ballast, b.ballast_damping)
        asm.spring("K", ballast, None, b.subgrade_stiffness)
        asm.spring("C", ballast, None, b.subgrade_damping)
        if b.shear_stiffness > 0 or b.shear_damping > 0:
            asm.spring("K", ballast[:-1], ballast[1:], b.shear_stiffness)
            asm.spring("C", ballast[:-1], ballast[1:], b.shear_damping)
        # forces per metre [N/m]: the nearest rail seat's spring force over its sleeper spacing
        per_m = 1.0 / ctx.section.fastener.spacing

        def sleeper_at(x, depth=0.0):
            return nearest_probe(xf, sleeper, x)

        def ballast_at(x, depth=0.0):
            return nearest_probe(xf, ballast, x)

        def subgrade_force(x, depth=0.0):
            return spring_force(ballast_at(x), None, b.subgrade_stiffness * per_m,
                                b.subgrade_damping * per_m)

        return Support(below=sleeper,
                       probes={"layer": sleeper_at, "base": ballast_at, "subgrade": ballast_at,
                               "slab.F": lambda x, depth: spring_force(
                                   sleeper_at(x), ballast_at(x), b.ballast_stiffness * per_m,
                                   b.ballast_damping * per_m),
                               "base.F": subgrade_force, "subgrade.F": subgrade_force})
