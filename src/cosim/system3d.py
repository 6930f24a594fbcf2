"""The 3D system: the vehicle3d cars and the track3d FMU behind contract v2's names.

`System3D` is the only place that knows contract v2's variable names (contract-v2.md,
docs/interface.md); the 3D scheme (`coupling3d.py`) and start (`execution3d.py`) see arrays
per wheelset (n,) and per wheel (n, 2) [wheelset, side 0 left / 1 right] over the whole train
(car 1's wheelset 1 first). Track contact slot k of each rail carries the train's wheelset k
(one load per wheel: the law folds a wheel's tread and flange points into one load with the
vertical-force-weighted position e, which keeps the moment F·e exact).

`Recorder3D` records the 3D channels (per wheel Q, Y, Y/Q, shift; per wheelset pose and H;
rails at the wheels; carbody; monitors).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contact3d import SIDE_NAMES, Rails, Wheelsets
from .coupling3d import Prediction
from .errors import FMUError
from .slave import Port, Slave
from .observer import Recorder
from .system import NameMap, System, read_along

POSE = ("x", "y", "z", "roll", "yaw", "vy", "vz", "vroll", "vyaw", "vpitch")  # wheelset outputs
WRENCH = ("Fy", "Fz", "Mx", "My", "Mz")                                        # wheelset inputs
RAIL = ("z", "v", "y", "vy", "roll", "vroll")                                  # track outputs
FREE = ("z_free", "y_free", "v_free", "vy_free")
BLOCKS = ("czz", "czy", "cyz", "cyy")
BODY_OUTPUTS_3D = ("carbody.a", "carbody.ay", "carbody.a_front", "carbody.a_rear",
                   "carbody.ay_front", "carbody.ay_rear")


@dataclass
class Car3D:
    """One vehicle3d instance and which of the train's wheelsets are its own."""

    name: str
    slave: Slave
    wheelsets: np.ndarray       # global wheelset indices (0-based)
    names: NameMap = field(default_factory=NameMap)
    wrench_in: Port = None
    pose_out: Port = None
    bodies: Port | None = None
    body_names: list[str] = field(default_factory=list)
    reads: Port = None          # the pose, then the bodies: one fmi2GetReal a recorded step
    along: bool = True          # read the bodies along with the next pose (Recorder3D sets it)
    _along: tuple = (-1, None)  # (slave version, body values) read along with the pose
    span: slice | np.ndarray = None  # the wheelsets as a slice when consecutive (the usual case)

    def __post_init__(self):
        n = len(self.wheelsets)
        w0 = int(self.wheelsets[0]) if n else 0
        consecutive = np.array_equal(self.wheelsets, np.arange(w0, w0 + n))
        self.span = slice(w0, w0 + n) if consecutive else np.asarray(self.wheelsets)
        ws = [f"wheelset[{i}]" for i in range(1, n + 1)]
        self.wrench_in = self.slave.port([self.names(f"{w}.{q}") for q in WRENCH for w in ws])
        pose = [self.names(f"{w}.{q}") for q in POSE for w in ws]
        self.pose_out = self.slave.port(pose)
        self.body_names = [b for b in BODY_OUTPUTS_3D if self.slave.has(self.names(b))]
        bodies = [self.names(b) for b in self.body_names]
        if bodies:
            self.bodies = self.slave.port(bodies)
        self.reads = self.slave.port(pose + bodies)

    def pose(self) -> np.ndarray:
        """(len(POSE), n_car) wheelset outputs (a view); the body outputs come along when
        `along` is set, kept for `body_values` while the FMU's outputs cannot have changed."""
        k = len(POSE) * len(self.wheelsets)
        if self.along and self.bodies is not None:
            values = self.slave.get(self.reads)
            self._along = (getattr(self.slave, "version", None), values[k:].copy())
        else:
            values = self.slave.get(self.pose_out)
        return values[:k].reshape(len(POSE), -1)

    def body_values(self) -> np.ndarray:
        """The body outputs now (as read along with the pose, or read again)."""
        return read_along(self._along, self.slave, self.bodies)

    def _wheel_names(self, q: str) -> list[str]:
        return [self.names(f"wheel[{i}].{s}.{q}") for i in range(1, len(self.wheelsets) + 1)
                for s in SIDE_NAMES]

    def static_loads(self) -> np.ndarray | None:
        """(n_car, 2) static wheel loads [N] from `wheel[i].{s}.F_static`, or None."""
        names = self._wheel_names("F_static")
        if not all(map(self.slave.has, names)):
            return None
        return self.slave.get_real(names).reshape(-1, 2)

    def set_supports(self, z_init, v_init) -> None:
        values = dict(zip(self._wheel_names("z_init"), np.ravel(z_init).tolist()))
        v_names = self._wheel_names("v_init")
        if all(map(self.slave.has, v_names)):
            values.update(zip(v_names, np.ravel(v_init).tolist()))
        self.slave.set_values(values)

    @property
    def has_supports(self) -> bool:
        return all(map(self.slave.has, self._wheel_names("z_init")))


@dataclass
class Track3D:
    """The track3d instance: contact slot k of each rail = the train's wheelset k."""

    slave: Slave
    n: int
    monitor_names: list[str] = field(default_factory=list)
    loads_in: Port = None
    rail_out: Port = None
    prediction_out: Port | None = None
    monitors: Port | None = None
    reads: Port = None          # the rail, then the monitors: one fmi2GetReal a recorded step
    along: bool = True          # read the monitors along with the next rail (Recorder3D sets it)
    _along: tuple = (-1, None)  # (slave version, monitor values) read along with the rail

    def __post_init__(self):
        slots = range(1, self.n + 1)
        if not all(self.slave.has(f"contact[{k}].right.x") for k in slots):
            raise FMUError(f"the track3d FMU has fewer than {self.n} contact slots per rail for "
                           f"the train's {self.n} wheelsets; rebuild it (n_contacts >= {self.n})")

        def names(qs):
            return [f"contact[{k}].{s}.{q}" for q in qs for s in SIDE_NAMES for k in slots]

        self.loads_in = self.slave.port(names(("x", "e", "F", "Fy")))
        self._loads = np.empty((4, 2, self.n))  # (x, e, F, Fy) per rail and slot, as loads_in
        rail = names(RAIL)
        self.rail_out = self.slave.port(rail)
        blocks = [f"contact[{k}].{s}.{b}[{j}]" for s in SIDE_NAMES for b in BLOCKS
                  for k in slots for j in slots]
        wanted = names(FREE) + blocks + ["coupling.velocity_factor"]
        self.prediction_out = self.slave.port(wanted) if all(map(self.slave.has, wanted)) else None
        if self.monitor_names:
            self.monitors = self.slave.port(self.monitor_names)
        self.reads = self.slave.port(rail + list(self.monitor_names))

    def set_loads(self, x, e, F, Fy) -> None:
        """Positions x (n,) and per-wheel e, F, Fy (n, 2) onto the contact slots."""
        buf = self._loads
        buf[0] = x  # both rails' slot k at wheelset k
        buf[1], buf[2], buf[3] = e.T, F.T, Fy.T
        self.slave.set(self.loads_in, buf.ravel())

    def rail(self) -> np.ndarray:
        """(len(RAIL), 2, n) rail outputs (a view); the monitors come along (see Car3D.pose)."""
        k = len(RAIL) * 2 * self.n
        if self.along and self.monitors is not None:
            values = self.slave.get(self.reads)
            self._along = (getattr(self.slave, "version", None), values[k:].copy())
        else:
            values = self.slave.get(self.rail_out)
        return values[:k].reshape(len(RAIL), 2, self.n)

    def monitor_values(self) -> np.ndarray:
        """The monitor outputs now (as read along with the rail, or read again)."""
        return read_along(self._along, self.slave, self.monitors)


@dataclass
class System3D:
    """Cars + track + the wheelset arrays that connect them (Interaction3D's system)."""

    cars: list[Car3D]
    track: Track3D

    @property
    def n(self) -> int:
        return self.track.n

    @property
    def labels(self) -> list[str]:
        return [f"{c.name}.wheelset[{i}]" for c in self.cars for i in range(1, len(c.wheelsets) + 1)]

    @property
    def support_half_span(self) -> float | None:
        """e0 [m]: the vehicle's nominal contact half span (`contact_half_span`), with which it
        turns the wheels' support heights into a wheelset roll; None if it does not say."""
        car = self.cars[0]
        name = car.names("contact_half_span")
        return float(car.slave.get_real([name])[0]) if car.slave.has(name) else None

    @property
    def track_slave(self) -> Slave:
        return self.track.slave

    def slaves(self) -> list[Slave]:
        return [c.slave for c in self.cars] + [self.track.slave]

    # --- vehicle side -------------------------------------------------------------------
    def step_vehicles(self, t, dt, wrench) -> None:
        for car in self.cars:
            car.slave.set(car.wrench_in, wrench[car.span].T.ravel())
            car.slave.do_step(t, dt)

    def wheelsets(self) -> tuple[np.ndarray, Wheelsets]:
        if len(self.cars) == 1 and self.cars[0].span == slice(0, self.n):  # the train's
            out = self.cars[0].pose().copy()
        else:
            out = np.empty((len(POSE), self.n))
            for car in self.cars:
                out[:, car.span] = car.pose()
        return out[0], Wheelsets(*out[1:])

    def record_next(self, recorded: bool) -> None:
        """Whether the next step is recorded: the recorded outputs (bodies, monitors) are then
        read along with the coupling's, else not at all (Recorder3D calls it)."""
        for car in self.cars:
            car.along = recorded
        self.track.along = recorded

    # --- track side ---------------------------------------------------------------------
    def set_rail_loads(self, x, e, F, Fy) -> None:
        self._e = np.array(e, dtype=float)  # the positions the responses are computed at
        self.track.set_loads(x, self._e, F, Fy)

    def step_track(self, t, dt) -> None:
        self.track.slave.do_step(t, dt)

    def rail(self) -> Rails:
        z, v, y, vy, roll, vroll = np.ascontiguousarray(self.track.rail().transpose(0, 2, 1))
        return Rails(z, v, y, vy, roll, vroll, self._e)

    def predict_rail(self) -> Prediction | None:
        """The track's prediction at the loads' positions set last (None without it)."""
        port = self.track.prediction_out
        if port is None:
            return None
        n = self.n
        values = self.track.slave.get(port)
        free = values[: 4 * 2 * n].reshape(4, 2, n)
        blocks = values[4 * 2 * n: -1].reshape(2, 4, n, n)  # (rail, czz czy cyz cyy, k, j)
        C = np.empty((2, 2 * n, 2 * n))
        C[:, :n, :n], C[:, :n, n:] = blocks[:, 0], blocks[:, 1]
        C[:, n:, :n], C[:, n:, n:] = blocks[:, 2], blocks[:, 3]
        z, y, v, vy = np.ascontiguousarray(free.transpose(0, 2, 1))
        return Prediction(Rails(z, v, y, vy), C, values[-1] * C)

    # --- initialization (execution3d.initialize3d) --------------------------------------
    def enter_initialization(self) -> None:
        for s in self.slaves():
            s.setup(0.0)
            s.enter_initialization()

    def wheelset_positions(self) -> np.ndarray:
        return self.wheelsets()[0]

    def static_loads(self) -> np.ndarray | None:
        loads = [c.static_loads() for c in self.cars]
        if any(p is None for p in loads) or not all(c.has_supports for c in self.cars):
            return None
        return np.concatenate(loads)

    def finish_track_initialization(self) -> None:
        self.track.slave.exit_initialization()

    def set_supports(self, z_init, v_init) -> None:
        for car in self.cars:
            car.set_supports(z_init[car.wheelsets], v_init[car.wheelsets])

    def finish_vehicle_initialization(self) -> None:
        for car in self.cars:
            car.slave.exit_initialization()

    free = System.free  # terminate and free every instance, even after a failure


# --- recording ------------------------------------------------------------------------------
WHEEL_CHANNELS = (  # (suffix, unit, value from the exchange (n, 2))
    ("Q", "N", lambda ex: ex.forces.Q),
    ("Y", "N", lambda ex: ex.forces.Y),
    ("YQ", "1", lambda ex: ex.forces.derailment),
    ("shift", "m", lambda ex: ex.forces.shift),
    ("rail.z", "m", lambda ex: ex.rails.z),
    ("rail.y", "m", lambda ex: ex.rails.y),
    ("rail.roll", "rad", lambda ex: ex.rails.roll),  # a float for a track without roll
    ("eta", "m", lambda ex: ex.irr.eta),
    ("lat", "m", lambda ex: ex.irr.lat),
)
WHEELSET_CHANNELS = (  # (suffix, unit, value (n,))
    ("x", "m", lambda ex: ex.x),
    ("y", "m", lambda ex: ex.ws.y),
    ("z", "m", lambda ex: ex.ws.z),
    ("roll", "rad", lambda ex: ex.ws.roll),
    ("yaw", "rad", lambda ex: ex.ws.yaw),
    ("H", "N", lambda ex: ex.forces.H),
    ("gauge_widening", "m", lambda ex: ex.rails.y[:, 1] - ex.rails.y[:, 0]),
)
BODY_UNITS_3D = {b: "m/s2" for b in BODY_OUTPUTS_3D}
# channels per wheel for the recorder's memory bound (limits.recorder_bytes): a wheelset's
# channels are shared by its two wheels
RECORD_CHANNELS_PER_WHEEL_3D = len(WHEEL_CHANNELS) + len(WHEELSET_CHANNELS) / 2


@dataclass
class Recorder3D(Recorder):
    """Every `every`-th communication point of the 3D run; channel names per car:
    `car1.wheel[i].left.Q`, `car1.wheelset[i].y`, `car1.carbody.ay`, `monitor[m]...`.

    A row is written through views planned once: the wheel block (channel, wheelset, side),
    the wheelset block (channel, wheelset), the bodies and monitors read along with the
    coupling's outputs (one fmi2GetReal per instance and recorded step); the values only a
    record needs (Y/Q, gauge widening) are computed for the recorded steps only."""

    system: System3D

    def _add_wheel_channels(self) -> None:
        cars = self._car_labels()
        for suffix, unit, _ in WHEEL_CHANNELS:
            for car, i in cars:
                for s in SIDE_NAMES:
                    self.names.append(f"{car}.wheel[{i}].{s}.{suffix}")
                    self.units.append(unit)
        for suffix, unit, _ in WHEELSET_CHANNELS:
            for car, i in cars:
                self.names.append(f"{car}.wheelset[{i}].{suffix}")
                self.units.append(unit)

    def __post_init__(self):
        super().__post_init__()
        n, cars = self.system.n, self.system.cars
        order = np.concatenate([c.wheelsets for c in cars]) if cars else np.arange(n)
        # the channels' wheelset order (car by car) as an index into the train's arrays
        self._order = None if np.array_equal(order, np.arange(n)) else order
        w, s = len(WHEEL_CHANNELS) * 2 * n, len(WHEELSET_CHANNELS) * n
        self._blocks = (slice(0, w), (len(WHEEL_CHANNELS), n, 2), slice(w, w + s),
                        (len(WHEELSET_CHANNELS), n))
        col, self._bodies = w + s, []
        for car in cars:
            if car.bodies is not None:
                self._bodies.append((car, slice(col, col + len(car.body_names))))
                col += len(car.body_names)
        self._monitors = slice(col, col + len(self.system.track.monitor_names))
        self._reading = self.every == 1 and self.n_points > 1  # is step 1 recorded?
        self.system.record_next(self._reading)

    @staticmethod
    def _body_unit(body: str) -> str:
        return BODY_UNITS_3D[body]

    @staticmethod
    def _monitor_unit(name: str) -> str:
        """rail.y [m], rail.roll [rad]; the vertical quantities (a layer's too) as in 2D."""
        if name.endswith(".y"):
            return "m"
        return "rad" if name.endswith("roll") else Recorder._monitor_unit(name)

    def _car_labels(self):
        return [(c.name, i) for c in self.system.cars for i in range(1, len(c.wheelsets) + 1)]

    def observe(self, n: int, t: float, ex, iterations: int = 1) -> None:
        recorded = n % self.every == 0 and self.count < self.n_points
        if recorded:
            self._write(self.rows[self.count], n, ex, iterations)
            self.time[self.count] = t
            self.count += 1
        following = (n + 1) % self.every == 0 and self.count < self.n_points
        if following != self._reading:  # step n + 1 reads the recorded outputs along, or not
            self._reading = following
            self.system.record_next(following)

    def _write(self, row, n, ex, iterations) -> None:
        wheel, wheel_shape, wheelset, wheelset_shape = self._blocks
        W = row[wheel].reshape(wheel_shape)  # views into the row: (channel, wheelset[, side])
        S = row[wheelset].reshape(wheelset_shape)
        order = self._order
        for q, (_, _, value) in enumerate(WHEEL_CHANNELS):
            W[q] = value(ex) if order is None else np.broadcast_to(value(ex), W[q].shape)[order]
        for q, (_, _, value) in enumerate(WHEELSET_CHANNELS):
            S[q] = value(ex) if order is None else value(ex)[order]
        for car, cols in self._bodies:
            row[cols] = car.body_values()
        if self.system.track.monitors is not None:
            row[self._monitors] = self.system.track.monitor_values()
        row[-1] = iterations if n > 0 else 0
