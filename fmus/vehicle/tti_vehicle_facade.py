"""What the 2D and 3D vehicle facades share: error reporting that never raises, fixed
parameters and their registration, batched reads and writes, and the complete FMU state.

A mixin for an Fmi2Slave subclass (put it first in the bases so that its state methods
replace pythonfmu's, which save the registered variables only and miss internal arrays).
The facade provides:
- FIELD_TO_FMI: physics field name -> FMI variable name (for messages);
- PARAMETER_SETS, PARAMS, PARAM_FIELDS: its published sets, parameter dataclass and fields
  (for `_param`/`_params`; `parameter_set` and `_explicit` hold the choice);
- _STATE: the attribute names that make up its whole state;
- _out (list of output values in one order; `_index_io` maps the output and input variables
  into it and into `_inputs()`), `_inputs()` (the flat array of the per-step inputs: the
  forces), `_initialized`, `_failure`, `_logged`, `_t`.

Why no callback may raise: pythonfmu 0.7 turns an exception into fmi2Fatal AND releases its
references to the Python slave, so the later fmi2FreeInstance double-frees them (see the 2D
facade's docstring). Errors are logged with Fmi2Status.error and named: "name = value: rule".
"""
from __future__ import annotations

import copy

import numpy as np

from pythonfmu.fmi2slave import Fmi2Causality, Fmi2Status, Fmi2Variability, Real, String

import tti_state
from tti_errors import ParameterError, TTIError


class VehicleFacade:
    """Error reporting, fixed parameters, batched I/O and state of a vehicle facade."""

    FIELD_TO_FMI: dict[str, str] = {}
    _STATE: tuple[str, ...] = ()
    PARAMETER_SETS: dict = {}     # name -> parameter dataclass instance (the published sets)
    PARAMS: type = None           # the parameter dataclass
    PARAM_FIELDS: tuple = ()      # its field names

    # -- parameters: a named set, overridden field by field ----------------------------------
    def _register_parameters(self, set_doc: str, car_parameters, car_note: str, scalars) -> None:
        """Register `parameter_set` (`set_doc`: what a set is), the car parameters (FMI name,
        field, unit, meaning; `car_note` follows the meaning) and the facade's own scalars (FMI
        name, attribute, unit, meaning), all fixed."""
        par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
        self.register_variable(String(
            "parameter_set", causality=par, variability=fixed,
            description=f"named published {set_doc} the unset car parameters take: "
                        + ", ".join(self.PARAMETER_SETS) + " [1]",
            getter=lambda: self.parameter_set, setter=self._set_parameter_set))
        for name, field, unit, meaning in car_parameters:
            self.register_variable(Real(
                name, causality=par, variability=fixed, description=f"{meaning}{car_note} [{unit}]",
                getter=lambda f=field: self._param(f),
                setter=lambda v, f=field, n=name: self._set_car_param(f, n, v)))
        for name, attr, unit, meaning in scalars:
            self.register_variable(Real(
                name, causality=par, variability=fixed, description=f"{meaning} [{unit}]",
                getter=lambda a=attr: getattr(self, a),
                setter=lambda v, a=attr, n=name: self._set_scalar(a, n, v)))

    def _param(self, field: str) -> float:
        if field in self._explicit:
            return self._explicit[field]
        return getattr(self.PARAMETER_SETS[self.parameter_set], field)

    def _params(self):
        return self.PARAMS(**{f: self._param(f) for f in self.PARAM_FIELDS})

    def _set_parameter_set(self, value: str):
        if not self._setting_allowed("parameter_set"):
            return
        if value not in self.PARAMETER_SETS:
            self._fail(ParameterError("parameter_set", value, "unknown parameter set; known: "
                                      f"{', '.join(self.PARAMETER_SETS)}"))
            return
        self.parameter_set = value

    def _set_car_param(self, field: str, name: str, value: float):
        if self._setting_allowed(name):
            self._explicit[field] = float(value)

    def _set_scalar(self, attr: str, name: str, value: float):
        if self._setting_allowed(name):
            setattr(self, attr, float(value))

    # -- errors ---------------------------------------------------------------------------
    def _message(self, err: Exception) -> str:
        if isinstance(err, ParameterError):
            return f"{self.FIELD_TO_FMI.get(err.name, err.name)} = {err.value!r}: {err.rule}"
        return str(err)

    def _log_error(self, err: Exception, once: bool = False) -> str:
        msg = self._message(err)
        if not (once and msg in self._logged):
            self.log(msg, Fmi2Status.error)
            self._logged.add(msg)
        return msg

    def _fail(self, err: Exception) -> None:
        """Log err and make the instance unusable: every later doStep refuses with it."""
        msg = self._log_error(err)
        if self._failure is None:
            self._failure = msg

    def _fail_all(self, errors: list[ParameterError]) -> None:
        """Log every problem on its own line; later doSteps refuse naming all of them."""
        msgs = [self._log_error(e) for e in errors]
        if self._failure is None:
            self._failure = msgs[0] if len(msgs) == 1 else (
                f"{len(msgs)} problems: " + "; ".join(msgs))

    def _live(self, compute):
        """Value of a parameter-dependent quantity; NaN (and an error in the log, once) if the
        parameters break a rule."""
        try:
            return compute()
        except TTIError as e:
            self._log_error(e, once=True)
            return float("nan")

    def _setting_allowed(self, name: str) -> bool:
        if self._initialized:
            self._fail(ParameterError(name, "(set after initialization)",
                                      "fixed parameter: set it before exitInitializationMode"))
            return False
        return True

    # -- batched reads and writes (pythonfmu calls a getter per variable, ~0.5 us each) -------
    def _index_io(self, output_index: dict, input_index: dict) -> None:
        """The batched plans' tables, once every variable is registered: output variable name ->
        index into _out, input variable name -> flat index into `_inputs()`."""
        names = {v.name: vr for vr, v in self.vars.items()}
        self._output_of_vr = {names[n]: i for n, i in output_index.items()}
        self._input_of_vr = {names[n]: i for n, i in input_index.items()}
        self._reads: dict[tuple, list] = {}
        self._writes: dict[tuple, list] = {}

    def get_real(self, vrs):
        if self._initialized and self._out:  # outputs only: indices into the cached list
            plan = self._reads.get(key := tuple(vrs))
            if plan is None:
                plan = self._reads[key] = [self._output_of_vr.get(vr) for vr in key]
            if None not in plan:
                out = self._out
                return [out[i] for i in plan]
        return super().get_real(vrs)

    def set_real(self, vrs, values):
        plan = self._writes.get(key := tuple(vrs))
        if plan is None:
            plan = self._writes[key] = [self._input_of_vr.get(vr) for vr in key]
        if None not in plan:  # the per-step inputs only
            flat = self._inputs()
            for i, v in zip(plan, values):
                flat[i] = v
            return
        super().set_real(vrs, values)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    # -- FMU state: every internal array, restored bit-exactly ------------------------------
    # (each FMU class sets _fmu_state_to_bytes/_from_bytes = tti_state.hooks(its model classes))
    def _get_fmu_state(self):
        return copy.deepcopy({k: getattr(self, k) for k in self._STATE})

    def _set_fmu_state(self, state):
        if isinstance(state, dict) and not isinstance(state, tti_state.Deserialized):
            # this instance's own copy (fmi2GetFMUstate): trusted, as rolled back every step by
            # a host that iterates (the whole check costs ~10x a step)
            for k, v in copy.deepcopy(state).items():
                setattr(self, k, v)
            return
        try:  # a deserialized state is checked whole before any of it is used
            tti_state.check_keys(state, self._STATE)
            # the car's sizes are fixed by the FMU: shapes are compared too
            tti_state.check_like(state, {k: getattr(self, k) for k in self._STATE}, shapes=True,
                                 nullable=_NULLABLE)
            if state["_integ"] is not None:
                _check_integrator(state["_integ"])
        except (tti_state.StateError, TTIError, TypeError, AttributeError) as err:
            # pythonfmu returns fmi2OK here whatever happens: a host that reads statuses only
            # learns of the refusal at the next doStep, which refuses (until a valid state)
            msg = f"fmi2SetFMUstate: the state was refused: {err}"
            self.log(msg, Fmi2Status.error)
            self._failure = msg
            return
        for k, v in copy.deepcopy(state).items():
            setattr(self, k, v)


# fields that are None until initialization, the first step or a failure
_NULLABLE = ("_failure", "_integ", "_X0", "_V0", "_model", "_car")


def _check_integrator(integ) -> None:
    """The integrator of a restored state: its arrays fit one another (the compiled kernel
    reads them through raw pointers, so a state with mismatched sizes must never reach it)."""
    from tti_vehicle_zhai import ZhaiIntegrator

    if not isinstance(integ, ZhaiIntegrator):
        raise tti_state.StateError(f"state._integ: a {type(integ).__name__}, not a ZhaiIntegrator")
    n = np.size(getattr(integ, "X", None))
    shapes = {"X": (n,), "V": (n,), "A_prev": (n,), "_g": (n,), "_inv_m": (n,), "_ones": (n,),
              "_MinvK": (n, n), "_MinvC": (n, n)}
    for name, shape in shapes.items():
        a = getattr(integ, name, None)
        if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != shape:
            raise tti_state.StateError(f"state._integ.{name}: must be a float64 array of shape "
                                       f"{shape} (the integrator has {n} DOFs)")
    w = getattr(integ, "_wheel", None)
    if not isinstance(w, np.ndarray) or w.dtype.kind not in "iu" or w.ndim != 1 \
            or (w.size and not (0 <= w.min() and w.max() < n)):
        raise tti_state.StateError(f"state._integ._wheel: must be DOF indices in 0..{n - 1}")
    mw = getattr(integ, "_inv_mw", None)
    if not isinstance(mw, np.ndarray) or mw.dtype != np.float64 or mw.shape != w.shape:
        raise tti_state.StateError(f"state._integ._inv_mw: must be {w.size} float64 values")
    for name in ("dt", "psi", "phi", "contact_stiffness"):
        v = getattr(integ, name, None)
        if not isinstance(v, float) or not np.isfinite(v):
            raise tti_state.StateError(f"state._integ.{name} = {v!r}: must be a finite float")
