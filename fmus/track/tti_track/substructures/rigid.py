"""`rigid`: the fasteners sit on a rigid base (no layer below them)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import FastenerParams
from .base import Context, Support


@dataclass
class RigidParams:
    """No parameters: the base is rigid."""


class Rigid:
    kind = "rigid"
    Params = RigidParams

    @staticmethod
    def default_fastener() -> FastenerParams:
        return FastenerParams()

    @staticmethod
    def check(section, problems) -> None:
        pass

    @staticmethod
    def monitor_layers(params) -> tuple:
        """Only the rail (the fasteners sit on the rigid ground)."""
        return ()

    @staticmethod
    def build(ctx: Context) -> Support:
        return Support(below=np.full(ctx.fasteners.size, -1))
