"""FMI 2.0 co-simulation facade of the wheel–rail contact (physics in tti_contact_hertz.py).

The project's own master computes the contact itself. This FMU exists for FMI hosts that can
only connect outputs to inputs one to one (e.g. OSP libcosim): it sits between vehicle and
track and turns their kinematics into the contact forces.

Timing — this FMU, unlike the vehicle and the track, has DIRECT FEEDTHROUGH:
- `wheel[i].F`, `wheel[i].delta` depend on `wheel[i].x`, `wheel[i].z`, `rail[i].z` of the same
  instant, `wheel[i].eta` on `wheel[i].x`; the model description declares these dependencies.
  Outputs follow the current inputs (evaluated on the first read after an input changed).
  do_step only checks the inputs: the contact has no state.
- Until the first do_step (initialization mode and the start point) the force outputs are
  `wheel[i].F_init` and `wheel[i].delta` the compression that carries it. This is the static
  start: the track's static solve, done at its exitInitializationMode, needs the static wheel
  loads before any rail displacement exists to compute a contact from.

Errors (bad G, unreadable or malformed irregularity table, a wheel outside the table,
non-finite inputs) are logged with Fmi2Status.error naming the variable, its value and the
rule; do_step then returns False (fmi2Discard). No callback raises: pythonfmu 0.7 turns an
exception into fmi2Fatal and double-frees the instance at fmi2FreeInstance.
"""
# no `from __future__` import: pythonfmu inserts code above it when build options are given
import sys
from pathlib import Path

import numpy as np
from pythonfmu.fmi2slave import Fmi2Causality, Fmi2Slave, Fmi2Status, Fmi2Variability, Real, String

try:
    import tti_errors  # noqa: F401  inside the FMU every module sits flat in resources/
except ImportError:  # pythonfmu's builder first imports this script from the source tree
    sys.path.append(str(Path(__file__).resolve().parents[1] / "common"))
from tti_contact_hertz import ContactModel, RailProfile, check_G, hertz_compression
from tti_errors import ParameterError, TTIError
import tti_state
from tti_build_options import build_options

# Zhai's conical-tread fit G = 4.57e-8 R^-0.149 [m/N^(2/3)] for the CRH3 wheel radius R = 0.46 m
DEFAULT_G = 4.57e-8 * 0.46**-0.149
_INPUTS = (("wheel[{i}].x", "m", "position of wheel {i} along the track"),
           ("wheel[{i}].z", "m", "vertical displacement of wheel {i}, downward positive"),
           ("rail[{i}].z", "m", "rail displacement under wheel {i}, downward positive"))
_OUTPUTS = (("wheel[{i}].F", "N", "contact force on wheel {i}, compression positive"),
            ("wheel[{i}].delta", "m", "contact compression of wheel {i}: wheel z - rail z - eta"),
            ("wheel[{i}].eta", "m", "rail irregularity at wheel {i}, positive = running surface lower"))
# which inputs each output depends on directly (declared in the model description)
_DEPENDS = {"F": ("wheel[{i}].x", "wheel[{i}].z", "rail[{i}].z"),
            "delta": ("wheel[{i}].x", "wheel[{i}].z", "rail[{i}].z"),
            "eta": ("wheel[{i}].x",)}


class TtiContact(Fmi2Slave):
    """Hertz contact of n wheels with a tabulated rail irregularity (no state)."""

    author = "tti-cosim"
    description = ("Wheel-rail Hertz contact of n wheels, F = (delta/G)^1.5, with a tabulated "
                   "rail irregularity; wheel and rail kinematics in, contact forces out")
    version = "0.1.0"

    def __init__(self, n_wheels=4, **kwargs):
        super().__init__(**kwargs)
        self.n_wheels = int(build_options(self.resources, {"n_wheels": n_wheels})["n_wheels"])
        n = self.n_wheels
        self.G = DEFAULT_G
        self.irregularity_file = ""
        self.F_init = np.zeros(n)
        self.inputs = {"wheel.x": np.zeros(n), "wheel.z": np.zeros(n), "rail.z": np.zeros(n)}
        self._stepped = False
        self._model: ContactModel | None = None
        self._model_key = None
        self._error: str | None = None          # sticky: set at exitInitializationMode
        self._out: dict | None = None           # cached outputs; None = inputs changed
        self._register()

    # -- variables ---------------------------------------------------------------------------
    def _register(self):
        par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
        self.register_variable(Real(
            "G", causality=par, variability=fixed,
            description="Hertz constant of delta = G F^(2/3), i.e. the compression under a load "
                        "of 1 N (Zhai's G in m/N^(2/3)) [m]",
            getter=lambda: self.G, setter=lambda v: setattr(self, "G", float(v))))
        self.register_variable(String(
            "irregularity_file", causality=par, variability=fixed,
            description="CSV table of the rail irregularity, rows 'x,eta' in metres, eta positive "
                        "= running surface lower, linear in between; empty = smooth rail [1]",
            getter=lambda: self.irregularity_file,
            setter=lambda v: setattr(self, "irregularity_file", str(v))))
        for i in range(self.n_wheels):
            self.register_variable(Real(
                f"wheel[{i + 1}].F_init", causality=par, variability=fixed,
                description=f"contact force of wheel {i + 1} reported until the first step (the "
                            "static wheel load for a static start, 0 = unloaded) [N]",
                getter=lambda i=i: float(self.F_init[i]),
                setter=lambda v, i=i: self.F_init.__setitem__(i, v)))
        for pattern, unit, text in _INPUTS:
            key = pattern.replace("[{i}]", "")
            for i in range(self.n_wheels):
                self.register_variable(Real(
                    pattern.format(i=i + 1), causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous, start=0.0,
                    description=f"{text.format(i=i + 1)} [{unit}]",
                    getter=lambda k=key, i=i: float(self.inputs[k][i]),
                    setter=lambda v, k=key, i=i: self._set_input(k, i, v)))
        for pattern, unit, text in _OUTPUTS:
            key = pattern.split(".")[-1]
            for i in range(self.n_wheels):
                self.register_variable(Real(
                    pattern.format(i=i + 1), causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    description=f"{text.format(i=i + 1)} [{unit}]",
                    getter=lambda k=key, i=i: self._outputs()[k][i]))

    def to_xml(self, model_options=None):
        """pythonfmu's model description plus the direct dependencies of every output
        (cosim.modeldescription keeps dependencies a facade declares)."""
        root = super().to_xml(model_options or {})
        index = {v.name: n for n, v in enumerate(self.vars.values(), start=1)}
        names = {n: name for name, n in index.items()}
        for unknown in root.iter("Unknown"):
            name = names[int(unknown.get("index"))]
            wheel, quantity = name.split(".")
            i = wheel[len("wheel["):-1]
            deps = [index[d.format(i=i)] for d in _DEPENDS[quantity]]
            unknown.set("dependencies", " ".join(str(d) for d in sorted(deps)))
        return root

    def _set_input(self, key: str, i: int, value: float):
        self.inputs[key][i] = value
        self._out = None

    # -- model and outputs (never raise: see the module docstring) -----------------------------
    def _contact_model(self) -> ContactModel:
        """The model for the current parameters (rebuilt when G or the file changes)."""
        key = (self.G, self.irregularity_file)
        if self._model_key != key:
            profile = RailProfile.from_csv(self.irregularity_file) if self.irregularity_file else None
            self._model = ContactModel(self.G, profile)
            self._model_key = key
        return self._model

    def _outputs(self) -> dict:
        if self._out is None:
            self._out = self._evaluate()
        return self._out

    def _evaluate(self) -> dict:
        n = self.n_wheels
        nan = [float("nan")] * n
        x, z_w, z_r = self.inputs["wheel.x"], self.inputs["wheel.z"], self.inputs["rail.z"]
        try:
            model = self._contact_model()
            if not self._stepped:  # start force (see the module docstring)
                eta = model.eta(x) if model.profile is None or self._inside(model, x) else np.full(n, np.nan)
                return {"F": self.F_init.tolist(), "eta": eta.tolist(),
                        "delta": hertz_compression(self.F_init, model.G).tolist()}
            F, delta, eta = model.evaluate(x, z_w, z_r)
            return {"F": F.tolist(), "delta": delta.tolist(), "eta": eta.tolist()}
        except TTIError:  # reported (and refused) by exitInitializationMode / doStep
            return {"F": nan, "delta": nan, "eta": nan}

    @staticmethod
    def _inside(model: ContactModel, x: np.ndarray) -> bool:
        return bool(np.all((x >= model.profile.x[0]) & (x <= model.profile.x[-1])))

    def _check_inputs(self, t: float) -> None:
        for key, values in self.inputs.items():
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                part, q = key.split(".")
                i = int(bad[0])
                raise ParameterError(f"{part}[{i + 1}].{q}", float(values[i]),
                                     f"input must be finite (t = {t:g} s)")
        self._contact_model().eta(self.inputs["wheel.x"])  # every wheel inside the table

    # -- FMI callbacks ----------------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._error = None
        try:
            check_G(self.G)
            bad = np.flatnonzero(~(np.isfinite(self.F_init) & (self.F_init >= 0)))
            if bad.size:
                i = int(bad[0])
                raise ParameterError(f"wheel[{i + 1}].F_init", float(self.F_init[i]),
                                     "must be a finite force >= 0 [N]")
            self._contact_model()
        except TTIError as err:
            self._error = f"exit_initialization_mode: {err}"
            self.log(self._error, Fmi2Status.error)
        self._out = None

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self.log(f"refusing to step: {self._error}", Fmi2Status.error)
            return False
        try:
            self._check_inputs(current_time)
        except TTIError as err:
            self.log(f"do_step at t = {current_time:g} s: {err}", Fmi2Status.error)
            return False
        self._stepped = True
        self._out = None
        return True

    # -- FMU state: parameters, inputs and the table, restored bit-exactly -----------------------
    def _get_fmu_state(self):
        profile = None if self._model is None or self._model.profile is None else \
            (self._model.profile.x.copy(), self._model.profile.eta.copy(), self._model.profile.source)
        return {"G": self.G, "irregularity_file": self.irregularity_file,
                "F_init": self.F_init.copy(), "inputs": {k: v.copy() for k, v in self.inputs.items()},
                "stepped": self._stepped, "error": self._error, "model_key": self._model_key,
                "profile": profile, "has_model": self._model is not None}

    def _set_fmu_state(self, state):
        try:  # a deserialized state is checked against this instance's own before it is used
            mine = self._get_fmu_state()
            tti_state.check_keys(state, mine)
            tti_state.check_like(state, mine, shapes=True, nullable=("error", "profile", "model_key"))  # sizes: the build's
            self.G, self.irregularity_file = state["G"], state["irregularity_file"]
            self.F_init = np.array(state["F_init"], copy=True)
            self.inputs = {k: np.array(v, copy=True) for k, v in state["inputs"].items()}
            self._stepped, self._error = state["stepped"], state["error"]
            self._model, self._model_key = None, None
            if state["has_model"]:
                p = state["profile"]
                profile = None if p is None else RailProfile(p[0].copy(), p[1].copy(), source=p[2])
                self._model, self._model_key = ContactModel(self.G, profile), state["model_key"]
            self._out = None
        except (TTIError, KeyError, TypeError, ValueError, AttributeError) as err:  # never raise
            # pythonfmu returns fmi2OK whatever happens: every doStep refuses until a valid state
            self._error = f"fmi2SetFMUstate: the state was refused: {err}"
            self.log(self._error, Fmi2Status.error)

    _fmu_state_to_bytes, _fmu_state_from_bytes = tti_state.hooks()  # data only, no classes
