"""Compiled passes over LAS point records: coordinates scaled and quantised,
the extremes of the integer coordinates.

Each kernel does in one pass, point by point, the arithmetic numpy does
axis by axis (the same operations in the same order, hence the same
values), without the full-size temporaries; the quantisation runs in
parallel over the points. :mod:`._io` uses them for large records only; it
imports this module (and numba) on first use.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import njit, parallel_kernel

__all__ = ["scaled_points", "quantise_points", "field_extremes"]


@njit(cache=True, nogil=True)
def scaled_points(ix, iy, iz, scales, offsets):
    """``(n, 3)`` float64 ``X * scale + offset`` of the integer fields."""
    n = ix.shape[0]
    out = np.empty((n, 3))
    sx, sy, sz = scales[0], scales[1], scales[2]
    ox, oy, oz = offsets[0], offsets[1], offsets[2]
    for k in range(n):
        out[k, 0] = ix[k] * sx + ox
        out[k, 1] = iy[k] * sy + oy
        out[k, 2] = iz[k] * sz + oz
    return out


@parallel_kernel
def quantise_points(pts, offsets, scales, fx, fy, fz):
    """Fill the integer fields with ``round((x - offset) / scale)`` (half
    to even, as :func:`numpy.round`); ``pts`` are finite and in range."""
    for k in prange(pts.shape[0]):
        fx[k] = np.rint((pts[k, 0] - offsets[0]) / scales[0])
        fy[k] = np.rint((pts[k, 1] - offsets[1]) / scales[1])
        fz[k] = np.rint((pts[k, 2] - offsets[2]) / scales[2])


@njit(cache=True, nogil=True)
def field_extremes(fx, fy, fz):
    """Smallest and largest value of each of three integer fields, in one
    pass (``int64`` arrays of 3); the fields are not empty."""
    lo = np.array([fx[0], fy[0], fz[0]], dtype=np.int64)
    hi = lo.copy()
    for k in range(fx.shape[0]):
        v = np.int64(fx[k])
        if v < lo[0]:
            lo[0] = v
        if v > hi[0]:
            hi[0] = v
        v = np.int64(fy[k])
        if v < lo[1]:
            lo[1] = v
        if v > hi[1]:
            hi[1] = v
        v = np.int64(fz[k])
        if v < lo[2]:
            lo[2] = v
        if v > hi[2]:
            hi[2] = v
    return lo, hi
