"""Small in-process 3D slaves implementing the contract-v2 quantities (tests only).

- `FakeVehicle3D`: n wheelsets (y, z, roll, yaw, pitch) on springs and dampers to a frame
  that moves with the train, Zhai's explicit method (ψ = φ = 1/2, second order), static
  wheel load P per wheel, wheelset wrench in, pose and rates out.
- `FakeTrack3D`: per rail one vertical and one lateral DOF under each wheel (moving with it),
  coupled to the neighbouring slots and vertically–laterally, Newmark (average acceleration);
  its exact prediction (free response, compliance blocks, velocity factor) as contract v2
  defines it.
- `FakeSystem3D`: the two behind the `Interaction3D` protocol.
- `Fake2D`: the same vertical dynamics as the one-rail 2D system (`coupling.Interaction`'s
  protocol), for the reduction test.
"""
from __future__ import annotations

import numpy as np

from cosim.contact3d import Rails, Wheelsets
from cosim.coupling3d import Prediction

Y, Z, ROLL, YAW, PITCH = range(5)


class FakeVehicle3D:
    def __init__(self, n=2, V=50.0, x_start=20.0, spacing=2.5, P=70e3, e0=0.75, m=1800.0,
                 inertia=(600.0, 800.0, 70.0), k=(1.4e7, 2.4e6, 1.4e6, 2.3e7), damping=0.01):
        self.n, self.V, self.P, self.e0 = n, V, P, e0
        self.offsets = np.arange(n) * spacing
        self.x_start = x_start
        self.M = np.tile([m, m, *inertia[:2], inertia[2]], (n, 1))  # y, z, roll, yaw, pitch
        ky, kz, kroll, kyaw = k
        self.K = np.tile([ky, kz, kroll, kyaw, 0.0], (n, 1))
        self.C = damping * self.K + np.tile([0, 0, 0, 0, 1.0], (n, 1))  # a little spin damping
        self.Fg = np.tile([0.0, 2 * P, 0, 0, 0], (n, 1))
        self.X = np.zeros((n, 5))
        self.Xref = np.zeros((n, 5))
        self.Vel = np.zeros((n, 5))
        self.A_prev = None

    def x(self, t):
        return self.x_start - self.offsets + self.V * t

    def start(self, z_init, v_init):
        """Sit on the supports (n, 2): z = mean, roll = (R − L)/(2 e0); springs relaxed there."""
        self.X[:, Z] = z_init.mean(1)
        self.X[:, ROLL] = (z_init[:, 1] - z_init[:, 0]) / (2 * self.e0)
        self.Vel[:, Z] = v_init.mean(1)
        self.Vel[:, ROLL] = (v_init[:, 1] - v_init[:, 0]) / (2 * self.e0)
        self.Xref = self.X.copy()

    def step(self, dt, wrench):
        Fy, Fz, Mx, My, Mz = wrench.T
        Q = np.stack([Fy, Fz, Mx, Mz, My], -1)
        A = (self.Fg + Q - self.K * (self.X - self.Xref) - self.C * self.Vel) / self.M
        Ap = A if self.A_prev is None else self.A_prev
        psi = phi = 0.5
        self.X = self.X + self.Vel * dt + (0.5 + psi) * A * dt**2 - psi * Ap * dt**2
        self.Vel = self.Vel + (1 + phi) * A * dt - phi * Ap * dt
        self.A_prev = A

    def wheelsets(self) -> Wheelsets:
        X, V = self.X, self.Vel
        return Wheelsets(X[:, Y].copy(), X[:, Z].copy(), X[:, ROLL].copy(), X[:, YAW].copy(),
                         V[:, Y].copy(), V[:, Z].copy(), V[:, ROLL].copy(), V[:, YAW].copy(),
                         V[:, PITCH].copy())


class FakeTrack3D:
    """Per rail DOFs [z_1..z_n, y_1..y_n]; Newmark β = 1/4, γ = 1/2."""

    can_rollback = True

    def __init__(self, n=2, m=(150.0, 100.0), k=(1.2e8, 6e7), k_link=(2e7, 1e7), k_zy=5e6,
                 damping=(20.0, 2e-5), exact=True):
        self.n, self.exact = n, exact
        mz, my = m
        self.Mv = np.r_[np.full(n, mz), np.full(n, my)]
        K = np.zeros((2 * n, 2 * n))
        for block, (kk, kl) in enumerate(zip(k, k_link)):
            idx = block * n + np.arange(n)
            K[idx, idx] += kk
            for j in range(n - 1):
                a, b = idx[j], idx[j + 1]
                K[a, a] += kl
                K[b, b] += kl
                K[a, b] -= kl
                K[b, a] -= kl
        for j in range(n):  # vertical–lateral coupling under each wheel
            K[j, n + j] += k_zy
            K[n + j, j] += k_zy
        self.K = K
        self.Cm = damping[0] * np.diag(self.Mv) + damping[1] * K
        self.u = np.zeros((2, 2 * n))  # per rail
        self.v = np.zeros((2, 2 * n))
        self.a = np.zeros((2, 2 * n))
        self.loads = np.zeros((2, 2 * n))
        self.e = np.zeros((n, 2))
        self.dt = None
        self._saved = None

    def set_loads(self, e, F, Fy):
        self.e = np.array(e, dtype=float)
        self.loads = np.stack([np.r_[F[:, s], Fy[:, s]] for s in range(2)])

    def static(self):
        self.u = np.linalg.solve(self.K, self.loads.T).T
        self.v[:] = 0.0
        self.a[:] = 0.0

    def _keff(self, dt):
        beta, gamma = 0.25, 0.5
        return self.K + gamma / (beta * dt) * self.Cm + np.diag(self.Mv) / (beta * dt**2)

    def _rhs(self, dt):
        beta, gamma = 0.25, 0.5
        M = np.diag(self.Mv)
        u, v, a = self.u, self.v, self.a
        return ((u / (beta * dt**2) + v / (beta * dt) + (1 / (2 * beta) - 1) * a) @ M.T
                + (gamma / (beta * dt) * u + (gamma / beta - 1) * v
                   + dt * (gamma / (2 * beta) - 1) * a) @ self.Cm.T)

    def _velocity(self, u_new, dt):
        beta, gamma = 0.25, 0.5
        return (gamma / (beta * dt) * (u_new - self.u) - (gamma / beta - 1) * self.v
                - dt * (gamma / (2 * beta) - 1) * self.a)

    def step(self, dt):
        beta = 0.25
        u_new = np.linalg.solve(self._keff(dt), (self.loads + self._rhs(dt)).T).T
        v_new = self._velocity(u_new, dt)
        self.a = (u_new - self.u) / (beta * dt**2) - self.v / (beta * dt) - (1 / (2 * beta) - 1) * self.a
        self.u, self.v = u_new, v_new

    def predict(self, dt) -> Prediction:
        Cs = np.linalg.inv(self._keff(dt))
        free = (Cs @ self._rhs(dt).T).T
        vfree = self._velocity(free, dt)
        n = self.n
        rails = Rails(free[:, :n].T.copy(), vfree[:, :n].T.copy(), free[:, n:].T.copy(),
                      vfree[:, n:].T.copy(), 0.0, 0.0, self.e)
        C = np.stack([Cs, Cs])
        return Prediction(rails, C, C * (0.5 / (0.25 * dt)))

    def response(self) -> Rails:
        n = self.n
        return Rails(self.u[:, :n].T.copy(), self.v[:, :n].T.copy(), self.u[:, n:].T.copy(),
                     self.v[:, n:].T.copy(), 0.0, 0.0, self.e)

    def save_state(self):
        self._saved = (self.u.copy(), self.v.copy(), self.a.copy())

    def restore_state(self):
        self.u, self.v, self.a = (s.copy() for s in self._saved)


class FakeSystem3D:
    """The fakes behind Interaction3D's system protocol (plus a static start)."""

    def __init__(self, vehicle: FakeVehicle3D, track: FakeTrack3D, dt: float):
        self.vehicle, self.track, self.dt = vehicle, track, dt
        self.track_slave = track
        self.support_half_span = vehicle.e0
        self.t = 0.0

    def step_vehicles(self, t, dt, wrench):
        self.vehicle.step(dt, wrench)
        self.t = t + dt

    def wheelsets(self):
        return self.vehicle.x(self.t), self.vehicle.wheelsets()

    def set_rail_loads(self, x, e, F, Fy):
        self.track.set_loads(e, F, Fy)

    def step_track(self, t, dt):
        self.track.step(dt)

    def rail(self) -> Rails:
        return self.track.response()

    def predict_rail(self):
        return self.track.predict(self.dt) if self.track.exact else None

    # static start (what system3d does through the FMUs' initialization mode)
    def enter_initialization(self):
        pass

    def static_loads(self):
        return np.full((self.vehicle.n, 2), self.vehicle.P)

    def wheelset_positions(self):
        return self.vehicle.x(0.0)

    def finish_track_initialization(self):
        self.track.static()

    def set_supports(self, z_init, v_init):
        self.vehicle.start(z_init, v_init)

    def finish_vehicle_initialization(self):
        pass


class Fake2D:
    """The vertical half of FakeSystem3D's dynamics as a one-rail 2D system (n wheels)."""

    class _Track:
        def __init__(self):
            self.prediction_out = True
            self.slave = None

    def __init__(self, vehicle: FakeVehicle3D, track: FakeTrack3D, dt: float):
        n = vehicle.n
        self.v3, self.t3, self.dt, self.n = vehicle, track, dt, n
        self.track = self._Track()
        self.cars = []
        self.t = 0.0
        self.F = np.zeros(n)
        # per wheel: half the wheelset's mass, stiffness, damping and weight
        self.m, self.k, self.c = vehicle.M[:, Z] / 2, vehicle.K[:, Z] / 2, vehicle.C[:, Z] / 2
        self.z = np.zeros(n)
        self.zv = np.zeros(n)
        self.zref = np.zeros(n)
        self.A_prev = None

    @property
    def n_wheels(self):
        return self.n

    def set_wheel_forces(self, F):
        self.F = np.asarray(F, dtype=float)

    def step_vehicles(self, t, dt):
        A = (self.v3.P - self.F - self.k * (self.z - self.zref) - self.c * self.zv) / self.m
        Ap = A if self.A_prev is None else self.A_prev
        self.z = self.z + self.zv * dt + A * dt**2 - 0.5 * Ap * dt**2
        self.zv = self.zv + 1.5 * A * dt - 0.5 * Ap * dt
        self.A_prev = A
        self.t = t + dt

    def wheels(self):
        return self.v3.x(self.t), self.z.copy(), self.zv.copy()

    def set_rail_loads(self, x, F):
        self.t3.set_loads(np.zeros((self.n, 2)), np.stack([F, F], 1), np.zeros((self.n, 2)))

    def step_track(self, t, dt):
        self.t3.step(dt)

    def predict_rail(self, x, F):
        self.set_rail_loads(x, F)
        p = self.t3.predict(self.dt)
        n = self.n
        return p.free.z[:, 0].copy(), p.C[0][:n, :n].copy()

    def rail(self):
        r = self.t3.response()
        return r.z[:, 0].copy(), r.v[:, 0].copy()


# --- the fakes behind contract v2's FMU variable names (for system3d.System3D) ---------------
SIDES = ("left", "right")


class _NamedSlave:
    """A Slave look-alike over named getters and setters (has, port, get, set, get_real, ...)."""

    can_rollback = True

    def __init__(self):
        self.getters, self.setters = {}, {}
        self.mode = "instantiated"
        self.version = 0  # as Slave.version: bumped by every call after which outputs may differ
        self.reads = []   # the names of every get, call by call

    def has(self, name):
        return name in self.getters or name in self.setters

    def port(self, names):
        return list(names)

    def get(self, port):
        self.reads.append(list(port))
        return np.array([self.getters[n]() for n in port])

    def get_real(self, names):
        return self.get(names)

    def set(self, port, values):
        self.version += 1
        for n, v in zip(port, np.ravel(values)):
            self.setters[n](float(v))

    def set_values(self, values):
        self.version += 1
        for n, v in values.items():
            self.setters[n](v)

    def setup(self, t=0.0):
        pass

    def enter_initialization(self):
        self.mode = "init"

    def exit_initialization(self):
        self.version += 1
        self.mode = "step"
        self.on_exit()

    def free(self):
        pass


class FakeVehicleSlave(_NamedSlave):
    """FakeVehicle3D (4 wheelsets) behind vehicle3d's contract names."""

    def __init__(self, vehicle: FakeVehicle3D, dt: float):
        super().__init__()
        self.v, self.dt, self.t = vehicle, dt, 0.0
        n = vehicle.n
        self.wrench = np.zeros((n, 5))
        self.z_init = np.zeros((n, 2))
        self.v_init = np.zeros((n, 2))
        pose = dict(y=(0, Y), z=(0, Z), roll=(0, ROLL), yaw=(0, YAW), vy=(1, Y), vz=(1, Z),
                    vroll=(1, ROLL), vyaw=(1, YAW), vpitch=(1, PITCH))
        for i in range(n):
            w = f"wheelset[{i + 1}]"
            self.getters[f"{w}.x"] = lambda i=i: self.v.x(self.t)[i]
            for q, (which, j) in pose.items():
                self.getters[f"{w}.{q}"] = lambda i=i, which=which, j=j: (self.v.X, self.v.Vel)[which][i, j]
            for k, q in enumerate(("Fy", "Fz", "Mx", "My", "Mz")):
                self.setters[f"{w}.{q}"] = lambda val, i=i, k=k: self.wrench.__setitem__((i, k), val)
            for s, side in enumerate(SIDES):
                self.getters[f"wheel[{i + 1}].{side}.F_static"] = lambda: self.v.P
                self.setters[f"wheel[{i + 1}].{side}.z_init"] = \
                    lambda val, i=i, s=s: self.z_init.__setitem__((i, s), val)
                self.setters[f"wheel[{i + 1}].{side}.v_init"] = \
                    lambda val, i=i, s=s: self.v_init.__setitem__((i, s), val)
        self.getters["contact_half_span"] = lambda: self.v.e0
        self.getters["carbody.ay"] = lambda: 0.0 if self.v.A_prev is None else float(self.v.A_prev[:, Y].mean())
        self.getters["carbody.a"] = lambda: 0.0 if self.v.A_prev is None else float(self.v.A_prev[:, Z].mean())

    def on_exit(self):
        self.v.start(self.z_init, self.v_init)

    def do_step(self, t, dt):
        self.version += 1
        self.v.step(dt, self.wrench)
        self.t = t + dt


class FakeTrackSlave(_NamedSlave):
    """FakeTrack3D behind track3d's contract names (slot k of each rail = wheelset k)."""

    def __init__(self, track: FakeTrack3D, dt: float, exact: bool = True):
        super().__init__()
        self.tr, self.dt = track, dt
        n = track.n
        self.inputs = {q: np.zeros((n, 2)) for q in ("x", "e", "F", "Fy")}
        for k in range(n):
            for s, side in enumerate(SIDES):
                c = f"contact[{k + 1}].{side}"
                for q in self.inputs:
                    self.setters[f"{c}.{q}"] = lambda val, q=q, k=k, s=s: self._set(q, k, s, val)
                    self.getters[f"{c}.{q}"] = lambda q=q, k=k, s=s: self.inputs[q][k, s]
                for q in ("z", "v", "y", "vy", "roll", "vroll"):
                    self.getters[f"{c}.{q}"] = lambda q=q, k=k, s=s: np.broadcast_to(
                        getattr(self.tr.response(), q), (n, 2))[k, s]
                if exact:
                    for q, name in (("z", "z_free"), ("y", "y_free"), ("v", "v_free"), ("vy", "vy_free")):
                        self.getters[f"{c}.{name}"] = lambda q=q, k=k, s=s: getattr(self._pred().free, q)[k, s]
                    for b, (r, cc) in zip(("czz", "czy", "cyz", "cyy"), ((0, 0), (0, 1), (1, 0), (1, 1))):
                        for j in range(n):
                            self.getters[f"{c}.{b}[{j + 1}]"] = lambda s=s, r=r, cc=cc, k=k, j=j: \
                                self._pred().C[s][r * n + k, cc * n + j]
        if exact:
            self.getters["coupling.velocity_factor"] = lambda: 0.5 / (0.25 * self.dt)

    def _set(self, q, k, s, val):
        self.inputs[q][k, s] = val
        self.tr.set_loads(self.inputs["e"], self.inputs["F"], self.inputs["Fy"])

    def _pred(self):
        return self.tr.predict(self.dt)

    def on_exit(self):
        self.tr.static()

    def do_step(self, t, dt):
        self.version += 1
        self.tr.step(dt)

    def save_state(self):
        self.tr.save_state()

    def restore_state(self):
        self.version += 1
        self.tr.restore_state()
