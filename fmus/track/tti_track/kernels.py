"""Compiled kernels of the track step (C through ctypes, see tti_ckernels), with numpy beside.

Measured on 200 m of slab track (2 648 DOFs, half bandwidth 11, 4 wheels), the step's time
went to per-call overhead, not arithmetic: two BLAS dtbsv calls per banded solve, ~15 numpy
calls to find four points' elements and Hermite weights, a superposition and state update
of a dozen more. Each kernel here does one of those jobs in one call:

- `newmark_rhs`: the step's load-free right-hand side [M C] (S X) in one pass;
- `band_solve`: L L^T x = b in place with the dpbtrf factor (lower band storage), any number
  of right-hand sides (the reciprocals of the diagonal precomputed); `band_solve_rows` the
  same for several right-hand sides side by side (the K_eff^-1 columns of an element);
- `hermite`: element, local coordinate and Hermite weights of points on the rail;
- `contact_response`: the rail at contact points and their (m, m) compliance from cached
  K_eff^-1 columns;
- `csr_state`: a sparse probe matrix applied to the state [u; v; a] (the monitor points);
- `superpose_step`: u = u_free + sum_j Z_j w_j (over the rows where Z_j matters) and the
  Newmark update X1 = T X + G u.

`LIB` is the library, or None where it cannot be built: the callers (model.py, solvers.py)
then run their numpy code, which gives the same answers to round-off (tests compare both).
"""
from __future__ import annotations

import ctypes

import numpy as np

import tti_ckernels

SOURCE = tti_ckernels.source(__file__)  # kernels.c
# The element of a rail point (its C function element_of, in kernels.c), shared with the
# lateral kernels' source (lateral_kernels.py).
_START = SOURCE.index("\n/* Element of point xi")
ELEMENT_OF = SOURCE[_START:SOURCE.index("\n}\n", _START) + 3]

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
LIB = tti_ckernels.load("tti_track_kernels", SOURCE, {
    "band_solve": [_I, _I, _P, _P, _P, _I, _I],
    "band_solve_rows": [_I, _I, _P, _P, _P, _I],
    "newmark_rhs": [_I, _P, _P, _P, _P, _P, _P, _P, _P],
    "csr_state": [_I, _I, _P, _P, _P, _P, _P],
    "hermite": [_I, _P, _I, _D, _I, _P, _P, _P, _P, _P, _P, _P, _P],
    "contact_response": [_I, _I, _P, _P, _P, _P, _P, _P],
    "superpose_step": [_I, _I] + [_P] * 11,
})
ptr = tti_ckernels.ptr


class Scratch:
    """Reused buffers of the kernels for up to `m` points, with their addresses taken once: an
    address through numpy's ctypes costs ~1 us, as much as the kernel call itself."""

    def __init__(self, m: int):
        self.m = m
        self.x, self.N, self.z, self.f = np.empty(m), np.empty((m, 4)), np.empty(m), np.empty(m)
        self.e, self.dofs = np.empty(m, np.int64), np.empty((m, 4), np.int64)
        self.C = np.empty(m * m)
        self.Z = (ctypes.c_void_p * m)()  # addresses of K_eff^-1 columns
        self.no_Z = (ctypes.c_void_p * m)()  # all NULL: no compliance wanted
        self.lo, self.hi = np.empty(m, np.int64), np.empty(m, np.int64)  # their rows that matter
        for name in ("x", "N", "z", "f", "e", "dofs", "C", "lo", "hi"):
            setattr(self, "p" + name, ptr(getattr(self, name)))


class CsrState:
    """`P @ X.T` (q, 3) of a fixed CSR matrix P (q, n) and a state X (3, n), in one kernel call."""

    def __init__(self, P):
        self.q, self.n = P.shape
        self._arrays = [np.ascontiguousarray(a, dtype=t) for a, t in (
            (P.indptr, np.int32), (P.indices, np.int32), (P.data, float))]
        self._args = (self.q, self.n, *(ptr(a) for a in self._arrays))
        self._Y = np.empty((self.q, 3))
        self._Yp = ptr(self._Y)
        self._X = (None, 0)  # the last C-ordered state and its address (taken once per state)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        held, xp = self._X
        if X is not held:
            Xc = np.ascontiguousarray(X)
            xp = ptr(Xc)
            if Xc is X:  # (a copy is not held: it would miss later changes of X)
                self._X = (X, xp)
        LIB.csr_state(*self._args, xp, self._Yp)
        return self._Y.copy()
