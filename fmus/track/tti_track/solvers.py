"""Linear solvers for the symmetric positive definite matrices of the track (band-ordered DOFs).

`BandedCholesky` (LAPACK dpbtrf, two triangular BLAS solves per right-hand side) is the default:
DOFs ordered by x keep the half bandwidth small (3 rigid, 6 ballast, 11 slab, a few tens with a
continuum). `SparseLU` (SuperLU, natural order) is the alternative the benchmark compares.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg.blas as blas
import scipy.linalg.lapack as lapack
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import kernels

class BandedCholesky:
    """Banded Cholesky factor of an SPD matrix (LAPACK dpbtrf, lower storage); solves with the
    compiled kernel (tti_track/kernels.py) where it exists (`compiled`), else with BLAS/LAPACK."""

    name = "banded"

    def __init__(self, A: sp.spmatrix, compiled: bool = True):
        A = sp.tril(A).tocoo()
        kd = int((A.row - A.col).max()) if A.nnz else 0
        ab = np.zeros((kd + 1, A.shape[0]), order="F")
        ab[A.row - A.col, A.col] = A.data
        c, info = lapack.dpbtrf(ab, lower=1, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"effective stiffness is not positive definite (dpbtrf info {info})")
        self.c, self.kd, self.n = c, kd, A.shape[0]
        self._lib = kernels.LIB if compiled else None
        if self._lib is not None:
            self._c = np.asfortranarray(c)
            self._inv = 1.0 / self._c[0]
            self._args = (self.n, kd, kernels.ptr(self._c), kernels.ptr(self._inv))

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self._lib is not None:  # one call, any number of right-hand sides (~4x dtbsv pair)
            if b.ndim == 2 and b.shape[1] > 1:  # side by side (the same arithmetic per column)
                x = np.array(b, dtype=float, order="C")
                self._lib.band_solve_rows(*self._args, kernels.ptr(x), x.shape[1])
                return x
            x = np.array(b, dtype=float, order="F")
            self._lib.band_solve(*self._args, kernels.ptr(x), 1 if x.ndim == 1 else x.shape[1],
                                 self.n)
            return x
        if b.ndim == 1:  # two triangular solves (dtbsv) skip dpbtrs's per-call overhead (~20 %)
            y = blas.dtbsv(self.kd, self.c, b, lower=1)
            return blas.dtbsv(self.kd, self.c, y, lower=1, trans=1, overwrite_x=1)
        x, info = lapack.dpbtrs(self.c, b, lower=1)
        return x


class SparseLU:
    """SuperLU factor (scipy.sparse.linalg.splu) in the given (band) order, no column permutation."""

    name = "splu"

    def __init__(self, A: sp.spmatrix, compiled: bool = True):  # (no compiled kernel)
        self.lu = spla.splu(A.tocsc(), permc_spec="NATURAL")
        self.n = A.shape[0]

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.lu.solve(b)


SOLVERS = {"banded": BandedCholesky, "splu": SparseLU}
