"""Compiled (numba) kernels of :mod:`sklearn_mls.utils._spatial`.

Imported on first use only, so that importing the package does not import
numba.
"""

import numpy as np

from .._jit import njit

_TOP = float((1 << 21) - 1)


@njit(cache=True, inline="always")
def _spread(v):  # pragma: no cover - compiled
    v &= np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


@njit(cache=True)
def morton_codes_kernel(xyz, lo, cell, out):  # pragma: no cover - compiled
    """Morton key of each row of ``xyz`` (float64, C order) into ``out``."""
    for i in range(xyz.shape[0]):
        code = np.uint64(0)
        for a in range(3):
            q = np.floor((xyz[i, a] - lo[a]) / cell)
            q = min(max(q, 0.0), _TOP)
            code |= _spread(np.uint64(q)) << np.uint64(a)
        out[i] = code
