"""Compiled kernels of the two-rail track's macro step: both rails, vertical and lateral, in one
call per job (C through ctypes, see tti_ckernels), for rail_pair.py.

Measured on 200 m of slab track with four contacts per rail, the per-rail path (model3d.Rail3D
over TrackModel and LateralRail) spent two thirds of a step in Python around its kernels: four
models' predictions, steps and outputs, each finding its points' elements, looking up its
cached K_eff^-1 columns and taking a dozen array addresses. Here one call does each job for
both rails, from the same C functions the per-rail path calls (the vertical kernels.py and the
lateral_kernels.py sources are compiled in here again), so the answers are the same bits:

- `free_pair`: both rails' free solutions of the next step of one model kind (vertical or
  lateral): the right-hand sides (newmark_rhs's arithmetic) and one sweep of the banded
  factor for both (band_solve_rows: band_solve's arithmetic per column), the rails in the two
  lanes of one (n, 2) array;
- `pair_predict`: per rail the vertical prediction (hermite, contact_response), the rail now
  (z, v) and lateral_kernels' rail3d_predict, written into the (quantity, rail, ...) arrays;
- `pair_step`: per rail the validation of the contact loads (lat_loads), and the superposition
  of the loads on the free solutions with the Newmark update (superpose_step,
  lat_superpose_step);
- `pair_response`: per rail the running surface at the contact points (z + e roll, ...).

The K_eff^-1 columns are found through per-element tables of addresses (`model_t`, 0: not
computed yet): a kernel that meets a missing one reports it and writes nothing the caller
keeps; the caller computes it and calls again (rail_pair.py).
"""
from __future__ import annotations

import ctypes

import tti_ckernels

from . import kernels, lateral_kernels

# pair_kernels.c: the two-rail functions, after the vertical and lateral sources they call
PAIR = tti_ckernels.source(__file__)

SOURCE = kernels.SOURCE + "\n#include <stdlib.h>\n" + lateral_kernels.FUNCTIONS + PAIR


class Model(ctypes.Structure):
    """model_t: one model of one rail, as the kernels read it (addresses as integers)."""
    _fields_ = [("n", ctypes.c_int), ("n_el", ctypes.c_int), ("length", ctypes.c_double)] + [
        (name, ctypes.c_void_p) for name in (
            "xn", "le", "table", "mask", "el_dofs", "X", "u_free", "T", "G", "col", "lo", "hi")]


class Rail(ctypes.Structure):
    """rail_t: the vertical and lateral models of one rail."""
    _fields_ = [("v", Model), ("l", Model), ("v_el", ctypes.c_void_p), ("Tv", ctypes.c_void_p),
                ("gv", ctypes.c_double)]


_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
LIB = tti_ckernels.load("tti_pair_kernels", SOURCE, {
    "free_pair": [_I, _P, _P, _P, _P, _P, _P, _P, _I, _P, _P, _P, _P, _P, _P, _P],
    "pair_predict": [_P, _I, _I, _P, _P, _D, _D, _D, _P, _P, _P, _P],
    "pair_step": [_P, _I, _I, _P, _P, _P, _P, _P, _P, _P, _P, _P],
    "pair_response": [_P, _I, _I, _P, _P, _P, _P],
})
ptr = tti_ckernels.ptr
