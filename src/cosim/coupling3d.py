"""The 3D coupling: one macro step t_n -> t_n+1 of the spatial vehicle on two rails.

Per step (docs/coupling.md, section "3D"):

1. **Vehicle first** (explicit, exact): the cars step with the wheelset wrenches of t_n and
   give the wheelset poses and rates at t_n+1.
2. **The track's prediction** at the new wheel positions and load positions e: per rail the
   free response (z, y, v, vy with every force 0) and the step's compliance blocks, so that
   (z, y) = free + C (F, Fy) and (v, vy) = free + Cv (F, Fy) (Cv = velocity_factor · C for a
   Newmark track).
3. **The contact of the step** is solved so that the rail response the force law sees is the
   one the forces produce: Newton on the per-wheel rail loads X = (F, Fy),
   R(X) = X − g(rails(X)) with g the force law (`contact3d.py`); the creep forces depend on
   the rail velocities, hence on X through Cv. The Jacobian is I − Dz C − Dv Cv with D the
   force law's derivatives (block-diagonal per wheelset). With the compiled law
   (`contact3d_kernel`) the whole solve is one C call, each evaluation giving the residual
   and the update with the analytic D at that iterate (Newton); on the numpy path D is taken
   by finite differences (one stacked evaluation) and kept from step to step while Newton
   converges in a few iterations (a chord method: the answer is the same, only the iteration count
   changes). Newton stops when the next update would be at most the tolerance, from loads
   extrapolated over the last two steps.
4. **One track step** with those loads; the exchange is the force law at the responses the
   track reports (consistent with what the vehicle gets next), or the solve's forces
   themselves where those responses are the prediction at their loads (`ContactSolver.
   reusable`: z, y within REUSE_POSITION = 1e-13 m, v, vy within REUSE_VELOCITY = 1e-9 m/s,
   i.e. <= ~2e-4 N of force; the same load positions; the rail roll, taken from the previous
   step by the solve, moving no loaded point by more than that). On a linear track z, y, v,
   vy agree to round-off; the rail roll decides: with one point per wheel the forces are
   reused, in two-point contact (the default S1002/UIC60 case) the law is evaluated.

`Exact3D` reads the prediction from the track's optional outputs (contract v2); `Iterative3D`
is the fallback for tracks without them: the compliance is measured once by stepping from a
saved state with perturbed loads (needs state rollback), and each step repeats the track
step from the saved state, anchoring the linear model at the latest response, until the
loads change by less than the tolerance.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .contact3d import (ContactForces, ContactRangeError, RailIrregularity, Rails,
                        WheelRailContact, Wheelsets)
from .errors import CosimError


@dataclass
class Prediction:
    """A linear model of the rail response over one step, per rail s (0 left, 1 right).

    free: Rails with the response when every force is 0 (z, v, y, vy (n, 2)).
    C, Cv: (2, 2n, 2n) per rail, rows (z_1..z_n, y_1..y_n) resp. (v.., vy..), columns
    (F_1..F_n, Fy_1..Fy_n) [m/N, m/(s N)]; rails do not couple (contract v2).
    """

    free: Rails
    C: np.ndarray
    Cv: np.ndarray

    def rails(self, F, Fy, roll, vroll, e) -> Rails:
        """The rail response for loads F, Fy (n, 2)."""
        n = F.shape[0]
        X = np.concatenate([F, Fy], 0)                 # (2n, 2): column s = rail s
        r = np.einsum("sij,js->is", self.C, X)         # (2n, 2)
        rv = np.einsum("sij,js->is", self.Cv, X)
        f = self.free
        return Rails(f.z + r[:n], f.v + rv[:n], f.y + r[n:], f.vy + rv[n:], roll, vroll, e)


@dataclass
class Exchange3D:
    """Interface values at one communication point.

    x (n,) wheelset positions [m]; ws the wheelset motion; rails the rail response at the
    wheels; irr the irregularity there; forces the contact (ContactForces). The per-wheel
    arrays F (wheel load Q), z_w, z_r (n·2,: wheelset-major, left then right) serve the
    divergence check and the ringing detector, as in 2D.
    """

    x: np.ndarray
    ws: Wheelsets
    rails: Rails
    irr: RailIrregularity
    forces: ContactForces
    static: bool = False

    @property
    def F(self) -> np.ndarray:
        return self.forces.Q.ravel()

    @property
    def z_w(self) -> np.ndarray:
        return np.repeat(self.ws.z, 2)

    @property
    def z_r(self) -> np.ndarray:
        return self.rails.z.ravel()


class Interaction3D:
    """The 3D system seen by a scheme: step the sides, evaluate irregularity and contact.

    Args:
        system: a 3D system (`system3d.System3D` or a test double) with step_vehicles(t, dt,
            wrench), wheelsets() -> (x, Wheelsets), set_rail_loads(x, e, F, Fy),
            step_track(t, dt), rail() -> Rails, predict_rail() -> Prediction | None and
            track_slave (save_state / restore_state).
        law: the force law (WheelRailContact).
        irregularity: callable (x, s) -> (eta, lat) [m], each (m, 2) per rail for m
            positions x [m] and rolled distances s [m]; called with m = 3n (x, x + h, x − h
            stacked), so entry i is wheelset i mod n (`irregularity` below).
        speed: V [m/s] (for the irregularity rates along the path).
        x0: wheelset positions at t = 0 [m].
    """

    def __init__(self, system, law: WheelRailContact, irregularity, speed: float, x0):
        self.system, self.law, self._irr, self.V = system, law, irregularity, float(speed)
        self.x0 = np.asarray(x0, dtype=float)
        self.h = 1e-3  # m: path step of the irregularity's central difference

    def irregularity(self, x) -> RailIrregularity:
        """Irregularity at x with its rates along the path (central differences over ±1 mm).

        One call of the irregularity at the three positions stacked, (3n,) = (x, x + h, x − h)
        with the rolled distances alike: entry i is wheelset i mod n (the callable acts per
        position; one with per-wheelset defects tells the copies apart by i mod n)."""
        x = np.asarray(x, dtype=float)
        n, h = x.shape[0], self.h
        copies = np.array([0.0, h, -h])  # x + (−h) is x − h exactly
        eta, lat = self._irr(np.add.outer(copies, x).ravel(),
                             np.add.outer(copies, x - self.x0).ravel())
        eta, lat = np.asarray(eta, float), np.asarray(lat, float)
        k = self.V / (2 * h)
        return RailIrregularity(eta[:n], lat[:n], k * (eta[n:2 * n] - eta[2 * n:]),
                                k * (lat[n:2 * n] - lat[2 * n:]))

    def step_vehicles(self, t, dt, wrench):
        self.system.step_vehicles(t, dt, wrench)
        return self.system.wheelsets()

    def step_track(self, t, dt, x, e, F, Fy) -> Rails:
        self.system.set_rail_loads(x, e, F, Fy)
        self.system.step_track(t, dt)
        return self.system.rail()

    def exchange(self, x, ws, rails, irr, solver: "ContactSolver | None" = None) -> Exchange3D:
        """The exchange at (x, ws, rails, irr): the law evaluated there, or after a contact
        solve of this step `solver.forces_at` (its forces reused where `rails` is its
        prediction)."""
        forces = (self.law.evaluate(ws, rails, irr) if solver is None
                  else solver.forces_at(ws, irr, rails))
        return Exchange3D(x, ws, rails, irr, forces)


class ContactSolver:
    """Newton on the per-wheel rail loads with a linear rail model (see the module).

    tol [N]: converged when no load changes by more than tol; max_iterations per solve.
    With the compiled law (`WheelRailContact.flat`) the whole solve is one C call
    (`contact3d_solve`: Newton with the analytic Jacobian at every iterate); on the numpy path
    `_iterate` runs the same iteration (backtracking, stopping rule) with the finite-difference
    derivatives kept across steps (a chord method).
    """

    def __init__(self, tol: float = 1e-3, max_iterations: int = 40):
        self.tol, self.max_iterations = tol, max_iterations
        self.D = None            # (4n, 8n) numpy path: [dg/dz dg/dv] by differences, kept
        self.iterations = 0
        self._answer = None      # the last solve's answer and its prediction (reusable())

    def solve(self, law: WheelRailContact, ws: Wheelsets, irr: RailIrregularity,
              pred: Prediction, X0: np.ndarray, roll, vroll, e, t: float = 0.0) -> ContactForces:
        """Loads X = (F, Fy) (2, n, 2) with X = g(rails(X)); returns the ContactForces there."""
        n = X0.shape[1]
        C, free = self._compliance(pred, n), pred.free.flat()
        flat = law.flat(ws, irr, roll, vroll, e)
        if flat is not None:  # the whole iteration in one C call
            flat.set_rail_model(free, C)
            k, dmax = flat.solve(_flat(X0), self.tol, self.max_iterations)
            if k is not None:
                f, expected = flat.forces(), flat.expected.copy()
        else:
            k, dmax, f, g = self._iterate(_NumpyNewton(self, law, ws, irr, pred, roll, vroll, e,
                                                       C), _flat(X0))
            if k is not None:
                expected = free + C @ g
        if k is None:
            raise CosimError(f"3D contact did not converge at t = {t:.6g} s in "
                             f"{self.max_iterations} iterations (largest load update "
                             f"{dmax:.3g} N > {self.tol:.3g} N)")
        self.iterations = k
        self._answer = (f, expected, roll, vroll, e, (law, ws, irr, flat))
        return f

    def _iterate(self, model, x):
        """Newton from x with backtracking (the numpy path; `contact3d_solve` is the same in
        C): (iterations or None, the last max |dx|, the ContactForces and flat loads there)."""
        r = model.residual(x)
        for k in range(1, self.max_iterations + 1):
            dx, dmax = model.update(x)
            if dmax <= self.tol:  # the update x would get is below the tolerance:
                break             # x is converged (saves evaluating x - dx)
            # backtracking on the residual: steep contact transitions (a point taking up
            # load within a table cell) would otherwise make the iteration cycle
            r0, step = r, 1.0
            while True:
                x_try = x - step * dx
                try:
                    r = model.residual(x_try)
                except ContactRangeError:  # a trial that throws a rail off the table: shorter
                    if step < 1 / 64:
                        raise
                    r = None
                if r is not None and (r < r0 or step < 1 / 16 or r0 <= self.tol):
                    break
                step /= 2
            x = x_try
            if step * dmax <= self.tol:
                break
            model.accepted(k)
        else:
            return None, dmax, None, None
        return (k, dmax) + model.answer()

    def reusable(self, rails: Rails) -> ContactForces | None:
        """The last solve's ContactForces if `rails`, the track's response to those forces'
        rail loads, is the prediction at them: z, y and v, vy within REUSE_POSITION and
        REUSE_VELOCITY, the same load positions, and the rail roll (and rate), which the solve
        takes from the previous step, moving no loaded point by more than that (roll change
        times the point's lever |e_point − e|) nor bringing an unloaded one into contact; else
        None (the law is then evaluated at `rails`). Once per solve."""
        answer, self._answer = self._answer, None
        if answer is None:
            return None
        f, expected, roll, vroll, e, _ = answer
        # (few ufuncs on (n, 2) arrays: numpy calls cost ~2 us each right after a track step;
        # the roll first, what fails in two-point contact)
        lever, clearance = f.roll_lever
        droll = np.abs(np.subtract(rails.roll, roll))
        if ((droll * lever > REUSE_POSITION).any() or (droll > clearance).any()
                or (np.abs(np.subtract(rails.vroll, vroll)) * lever > REUSE_VELOCITY).any()):
            return None
        if np.not_equal(rails.e, e).any():
            return None
        diff = np.abs(rails.flat() - expected)
        half = len(expected) // 2
        if diff[:half].max() > REUSE_POSITION or diff[half:].max() > REUSE_VELOCITY:
            return None
        return f

    def forces_at(self, ws: Wheelsets, irr: RailIrregularity, rails: Rails) -> ContactForces:
        """The force law at the track's response `rails` after the last solve: its forces if
        `reusable(rails)`, else evaluated (for the solve's own ws and irr, with the compiled
        law's inputs kept from the solve)."""
        answer = self._answer
        if answer is None:
            raise CosimError("ContactSolver.forces_at: no solve to take the forces from")
        f = self.reusable(rails)
        if f is not None:
            return f
        law, ws_solved, irr_solved, flat = answer[-1]
        if flat is None or ws is not ws_solved or irr is not irr_solved:
            return law.evaluate(ws, rails, irr)
        return flat.at(rails)

    @staticmethod
    def _compliance(pred: Prediction, n: int) -> np.ndarray:
        """[[C], [Cv]] over the flat load and response orderings (8n, 4n): each rail's rows
        and columns are one contiguous block."""
        full = np.zeros((8 * n, 4 * n))
        for s in range(2):
            block = slice(2 * n * s, 2 * n * (s + 1))
            full[block, block] = pred.C[s]
            full[4 * n + 2 * n * s:4 * n + 2 * n * (s + 1), block] = pred.Cv[s]
        return full

    @staticmethod
    def _derivatives(law, ws, irr, rails: Rails) -> np.ndarray:
        """dg/d(z, y) and dg/d(v, vy) per wheelset by finite differences: the base and the 8
        perturbed rail states (one rail quantity of one side moved for every wheelset) are
        stacked into one evaluation of 9n wheelsets (the law acts per wheelset)."""
        n = rails.z.shape[0]
        perturbations = [(name, s, h) for name, h in (("z", 1e-8), ("y", 1e-8), ("v", 1e-5),
                                                      ("vy", 1e-5)) for s in range(2)]
        m = len(perturbations) + 1  # m, m/s steps: ~1e-4 of the typical values
        moved = {}
        for name in ("z", "y", "v", "vy"):
            value = np.tile(getattr(rails, name), (m, 1))
            for k, (q, s, h) in enumerate(perturbations, 1):
                if q == name:
                    value[k * n:(k + 1) * n, s] += h
            moved[name] = value
        for name in ("roll", "vroll", "e"):
            value = getattr(rails, name)
            moved[name] = np.tile(value, (m, 1)) if np.ndim(value) else value
        g = np.stack(law.evaluate(_tiled(ws, m), Rails(**moved), _tiled(irr, m)).rail_load)
        g = g.reshape(2, m, n, 2)  # (F/Fy, copy, slot, side)
        D = np.zeros((4 * n, 8 * n))
        for k, (name, s, h) in enumerate(perturbations, 1):
            block, comp = (0 if name in ("z", "y") else 1), (0 if name in ("z", "v") else 1)
            dg = (g[:, k] - g[:, 0]) / h
            col = block * 4 * n + _flat_index(s, comp, np.arange(n), n)
            for s_out in range(2):
                for c_out in range(2):
                    row = _flat_index(s_out, c_out, np.arange(n), n)
                    D[row, col] = dg[c_out, :, s_out]
        return D


class _NumpyNewton:
    """The numpy path's evaluations: the law per residual, the finite-difference derivatives
    kept across steps (chord) and refreshed when stale."""

    def __init__(self, solver, law, ws, irr, pred, roll, vroll, e, C):
        self.solver, self.law, self.ws, self.irr, self.pred = solver, law, ws, irr, pred
        self.rail_state, self.C = (roll, vroll, e), C
        self.J, self.fresh = None, False

    def _rails(self, x):
        X = _unflat(x, self.C.shape[1] // 4)
        return self.pred.rails(X[0], X[1], *self.rail_state)

    def residual(self, x) -> float:
        self.f = self.law.evaluate(self.ws, self._rails(x), self.irr)
        self.g = _flat(np.stack(self.f.rail_load))
        self.R = x - self.g
        return float(np.abs(self.R).max())

    def update(self, x):
        solver = self.solver
        if self.J is None:
            if solver.D is None or not self.fresh and solver.iterations > 4:
                solver.D = solver._derivatives(self.law, self.ws, self.irr, self._rails(x))
                self.fresh = True
            self.J = np.eye(len(x)) - solver.D @ self.C
        dx = np.linalg.solve(self.J, self.R)
        return dx, float(np.abs(dx).max())

    def accepted(self, k) -> None:
        if k % 4 == 0 and not self.fresh:  # slow: the kept derivatives are stale, refresh them
            self.solver.D, self.J = None, None
            self.solver.iterations = k

    def answer(self):
        return self.f, self.g


def _tiled(arrays, m):
    """A dataclass of per-wheelset arrays repeated m times along the wheelsets."""
    return type(arrays)(**{k: np.tile(v, (m,) + (1,) * (np.ndim(v) - 1))
                           for k, v in arrays.__dict__.items()})


def _flat_index(s, comp, j, n):
    """Position of (rail s, component comp (F|z = 0, Fy|y = 1), slot j) in a flat vector."""
    return s * 2 * n + comp * n + j


def _flat(X) -> np.ndarray:
    """(2: comp, n, 2: rail) -> flat (rail, comp, slot)."""
    return X.transpose(2, 0, 1).ravel()


def _unflat(v, n) -> np.ndarray:
    """Flat (rail, comp, slot) -> (2: comp, n, 2: rail)."""
    return v.reshape(2, 2, n).transpose(1, 2, 0)


class CouplingScheme3D(ABC):
    """One macro step of the 3D system; keeps per-step counts (track steps, Newton)."""

    name = "?"

    def __init__(self, tolerance: float = 1e-3):
        self.iterations: list[int] = []
        self.newton: list[int] = []
        self.solver = ContactSolver(tolerance)

    def prepare(self, io: Interaction3D, now: Exchange3D, dt: float) -> None:
        """Called once after initialization, before the first step."""

    @abstractmethod
    def advance(self, io, n, t, dt, now: Exchange3D) -> Exchange3D:
        """Advance both sides from t to t + dt; return the exchange at t + dt."""

    def statistics(self) -> dict:
        it = np.asarray(self.iterations or [1])
        nw = np.asarray(self.newton or [0])
        return {"scheme": self.name, "iterations_mean": float(it.mean()),
                "iterations_max": int(it.max()), "track_steps": int(it.sum()),
                "newton_mean": float(nw.mean()), "newton_max": int(nw.max())}


# The track's response to the solved loads is the prediction at them up to round-off (a
# linear track, contract v2): the converged forces are then reused for the exchange if the
# response differs by no more than this, i.e. by <= ~2e-4 N of force (the law's normal
# stiffness ~2e9 N/m per wheel at 76 kN, its creep stiffness f22/V ~1e5 N.s/m): a fifth of
# the Newton tolerance, and far above the track's round-off (~1e-18 m, ~1e-16 m/s).
REUSE_POSITION = 1e-13  # m
REUSE_VELOCITY = 1e-9   # m/s
E_TOLERANCE = 1e-4  # m: a load position moved by more than this is re-predicted (moment F·Δe < 8 N·m)


class Exact3D(CouplingScheme3D):
    """Vehicle first; the track's own prediction; the contact solved with it; one track step."""

    name = "exact"

    def prepare(self, io, now, dt):
        io.system.set_rail_loads(now.x, now.forces.e, *now.forces.rail_load)
        if io.system.predict_rail() is None:
            raise CosimError("the exact scheme needs the track3d FMU's prediction outputs "
                             "(contact[k].{s}.z_free ..., czz[j] ..., coupling.velocity_factor); "
                             "use iterative")
        self._previous = None  # (step index, loads at its start) for Newton's first guess

    def advance(self, io, n, t, dt, now):
        x, ws = io.step_vehicles(t, dt, now.forces.wrench)
        irr = io.irregularity(x)
        e, X = now.forces.e, np.stack(now.forces.rail_load)
        # Newton's first guess: the loads extrapolated linearly from the last two steps (one
        # iteration fewer on smooth runs; the converged loads are the same within the tolerance)
        previous, self._previous = getattr(self, "_previous", None), (n, X)
        if previous is not None and previous[0] == n - 1:
            X = 2 * X - previous[1]
        sys = io.system
        for _ in range(3):  # the load positions follow the contact points (usually one pass)
            sys.set_rail_loads(x, e, X[0], X[1])
            pred = sys.predict_rail()
            f = self.solver.solve(io.law, ws, irr, pred, X, now.rails.roll, now.rails.vroll, e,
                                  t + dt)
            X = np.stack(f.rail_load)
            if np.abs(f.e - e).max() <= E_TOLERANCE:
                break
            e = f.e
        rails = io.step_track(t, dt, x, e, X[0], X[1])
        self.iterations.append(1)
        self.newton.append(self.solver.iterations)
        return io.exchange(x, ws, rails, irr, self.solver)


class Iterative3D(CouplingScheme3D):
    """Fallback without prediction outputs: measured compliance, repeated track steps.

    Args:
        tolerance: converged when no load changes by more than tolerance x force_scale [N].
        force_scale: reference force [N] (the static wheel load).
        max_iterations: track steps allowed per macro step.
    """

    name = "iterative"

    def __init__(self, tolerance=1e-5, force_scale=1.0, max_iterations=30):
        super().__init__(tolerance=1e-3)
        self.tol, self.max_iterations = tolerance * force_scale, max_iterations

    def prepare(self, io, now, dt):
        track = io.system.track_slave
        if not getattr(track, "can_rollback", False):
            raise CosimError("the iterative 3D scheme measures the rail compliance by rolling the "
                             "track back: the track3d FMU needs canGetAndSetFMUstate")
        self.C, self.Cv = probe_compliance3d(io, 0.0, dt, now)

    def advance(self, io, n, t, dt, now):
        x, ws = io.step_vehicles(t, dt, now.forces.wrench)
        irr = io.irregularity(x)
        e, X = now.forces.e, np.stack(now.forces.rail_load)
        track = io.system.track_slave
        track.save_state()
        for k in range(1, self.max_iterations + 1):
            rails = io.step_track(t, dt, x, e, X[0], X[1])
            # the linear model anchored at this response: free = response − C X
            anchor = Prediction(rails, self.C, self.Cv).rails(-X[0], -X[1], rails.roll,
                                                               rails.vroll, e)
            pred = Prediction(anchor, self.C, self.Cv)
            f = self.solver.solve(io.law, ws, irr, pred, X, rails.roll, rails.vroll, e, t + dt)
            X_new = np.stack(f.rail_load)
            update = np.abs(X_new - X).max()
            moved = np.abs(f.e - e).max() > E_TOLERANCE
            if update <= self.tol and not moved:
                break
            if k == self.max_iterations:
                raise CosimError(f"iterative 3D coupling did not converge at t = {t + dt:.6g} s "
                                 f"in {k} iterations (largest load update {update:.3g} N > "
                                 f"{self.tol:.3g} N); raise max_iterations or tolerance")
            X, e = X_new, f.e
            track.restore_state()
        self.iterations.append(k)
        self.newton.append(self.solver.iterations)
        return io.exchange(x, ws, rails, irr, self.solver)


def probe_compliance3d(io: Interaction3D, t: float, dt: float, now: Exchange3D):
    """C, Cv (2, 2n, 2n) by stepping the track from a saved state with perturbed loads.

    The rails do not couple, so one perturbation at slot j on both rails gives both rails'
    columns: 2n + 1 trial steps, all undone.
    """
    sys, track = io.system, io.system.track_slave
    n = len(now.x)
    e, X = now.forces.e, np.stack(now.forces.rail_load)
    dF = 1e3  # N: large against round-off, small against wheel loads; the track is linear
    track.save_state()
    base = io.step_track(t, dt, now.x, e, X[0], X[1])
    C, Cv = np.zeros((2, 2 * n, 2 * n)), np.zeros((2, 2 * n, 2 * n))
    for comp in range(2):
        for j in range(n):
            track.restore_state()
            Xp = X.copy()
            Xp[comp, j, :] += dF
            r = io.step_track(t, dt, now.x, e, Xp[0], Xp[1])
            for s in range(2):
                col = comp * n + j
                C[s, :n, col] = (r.z[:, s] - base.z[:, s]) / dF
                C[s, n:, col] = (r.y[:, s] - base.y[:, s]) / dF
                Cv[s, :n, col] = (r.v[:, s] - base.v[:, s]) / dF
                Cv[s, n:, col] = (r.vy[:, s] - base.vy[:, s]) / dF
    track.restore_state()
    sys.set_rail_loads(now.x, e, X[0], X[1])
    return C, Cv


SCHEMES_3D = {"exact": Exact3D, "iterative": Iterative3D}


def make_scheme3d(name: str, **options) -> CouplingScheme3D:
    """The 3D scheme called `name` ("exact" or "iterative"; the one-pass 2D schemes have no
    3D counterpart)."""
    if name not in SCHEMES_3D:
        raise CosimError(f"simulation.scheme = {name!r}: the 3D model runs 'exact' or 'iterative'")
    cls = SCHEMES_3D[name]
    if cls is Iterative3D:
        return cls(**{k: v for k, v in options.items()
                      if k in ("tolerance", "force_scale", "max_iterations")})
    return cls()
