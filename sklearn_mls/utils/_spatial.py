"""Spatial helpers: Morton order of points, scan validation, the n_jobs rule.

Points are sorted spatially once and kept in that order: per-point stages
(neighbour search, voxelisation, PFH) run 2-4x faster on spatially sorted
points than on the same points in acquisition or random order, because
neighbours then sit close together in memory. This module
gives the Morton (Z-order) key of each point and the permutation that sorts
by it. The key is computed by a compiled numba loop (one pass over the
points); a vectorised NumPy version of the same bit interleaving is the
fallback when numba is unavailable, the path for inputs under 500,000
points (where numba's one-off load costs more than it saves), and the
reference in the tests; both use the one bit interleaving,
:func:`~sklearn_mls.utils._morton.spread_bits`. The compiled kernels of the
segment stages (Morton keys per segment, grid k nearest neighbours, PCA
normals, voxel keypoints) are in :mod:`sklearn_mls.utils._spatial_kernels`.

:func:`validate_scan_points` validates a scan (refusing one column);
:func:`n_threads` is the one rule by which the estimators that run threads
themselves map their ``n_jobs`` to a thread count (:func:`numba_threads`
applies it).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from sklearn.utils.validation import validate_data

from ._morton import spread_bits

__all__ = [
    "POINT_DTYPES",
    "morton_codes",
    "morton_order",
    "n_threads",
    "numba_threads",
    "validate_scan_points",
]

POINT_DTYPES = [np.float64, np.float32]  # dtypes a scan is validated to

_BITS = 21  # 3 * 21 = 63 bits fit an unsigned 64-bit key
_MAX_CELL = (1 << _BITS) - 1
_NUMBA_MIN_POINTS = 500_000


_KERNEL = []


def _numba_kernel():
    """The compiled key kernel, imported on first use (None without numba)."""
    if not _KERNEL:
        try:  # numba is a declared dependency; NumPy is the fallback
            from ._spatial_kernels import morton_codes_kernel
        except ImportError:  # pragma: no cover
            morton_codes_kernel = None
        _KERNEL.append(morton_codes_kernel)
    return _KERNEL[0]


def _codes_numpy(xyz, lo, cell):
    codes = np.zeros(xyz.shape[0], dtype=np.uint64)
    for axis in range(3):
        q = np.floor((xyz[:, axis] - lo[axis]) / cell)
        np.clip(q, 0, _MAX_CELL, out=q)
        codes |= spread_bits(q.astype(np.uint64)) << np.uint64(axis)
    return codes


def _check_xyz(points):
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(
            f"points must be a 2-D array with at least 3 columns (x, y, z), got "
            f"shape {pts.shape}."
        )
    xyz = pts[:, :3]
    if not np.issubdtype(xyz.dtype, np.number):
        raise ValueError(f"points must be numeric, got dtype {xyz.dtype}.")
    if xyz.size and not np.all(np.isfinite(xyz)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(xyz), axis=1))[0])
        raise ValueError(f"points has non-finite coordinates (first at row {bad}).")
    return xyz


def morton_codes(points, cell=None, origin=None):
    """Morton (Z-order) key of each point's grid cell.

    Parameters
    ----------
    points : array-like of shape (n_points, d), d >= 3
        Points with ``x, y, z`` in the first three columns; further columns
        are ignored.
    cell : float, default=None
        Edge length of the grid cells the points are quantised to. ``None``
        picks the finest grid that fits 21 bits per axis over the points'
        extent. A cell too small for the extent is enlarged to fit (the key
        has 21 bits per axis).
    origin : array-like of shape (3,), default=None
        Grid origin; default the per-axis minimum of the points.

    Returns
    -------
    codes : ndarray of uint64, shape (n_points,)
        Points in the same cell share a code; sorting by code walks the cells
        along a Z-order curve.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.utils._spatial import morton_codes
    >>> morton_codes(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]), cell=1)
    array([0, 1, 2, 4], dtype=uint64)
    """
    xyz = _check_xyz(points)
    n = xyz.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.uint64)
    xyz = xyz.astype(np.float64, copy=False)
    lo = xyz.min(axis=0) if origin is None else np.asarray(origin, dtype=np.float64)
    if lo.shape != (3,):
        raise ValueError(f"origin must have shape (3,), got {lo.shape}.")
    extent = float(np.max(xyz.max(axis=0) - lo))
    finest = extent / _MAX_CELL if extent > 0 else 1.0
    if cell is None:
        cell = finest
    else:
        cell = float(cell)
        if not (np.isfinite(cell) and cell > 0):
            raise ValueError(f"cell must be a positive finite number, got {cell}.")
        cell = max(cell, finest)
    # the compiled kernel pays off once its one-off load (~0.5 s) is amortised
    kernel = _numba_kernel() if n >= _NUMBA_MIN_POINTS else None
    if kernel is None:
        return _codes_numpy(xyz, lo, cell)
    codes = np.empty(n, dtype=np.uint64)
    kernel(np.ascontiguousarray(xyz), lo, cell, codes)
    return codes


def morton_order(points, cell=None, origin=None):
    """Permutation that sorts points along a Morton (Z-order) curve.

    Parameters
    ----------
    points : array-like of shape (n_points, d), d >= 3
        Points with ``x, y, z`` first.
    cell : float, default=None
        Grid cell edge; see :func:`morton_codes`. The order of points that
        share a cell is unspecified but deterministic (same input, same
        output).
    origin : array-like of shape (3,), default=None
        Grid origin; default the per-axis minimum.

    Returns
    -------
    order : ndarray of int64, shape (n_points,)
        ``points[order]`` is spatially sorted; ``np.argsort(order)`` undoes it.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.utils._spatial import morton_order
    >>> pts = np.array([[5.0, 5, 5], [0, 0, 0], [5, 5, 4.9], [0.1, 0, 0]])
    >>> morton_order(pts, cell=1.0).tolist()
    [1, 3, 2, 0]
    """
    codes = morton_codes(points, cell=cell, origin=origin)
    # introsort: deterministic, and ~3x faster than a stable sort on uint64
    return np.argsort(codes).astype(np.int64, copy=False)


def validate_scan_points(estimator, X, *, reset=True):
    """Validate the scan ``X`` at an estimator's entry.

    ``sklearn.utils.validation.validate_data`` to a float array of
    :data:`POINT_DTYPES` (``reset`` as there: ``True`` in ``fit``, ``False``
    after), refusing one-column input: a scan is x, y (, z, ...) per row.
    Only the coordinates (the first three columns) must be finite, as the
    estimators ignore the others; the error names the first bad row.
    """
    X = validate_data(
        estimator, X, dtype=POINT_DTYPES, reset=reset, ensure_all_finite=False
    )
    if X.shape[1] < 2:
        raise ValueError(
            f"{type(estimator).__name__}: X has 1 column (1 feature(s)); points "
            "need x, y, z columns (two columns: x-y points, or a profile for "
            "GroundFilter)."
        )
    xyz = X[:, :3]
    with np.errstate(over="ignore", invalid="ignore"):
        total = xyz.sum()  # no temporary; inf or NaN when any value is one
    if not np.isfinite(total) and not np.isfinite(xyz).all():  # locate it
        row = int(np.flatnonzero(~np.isfinite(xyz).all(axis=1))[0])
        raise ValueError(
            f"{type(estimator).__name__}: X has NaN or infinity in its "
            f"coordinates at point {row} ({X[row, :3].tolist()})."
        )
    return X


def n_threads(n_jobs):
    """Threads of the compiled kernels and scipy's workers for ``n_jobs``.

    The one ``n_jobs`` rule of the estimators that run threads themselves,
    scikit-learn's and joblib's convention: ``None`` means 1 unless inside a
    :func:`joblib.parallel_config` context that sets ``n_jobs``; ``-1`` all
    cores, ``-2`` all but one, ...; a positive int that many; ``0`` raises.
    The count is capped at the threads numba can run.

    Parameters
    ----------
    n_jobs : int or None

    Returns
    -------
    threads : int
        At least 1.

    Examples
    --------
    >>> from sklearn_mls.utils._spatial import n_threads
    >>> n_threads(None), n_threads(1)
    (1, 1)
    """
    import numba
    from joblib import effective_n_jobs

    if n_jobs is not None and int(n_jobs) == 0:
        raise ValueError("n_jobs == 0 has no meaning; use None, -1 or a positive int.")
    n = effective_n_jobs(None if n_jobs is None else int(n_jobs))
    return max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))


@contextmanager
def numba_threads(threads):
    """Run numba's parallel kernels on ``threads`` threads, restored on exit."""
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(int(threads))
    try:
        yield
    finally:
        numba.set_num_threads(old)
