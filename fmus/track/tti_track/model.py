"""The assembled track of one rail: rail beam on fasteners over the substructures of a layout,
with Newmark's method, a static (nonlinear) initial state and outputs at points.

Sign convention: displacements z positive DOWNWARD, rotations theta = dz/dx, x along the track.
Without gravity (the classic presets) z is measured from the loaded-by-own-weight position, so
only wheel loads appear; with `gravity` on, from the weightless geometry, and the self-weight
and the settlement of the ground are constant loads in the static state and in every step.
Everything is per rail. This module is plain numpy/scipy: it knows nothing about FMI.
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from tti_errors import ParameterError

from .assembly import KINDS as DOF_KINDS, Assembler
from .beam import beam_stiffness, line_matrix, shape_coefficients, shape_dd
from .layout import GRAVITY, Layout, parse_layout
from . import kernels
from .monitors import MonitorPlan
from .newmark import GENERATION, Newmark, NewmarkState, state_array
from .params import TrackParams, validate
from .rail import rail_mesh
from .solvers import SOLVERS
from .substructures.base import Context, Support, beam_elements
from .tensionless import ActiveSet
from .window import Window

_Z, _R, _X = (DOF_KINDS.index(k) for k in ("z", "r", "x"))


class TrackModel(NewmarkState):
    """Assembled track: sparse M, C, K over the free DOFs (band order) and the Newmark state.

    `spec`: a TrackParams (one classic preset), a Layout, or a layout as dict / JSON text.
    Attributes: n_dof (free DOFs), x_nodes (rail node positions [m]), rail_dofs ((nodes, 2) free
    DOF index of z and theta per rail node, -1 where pinned), length [m], x_fasteners [m],
    bandwidth (half bandwidth of K), solver ('banded'|'splu'), sections (the layout's).
    State: u [m|rad], v [m/s|rad/s], a [m/s2|rad/s2] over the free DOFs.
    `compiled`: use the C kernels (kernels.py) where they could be built; False: numpy only
    (the same answers to round-off).
    """

    def __init__(self, spec, solver: str = "banded", compiled: bool = True):
        if isinstance(spec, TrackParams):
            validate(spec)
            self.params = spec
            layout = Layout.from_params(spec)
        elif isinstance(spec, Layout):
            self.params, layout = None, spec
        else:
            self.params, layout = None, parse_layout(spec)
        if solver not in SOLVERS:
            raise ParameterError("solver", solver, f"must be one of {', '.join(SOLVERS)}")
        self.layout, self.solver = layout, solver
        self.sections = layout.sections
        self.length = layout.length
        mesh = rail_mesh(layout.sections)
        self.x_nodes, self.x_fasteners = mesh.x_nodes, mesh.x_fasteners
        self.n_el = mesh.le.size
        rp = layout.rail
        EI = rp.E * rp.I
        self._le = mesh.le
        self._phi = np.zeros(self.n_el) if not rp.shear else 12.0 * EI / (rp.shear * mesh.le**2)

        asm = Assembler()
        rail = asm.beam_dofs(self.x_nodes, 0)
        el = beam_elements(rail)
        # equal elements share their matrices (one uniform section: a single group)
        groups = np.unique(np.round(mesh.le, 12), return_inverse=True)[1]
        for g in range(groups.max() + 1):
            sel = np.flatnonzero(groups == g)
            le, phi = mesh.le[sel[0]], self._phi[sel[0]]
            asm.add("K", el[sel], beam_stiffness(EI, le, phi)[0])
            asm.add("M", el[sel], line_matrix(rp.mass, le, phi)[0])
        self._shape_c = np.stack([shape_coefficients(le, ph) for le, ph in zip(mesh.le, self._phi)])

        rail_at_fastener = rail[mesh.fastener_node, 0]
        self.supports: list[Support] = []
        below = []
        for i, sec in enumerate(layout.sections):
            secs = layout.sections
            ctx = Context(asm, sec, mesh.x_fasteners[mesh.fastener_section == i],
                          secs[i - 1] if i > 0 else None, secs[i + 1] if i + 1 < len(secs) else None)
            sup = sec.substructure.build(ctx)
            self.supports.append(sup)
            below.append(np.asarray(sup.below, dtype=int))
        below = np.concatenate(below)
        sec_of = mesh.fastener_section
        self._kf = np.array([layout.sections[i].fastener.stiffness for i in sec_of])
        self._cf = np.array([layout.sections[i].fastener.damping for i in sec_of])
        grounded = below < 0
        for mask, b in ((grounded, None), (~grounded, below)):
            if mask.any():
                asm.spring("K", rail_at_fastener[mask], None if b is None else b[mask], self._kf[mask])
                asm.spring("C", rail_at_fastener[mask], None if b is None else b[mask], self._cf[mask])
        for left, right in zip(self.supports, self.supports[1:]):
            a, b = left.ends.get("right", {}), right.ends.get("left", {})
            common = [k for k in a if k in b]
            if common:
                asm.tie(np.array([a[k] for k in common]), np.array([b[k] for k in common]))
        rail_ends = np.array([rail[0, 0], rail[-1, 0]])
        self._number(asm, rail_ends)
        self._assemble(asm)

        self.rail_dofs = self._raw_to_free[rail]  # (nodes, 2) free index of (z, theta); -1 = pinned
        el_free = self._raw_to_free[el]
        self._el_mask = (el_free >= 0).astype(float)
        self._el_dofs = np.where(el_free >= 0, el_free, 0)
        self._rail_raw = rail
        self._lib = kernels.LIB if compiled else None
        self._bind_kernels()
        self._below = below
        self._fastener_nodes = mesh.fastener_node
        self._raw_x = asm.x
        self._open = np.zeros(self._active.m if self._active else 0, dtype=bool)
        self._fresh_state()
        self._window = None  # the moving window (window.py), None: the whole line is integrated

    def _bind_kernels(self) -> None:
        """The arrays the C kernels read (mesh, [M C] in CSR), kept alive here with their
        addresses."""
        if self._lib is None:
            return
        self._mesh_c = [np.ascontiguousarray(a, dtype=t) for a, t in (
            (self.x_nodes, float), (self._le, float), (self._shape_c, float),
            (self._el_mask, float), (self._el_dofs, np.int64))]
        self._mesh_p = [kernels.ptr(a) for a in self._mesh_c]
        MC = self._MC
        self._mc_args = None
        if MC.nnz < 2**31 and MC.has_sorted_indices:  # [M C] in CSR with 32-bit indices
            self._mc_c = [np.ascontiguousarray(a, dtype=t) for a, t in (
                (MC.indptr, np.int32), (MC.indices, np.int32), (MC.data, float))]
            self._mc_args = tuple(kernels.ptr(a) for a in self._mc_c)
            self._mc_w = np.empty(2 * self.n_dof)
            self._mc_w_ptr = kernels.ptr(self._mc_w)
            self._f_ptr = kernels.ptr(self._f_const) if self._has_f_const else None

    def _fresh_state(self) -> None:
        """Zero state, no factorization or cached solution yet."""
        self._X = np.zeros((3, self.n_dof))  # state [u; v; a]
        self._newmark_c: Newmark | None = None
        self._factor = None
        self._static_factor = None
        self._mass_factor = None
        self._inverse_cache: dict = {}
        self._monitor_plan = None
        self._free = None  # the free (unloaded) solution of the next step, from predict()
        # Re-step by superposition (see step): which state the last step started from, and its result.
        self._gen = next(GENERATION)
        self._last = None

    # ----------------------------------------------------------------------- numbering
    def _number(self, asm: Assembler, rail_ends: np.ndarray) -> None:
        """Ties merged, fixed DOFs removed, the rest ordered by x (layer rank as tie-break)."""
        n = asm.n
        parent = np.arange(n)

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for a, b in asm.ties:
            for i, j in zip(a, b):
                ri, rj = find(i), find(j)
                if ri != rj:
                    parent[rj] = ri
        rep = np.array([find(i) for i in range(n)]) if asm.ties else parent
        fixed = np.concatenate([rail_ends] + [rep[f] for f in asm.fixed]) if asm.fixed else rail_ends
        fixed = np.unique(rep[fixed])
        x_all, rank_all, kind_all = asm.x, asm.rank, asm.kind
        is_rep = rep == np.arange(n)
        keep = is_rep.copy()
        keep[fixed] = False
        cand = np.flatnonzero(keep)
        # x to 1 nm: DOFs of different layers at one position compare equal despite round-off
        order = cand[np.lexsort((cand, rank_all[cand], np.round(x_all[cand], 9)))]
        self.n_dof = order.size
        # free DOFs first, then the fixed ones: one matrix gives the free and the coupling blocks
        ext = np.full(n, -1)
        ext[order] = np.arange(order.size)
        ext[fixed] = order.size + np.arange(fixed.size)
        ext = ext[rep]
        self._ext = ext
        raw_to_free = np.where(ext < self.n_dof, ext, -1)
        self._raw_to_free = raw_to_free
        self._fixed_raw = fixed
        self._fixed_is_rail_end = np.isin(fixed, rep[rail_ends])
        self._dof_x = np.concatenate([x_all[order], x_all[fixed]])
        self._dof_kind = np.concatenate([kind_all[order], kind_all[fixed]])

    def _assemble(self, asm: Assembler) -> None:
        nf, n_ext = self.n_dof, self.n_dof + self._fixed_raw.size
        full = {w: asm.matrix(w, n_ext, self._ext) for w in ("K", "C", "M", "Kg", "Cg")}

        def ff(A):
            return A[:nf, :nf].tocsr()

        self.K, self.C, self.M = ff(full["K"]), ff(full["C"]), ff(full["M"])
        self._Kg, self._Cg = ff(full["Kg"]), ff(full["Cg"])
        self._coupling = {w: full[w][nf:, :nf].tocsr() for w in ("K", "C", "M")}  # fixed x free
        self._coupling["Kc"] = full["K"][nf:, nf:].tocsr()                      # fixed x fixed
        self._K_fixed = full["K"][:nf, nf:].tocsr()                             # free x fixed
        self._t = (self._dof_kind[:nf] == _Z).astype(float)
        self.bandwidth = int(np.abs(self.K.tocoo().row - self.K.tocoo().col).max()) if self.K.nnz else 0
        self._MC = sp.hstack([self.M, self.C]).tocsr()  # one matvec per step for M*w1 + C*w2
        self._active = self._tensionless(asm)
        self._f_const, self._u_fixed = self._constant_loads(full["M"], asm)
        self._has_f_const, self._has_u_fixed = bool(self._f_const.any()), bool(self._u_fixed.any())

    def _tensionless(self, asm: Assembler) -> ActiveSet | None:
        parts = asm.tensionless_parts
        if not parts:
            return None
        cat = {k: np.concatenate([getattr(p, k) for p in parts])
               for k in ("a", "b", "k", "c", "gap", "x", "surface")}
        where = [w for p in parts for w in p.where]
        a = self._raw_to_free[cat["a"]]
        b = np.where(cat["b"] >= 0, self._raw_to_free[np.maximum(cat["b"], 0)], -1)
        if (a < 0).any():
            raise ParameterError("tensionless", "fixed upper DOF", "a tensionless support must hang "
                                 "from a free DOF")
        self._tl_grounded_raw = cat["b"] < 0
        return ActiveSet(a, b, cat["k"], cat["c"], cat["gap"], cat["x"], where, cat["surface"])

    def _constant_loads(self, M_full, asm):
        """Self-weight and settlement as constant loads on the free DOFs; prescribed displacements
        of the fixed DOFs. Zero (and skipped) for the classic presets.

        Kept in parts for the as-built reference (`_reference`): the self-weight alone (with the
        supports' own gaps) and the settlement (and the gaps it opens)."""
        nf = self.n_dof
        f_weight = np.zeros(nf)
        f_settle = np.zeros(nf)
        u_fixed = np.zeros(self._fixed_raw.size)
        self._s_free = np.zeros(nf)  # the settled ground under the free DOFs (for the ground force)
        lay = self.layout
        act = self._active
        self._f_fixed = np.zeros(self._fixed_raw.size)  # constant loads straight onto supports
        if lay.gravity:
            t_all = (self._dof_kind == _Z).astype(float)
            f_weight += GRAVITY * (M_full[:nf] @ t_all)
            self._f_fixed = GRAVITY * (M_full[nf:] @ t_all)
            for dofs, load in asm.dead_loads:  # the loads that come with the self-weight
                ext = self._ext[dofs]
                free = ext < nf
                np.add.at(f_weight, ext[free], load[free])
                np.add.at(self._f_fixed, ext[~free] - nf, load[~free])
        gap0 = None if act is None else act.gap.copy()
        st = lay.settlement
        if st is not None:
            s_all = np.where(self._dof_kind == _Z, st(self._dof_x),
                             np.where(self._dof_kind == _R, st.slope(self._dof_x), 0.0))
            if st.at == "base":
                u_fixed = s_all[nf:]
                self._s_free = s_all[:nf]
                f_settle += self._Kg @ s_all[:nf] - self._K_fixed @ u_fixed
                if act is not None:  # tensionless ground springs: the settlement is a gap
                    grounded = act.b < 0
                    s_a = st(act.x)
                    f_settle -= np.bincount(act.a[grounded], (act.k * s_a)[grounded], minlength=nf)
                    act.gap = act.gap + np.where(grounded, s_a, 0.0)
            else:
                # "surface": the tensionless supports on the subgrade surface get the settlement
                # as a gap; the ground itself stays
                if act is None or not act.surface.any():
                    raise ParameterError("settlement.at", "surface", "needs tensionless supports on "
                                         "the subgrade surface (a section whose track structure "
                                         "rests on the subgrade through a tensionless interface)")
                act.gap = act.gap + np.where(act.surface, st(act.x), 0.0)
        f = f_weight + f_settle
        if act is not None:
            f += act.gap_load(nf)
        self._reference_loads = (f_weight, gap0)
        self._u_ref = None  # the as-built state, computed when first needed
        return f, u_fixed

    def _reference(self) -> np.ndarray | None:
        """The as-built state with gravity: the structure under its self-weight alone (no
        settlement, no wheel loads; the supports with their own gaps). Displacement outputs are
        measured from it: the track is laid and adjusted on the structure deformed by its own
        weight, so the self-weight shows in stresses, preloads and forces, not in the rail's
        geometry. None without gravity (z from the weight-loaded state, as the presets) or with
        z_from = "weightless" (z from the weightless geometry)."""
        if not self.layout.gravity or self.layout.z_from == "weightless":
            return None
        if self._u_ref is None:
            f_weight, gap0 = self._reference_loads
            fac = self._static_factor_of()
            act = self._active
            if act is None:
                self._u_ref = fac.solve(f_weight)
            else:
                settled, act.gap = act.gap, gap0
                try:
                    rhs = f_weight + act.gap_load(self.n_dof)
                    self._u_ref, _ = act.solve(fac, fac.solve(rhs), act.k, None,
                                               np.zeros(act.m, bool), rhs)
                finally:
                    act.gap = settled
        return self._u_ref

    # ----------------------------------------------------------------------- loads and interpolation
    def _locate(self, x, checked=False):
        """Element index and local coordinate xi of rail points x (clipped onto the track unless
        `checked`: already validated finite and on the track)."""
        x = np.asarray(x, dtype=float).ravel()
        if not checked:
            x = np.clip(np.where(np.isfinite(x), x, 0.0), 0.0, self.length)
        e = np.searchsorted(self.x_nodes, x, side="right") - 1
        np.clip(e, 0, self.n_el - 1, out=e)
        return e, (x - self.x_nodes[e]) / self._le[e]

    def _hermite(self, x, checked=False):
        """Element (m,), free DOFs (m, 4) and Hermite weights (m, 4) of rail points x (zero weight
        on pinned DOFs); clipped onto the track unless `checked`, as _locate."""
        if self._lib is not None:
            m = np.size(x)
            ws = self._hermite_scratch(np.ravel(x), 0 if checked else 1)
            return ws.e[:m].copy(), ws.dofs[:m].copy(), ws.N[:m].copy()
        e, xi = self._locate(x, checked)
        N = np.einsum("mi,mij->mj", np.vander(xi, 4, increasing=True), self._shape_c[e])
        N *= self._el_mask[e]
        return e, self._el_dofs[e], N

    def _scratch(self, m: int) -> kernels.Scratch:
        """The kernels' buffers for m points (grown when needed)."""
        ws = self.__dict__.get("_ws")
        if ws is None or ws.m < m:
            ws = self._ws = kernels.Scratch(max(m, 8))
        return ws

    def _hermite_scratch(self, x, clip: int) -> kernels.Scratch:
        """The scratch with the hermite kernel's elements, DOFs and weights of points x (1-D)
        in its first x.size rows; clip as the kernel's (0 checked, 1 clipped, 2 zero off the
        track)."""
        m = x.size
        ws = self._scratch(m)
        ws.x[:m] = x
        self._lib.hermite(m, ws.px, clip, self.length, self.n_el, *self._mesh_p, ws.pe, ws.pdofs,
                          ws.pN)
        return ws

    def _loaded(self, x, F):
        """Positions and values of the non-zero loads, validated (ParameterError names the slot)."""
        x = np.asarray(x, dtype=float).ravel()
        F = np.asarray(F, dtype=float).ravel()
        if F.shape != x.shape:
            raise ParameterError("F", F.shape, f"must have the shape of x {x.shape}")
        if F.size <= 64:  # the usual case: a few slots, checked as Python floats (3x faster)
            xl, Fl = (x, F) if all(F.tolist()) else (x[idx := np.flatnonzero(F)], F[idx])
            L = self.length
            if math.isfinite(sum(Fl.tolist())) and all(0.0 <= v <= L for v in xl.tolist()):
                return xl, Fl  # (NaN fails the comparisons: the search below names it)
        idx = np.flatnonzero(F)
        xl, Fl = x[idx], F[idx]
        if not ((xl >= 0.0).all() and (xl <= self.length).all() and np.isfinite(Fl).all()):
            for j in idx:  # slow path only to name the bad slot
                if not np.isfinite(F[j]):
                    raise ParameterError(f"contact[{j + 1}].F", float(F[j]), "must be finite")
                if not 0.0 <= x[j] <= self.length:
                    raise ParameterError(f"contact[{j + 1}].x", float(x[j]),
                                         f"a load F = {F[j]:g} N must lie on the modelled track "
                                         f"[0, {self.length:g}] m")
        return xl, Fl

    def load_vector(self, x, F) -> np.ndarray:
        """Consistent nodal load vector (free DOFs) of point loads F [N] at x [m] (Hermite allocation).

        F = 0 entries are ignored whatever their x; F != 0 off the track is a ParameterError.
        """
        xl, Fl = self._loaded(x, F)
        _, dofs, N = self._hermite(xl, checked=True)
        return np.bincount(dofs.ravel(), (N * Fl[:, None]).ravel(), minlength=self.n_dof)

    def rail_response(self, x):
        """Rail displacement z [m] and velocity v [m/s] at points x [m] (same Hermite functions).

        Points off the track are clipped onto it (use F = 0 there); the pinned ends give z = 0
        (or the settlement of the ground there).
        """
        X = self._X
        if self._lib is not None:
            return self._rail_compiled(x, X)
        _, dofs, N = self._hermite(x)
        return self._rail_z(X[0], x, dofs, N), (N * X[1, dofs]).sum(1)

    def _rail_compiled(self, x, X):
        """rail_response with the kernels: weights once, z and v in one call each."""
        x = np.ascontiguousarray(x, dtype=float).ravel()
        m = x.size
        ws = self._hermite_scratch(x, 1)
        out = []
        xp = self._x_ptr() if X is self._X else kernels.ptr(np.ascontiguousarray(X))
        for row in (0, 1):  # rows u and v of the C-ordered state (3, n)
            self._lib.contact_response(m, self.n_dof, ws.pN, ws.pdofs, ws.no_Z,
                                       xp + 8 * row * self.n_dof, ws.pz, ws.pC)
            out.append(ws.z[:m].copy())
        z, v = out
        ref = self._reference()
        if self._has_u_fixed:
            z = z + self._pinned_offset(x)
        if ref is not None:
            z = z - (ws.N[:m] * ref[ws.dofs[:m]]).sum(1)
        return z, v

    def _pinned_offset(self, x) -> np.ndarray:
        """Contribution of the settled pinned rail ends to the rail z at x (Hermite weights of
        the constrained DOFs)."""
        e, xi = self._locate(x)
        N = np.einsum("mi,mij->mj", np.vander(xi, 4, increasing=True), self._shape_c[e])
        raw = self._rail_el_raw(e)
        ext = self._ext[raw] - self.n_dof
        u = np.where(ext >= 0, self._u_fixed[np.maximum(ext, 0)], 0.0)
        return (N * u).sum(1)

    def _rail_el_raw(self, e):
        r = self._rail_raw
        return np.stack([r[e, 0], r[e, 1], r[e + 1, 0], r[e + 1, 1]], -1)

    def rail_moment(self, x) -> np.ndarray:
        """Rail bending moment EI*z'' [N.m] at x (z downward, so the moment under a load is < 0)."""
        e, xi = self._locate(x)
        B = shape_dd(xi, self._le[e], self._phi[e]) * self._el_mask[e]
        p = self.layout.rail
        return p.E * p.I * (B * self.u[self._el_dofs[e]]).sum(1)

    # ----------------------------------------------------------------------- state
    # The state is one (3, n_dof) array [u; v; a] so a Newmark step is a few BLAS calls.
    # Each step makes a new state array and freezes it, so the last step's result can be kept for
    # a repeated step without a copy; u, v, a are read-only views (set_state changes a state).

    @property
    def open_supports(self) -> np.ndarray:
        """Which tensionless supports are open (lifted off) in the current state (bool)."""
        return self._open.copy()

    @property
    def tensionless_iterations(self) -> int:
        """Active-set iterations of the last solve (0 without tensionless supports)."""
        return self._active.iterations[-1] if self._active and self._active.iterations else 0

    # ----------------------------------------------------------------------- solution
    def _newmark(self, dt: float):
        nm = self._newmark_c
        if nm is not None and dt == nm.dt:  # the usual case, checked first (twice a step)
            return self._factor
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "the step size must be a finite number > 0")
        # Reuse the factorization for step sizes equal up to round-off (an FMI master computing
        # t_{n+1} - t_n in floating point jitters dt in the last bits).
        if self._newmark_c is None or not self._newmark_c.same_step(dt):
            p = self.layout.newmark
            nm = Newmark(p.gamma, p.beta, dt)
            self._factor = SOLVERS[self.solver](nm.effective(self.K, self.C, self.M),
                                                compiled=self._lib is not None)
            self._newmark_c = nm
            self._nm_ptrs = (kernels.ptr(nm.T), kernels.ptr(nm.G))  # for superpose_step
            self._S_ptr = kernels.ptr(nm.S)  # for newmark_rhs
        return self._factor

    def set_window(self, length: float | None, margin: float = 0.0) -> None:
        """Integrate only a window of `length` [m] around the loads, moving with them, with every
        load at least `margin` [m] from its ends (window.py; docs/window.md); None: the whole line.
        The state outside the window is the static state without loads. Set before the static
        start; ParameterError for a bad length or margin or a nonlinear (tensionless) track."""
        if length is None or length >= self.length:
            self._window = None
            return
        self._window = Window(self, length, margin)

    @property
    def window(self) -> tuple[float, float] | None:
        """The moving window's ends (xa, xb) [m], None without a window (or before it is placed)."""
        w = self._window
        return None if w is None or w.sub is None else (w.xa, w.xb)

    @property
    def dt(self) -> float | None:
        """Step size [s] of the cached Newmark factorization (None before the first step)."""
        w = self._window
        nm = self._newmark_c if w is None or w.sub is None else w.sub._newmark_c
        return None if nm is None else nm.dt

    def _static_factor_of(self):
        if self._static_factor is None:
            try:
                self._static_factor = SOLVERS[self.solver](self.K, compiled=self._lib is not None)
            except np.linalg.LinAlgError:
                raise ParameterError("layout", "stiffness", "the track is not supported: its "
                                     "stiffness matrix is singular (a section floats?)") from None
        return self._static_factor

    def _static(self, f: np.ndarray) -> np.ndarray:
        """K u = f (+ constant loads), exactly with the tensionless supports (active set)."""
        rhs = f + self._f_const
        u = self._static_factor_of().solve(rhs)
        if self._active is not None:
            act = self._active
            u, self._open = act.solve(self._static_factor, u, act.k, None, self._open, rhs)
        return u

    def static_solve(self, x, F, speed: float = 0.0) -> None:
        """State := static equilibrium K u = f(x, F) under loads F [N] at x [m].

        With gravity and settlement in the layout they act too, and tensionless supports are
        solved exactly (gaps that open stay open until loads close them). speed [m/s] = 0: at rest
        (v = a = 0). speed > 0: the loads move in +x at that speed and the static field moves with
        them, so v = speed * du/dx_load (central difference over +-1 mm of load position) and
        a = -M^-1 C v (equilibrium with that velocity). A run then starts without the transient
        of loads set down on a track at rest.
        """
        if not (math.isfinite(speed) and speed >= 0):
            raise ParameterError("static_start.speed", speed, "must be a finite number >= 0 [m/s]")
        if self._window is not None:
            self._window.static_solve(x, F, speed)
            return
        X = np.zeros((3, self.n_dof))
        X[0] = self._static(self.load_vector(x, F))
        if speed > 0:
            x = np.asarray(x, dtype=float)
            eps = 1e-3  # m: the static field is smooth (C1) in the load position
            open_now = self._open
            ahead = self._static(self.load_vector(x + eps, F))
            self._open = open_now
            behind = self._static(self.load_vector(x - eps, F))
            self._open = open_now
            X[1] = speed * (ahead - behind) / (2 * eps)
            if self._mass_factor is None:
                self._mass_factor = SOLVERS[self.solver](self.M, compiled=self._lib is not None)
            X[2] = self._mass_factor.solve(-self._damper_force(X[1]))
        self._X = X
        self._gen, self._last = next(GENERATION), None

    def _damper_force(self, v: np.ndarray) -> np.ndarray:
        """C v without the dampers of open tensionless supports."""
        f = self.C @ v
        if self._active is not None and self._open.any():
            act, O = self._active, np.flatnonzero(self._open)
            dv = act.compression(v)[O] * act.c[O]
            np.subtract.at(f, act.a[O], dv)
            hb = act.b[O] >= 0
            np.add.at(f, act.b[O][hb], dv[hb])
        return f

    def step(self, x, F, dt: float) -> None:
        """One Newmark step t_n -> t_n + dt with loads F [N] at x [m] acting at the END of the step
        (zero-order hold of the inputs over the step, as an FMI master delivers them).

        A step repeated from the state the previous step started from (a master iterating the
        coupling restores it with set_state), with the same dt and load positions, costs one
        superposition instead of a solve: the step is linear in the loads, so only the change of
        the loads is propagated, through the cached K_eff^-1 columns of the loaded elements
        (round-off level difference to a full solve; bit-identical when the loads are unchanged).
        With tensionless supports the all-closed trial solution is superposed and the supports are
        solved again from the open set the step started with.
        """
        if self._window is not None:
            self._window.step(x, F, dt)
            return
        fac = self._newmark(dt)
        nm, act = self._newmark_c, self._active
        x = np.asarray(x, dtype=float).ravel()
        F = np.asarray(F, dtype=float).ravel()
        X = self._X
        last = self._last
        repeat = (last is not None and last["gen"] == self._gen and last["dt"] == dt
                  and np.array_equal(last["x"], x))
        open_start = last["open_start"] if repeat else self._open
        changed = np.flatnonzero(F != last["F"]) if repeat else None
        if repeat and not changed.size:
            X1, u_star, open_end = last["X1"].copy(), last["u_star"], last["open_end"]
            r = last["rhs"]
        else:
            free = self._free
            predicted = not repeat and self._free_fresh()
            if repeat or predicted:  # superpose the (change of the) loads on a known solution
                if repeat:
                    xl, dF = self._loaded(x[changed], F[changed] - last["F"][changed])
                else:  # the loads themselves on the free solution
                    xl, dF = self._loaded(x, F)
                base = last if repeat else {"u_star": free["u"], "rhs": free["rhs"]}
                if self._lib is not None and act is None and not repeat:
                    # weights, superposition and Newmark update: two kernel calls (kernels.py)
                    u_star, X1 = self._superpose_compiled(xl, dF, base["u_star"], X)
                else:
                    e, _, N = self._hermite(xl, checked=True)
                    du = np.zeros(self.n_dof)
                    for j in range(xl.size):
                        du += self._element_inverse(int(e[j])) @ (N[j] * dF[j])
                    u_star = base["u_star"] + du
                    X1 = None
                r = None if act is None else base["rhs"] + self.load_vector(xl, dF)
            else:
                if self._lib is not None:  # (the kernel's sum: round-off from numpy's order)
                    r = self._free_rhs() + self.load_vector(x, F)
                else:
                    r = self.load_vector(x, F) + self._MC @ (nm.S @ X).ravel()
                    if self._has_f_const:
                        r += self._f_const
                u_star = fac.solve(r)
                X1 = None
            open_end = None
            if X1 is not None:  # the kernel did the Newmark update too
                pass
            elif act is None and repeat:
                X1 = last["X1"].copy()
                X1 += nm.G[:, None] * du
            else:
                u1 = u_star
                if act is not None:
                    h = act.compression(nm.S[1] @ X)  # damper history b . (a1 u + a4 v + a5 a)
                    u1, open_end = act.solve(fac, u_star, act.k + nm.a1 * act.c, h, open_start, r)
                X1 = nm.T @ X
                X1 += nm.G[:, None] * u1
        self._commit_step(x, F, dt, X1, u_star, r, open_start, open_end)

    def _commit_step(self, x, F, dt, X1, u_star, r=None, open_start=None, open_end=None) -> None:
        """The step from this state with loads F at x is X1 (its u* kept, and with tensionless
        supports its right-hand side r and open sets, for a repeated step)."""
        act = self._active
        X1.flags.writeable = False
        self._last = {"gen": self._gen, "dt": dt, "x": x.copy(), "F": F.copy(), "X1": X1,
                      "u_star": u_star, "rhs": r if act is not None else None,
                      "open_start": self._open if open_start is None else open_start,
                      "open_end": open_end}
        self._X = X1
        if act is not None:
            self._open = open_end
        self._gen = next(GENERATION)

    def _superpose_compiled(self, xl, dF, u0, X):
        """u* = u0 + K_eff^-1 (loads dF at xl) and the Newmark update X1 of it (kernels.py)."""
        m = xl.size
        ws = self._hermite_scratch(xl, 0)
        for j, e in enumerate(ws.e[:m].tolist()):
            ws.Z[j], ws.lo[j], ws.hi[j] = self._element_inverse_ptr(e)
        ws.f[:m] = dF
        # u* and X1 in one block: one address for both (the block lives as long as either)
        block = np.empty(4 * self.n_dof)
        u_star, X1 = block[:self.n_dof], block[self.n_dof:].reshape(3, self.n_dof)
        pb = kernels.ptr(block)
        u0p = self._free["u_ptr"] if u0 is self._free["u"] else kernels.ptr(u0)
        xp = self._x_ptr() if X is self._X else kernels.ptr(X)
        self._lib.superpose_step(self.n_dof, m, ws.Z, ws.plo, ws.phi, ws.pN, ws.pf, u0p, xp,
                                 *self._nm_ptrs, pb, pb + 8 * self.n_dof)
        return u_star, X1

    def _predict_compiled(self, x, u, u_ptr=None):
        """z_free at points x (off the track: the pinned end's value) and their compliance."""
        m = x.size
        ws = self._hermite_scratch(x, 2)
        for j, e in enumerate(ws.e[:m].tolist()):  # e = -1: no weight, no column
            ws.Z[j] = self._element_inverse_ptr(e)[0] if e >= 0 else None
        self._lib.contact_response(m, self.n_dof, ws.pN, ws.pdofs, ws.Z,
                                   kernels.ptr(u) if u_ptr is None else u_ptr, ws.pz, ws.pC)
        z, C = ws.z[:m].copy(), ws.C[:m * m].reshape(m, m).copy()
        ref = self._reference()
        if self._has_u_fixed or ref is not None:  # as _rail_z, from the weights just computed
            xs = np.where(np.isfinite(x) & (x >= 0) & (x <= self.length), x, 0.0)
            if self._has_u_fixed:
                z = z + self._pinned_offset(xs)
            if ref is not None:
                z = z - (ws.N[:m] * ref[ws.dofs[:m]]).sum(1)
        return z, C

    def predict(self, x, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The next step's rail displacement at load points x [m] with no load, z_free [m], and
        its compliance C [m/N] (C[i, j] = dz_i/dF_j): z_next = z_free + C F on a linear track
        (exactly: the master can solve the contact with it before the step). The free solution
        is kept: the step that follows from this state with the same dt (at any load positions)
        adds the loads to it by superposition, so predicting and stepping cost one solve
        together. With tensionless supports C is the compliance of the current open set. With a
        moving window (set_window) it follows the points first."""
        if self._window is not None:
            return self._window.predict(x, dt)
        fac = self._newmark(dt)
        x = np.asarray(x, dtype=float).ravel()
        # the free solution depends on the state and dt only, not on where the loads will be:
        # a prediction at any subset of the contact points shares it with the step
        if not self._free_fresh():
            self._keep_free(fac.solve(r := self._free_rhs()), r)
        if self._lib is not None:
            z_free, C = self._predict_compiled(x, self._free["u"], self._free["u_ptr"])
            if self._active is not None and self._open.any():
                on = np.isfinite(x) & (x >= 0) & (x <= self.length)
                C = self.influence(np.where(on, x, 0.0), dt) * (on[:, None] & on[None, :])
            return z_free, C
        on = np.isfinite(x) & (x >= 0) & (x <= self.length)
        xs = np.where(on, x, 0.0)
        e, dofs, N = self._hermite(xs)
        N = N * on[:, None]
        z_free = self._rail_z(self._free["u"], xs, dofs, N)
        # points at a pinned end (e.g. unused slots at x = 0) have no column
        loaded = on & N.any(1)
        C = np.zeros((x.size, x.size))
        for j in np.flatnonzero(loaded):
            block = self._element_inverse(int(e[j]))[dofs]  # (m, 4, 4): K_eff^-1 rows at the points
            C[:, j] = np.einsum("ik,ikl,l->i", N, block, N[j])
        if self._active is not None and self._open.any():
            C = self.influence(xs, dt) * (on[:, None] & on[None, :])
        return z_free, C

    def _free_newmark(self):
        return self._newmark_c

    def _superposable(self, dt: float) -> bool:
        """True when step(x, F, dt) would add the loads to the kept free solution with the
        kernels (superpose_step): linear, no window, not a repeated step. The two-rail track
        (rail_pair.py) does that step for both rails at once and commits it (_commit_step)."""
        nm, last = self._newmark_c, self._last
        return (self._lib is not None and self._active is None and self._window is None
                and nm is not None and (dt == nm.dt or nm.same_step(dt)) and self._free_fresh()
                and (last is None or last["gen"] != self._gen))

    def _free_rhs(self) -> np.ndarray:
        """[M C] (S X) (+ the constant loads): the next step's right-hand side without loads."""
        nm = self._newmark_c
        if self._lib is not None and self._mc_args is not None:
            r = np.empty(self.n_dof)
            self._lib.newmark_rhs(self.n_dof, *self._mc_args, self._S_ptr, self._x_ptr(),
                                  self._f_ptr, self._mc_w_ptr, kernels.ptr(r))
            return r
        r = self._MC @ (nm.S @ self._X).ravel()
        if self._has_f_const:
            r = r + self._f_const
        return r

    def _rail_z(self, u, x, dofs, N) -> np.ndarray:
        """Rail z at points x from free displacements u (pinned ends and as-built reference
        applied, as rail_response does)."""
        z = (N * u[dofs]).sum(1)
        if self._has_u_fixed:
            z = z + self._pinned_offset(x)
        ref = self._reference()
        if ref is not None:
            z = z - (N * ref[dofs]).sum(1)
        return z

    def influence(self, x, dt: float) -> np.ndarray:
        """(n, n) matrix dz_rail(x_i)/dF_j [m/N] of the NEXT Newmark step for loads at x (end of step).

        Constant for fixed x and dt on a linear track: z_next = z_free + influence @ F. Points off
        the track get zero rows and columns. With tensionless supports it is the compliance with
        the current open set. The columns of K_eff^-1 of a rail element are cached per element.
        """
        if self._window is not None:
            return self._window.influence(x, dt)
        x = np.asarray(x, dtype=float).ravel()
        on = np.isfinite(x) & (x >= 0) & (x <= self.length)
        self._newmark(dt)
        e, dofs, N = self._hermite(np.where(on, x, 0.0))
        N = N * on[:, None]
        W = np.zeros((self.n_dof, x.size))
        for j in np.flatnonzero(on):
            W[:, j] = self._element_inverse(int(e[j])) @ N[j]  # K_eff^-1 column of load j
        if self._active is not None and self._open.any():
            act, nm = self._active, self._newmark_c
            O = np.flatnonzero(self._open)
            k_e = act.k + nm.a1 * act.c
            Z = np.column_stack([act.column(self._factor, i) for i in O])
            lhs = np.eye(O.size) - k_e[O, None] * act.compression(Z)[O]
            W = W + Z @ np.linalg.solve(lhs, k_e[O, None] * act.compression(W)[O])
        return np.einsum("ik,ikj->ij", N, W[dofs])

    def _element_inverse(self, e: int) -> np.ndarray:
        """Columns (n_dof, 4) of K_eff^-1 for the DOFs of rail element e (LRU cache per dt)."""
        cache = self._inverse_cache
        if cache.get("dt") != self.dt:
            cache.clear()
            cache["dt"] = self.dt
            cache["cols"] = OrderedDict()
            cache["ptrs"] = {}  # their addresses, for the kernels
        cols = cache["cols"]
        if e in cols:
            cols.move_to_end(e)
            return cols[e]
        B = np.zeros((self.n_dof, 4))
        B[self._el_dofs[e], np.arange(4)] = self._el_mask[e]
        Z = np.asfortranarray(self._factor.solve(B))
        cols[e] = Z
        if self._lib is not None:  # the address and the rows where Z is above 1e-20 of its peak
            big = np.flatnonzero(np.abs(Z).max(1) > 1e-20 * np.abs(Z).max())
            cache["ptrs"][e] = (kernels.ptr(Z), int(big[0]), int(big[-1]) + 1) if big.size \
                else (kernels.ptr(Z), 0, 0)
        if len(cols) > 256:  # about 256 * n_dof * 32 bytes; 22 MB for 200 m of slab track
            old, _ = cols.popitem(last=False)
            cache["ptrs"].pop(old, None)
        return Z

    def _element_inverse_ptr(self, e: int) -> tuple[int, int, int]:
        """Address of _element_inverse(e) (the array stays cached while it is used) and the rows
        [lo, hi) outside which its entries are below 1e-20 of the largest (round-off: the
        solve's own error is 1e-16 of the solution's norm)."""
        hit = self._inverse_cache.get("ptrs", {}).get(e)
        if hit is not None and self._inverse_cache["dt"] == self.dt:
            cols = self._inverse_cache["cols"]
            cols.move_to_end(e)  # (as _element_inverse: recently used)
            return hit
        self._element_inverse(e)
        return self._inverse_cache["ptrs"][e]

    # ----------------------------------------------------------------------- outputs
    def monitor(self, x, depth=None) -> dict[str, np.ndarray]:
        """Responses at points x [m] (depth [m] below the top of a continuum, default 0): every
        quantity of MONITOR_QUANTITIES (see monitors.py), those a section lacks 0. The plan of
        the last (x, depth) is cached (monitors are fixed points)."""
        x = np.asarray(x, dtype=float).ravel()
        depth = np.zeros(x.size) if depth is None else np.asarray(depth, dtype=float).ravel()
        key = x.tobytes() + depth.tobytes()
        if self._monitor_plan is None or self._monitor_plan[0] != key:
            self._monitor_plan = (key, MonitorPlan(self, x, depth))
        return self._monitor_plan[1].values(self._X, self._open, self._active)

    def fastener_forces(self) -> np.ndarray:
        """Force of every fastener [N] (compression positive), fasteners at x_fasteners."""
        U, V = self._full_u(), self._full_v()
        rail = self._rail_raw[self._fastener_nodes, 0]
        on = self._below >= 0
        below = np.maximum(self._below, 0)
        zb, vb = np.where(on, U[below], self._ground_u(rail)), np.where(on, V[below], 0.0)
        return self._kf * (U[rail] - zb) + self._cf * (V[rail] - vb)

    def _ground_u(self, raw) -> np.ndarray:
        """The ground's displacement under raw DOFs (its settlement at = "base", else 0)."""
        st = self.layout.settlement
        if st is None or st.at != "base":
            return np.zeros(len(raw))
        return st(self._raw_x[raw])

    def ground_force(self, rail_ends: bool = False) -> float:
        """Total vertical force [N] into the rigid ground through the lowest springs and dampers
        and the fixed supports; with `rail_ends` also the reactions of the pinned rail ends. At
        rest it equals the applied load (plus the self-weight with gravity): exactly with the
        rail ends, to their small share without (loads far from the ends)."""
        f = float(self._t @ (self._Kg @ (self.u - self._s_free) + self._Cg @ self.v))
        if self._active is not None:  # tensionless ground springs: k (d - gap) + c v, 0 if open
            act = self._active
            G = np.flatnonzero(act.b < 0)
            a, closed = act.a[G], ~self._open[G]
            linear = act.k[G] * (self.u[a] - self._s_free[a]) + act.c[G] * self.v[a]  # in Kg, Cg
            true = act.k[G] * (self.u[a] - act.gap[G]) + act.c[G] * self.v[a]  # gap: settlement too
            f += float(np.sum(np.where(closed, true, 0.0) - linear))
        support = self._dof_kind[self.n_dof:] == _Z
        if not rail_ends:
            support &= ~self._fixed_is_rail_end
        if support.any():  # what the supports pass on: their load minus the structure's pull
            cp = self._coupling
            R = cp["K"] @ self.u + cp["Kc"] @ self._u_fixed + cp["C"] @ self.v + cp["M"] @ self.a
            f += float((self._f_fixed - R)[support].sum())
        return f

    def energy(self) -> float:
        """Kinetic + strain energy [J]: v.M.v/2 + u.K.u/2."""
        return 0.5 * float(self.v @ (self.M @ self.v)) + 0.5 * float(self.u @ (self.K @ self.u))

    def snapshot(self, u: np.ndarray | None = None) -> dict:
        """The deformed rail (x, z at the nodes) and the substructures' fields (e.g. continuum
        stresses) in the current state (or for displacements u), as plain lists (JSON)."""
        U = self._full_u(u)
        z = U[self._rail_raw[:, 0]]
        ref = self._reference()
        if ref is not None:  # the rail from its as-built position (stresses stay total)
            z = z - np.concatenate([ref, np.zeros(self._u_fixed.size)])[self._ext][self._rail_raw[:, 0]]
        st = self.layout.settlement
        ground = st(self.x_nodes) if st is not None else np.zeros(self.x_nodes.size)
        out = {"rail": {"x": self.x_nodes.tolist(), "z": z.tolist(), "settlement": ground.tolist()},
               "sections": [{"index": s.index, "kind": s.kind, "x": [s.x0, s.x1], "name": s.name}
                            for s in self.sections],
               "fields": {}}
        for sec, sup in zip(self.sections, self.supports):
            for name, fn in sup.fields.items():
                out["fields"][f"section[{sec.index}].{name}"] = fn(U)
        return out

    def resolved_layout(self) -> dict:
        """The layout with every default filled in (plain JSON-ready values; None left out): what
        the run really used, to reproduce it."""
        from dataclasses import asdict

        def clean(v):
            if isinstance(v, dict):
                return {k: clean(w) for k, w in v.items() if w is not None}
            if isinstance(v, (list, tuple)):
                return [clean(w) for w in v]
            return v

        lay = self.layout
        out = {"sections": [clean({"kind": s.kind, "x": [s.x0, s.x1], "name": s.name or None,
                                   "elements_per_bay": s.elements_per_bay,
                                   "fastener": asdict(s.fastener), **asdict(s.params)})
                            for s in self.sections],
               "gravity": lay.gravity, "z_from": lay.z_from}
        if lay.settlement is not None:
            out["settlement"] = clean(asdict(lay.settlement.params))
        return out

    def _full_u(self, u: np.ndarray | None = None) -> np.ndarray:
        """Displacement of every raw DOF (fixed ones at their prescribed values)."""
        return np.concatenate([self.u if u is None else u, self._u_fixed])[self._ext]

    def _full_v(self) -> np.ndarray:
        """Velocity of every raw DOF (fixed ones at rest)."""
        return np.concatenate([self.v, np.zeros(self._u_fixed.size)])[self._ext]

    def u_record(self):
        """The displacements u, compactly with a window (its part and where it starts: the rest
        is the static state); `u_of_record` gives u back. For keeping a state's u cheaply."""
        w = self._window
        if w is None or w.sub is None:
            return self.u.copy()
        return (w.lo, self.u[w.lo:w.hi].copy())

    def u_of_record(self, record) -> np.ndarray:
        """u [m|rad] over the free DOFs from a `u_record`."""
        if not isinstance(record, tuple):
            return record
        lo, part = record
        u = self._window.u_static.copy() if self._window is not None else np.zeros(self.n_dof)
        u[lo:lo + part.size] = part
        return u

    def get_state(self) -> dict:
        """Copies of the state arrays u, v, a, the open tensionless supports and the state's
        identity (bit-exact round trip with set_state; the identity lets a repeated step reuse the
        last solve, see step)."""
        state = {"u": self.u.copy(), "v": self.v.copy(), "a": self.a.copy(), "gen": self._gen,
                 "open": self._open.copy()}
        w = self._window
        if w is not None and w.sub is not None:
            state["window"] = (w.xa, w.xb)
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state from get_state (arrays copied)."""
        self._X = state_array(state, self.n_dof, "state.")
        if "open" in state:
            self._open = np.array(state["open"], dtype=bool, copy=True)
        # a state without identity (older serialization) never matches a cached step
        self._gen = state.get("gen", -1)
        if self._window is not None:
            self._window.restore(state.get("window"))

