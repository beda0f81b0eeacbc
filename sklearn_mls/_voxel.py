"""Occupancy grids of segments: :class:`VoxelGridTransformer`.

The grids feed :class:`~sklearn_mls.VoxNetFeaturizer` and
:class:`~sklearn_mls.CDANClassifier`. Besides a dense array the transformer
can return two compact containers that are voxelised lazily.
Dense hit grids are uint8 by default (a quarter of float32's memory); the
deep data loaders convert them to float32 per batch.


* :class:`SparseVoxelGrids`: the occupied voxels only (flat index + value per
  voxel); ``toarray()`` or a batch of indices gives dense grids.
* :class:`LazyVoxelGrids`: the points themselves plus the voxelisation
  settings; grids (and their rotated copies, for rotation augmentation and
  test-time voting) are made per batch, so memory never holds
  ``n_rotations`` copies of the data set.

Both expose the *grid source* protocol used by the deep data loaders
(:mod:`sklearn_mls.deep._data`): ``len()``, ``shape``, ``grid_shape``,
``n_rotations`` and ``batch(indices, rotations=0)``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from . import _voxel_kernels as _k
from ._segments import (
    array_indices,
    check_finite_columns,
    integer_index,
    sample_key,
)
from .base import SegmentInputMixin
from .utils._sklearn import N_JOBS, Interval, StrOptions, _fit_context
from .utils._spatial import n_threads, numba_threads

__all__ = [
    "LazyVoxelGrids",
    "SparseVoxelGrids",
    "VoxelGridSpec",
    "VoxelGridTransformer",
    "is_grid_source",
    "rotation_angles",
]

_CENTERING = {"centroid": _k.CENTROID, "bbox": _k.BBOX, "bottom": _k.BOTTOM}
_OCCUPANCY = {"hit": _k.HIT, "density": _k.DENSITY, "free_space": _k.FREE_SPACE}


def rotation_angles(n_rotations):
    """The ``n_rotations`` equal angles ``2 pi k / n`` (radians) about z."""
    return 2.0 * np.pi * np.arange(int(n_rotations)) / int(n_rotations)


def _cos_sin(angles):
    """cos and sin with exact 0 / +-1 at multiples of 90 degrees, so that a
    quarter turn permutes the grid exactly."""
    c = np.cos(angles)
    s = np.sin(angles)
    for a in (c, s):
        a[np.abs(a) < 1e-12] = 0.0
        a[np.abs(a - 1.0) < 1e-12] = 1.0
        a[np.abs(a + 1.0) < 1e-12] = -1.0
    return np.ascontiguousarray(c), np.ascontiguousarray(s)


@dataclass(frozen=True)
class VoxelGridSpec:
    """Voxelisation settings (resolved parameters of the transformer).

    Its :meth:`voxelize` is the one entry to the compiled kernels; see
    :class:`VoxelGridTransformer` for the meaning of each field.
    """

    grid_size: int = 32
    resolution: float | str = 0.2
    centering: str = "bottom"
    occupancy: str = "hit"
    sensor_columns: tuple | None = None
    out_of_grid: str = "drop"
    n_rotations: int = 1
    n_jobs: int | None = None
    dtype: str = "float32"

    @property
    def grid_shape(self):
        g = self.grid_size
        return (1, g, g, g)

    @property
    def angles(self):
        return rotation_angles(self.n_rotations)

    def voxelize(self, segments, indices=None, rotations=0, out=None, dtype=None):
        """Dense grids of ``segments[indices]``, each rotated.

        Parameters
        ----------
        segments : SegmentArray
        indices : array-like of int, default=None
            Segments to voxelise (all when None); repeats are allowed.
        rotations : int or array-like of int, default=0
            Rotation index per task (``k`` means the angle
            ``2 pi k / n_rotations`` about z); a scalar applies to all.
        out : ndarray, shape (m, 1, G, G, G), default=None
            Zero-filled output buffer to reuse.
        dtype : {"uint8", "float32"}, default=None
            dtype of a new output (``None``: the spec's ``dtype``).

        Returns
        -------
        ndarray of the spec's ``dtype`` (or ``out``'s), shape (m, 1, G, G, G)
        """
        if indices is None:
            indices = np.arange(len(segments), dtype=np.int64)
        indices = np.ascontiguousarray(indices, dtype=np.int64).ravel()
        m = indices.size
        rot = np.asarray(rotations, dtype=np.int64)
        rot = np.broadcast_to(rot, (m,)) % self.n_rotations
        c, s = _cos_sin(2.0 * np.pi * rot / self.n_rotations)
        g = self.grid_size
        if out is None:
            dt = np.dtype(self.dtype if dtype is None else dtype)
            out = np.zeros((m, 1, g, g, g), dtype=dt)
        if m == 0:
            return out
        fit = isinstance(self.resolution, str)
        res = 1.0 if fit else float(self.resolution)
        cen = _CENTERING[self.centering]
        clip = self.out_of_grid == "clip"
        pts = segments.points
        tasks = (pts, segments.offsets, indices, c, s, g, res, fit, cen)
        with numba_threads(n_threads(self.n_jobs)):
            if self.occupancy == "free_space":
                cols = np.asarray(self.sensor_columns, dtype=np.int64)
                _k.voxelize_free_space(tasks, clip, cols, out)
            else:
                _k.voxelize_counts(tasks, _OCCUPANCY[self.occupancy], clip, out)
        return out


class _GridContainer:
    """Shared sample-container behaviour (``len``, ``shape``, indexing)."""

    ndim = 5
    dtype = np.dtype(np.float32)

    @property
    def shape(self):
        return (len(self), *self.grid_shape)

    def __getitem__(self, key):
        key = sample_key(key, self)
        n = len(self)
        i = integer_index(key, n, "grids")
        if i is not None:
            return self.batch([i])[0]
        if isinstance(key, slice):
            return self._take(np.arange(n, dtype=np.int64)[key])
        return self._take(array_indices(key, n, "grids", self))

    def toarray(self, rotation=0):
        """All grids as one dense ``(n, C, G, G, G)`` float32 array."""
        return self.batch(np.arange(len(self)), rotations=rotation)

    def __array__(self, dtype=None, copy=None):
        a = self.toarray()
        return a if dtype is None else a.astype(dtype, copy=False)

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]


class _StoredGrids(_GridContainer):
    """Base of containers of unrotated grids held in memory (``_grid_shape``)."""

    @property
    def grid_shape(self):
        return self._grid_shape

    @property
    def n_rotations(self):
        return 1

    #: The ``ValueError`` message of a ``batch`` that asks for a rotation.
    _rotation_error = "these grids are unrotated: only rotation 0 is held."

    def batch(self, indices, rotations=0, n_jobs=None):
        """Dense grids of the samples ``indices`` (rotation 0 only)."""
        if np.any(np.asarray(rotations) != 0):
            raise ValueError(self._rotation_error)
        return self._dense(np.asarray(indices, dtype=np.int64).ravel())

    def _dense(self, idx):
        """Dense float32 ``(len(idx), *grid_shape)`` grids of the samples ``idx``."""
        raise NotImplementedError


class LazyVoxelGrids(_GridContainer):
    """Points plus voxelisation settings; grids are made per batch.

    The output of :class:`VoxelGridTransformer` when ``n_rotations > 1`` (or
    ``output="lazy"``). It behaves like an ``(n, 1, G, G, G)`` array for
    scikit-learn (``len``, ``shape``, indexing by integer arrays, masks and
    slices returns a new lazy container) but holds only the points, so
    ``n_rotations`` rotated copies cost no memory until a batch is asked for.

    Parameters
    ----------
    segments : SegmentArray
    spec : VoxelGridSpec

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import SegmentArray
    >>> from sklearn_mls._voxel import LazyVoxelGrids, VoxelGridSpec
    >>> seg = SegmentArray.from_list([np.random.rand(50, 3)] * 3)
    >>> grids = LazyVoxelGrids(seg, VoxelGridSpec(grid_size=8, n_rotations=4))
    >>> grids.shape, grids.batch([0, 2], rotations=[0, 1]).shape
    ((3, 1, 8, 8, 8), (2, 1, 8, 8, 8))
    """

    def __init__(self, segments, spec):
        self.segments = segments
        self.spec = spec

    def __len__(self):
        return len(self.segments)

    @property
    def grid_shape(self):
        return self.spec.grid_shape

    @property
    def n_rotations(self):
        return self.spec.n_rotations

    def batch(self, indices, rotations=0, n_jobs=None):
        """Dense grids of the samples ``indices`` at rotation index(es)
        ``rotations``; float32 ``(len(indices), 1, G, G, G)``. ``n_jobs``
        overrides the kernel's threads (the deep loaders use 1, leaving the
        cores to torch)."""
        spec = self.spec if n_jobs is None else replace(self.spec, n_jobs=n_jobs)
        return spec.voxelize(self.segments, indices, rotations, dtype=np.float32)

    def _take(self, idx):
        return LazyVoxelGrids(self.segments[idx], self.spec)

    def __repr__(self):
        return (
            f"LazyVoxelGrids(n={len(self)}, grid_shape={self.grid_shape}, "
            f"n_rotations={self.n_rotations})"
        )


class SparseVoxelGrids(_StoredGrids):
    """Occupied voxels only: per grid, flat voxel indices and their values.

    Grid ``i`` has the voxels ``indices[offsets[i]:offsets[i + 1]]`` (flat
    C-order index into ``(C, G, G, G)``) with ``values`` at the same
    positions. ``toarray()`` / ``batch(idx)`` give dense float32 grids.

    Parameters
    ----------
    indices : ndarray of int32
    values : ndarray of float32
    offsets : ndarray of int64, shape (n + 1,)
    grid_shape : tuple (C, G, G, G)
    """

    def __init__(self, indices, values, offsets, grid_shape):
        self.indices = np.asarray(indices, dtype=np.int32)
        self.values = np.asarray(values, dtype=np.float32)
        self.offsets = np.asarray(offsets, dtype=np.int64)
        self._grid_shape = tuple(int(v) for v in grid_shape)

    @classmethod
    def from_dense(cls, grids):
        """Compress a dense ``(n, C, G, G, G)`` array."""
        grids = np.asarray(grids, dtype=np.float32)
        n = grids.shape[0]
        flat = grids.reshape(n, -1)
        rows, cols = np.nonzero(flat)
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=offsets[1:])
        return cls(cols.astype(np.int32), flat[rows, cols], offsets, grids.shape[1:])

    def __len__(self):
        return len(self.offsets) - 1

    @property
    def nnz(self):
        """Number of stored (non-zero) voxels."""
        return int(self.offsets[-1])

    _rotation_error = (
        "SparseVoxelGrids hold unrotated grids only; use "
        "VoxelGridTransformer(output='lazy') for rotations."
    )

    def _dense(self, idx):
        size = int(np.prod(self._grid_shape))
        out = np.zeros((idx.size, size), dtype=np.float32)
        starts = self.offsets[idx]
        lens = self.offsets[idx + 1] - starts
        rows = np.repeat(np.arange(idx.size), lens)
        first = np.cumsum(lens) - lens
        pos = np.arange(int(lens.sum())) + np.repeat(starts - first, lens)
        out[rows, self.indices[pos]] = self.values[pos]
        return out.reshape(idx.size, *self._grid_shape)

    def _take(self, idx):
        starts = self.offsets[idx]
        lens = self.offsets[idx + 1] - starts
        new_off = np.zeros(idx.size + 1, dtype=np.int64)
        np.cumsum(lens, out=new_off[1:])
        pos = np.arange(int(new_off[-1])) + np.repeat(starts - new_off[:-1], lens)
        return SparseVoxelGrids(
            self.indices[pos], self.values[pos], new_off, self._grid_shape
        )

    def __repr__(self):
        return (
            f"SparseVoxelGrids(n={len(self)}, grid_shape={self.grid_shape}, "
            f"nnz={self.nnz})"
        )


class VoxelGridTransformer(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Voxelise segments into occupancy grids ``(n, 1, G, G, G)``.

    Each segment is centred (so the grids are translation invariant), scaled
    by a fixed voxel size (or fit to its extent) and binned into a ``G^3``
    grid by a compiled parallel kernel over the flat points. Axis order of a
    grid is ``(x, y, z)``: voxel ``(i, j, k)`` holds the points with
    ``floor((x - cx) / r + G / 2) = i``, ``floor((y - cy) / r + G / 2) = j``
    and ``floor((z - cz) / r + h) = k`` (``h = 0`` for bottom centring,
    ``G / 2`` otherwise).

    Parameters
    ----------
    grid_size : int, default=32
        Edge length ``G`` of the grid, in voxels.
    resolution : float or "fit", default=0.2
        Voxel edge, in the units of the points (0.2 m in the thesis, a
        6.4 m cube). ``"fit"`` scales each segment so that its largest
        bounding-box edge spans the grid (``r = edge / (G - 1)``; about a
        centroid, twice the largest reach from it over ``G - 1``, so no
        point falls outside): shapes become scale invariant, absolute size
        is lost.
    centering : {"bottom", "centroid", "bbox"}, default="bottom"
        Grid centre: ``"bottom"`` = bounding-box centre in x, y and the
        lowest point in z (the object stands on layer 0, so heights stay
        comparable across objects); ``"bbox"`` = bounding-box centre;
        ``"centroid"`` = mean of the points.
    occupancy : {"hit", "density", "free_space"}, default="hit"
        ``"hit"``: 1 where at least one point falls, else 0 (the thesis).
        ``"density"``: point count divided by the grid's largest count.
        ``"free_space"``: VoxNet's sensor-aware model: rays from the sensor
        to each point; a voxel with ``h`` hits and ``m`` pass-throughs holds
        ``(h - m) / (h + m + 2)`` (unknown 0, free < 0, occupied > 0). Needs
        ``sensor_position_columns``.
    sensor_position_columns : sequence of 3 int or str, default=None
        Columns holding, per point, the sensor position (same frame and units
        as x, y, z), for ``occupancy="free_space"``.
    out_of_grid : {"drop", "clip"}, default="drop"
        Points outside the grid are dropped, or clipped into the border
        voxels (``"clip"``; e.g. the top of a pole taller than the grid).
    n_rotations : int, default=1
        Number of copies rotated about the vertical axis through the grid
        centre at the angles ``2 pi k / n_rotations`` (18 in the thesis),
        for rotation augmentation and test-time voting downstream. Each copy
        is exact (the points are rotated, then voxelised) and made on the fly
        per batch: ``n_rotations > 1`` makes ``transform`` return a
        :class:`LazyVoxelGrids` whose samples are the unrotated grids.
    output : {"auto", "dense", "sparse", "lazy"}, default="auto"
        ``"dense"``: an ndarray of ``dtype``; ``"sparse"``: :class:`SparseVoxelGrids`
        (built chunk by chunk, memory ~ occupied voxels); ``"lazy"``:
        :class:`LazyVoxelGrids`; ``"auto"``: lazy when ``n_rotations > 1``,
        else dense. ``n_rotations > 1`` needs "auto" or "lazy".
    dtype : {"uint8", "float32"}, default="uint8"
        dtype of dense grids (``output="dense"``): ``"uint8"`` holds the 0/1
        hit grids exactly in a quarter of float32's memory (32 KiB a 32^3
        grid instead of 128 KiB) and needs ``occupancy="hit"``; ``"float32"``
        for the ``"density"`` and ``"free_space"`` values. The deep
        estimators convert grids to float32 per batch, so both dtypes give
        them the same input. The lazy and sparse containers always give
        float32 batches.
    n_jobs : int, default=None
        Threads of the kernel. ``None``: 1 unless in a
        :func:`joblib.parallel_config` context; ``-1`` all cores; a positive
        int that many; 0 raises (:func:`~sklearn_mls.utils._spatial.n_threads`).

    Attributes
    ----------
    spec_ : VoxelGridSpec
        The resolved settings (used by the lazy containers).
    angles_ : ndarray of shape (n_rotations,)
        Rotation angles, radians.
    n_columns_in_ : int
        Number of point columns seen in ``fit``.

    Notes
    -----
    Segment tags: at least 1 point; order and translation invariant (every
    centring is). Coordinates of every point are used in float64 internally.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import VoxelGridTransformer
    >>> rng = np.random.default_rng(0)
    >>> segs = [rng.uniform(0, 2, size=(100, 3)) for _ in range(4)]
    >>> grids = VoxelGridTransformer(grid_size=16).fit_transform(segs)
    >>> grids.shape, grids.dtype
    ((4, 1, 16, 16, 16), dtype('uint8'))
    """

    _segment_min_points = 1
    _segment_order_invariant = True
    _segment_translation_invariant = True
    _segment_rtol = 1e-7

    _parameter_constraints = {
        "grid_size": [Interval(numbers.Integral, 2, None, closed="left")],
        "resolution": [
            Interval(numbers.Real, 0, None, closed="neither"),
            StrOptions({"fit"}),
        ],
        "centering": [StrOptions({"bottom", "centroid", "bbox"})],
        "occupancy": [StrOptions({"hit", "density", "free_space"})],
        "sensor_position_columns": [list, tuple, None],
        "out_of_grid": [StrOptions({"drop", "clip"})],
        "n_rotations": [Interval(numbers.Integral, 1, None, closed="left")],
        "output": [StrOptions({"auto", "dense", "sparse", "lazy"})],
        "n_jobs": N_JOBS,
        "dtype": [StrOptions({"uint8", "float32"})],
    }

    def __init__(
        self,
        grid_size=32,
        resolution=0.2,
        *,
        centering="bottom",
        occupancy="hit",
        sensor_position_columns=None,
        out_of_grid="drop",
        n_rotations=1,
        output="auto",
        n_jobs=None,
        dtype="uint8",
    ):
        self.grid_size = grid_size
        self.resolution = resolution
        self.centering = centering
        self.occupancy = occupancy
        self.sensor_position_columns = sensor_position_columns
        self.out_of_grid = out_of_grid
        self.n_rotations = n_rotations
        self.output = output
        self.n_jobs = n_jobs
        self.dtype = dtype

    def _fitted_segments(self, X):
        """Validate ``X`` against the fit: its columns and sensor positions."""
        check_is_fitted(self)
        seg = self._validate_segments(X)
        if seg.n_columns != self.n_columns_in_:
            raise ValueError(
                f"X has {seg.n_columns} point columns, but VoxelGridTransformer "
                f"was fitted with {self.n_columns_in_}."
            )
        if self.spec_.sensor_columns is not None:
            check_finite_columns(
                seg, self.spec_.sensor_columns, "sensor positions", estimator=self
            )
        return seg

    def _resolve_sensor_columns(self, seg):
        cols = self.sensor_position_columns
        if self.occupancy != "free_space":
            return None
        if cols is None or len(cols) != 3:
            raise ValueError(
                "occupancy='free_space' needs sensor_position_columns: 3 column "
                f"indices or names of the sensor position, got {cols!r}."
            )
        out = []
        for c in cols:
            if isinstance(c, str):
                if c not in seg.columns:
                    raise ValueError(
                        f"sensor_position_columns: column {c!r} is not in the "
                        f"segments' columns {list(seg.columns)}."
                    )
                out.append(seg.columns.index(c))
            else:
                c = int(c)
                if not 0 <= c < seg.n_columns:
                    raise ValueError(
                        f"sensor_position_columns: column {c} is out of range for "
                        f"segments with {seg.n_columns} columns."
                    )
                out.append(c)
        check_finite_columns(seg, out, "sensor positions", estimator=self)
        return tuple(out)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Validate the parameters and the segments; nothing is learnt.

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays
            Segments, ``x, y, z`` first; :meth:`transform` expects the same
            number of columns (``n_columns_in_``).
        y : None
            Ignored.

        Returns
        -------
        self
        """
        seg = self._validate_segments(X)
        if self.n_rotations > 1 and self.output in ("dense", "sparse"):
            raise ValueError(
                f"n_rotations={self.n_rotations} needs output='lazy' or 'auto' "
                f"(rotated copies are made per batch), got output={self.output!r}."
            )
        if self.dtype == "uint8" and self.occupancy != "hit":
            raise ValueError(
                f"dtype='uint8' holds 0/1 hit grids only; occupancy="
                f"{self.occupancy!r} needs dtype='float32'."
            )
        self.n_columns_in_ = seg.n_columns
        self.spec_ = VoxelGridSpec(
            grid_size=int(self.grid_size),
            resolution=self.resolution
            if isinstance(self.resolution, str)
            else float(self.resolution),
            centering=self.centering,
            occupancy=self.occupancy,
            sensor_columns=self._resolve_sensor_columns(seg),
            out_of_grid=self.out_of_grid,
            n_rotations=int(self.n_rotations),
            n_jobs=self.n_jobs,
            dtype=self.dtype,
        )
        self.angles_ = self.spec_.angles
        return self

    def transform(self, X):
        """Voxelise the segments.

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays
            Segments with the columns seen in :meth:`fit`.

        Returns
        -------
        grids : ndarray of ``dtype`` (n, 1, G, G, G), SparseVoxelGrids or
            LazyVoxelGrids (see ``output``).
        """
        seg = self._fitted_segments(X)
        spec = self.spec_
        output = self.output
        if output == "auto":
            output = "lazy" if spec.n_rotations > 1 else "dense"
        if output == "lazy":
            return LazyVoxelGrids(seg, spec)
        if output == "dense":
            return spec.voxelize(seg)
        return self._sparse(seg)

    def _sparse(self, seg, chunk=512):
        spec = self.spec_
        parts_i, parts_v, counts = [], [], []
        g3 = spec.grid_size**3
        buf = None
        for start in range(0, len(seg), chunk):
            idx = np.arange(start, min(start + chunk, len(seg)))
            if buf is None or buf.shape[0] != idx.size:
                buf = np.zeros((idx.size, *spec.grid_shape), dtype=np.float32)
            else:
                buf.fill(0.0)
            dense = spec.voxelize(seg, idx, out=buf).reshape(idx.size, g3)
            rows, cols = np.nonzero(dense)
            parts_i.append(cols.astype(np.int32))
            parts_v.append(dense[rows, cols])
            counts.append(np.bincount(rows, minlength=idx.size))
        offsets = np.zeros(len(seg) + 1, dtype=np.int64)
        np.cumsum(np.concatenate(counts), out=offsets[1:])
        return SparseVoxelGrids(
            np.concatenate(parts_i), np.concatenate(parts_v), offsets, spec.grid_shape
        )

    def voxelize(self, X, rotation=0):
        """Dense grids of all segments at one rotation index (a helper for
        users who want the rotated copies materialised)."""
        seg = self._fitted_segments(X)
        return self.spec_.voxelize(seg, rotations=rotation)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = True
        return tags


def is_grid_source(X):
    """True for the lazy / sparse containers (the grid source protocol)."""
    return isinstance(X, (LazyVoxelGrids, SparseVoxelGrids))
