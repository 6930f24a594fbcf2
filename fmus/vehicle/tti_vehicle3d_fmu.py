"""FMI 2.0 co-simulation facade of the 35-DOF spatial car (contract v2, docs/interface.md).

Physics in tti_vehicle3d.py (Vehicle3D: M, K, C, static state) integrated by
tti_vehicle_zhai.ZhaiIntegrator.step_generalised. One instance is one car.

- Inputs per wheelset i: the wrench of both rails, wheelset[i].Fy, .Fz (down +: a loaded
  wheelset has Fz < 0), .Mx, .My, .Mz about its centre of gravity (the master sums the
  per-contact forces as Vehicle3D.contact_generalised_forces does). Held over a step.
- Outputs at the end of initialization and of every do_step, cached; none depends on the
  current inputs (no direct feedthrough). Carbody accelerations are exact from X_{n+1},
  V_{n+1}: no contact force enters the carbody rows.
- Static start: wheel[i].{s}.F_static (calculated parameters) for the master's static track
  solve; wheel[i].{s}.z_init (support heights) and .v_init (their velocities) are read at
  exitInitializationMode: Vehicle3D.static_state and quasi_static_velocity.
- Errors as in the 2D facade (tti_vehicle_facade.py): never raised into pythonfmu; every
  problem of the parameters and start inputs is logged at exitInitializationMode, each on
  its line, and every later doStep refuses naming them all.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pythonfmu.fmi2slave import Fmi2Causality, Fmi2Slave, Fmi2Status, Fmi2Variability, Real

try:
    import tti_errors  # noqa: F401  inside the FMU every module sits flat in resources/
except ImportError:  # pythonfmu's builder first imports this script from the source tree
    sys.path.append(str(Path(__file__).resolve().parents[1] / "common"))
import tti_state
from tti_errors import DivergenceError, ParameterError, TTIError
from tti_vehicle3d import LOCAL_DOFS, N_WHEELSETS, SIDES, SuspensionElement, Vehicle3D
from tti_vehicle3d_params import (CAR_PARAMETERS_3D, DEFAULT_SET_3D, FIELD_NAMES_3D,
                                  PARAMETER_SETS_3D, Vehicle3DParams)
from tti_vehicle_facade import VehicleFacade
from tti_vehicle_zhai import ZhaiIntegrator, conservative_contact_stiffness, wheel_positions

N_BOGIES = 2
WS = range(1, N_WHEELSETS + 1)
# The wrench inputs and the DOF (LOCAL_DOFS: y, z, roll, yaw, pitch) each acts on
WRENCH = (("Fy", 0, "N", "lateral force on wheelset {i} by both rails, +y"),
          ("Fz", 1, "N", "vertical force on wheelset {i} by both rails, downward positive "
                         "(a loaded wheelset has Fz < 0)"),
          ("Mx", 2, "N.m", "roll moment on wheelset {i} about its centre of gravity, right side down +"),
          ("Mz", 3, "N.m", "yaw moment on wheelset {i} about its centre of gravity, nose right +"),
          ("My", 4, "N.m", "moment on wheelset {i} about the axle (spin torque), nose-up +"))
_WS_OUT = (("y", "m", "lateral displacement, +y"),
           ("z", "m", "vertical displacement from the unloaded position, downward positive"),
           ("roll", "rad", "roll, right side down positive"),
           ("yaw", "rad", "yaw, nose to the right positive"),
           ("vy", "m/s", "lateral velocity"),
           ("vz", "m/s", "vertical velocity, downward positive"),
           ("vroll", "rad/s", "roll rate"),
           ("vyaw", "rad/s", "yaw rate"),
           ("vpitch", "rad/s", "spin perturbation rate: spin about the axle is -V/r0 + vpitch"))
_ACC = (("a", "vertical", "downward positive"), ("ay", "lateral", "+y"))
_WHERE = (("", "centre"), ("_front", "front"), ("_rear", "rear"))
_BODIES = ["carbody"] + [f"bogie[{j}]" for j in range(1, N_BOGIES + 1)]

# Output names in the order _compute_outputs fills them
_OUTPUT_KEYS = ([f"wheelset[{i}].x" for i in WS]
                + [f"wheelset[{i}].{q}" for q, _, _ in _WS_OUT for i in WS]
                + [f"carbody.{q}{w}" for q, _, _ in _ACC for w, _ in _WHERE]
                + [f"{b}.{d}" for b in _BODIES for d in LOCAL_DOFS]
                + [f"{b}.v{d}" for b in _BODIES for d in LOCAL_DOFS])
_OUTPUT_INDEX = {name: i for i, name in enumerate(_OUTPUT_KEYS)}
# rows of [X; V] (70) the outputs read: per quantity the four wheelsets; the bodies' 15 and 15
_PICK_WHEELSETS = np.array([15 + 5 * w + j for j in range(4) for w in range(N_WHEELSETS)]
                           + [35 + 15 + 5 * w + j for j in range(5) for w in range(N_WHEELSETS)])
_PICK_BODIES = np.r_[0:15, 35:50]
_DOF_UNIT = {"y": "m", "z": "m", "roll": "rad", "yaw": "rad", "pitch": "rad"}
_AXES = "track axes: y right, z down, roll right side down, yaw nose right, pitch nose up"


class TtiVehicle3D(VehicleFacade, Fmi2Slave):
    """One car: carbody, two bogie frames, four wheelsets; 35 DOF over two rails."""

    author = "tti-cosim"
    description = ("35-DOF spatial car (carbody, 2 bogie frames, 4 wheelsets; lateral, vertical, "
                   "roll, yaw, pitch) integrated with Zhai's explicit method; per wheelset the "
                   "wrench of both rails in, wheelset poses and rates out (contract v2)")
    version = "0.1.0"
    PARAMETER_SETS, PARAMS, PARAM_FIELDS = PARAMETER_SETS_3D, Vehicle3DParams, FIELD_NAMES_3D

    FIELD_TO_FMI = {field: name for name, field, _, _ in CAR_PARAMETERS_3D}
    FIELD_TO_FMI.update({"psi": "zhai.psi", "phi": "zhai.phi", "dt": "step size dt"})

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter_set = DEFAULT_SET_3D
        self._explicit: dict[str, float] = {}   # Vehicle3DParams fields the master set
        self.speed, self.x_start = 0.0, 0.0
        self.psi, self.phi, self.gravity = 0.5, 0.5, 9.81
        self.contact_stiffness = 0.0
        self.lateral_contact_stiffness = 0.0
        self.creep_damping = 0.0
        self._W = np.zeros((N_WHEELSETS, len(LOCAL_DOFS)))   # wrench per wheelset, LOCAL_DOFS order
        self._z_init = np.zeros((N_WHEELSETS, 2))
        self._v_init = np.zeros((N_WHEELSETS, 2))
        self._t = 0.0
        self._initialized = False
        self._car: Vehicle3D | None = None
        self._X0 = self._V0 = None
        self._integ: ZhaiIntegrator | None = None
        self._cache: dict = {}                  # derived values keyed by their inputs
        self._out: list[float] = []             # outputs in _OUTPUT_KEYS order
        self._failure: str | None = None        # first sticky error; doStep then refuses
        self._logged: set[str] = set()          # messages already logged
        self._register()
        self._index_io(_OUTPUT_INDEX, {f"wheelset[{i + 1}].{q}": i * len(LOCAL_DOFS) + j
                                       for i in range(N_WHEELSETS) for q, j, _, _ in WRENCH})

    # -- variables ---------------------------------------------------------------------------
    def _register(self):
        fixed = Fmi2Variability.fixed
        calc, inp = Fmi2Causality.calculatedParameter, Fmi2Causality.input
        self._register_parameters("3D parameter set", CAR_PARAMETERS_3D, " (whole car)", (
                ("speed", "speed", "m/s", "running speed, >= 0"),
                ("x_start", "x_start", "m", "position of wheelset 1 along the track at t = 0"),
                ("zhai.psi", "psi", "1", "Zhai's parameter psi, in (0, 1]"),
                ("zhai.phi", "phi", "1", "Zhai's parameter phi, in (0, 1]"),
                ("gravity", "gravity", "m/s2", "gravitational acceleration"),
                ("contact_stiffness", "contact_stiffness", "N/m",
                 "linearised vertical contact stiffness per wheel for the step-size stability "
                 "check; 0 = linearised Hertz (conical-tread G) at 3x the static wheel load"),
                ("lateral_contact_stiffness", "lateral_contact_stiffness", "N/m",
                 "linearised lateral contact stiffness per wheel (e.g. a flange spring) for the "
                 "step-size stability check, >= 0"),
                ("creep_damping", "creep_damping", "N.s/m",
                 "linear creep damping per wheel, longitudinal and lateral (f / V), for the "
                 "step-size stability check, >= 0")))
        self.register_variable(Real(
            "wheel_radius", causality=calc, variability=fixed,
            description="nominal rolling radius r0 of the car (parameter set and wheelset.radius) [m]",
            getter=lambda: self._live(lambda: self._params().wheel_radius)))
        self.register_variable(Real(
            "zhai.max_stable_step", causality=calc, variability=fixed,
            description="largest stable communication step with the declared contact stiffnesses [s]",
            getter=lambda: self._live(self._max_stable_step)))
        for i in range(N_WHEELSETS):
            for q, j, unit, meaning in WRENCH:
                self.register_variable(Real(
                    f"wheelset[{i + 1}].{q}", causality=inp,
                    description=f"{meaning.format(i=i + 1)} [{unit}]",
                    getter=lambda i=i, j=j: float(self._W[i, j]),
                    setter=lambda v, i=i, j=j: self._W.__setitem__((i, j), v)))
        for i in range(N_WHEELSETS):
            for s, side in enumerate(SIDES):
                w = f"wheel[{i + 1}].{side}"
                for q, attr, unit, what in (
                        ("z_init", "_z_init", "m", "support height (rail deflection + irregularity "
                                                   "+ Hertz compression) for the static start"),
                        ("v_init", "_v_init", "m/s", "support's vertical velocity at t = 0 (on a "
                                                     "rough track; the bodies follow quasi-statically)")):
                    self.register_variable(Real(
                        f"{w}.{q}", causality=inp,
                        description=f"{what}, {side} wheel of wheelset {i + 1}, read at "
                                    f"exitInitializationMode, downward positive [{unit}]",
                        getter=lambda a=attr, i=i, s=s: float(getattr(self, a)[i, s]),
                        setter=lambda v, a=attr, i=i, s=s: getattr(self, a).__setitem__((i, s), v)))
                self.register_variable(Real(
                    f"{w}.F_static", causality=calc, variability=fixed,
                    description=f"static load of the {side} wheel of wheelset {i + 1} on level "
                                "supports, compression positive [N]",
                    getter=lambda i=i, s=s: self._live(lambda: float(self._static_loads()[i, s]))))
        outputs = [(f"wheelset[{i}].x", "m", f"position of wheelset {i} along the track") for i in WS]
        outputs += [(f"wheelset[{i}].{q}", unit, f"wheelset {i} {meaning}")
                    for q, unit, meaning in _WS_OUT for i in WS]
        outputs += [(f"carbody.{q}{w}", "m/s2", f"carbody {what} acceleration at its centre-of-"
                     f"gravity height, {'at its centre' if at == 'centre' else f'above the {at} bogie pivot'}, {sign}")
                    for q, what, sign in _ACC for w, at in _WHERE]
        outputs += [(f"{b}.{d}", _DOF_UNIT[d], f"{b} {d} ({_AXES})") for b in _BODIES for d in LOCAL_DOFS]
        outputs += [(f"{b}.v{d}", _DOF_UNIT[d] + "/s", f"{b} {d} rate ({_AXES})")
                    for b in _BODIES for d in LOCAL_DOFS]
        for name, unit, meaning in outputs:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        description=f"{meaning} [{unit}]",
                                        getter=lambda n=name: self._output(n)))

    def _inputs(self) -> np.ndarray:
        return self._W.reshape(-1)   # a view: the batched writes go into _W

    # -- derived quantities (rebuilt when their inputs change; raise TTIError) -------------------
    def _vehicle(self) -> Vehicle3D:
        key = (self._params(), self.gravity, self.speed)
        if self._cache.get("car_key") != key:
            self._cache["car"] = Vehicle3D(*key)   # one ParameterError listing every problem
            self._cache["car_key"] = key
        return self._cache["car"]

    def _static_loads(self) -> np.ndarray:
        car = self._vehicle()
        if self._cache.get("loads_of") is not car:
            self._cache.update(loads=car.static_wheel_loads(), loads_of=car)
        return self._cache["loads"]

    def _stiffnesses(self, car: Vehicle3D) -> tuple[float, float, float]:
        """(vertical, lateral, creep damping) per wheel for the step limit."""
        kv = self.contact_stiffness if self.contact_stiffness > 0 else conservative_contact_stiffness(car)
        return kv, self.lateral_contact_stiffness, self.creep_damping

    def _max_stable_step(self) -> float:
        car = self._vehicle()
        errors = self._solver_problems()
        if errors:
            raise errors[0]
        kv, kl, cc = self._stiffnesses(car)
        return car.max_stable_dt(kv, self.psi, self.phi, lateral_contact_stiffness=kl,
                                 creep_damping=cc)   # cached by the car per argument set

    def _solver_problems(self) -> list[ParameterError]:
        """The rules of the facade's own parameters (the car's are Vehicle3D's)."""
        out = []
        for name, v in (("zhai.psi", self.psi), ("zhai.phi", self.phi)):
            if not (np.isfinite(v) and 0 < v <= 1):
                out.append(ParameterError(name, v, "Zhai's parameter must be in (0, 1] (1/2 recommended)"))
        for name, v, unit in (("contact_stiffness", self.contact_stiffness, "N/m"),
                              ("lateral_contact_stiffness", self.lateral_contact_stiffness, "N/m"),
                              ("creep_damping", self.creep_damping, "N.s/m")):
            if not (np.isfinite(v) and v >= 0):
                out.append(ParameterError(name, v, f"must be finite and >= 0 [{unit}]"
                                          + (" (0 = conservative Hertz bound)" if name == "contact_stiffness" else "")))
        if not np.isfinite(self.x_start):
            out.append(ParameterError("x_start", self.x_start, "must be finite [m]"))
        return out

    def _problems(self) -> list[ParameterError]:
        """Every rule the parameters and the start inputs break (all at once)."""
        out = []
        try:
            self._vehicle()
        except ParameterError as e:
            out += [ParameterError(n, v, r) for n, v, r in getattr(e, "problems", [(e.name, e.value, e.rule)])]
        out += self._solver_problems()
        for name, arr in (("z_init", self._z_init), ("v_init", self._v_init)):
            for i, s in zip(*np.nonzero(~np.isfinite(arr))):
                out.append(ParameterError(f"wheel[{i + 1}].{SIDES[s]}.{name}", float(arr[i, s]),
                                          "must be finite [m]" if name == "z_init" else "must be finite [m/s]"))
        return out

    def _initial_state(self):
        """Car, static state and initial velocities for the parameters, z_init and v_init
        (TTIError on the first problem; _problems lists them all)."""
        car = self._vehicle()
        errors = self._solver_problems()
        if errors:
            raise errors[0]
        return car, car.static_state(self._z_init), car.quasi_static_velocity(self._v_init)

    # -- outputs ----------------------------------------------------------------------------------
    def _output(self, name: str) -> float:
        if not self._initialized:   # initialization mode: follow parameters and z_init live
            try:
                car, X0, V0 = self._initial_state()
                self._compute_outputs(car, X0, V0, self._t, check=True)
            except TTIError as e:
                self._log_error(e, once=True)
                return float("nan")
        return self._out[_OUTPUT_INDEX[name]] if self._out else float("nan")

    def _compute_outputs(self, car: Vehicle3D, X, V, t: float, check: bool = False):
        if check:   # speed and x_start are checked once (initialization), not every step
            x = wheel_positions(self.x_start, self.speed, t, car.wheel_offsets)
        else:
            x = self.x_start + self.speed * t + car.wheel_offsets
        z = np.concatenate((X, V))
        L, c = self._acceleration_map(car)
        # in the order of _OUTPUT_KEYS: x, wheelset poses and rates, carbody accelerations (exact
        # from the state: no contact force enters the carbody rows), body DOFs and rates
        self._out = np.concatenate((x, z[_PICK_WHEELSETS], c + L @ z, z[_PICK_BODIES])).tolist()

    def _acceleration_map(self, car: Vehicle3D):
        if self._cache.get("acc_of") is not car:
            self._cache.update(acc=car.carbody_acceleration_map(), acc_of=car)
        return self._cache["acc"]

    # -- FMI callbacks (none of them raises) ------------------------------------------------------
    def exit_initialization_mode(self):
        self._initialized = True
        errors = self._problems()
        if errors:
            self._fail_all(errors)   # pythonfmu cannot return fmi2Error here: every doStep refuses
            return
        try:
            car, X0, V0 = self._initial_state()
            self._compute_outputs(car, X0, V0, self._t, check=True)
        except TTIError as e:
            self._fail(e)
            return
        self._car, self._X0, self._V0 = car, X0, V0

    def do_step(self, current_time, step_size):
        if self._failure is not None:
            self.log(f"refusing to step: {self._failure}", Fmi2Status.error)
            return False
        try:
            # one scalar test in the usual case (as the 2D facade); the search only when it
            # fails (a sum of huge finite values may overflow: then the search finds nothing)
            if not math.isfinite(sum(self._W.ravel().tolist())) and not np.isfinite(self._W).all():
                i, j = (int(k[0]) for k in np.nonzero(~np.isfinite(self._W)))
                q = next(q for q, jj, _, _ in WRENCH if jj == j)
                raise ParameterError(f"wheelset[{i + 1}].{q}", float(self._W[i, j]),
                                     f"wrench input must be finite (t = {current_time} s)")
            self._check_step(step_size)
            if self._integ is None:
                self._integ = ZhaiIntegrator(self._car, step_size, self.psi, self.phi, X0=self._X0,
                                             V0=self._V0, contact_stiffness=self._stiffnesses(self._car)[0])
            elif abs(step_size - self._integ.dt) > 1e-9 * self._integ.dt:   # as the 2D facade
                self._integ.set_dt(step_size)
        except TTIError as e:   # refused before anything changed: the master may retry
            self._log_error(e)
            return False
        t_next = current_time + step_size
        Q = self._cache.get("Q")
        if Q is None:
            Q = self._cache["Q"] = np.zeros(len(self._car.m))
        Q[15:] = self._W.reshape(-1)
        try:
            if self._integ.compiled:  # (C raises no numpy warnings)
                self._integ.step_generalised(Q)
            else:
                with np.errstate(over="ignore", invalid="ignore"):   # reported just below
                    self._integ.step_generalised(Q)
        except DivergenceError as e:
            self._fail(DivergenceError(f"{e} at t = {t_next:.9g} s (step from t = {current_time:.9g} s)"))
            return False
        self._t = t_next
        self._compute_outputs(self._car, self._integ.X, self._integ.V, t_next)
        return True

    def _check_step(self, dt: float) -> None:
        """The step against the exact limit with every declared contact stiffness (the
        integrator's own check knows the vertical one only)."""
        if self._cache.get("dt_ok") == dt:
            return
        if not (np.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "step size must be finite and > 0 [s]")
        dt_max = self._max_stable_step()
        if dt > dt_max:
            kv, kl, cc = self._stiffnesses(self._car)
            raise ParameterError(
                "dt", dt, f"exceeds the explicit stability limit of Zhai's method: the largest "
                f"stable step is {dt_max:.6g} s (zhai.max_stable_step; psi = {self.psi}, phi = "
                f"{self.phi}, contact stiffness {kv:.4g} N/m vertical and {kl:.4g} N/m lateral, "
                f"creep damping {cc:.4g} N.s/m, on every wheel)")
        self._cache["dt_ok"] = dt

    # -- FMU state: every internal array (VehicleFacade saves and restores these) ------------------
    _STATE = ("parameter_set", "_explicit", "speed", "x_start", "psi", "phi", "gravity",
              "contact_stiffness", "lateral_contact_stiffness", "creep_damping", "_W", "_z_init",
              "_v_init", "_t", "_initialized", "_car", "_X0", "_V0", "_integ", "_cache", "_out",
              "_failure", "_logged")
    # serialized as data: these model classes travel as their attributes, nothing else does
    _fmu_state_to_bytes, _fmu_state_from_bytes = tti_state.hooks(
        Vehicle3DParams, Vehicle3D, SuspensionElement, ZhaiIntegrator)
