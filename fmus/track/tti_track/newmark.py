"""Newmark's method for M a + C v + K u = f, in the matrix form the track model steps with.

With the state X = [u; v; a] (3, n) and the loads f1 at the end of the step:

    K_eff = K + a1 C + a0 M
    K_eff u1 = f1 + [M C] (S X)                  (S X: the two history vectors w1, w2)
    X1 = outer(G, u1) + T X

a0 = 1/(b dt^2), a1 = g/(b dt), a2 = 1/(b dt), a3 = 1/(2b) - 1, a4 = g/b - 1,
a5 = dt (g/(2b) - 1); the update a1_new = a0 (u1 - u) - a2 v - a3 a, v1 = v + dt((1 - g) a + g a1_new).
The damper history w2 = a1 u + a4 v + a5 a also gives v1 = a1 u1 - w2 (used for the tensionless
supports, whose damper force at the end of the step is linear in u1).
"""
from __future__ import annotations

import itertools
import uuid

import numpy as np

import tti_ckernels
from tti_errors import ParameterError

# Identities of track states: a new one for every state a step or a static solve produces,
# unique across processes too (a serialized state may be restored elsewhere).
GENERATION = zip(itertools.repeat(uuid.uuid4().hex), itertools.count(1))


class Newmark:
    """Coefficients of one step size dt [s] with parameters gamma, beta [1]."""

    def __init__(self, gamma: float, beta: float, dt: float):
        g, b = gamma, beta
        self.dt, self.gamma, self.beta = dt, g, b
        self.a0, self.a1 = 1.0 / (b * dt * dt), g / (b * dt)
        a2, a3 = 1.0 / (b * dt), 1.0 / (2 * b) - 1.0
        a4, a5 = g / b - 1.0, dt * (g / (2 * b) - 1.0)
        self.S = np.array([[self.a0, a2, a3], [self.a1, a4, a5]])
        ca = np.array([-self.a0, -a2, -a3])
        cv = np.array([0.0, 1.0, dt * (1.0 - g)]) + dt * g * ca
        self.T = np.array([[0.0, 0.0, 0.0], cv, ca])
        self.G = np.array([1.0, dt * g * self.a0, self.a0])

    def effective(self, K, C, M):
        """K_eff = K + a1 C + a0 M."""
        return K + self.a1 * C + self.a0 * M

    def same_step(self, dt: float) -> bool:
        """Equal up to round-off (a master computing t_n+1 - t_n in floating point jitters dt)."""
        return abs(dt - self.dt) <= 1e-9 * self.dt


class NewmarkState:
    """The state of a model stepped with Newmark: one (3, n_dof) array `_X` = [u; v; a] (a
    Newmark step is then a few BLAS calls) and its identity `_gen` (from GENERATION)."""

    u = property(lambda self: self._X[0])
    v = property(lambda self: self._X[1])
    a = property(lambda self: self._X[2])

    @property
    def state_id(self):
        """The identity of the current state (changes with every step, solve or restore)."""
        return self._gen

    def _x_ptr(self) -> int:
        """Address of the state X (3, n) in C order, taken once per state (numpy's ctypes
        address costs ~2 us, as much as a kernel call): the reference held keeps it valid."""
        X = self._X
        held = self.__dict__.get("_xp")
        if held is None or held[0] is not X:
            if not X.flags.c_contiguous:
                X = self._X = np.ascontiguousarray(X)
            held = self._xp = (X, tti_ckernels.ptr(X))
        return held[1]

    # the free solution of the next step (no loads), kept for the step; a subclass names its
    # current Newmark coefficients in `_free_newmark` and sets `_free = None`, `_lib` (None
    # without the compiled kernels)
    def _free_newmark(self):
        raise NotImplementedError

    def _keep_free(self, u: np.ndarray, r: np.ndarray) -> None:
        """Keep u, the free solution of the next step (right-hand side r), for the step."""
        self._free = {"key": (self._gen, self._free_newmark().dt), "u": u, "rhs": r,
                      "u_ptr": u.ctypes.data if self._lib is not None else None}

    def _free_fresh(self) -> bool:
        """True when the kept free solution is that of the next step from this state."""
        nm, free = self._free_newmark(), self._free
        return nm is not None and free is not None and free["key"] == (self._gen, nm.dt)


def state_array(state: dict, n_dof: int, prefix: str) -> np.ndarray:
    """[u; v; a] (3, n_dof) copied from a saved state; ParameterError `{prefix}{key}` for a
    wrong shape."""
    X = np.empty((3, n_dof))
    for i, key in enumerate(("u", "v", "a")):
        arr = np.asarray(state[key], dtype=float)
        if arr.shape != (n_dof,):
            raise ParameterError(f"{prefix}{key}", arr.shape, f"must have shape ({n_dof},)")
        X[i] = arr
    return X
