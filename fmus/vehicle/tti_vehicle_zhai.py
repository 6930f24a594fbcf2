"""Vertical 10-DOF car (one-rail half model) and Zhai's explicit two-step integrator.

Plain numpy, no FMI: the FMU facade (tti_vehicle_fmu.py), the master's monolithic reference
and the tests all use this module.

Conventions (DESIGN.md sections 2 and 3):
- z positive DOWNWARD from the unloaded position (gravity included), pitch positive nose-up,
  x in the running direction; bogie 1 and wheelsets 1-2 in front. A point at longitudinal
  offset +a (forward) of a body moves down by z - a*theta.
- DOF order X = [z_c, th_c, z_t1, th_t1, z_t2, th_t2, z_w1, z_w2, z_w3, z_w4].
- Contact forces F_i are per wheel, compression positive; they act upward on the wheel, so
  the load vector is F = F_gravity - F_contact on the wheelset rows.
- Half model: every mass and inertia is half the published whole-car value; the suspension
  values are the published per-side values (one axle box per wheel, one air spring per
  bogie) and are used unchanged. See tti_vehicle_params.py.
"""
from __future__ import annotations

import math

import numpy as np

import tti_vehicle_kernels as kernels
from tti_errors import DivergenceError, ParameterError
from tti_vehicle_params import DEFAULT_SET, FIELD_NAMES, PARAMETER_SETS, VehicleParams

__all__ = [
    "VehicleParams", "PARAMETER_SETS", "DEFAULT_SET", "CarModel", "LinearOscillator",
    "ZhaiIntegrator", "wheel_positions", "zhai_max_stable_dt", "hertz_constant",
    "hertz_linear_stiffness", "conservative_contact_stiffness", "DOF_NAMES",
]

N_DOF = 10
N_WHEELS = 4
WHEEL_DOFS = np.arange(6, 10)
DOF_NAMES = ("z_c", "th_c", "z_t1", "th_t1", "z_t2", "th_t2", "z_w1", "z_w2", "z_w3", "z_w4")
DOF_MEANING = (
    "carbody vertical displacement", "carbody pitch", "bogie 1 vertical displacement",
    "bogie 1 pitch", "bogie 2 vertical displacement", "bogie 2 pitch",
    "wheelset 1 vertical displacement", "wheelset 2 vertical displacement",
    "wheelset 3 vertical displacement", "wheelset 4 vertical displacement",
)

DYNAMIC_LOAD_FACTOR = 3.0
"""Wheel load (as a multiple of the static load) at which the conservative contact stiffness
is linearised. Hertz stiffness grows as F^(1/3); dynamic wheel loads from joints and flats
rarely exceed three times the static load, and a stiffer spring only lowers the step limit."""


# ---------------------------------------------------------------------------------------------
# Wheel-rail contact stiffness (only for the stability check; the contact law is the master's)
# ---------------------------------------------------------------------------------------------

def hertz_constant(wheel_radius: float, tread: str = "conical") -> float:
    """Zhai's Hertz constant G [m/N^(2/3)] from the wheel radius R [m] (delta = G F^(2/3)).

    conical tread: G = 4.57 R^-0.149 1e-8; worn tread: G = 3.86 R^-0.115 1e-8.
    """
    if not (np.isfinite(wheel_radius) and wheel_radius > 0):
        raise ParameterError("wheel_radius", wheel_radius, "must be a finite positive radius [m]")
    if tread == "conical":
        return 4.57e-8 * wheel_radius ** -0.149
    if tread == "worn":
        return 3.86e-8 * wheel_radius ** -0.115
    raise ParameterError("tread", tread, "must be 'conical' or 'worn'")


def hertz_linear_stiffness(wheel_load: float, G: float) -> float:
    """Tangent stiffness dF/d(delta) = 1.5 F^(1/3) / G [N/m] of F = (delta/G)^1.5 at load F [N]."""
    return 1.5 * np.cbrt(wheel_load) / G


def conservative_contact_stiffness(model: "CarModel") -> float:
    """Linearised Hertz stiffness [N/m] at DYNAMIC_LOAD_FACTOR times the largest static wheel
    load, with Zhai's conical-tread G from the wheel radius: the default for the step limit."""
    load = DYNAMIC_LOAD_FACTOR * float(np.max(model.static_wheel_loads()))
    return hertz_linear_stiffness(load, hertz_constant(model.params.wheel_radius))


# ---------------------------------------------------------------------------------------------
# The car
# ---------------------------------------------------------------------------------------------

def _validate(p: VehicleParams, gravity: float) -> None:
    positive = ("carbody_mass", "carbody_pitch_inertia", "bogie_mass", "bogie_pitch_inertia",
                "wheelset_mass", "primary_stiffness", "secondary_stiffness",
                "bogie_half_spacing", "axle_half_spacing", "wheel_radius")
    for name in FIELD_NAMES:
        value = getattr(p, name)
        if not isinstance(value, (int, float, np.floating)) or not np.isfinite(value):
            raise ParameterError(name, value, "must be a finite number")
        if name in positive and value <= 0:
            raise ParameterError(name, value, "must be > 0")
        if name not in positive and value < 0:
            raise ParameterError(name, value, "must be >= 0 (damping cannot be negative)")
    if p.axle_half_spacing >= p.bogie_half_spacing:
        raise ParameterError("axle_half_spacing", p.axle_half_spacing,
                             f"must be < bogie_half_spacing = {p.bogie_half_spacing!r} "
                             "(the bogies would overlap)")
    if not (np.isfinite(gravity) and gravity >= 0):
        raise ParameterError("gravity", gravity, "must be finite and >= 0 [m/s2]")


class CarModel:
    """Mass, damping and stiffness matrices of the half car and its static analysis.

    `params` are whole-car published values (VehicleParams); `gravity` [m/s2].
    Attributes: params, gravity, M, C, K (10x10), m (diagonal of M), wheel_offsets (4,) [m].
    """

    wheel_dofs = WHEEL_DOFS

    def __init__(self, params: VehicleParams, gravity: float = 9.81):
        _validate(params, gravity)
        self.params, self.gravity = params, float(gravity)
        p = params
        lc, lt = p.bogie_half_spacing, p.axle_half_spacing
        self.m = np.array([p.carbody_mass, p.carbody_pitch_inertia,
                           p.bogie_mass, p.bogie_pitch_inertia,
                           p.bogie_mass, p.bogie_pitch_inertia,
                           p.wheelset_mass, p.wheelset_mass,
                           p.wheelset_mass, p.wheelset_mass]) / 2.0
        self.M = np.diag(self.m)
        # Each suspension element stretches by b @ X (compression of the spring, positive when
        # the lower body moves down relative to the upper one). K = sum k b b^T is symmetric by
        # construction; C the same with the dampers.
        secondary = [self._b({2: 1, 0: -1, 1: lc}),     # z_t1 - (z_c - lc th_c)
                     self._b({4: 1, 0: -1, 1: -lc})]    # z_t2 - (z_c + lc th_c)
        primary = [self._b({6: 1, 2: -1, 3: lt}),       # z_w1 - (z_t1 - lt th_t1)
                   self._b({7: 1, 2: -1, 3: -lt}),      # z_w2 - (z_t1 + lt th_t1)
                   self._b({8: 1, 4: -1, 5: lt}),       # z_w3 - (z_t2 - lt th_t2)
                   self._b({9: 1, 4: -1, 5: -lt})]      # z_w4 - (z_t2 + lt th_t2)
        self.K = (p.secondary_stiffness * sum(np.outer(b, b) for b in secondary)
                  + p.primary_stiffness * sum(np.outer(b, b) for b in primary))
        self.C = (p.secondary_damping * sum(np.outer(b, b) for b in secondary)
                  + p.primary_damping * sum(np.outer(b, b) for b in primary))
        self.wheel_offsets = np.array([0.0, -2 * lt, -2 * lc, -2 * lc - 2 * lt])

    @staticmethod
    def _b(coeffs: dict[int, float]) -> np.ndarray:
        b = np.zeros(N_DOF)
        for i, c in coeffs.items():
            b[i] = c
        return b

    def gravity_load(self) -> np.ndarray:
        """Weight on each DOF [N] (zero on the pitch rows), downward positive."""
        g = self.gravity * self.m
        g[[1, 3, 5]] = 0.0
        return g

    def half_car_weight(self) -> float:
        """Weight of the half car [N]."""
        return float(self.gravity_load().sum())

    def static_state(self, z_support=None) -> np.ndarray:
        """All 10 DOFs in static equilibrium with the wheelsets held at z_support (4,) [m]."""
        zw = np.zeros(N_WHEELS) if z_support is None else np.asarray(z_support, float)
        if zw.shape != (N_WHEELS,) or not np.all(np.isfinite(zw)):
            raise ParameterError("z_support", z_support, "must be 4 finite wheel heights [m]")
        b = slice(0, 6)
        rhs = self.gravity_load()[b] - self.K[b, 6:] @ zw
        X = np.empty(N_DOF)
        X[b] = np.linalg.solve(self.K[b, b], rhs)
        X[6:] = zw
        return X

    def quasi_static_velocity(self, v_support) -> np.ndarray:
        """All 10 DOF velocities [m/s, rad/s] with the wheelsets moving at v_support (4,) and
        the bodies following quasi-statically: V_b = -K_bb^-1 K_bw v_w. The car is statically
        determinate, so this is a rigid-body motion that stretches no suspension element."""
        vw = np.asarray(v_support, float)
        if vw.shape != (N_WHEELS,) or not np.all(np.isfinite(vw)):
            raise ParameterError("v_support", v_support, "must be 4 finite wheel velocities [m/s]")
        V = np.empty(N_DOF)
        V[:6] = -np.linalg.solve(self.K[:6, :6], self.K[:6, 6:] @ vw)
        V[6:] = vw
        return V

    def static_contact_forces(self, X: np.ndarray) -> np.ndarray:
        """Contact forces (4,) [N] that hold the wheelsets of state X at rest (V = 0)."""
        return self.gravity_load()[6:] - self.K[6:] @ X

    def static_wheel_loads(self) -> np.ndarray:
        """Static wheel loads (4,) [N]; their sum is the half car's weight.

        The car is statically determinate (carbody on two air springs, each bogie on two
        axle boxes), so the loads do not depend on the support heights.
        """
        return self.static_contact_forces(self.static_state())

    def free_body_modes(self) -> np.ndarray:
        """The 4 zero-energy motions (10, 4) of the free car: car bounce, car pitch and the
        pitch of each bogie (its axle boxes follow; the air spring acts at the bogie centre)."""
        p = self.params
        lc, lt = p.bogie_half_spacing, p.axle_half_spacing
        x_w = np.array([lc + lt, lc - lt, -lc + lt, -lc - lt])  # wheel positions from car centre
        bounce = np.r_[1, 0, 1, 0, 1, 0, 1, 1, 1, 1].astype(float)
        pitch = np.r_[0, 1, -lc, 1, lc, 1, -x_w]
        bogie1 = np.r_[0, 0, 0, 1, 0, 0, -lt, lt, 0, 0]
        bogie2 = np.r_[0, 0, 0, 0, 0, 1, 0, 0, -lt, lt]
        return np.column_stack([bounce, pitch, bogie1, bogie2])

    def with_contact_springs(self, contact_stiffness: float) -> np.ndarray:
        """K plus a linear spring [N/m] from every wheelset to rigid ground."""
        Kc = self.K.copy()
        Kc[WHEEL_DOFS, WHEEL_DOFS] += contact_stiffness
        return Kc

    def max_stable_dt(self, contact_stiffness: float = 0.0, psi: float = 0.5,
                      phi: float = 0.5) -> float:
        """Largest stable Zhai step [s] for the car with a linear contact spring [N/m] on
        every wheel (the linearised Hertz stiffness the master declares)."""
        if not (np.isfinite(contact_stiffness) and contact_stiffness >= 0):
            raise ParameterError("contact_stiffness", contact_stiffness, "must be finite and >= 0 [N/m]")
        return zhai_max_stable_dt(self.m, self.C, self.with_contact_springs(contact_stiffness),
                                  psi, phi)


class LinearOscillator:
    """A single DOF m x'' + c x' + k x = -F (F like a contact force), for checking the
    integrator's stability limit and convergence on the simplest system."""

    wheel_dofs = np.array([0])

    def __init__(self, mass: float, stiffness: float, damping: float = 0.0):
        if not (np.isfinite(mass) and mass > 0):
            raise ParameterError("mass", mass, "must be finite and > 0 [kg]")
        for name, v, unit in (("stiffness", stiffness, "N/m"), ("damping", damping, "N.s/m")):
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(name, v, f"must be finite and >= 0 [{unit}]")
        self.m = np.array([float(mass)])
        self.M, self.K, self.C = np.diag(self.m), np.array([[float(stiffness)]]), np.array([[float(damping)]])

    def gravity_load(self) -> np.ndarray:
        return np.zeros(1)

    def max_stable_dt(self, contact_stiffness: float = 0.0, psi: float = 0.5, phi: float = 0.5) -> float:
        return zhai_max_stable_dt(self.m, self.C, self.K + contact_stiffness, psi, phi)


def wheel_positions(x_start: float, speed: float, t: float, wheel_offsets) -> np.ndarray:
    """Positions along the track [m] of the wheels at time t [s]: x_start + speed t + offset_i.

    x_start [m] is the position of wheel 1 at t = 0, speed [m/s] >= 0.
    """
    if not (np.isfinite(speed) and speed >= 0):
        raise ParameterError("speed", speed, "must be finite and >= 0 [m/s]")
    if not np.isfinite(x_start):
        raise ParameterError("x_start", x_start, "must be finite [m]")
    return x_start + speed * t + np.asarray(wheel_offsets, float)


# ---------------------------------------------------------------------------------------------
# Zhai's explicit two-step method
# ---------------------------------------------------------------------------------------------

def _check_psi_phi(psi: float, phi: float) -> None:
    for name, v in (("psi", psi), ("phi", phi)):
        if not (np.isfinite(v) and 0 < v <= 1):
            raise ParameterError(name, v, "Zhai's parameter must be in (0, 1] (1/2 recommended)")


def _spectral_radius(m, C, K, dt, psi, phi) -> float:
    """Spectral radius of the one-step map of the free system, state (X, dt V, dt^2 A_prev)."""
    n = len(m)
    I = np.eye(n)
    P = -dt * dt * K / m[:, None]
    Q = -dt * C / m[:, None]
    T = np.block([[I + (0.5 + psi) * P, I + (0.5 + psi) * Q, -psi * I],
                  [(1 + phi) * P, I + (1 + phi) * Q, -phi * I],
                  [P, Q, np.zeros((n, n))]])
    return float(np.max(np.abs(np.linalg.eigvals(T))))


def zhai_max_stable_dt(m, C, K, psi: float = 0.5, phi: float = 0.5, rtol: float = 1e-10) -> float:
    """Largest step [s] for which Zhai's method is stable on M x'' + C x' + K x = 0 (M = diag m).

    Bisection on the spectral radius of the exact one-step map (damping included). Without
    damping the limit is 2 / omega_max for psi = phi = 1/2; damping lowers it slightly. Zero
    modes (a free car) have eigenvalue 1 and do not limit the step.
    """
    _check_psi_phi(psi, phi)
    m = np.asarray(m, float)
    omega2 = np.linalg.eigvalsh(K / np.sqrt(np.outer(m, m)))  # M^-1/2 K M^-1/2
    omega_max = float(np.sqrt(max(omega2.max(), 0.0)))
    if omega_max == 0.0:
        return float("inf")
    tol = 1e-7  # eigenvalue 1 of a zero mode is a Jordan block: |lambda| - 1 ~ sqrt(eps)

    def stable(dt: float) -> bool:
        return _spectral_radius(m, C, K, dt, psi, phi) <= 1.0 + tol

    lo, hi = 0.0, 2.0 / omega_max
    while stable(hi):       # only for psi, phi != 1/2 or exotic damping
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


class ZhaiIntegrator:
    """Zhai's explicit two-step integration of a CarModel (or LinearOscillator, or the 3D
    car of tti_vehicle3d.py, which is stepped with generalised forces: step_generalised).

        X_{n+1} = X_n + V_n dt + (1/2 + psi) A_n dt^2 - psi A_{n-1} dt^2
        V_{n+1} = V_n + (1 + phi) A_n dt - phi A_{n-1} dt
        A_n     = M^-1 (F_gravity - S F_contact,n - C V_n - K X_n)

    with psi = phi = 0 on the first step (and on the first step after a step-size change).
    X_{n+1} needs only A_n, so positions at t_{n+1} do not depend on the force at t_{n+1}.
    `contact_stiffness` [N/m] is the linearised contact spring used for the stability check.
    """

    def __init__(self, model, dt: float, psi: float = 0.5, phi: float = 0.5, X0=None, V0=None,
                 contact_stiffness: float = 0.0, compiled: bool = True):
        _check_psi_phi(psi, phi)
        self.model, self.psi, self.phi = model, float(psi), float(phi)
        self.contact_stiffness = float(contact_stiffness)
        n = len(model.m)
        self.X = np.zeros(n) if X0 is None else np.array(X0, dtype=float)
        self.V = np.zeros(n) if V0 is None else np.array(V0, dtype=float)
        for name, arr in (("X0", self.X), ("V0", self.V)):
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ParameterError(name, arr, f"must be {n} finite values")
        # M is diagonal: precompute M^-1 K, M^-1 C and the gravity acceleration, so a step is
        # two n x n mat-vecs.
        self._MinvK = model.K / model.m[:, None]
        self._MinvC = model.C / model.m[:, None]
        self._g = model.gravity_load() / model.m
        # a model without per-wheel vertical rows (the 3D car) takes generalised forces instead
        self._wheel = np.asarray(getattr(model, "wheel_dofs", ()), dtype=int)
        self._inv_mw = 1.0 / model.m[self._wheel]
        self._inv_m = 1.0 / model.m
        self._ones = np.ones(n)
        self._bind(compiled)
        self.A_prev = np.zeros(n)
        self.n = 0
        self._restart = True   # the next step uses psi = phi = 0
        self.dt = 0.0
        self.set_dt(dt)

    def _bind(self, compiled: bool) -> None:
        """The compiled step (tti_vehicle_kernels.py) and its arguments, or _lib = None: numpy,
        the same answers to round-off."""
        self._lib = kernels.LIB if compiled else None
        if self._lib is not None:
            self._c = [np.ascontiguousarray(a, dtype=t) for a, t in (
                (self._MinvK, float), (self._MinvC, float), (self._g, float),
                (self._wheel, np.int64), (self._inv_mw, float))]
            pK, pC, pg, pw, pm = (kernels.ptr(a) for a in self._c)
            self._args = (len(self._g), pK, pC, pg)
            self._wheel_args = (self._wheel.size, pw, pm)
            self._held = (None,) * 8
            self._held_F = (None, 0)  # the last force array and its address
            self._afree = np.empty(len(self._g))  # free accelerations at the end of a step
            self._afree_of = (None, None, -1)     # ... of this (X, V, step count)
            self._afree_args = (kernels.ptr(self._afree),)

    # copies and the serialized FMU state (tti_state) carry no library handle or addresses: bound again
    _UNBOUND = ("_lib", "_c", "_args", "_wheel_args", "_held", "_held_F", "_afree", "_afree_of",
                "_afree_args")

    @property
    def compiled(self) -> bool:
        """Whether steps run in the compiled kernel (no numpy floating-point warnings there)."""
        return self._lib is not None

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items() if k not in self._UNBOUND}
        state["_compiled"] = self.__dict__.get("_lib") is not None
        return state

    def __setstate__(self, state):
        compiled = state.pop("_compiled", True)
        self.__dict__.update(state)
        self._bind(compiled)

    def set_dt(self, dt: float) -> None:
        """Set the step [s]; refuses a step above the stability limit. A change of step makes
        the next step a start step (psi = phi = 0), since A_{n-1} belongs to the old step."""
        if not (np.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "step size must be finite and > 0 [s]")
        if dt == self.dt:
            return
        dt_max = self.model.max_stable_dt(self.contact_stiffness, self.psi, self.phi)
        if dt > dt_max:
            raise ParameterError(
                "dt", dt, f"exceeds the explicit stability limit of Zhai's method: the largest "
                f"stable step is {dt_max:.6g} s (psi = {self.psi}, phi = {self.phi}, contact "
                f"stiffness {self.contact_stiffness:.4g} N/m on every wheel)")
        if self.dt != 0.0:
            self._restart = True
        self.dt, self.dt_max = float(dt), dt_max

    def free_accelerations(self) -> np.ndarray:
        """A [DOF units/s2] of every DOF at the current state from gravity and the suspension
        alone (no contact force): exact on the rows no contact force enters."""
        A = self._g - self._MinvK @ self.X
        A -= self._MinvC @ self.V
        return A

    def accelerations(self, F_contact) -> np.ndarray:
        """A [DOF units/s2] at the current state for contact forces F_contact (per wheel) [N]."""
        A = self.free_accelerations()
        A[self._wheel] -= np.asarray(F_contact, float) * self._inv_mw
        return A

    def body_accelerations(self) -> np.ndarray:
        """Accelerations of the carbody and bogie DOFs (first 6) at the current state; exact,
        since no contact force enters those rows."""
        if self._lib is not None:  # the kernel computed them at the end of the last step
            X, V, n = self._afree_of
            if X is self.X and V is self.V and n == self.n:
                return self._afree[:6].copy()
        return self.free_accelerations()[:6]

    def step(self, F_contact) -> None:
        """Advance X, V from t_n to t_{n+1} with the contact forces at t_n (per wheel) [N].

        X and V are updated in place (copy them to keep a value)."""
        if self._lib is not None:
            F = np.ascontiguousarray(F_contact, dtype=float)
            if F.shape == self._wheel.shape:  # else numpy reports the bad shape
                self._step_compiled(None, F)
                return
        self._advance(self.accelerations(F_contact))

    def step_generalised(self, Q) -> None:
        """Advance X, V from t_n to t_{n+1} with generalised external forces Q at t_n (one per
        DOF, in N or N.m, gravity excluded: the model adds it), e.g. the 3D car's mapped
        wheel-rail forces."""
        Q = np.asarray(Q, dtype=float)
        if Q.shape != self.X.shape:
            raise ParameterError("Q", Q, f"must be {len(self.X)} generalised forces, one per DOF")
        if self._lib is not None:
            self._step_compiled(np.ascontiguousarray(Q * self._inv_m), None)
            return
        A = self.free_accelerations()
        A += Q * self._inv_m
        self._advance(A)

    def _step_compiled(self, Qm, F) -> None:
        """The step in one kernel call: generalised accelerations Qm [DOF units/s2] or wheel
        forces F [N] (the other None), then as _advance."""
        psi, phi = (0.0, 0.0) if self._restart else (self.psi, self.phi)
        dt = self.dt
        p = kernels.ptr
        # addresses of X, V and two acceleration buffers (A_prev and the next A alternate),
        # taken again only when set_state replaced an array (an address costs ~1 us)
        held = self._held
        if not (held[0] is self.X and held[1] is self.V
                and (held[2] is self.A_prev or held[3] is self.A_prev)):
            bufs = (self.A_prev, np.empty(len(self.X)))
            held = self._held = (self.X, self.V, *bufs, p(self.X), p(self.V), p(bufs[0]), p(bufs[1]))
        k = 0 if held[2] is self.A_prev else 1  # A_prev's buffer; A goes into the other
        A = held[3 - k]
        wheels = self._wheel_args if F is not None else (0, None, None)
        if F is not None and F is not self._held_F[0]:  # (the facade passes one array)
            self._held_F = (F, p(F))
        # the free accelerations at the end (two more mat-vecs) for body_accelerations, which
        # only the per-wheel (2D) facade reads: the 3D facade maps the state itself
        afree = self._afree_args if F is not None else (None,)
        ok = self._lib.zhai_step(*self._args, None if Qm is None else p(Qm), *wheels,
                                 None if F is None else self._held_F[1], dt, (0.5 + psi) * dt * dt,
                                 psi * dt * dt, (1 + phi) * dt, phi * dt, held[4], held[5],
                                 held[6 + k], held[7 - k], *afree)
        self.A_prev = A
        self.n += 1
        self._restart = False
        self._afree_of = (self.X, self.V, self.n) if F is not None else (None, None, -1)
        if not ok:
            self._raise_divergence()

    def _advance(self, A: np.ndarray) -> None:
        psi, phi = (0.0, 0.0) if self._restart else (self.psi, self.phi)
        dt = self.dt
        X, V = self.X, self.V
        X += dt * V
        X += ((0.5 + psi) * dt * dt) * A
        V += ((1 + phi) * dt) * A
        if psi:
            X -= (psi * dt * dt) * self.A_prev
        if phi:
            V -= (phi * dt) * self.A_prev
        self.A_prev = A
        self.n += 1
        self._restart = False
        # one scalar test per step: a non-finite entry makes the sum non-finite
        if not math.isfinite(self._ones @ X + self._ones @ V):
            self._raise_divergence()

    def _raise_divergence(self):
        # (a finite state summing beyond 1.8e308 lands here too: no error then)
        for what, arr in (("displacement", self.X), ("velocity", self.V)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                i = int(bad[0])
                names = getattr(self.model, "dof_names", DOF_NAMES if len(arr) == N_DOF else None)
                meanings = getattr(self.model, "dof_meaning", DOF_MEANING if len(arr) == N_DOF else None)
                name = names[i] if names else f"dof {i}"
                meaning = f" ({meanings[i]})" if meanings else ""
                err = DivergenceError(
                    f"non-finite {what} of {name}{meaning} = {arr[i]} after step {self.n}")
                err.dof, err.step = name, self.n
                raise err

    # -- state for rollback ----------------------------------------------------------------
    def get_state(self) -> dict:
        """Everything the continuation depends on, as copies."""
        return {"X": self.X.copy(), "V": self.V.copy(), "A_prev": self.A_prev.copy(),
                "n": self.n, "restart": self._restart, "dt": self.dt,
                "dt_max": getattr(self, "dt_max", None)}

    def set_state(self, s: dict) -> None:
        self.X, self.V, self.A_prev = s["X"].copy(), s["V"].copy(), s["A_prev"].copy()
        self.n, self._restart, self.dt, self.dt_max = s["n"], s["restart"], s["dt"], s["dt_max"]
