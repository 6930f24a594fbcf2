"""Compiled kernel of Zhai's explicit step (C through ctypes, see tti_ckernels), numpy beside.

A 10-DOF car step is two 10 x 10 mat-vecs and a few vector updates: 0.2 us of arithmetic,
~15 us of numpy call overhead (measured). `zhai_step` does it in one call. `LIB` is None where
the library cannot be built; `ZhaiIntegrator` then runs its numpy code (the same answers to
round-off: the mat-vec sums in another order; tests compare both).
"""
from __future__ import annotations

import ctypes

import tti_ckernels

SOURCE = tti_ckernels.source(__file__)  # tti_vehicle_kernels.c

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
LIB = tti_ckernels.load("tti_vehicle_kernels", SOURCE, {
    "zhai_step": [_I, _P, _P, _P, _P, _I, _P, _P, _P, _D, _D, _D, _D, _D, _P, _P, _P, _P, _P],
})
if LIB is not None:
    LIB.zhai_step.restype = ctypes.c_int
ptr = tti_ckernels.ptr
