"""The 3D force law (`contact3d.WheelRailContact.evaluate`) in C, with the derivatives of the
rail loads: one ctypes call per evaluation instead of ~200 numpy calls on 16-point arrays.

`contact3d_eval` does, per wheelset and side, everything the numpy law does (table lookup with
the GAP_FADE rule, penetration, Hertz, creepages as `wheelrail/creep.py`, Kalker coefficients
per row, Shen–Hedrick–Elkins, track-axis forces, Q, Y, e, the wheelset wrench) in the same
formulas, and optionally the derivatives D of the rail loads (F, Fy per wheel) with respect
to the rail response (z, y, v, vy per side): forward mode with five tangents per wheel
(w̄, φ_t, the shift, the rail's vertical and lateral velocity at the wheel), carried through
the same operations as the values (the `dual` type below), then mapped to the rail inputs
(z_L, z_R through w̄ = (w_L + w_R)/2 and φ_t = (w_R − w_L)/2d; y through shift = y_ws − y − lat;
v, vy one to one). `contact3d_newton` is one evaluation of the contact solver's Newton
(`coupling3d.ContactSolver`): the rail response free + C x of a linear rail model, the law
there, the residual x − g, the Jacobian I − D C and the update (Gaussian elimination with
partial pivoting, 4n unknowns); `contact3d_solve` iterates it with the solver's rules (the
numpy path's loop in `ContactSolver._iterate`), so that a whole solve is one call. The numpy law stays the
reference and the fallback (tests compare both).

Measured (4 wheelsets, 16 points): one evaluation ~3 µs of C (the tangent loops must be
unrolled: at the loader's -O2 gcc keeps them and spills the dual numbers, 11 µs), ~5 µs with
the ctypes call, against ~190 µs for the numpy law.

Layouts (all float64, C order):
    rows (n_rows, 2 sides, 2 points, len(ROW)): the table's per-row point quantities;
    rigid (n_rows, 2): rigid pose (z relative to the centre, roll) per row;
    params: PARAMS;  ws (len(WHEELSET), n): the Wheelsets fields;
    side (len(SIDE), n, 2): rail roll, vroll, load position e and the irregularity;
    resp (2, 2, 2, n): [position | velocity block][rail][z|v, y|vy][wheelset], the order of
    the contact solver's flat vectors (`coupling3d._flat`);
    out: per point (n, 2, 2, len(POINT_OUT)), then per wheel (len(WHEEL_OUT), n, 2), the
    wrench (n, 5) and the rail loads g (2 rails, 2: F|Fy, n);  D (4n, 8n) or NULL;
    status: 0, or 1 + 2 i + s for the first wheel (wheelset i, side s) outside the table.

The loader is the project's `tti_ckernels` (compile on first use into the kernel cache, None
without a compiler, `TTI_KERNELS=numpy` forces numpy), imported from the installed data
package `cosim_fmu_sources.common`: that is the same file the FMUs carry, found the same way
from a checkout (editable install) and a wheel, without putting the FMU source directories on
sys.path (where the FMUs' own copies of `tti_*` modules are imported by bare name). It is
infrastructure (a compiler call and ctypes), not physics, so the master may use it.
"""
from __future__ import annotations

import ctypes

import numpy as np

from cosim_fmu_sources.common import tti_ckernels

ROW = ("gap", "eta", "r", "delta", "e", "G", "c11", "c22", "c23", "c33")  # per table row, point
PARAMS = ("lo", "step", "n_rows", "half_distance", "V", "r0", "mu", "gap_fade")
WHEELSET = ("y", "z", "roll", "yaw", "vy", "vz", "vroll", "vyaw", "vpitch")
SIDE = ("roll", "vroll", "e", "eta", "lat", "eta_rate", "lat_rate")
POINT_OUT = ("pen", "N", "Fx", "Fy", "Mz", "force_x", "force_y", "force_z", "moment_x",
             "moment_y", "moment_z", "b", "h", "e_point")
WHEEL_OUT = ("shift", "Q", "Y", "e", "lever", "clearance")
POINT = {name: j for j, name in enumerate(POINT_OUT)}
WHEEL = {name: j for j, name in enumerate(WHEEL_OUT)}


def _enum(prefix: str, names) -> str:
    return "enum { " + ", ".join(f"{prefix}{k.upper()}" for k in names) + f", {prefix}COUNT }};\n"


# contact3d_kernel.c, after the generated enums of the layouts below
BODY = tti_ckernels.source(__file__)

SOURCE = ("/* generated layout (contact3d_kernel.py) */\n" + _enum("R_", ROW) + _enum("P_", PARAMS)
          + _enum("WS_", WHEELSET) + _enum("S_", SIDE) + _enum("O_", POINT_OUT)
          + _enum("W_", WHEEL_OUT) + BODY)
_P = ctypes.c_void_p
SIGNATURES = {"contact3d_eval": [ctypes.c_int] + [_P] * 9,
              "contact3d_solve": [ctypes.c_int] + [_P] * 19}


def library():
    """The compiled library, or None (numpy path): compiled once per process."""
    return tti_ckernels.load("tti_contact3d", SOURCE, SIGNATURES)


class CompiledLaw:
    """The kernels bound to one table, with reused buffers whose addresses are taken once (an
    address through numpy's ctypes costs ~1 µs, as much as the call). The buffers are
    scratch: valid until the next call.

    Args:
        lib: the library (`library()`).
        rows, rigid, params: the table's arrays in the module's layouts.
    """

    def __init__(self, lib, rows: np.ndarray, rigid: np.ndarray, params: np.ndarray):
        # (contact3d_newton is called inside contact3d_solve only: not bound here)
        self._eval, self._solve = lib.contact3d_eval, lib.contact3d_solve
        self.rows, self.rigid, self.params = (np.ascontiguousarray(a, dtype=float)
                                              for a in (rows, rigid, params))
        self._table = tuple(tti_ckernels.ptr(a) for a in (self.rows, self.rigid, self.params))
        self.n = None
        self.owner = None  # the FlatContact whose inputs the buffers hold

    def __reduce__(self):
        """Pickled as its arrays (a ctypes library does not pickle): rebuilt with the
        receiving process's library, or None there (its numpy path)."""
        return _rebuild, (self.rows, self.rigid, self.params)

    def bind(self, n: int) -> None:
        """Buffers for n wheelsets (kept while n stays): inputs ws, side, resp (the law) and
        free, C, x (the solve); outputs out (g its tail), D, status; the solve's scratch."""
        if n == self.n:
            return
        self.n, self.owner = n, None
        self.ws = np.zeros((len(WHEELSET), n))
        self.side = np.zeros((len(SIDE), n, 2))
        self.resp, self.free, self.C = np.zeros(8 * n), np.zeros(8 * n), np.zeros((8 * n, 4 * n))
        self.x, self.R, self.dx, self.J = np.zeros(4 * n), np.zeros(4 * n), np.zeros(4 * n), np.zeros((4 * n, 4 * n))
        npt, nwh = 4 * n * len(POINT_OUT), 2 * n * len(WHEEL_OUT)
        self.out = np.zeros(npt + nwh + 5 * n + 4 * n)
        self.D = np.zeros((4 * n, 8 * n))
        self.norm, self.opts, self.info = np.zeros(2), np.zeros(2), np.zeros(3)
        self.work = np.zeros(16 * n)
        self.expected = self.work[8 * n:]  # the solve's predicted response at its loads
        self.status = np.zeros(1, dtype=np.intc)
        self.g = self.out[npt + nwh + 5 * n:]  # the rail loads (flat: rail, F|Fy, wheelset)
        p = tti_ckernels.ptr
        law = (p(self.ws), p(self.side))
        self._eval_args = (n, *self._table, *law, p(self.resp), p(self.out))
        self._solve_args = (n, *self._table, *law, *map(p, (
            self.free, self.C, self.x, self.resp, self.out, self.D, self.J, self.R, self.dx,
            self.norm, self.status, self.work, self.opts, self.info)))
        self._D, self._status = p(self.D), p(self.status)

    def run(self, derivatives: bool) -> int:
        """The law at the bound inputs (ws, side, resp); 0, or 1 + 2 i + s for a wheel off
        the table."""
        self._eval(*self._eval_args, self._D if derivatives else None, self._status)
        return int(self.status[0])

    def solve(self, tol: float, max_iterations: int) -> tuple[int, int, float]:
        """The contact solve from x (inputs ws, side, free, C): (status, iterations, last max
        |dx|), status 0 converged, as run's for a wheel off the table, -1 singular, -2 not
        converged; x, the law's outputs, D and `expected` (free + C g) at the answer."""
        self.opts[0], self.opts[1] = tol, max_iterations
        self._solve(*self._solve_args)
        status, k, dmax = self.info
        return int(status), int(k), float(dmax)

    def shifts(self) -> np.ndarray:
        """(n, 2) the last call's shifts (written before the table check)."""
        n = self.n
        start = 4 * n * len(POINT_OUT)
        return self.out[start:start + 2 * n].reshape(n, 2)

    def results(self) -> tuple:
        """A copy of the last call's outputs: per point (n, 2, 2, len(POINT_OUT)) (indices
        POINT), per wheel (len(WHEEL_OUT), n, 2) (indices WHEEL), the wrench (n, 5)."""
        n, out = self.n, self.out.copy()
        npt, nwh = 4 * n * len(POINT_OUT), 2 * n * len(WHEEL_OUT)
        return (out[:npt].reshape(n, 2, 2, len(POINT_OUT)),
                out[npt:npt + nwh].reshape(len(WHEEL_OUT), n, 2),
                out[npt + nwh:npt + nwh + 5 * n].reshape(n, 5))


def _rebuild(rows, rigid, params) -> CompiledLaw | None:
    lib = library()
    return None if lib is None else CompiledLaw(lib, rows, rigid, params)
