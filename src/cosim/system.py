"""The system structure: which slaves, which variables, which wheel sits in which track slot.

`System` is the only place that knows the interface contract's variable names; the coupling
schemes see plain arrays over all wheels of the train (global wheel order: car 1 wheel 1 first,
leading car first), and never an FMI call.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from .errors import FMUError
from .interface import PLACEHOLDERS, SIDES, placeholders
from .slave import Port, Slave

BODY_OUTPUTS = ("carbody.z", "carbody.theta", "carbody.a", "carbody.a_front", "carbody.a_rear",
                "bogie[1].z", "bogie[1].theta", "bogie[2].z", "bogie[2].theta")
BODY_UNITS = {"z": "m", "theta": "rad", "a": "m/s2", "a_front": "m/s2", "a_rear": "m/s2"}


@dataclass
class NameMap:
    """Contract name -> FMU name, from patterns with the contract's placeholders (`{i}`, `{k}`,
    `{j}` slots, `{s}` side; identity for the project's own FMUs). A concrete entry
    (`"wheel[3].z" = "rear_z"`) wins over a pattern."""

    patterns: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        self._regex = [(_name_regex(c), f) for c, f in self.patterns.items() if placeholders(c)]

    def __call__(self, name: str) -> str:
        if name in self.patterns:
            return self.patterns[name]
        for regex, fmu in self._regex:
            m = regex.fullmatch(name)
            if m:
                return fmu.format(**m.groupdict())
        return name


def _name_regex(pattern: str) -> re.Pattern:
    """A regex matching the concrete names of a pattern, one named group per placeholder."""
    out, seen = [], set()
    for j, part in enumerate(re.split(r"\{(" + "|".join(PLACEHOLDERS) + r")\}", pattern)):
        if j % 2 == 0:
            out.append(re.escape(part))
        elif part in seen:  # the same placeholder twice: the same value
            out.append(f"(?P={part})")
        else:
            seen.add(part)
            out.append(f"(?P<{part}>" + ("|".join(SIDES) if part == "s" else "[0-9]+") + ")")
    return re.compile("".join(out))


def read_along(along: tuple, slave, port) -> np.ndarray:
    """The values read along with the coupling's outputs, `along` = (slave version, values),
    while the slave's outputs cannot have changed (the same version), else read again from
    `port` (a slave without a version, e.g. a test double, is always read again)."""
    version, values = along
    if version is not None and version == getattr(slave, "version", None):
        return values
    return slave.get(port)


@dataclass
class Car:
    """One vehicle FMU instance and how its wheels map onto the train's wheel arrays."""

    name: str
    slave: Slave
    wheels: np.ndarray          # global wheel indices (0-based) of this car's wheels
    names: NameMap
    force_scale: float = 1.0    # FMU force input = force_scale x per-wheel contact force
    force_in: Port = None
    kinematics: Port = None     # x_1..x_n, z_1..z_n, v_1..v_n
    bodies: Port | None = None  # body outputs present in the FMU, for recording
    body_names: list[str] = field(default_factory=list)
    reads: Port = None          # kinematics, then the bodies: one fmi2GetReal a step
    _along: tuple = (-1, None)  # (slave version, body values) read along with the kinematics
    span: slice | None = None   # the wheels as a slice when they are consecutive (the usual case)

    def __post_init__(self):
        n = len(self.wheels)
        w0 = int(self.wheels[0]) if n else 0
        if np.array_equal(self.wheels, np.arange(w0, w0 + n)):  # basic slicing: no gather
            self.span = slice(w0, w0 + n)
        w = [f"wheel[{i}]" for i in range(1, n + 1)]
        self.force_in = self.slave.port([self.names(f"{p}.F") for p in w])
        self.kinematics = self.slave.port([self.names(f"{p}.{q}") for q in "xzv" for p in w])
        self.body_names = [b for b in BODY_OUTPUTS if self.slave.has(self.names(b))]
        if self.body_names:
            self.bodies = self.slave.port([self.names(b) for b in self.body_names])
        self.reads = self.slave.port(self.kinematics.names + (self.bodies.names if self.bodies else []))

    def read(self) -> np.ndarray:
        """The kinematics x_1..x_n, z_1..z_n, v_1..v_n (a view); the body outputs come along,
        kept for `body_values` while the FMU's outputs cannot have changed."""
        values = self.slave.get(self.reads)
        k = len(self.kinematics.names)
        self._along = (self.slave.version, values[k:].copy())
        return values[:k]

    def body_values(self) -> np.ndarray:
        """The body outputs now (as read along with the kinematics, or read again)."""
        return read_along(self._along, self.slave, self.bodies)

    @property
    def has_z_init(self) -> bool:
        return self.slave.has(self.names("wheel[1].z_init"))

    def static_loads(self) -> np.ndarray | None:
        """Per-wheel static loads [N] from `wheel[i].F_static`, or None if not offered."""
        names = [self.names(f"wheel[{i}].F_static") for i in range(1, len(self.wheels) + 1)]
        if not all(self.slave.has(n) for n in names):
            return None
        return self.slave.get_real(names) / self.force_scale

    def set_z_init(self, z: np.ndarray) -> None:
        n = len(self.wheels)
        self.slave.set_values({self.names(f"wheel[{i}].z_init"): float(z[i - 1])
                               for i in range(1, n + 1)})


@dataclass
class Track:
    """The track FMU instance: one contact slot per wheel of the train, plus monitors."""

    slave: Slave
    n_wheels: int
    monitor_names: list[str] = field(default_factory=list)
    loads_in: Port = None       # x_1..x_n, F_1..F_n
    rail_out: Port = None       # z_1..z_n, v_1..v_n
    monitors: Port | None = None
    prediction_out: Port | None = None  # z_free_1..n, then the n x n compliance row by row
    reads: Port = None          # rail_out, then the monitors: one fmi2GetReal a step
    _along: tuple = (-1, None)  # (slave version, monitor values) read along with the rail

    def __post_init__(self):
        slots = range(1, self.n_wheels + 1)
        missing = [f"contact[{k}].x" for k in slots if not self.slave.has(f"contact[{k}].x")]
        if missing:
            n = sum(1 for k in range(1, 10_000) if self.slave.has(f"contact[{k}].x"))
            raise FMUError(f"the track FMU has {n} contact slots but the train has "
                           f"{self.n_wheels} wheels; rebuild it with `cosim build` "
                           f"(n_contacts >= {self.n_wheels})")
        self.loads_in = self.slave.port([f"contact[{k}].{q}" for q in "xF" for k in slots])
        self.rail_out = self.slave.port([f"contact[{k}].{q}" for q in "zv" for k in slots])
        # optional (docs/interface.md): the next step's free rail response and compliance
        names = [f"contact[{k}].z_free" for k in slots] + \
            [f"contact[{k}].compliance[{j}]" for k in slots for j in slots]
        self.prediction_out = self.slave.port(names) if all(map(self.slave.has, names)) else None
        if self.monitor_names:
            self.monitors = self.slave.port(self.monitor_names)
        self.reads = self.slave.port(self.rail_out.names + list(self.monitor_names))

    def read(self) -> np.ndarray:
        """z_1..z_n, v_1..v_n (a view); the monitors come along (see Car.read)."""
        values = self.slave.get(self.reads)
        k = 2 * self.n_wheels
        self._along = (self.slave.version, values[k:].copy())
        return values[:k]

    def monitor_values(self) -> np.ndarray:
        """The monitor outputs now (as read along with the rail, or read again)."""
        return read_along(self._along, self.slave, self.monitors)


@dataclass
class System:
    """Cars + track + the wheel arrays that connect them."""

    cars: list[Car]
    track: Track

    @property
    def n_wheels(self) -> int:
        return self.track.n_wheels

    def slaves(self) -> list[Slave]:
        return [c.slave for c in self.cars] + [self.track.slave]

    # --- vehicle side -------------------------------------------------------------------
    def set_wheel_forces(self, F: np.ndarray) -> None:
        for car in self.cars:
            view = car.force_in.view
            view[:] = F[car.wheels if car.span is None else car.span]
            if car.force_scale != 1.0:
                view *= car.force_scale
            car.slave.commit(car.force_in)

    def step_vehicles(self, t: float, dt: float) -> None:
        for car in self.cars:
            car.slave.do_step(t, dt)

    def wheels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wheel positions x [m], displacements z [m] and velocities v [m/s] (copies)."""
        if len(self.cars) == 1 and self.cars[0].span == slice(0, self.n_wheels):
            out = self.cars[0].read().reshape(3, -1).copy()  # one car: its arrays are the train's
        else:
            out = np.empty((3, self.n_wheels))
            for car in self.cars:
                out[:, car.wheels] = car.read().reshape(3, -1)
        return out[0], out[1], out[2]

    # --- track side ---------------------------------------------------------------------
    def set_rail_loads(self, x: np.ndarray, F: np.ndarray) -> None:
        port, n = self.track.loads_in, self.n_wheels
        port.view[:n] = x
        port.view[n:] = F
        self.track.slave.commit(port)

    def step_track(self, t: float, dt: float) -> None:
        self.track.slave.do_step(t, dt)

    def predict_rail(self, x: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The track's prediction for the next step at wheel positions x: z_free [m] and the
        compliance C [m/N] (z_next = z_free + C F); F only rides along in the same batch."""
        self.set_rail_loads(x, F)
        values = self.track.slave.get(self.track.prediction_out).copy()
        n = self.n_wheels
        return values[:n], values[n:].reshape(n, n)

    def rail(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacement z [m] and velocity v [m/s] under each wheel (copies)."""
        values = self.track.read().copy()
        n = self.n_wheels
        return values[:n], values[n:]

    def free(self) -> None:
        """Terminate and free every instance, even after a failure."""
        errors = []
        for s in self.slaves():
            try:
                s.free()
            except Exception as e:  # noqa: BLE001 - free the rest, report the first
                errors.append(e)
        if errors:
            raise FMUError(f"freeing FMU instances failed: {errors[0]}")
