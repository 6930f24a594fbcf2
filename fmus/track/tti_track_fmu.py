"""FMI 2.0 co-simulation facade of the finite-element track (package `tti_track`), built with pythonfmu.

Thin by design: parameters are collected here, the model is assembled in exit_initialization_mode
(static solve under the contact loads set in initialization mode), each do_step is one Newmark
step with the inputs held over the step, outputs are computed at the end of initialization and of
every step and cached (no direct feedthrough). The track is one classic `preset` over `length`,
or, when the string parameter `layout` is set, sections along x (JSON, see tti_track/layout.py).
See README.md for the variable table.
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

import tti_track as fe
from tti_errors import TTIError
# the parameters, monitor outputs, settings and error reports of both track facades
from tti_track_facade import MONITOR_OUTPUTS, TrackFacade, TrackSettings
from tti_track_io import BatchedIO
from tti_build_options import build_options


class TtiTrack(TrackFacade, Fmi2Slave):
    """Finite-element track of one rail (rail beam on fasteners over rigid, slab or ballast layers)."""

    author = "tti-cosim"
    description = "FE track of one rail on discrete fasteners over layered support, Newmark integration"

    def __init__(self, n_contacts=32, n_monitors=8, **kwargs):
        super().__init__(**kwargs)
        opts = build_options(self.resources, {"n_contacts": n_contacts, "n_monitors": n_monitors})
        self.n_contacts = int(opts["n_contacts"])
        self.n_monitors = int(opts["n_monitors"])
        self.settings = TrackSettings()  # preset, layout and the parameters the master set
        self.contact_x = np.zeros(self.n_contacts)
        self.contact_F = np.zeros(self.n_contacts)
        self.contact_z = np.zeros(self.n_contacts)
        self.contact_v = np.zeros(self.n_contacts)
        # Monitors default to x = 0 (the pinned rail end), valid for any track length; a master
        # sets monitor[m].x to the points it wants to watch.
        self.monitor_x = np.zeros(self.n_monitors)
        self.monitor_depth = np.zeros(self.n_monitors)
        self.monitor_out = {key: np.zeros(self.n_monitors) for key, _, _ in MONITOR_OUTPUTS}
        self.model: fe.TrackModel | None = None
        self.error: str | None = None  # why the model could not be assembled

        self.settings.register(self)
        self.start_speed = 0.0
        self._register_start_speed()
        # The moving window (tti_track/window.py): 0 = the whole line is integrated.
        self.window = {"length": 0.0, "margin": 40.0}
        for key, start, text in (
                ("length", 0.0, "length of the moving track window: only the track within it, "
                                "around the train, is integrated; 0 = the whole line [m]"),
                ("margin", 40.0, "every load stays at least this far from the window's ends "
                                 "(docs/window.md) [m]")):
            self.register_variable(Real(
                f"window.{key}", causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed, start=start, description=text,
                getter=lambda k=key: float(self.window[k]),
                setter=lambda v, k=key: self.window.__setitem__(k, float(v))))
        for k in range(self.n_contacts):
            self.register_variable(Real(
                f"contact[{k + 1}].x", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                start=0.0, description="load position on the rail [m]",
                getter=lambda k=k: float(self.contact_x[k]),
                setter=lambda v, k=k: self.contact_x.__setitem__(k, v)))
            self.register_variable(Real(
                f"contact[{k + 1}].F", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                start=0.0, description="wheel load on the rail, downward positive; 0 = slot unused [N]",
                getter=lambda k=k: float(self.contact_F[k]),
                setter=lambda v, k=k: self.contact_F.__setitem__(k, v)))
        for k in range(self.n_contacts):
            self.register_variable(Real(
                f"contact[{k + 1}].z", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                description="rail displacement at the load position, downward positive [m]",
                getter=lambda k=k: self._outputs()["z"][k]))
            self.register_variable(Real(
                f"contact[{k + 1}].v", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                description="rail velocity at the load position, downward positive [m/s]",
                getter=lambda k=k: self._outputs()["v"][k]))
        # The next step's prediction for exact coupling in one track step (docs/interface.md):
        # z_next = z_free + C F at the current contact[*].x (direct feedthrough from x only).
        self.step_size = 1e-4
        self._register_step_size("z_free, compliance")
        self.register_variable(Real(
            "coupling.exact", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="1 when the track is linear (z_next = z_free + C F holds exactly), 0 with "
                        "tensionless supports (C holds only for the current open set) [1]",
            getter=lambda: 1.0 if self.model is not None and not self.model.open_supports.size
            else 0.0))
        for k in range(self.n_contacts):
            self.register_variable(Real(
                f"contact[{k + 1}].z_free", causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous,
                description="rail displacement at contact[k].x after the next step of "
                            "coupling.step_size with all contact forces 0, downward positive [m]",
                getter=lambda k=k: self._prediction()[0][k]))
            for j in range(self.n_contacts):
                self.register_variable(Real(
                    f"contact[{k + 1}].compliance[{j + 1}]", causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    description="d contact[k].z / d contact[j].F over the next step (rail "
                                "compliance at the current positions) [m/N]",
                    getter=lambda k=k, j=j: self._prediction()[1][k][j]))
        for m in range(self.n_monitors):
            self._register_monitor_point(m)
            for key, unit, text in MONITOR_OUTPUTS:
                self.register_variable(Real(
                    f"monitor[{m + 1}].{key}", causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous, description=f"{text} [{unit}]",
                    getter=lambda m=m, key=key: self._monitors()[key][m]))

        self.register_variable(Real(
            "tensionless.open", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
            description="number of tensionless supports open (lifted off) after the step [1]",
            getter=lambda: float(self.model.open_supports.sum()) if self.model is not None else 0.0))
        self.register_variable(Real(
            "tensionless.iterations", causality=Fmi2Causality.output,
            variability=Fmi2Variability.continuous,
            description="active-set iterations of the tensionless supports in the last solve [1]",
            getter=lambda: float(self.model.tensionless_iterations) if self.model is not None else 0.0))
        self.register_variable(String(
            "snapshot", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="the deformed rail and the fields of the substructures (continuum "
                        "stresses) in the current state, JSON text, computed when read [1]",
            getter=self._snapshot))
        # The state at the largest contact force so far (kept as displacements; part of the FMU
        # state, so a rolled-back trial step rolls it back too).
        self.peak = {"force": 0.0, "time": 0.0, "u": None}
        self.register_variable(String(
            "snapshot.peak", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="snapshot (JSON) of the state at the largest contact force so far [1]",
            getter=lambda: self._snapshot(self.peak["u"])))
        self.register_variable(String(
            "layout.resolved", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="the layout as used, every default filled in (JSON; empty without a "
                        "layout) [1]",
            getter=lambda: json.dumps(self.model.resolved_layout())
            if self.model is not None and self.settings.layout_text else ""))
        self.register_variable(Real(
            "snapshot.peak_force", causality=Fmi2Causality.output,
            variability=Fmi2Variability.continuous,
            description="the largest contact force so far (the instant of snapshot.peak) [N]",
            getter=lambda: float(self.peak["force"])))
        self.register_variable(Real(
            "snapshot.peak_time", causality=Fmi2Causality.output,
            variability=Fmi2Variability.continuous,
            description="time of the largest contact force so far (end of that step) [s]",
            getter=lambda: float(self.peak["time"])))

        # Outputs as Python floats (cheap getters); rebuilt from the arrays after every step.
        self._out = {}
        self._step_x = self.contact_x.copy()
        self._cache_outputs()
        # Fast paths for fmi2GetReal/fmi2SetReal: pythonfmu's generic loop costs ~0.5 us a variable.
        self._index_reals()
        # contact and monitor variables: one plan per tuple of value references, evaluated at
        # the slots read only (tti_track_io.py)
        self._batched = BatchedIO(self, [key for key, _, _ in MONITOR_OUTPUTS])

    def _cache_outputs(self):
        """Outputs as Python floats (cheap getters), from the arrays of the last step."""
        self._out = {"z": self.contact_z.tolist(), "v": self.contact_v.tolist()}
        self._mon = {key: arr.tolist() for key, arr in self.monitor_out.items()}
        self._stale = self._mon_stale = False

    # Outputs are evaluated lazily, at the first read after a step, but always from the state and
    # the load positions of that step (self._step_x): still no direct feedthrough, and a master
    # that repeats a step, or reads no monitors, pays nothing for values it does not read.
    def _prediction(self):
        """(z_free, C) as lists for the current positions and state (cached until either changes)."""
        if self.model is None:
            zeros = [0.0] * self.n_contacts
            return zeros, [zeros] * self.n_contacts
        key = (self.model.state_id, self.contact_x.tobytes(), self.step_size)
        if getattr(self, "_pred_key", None) != key:
            try:
                z, C = self.model.predict(self.contact_x, self.step_size)
                self._pred = (z.tolist(), C.tolist())
            except (TTIError, ValueError) as err:  # never raise into pythonfmu (see life cycle)
                self.log(f"prediction: {err}", Fmi2Status.error)
                nan = [float("nan")] * self.n_contacts
                self._pred = (nan, [nan] * self.n_contacts)
            self._pred_key = key
        return self._pred

    def to_xml(self, model_options=None):
        """pythonfmu's model description plus the direct dependencies of the prediction outputs
        (on every contact[j].x; cosim.modeldescription keeps declared dependencies)."""
        root = super().to_xml(model_options or {})
        index = {v.name: n for n, v in enumerate(self.vars.values(), start=1)}
        names = {n: name for name, n in index.items()}
        x_inputs = " ".join(str(index[f"contact[{j + 1}].x"]) for j in range(self.n_contacts))
        for unknown in root.iter("Unknown"):
            name = names[int(unknown.get("index"))]
            if name.endswith(".z_free") or ".compliance[" in name:
                unknown.set("dependencies", x_inputs)
        return root

    def _outputs(self):
        if self._stale and self.model is not None:
            self.contact_z, self.contact_v = self.model.rail_response(self._step_x)
            self._out = {"z": self.contact_z.tolist(), "v": self.contact_v.tolist()}
            self._stale = False
        return self._out

    def _monitors(self):
        if self._mon_stale and self.model is not None:
            self.monitor_out = self.model.monitor(self.monitor_x, self.monitor_depth)
            self._mon = {key: arr.tolist() for key, arr in self.monitor_out.items()}
            self._mon_stale = False
        return self._mon

    def _snapshot(self, u=None) -> str:
        if self.model is None:
            return "{}"
        return json.dumps(self.model.snapshot(None if u is None else self.model.u_of_record(u)))

    # ------------------------------------------------------------------ FMI life cycle
    # (TrackFacade: exceptions are logged, never raised into pythonfmu)
    def exit_initialization_mode(self):
        self.peak = {"force": 0.0, "time": 0.0, "u": None}
        super().exit_initialization_mode()

    def _initialize(self, spec):
        self.model = self._build(spec)
        if self.settings.layout_text and self.model.open_supports.size and not spec.gravity:
            self.log("track layout warning: gravity = false with tensionless supports: they "
                     "carry no preload of the self-weight and open wherever a load does not "
                     "press them (set gravity = true)", Fmi2Status.warning)
        self.model.monitor(self.monitor_x, self.monitor_depth)  # validates the monitor points now
        self.model.static_solve(self.contact_x, self.contact_F, self.start_speed)

    def _build(self, spec) -> "fe.TrackModel":
        """The track model of spec, with the moving window if one is set."""
        model = fe.TrackModel(spec)
        if self.window["length"] > 0:
            model.set_window(self.window["length"], self.window["margin"])
        return model

    def _advance(self, dt):
        self.model.step(self.contact_x, self.contact_F, dt)

    def do_step(self, current_time, step_size):
        if not super().do_step(current_time, step_size):
            return False
        peak = float(self.contact_F.max()) if self.contact_F.size else 0.0
        if peak > self.peak["force"]:
            self.peak = {"force": peak, "time": current_time + step_size, "u": self.model.u_record()}
        return True

    def _update_outputs(self):
        self._step_x = self.contact_x.copy()
        self._stale = self._mon_stale = True

    # ------------------------------------------------------------------ FMU state (every array)
    _STATE_KEYS = ("step_x", "stale", "settings", "contact_x", "contact_F", "contact_z",
                   "contact_v", "monitor_x", "monitor_depth", "monitor_out", "model", "error",
                   "window", "peak")
    _STATE_ARRAYS = {"step_x": "_step_x", "contact_x": "contact_x", "contact_F": "contact_F",
                     "contact_z": "contact_z", "contact_v": "contact_v", "monitor_x": "monitor_x",
                     "monitor_depth": "monitor_depth", "monitor_out": "monitor_out"}  # -> attribute

    def _get_fmu_state(self):
        return {
            "step_x": self._step_x.copy(), "stale": (self._stale, self._mon_stale),
            "settings": self.settings.state(),
            "contact_x": self.contact_x.copy(), "contact_F": self.contact_F.copy(),
            "contact_z": self.contact_z.copy(), "contact_v": self.contact_v.copy(),
            "monitor_x": self.monitor_x.copy(), "monitor_depth": self.monitor_depth.copy(),
            "monitor_out": {k: v.copy() for k, v in self.monitor_out.items()},
            "model": None if self.model is None else self.model.get_state(),
            "error": self.error, "window": dict(self.window),
            "peak": {"force": self.peak["force"], "time": self.peak["time"],
                     "u": None if self.peak["u"] is None else self.peak["u"]},
        }

    def _restore(self, state):
        changed = self.settings.restore(state["settings"])
        rebuild = self.model is None or changed or state["window"] != self.window
        for key in ("contact_x", "contact_F", "contact_z", "contact_v", "monitor_x"):
            setattr(self, key, np.array(state[key], copy=True))
        self.monitor_depth = np.array(state["monitor_depth"], copy=True)
        self.monitor_out = {k: np.array(v, copy=True) for k, v in state["monitor_out"].items()}
        self._cache_outputs()
        self._step_x = np.array(state["step_x"], copy=True)
        self._stale, self._mon_stale = state["stale"]  # lazy outputs follow the restored model
        self.error = state["error"]
        self.peak = dict(state["peak"])
        if state["model"] is None:
            self.model = None
            return
        self.window = dict(state["window"])
        if rebuild:
            self.model = self._build(self.settings.spec())
        self.model.set_state(state["model"])
