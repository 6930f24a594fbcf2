"""FMI 2.0 co-simulation facade of the two-rail track (tti_track.model3d.TrackModel3D), pythonfmu.

Interface contract v2 (docs/interface.md, "Track 3D"): per rail `{s}` = left | right and contact
slot k the inputs contact[k].{s}.x, .e, .F, .Fy and the outputs .z, .v, .y, .vy, .roll, .vroll;
the exact-coupling prediction (z_free, y_free, v_free, vy_free, czz/czy/cyz/cyy[j]) with direct
feedthrough from .x and .e of the same rail only. The vertical track has every parameter of the
one-rail track FMU (same names, same meaning per rail; tti_track_facade.py), the lateral model
the `lateral.*` parameters (tti_track/lateral_params.py). Outputs are computed lazily from the
state and the load positions of the last step (no direct feedthrough). See README.md.
"""
import json
import sys
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

try:
    import tti_errors  # noqa: F401  (inside the FMU all project files sit beside this script)
except ImportError:  # pythonfmu imports this script from the source tree while building the FMU
    sys.path.append(str(Path(__file__).resolve().parent.parent / "common"))

from tti_build_options import build_options
from tti_errors import TTIError
from tti_track.lateral_params import LateralParams, lateral_from_flat
from tti_track.model3d import SIDES, TrackModel3D
from tti_track.schema import describe
from tti_track3d_io import BatchedIO3D
from tti_track_facade import MONITOR_OUTPUTS, TrackFacade, TrackSettings

_CONTACT_INPUTS = [
    ("x", "m", "load position along the track"),
    ("e", "m", "lateral position of the contact point on the rail head, from the head's centreline, +y (to the right)"),
    ("F", "N", "vertical force on the rail, downward positive (the wheel load); F = Fy = 0: slot unused"),
    ("Fy", "N", "lateral force on the rail at the running surface, +y (to the right)"),
]
_CONTACT_OUTPUTS = [
    ("z", "m", "vertical displacement of the running surface at (x, e), downward positive (includes roll * e)"),
    ("v", "m/s", "vertical velocity of the running surface at (x, e), downward positive"),
    ("y", "m", "lateral displacement of the running surface at x, +y"),
    ("vy", "m/s", "lateral velocity of the running surface at x, +y"),
    ("roll", "rad", "rail roll at x, right side down positive"),
    ("vroll", "rad/s", "rail roll rate at x"),
]
_FREE_OUTPUTS = [
    ("z_free", "m", "z at (contact.x, contact.e) after the next step of coupling.step_size with every force of this rail 0"),
    ("y_free", "m", "y at contact.x after the next step with every force 0"),
    ("v_free", "m/s", "v after the next step with every force 0"),
    ("vy_free", "m/s", "vy after the next step with every force 0"),
]
_FREE_NAMES = tuple(q for q, _, _ in _FREE_OUTPUTS)
_COMPLIANCES = [  # (name, output, input) of d output_k / d input_j on the same rail
    ("czz", "z", "F"), ("czy", "z", "Fy"), ("cyz", "y", "F"), ("cyy", "y", "Fy")]
_MONITOR_3D = MONITOR_OUTPUTS + [
    ("rail.y", "m", "lateral displacement of the running surface at the monitor point, +y"),
    ("rail.roll", "rad", "rail roll at the monitor point, right side down positive"),
]
_LATERAL = [(f"lateral.{name}", default, unit, doc)
            for name, default, unit, doc in describe(LateralParams)]


class TtiTrack3D(TrackFacade, Fmi2Slave):
    """Finite-element track of two rails: vertical (as the one-rail track), lateral bending and
    torsion on the fasteners' lateral and roll springs."""

    author = "tti-cosim"
    description = ("FE track of two rails (vertical, lateral, torsion) on discrete fasteners over "
                   "layered support, Newmark integration")

    def __init__(self, n_contacts=16, n_monitors=8, **kwargs):
        super().__init__(**kwargs)
        opts = build_options(self.resources, {"n_contacts": n_contacts, "n_monitors": n_monitors})
        self.n_contacts = n = int(opts["n_contacts"])
        self.n_monitors = int(opts["n_monitors"])
        self.settings = TrackSettings()
        self.lateral_explicit: dict = {}
        self.inputs = {q: np.zeros((2, n)) for q, _, _ in _CONTACT_INPUTS}
        self.monitor_x = np.zeros(self.n_monitors)
        self.monitor_depth = np.zeros(self.n_monitors)
        self.start_speed = 0.0
        self.step_size = 1e-4
        self.model: TrackModel3D | None = None
        self.error: str | None = None
        self._step_x = np.zeros((2, n))
        self._step_e = np.zeros((2, n))
        self._stale = self._mon_stale = True
        self._pred_key = self._lists_key = None
        self._pred_fresh = False

        self.settings.register(self)
        self._register_start_speed()
        for name, default, unit, doc in _LATERAL:
            self.register_variable(Real(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                start=float(default), description=f"{doc} [{unit}]",
                getter=lambda n=name, d=default: float(self.lateral_explicit.get(n, d)),
                setter=lambda v, n=name: self.lateral_explicit.__setitem__(n, float(v))))
        self._register_step_size("free response, compliances")
        self.register_variable(Real(
            "coupling.exact", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="1 when (z, y) = free + C (F, Fy) holds exactly (linear track, rails "
                        "independent), 0 with tensionless supports [1]",
            getter=lambda: 1.0 if self.model is not None and self.model.exact else 0.0))
        self.register_variable(Real(
            "coupling.velocity_factor", causality=Fmi2Causality.output,
            variability=Fmi2Variability.discrete,
            description="d v / d z over the next step (Newmark gamma/(beta dt)): velocities = "
                        "v_free + factor * C (F, Fy) [1/s]",
            getter=lambda: float(self.model.velocity_factor(self.step_size))
            if self.model is not None else 0.0))

        for s, side in enumerate(SIDES):
            for k in range(n):
                c = f"contact[{k + 1}].{side}"
                for q, unit, text in _CONTACT_INPUTS:
                    self.register_variable(Real(
                        f"{c}.{q}", causality=Fmi2Causality.input,
                        variability=Fmi2Variability.continuous, start=0.0,
                        description=f"{text} [{unit}]",
                        getter=lambda q=q, s=s, k=k: float(self.inputs[q][s, k]),
                        setter=lambda v, q=q, s=s, k=k: self.inputs[q].__setitem__((s, k), v)))
                for q, unit, text in _CONTACT_OUTPUTS:
                    self.register_variable(Real(
                        f"{c}.{q}", causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous, description=f"{text} [{unit}]",
                        getter=lambda q=q, s=s, k=k: self._outputs()[q][s][k]))
                for q, unit, text in _FREE_OUTPUTS:
                    self.register_variable(Real(
                        f"{c}.{q}", causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous, description=f"{text} [{unit}]",
                        getter=lambda q=q, s=s, k=k: self._prediction()[q][s][k]))
                for q, out, inp in _COMPLIANCES:
                    for j in range(n):
                        self.register_variable(Real(
                            f"{c}.{q}[{j + 1}]", causality=Fmi2Causality.output,
                            variability=Fmi2Variability.continuous,
                            description=f"d contact[k].{side}.{out} / d contact[j].{side}.{inp} "
                                        "over the next step (same rail) [m/N]",
                            getter=lambda q=q, s=s, k=k, j=j: self._prediction()[q][s][k][j]))
        for m in range(self.n_monitors):
            self._register_monitor_point(m, " (both rails)")
            for s, side in enumerate(SIDES):
                for key, unit, text in _MONITOR_3D:
                    self.register_variable(Real(
                        f"monitor[{m + 1}].{side}.{key}", causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous,
                        description=f"{text}, {side} rail [{unit}]",
                        getter=lambda m=m, s=s, key=key: self._monitors()[s][key][m]))
        self.register_variable(Real(
            "tensionless.open", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
            description="number of tensionless supports open (lifted off) after the step, both "
                        "rails [1]",
            getter=lambda: float(sum(r.vertical.open_supports.sum() for r in self.model.rails))
            if self.model is not None else 0.0))
        self.register_variable(String(
            "layout.resolved", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="the layout as used (per rail), every default filled in (JSON; empty "
                        "without a layout) [1]",
            getter=lambda: json.dumps(self.model.rails[0].vertical.resolved_layout())
            if self.model is not None and self.settings.layout_text else ""))
        self._index_reals()
        # fmi2GetReal/SetReal of contact and monitor variables in one pass over the slots read
        self._batched = BatchedIO3D(self, SIDES, [key for key, _, _ in _MONITOR_3D])

    def to_xml(self, model_options=None):
        """pythonfmu's model description plus the direct dependencies of the prediction outputs
        on contact[j].{s}.x and .e of their own rail (cosim.modeldescription keeps them)."""
        root = super().to_xml(model_options or {})
        index = {v.name: n for n, v in enumerate(self.vars.values(), start=1)}
        names = {n: name for name, n in index.items()}
        deps = {side: " ".join(str(index[f"contact[{j + 1}].{side}.{q}"])
                               for j in range(self.n_contacts) for q in ("x", "e"))
                for side in SIDES}
        free = tuple(f".{q}" for q in _FREE_NAMES)
        comp = tuple(f".{q}[" for q, _, _ in _COMPLIANCES)
        for unknown in root.iter("Unknown"):
            name = names[int(unknown.get("index"))]
            if name.startswith("contact[") and (name.endswith(free) or any(c in name for c in comp)):
                unknown.set("dependencies", deps[name.split(".")[1]])
        return root

    # ------------------------------------------------------------------ outputs (lazy)
    def _outputs(self) -> dict:
        if self._stale:
            if self.model is None:
                zeros = [[0.0] * self.n_contacts] * 2
                self._out = {q: zeros for q, _, _ in _CONTACT_OUTPUTS}
            else:
                r = self.model.response(self._step_x, self._step_e)
                self._out = {q: r[q].tolist() for q, _, _ in _CONTACT_OUTPUTS}
            self._stale = False
        return self._out

    def _monitors(self):
        if self._mon_stale:
            if self.model is None:
                zeros = [0.0] * self.n_monitors
                self._mon = [{key: zeros for key, _, _ in _MONITOR_3D}] * 2
            else:
                self._mon = [{k: v.tolist() for k, v in side.items()}
                             for side in self.model.monitor(self.monitor_x, self.monitor_depth)]
            self._mon_stale = False
        return self._mon

    def get_real(self, vrs):
        self._pred_fresh = False  # within one fmi2GetReal nothing changes: one key check
        return super().get_real(vrs)

    def predict_at(self, slots) -> dict:
        """The next step's free response (2, p) and compliances (2, p, p) at contact slots
        `slots` (indices, the same on both rails) at the current contact x, e (cached until the
        state, the positions or the step size change); NaN after a logged error."""
        x, e = self.inputs["x"][:, slots], self.inputs["e"][:, slots]
        key = (self.model.state_id, x.tobytes(), e.tobytes(), self.step_size,
               np.asarray(slots).tobytes())
        if self._pred_key != key:
            try:
                self._pred = self.model.predict(x, e, self.step_size)
            except (TTIError, ValueError) as err:  # never raise into pythonfmu (see below)
                self.log(f"prediction: {err}", Fmi2Status.error)
                p = len(slots)
                self._pred = {q: np.full((2, p) if q in _FREE_NAMES else (2, p, p), np.nan)
                              for q in _FREE_NAMES + tuple(q for q, _, _ in _COMPLIANCES)}
            self._pred_key = key
        return self._pred

    def _prediction(self) -> dict:
        """predict_at every slot, as lists (the per-variable getters)."""
        if self._pred_fresh:
            return self._pred_lists
        self._pred_fresh = True
        n = self.n_contacts
        names = list(_FREE_NAMES) + [q for q, _, _ in _COMPLIANCES]
        if self.model is None:
            self._lists_key = None
            self._pred_lists = {q: np.zeros((2, n) if q in _FREE_NAMES else (2, n, n)).tolist()
                                for q in names}
        else:
            p = self.predict_at(np.arange(n))
            if self._lists_key != self._pred_key:
                self._pred_lists = {q: p[q].tolist() for q in names}
                self._lists_key = self._pred_key
        return self._pred_lists

    # ------------------------------------------------------------------ FMI life cycle
    # (TrackFacade: exceptions are logged, never raised into pythonfmu)
    def _initialize(self, spec):
        self.model = TrackModel3D(spec, lateral_from_flat(self.lateral_explicit))
        self.model.monitor(self.monitor_x, self.monitor_depth)  # validates the monitor points
        i = self.inputs
        self.model.static_solve(i["x"], i["e"], i["F"], i["Fy"], self.start_speed)

    def _advance(self, dt):
        i = self.inputs
        self.model.step(i["x"], i["e"], i["F"], i["Fy"], dt)

    def _update_outputs(self):
        self._step_x = self.inputs["x"].copy()
        self._step_e = self.inputs["e"].copy()
        self._stale = self._mon_stale = True

    # ------------------------------------------------------------------ FMU state (every array)
    _STATE_KEYS = ("settings", "lateral", "inputs", "step_x", "step_e", "monitor_x",
                   "monitor_depth", "start_speed", "step_size", "model", "error")
    _STATE_ARRAYS = {"inputs": "inputs", "step_x": "_step_x", "step_e": "_step_e",
                     "monitor_x": "monitor_x", "monitor_depth": "monitor_depth"}  # -> attribute

    def _get_fmu_state(self):
        return {"settings": self.settings.state(), "lateral": dict(self.lateral_explicit),
                "inputs": {q: a.copy() for q, a in self.inputs.items()},
                "step_x": self._step_x.copy(), "step_e": self._step_e.copy(),
                "monitor_x": self.monitor_x.copy(), "monitor_depth": self.monitor_depth.copy(),
                "start_speed": self.start_speed, "step_size": self.step_size,
                "model": None if self.model is None else self.model.get_state(),
                "error": self.error}

    def _restore(self, state):
        changed = self.settings.restore(state["settings"])
        changed |= state["lateral"] != self.lateral_explicit
        self.lateral_explicit = dict(state["lateral"])
        self.inputs = {q: np.array(a, copy=True) for q, a in state["inputs"].items()}
        self._step_x = np.array(state["step_x"], copy=True)
        self._step_e = np.array(state["step_e"], copy=True)
        self.monitor_x = np.array(state["monitor_x"], copy=True)
        self.monitor_depth = np.array(state["monitor_depth"], copy=True)
        self.start_speed, self.step_size = state["start_speed"], state["step_size"]
        self.error = state["error"]
        self._stale = self._mon_stale = True  # the lazy outputs follow the restored model
        self._pred_key = self._lists_key = None
        if state["model"] is None:
            self.model = None
            return
        if changed or self.model is None:
            self.model = TrackModel3D(self.settings.spec(), lateral_from_flat(self.lateral_explicit))
        self.model.set_state(state["model"])
