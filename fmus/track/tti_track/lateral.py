"""Lateral bending and torsion of one rail on fasteners, integrated with Newmark's method.

Axes: x along the track, y to the right, z down; roll phi about x, positive right side down.
DOFs per rail node: y and psi = dy/dx of the shear centre S (Hermite elements, EI_z, rail mass)
and the roll phi (linear elements, GJ, polar mass rho*I0); under a fastener of a ballasted
section also the lateral displacement of the half sleeper. The rail ends are fork-supported
(y = phi = 0), as the vertical rail is pinned there.

A point of the section at (y_p, z_p) from S moves by (y - phi*z_p, z + phi*y_p). Hence
    running surface at lateral position e:   y_head = y + h*phi,   z_head = z + e*phi
    rail foot (fastener's lateral force):    y_foot = y - d*phi
with h = head_height, d = foot_depth. A contact force (Fy, F) at (e, running surface) does the
virtual work Fy*dy_head + F*dz_head: on S a lateral force Fy and the moment about x
    M_x = F*e + Fy*h          (= F*e - Fy*z_head, z_head = -h the head's z from S)
and the vertical F goes to the vertical model unchanged. The fastener spring acts on
y_foot - y_below (this couples y and phi), the roll spring on phi (slab and sleeper roll are
not modelled: a rigid base in roll). Plain numpy/scipy; nothing about FMI.
"""
from __future__ import annotations

import ctypes
import math
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from tti_errors import ParameterError

from . import kernels, lateral_kernels
from .beam import beam_stiffness, line_matrix, shape_coefficients
from .lateral_params import LateralParams
from .newmark import GENERATION, Newmark, NewmarkState, state_array
from .params import RailParams
from .solvers import SOLVERS

_POWERS = np.arange(4.0)


class _Columns(OrderedDict):
    """K_eff^-1 columns per rail element (LRU) of the factorization for step size `dt` [s]."""

    dt = None


class LateralRail(NewmarkState):
    """Lateral-torsional FE model of one rail: sparse M, C, K over the free DOFs and the state.

    x_nodes [m]: the rail nodes (the vertical rail's); fastener_node: node index of each
    fastener; sleeper_mass [kg] per fastener (0: laterally rigid below, > 0: a half sleeper on
    the ballast's lateral spring-damper); rail: the vertical rail's RailParams (E, mass);
    gamma, beta: Newmark's parameters.
    State u, v, a over the free DOFs [m | rad] and rates.
    """

    def __init__(self, x_nodes, fastener_node, sleeper_mass, rail: RailParams, p: LateralParams,
                 gamma: float = 0.5, beta: float = 0.25, solver: str = "banded",
                 compiled: bool = True):
        self.p, self.gamma, self.beta = p, gamma, beta
        self.x_nodes = np.asarray(x_nodes, dtype=float)
        self.length = float(self.x_nodes[-1])
        self._le = np.diff(self.x_nodes)
        self.n_el = self._le.size
        fastener_node = np.asarray(fastener_node, dtype=int)
        sleeper_mass = np.asarray(sleeper_mass, dtype=float)
        self._solver, self._compiled = SOLVERS[solver], compiled
        n_nodes = self.x_nodes.size
        # Raw numbering in x order: y, psi, phi of a node, then its sleeper (keeps the band narrow)
        extra = np.zeros(n_nodes, dtype=int)
        extra[fastener_node[sleeper_mass > 0]] = 1
        base = np.concatenate([[0], np.cumsum(3 + extra)[:-1]])
        n_raw = int(base[-1] + 3 + extra[-1])
        fixed = np.array([base[0], base[0] + 2, base[-1], base[-1] + 2])
        free = np.setdiff1d(np.arange(n_raw), fixed)
        self._raw_to_free = np.full(n_raw, -1)
        self._raw_to_free[free] = np.arange(free.size)
        self.n_dof = free.size
        r = self._raw_to_free
        node = np.stack([r[base], r[base + 1], r[base + 2]], -1)  # free (y, psi, phi); -1 fixed
        el = np.concatenate([node[:-1], node[1:]], 1)  # (n_el, 6): y1 psi1 phi1 y2 psi2 phi2
        self._el_mask = (el >= 0).astype(float)
        self._el_dofs = np.where(el >= 0, el, 0)
        self._wtable = self._weight_table()
        self._lib = lateral_kernels.LIB if compiled else None
        if self._lib is not None:  # the arrays the kernels read, kept alive here
            self._mesh_c = [np.ascontiguousarray(a, dtype=t) for a, t in (
                (self.x_nodes, float), (self._le, float), (self._wtable, float),
                (self._el_dofs, np.int64))]
            self._mesh_p = [lateral_kernels.ptr(a) for a in self._mesh_c]

        self.K, self.C, self.M = self._assemble(base, fastener_node, sleeper_mass, rail)
        self._MC = MC = sp.hstack([self.M, self.C]).tocsr()
        self._mc = None  # [M C] as the compiled newmark_rhs reads it (CSR, 32-bit indices)
        if compiled and kernels.LIB is not None and MC.has_sorted_indices:
            self._mc_arrays = [np.ascontiguousarray(a, dtype=t) for a, t in (
                (MC.indptr, np.int32), (MC.indices, np.int32), (MC.data, float))]
            self._mc = tuple(kernels.ptr(a) for a in self._mc_arrays)
            self._mc_w = np.empty(2 * self.n_dof)
        self.sleepers = int((sleeper_mass > 0).sum())

        self._X = np.zeros((3, self.n_dof))
        self._gen = next(GENERATION)
        self._nm: Newmark | None = None
        self._factor = None
        self._static_factor = None
        self._free = None
        self._cols = _Columns()
        self._wcache: dict = {}
        self._tv = None  # (Newmark, T[1] contiguous, its address) for the kernels

    # ------------------------------------------------------------------ points
    def weights(self, x):
        """Element (m,), free DOFs (m, 6) of (y1, psi1, phi1, y2, psi2, phi2), the weights of the
        running surface's lateral displacement a (m, 6) and of the roll p (m, 6), and the Hermite
        functions N (m, 4) at rail points x [m] (clipped onto the track; fixed DOFs weigh 0).
        The last few answers are kept (predict, step and outputs share the positions)."""
        x = np.asarray(x, dtype=float).ravel()
        key = x.tobytes()
        hit = self._wcache.get(key)
        if hit is not None:
            return hit
        if len(self._wcache) > 8:
            self._wcache.clear()
        if self._lib is not None:
            m = x.size
            e, dofs, W = np.empty(m, np.int64), np.empty((m, 6), np.int64), np.empty((m, 16))
            xc = np.ascontiguousarray(x)
            ptr = lateral_kernels.ptr
            self._lib.lat_weights(m, ptr(xc), self.length, self.n_el, *self._mesh_p, ptr(e),
                                  ptr(dofs), ptr(W))
        else:
            x = np.clip(np.where(np.isfinite(x), x, 0.0), 0.0, self.length)
            e = np.clip(np.searchsorted(self.x_nodes, x, side="right") - 1, 0, self.n_el - 1)
            xi = (x - self.x_nodes[e]) / self._le[e]
            # a, p (masked) and N are cubics in xi: one table of coefficients per element
            W = np.einsum("mi,mij->mj", xi[:, None] ** _POWERS, self._wtable[e])
            dofs = self._el_dofs[e]
        out = self._wcache[key] = (e, dofs, W[:, :6], W[:, 6:12], W[:, 12:])
        for arr in out:
            arr.flags.writeable = False
        return out

    def _assemble(self, base, fastener_node, sleeper_mass, rail):
        """K, C, M (CSR, free DOFs) from the raw numbering `base` (first raw DOF of each node)."""
        p, r = self.p, self._raw_to_free
        rp, fp, bp = p.rail, p.fastener, p.ballast
        rows, cols, vals = {w: [] for w in "KCM"}, {w: [] for w in "KCM"}, {w: [] for w in "KCM"}

        def add(w, dofs, mats):  # element matrices (n, k, k) at raw DOFs (n, k)
            d = r[dofs]
            keep = (d[:, :, None] >= 0) & (d[:, None, :] >= 0)
            rr = np.broadcast_to(d[:, :, None], mats.shape)
            cc = np.broadcast_to(d[:, None, :], mats.shape)
            rows[w].append(rr[keep])
            cols[w].append(cc[keep])
            vals[w].append(mats[keep])

        bend = np.stack([base[:-1], base[:-1] + 1, base[1:], base[1:] + 1], -1)
        add("K", bend, beam_stiffness(rail.E * rp.I, self._le))  # E: the vertical rail's
        add("M", bend, line_matrix(rail.mass, self._le))
        twist = np.stack([base[:-1] + 2, base[1:] + 2], -1)
        one = np.array([[1.0, -1.0], [-1.0, 1.0]])
        add("K", twist, rp.G * rp.J / self._le[:, None, None] * one)
        polar = rp.density * rp.polar_inertia  # kg.m: polar mass per length
        add("M", twist, polar * self._le[:, None, None] / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]]))

        # fasteners: lateral spring on (y, phi, y_below) with the foot kinematics y - d*phi - y_b
        nf = fastener_node.size
        on_sleeper = sleeper_mass > 0
        g = np.array([1.0, -rp.foot_depth, -1.0])
        y_f, phi_f = base[fastener_node], base[fastener_node] + 2
        below = np.where(on_sleeper, base[fastener_node] + 3, -1)
        for w, k in (("K", fp.stiffness), ("C", fp.damping)):
            dofs = np.stack([y_f, phi_f, np.maximum(below, 0)], -1)
            mats = np.broadcast_to(k * np.outer(g, g), (nf, 3, 3)).copy()
            mats[~on_sleeper, 2, :] = mats[~on_sleeper, :, 2] = 0.0  # the rigid base: no DOF
            add(w, dofs, mats)
            kr = fp.roll_stiffness if w == "K" else fp.roll_damping
            add(w, phi_f[:, None], np.full((nf, 1, 1), kr))
        if on_sleeper.any():
            s = below[on_sleeper][:, None]
            add("M", s, sleeper_mass[on_sleeper][:, None, None])
            add("K", s, np.full((s.shape[0], 1, 1), bp.stiffness))
            add("C", s, np.full((s.shape[0], 1, 1), bp.damping))
        n = self.n_dof
        mat = {w: sp.coo_matrix((np.concatenate(vals[w]), (np.concatenate(rows[w]),
                                np.concatenate(cols[w]))), shape=(n, n)).tocsr() for w in "KCM"}
        return mat["K"], mat["C"], mat["M"]

    def _weight_table(self) -> np.ndarray:
        """(n_el, 4, 16): W(xi) = [1, xi, xi^2, xi^3] @ table[e] gives a (6), p (6) (fixed DOFs
        0) and the unmasked Hermite functions N (4) of element e."""
        T = np.zeros((self.n_el, 4, 16))
        for e, le in enumerate(self._le):
            Nc = shape_coefficients(le)  # (4 powers, 4 functions)
            Pc = np.zeros((4, 6))
            Pc[0, 2], Pc[1, 2], Pc[1, 5] = 1.0, -1.0, 1.0  # 1 - xi, xi
            Ac = self.p.rail.head_height * Pc
            Ac[:, [0, 1, 3, 4]] += Nc
            T[e, :, :6] = Ac * self._el_mask[e]
            T[e, :, 6:12] = Pc * self._el_mask[e]
            T[e, :, 12:] = Nc
        return T

    def _loads(self, x, e, F, Fy):
        """Validated loads: every used slot (F or Fy != 0) on the track with finite F, Fy, F*e
        (the vertical rail's rules too); returns the laterally loaded slots, their Fy [N] at the
        running surface and the moment F*e [N.m] (slots with F = Fy = 0 are ignored, whatever
        their x and e)."""
        x, e, F, Fy = (np.asarray(v, dtype=float).ravel() for v in (x, e, F, Fy))
        with np.errstate(invalid="ignore"):  # e of an unused slot may be anything (inf * 0)
            M = np.where(F != 0, F * e, 0.0)
        used = np.flatnonzero((Fy != 0) | (F != 0))  # a used slot: on the track, all finite
        xu = x[used]
        if not (np.isfinite(M[used]).all() and np.isfinite(Fy[used]).all()
                and np.isfinite(F[used]).all() and (xu >= 0).all() and (xu <= self.length).all()):
            for j in used:  # slow path only to name the bad slot
                for name, val in (("Fy", Fy[j]), ("e", e[j]), ("F", F[j])):
                    if not np.isfinite(val):
                        raise ParameterError(f"contact[{j + 1}].{name}", float(val), "must be finite")
                if not 0.0 <= x[j] <= self.length:
                    raise ParameterError(f"contact[{j + 1}].x", float(x[j]), f"a load (F = "
                                         f"{F[j]:g} N, Fy = {Fy[j]:g} N) must lie on the modelled "
                                         f"track [0, {self.length:g}] m")
        idx = np.flatnonzero((Fy != 0) | (M != 0))
        return idx, Fy[idx], M[idx]

    def point_loads(self, x, e, F, Fy):
        """The validated loads as (elements (l,), free DOFs (l, 6), nodal weights (l, 6)):
        Fy [N] at the running surface and the moment F*e [N.m], at x [m]."""
        el, dofs, a, p, _ = self.weights(x)  # all slots: the prediction's weights, cached
        if self._lib is not None and a.strides == (128, 8):  # a, p: rows of one (m, 16) array
            args = [np.ascontiguousarray(v, dtype=float).ravel() for v in (x, e, F, Fy)]
            m = args[0].size
            if all(v.size == m for v in args) and el.size == m:
                idx, w, n = np.empty(m, np.int64), np.empty((m, 6)), np.empty(1, np.int64)
                ptr = lateral_kernels.ptr
                self._lib.lat_loads(m, *(ptr(v) for v in args), self.length, ptr(a), ptr(idx),
                                    ptr(w), ptr(n))
                if n[0] >= 0:
                    idx = idx[:n[0]]
                    return el[idx], dofs[idx], w[:n[0]]
        idx, fy, m = self._loads(x, e, F, Fy)  # (raises, naming the bad slot)
        return el[idx], dofs[idx], a[idx] * fy[:, None] + p[idx] * m[:, None]

    def load_vector(self, x, e, F, Fy, loads=None) -> np.ndarray:
        """Consistent load vector [N | N.m] of contact forces Fy, F [N] at x [m], e [m]
        (`loads`: their point_loads if already computed)."""
        _, dofs, w = self.point_loads(x, e, F, Fy) if loads is None else loads
        return np.bincount(dofs.ravel(), w.ravel(), minlength=self.n_dof)

    def response(self, x):
        """Running-surface lateral displacement y [m] and velocity vy [m/s], roll [rad] and its
        rate [rad/s] at rail points x [m]."""
        _, dofs, a, p, _ = self.weights(x)
        u, v = self._X[0][dofs], self._X[1][dofs]
        return (a * u).sum(1), (a * v).sum(1), (p * u).sum(1), (p * v).sum(1)

    # ------------------------------------------------------------------ solution
    def _newmark(self, dt: float):
        nm = self._nm
        if nm is not None and (dt == nm.dt or nm.same_step(dt)):
            return self._factor
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "the step size must be a finite number > 0")
        self._nm = Newmark(self.gamma, self.beta, dt)
        self._factor = self._solver(self._nm.effective(self.K, self.C, self.M),
                                    compiled=self._compiled)
        if self._cols.dt != self._nm.dt:  # (equal rails share the cache: rail_pair.py)
            self._cols.clear()
            self._cols.dt = self._nm.dt
        return self._factor

    def check_step(self, dt: float) -> None:
        """ParameterError unless dt [s] is a valid step size (the vertical rail's rule)."""
        self._newmark(dt)

    def velocity_factor(self, dt: float) -> float:
        """dv1/du1 of a Newmark step [1/s]: gamma/(beta dt)."""
        return self.gamma / (self.beta * dt)

    def static_solve(self, x, e, F, Fy, speed: float = 0.0) -> None:
        """State := K u = f; with speed [m/s] > 0 the static field moves with the loads (v from
        a central difference over +-1 mm of load position, a = -M^-1 C v), as the vertical rail."""
        if self._static_factor is None:
            self._static_factor = self._solver(self.K, compiled=self._compiled)
        fac = self._static_factor
        X = np.zeros((3, self.n_dof))
        X[0] = fac.solve(self.load_vector(x, e, F, Fy))  # (validates)
        if speed > 0:
            x = np.asarray(x, dtype=float)
            eps = 1e-3
            ahead = fac.solve(self.load_vector(x + eps, e, F, Fy))
            behind = fac.solve(self.load_vector(x - eps, e, F, Fy))
            X[1] = speed * (ahead - behind) / (2 * eps)
            X[2] = self._solver(self.M, compiled=self._compiled).solve(-(self.C @ X[1]))
        self._X = X
        self._gen = next(GENERATION)

    def _free_solution(self, dt: float) -> dict:
        """u1 of the next step without loads (cached for the state and dt)."""
        fac = self._newmark(dt)
        if not self._free_fresh():
            r = self._free_rhs()
            self._keep_free(fac.solve(r), r)
        return self._free

    def _free_newmark(self):
        return self._nm

    def _free_rhs(self) -> np.ndarray:
        """[M C] (S X): the next step's right-hand side without loads (one compiled pass where
        the kernels exist, as the vertical rail)."""
        nm = self._nm
        if self._mc is None:
            return self._MC @ (nm.S @ self._X).ravel()
        r = np.empty(self.n_dof)
        kernels.LIB.newmark_rhs(self.n_dof, *self._mc, kernels.ptr(nm.S), self._x_ptr(),
                                None, kernels.ptr(self._mc_w), kernels.ptr(r))
        return r

    def step(self, x, e, F, Fy, dt: float, loads=None) -> None:
        """One Newmark step with the loads acting at the end of the step (held over it); `loads`:
        their point_loads if already computed (validated). After a prediction from this state
        the loads are added to its free solution through the K_eff^-1 columns it cached (the
        same sum as the compliance), otherwise one solve."""
        el, dofs, w = self.point_loads(x, e, F, Fy) if loads is None else loads
        fac = self._newmark(dt)
        nm, free = self._nm, self._free
        predicted = self._free_fresh() and all(int(j) in self._cols for j in el)
        if predicted and self._lib is not None:  # superposition and update in one pass
            cols = [self._cols[int(j)] for j in el]
            nl = len(cols)
            Z = (ctypes.c_void_p * max(nl, 1))(*[c[1] for c in cols])
            lo = np.array([c[2] for c in cols], dtype=np.int64)
            hi = np.array([c[3] for c in cols], dtype=np.int64)
            wc = np.ascontiguousarray(w, dtype=float)
            u1, X1 = np.empty(self.n_dof), np.empty((3, self.n_dof))
            ptr = lateral_kernels.ptr
            self._lib.lat_superpose_step(self.n_dof, nl, Z, ptr(lo), ptr(hi), ptr(wc),
                                         ptr(free["u"]), self._x_ptr(), ptr(nm.T), ptr(nm.G),
                                         ptr(u1), ptr(X1))
        else:
            if predicted:
                u1 = free["u"].copy()
                for j, wj in zip(el, w):
                    u1 += self._cols[int(j)][0] @ wj
            else:
                u1 = fac.solve(self._free_rhs() + self.load_vector(
                    x, e, F, Fy, (el, dofs, w)))
            X1 = nm.T @ self._X
            X1 += nm.G[:, None] * u1
        self._X = X1
        self._gen = next(GENERATION)

    def predict(self, x, dt: float) -> dict:
        """The next step at rail points x [m] without loads, and its compliances: free "y",
        "vy" (running surface), "roll", "vroll", and the (m, m) matrices "aa", "ap", "pa", "pp":
        e.g. ap[k, j] = d y_head_k / d M_j (a unit moment about x at point j) [m/N.m], aa[k, j] =
        d y_head_k / d Fy_j [m/N] (Fy at the running surface), pp in [rad/N.m]."""
        free = self._free_solution(dt)
        x = np.asarray(x, dtype=float).ravel()
        on = np.isfinite(x) & (x >= 0) & (x <= self.length)
        el, dofs, a, p, _ = self.weights(x)
        W = np.stack([a, p]) * on[None, :, None]  # (2, m, 6): running surface y, roll
        nm = self._nm
        if self._lib is not None:
            return self._predict_compiled(el, dofs, W, free["u"])
        U = self._X[:, dofs]  # (3, m, 6): the state at the points' DOFs
        u1 = free["u"][dofs]
        v1 = np.tensordot(nm.T[1], U, 1) + nm.G[1] * u1
        (y, roll), (vy, vroll) = (W * u1).sum(2), (W * v1).sum(2)
        out = {"y": y, "vy": vy, "roll": roll, "vroll": vroll}
        m = x.size
        C = np.zeros((2, m, m, 2))  # [output y|roll, point k, load j, input Fy|M]
        loaded = np.flatnonzero(W.any((0, 2)))
        if loaded.size:
            rows = dofs.ravel()  # only the rows of K_eff^-1 at the points' DOFs are needed
            Z = np.stack([self._element_columns(int(el[j]))[0][rows] for j in loaded])
            L = np.einsum("lrk,qlk->rlq", Z, W[:, loaded]).reshape(m, 6, loaded.size, 2)
            C[:, :, loaded] = np.einsum("qmk,mklr->qmlr", W, L)
        out.update(aa=C[0, :, :, 0], ap=C[0, :, :, 1], pa=C[1, :, :, 0], pp=C[1, :, :, 1])
        return out

    def _predict_compiled(self, el, dofs, W, u1) -> dict:
        """predict's free response and compliances in one kernel call (lateral_kernels.py)."""
        m = el.size
        free, C = np.empty((4, m)), np.empty((2, m, m, 2))
        args, _keep = self._kernel_args(el, dofs, W, u1)
        self._lib.lat_predict(*args, lateral_kernels.ptr(free), lateral_kernels.ptr(C))
        return {"y": free[0], "roll": free[1], "vy": free[2], "vroll": free[3],
                "aa": C[0, :, :, 0], "ap": C[0, :, :, 1], "pa": C[1, :, :, 0], "pp": C[1, :, :, 1]}

    def _kernel_args(self, el, dofs, W, u1) -> tuple:
        """lat_predict's leading arguments (m, n, W, dofs, u1, X, Tv, gv, Z) and the arrays
        they point into (to keep alive over the call)."""
        m = el.size
        loaded = W.any((0, 2)).tolist()
        Z = (ctypes.c_void_p * m)(*[self._element_columns(j)[1] if on else None
                                    for j, on in zip(el.tolist(), loaded)])
        W = np.ascontiguousarray(W)
        dofs = np.ascontiguousarray(dofs, dtype=np.int64)
        nm, ptr = self._nm, lateral_kernels.ptr
        return ((m, self.n_dof, ptr(W), ptr(dofs), ptr(u1), self._x_ptr(), self._tv_ptr(),
                 float(nm.G[1]), Z), (W, dofs))

    def _tv_ptr(self) -> int:
        """Address of row v of the current Newmark update T (contiguous), made once per step
        size: the kernels' v1 = Tv . X + gv u1."""
        nm = self._nm
        if self._tv is None or self._tv[0] is not nm:
            Tv = np.ascontiguousarray(nm.T[1])
            self._tv = (nm, Tv, lateral_kernels.ptr(Tv))
        return self._tv[2]

    def predict_kernel_args(self, x, dt: float):
        """For lateral_kernels.rail3d_predict: the lat_predict arguments at rail points x [m]
        (the free solution of the next step of dt [s] made if needed), the Hermite functions
        N (m, 4) and elements of the points, and the arrays to keep alive; None without the
        kernels."""
        if self._lib is None:
            return None
        free = self._free_solution(dt)
        x = np.asarray(x, dtype=float).ravel()
        on = np.isfinite(x) & (x >= 0) & (x <= self.length)
        el, dofs, a, p, N = self.weights(x)
        W = np.stack([a, p]) * on[None, :, None]
        args, keep = self._kernel_args(el, dofs, W, free["u"])
        return args, N, el, keep

    def _element_columns(self, e: int) -> tuple:
        """K_eff^-1 columns (n_dof, 6, column-major) of the DOFs of rail element e, their
        address, and the rows [lo, hi) outside which they are below 1e-20 of their largest
        entry (round-off: the solve's own error is 1e-16 of the solution) (LRU cache per dt)."""
        cols = self._cols
        if e in cols:
            cols.move_to_end(e)
            return cols[e]
        B = np.zeros((self.n_dof, 6))
        B[self._el_dofs[e], np.arange(6)] = self._el_mask[e]
        Z = np.asfortranarray(self._factor.solve(B))
        big = np.flatnonzero(np.abs(Z).max(1) > 1e-20 * np.abs(Z).max()) if Z.any() else []
        lo, hi = (int(big[0]), int(big[-1]) + 1) if len(big) else (0, 0)
        cols[e] = (Z, lateral_kernels.ptr(Z), lo, hi)
        if len(cols) > 256:
            cols.popitem(last=False)
        return cols[e]

    # ------------------------------------------------------------------ state (NewmarkState: u, v, a, state_id)
    def get_state(self) -> dict:
        """Copies of u, v, a and the state's identity (bit-exact round trip with set_state)."""
        return {"u": self.u.copy(), "v": self.v.copy(), "a": self.a.copy(), "gen": self._gen}

    def set_state(self, state: dict) -> None:
        self._X = state_array(state, self.n_dof, "state.lateral.")
        gen = state.get("gen", -1)
        self._gen = tuple(gen) if isinstance(gen, list) else gen
