"""Compiled kernels of the lateral rail's step (C through ctypes, see tti_ckernels), with the
numpy code in lateral.py beside them (same answers to round-off; tests compare both).

Measured on 200 m of slab track, the lateral prediction and step went to per-call overhead
(some forty numpy calls on arrays of four points), as the vertical rail's did (kernels.py):
- `lat_weights`: element, DOFs and the weights a (running surface y), p (roll), N (Hermite)
  of points on the rail, from one coefficient table per element;
- `lat_predict`: the free response at the points and the (2, m, m, 2) compliances from the
  cached K_eff^-1 columns of the loaded points' elements;
- `lat_superpose_step`: u = u_free + sum_j Z_j w_j (over the rows where Z_j matters) and the
  Newmark update X1 = T X + G u.
- `lat_loads`: the validation of a step's contact loads and their nodal weights (the numpy
  `_loads` names a bad slot);
- `rail3d_predict`: lat_predict plus the two-rail model's assembly of a rail's prediction at
  the contact points (model3d.Rail3D.predict): z + e*roll, the vertical v_free from the
  Newmark update at the points, czz = C_vertical + e e pp, czy, cyz, cyy, written straight
  into the (quantity, rail, ...) output arrays (one call per rail instead of some twenty).
`LIB` is the library, or None (the numpy path).
"""
from __future__ import annotations

import ctypes

import tti_ckernels

from .kernels import ELEMENT_OF  # the C element search

# The functions (lateral_kernels.c; they follow the includes and ELEMENT_OF): pair_kernels.py
# compiles them again beside the vertical kernels, to call them from C.
FUNCTIONS = tti_ckernels.source(__file__)
SOURCE = "#include <stdint.h>\n#include <stddef.h>\n#include <stdlib.h>\n" + ELEMENT_OF + FUNCTIONS

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
LIB = tti_ckernels.load("tti_lateral_kernels", SOURCE, {
    "lat_weights": [_I, _P, _D, _I, _P, _P, _P, _P, _P, _P, _P],
    "lat_predict": [_I, _I, _P, _P, _P, _P, _P, _D, _P, _P, _P],
    "lat_loads": [_I, _P, _P, _P, _P, _D, _P, _P, _P, _P],
    "rail3d_predict": [_I, _I, _P, _P, _P, _P, _P, _D, _P, _P, _P, _P, _P, _P, _P, _P, _P, _D,
                       _D, _D, _P, ctypes.c_int64, _P, ctypes.c_int64],
    "lat_superpose_step": [_I, _I, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P],
})
ptr = tti_ckernels.ptr
