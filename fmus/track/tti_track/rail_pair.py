"""The compiled path of the two-rail track: both rails' prediction, step and outputs in one
kernel call each (pair_kernels.py) instead of four models' passes (model3d.Rail3D).

It drives the rails' own models (TrackModel, LateralRail): their states, free solutions and
K_eff^-1 columns are theirs, so the per-rail path can take over at any call and the answers
are the same bits (the same C functions). What it adds:
- the free solutions of both rails' next step in one banded solve of two right-hand sides
  per model kind, when the rails' matrices are equal (one layout per rail: always, but it is
  checked; else each rail's own solve);
- per model kind one table of column addresses per element (shared by the rails when their
  matrices are equal), so the kernels find the columns without a Python lookup per point.

`RailPair.make(rails)` is None where the path does not apply (no compiler, Timoshenko rail,
tensionless supports, a moving window, pinned ends that settle, an as-built reference): the
per-rail path answers then. A call answers None (step: False) where the per-rail path must
(a repeated step, a bad input it names, a column the lateral step would not superpose).
"""
from __future__ import annotations

import numpy as np

from . import pair_kernels
from .newmark import GENERATION

_MAX_HELD = 256  # columns per table (as the models' own caches): ~90 kB each on 200 m of slab


class _Columns:
    """Per element of one model kind: the address of its K_eff^-1 columns (0: not computed)
    and the rows [lo, hi) where they matter; computed and cached by `model` (the arrays are
    held here too, so an address stays valid when the model's cache drops them)."""

    def __init__(self, model, kind: int):
        self.model, self.kind = model, kind
        n_el = model.n_el
        self.col, self.lo, self.hi = (np.zeros(n_el, np.int64) for _ in range(3))
        self.ptrs = tuple(pair_kernels.ptr(a) for a in (self.col, self.lo, self.hi))
        self.held: dict = {}
        self.factor = None

    def follow_factor(self) -> None:
        """Forget every column when the model's factorization changed (a new step size)."""
        fac = self.model._factor
        if fac is not self.factor:
            self.col[:] = 0
            self.held.clear()
            self.factor = fac

    def add(self, e: int) -> None:
        if len(self.held) >= _MAX_HELD:
            self.col[:] = 0
            self.held.clear()
        m = self.model
        if self.kind == 0:
            Z = m._element_inverse(e)
            addr, lo, hi = m._element_inverse_ptr(e)
        else:
            Z, addr, lo, hi = m._element_columns(e)
        self.held[e] = Z
        self.col[e], self.lo[e], self.hi[e] = addr, lo, hi


def _same_matrices(a, b) -> bool:
    return all((p != q).nnz == 0 and p.shape == q.shape for p, q in
               ((a.K, b.K), (a.C, b.C), (a.M, b.M)))


class RailPair:
    """Prediction, step and response of the two rails `rails` (model3d.Rail3D) through
    pair_kernels (see the module docstring)."""

    @classmethod
    def make(cls, rails):
        """The pair, or None where the compiled path does not apply."""
        if pair_kernels.LIB is None:
            return None
        for r in rails:
            v, lat = r.vertical, r.lateral
            if (v._lib is None or lat._lib is None or r._v_phi.any() or v._active is not None
                    or v._has_u_fixed or v._reference() is not None or v._window is not None):
                return None
        return cls(rails)

    def __init__(self, rails):
        self.rails = rails
        self.lib = pair_kernels.LIB
        v0, l0 = rails[0].vertical, rails[0].lateral
        self.shared = [all(_same_matrices(r.vertical, v0) and r.vertical.layout.newmark
                           == v0.layout.newmark
                           and np.array_equal(r.vertical._f_const, v0._f_const) for r in rails),
                       all(_same_matrices(r.lateral, l0) and (r.lateral.gamma, r.lateral.beta)
                           == (l0.gamma, l0.beta) for r in rails)]
        # Equal matrices: the rails' models share their caches of K_eff^-1 columns too (the
        # same numbers; a per-rail step of the right rail finds the columns the left computed)
        for r in rails[1:]:
            if self.shared[0]:
                r.vertical._inverse_cache = v0._inverse_cache
            if self.shared[1]:
                r.lateral._cols = l0._cols
        tables = []
        for r in rails:
            tables.append([tables[0][k] if tables and self.shared[k] else _Columns(m, k)
                           for k, m in enumerate((r.vertical, r.lateral))])
        self.tables = tables
        self._all_tables = list({id(t): t for row in tables for t in row}.values())
        self.structs = (pair_kernels.Rail * len(rails))()
        self._keep = []
        for s, r in enumerate(rails):
            st, v, lat = self.structs[s], r.vertical, r.lateral
            for sm, model, mesh, mask, tab in ((st.v, v, v._mesh_p[:3], v._mesh_p[3], tables[s][0]),
                                               (st.l, lat, lat._mesh_p[:3], None, tables[s][1])):
                sm.n, sm.n_el, sm.length = model.n_dof, model.n_el, model.length
                sm.xn, sm.le, sm.table = mesh
                sm.mask = mask
                sm.el_dofs = (v._mesh_p[4] if model is v else lat._mesh_p[3])
                sm.col, sm.lo, sm.hi = tab.ptrs
            v_el = np.ascontiguousarray(r._v_el, dtype=np.int64)
            self._keep.append(v_el)
            st.v_el = pair_kernels.ptr(v_el)
        self._nm = [None] * len(rails)   # the lateral Newmark coefficients the structs hold
        self._one_factor = {}            # (kind, factors) -> the rails' factors are equal
        self._scratch_m = -1

    # ------------------------------------------------------------------ shared parts
    def _usable(self) -> bool:
        return all(r.vertical._window is None for r in self.rails)

    def _factor_shared(self, kind: int, models) -> bool:
        """Both rails' factors are the same numbers (equal matrices: dpbtrf is deterministic;
        checked once per pair of factorizations) and banded with the kernels."""
        facs = [m._factor for m in models]
        key = (kind, *map(id, facs))
        if key not in self._one_factor:
            same = (self.shared[kind] and all(getattr(f, "_lib", None) is not None for f in facs)
                    and all(f.kd == facs[0].kd and np.array_equal(f.c, facs[0].c) for f in facs))
            # (the factors are held with the answer: their ids stay theirs)
            self._one_factor = {k: v for k, v in self._one_factor.items() if k[0] != kind}
            self._one_factor[key] = (same, facs)
        return self._one_factor[key][0]

    def _free_solutions(self) -> None:
        """The free solution of the next step of every model (kept by the model): both rails'
        in one kernel call where their matrices and factors are equal, else each its own."""
        ptr = pair_kernels.ptr
        for kind in (0, 1):
            models = [(r.vertical, r.lateral)[kind] for r in self.rails]
            stale = [m for m in models if not m._free_fresh()]
            if not stale:
                continue
            if len(stale) == 2 and self._factor_shared(kind, models):
                a, b = stale
                n, fac = a.n_dof, a._factor
                if kind == 0:
                    csr, S, f, Xa, Xb = a._mc_args, a._S_ptr, a._f_ptr, a._x_ptr(), b._x_ptr()
                else:
                    csr, S, f = a._mc, ptr(a._nm.S), None
                    Xa, Xb = a._x_ptr(), b._x_ptr()
                nms = [m._newmark_c if kind == 0 else m._nm for m in stale]
                if csr is not None and nms[0].dt == nms[1].dt:  # (and gamma, beta: `shared`)
                    buf = np.empty(10 * n)  # scratch (4n), rhs (n, 2), work (n, 2), u_a, u_b
                    p = ptr(buf)
                    self.lib.free_pair(n, *csr, S, Xa, Xb, f, fac.kd, *fac._args[2:], p,
                                       p + 32 * n, p + 48 * n, p + 64 * n, p + 72 * n)
                    r = buf[4 * n:6 * n].reshape(n, 2)
                    a._keep_free(buf[8 * n:9 * n], r[:, 0])
                    b._keep_free(buf[9 * n:], r[:, 1])
                    continue
            for m in stale:
                r = m._free_rhs()
                m._keep_free(m._factor.solve(r), r)

    def _bind_state(self) -> None:
        """The states, free solutions and Newmark coefficients into the structs."""
        ptr = pair_kernels.ptr
        for s, r in enumerate(self.rails):
            st, v, lat = self.structs[s], r.vertical, r.lateral
            st.v.X, st.v.u_free = v._x_ptr(), v._free["u_ptr"]
            st.v.T, st.v.G = v._nm_ptrs
            st.l.X, st.l.u_free = lat._x_ptr(), lat._free["u_ptr"]
            nm = lat._nm
            if self._nm[s] is not nm:
                st.l.T, st.l.G, st.Tv, st.gv = ptr(nm.T), ptr(nm.G), lat._tv_ptr(), float(nm.G[1])
                self._nm[s] = nm

    def _scratch(self, m: int) -> None:
        if self._scratch_m < m:  # (grown only: the prediction reads fewer slots than a step)
            self._miss = np.empty(3 * 2 * len(self.rails) * max(m, 1), np.int64)
            self._nmiss = np.zeros(2, np.int64)  # (count, status)
            self._pmiss, self._pn = pair_kernels.ptr(self._miss), pair_kernels.ptr(self._nmiss)
            self._scratch_m = m

    def _add_missing(self) -> bool:
        """Compute the columns the last kernel call missed; False if it ran out of memory."""
        k = int(self._nmiss[0])
        if k < 0:
            return False
        for s, kind, e in self._miss[:3 * k].reshape(k, 3).tolist():
            self.tables[s][kind].add(e)
        return True

    # ------------------------------------------------------------------ the jobs
    def predict(self, x, e, dt: float):
        """(out_f (4, 2, m), out_c (4, 2, m, m)) in model3d's FREE and COMPLIANCES order, or
        None (the per-rail path answers)."""
        if not self._usable():
            return None
        for r in self.rails:  # (ParameterError for a bad dt, as the per-rail path)
            r.vertical._newmark(dt)
            r.lateral._newmark(dt)
        for t in self._all_tables:
            t.follow_factor()
        self._free_solutions()
        self._bind_state()
        x, e = np.ascontiguousarray(x), np.ascontiguousarray(e)
        nr, m = x.shape
        self._scratch(m)
        out_f, out_c = np.empty((4, nr, m)), np.empty((4, nr, m, m))
        ptr = pair_kernels.ptr
        args = (self.structs, nr, m, ptr(x), ptr(e), *self._a145(), ptr(out_f), ptr(out_c),
                self._pmiss, self._pn)
        for _ in range(3):  # (a second call finds every column)
            self.lib.pair_predict(*args)
            if not self._nmiss[0]:
                return out_f, out_c
            if not self._add_missing():
                break
        return None

    def _a145(self):
        nm = self.rails[0].lateral._nm  # (the vertical rails' coefficients: the same gamma, beta, dt)
        return nm.a1, float(nm.S[1, 1]), float(nm.S[1, 2])

    def step(self, x, e, F, Fy, dt: float) -> bool:
        """One step of both rails with the loads superposed on the prediction's free solutions;
        False (nothing changed) where the per-rail path must do it."""
        if not self._usable() or not (x.shape == e.shape == F.shape == Fy.shape):
            return False
        for r in self.rails:
            lat = r.lateral
            nm = lat._nm  # (a step size equal to the factorization's up to round-off: its own)
            if not (r.vertical._superposable(dt) and nm is not None
                    and (dt == nm.dt or nm.same_step(dt)) and lat._free_fresh()):
                return False
        for t in self._all_tables:
            t.follow_factor()
        self._bind_state()
        x, e, F, Fy = (np.ascontiguousarray(a) for a in (x, e, F, Fy))
        nr, m = x.shape
        self._scratch(m)
        nv, nl = self.rails[0].vertical.n_dof, self.rails[0].lateral.n_dof
        vb, lb = np.empty((nr, 4 * nv)), np.empty((nr, 4 * nl))
        ptr = pair_kernels.ptr
        st = self._nmiss[1:]
        self.lib.pair_step(self.structs, nr, m, ptr(x), ptr(e), ptr(F), ptr(Fy), ptr(vb), ptr(lb),
                           self._pmiss, self._pn, self._pn + 8)
        if st[0]:  # a bad load or a column the per-rail step computes on its own
            return False
        for s, r in enumerate(self.rails):
            r.vertical._commit_step(x[s], F[s], dt, vb[s, nv:].reshape(3, nv), vb[s, :nv])
            r.lateral._X = lb[s, nl:].reshape(3, nl)
            r.lateral._gen = next(GENERATION)
        return True

    def response(self, x, e) -> np.ndarray | None:
        """(6, 2, m) in model3d's OUTPUTS order, or None (the per-rail path answers)."""
        if not self._usable():
            return None
        ptr = pair_kernels.ptr
        for s, r in enumerate(self.rails):
            st = self.structs[s]
            st.v.X, st.l.X = r.vertical._x_ptr(), r.lateral._x_ptr()
        x, e = np.ascontiguousarray(x), np.ascontiguousarray(e)
        nr, m = x.shape
        out = np.empty((6, nr, m))
        self._scratch(m)
        self.lib.pair_response(self.structs, nr, m, ptr(x), ptr(e), ptr(out), self._pn + 8)
        return None if self._nmiss[1] else out
