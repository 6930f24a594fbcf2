"""The two-rail track: per rail the vertical TrackModel (unchanged, through its public API) and a
lateral-torsional model (lateral.py) on the same rail nodes and fasteners.

Per contact point (x, e, F, Fy) of a rail: F goes to the vertical model at x; Fy and the moment
M_x = F*e + Fy*h go to the lateral model (see lateral.py for the kinematics). The outputs at the
contact point are those of the running surface:
    z = z_rail(x) + e*phi(x),    y = y_S(x) + h*phi(x),    roll = phi(x)   (and their rates).
With e = 0 and Fy = 0 the lateral model is never loaded and each rail's vertical response is the
2D TrackModel's, bit for bit. The rails do not interact (the track is two independent rails: a
ballasted sleeper is two half sleepers, as in the vertical model), so the compliance between
left and right is zero and the coupling is exact whenever the vertical track is linear.

Below the rail laterally: a half sleeper on the ballast's lateral spring for the `ballast` kind,
rigid for every other kind (slab, rigid, double_block, bridge, continuum, transition: a concrete
base or bed that the fastener's guide plates are anchored to). Plain numpy; nothing about FMI.

Speed: where it applies (compiled kernels, Euler-Bernoulli rail, linear track without a moving
window, see rail_pair.py) TrackModel3D predicts, steps and answers for both rails in one kernel
call each (RailPair), on the rails' own models and with the same C functions as the per-rail
path here (Rail3D), so the answers are the same bits; elsewhere, and for any input the per-rail
path must name, Rail3D answers.
"""
from __future__ import annotations

import numpy as np

from tti_errors import ParameterError

from . import lateral_kernels
from .beam import shape
from .lateral import LateralRail
from .lateral_params import LateralParams, validate_lateral
from .model import TrackModel
from .rail import rail_mesh
from .rail_pair import RailPair

SIDES = ("left", "right")
OUTPUTS = ("z", "v", "y", "vy", "roll", "vroll")  # the running surface's, in this order
FREE = ("z_free", "v_free", "y_free", "vy_free")  # the prediction's outputs, in this order
COMPLIANCES = ("czz", "czy", "cyz", "cyy")
# Section kinds whose rail seats sit on a sleeper that moves laterally on the ballast; the sleeper
# mass is the kind's `sleeper_mass`. Every other kind is laterally rigid below the fastener.
LATERAL_SLEEPER_KINDS = ("ballast",)


class Rail3D:
    """One rail: `vertical` (TrackModel) and `lateral` (LateralRail) on the same nodes."""

    def __init__(self, spec, lateral: LateralParams, solver: str = "banded", compiled: bool = True):
        self.vertical = v = TrackModel(spec, solver, compiled)
        lay = v.layout
        mesh = rail_mesh(lay.sections)
        if not np.array_equal(mesh.x_nodes, v.x_nodes):  # one mesh function for both: a bug if not
            raise AssertionError("lateral and vertical rail meshes differ")
        sleeper = np.array([lay.sections[i].params.sleeper_mass
                            if lay.sections[i].kind in LATERAL_SLEEPER_KINDS else 0.0
                            for i in mesh.fastener_section])
        self.lateral = LateralRail(v.x_nodes, mesh.fastener_node, sleeper, lay.rail, lateral,
                                   lay.newmark.gamma, lay.newmark.beta, solver, compiled)
        rp = lay.rail
        le = np.diff(v.x_nodes)
        self._v_le = le
        self._v_phi = np.zeros(le.size) if not rp.shear else 12.0 * rp.E * rp.I / (rp.shear * le**2)
        self.length = v.length
        rd = v.rail_dofs
        self._v_el = np.concatenate([rd[:-1], rd[1:]], 1)  # (z1, theta1, z2, theta2) per element

    # ------------------------------------------------------------------ the vertical rail at points
    def _vertical_acceleration(self, x) -> np.ndarray:
        """Rail acceleration [m/s2] at points x from the vertical state: Hermite weights over the
        public rail_dofs (pinned DOFs 0); the lateral rail's functions on the same elements
        where the vertical rail is Euler-Bernoulli too."""
        v = self.vertical
        e, _, _, _, N = self.lateral.weights(x)
        if self._v_phi.any():  # Timoshenko: its own shape functions
            xc = np.clip(np.where(np.isfinite(x), x, 0.0), 0.0, self.length)
            N = shape((xc - v.x_nodes[e]) / self._v_le[e], self._v_le[e], self._v_phi[e])
        dofs = self._v_el[e]
        return (N * np.where(dofs >= 0, v.a[np.maximum(dofs, 0)], 0.0)).sum(1)

    # ------------------------------------------------------------------ solution
    def static_solve(self, x, e, F, Fy, speed: float = 0.0) -> None:
        self.lateral.point_loads(x, e, F, Fy)  # validate the lateral loads before anything changes
        self.vertical.static_solve(x, F, speed)
        self.lateral.static_solve(x, e, F, Fy, speed)

    def step(self, x, e, F, Fy, dt: float, lateral_loads=None) -> None:
        """One step of both models (inputs held over the step; a bad input changes nothing).
        `lateral_loads`: the lateral model's point_loads if already computed (validated)."""
        if lateral_loads is None:
            lateral_loads = self.lateral.point_loads(x, e, F, Fy)
        self.lateral.check_step(dt)
        self.vertical.step(x, F, dt)
        self.lateral.step(x, e, F, Fy, dt, lateral_loads)

    def response(self, x, e) -> dict:
        """Running surface at (x, e): z, v (down, incl. roll*e), y, vy, roll, vroll."""
        x = np.asarray(x, dtype=float).ravel()
        out = np.empty((6, 1, x.size))
        self.response_into(x, e, out, 0)
        return {q: out[i, 0] for i, q in enumerate(OUTPUTS)}

    def response_into(self, x, e, out, row: int) -> None:
        """response into out[:, row] (OUTPUTS order)."""
        e = np.asarray(e, dtype=float).ravel()
        z, v = self.vertical.rail_response(x)
        y, vy, roll, vroll = self.lateral.response(x)
        o = out[:, row]
        np.multiply(e, roll, out=o[0])
        o[0] += z
        np.multiply(e, vroll, out=o[1])
        o[1] += v
        o[2], o[3], o[4], o[5] = y, vy, roll, vroll

    def predict(self, x, e, dt: float) -> dict:
        """The next step at the contact points (x, e) with every force 0 (z_free, y_free, v_free,
        vy_free) and the compliances czz, czy, cyz, cyy (m, m) [m/N]: (z, y) = free + C (F, Fy).
        Velocities: v = v_free + velocity_factor * C (F, Fy)."""
        x = np.asarray(x, dtype=float).ravel()
        m = x.size
        out_f, out_c = np.empty((4, 1, m)), np.empty((4, 1, m, m))
        self.predict_into(x, e, dt, out_f, out_c, 0)
        return {**{q: out_f[i, 0] for i, q in enumerate(FREE)},
                **{q: out_c[i, 0] for i, q in enumerate(COMPLIANCES)}}

    def predict_into(self, x, e, dt: float, out_f, out_c, row: int) -> None:
        """predict into out_f[:, row] (FREE order) and out_c[:, row] (COMPLIANCES order): one
        kernel call (lateral_kernels.rail3d_predict) after the two models' predictions where
        the kernels exist and the vertical rail is Euler-Bernoulli, else numpy."""
        x = np.asarray(x, dtype=float).ravel()
        zv, Cv = self.vertical.predict(x, dt)
        z0, v0 = self.vertical.rail_response(x)
        lib = lateral_kernels.LIB
        fast = (lib is not None and not self._v_phi.any()
                and out_f.flags.c_contiguous and out_c.flags.c_contiguous)
        kargs = self.lateral.predict_kernel_args(x, dt) if fast else None
        nm = self.lateral._nm  # the same Newmark coefficients as the vertical rail's (set now)
        if kargs is not None:
            args, N, el, _keep = kargs
            m, ptr = x.size, lateral_kernels.ptr
            e = np.ascontiguousarray(e, dtype=float).ravel()
            zv, Cv, z0, v0 = (np.ascontiguousarray(a, dtype=float) for a in (zv, Cv, z0, v0))
            N = np.ascontiguousarray(N)
            vd = np.ascontiguousarray(self._v_el[el], dtype=np.int64)
            va = self.vertical.a
            if not va.flags.c_contiguous:
                va = np.ascontiguousarray(va)
            n_rows = out_f.shape[1]
            lib.rail3d_predict(*args, ptr(e), ptr(zv), ptr(Cv), ptr(z0), ptr(v0), ptr(N), ptr(vd),
                               ptr(va), nm.a1, float(nm.S[1, 1]), float(nm.S[1, 2]),
                               ptr(out_f) + 8 * row * m, n_rows * m,
                               ptr(out_c) + 8 * row * m * m, n_rows * m * m)
            return
        e = np.where(np.isfinite(e), np.asarray(e, dtype=float).ravel(), 0.0)
        lat = self.lateral.predict(x, dt)
        nm = self.lateral._nm
        # v1 = a1 (u1 - u) - a4 v - a5 a at a point (newmark.py), u1 - u = z_free - z there
        vv = nm.a1 * (zv - z0) - nm.S[1, 1] * v0 - nm.S[1, 2] * self._vertical_acceleration(x)
        out_f[:, row] = (zv + e * lat["roll"], vv + e * lat["vroll"], lat["y"], lat["vy"])
        out_c[0, row] = Cv + e[:, None] * lat["pp"] * e[None, :]
        out_c[1, row] = e[:, None] * lat["pa"]
        out_c[2, row] = lat["ap"] * e[None, :]
        out_c[3, row] = lat["aa"]

    @property
    def exact(self) -> bool:
        """True when (z, y) = free + C (F, Fy) holds exactly (no tensionless supports)."""
        return not self.vertical.open_supports.size

    def monitor(self, x, depth=None) -> dict:
        """The vertical monitor quantities (TrackModel.monitor) plus rail.y [m] (running surface)
        and rail.roll [rad] at points x [m]."""
        out = dict(self.vertical.monitor(x, depth))
        y, _, roll, _ = self.lateral.response(x)
        out["rail.y"], out["rail.roll"] = y, roll
        return out

    def get_state(self) -> dict:
        return {"vertical": self.vertical.get_state(), "lateral": self.lateral.get_state()}

    def set_state(self, state: dict) -> None:
        self.lateral.set_state(state["lateral"])
        self.vertical.set_state(state["vertical"])

    @property
    def state_id(self):
        return (self.vertical.state_id, self.lateral.state_id)


class TrackModel3D:
    """Two rails (left, right) of the same track spec (a TrackParams, Layout, or layout dict/JSON
    as TrackModel takes) with lateral parameters `lateral` (LateralParams; None: defaults).

    Arrays of contact quantities have shape (2, n): row 0 the left rail, row 1 the right.
    """

    def __init__(self, spec, lateral: LateralParams | None = None, solver: str = "banded",
                 compiled: bool = True):
        self.lateral_params = lateral = LateralParams() if lateral is None else lateral
        validate_lateral(lateral)
        self.rails = tuple(Rail3D(spec, lateral, solver, compiled) for _ in SIDES)
        self.length = self.rails[0].length
        # both rails in one kernel call per job where it applies (rail_pair.py), else per rail
        self._pair = RailPair.make(self.rails) if compiled else None

    @staticmethod
    def _rows(*arrays):
        out = []
        for a in arrays:
            a = np.asarray(a, dtype=float)
            if a.ndim != 2 or a.shape[0] != 2:
                raise ParameterError("contact", a.shape, "arrays must have shape (2, n): left, right")
            out.append(a)
        return out

    def static_solve(self, x, e, F, Fy, speed: float = 0.0) -> None:
        """Static equilibrium under the contact forces of both rails (see TrackModel.static_solve)."""
        x, e, F, Fy = self._rows(x, e, F, Fy)
        for i, rail in enumerate(self.rails):
            _named(SIDES[i], rail.static_solve, x[i], e[i], F[i], Fy[i], speed)

    def step(self, x, e, F, Fy, dt: float) -> None:
        """One Newmark step of both rails; on a bad input neither rail changes."""
        x, e, F, Fy = self._rows(x, e, F, Fy)
        if self._pair is not None and self._pair.step(x, e, F, Fy, dt):
            return
        # Both rails' inputs and dt are checked first (every rule of both models' steps): after
        # that a linear step cannot fail. A tensionless solve still may (no convergence): then
        # the left rail, stepped already, is put back.
        loads = [_named(SIDES[i], r.lateral.point_loads, x[i], e[i], F[i], Fy[i])
                 for i, r in enumerate(self.rails)]
        self.rails[0].lateral.check_step(dt)
        undo = None if self.exact else self.rails[0].get_state()
        for i, rail in enumerate(self.rails):
            try:
                _named(SIDES[i], rail.step, x[i], e[i], F[i], Fy[i], dt, loads[i])
            except Exception:
                if i and undo is not None:  # the right rail refused (its state is untouched)
                    self.rails[0].set_state(undo)
                raise

    def response(self, x, e) -> dict:
        """{z, v, y, vy, roll, vroll} each (2, n) at the contact points."""
        x, e = self._rows(x, e)
        out = None
        if self._pair is not None and x.shape == e.shape:
            out = self._pair.response(x, e)
        if out is None:
            out = np.empty((6, 2, x.shape[1]))
            for i, rail in enumerate(self.rails):
                rail.response_into(x[i], e[i], out, i)
        return {q: out[i] for i, q in enumerate(OUTPUTS)}

    def predict(self, x, e, dt: float) -> dict:
        """{z_free, v_free, y_free, vy_free} (2, n) and {czz, czy, cyz, cyy} (2, n, n)."""
        x, e = self._rows(x, e)
        out = None
        if self._pair is not None and x.shape == e.shape:
            out = self._pair.predict(x, e, dt)
        if out is None:
            m = x.shape[1]
            out = np.empty((4, 2, m)), np.empty((4, 2, m, m))
            for i, rail in enumerate(self.rails):
                rail.predict_into(x[i], e[i], dt, *out, i)
        out_f, out_c = out
        return {**{q: out_f[i] for i, q in enumerate(FREE)},
                **{q: out_c[i] for i, q in enumerate(COMPLIANCES)}}

    def velocity_factor(self, dt: float) -> float:
        """dv/dz over a step [1/s]: gamma/(beta dt)."""
        return self.rails[0].lateral.velocity_factor(dt)

    @property
    def exact(self) -> bool:
        return all(r.exact for r in self.rails)

    def monitor(self, x, depth=None) -> tuple[dict, dict]:
        """Monitor quantities per rail (left, right), see Rail3D.monitor."""
        return tuple(rail.monitor(x, depth) for rail in self.rails)

    def get_state(self) -> dict:
        return {s: rail.get_state() for s, rail in zip(SIDES, self.rails)}

    def set_state(self, state: dict) -> None:
        for s, rail in zip(SIDES, self.rails):
            rail.set_state(state[s])

    @property
    def state_id(self):
        return tuple(r.state_id for r in self.rails)


def _named(side: str, fn, *args):
    """Call fn; a ParameterError names the rail ("contact[2].F" -> "contact[2].left.F")."""
    try:
        return fn(*args)
    except ParameterError as err:
        name = str(getattr(err, "name", ""))
        if name.startswith("contact[") and "]." in name:
            head, _, tail = name.partition("].")
            raise ParameterError(f"{head}].{side}.{tail}", getattr(err, "value", None),
                                 getattr(err, "rule", str(err))) from None
        raise
