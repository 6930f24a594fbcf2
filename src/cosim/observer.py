"""Observers: record channels at communication points into preallocated arrays.

Channel names follow the interface contract, prefixed by car: `car1.wheel[1].F`,
`car1.rail[1].z`, `car1.irregularity[1]`, `car1.carbody.a`, and `monitor[1].rail.a` for the
track's monitor points. Wheel numbers are per car (1 = leading wheel of that car).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .system import BODY_UNITS

WHEEL_QUANTITIES = (  # (channel suffix, Exchange field, unit)
    ("wheel[{i}].F", "F", "N"),
    ("wheel[{i}].z", "z_w", "m"),
    ("wheel[{i}].x", "x", "m"),
    ("rail[{i}].z", "z_r", "m"),
    ("irregularity[{i}]", "eta", "m"),
)
MONITOR_UNITS = {"z": "m", "v": "m/s", "a": "m/s2", "F": "N", "xx": "Pa", "zz": "Pa", "xz": "Pa",
                 "mises": "Pa", "open": "1", "iterations": "1"}
# the force below a monitor layer: per support or per metre of track (the track FMU's LAYER_FORCE_UNITS)
LAYER_FORCE_UNITS = {"rail.F": "N", "slab.F": "N/m", "base.F": "N/m", "subgrade.F": "N/m",
                     "girder.F": "N"}


@dataclass
class Recorder:
    """Stores every `every`-th communication point; `rows` is filled up to `count`."""

    system: object
    n_points: int
    every: int = 1
    names: list[str] = field(default_factory=list)
    units: list[str] = field(default_factory=list)
    count: int = 0

    def __post_init__(self):
        self._add_wheel_channels()
        for car in self.system.cars:
            for b in car.body_names:
                self.names.append(f"{car.name}.{b}")
                self.units.append(self._body_unit(b))
        for m in self.system.track.monitor_names:
            self.names.append(m)
            self.units.append(self._monitor_unit(m))
        # track steps the coupling scheme took for this macro step (iterative: its iterations)
        self.names.append("coupling.track_steps")
        self.units.append("1")
        self.time = np.zeros(self.n_points)
        self.rows = np.full((self.n_points, len(self.names)), np.nan)

    # -- what a model's recorder changes (Recorder3D: per wheel and side, per wheelset) ----------
    def _add_wheel_channels(self) -> None:
        # column order of the wheel block: quantity-major, then car, then wheel = global order
        self._n_wheels = self.system.n_wheels
        for field_name, _, unit in WHEEL_QUANTITIES:
            for car in self.system.cars:
                for i in range(1, len(car.wheels) + 1):
                    self.names.append(f"{car.name}.{field_name.format(i=i)}")
                    self.units.append(unit)

    @staticmethod
    def _body_unit(body: str) -> str:
        return BODY_UNITS[body.split(".")[-1]]

    @staticmethod
    def _monitor_unit(name: str) -> str:
        layer_force = LAYER_FORCE_UNITS.get(".".join(name.split(".")[-2:]))
        return layer_force or MONITOR_UNITS.get(name.split(".")[-1], "")

    def observe(self, n: int, t: float, ex, iterations: int = 1) -> None:
        if n % self.every or self.count >= self.n_points:
            return
        row = self.rows[self.count]
        w = self._n_wheels
        for q, (_, attr, _) in enumerate(WHEEL_QUANTITIES):
            row[q * w:(q + 1) * w] = getattr(ex, attr)
        col = len(WHEEL_QUANTITIES) * w
        for car in self.system.cars:
            if car.bodies is not None:
                values = car.body_values()
                row[col:col + len(values)] = values
                col += len(values)
        if self.system.track.monitors is not None:
            values = self.system.track.monitor_values()
            row[col:col + len(values)] = values
        row[-1] = iterations if n > 0 else 0
        self.time[self.count] = t
        self.count += 1

    def channel(self, name: str) -> np.ndarray:
        return self.rows[: self.count, self.names.index(name)]

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """(time, rows) of what was recorded so far."""
        return self.time[: self.count], self.rows[: self.count]
