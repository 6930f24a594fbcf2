"""FMI 2.0 co-simulation facade of the 10-DOF car (physics in tti_vehicle_zhai.py).

One instance is one car; a train is several instances. Timing conventions:
- Outputs are computed at the end of initialization (t = start time) and at the end of every
  do_step (t = t_{n+1}) and cached; getters return the cache. No output depends on the
  current wheel[i].F (no direct feedthrough).
- During do_step(t_n, dt) the contact forces wheel[i].F are those at t_n, held.
- Body accelerations reported at t_{n+1} are exact from X_{n+1}, V_{n+1}: the carbody and
  bogie rows contain no contact force.
- Before exitInitializationMode the outputs follow the parameters and wheel[i].z_init live
  (the master reads wheel[i].x and wheel[i].F_static there for the static start).

Errors (bad parameters, unstable step, non-finite state) are logged with Fmi2Status.error
and a message naming the variable, its value and the rule; callbacks never raise. pythonfmu
0.7 turns an exception in a callback into fmi2Fatal AND releases its references to the Python
slave (PySlaveInstance::handle_py_exception -> cleanPyObject), so a later fmi2FreeInstance
double-frees them and the interpreter crashes at the next garbage collection. Therefore:
- do_step logs and returns False (pythonfmu reports fmi2Discard). A refused step (unstable dt,
  non-finite input) leaves the state untouched; a diverged state makes the instance unusable.
- a bad parameter found at exitInitializationMode, an unknown parameter_set or a fixed
  parameter set after initialization is logged (pythonfmu cannot return fmi2Error there) and
  makes every later doStep refuse with the same message;
- getters of parameter-dependent values (wheel[i].F_static, zhai.max_stable_step, outputs in
  initialization mode) return NaN and log the error.
The log only reaches the master if it instantiates with loggingOn=True.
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
from tti_vehicle_facade import VehicleFacade
from tti_vehicle_params import (CAR_PARAMETERS, DEFAULT_SET, FIELD_NAMES, PARAMETER_SETS,
                                VehicleParams)
from tti_vehicle_zhai import (CarModel, ZhaiIntegrator, conservative_contact_stiffness,
                              wheel_positions)

N_WHEELS, N_BOGIES = 4, 2

# Output names in the order _compute_outputs fills them; front/rear carbody points at -/+ l_c theta.
_OUTPUT_KEYS = ([f"wheel[{i}].x" for i in range(1, N_WHEELS + 1)]
                + [f"wheel[{i}].z" for i in range(1, N_WHEELS + 1)]
                + [f"wheel[{i}].v" for i in range(1, N_WHEELS + 1)]
                + ["carbody.z", "carbody.theta", "carbody.a", "carbody.a_front", "carbody.a_rear"]
                + [f"bogie[{j}].{q}" for j in range(1, N_BOGIES + 1) for q in ("z", "theta")])
_OUTPUT_INDEX = {name: i for i, name in enumerate(_OUTPUT_KEYS)}
FIELD_TO_FMI = {field: name for name, field, _, _ in CAR_PARAMETERS}
FIELD_TO_FMI.update({"psi": "zhai.psi", "phi": "zhai.phi", "dt": "step size dt"})


class TtiVehicle(VehicleFacade, Fmi2Slave):
    """One car: carbody, two bogies, four wheelsets; vertical, one-rail half model."""

    author = "tti-cosim"
    description = ("10-DOF vertical car (one-rail half model) integrated with Zhai's explicit "
                   "method; contact forces per wheel in, wheel positions and motions out")
    version = "0.1.0"
    FIELD_TO_FMI = FIELD_TO_FMI
    PARAMETER_SETS, PARAMS, PARAM_FIELDS = PARAMETER_SETS, VehicleParams, FIELD_NAMES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter_set = DEFAULT_SET
        self._explicit: dict[str, float] = {}   # VehicleParams fields the master set
        self.speed, self.x_start = 0.0, 0.0
        self.psi, self.phi, self.gravity = 0.5, 0.5, 9.81
        self.contact_stiffness = 0.0
        self._F = np.zeros(N_WHEELS)
        self._z_init = np.zeros(N_WHEELS)
        self._v_init = np.zeros(N_WHEELS)
        self._V0 = None
        self._t = 0.0
        self._initialized = False
        self._model: CarModel | None = None
        self._X0 = None
        self._integ: ZhaiIntegrator | None = None
        self._cache: dict = {}                  # derived values keyed by their inputs
        self._out: list[float] = []             # outputs in _OUTPUT_KEYS order (after a compute)
        self._failure: str | None = None       # first sticky error; doStep then refuses
        self._logged: set[str] = set()         # messages already logged (getters log once)
        self._register()
        self._index_io(_OUTPUT_INDEX, {f"wheel[{i + 1}].F": i for i in range(N_WHEELS)})

    # -- variables ---------------------------------------------------------------------------
    def _register(self):
        fixed = Fmi2Variability.fixed
        self._register_parameters("parameter set", CAR_PARAMETERS, "", (
                ("speed", "speed", "m/s", "running speed, >= 0"),
                ("x_start", "x_start", "m", "position of wheel 1 along the track at t = 0"),
                ("zhai.psi", "psi", "1", "Zhai's parameter psi, in (0, 1]"),
                ("zhai.phi", "phi", "1", "Zhai's parameter phi, in (0, 1]"),
                ("gravity", "gravity", "m/s2", "gravitational acceleration"),
                ("contact_stiffness", "contact_stiffness", "N/m",
                 "linearised contact stiffness per wheel for the step-size stability check; "
                 "0 = linearised Hertz (conical-tread G) at 3x the static wheel load")))
        self.register_variable(Real(
            "zhai.max_stable_step", causality=Fmi2Causality.calculatedParameter, variability=fixed,
            description="largest stable communication step with the declared contact stiffness [s]",
            getter=lambda: self._live(self._max_stable_step)))
        for i in range(N_WHEELS):
            w = f"wheel[{i + 1}]"
            self.register_variable(Real(
                f"{w}.F", causality=Fmi2Causality.input,
                description=f"contact force on wheel {i + 1}, compression positive [N]",
                getter=lambda i=i: float(self._F[i]), setter=lambda v, i=i: self._F.__setitem__(i, v)))
            self.register_variable(Real(
                f"{w}.z_init", causality=Fmi2Causality.input,
                description=f"support height of wheel {i + 1} for the static start, read at "
                            "exitInitializationMode, downward positive [m]",
                getter=lambda i=i: float(self._z_init[i]), setter=lambda v, i=i: self._set_z_init(i, v)))
            self.register_variable(Real(
                f"{w}.v_init", causality=Fmi2Causality.input,
                description=f"vertical velocity of wheel {i + 1} at t = 0 (the moving support's "
                            "velocity on a rough track), read at exitInitializationMode; the "
                            "bodies start moving with the wheels, downward positive [m/s]",
                getter=lambda i=i: float(self._v_init[i]), setter=lambda v, i=i: self._set_v_init(i, v)))
            self.register_variable(Real(
                f"{w}.F_static", causality=Fmi2Causality.calculatedParameter, variability=fixed,
                description=f"static load of wheel {i + 1} [N]",
                getter=lambda i=i: self._static_load(i)))
        outputs = [(f"wheel[{i + 1}].x", "m", f"position of wheel {i + 1} along the track") for i in range(N_WHEELS)]
        outputs += [(f"wheel[{i + 1}].z", "m", f"vertical displacement of wheel {i + 1}, downward positive") for i in range(N_WHEELS)]
        outputs += [(f"wheel[{i + 1}].v", "m/s", f"vertical velocity of wheel {i + 1}, downward positive") for i in range(N_WHEELS)]
        outputs += [("carbody.z", "m", "carbody vertical displacement at its centre, downward positive"),
                    ("carbody.theta", "rad", "carbody pitch, nose-up positive"),
                    ("carbody.a", "m/s2", "carbody vertical acceleration at its centre, downward positive"),
                    ("carbody.a_front", "m/s2", "carbody vertical acceleration above the front bogie pivot, downward positive"),
                    ("carbody.a_rear", "m/s2", "carbody vertical acceleration above the rear bogie pivot, downward positive")]
        for j in range(N_BOGIES):
            outputs += [(f"bogie[{j + 1}].z", "m", f"bogie {j + 1} vertical displacement, downward positive"),
                        (f"bogie[{j + 1}].theta", "rad", f"bogie {j + 1} pitch, nose-up positive")]
        for name, unit, meaning in outputs:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        description=f"{meaning} [{unit}]",
                                        getter=lambda n=name: self._output(n)))

    # -- parameters (VehicleFacade: _param, _params, the setters) -------------------------------
    def _set_z_init(self, i: int, value: float):
        self._z_init[i] = value   # read at exitInitializationMode only

    def _set_v_init(self, i: int, value: float):
        self._v_init[i] = value   # read at exitInitializationMode only

    # -- derived quantities (rebuilt when their inputs change; raise TTIError) -------------------
    def _car(self) -> CarModel:
        key = (self._params(), self.gravity)
        if self._cache.get("model_key") != key:
            self._cache["model"] = CarModel(*key)   # ParameterError for bad parameters
            self._cache["model_key"] = key
        return self._cache["model"]

    def _contact_stiffness_for(self, model: CarModel) -> float:
        if not (np.isfinite(self.contact_stiffness) and self.contact_stiffness >= 0):
            raise ParameterError("contact_stiffness", self.contact_stiffness,
                                 "must be >= 0 [N/m] (0 = conservative Hertz bound)")
        if self.contact_stiffness > 0:
            return self.contact_stiffness
        return conservative_contact_stiffness(model)

    def _max_stable_step(self) -> float:
        model = self._car()
        key = (self._cache["model_key"], self.contact_stiffness, self.psi, self.phi)
        if self._cache.get("dt_key") != key:
            dt_max = model.max_stable_dt(self._contact_stiffness_for(model), self.psi, self.phi)
            self._cache.update(dt_key=key, dt_max=dt_max)
        return self._cache["dt_max"]

    def _initial_state(self):
        """Model, static state and initial velocities for the current parameters, z_init and
        v_init (validates all)."""
        model = self._car()
        try:
            X0 = model.static_state(self._z_init)
        except ParameterError as e:
            raise ParameterError("wheel[i].z_init", list(self._z_init), e.rule) from e
        try:  # the bodies follow the wheels quasi-statically (no suspension force)
            V0 = model.quasi_static_velocity(self._v_init)
        except ParameterError as e:
            raise ParameterError("wheel[i].v_init", list(self._v_init), e.rule) from e
        self._max_stable_step()   # validates psi, phi and contact_stiffness
        wheel_positions(self.x_start, self.speed, self._t, model.wheel_offsets)  # validates speed
        return model, X0, V0

    # -- getters (parameter-dependent ones through VehicleFacade._live: NaN, never raise) ----------
    def _static_load(self, i: int) -> float:
        return self._live(lambda: float(self._car().static_wheel_loads()[i]))

    def _output(self, name: str) -> float:
        if not self._initialized:   # initialization mode: follow parameters and z_init live
            try:
                model, X0, V0 = self._initial_state()
                self._compute_outputs(model, X0, V0, None, self._t)
            except TTIError as e:
                self._log_error(e, once=True)
                return float("nan")
        return self._out[_OUTPUT_INDEX[name]] if self._out else float("nan")

    def _compute_outputs(self, model: CarModel, X, V, integ, t: float):
        if integ is None:  # speed and x_start are checked here (afterwards: see _initial_state)
            x = wheel_positions(self.x_start, self.speed, t, model.wheel_offsets)
        else:  # the same arithmetic, without the checks in every step
            x = self.x_start + self.speed * t + model.wheel_offsets
        if integ is None:   # body accelerations from the state; contact forces do not enter
            A = (model.gravity_load() - model.K @ X - model.C @ V)[:6] / model.m[:6]
        else:
            A = integ.body_accelerations()
        lc = model.params.bogie_half_spacing
        # the list in the order of _OUTPUT_KEYS from Python floats (this runs every step: a
        # numpy build of 21 values costs 3x more; the same doubles, the same arithmetic)
        Xl, Vl = X.tolist(), V.tolist()
        a0, a1 = float(A[0]), float(A[1])
        w = 6 + N_WHEELS
        self._out = (x.tolist() + Xl[6:w] + Vl[6:w]
                     + [Xl[0], Xl[1], a0, a0 - lc * a1, a0 + lc * a1] + Xl[2:6])

    def _inputs(self) -> np.ndarray:
        """The per-step inputs (VehicleFacade.set_real writes them): the contact forces."""
        return self._F

    # -- FMI callbacks (none of them raises) ------------------------------------------------------
    def exit_initialization_mode(self):
        self._initialized = True
        try:
            model, X0, V0 = self._initial_state()
        except TTIError as e:
            self._fail(e)   # pythonfmu cannot return fmi2Error here: every doStep refuses
            return
        self._model, self._X0, self._V0 = model, X0, V0
        self._compute_outputs(model, X0, V0, None, self._t)

    def do_step(self, current_time, step_size):
        if self._failure is not None:
            self.log(f"refusing to step: {self._failure}", Fmi2Status.error)
            return False
        try:
            # one scalar test in the usual case (a sum of finite forces is finite); the search
            # only when it fails
            bad = () if math.isfinite(sum(self._F.tolist())) else np.flatnonzero(~np.isfinite(self._F))
            if len(bad):
                i = int(bad[0])
                raise ParameterError(f"wheel[{i + 1}].F", float(self._F[i]),
                                     f"contact force input must be finite [N] (t = {current_time} s)")
            if self._integ is None:   # first step: dt is known now, check stability
                self._integ = ZhaiIntegrator(
                    self._model, step_size, self.psi, self.phi, X0=self._X0, V0=self._V0,
                    contact_stiffness=self._contact_stiffness_for(self._model))
            elif abs(step_size - self._integ.dt) > 1e-9 * self._integ.dt:
                self._integ.set_dt(step_size)
        except TTIError as e:   # refused before anything changed: the master may retry
            self._log_error(e)
            return False
        t_next = current_time + step_size
        try:
            if self._integ.compiled:  # (C raises no numpy warnings)
                self._integ.step(self._F)
            else:
                with np.errstate(over="ignore", invalid="ignore"):   # reported just below
                    self._integ.step(self._F)
        except DivergenceError as e:
            self._fail(DivergenceError(f"{e} at t = {t_next:.9g} s (step from t = {current_time:.9g} s)"))
            return False
        self._t = t_next
        self._compute_outputs(self._model, self._integ.X, self._integ.V, self._integ, t_next)
        return True

    # -- FMU state: every internal array (VehicleFacade saves and restores these bit-exactly) ------
    _STATE = ("parameter_set", "_explicit", "speed", "x_start", "psi", "phi", "gravity",
              "contact_stiffness", "_F", "_z_init", "_v_init", "_t", "_initialized", "_model",
              "_X0", "_V0", "_integ", "_cache", "_out", "_failure", "_logged")
    # serialized as data: these model classes travel as their attributes, nothing else does
    _fmu_state_to_bytes, _fmu_state_from_bytes = tti_state.hooks(VehicleParams, CarModel, ZhaiIntegrator)
