"""The Morton (Z-order) bit interleaving, in one place.

Plain Python on purpose: NumPy runs it on arrays, numba compiles it for the
kernels, and importing it imports neither numba nor any kernel.
"""

__all__ = ["spread_bits"]


def spread_bits(v):
    """Spread the low 21 bits of ``v`` so that two zero bits follow each.

    The bit interleaving of every Morton key in the package: NumPy applies
    it to ``uint64`` arrays (:func:`sklearn_mls.utils._spatial.morton_codes`
    below the compiled kernel's size), and the compiled kernels
    (:mod:`sklearn_mls.utils._spatial_kernels`) compile this same function
    for integers.
    """
    v = v & 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v
