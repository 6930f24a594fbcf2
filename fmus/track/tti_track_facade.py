"""FMI facade pieces that the track FMUs share: the one-rail `tti_track_fmu` and the two-rail
`tti_track3d_fmu` describe the track with the same parameters (a classic preset with flat names,
or the `layout` JSON) and report bad ones the same way.

Shipped inside both FMUs (a facade script cannot import another facade: the build leaves the
other FMU's script out). `TrackSettings` owns the parameters that define the track;
`report_build_error` logs why a model could not be assembled, one line per problem;
`DirectReals` is the fast path of fmi2GetReal/fmi2SetReal; `TrackFacade` the variables and the
FMI life cycle both facades have in common.
"""
from __future__ import annotations

from dataclasses import fields

from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

import tti_track as fe
from tti_errors import ParameterError, TTIError
import tti_state

# Real parameters with their unit and meaning: (FMI name, unit, description).
REAL_PARAMETERS = [
    ("length", "m", "modelled track length, rounded up to whole fastener bays"),
    ("rail.E", "Pa", "Young's modulus of the rail"),
    ("rail.I", "m4", "second moment of area of the rail"),
    ("rail.mass", "kg/m", "rail mass per length"),
    ("rail.shear", "N", "shear stiffness kappa*G*A of the rail; 0 = Euler-Bernoulli, > 0 = Timoshenko elements"),
    ("fastener.stiffness", "N/m", "fastener (rail pad) stiffness per rail seat"),
    ("fastener.damping", "N.s/m", "fastener damping per rail seat"),
    ("fastener.spacing", "m", "fastener spacing"),
    ("slab.E", "Pa", "Young's modulus of the track slab (preset slab)"),
    ("slab.I", "m4", "second moment of area of the slab, per rail (preset slab)"),
    ("slab.mass", "kg/m", "slab mass per length, per rail (preset slab)"),
    ("slab.length", "m", "slab pitch, a multiple of fastener.spacing (preset slab)"),
    ("slab.joint_shear", "N/m", "shear spring of the joint between slabs, per rail (preset slab)"),
    ("slab.joint_bending", "N.m", "bending spring of the joint between slabs (moment per radian), per rail (preset slab)"),
    ("slab.mortar_stiffness", "N/m2", "CA mortar stiffness per metre of track, per rail (preset slab)"),
    ("slab.mortar_damping", "N.s/m2", "CA mortar damping per metre of track, per rail (preset slab)"),
    ("slab.base_E", "Pa", "Young's modulus of the base layer (preset slab)"),
    ("slab.base_I", "m4", "second moment of area of the base layer, per rail (preset slab)"),
    ("slab.base_mass", "kg/m", "base layer mass per length, per rail (preset slab)"),
    ("slab.subgrade_stiffness", "N/m2", "subgrade stiffness per metre of track, per rail (preset slab)"),
    ("slab.subgrade_damping", "N.s/m2", "subgrade damping per metre of track, per rail (preset slab)"),
    ("ballast.sleeper_mass", "kg", "half-sleeper mass (preset ballast)"),
    ("ballast.ballast_stiffness", "N/m", "ballast stiffness per rail seat (preset ballast)"),
    ("ballast.ballast_damping", "N.s/m", "ballast damping per rail seat (preset ballast)"),
    ("ballast.ballast_mass", "kg", "vibrating ballast mass per rail seat (preset ballast)"),
    ("ballast.shear_stiffness", "N/m", "shear stiffness between neighbouring ballast masses (preset ballast)"),
    ("ballast.shear_damping", "N.s/m", "shear damping between neighbouring ballast masses (preset ballast)"),
    ("ballast.subgrade_stiffness", "N/m", "subgrade stiffness per rail seat (preset ballast)"),
    ("ballast.subgrade_damping", "N.s/m", "subgrade damping per rail seat (preset ballast)"),
    ("newmark.gamma", "1", "Newmark parameter gamma (1/2: average acceleration)"),
    ("newmark.beta", "1", "Newmark parameter beta (1/4: average acceleration)"),
]

# Monitor outputs of the vertical track: (suffix, unit, description).
MONITOR_OUTPUTS = [
    ("rail.z", "m", "rail displacement at the monitor point, downward positive"),
    ("rail.v", "m/s", "rail velocity at the monitor point, downward positive"),
    ("rail.a", "m/s2", "rail acceleration at the monitor point, downward positive"),
    ("slab.z", "m", "slab (ballast: nearest sleeper; rigid: 0) displacement, downward positive"),
    ("slab.a", "m/s2", "slab (ballast: nearest sleeper; rigid: 0) acceleration, downward positive"),
    ("fastener.F", "N", "force of the fastener nearest to the monitor point, compression positive"),
    ("stress.xx", "Pa", "continuum stress sigma_xx at the monitor point and depth, tension positive (0 outside a continuum)"),
    ("stress.zz", "Pa", "continuum stress sigma_zz (vertical) at the monitor point and depth, tension positive (0 outside a continuum)"),
    ("stress.xz", "Pa", "continuum shear stress sigma_xz at the monitor point and depth (0 outside a continuum)"),
    ("stress.mises", "Pa", "von Mises stress at the monitor point and depth, plane strain (0 outside a continuum)"),
    ("bridge.z", "m", "girder displacement at the monitor point, downward positive (0 off a bridge)"),
    ("bridge.a", "m/s2", "girder acceleration at the monitor point, downward positive (0 off a bridge)"),
    # the monitor layers (monitors = [{x, layer}], docs/structures.md): 0 where the kind has none
    ("rail.F", "N", "force of the fastener nearest to the monitor point (the springs below the rail), compression positive"),
    ("slab.v", "m/s", "slab (ballast: nearest sleeper; bridge: track bed; continuum: top surface) velocity, downward positive"),
    ("slab.F", "N/m", "force per metre of track in the springs below the slab (CA mortar; sleeper ballast springs over the sleeper spacing; bed/base or bed/girder interface; continuum: -sigma_zz x width on top of the layer below), compression positive"),
    ("base.z", "m", "base displacement (slab: base beam; ballast: ballast mass; double_block: supporting layer; continuum: top of the second layer), downward positive (0 where there is no base)"),
    ("base.v", "m/s", "base velocity, downward positive (0 where there is no base)"),
    ("base.a", "m/s2", "base acceleration, downward positive (0 where there is no base)"),
    ("base.F", "N/m", "force per metre of track in the springs below the base (the subgrade; continuum: -sigma_zz x width on top of the layer below), compression positive"),
    ("subgrade.z", "m", "displacement of the subgrade surface (Winkler kinds: the base on it; continuum: top of the surface layer), downward positive (0 where there is none)"),
    ("subgrade.v", "m/s", "velocity of the subgrade surface, downward positive (0 where there is none)"),
    ("subgrade.a", "m/s2", "acceleration of the subgrade surface, downward positive (0 where there is none)"),
    ("subgrade.F", "N/m", "force per metre of track on the subgrade surface (its springs; continuum: -sigma_zz x width on top of it), compression positive"),
    ("girder.z", "m", "girder displacement at the monitor point, downward positive (0 off a bridge)"),
    ("girder.v", "m/s", "girder velocity at the monitor point, downward positive (0 off a bridge)"),
    ("girder.a", "m/s2", "girder acceleration at the monitor point, downward positive (0 off a bridge)"),
    ("girder.F", "N", "force of the bearing nearest to the monitor point (per bearing, per rail), compression positive (0 off a bridge)"),
]
assert [key for key, _, _ in MONITOR_OUTPUTS] == list(fe.MONITOR_QUANTITIES)

# Parameters that describe a classic preset track; with a layout the sections say it instead.
PRESET_ONLY = ("length", "elements_per_bay", "fastener.", "slab.", "ballast.")


def preset_values(name: str) -> dict:
    """The FMI parameter values (flat names) of preset `name` (rail.shear None -> 0)."""
    p = fe.preset(name)
    values = {"length": p.length, "elements_per_bay": p.elements_per_bay,
              "newmark.gamma": p.gamma, "newmark.beta": p.beta}
    for group in ("rail", "fastener", "slab", "ballast"):
        obj = getattr(p, group)
        for f in fields(obj):
            values[f"{group}.{f.name}"] = getattr(obj, f.name)
    values["rail.shear"] = values["rail.shear"] or 0.0
    return values


class TrackSettings:
    """What defines the (vertical) track of a facade: preset, layout text and the parameters the
    master set explicitly (they survive a change of preset)."""

    def __init__(self):
        self.preset_name = "slab"
        self.preset_explicit = False
        self.layout_text = ""
        self.explicit: dict = {}

    def register(self, fmu) -> None:
        """Register `preset`, `layout`, the REAL_PARAMETERS and `elements_per_bay` on `fmu`."""
        fmu.register_variable(String(
            "preset", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="layers below the fasteners: rigid | slab | ballast (ignored with a layout) [1]",
            getter=lambda: self.preset_name, setter=self._set_preset))
        fmu.register_variable(String(
            "layout", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="track sections along x as JSON text (kinds, ranges, parameters, gravity, "
                        "settlement; see README); empty = one preset over length [1]",
            getter=lambda: self.layout_text, setter=lambda v: setattr(self, "layout_text", str(v))))
        for name, unit, text in REAL_PARAMETERS:
            fmu.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=f"{text} [{unit}]",
                getter=lambda n=name: float(self.parameter(n)),
                setter=lambda v, n=name: self.explicit.__setitem__(n, v)))
        fmu.register_variable(Integer(
            "elements_per_bay", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
            description="rail beam elements between two fasteners [1]",
            getter=lambda: int(self.parameter("elements_per_bay")),
            setter=lambda v: self.explicit.__setitem__("elements_per_bay", v)))

    def _set_preset(self, value):
        self.preset_name = str(value)
        self.preset_explicit = True

    def parameter(self, name):
        """Value set by the master, else the current preset's default (an unknown preset name is
        reported when the model is built; a getter must not raise)."""
        if name in self.explicit:
            return self.explicit[name]
        return preset_values(self.preset_name if self.preset_name in fe.PRESETS else "slab")[name]

    def spec(self):
        """What the model is built from: TrackParams of the preset and the explicitly set
        parameters, or (with `layout`) the layout with the rail and Newmark parameters."""
        overrides = dict(self.explicit)
        if "elements_per_bay" in overrides:
            overrides["elements_per_bay"] = int(overrides["elements_per_bay"])
        if not self.layout_text:
            return fe.preset(self.preset_name, **overrides)
        clash = sorted(k for k in overrides if k.startswith(PRESET_ONLY))
        if self.preset_explicit:
            clash.insert(0, "preset")
        if clash:
            raise ParameterError(clash[0], overrides.get(clash[0], self.preset_name),
                                 "belongs to a single-preset track; with a layout give it in the "
                                 f"sections (also set: {', '.join(clash[1:]) or 'nothing else'})")
        p = fe.preset("slab", **overrides)  # the rail and Newmark values, checked like a preset's
        return fe.parse_layout(self.layout_text, p.rail, fe.NewmarkParams(p.gamma, p.beta))

    def state(self) -> dict:
        return {"preset": self.preset_name, "preset_explicit": self.preset_explicit,
                "layout": self.layout_text, "explicit": dict(self.explicit)}

    def restore(self, state: dict) -> bool:
        """Take the settings of `state`; True when they differ from the current ones."""
        changed = state != self.state()
        self.preset_name, self.layout_text = state["preset"], state["layout"]
        self.preset_explicit = state["preset_explicit"]
        self.explicit = dict(state["explicit"])
        return changed


class DirectReals:
    """fmi2GetReal / fmi2SetReal that call the Real variables' getters and setters directly
    (pythonfmu's generic loop costs ~0.5 us a variable). Mix in before Fmi2Slave and call
    `_index_reals()` once every variable is registered."""

    def _index_reals(self) -> None:
        self._real_get = {vr: v.getter for vr, v in self.vars.items() if isinstance(v, Real)}
        self._real_set = {vr: v.setter for vr, v in self.vars.items()
                          if isinstance(v, Real) and v.setter is not None}

    def get_real(self, vrs):
        try:
            return [self._real_get[vr]() for vr in vrs]
        except KeyError:  # not a Real: let pythonfmu report it
            return super().get_real(vrs)

    def set_real(self, vrs, values):
        try:
            for vr, value in zip(vrs, values):
                self._real_set[vr](value)
        except KeyError:
            super().set_real(vrs, values)


class TrackFacade(DirectReals):
    """What both track facades share (mix in before Fmi2Slave): the start speed, step size and
    monitor point parameters, batched fmi2GetReal/SetReal (`self._batched`, tti_track_io), the
    life cycle (assemble in exit_initialization_mode, one step in do_step; failures logged, never
    raised) and the state's bytes. The facade gives `settings`, `model`, `error`,
    `_initialize(spec)` (assemble and solve the static start), `_advance(dt)` (one step with the
    held inputs), `_update_outputs()` and `_restore(state)`."""

    def _register_start_speed(self) -> None:
        self.register_variable(Real(
            "static_start.speed", causality=Fmi2Causality.parameter,
            variability=Fmi2Variability.fixed, start=0.0,
            description="speed of the loads at the static start: the initial rail velocity is the "
                        "static field moving with them (0 = loads at rest) [m/s]",
            getter=lambda: float(self.start_speed),
            setter=lambda v: setattr(self, "start_speed", float(v))))

    def _register_step_size(self, outputs: str) -> None:
        """coupling.step_size; `outputs` names the prediction outputs it is for."""
        self.register_variable(Real(
            "coupling.step_size", causality=Fmi2Causality.parameter,
            variability=Fmi2Variability.fixed, start=1e-4,
            description="the communication step size the master will use, for the prediction "
                        f"outputs ({outputs}) [s]",
            getter=lambda: float(self.step_size),
            setter=lambda v: setattr(self, "step_size", float(v))))

    def _register_monitor_point(self, m: int, where: str = "") -> None:
        """monitor[m+1].x and .depth (`where`: what the point is on, for the description)."""
        self.register_variable(Real(
            f"monitor[{m + 1}].x", causality=Fmi2Causality.parameter,
            variability=Fmi2Variability.fixed, start=0.0,
            description=f"position of the monitor point along the track{where} [m]",
            getter=lambda m=m: float(self.monitor_x[m]),
            setter=lambda v, m=m: self.monitor_x.__setitem__(m, v)))
        self.register_variable(Real(
            f"monitor[{m + 1}].depth", causality=Fmi2Causality.parameter,
            variability=Fmi2Variability.fixed, start=0.0,
            description="depth of the monitor point below the top of a continuum section "
                        "(for the stress outputs) [m]",
            getter=lambda m=m: float(self.monitor_depth[m]),
            setter=lambda v, m=m: self.monitor_depth.__setitem__(m, v)))

    def get_real(self, vrs):
        values = self._batched.get(vrs)
        return super().get_real(vrs) if values is None else values

    def set_real(self, vrs, values):
        if not self._batched.set(vrs, values):
            super().set_real(vrs, values)

    # No exception may leave a pythonfmu callback: pythonfmu 0.7 answers it with fmi2Fatal and
    # releases the Python instance, and fmi2FreeInstance releases it a second time, which corrupts
    # the interpreter (segfault at a later garbage collection). Failures are therefore logged with
    # status error and reported by do_step returning False (fmi2Discard), the only non-fatal
    # failure status pythonfmu can return.
    def exit_initialization_mode(self):
        self.error = None
        try:
            spec = self.settings.spec()
            report_layout_warnings(self, spec)
            self._initialize(spec)
            self._update_outputs()
        except (TTIError, ValueError) as err:
            self.model = None
            self.error = report_build_error(self, err, bool(self.settings.layout_text))

    def do_step(self, current_time, step_size):
        if self.model is None:
            self.log(f"do_step at t = {current_time:g} s: no track model "
                     f"({self.error or 'exit_initialization_mode was not called'})", Fmi2Status.error)
            return False
        try:
            self._advance(float(step_size))
        except (TTIError, ValueError, ArithmeticError) as err:  # the state is untouched: the master may retry
            self.log(f"do_step at t = {current_time:g} s: {err}", Fmi2Status.error)
            return False
        self._update_outputs()
        return True

    def _set_fmu_state(self, state):
        try:  # a deserialized state is checked before it is used (the model checks its shapes);
            # not against _get_fmu_state(): that evaluates the lazy outputs, changing the next step
            tti_state.check_keys(state, self._STATE_KEYS)
            tti_state.check_arrays(state, {k: getattr(self, a)
                                           for k, a in self._STATE_ARRAYS.items()})
            self._restore(state)
        except (TTIError, ValueError, KeyError, TypeError, AttributeError) as err:  # never raise
            # pythonfmu returns fmi2OK whatever happens: without a model every doStep refuses
            # (with this reason) until a valid state is set, which builds the model again
            self.error = f"fmi2SetFMUstate: the state was refused: {err}"
            self.log(self.error, Fmi2Status.error)
            self.model = None

    _fmu_state_to_bytes, _fmu_state_from_bytes = tti_state.hooks()  # data only, no classes


def report_layout_warnings(fmu, spec) -> None:
    """Log the layout's warnings (the master reads these lines, cosim.master)."""
    for w in getattr(spec, "warnings", []):
        fmu.log(f"track layout warning: {str(w).removeprefix('(warning) ')}", Fmi2Status.warning)


def report_build_error(fmu, err: Exception, with_layout: bool) -> str:
    """Log why the model could not be assembled (a layout's problems one line each, named by
    key, as the master reads them) and return the message for later refusals."""
    message = f"exit_initialization_mode: {err}"
    if with_layout and getattr(err, "problems", None):
        for p in err.problems:
            fmu.log(f"track layout problem: {p}", Fmi2Status.error)
    elif with_layout and isinstance(err, TTIError):
        fmu.log(f"track layout problem: {err}", Fmi2Status.error)
    else:
        fmu.log(message, Fmi2Status.error)
    return message
