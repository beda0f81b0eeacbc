"""Scene-level estimators: ground filter, connected-component segmenter.

A scan is one ``(n_points, d)`` array (x, y, z first, attributes after). These
estimators take it as scikit-learn takes any data set (points as rows), so
they pass :func:`sklearn.utils.estimator_checks.check_estimator`:

- :class:`GroundFilter` is an unsupervised binary *point classifier*: ``fit``
  learns a terrain model (a raster DTM), ``predict`` labels points 1 (ground)
  or 0 (other) by their height above it, ``fit_predict`` does both on one
  scan. It mirrors scikit-learn's outlier detectors (``fit`` / ``predict`` /
  ``fit_predict``) but with 1/0 labels, so it does not claim ``OutlierMixin``
  (whose checks require -1/1).
- :class:`ConnectedComponentSegmenter` is a clusterer like
  :class:`sklearn.cluster.DBSCAN` (``fit``, ``labels_``, ``fit_predict``; -1
  for discarded points).
- :class:`SceneSegmenter` chains the two; ``segment(points)`` returns a
  :class:`~sklearn_mls.SegmentArray` and each point's segment index (DESIGN §1).
"""

from __future__ import annotations

import time
from numbers import Integral, Real

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, ClusterMixin, clone
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _ccl, _ground
from ._segments import SegmentArray
from .utils._precision import warn_if_float32_too_coarse
from .utils._progress import progress
from .utils._sklearn import HasMethods, Interval, StrOptions, _fit_context

__all__ = ["GroundFilter", "ConnectedComponentSegmenter", "SceneSegmenter"]

_DTYPES = [np.float64, np.float32]
_OBJECT_HEIGHT = 0.5  # metres: a cell holding points this high holds an object
_MAX_CELLS = 30_000_000  # ~240 MB per raster; the filter holds a few
_AUTO_MAX_CELLS = 4_000_000  # tile_size="auto": one raster up to this size
_AUTO_TILE_CELLS = 500  # tile edge of tile_size="auto" beyond it


class GroundFilter(BaseEstimator):
    """Label ground points of a scan with a simple morphological filter (SMRF).

    The filter follows Pingel, Clarke & McBride (2013, "An improved simple
    morphological filter for the terrain classification of airborne LIDAR
    data"): the lowest point of every ``cell_size`` cell forms a minimum
    surface; empty cells are filled from their neighbours; the surface is
    opened (grey-scale erosion then dilation) with windows growing one cell at
    a time up to ``max_window``, and a cell whose height drops by more than
    ``slope`` times the window radius in one step stands *on* the terrain
    (car, wall, trunk, canopy) rather than being it. The remaining cells give
    the terrain model (voids linearly interpolated from their rims); a point
    is ground when it lies within ``threshold + slope_scaling * local slope``
    of that surface.

    Why this filter for streets: an opening with a flat window preserves any
    plane, so a sloped street is never cut, and it only shaves convex bumps
    (a cambered road's crown, a few centimetres) by far less than the slope
    threshold of the windows that reach them; a curb is a 0.1-0.2 m step
    between two terrain plateaus wider than the first window, so neither the
    road nor the raised sidewalk is flagged, while the final comparison
    against an interpolated — not planar — terrain follows the camber, the
    grade and the curb line. A single plane (RANSAC) cannot follow camber,
    grade changes or curbs; a cloth simulation needs rigidity tuning per slope
    and iterates per point; the progressive morphological filter (Zhang 2003)
    is SMRF with a coarser window schedule. The windows are squares, so every
    opening is separable and linear in the raster size.

    Parameters
    ----------
    cell_size : float, default=0.5
        Raster cell edge, in metres.
    slope : float, default=0.15
        Terrain slope (rise over run) the opening tolerates; raise it for
        steep terrain.
    max_window : float, default=16.0
        Largest opening radius, in metres: should exceed half the width of the
        largest object standing on the ground (buildings in airborne scans,
        buses in street scans).
    threshold : float, default=0.2
        Largest height above (or below) the terrain of a ground point, in
        metres, on flat terrain.
    slope_scaling : float, default=1.25
        Extra height allowance per unit of local terrain slope (metres per
        rise-over-run), for steep or rough ground.
    object_threshold : float or None, default=0.05
        In cells that also hold points more than 0.5 m above the terrain
        (the foot of a wall, a wheel, a pole), the largest height of a ground
        point, in metres: the lowest centimetres of an object are not ground.
        ``None`` applies ``threshold`` everywhere.
    low_outlier : float or None, default=1.0
        Cells whose lowest point lies more than this many metres below all
        eight neighbours are treated as noise (multipath, low outliers) when
        building the terrain; ``None`` keeps every cell.
    unit : float, default=1.0
        Length of one coordinate unit in metres: 1.0 for metres, 0.3048 for
        (international) feet. All metric parameters are converted with it.
    tile_size : float, "auto" or None, default="auto"
        Build the terrain in square tiles of this edge (metres), each with
        ``2 * max_window`` of context from its neighbours, and only where the
        scan has points: a survey corridor kilometres long fills a sliver of
        its bounding box, whose single raster would not fit in memory.
        ``"auto"`` uses one raster while the bounding box needs at most
        4 million cells (1 km² at 0.5 m) and tiles of 500 cells beyond;
        ``None`` always uses one raster (and refuses one over 30 million
        cells). On dense street scans tiles give the labels of one raster
        (tested); on sparse airborne data the masked opening can reach past
        the context, and a few labels differ (137 of Autzen's 110,000).
    n_jobs : int or None, default=None
        Parallel jobs over tiles (joblib; ``None`` means 1 unless in a
        :func:`joblib.parallel_config` context, whose backend is used).
    verbose : int, default=0
        Progress bar over tiles.

    Notes
    -----
    Columns after the third are ignored. Two columns are read as a vertical
    profile (distance along the profile, height): the terrain is then 1-D.

    Attributes
    ----------
    labels_ : ndarray of int64, shape (n_points,)
        1 for ground, 0 for other points of the training scan.
    surface_ : ndarray of shape (n_rows, n_columns) or None
        Terrain model (height per cell centre, coordinate units); ``None``
        when tiled (see ``tiles_``).
    slope_ : ndarray of shape (n_rows, n_columns) or None
        Terrain slope per cell; ``None`` when tiled.
    object_cells_ : ndarray of bool, shape (n_rows, n_columns) or None
        Cells that also hold object points; ``None`` when tiled.
    tiles_ : dict or None
        When tiled: ``(tx, ty) -> (surface, slope, object_cells)`` for every
        tile holding points, each raster covering cells ``tx * tile_cells_ - 1``
        to ``(tx + 1) * tile_cells_`` from ``origin_`` (likewise in y);
        ``None`` for one raster.
    tile_cells_ : int or None
        Tile edge in cells, ``None`` for one raster.
    origin_ : ndarray of shape (2,)
        x, y of the raster's lower-left corner.
    cell_ : float
        Cell edge in coordinate units.
    n_features_in_ : int

    See Also
    --------
    ConnectedComponentSegmenter, SceneSegmenter

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import GroundFilter
    >>> rng = np.random.default_rng(0)
    >>> xy, z = rng.uniform(0, 20, (4000, 2)), rng.normal(0, 0.01, 4000)
    >>> road = np.column_stack([xy, z])
    >>> box = rng.uniform([8, 8, 0.3], [10, 10, 1.8], (500, 3))
    >>> labels = GroundFilter().fit_predict(np.vstack([road, box]))
    >>> labels[:4000].mean() > 0.99, labels[4000:].mean() < 0.01
    (np.True_, np.True_)
    """

    _parameter_constraints = {
        "cell_size": [Interval(Real, 0, None, closed="neither")],
        "slope": [Interval(Real, 0, None, closed="left")],
        "max_window": [Interval(Real, 0, None, closed="neither")],
        "threshold": [Interval(Real, 0, None, closed="left")],
        "slope_scaling": [Interval(Real, 0, None, closed="left")],
        "object_threshold": [Interval(Real, 0, None, closed="left"), None],
        "low_outlier": [Interval(Real, 0, None, closed="neither"), None],
        "unit": [Interval(Real, 0, None, closed="neither")],
        "tile_size": [
            Interval(Real, 0, None, closed="neither"),
            StrOptions({"auto"}),
            None,
        ],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        *,
        cell_size=0.5,
        slope=0.15,
        max_window=16.0,
        threshold=0.2,
        slope_scaling=1.25,
        object_threshold=0.05,
        low_outlier=1.0,
        unit=1.0,
        tile_size="auto",
        n_jobs=None,
        verbose=0,
    ):
        self.cell_size = cell_size
        self.slope = slope
        self.max_window = max_window
        self.threshold = threshold
        self.slope_scaling = slope_scaling
        self.object_threshold = object_threshold
        self.low_outlier = low_outlier
        self.unit = unit
        self.tile_size = tile_size
        self.n_jobs = n_jobs
        self.verbose = verbose

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the terrain model of the scan ``X``.

        Parameters
        ----------
        X : array-like of shape (n_points, d), d >= 2
            Points as rows, columns x, y, z first (two columns: a vertical
            profile, distance along it and height).
        y : None
            Ignored.

        Returns
        -------
        self
        """
        X = _check_points(self, validate_data(self, X, dtype=_DTYPES))
        self._warn_precision(X, stacklevel=5)  # under fit's _fit_context
        xy, z = _xy_z(X)
        origin = xy.min(axis=0)
        cell, (ny, nx), tile = self._layout(origin, xy.max(axis=0))
        kw = self._terrain_kwargs()
        self.origin_ = origin
        self.cell_ = cell
        self.tile_cells_ = tile
        if tile is None:
            ix, iy = _ground.cell_index(xy, origin, cell, (ny, nx))
            self.surface_, self.slope_, self.object_cells_ = _ground.fit_terrain(
                ix, iy, z, (ny, nx), cell, **kw
            )
            self.tiles_ = None
        else:
            cells = np.column_stack(_ground.cell_index(xy, origin, cell, (ny, nx)))
            self.tiles_ = _ground.fit_tiles(
                cells,
                z,
                (ny, nx),
                tile,
                cell,
                kw,
                n_jobs=self.n_jobs,
                verbose=self.verbose,
            )
            self.surface_ = self.slope_ = self.object_cells_ = None
        self.labels_ = self._predict(xy, z)
        return self

    def _layout(self, lo, hi):
        """Cell edge (coordinate units), raster shape ``(ny, nx)`` and tile
        edge in cells (``None``: one raster) for a scan spanning ``lo``-``hi``
        in x-y."""
        unit = float(self.unit)
        cell = float(self.cell_size) / unit
        nx, ny = (int(v) for v in np.floor((hi - lo) / cell) + 1)
        if self.tile_size == "auto":
            tile = _AUTO_TILE_CELLS if nx * ny > _AUTO_MAX_CELLS else None
        elif self.tile_size is None:
            tile = None
        else:
            tile = max(1, int(round(float(self.tile_size) / unit / cell)))
        if tile is None and nx * ny > _MAX_CELLS:
            raise ValueError(
                f"GroundFilter: the scan's extent needs a {nx} x {ny} raster at "
                f"cell_size={self.cell_size} m (more than {_MAX_CELLS} cells); "
                "raise cell_size, check `unit` (coordinates in feet need "
                "unit=0.3048), or set tile_size (e.g. 'auto')."
            )
        return cell, (ny, nx), tile

    def _warn_precision(self, X, stacklevel=4):
        sizes = [("cell_size", self.cell_size), ("threshold", self.threshold)]
        name, size = min((p for p in sizes if p[1] > 0), key=lambda p: p[1])
        warn_if_float32_too_coarse(
            X,
            float(size) / float(self.unit),
            estimator=type(self).__name__,
            what=f"{name}={size} m",
            stacklevel=stacklevel,
        )

    def _terrain_kwargs(self):
        """Keyword arguments of :func:`_ground.fit_terrain`, in coordinate units."""
        unit = float(self.unit)
        return {
            "slope": float(self.slope),
            "max_window": float(self.max_window) / unit,
            "low_outlier": None
            if self.low_outlier is None
            else float(self.low_outlier) / unit,
            "object_height": None
            if self.object_threshold is None
            else _OBJECT_HEIGHT / unit,
        }

    def _terrain(self, xy):
        """Terrain height, slope and object-cell flag under each point."""
        if self.tiles_ is not None:
            grid = (np.asarray(xy, dtype=np.float64) - self.origin_) / self.cell_
            return _ground.terrain_at(self.tiles_, self.tile_cells_, grid)
        height = _ground.sample_surface(self.surface_, self.origin_, self.cell_, xy)
        slope = _ground.sample_surface(self.slope_, self.origin_, self.cell_, xy)
        ix, iy = _ground.cell_index(xy, self.origin_, self.cell_, self.surface_.shape)
        return height, slope, self.object_cells_[iy, ix]

    def _predict(self, xy, z):
        terrain, s, tight = self._terrain(xy)
        h = z - terrain
        allowed = (self.threshold + self.slope_scaling * s) / self.unit
        if self.object_threshold is not None:
            allowed = np.where(
                tight, np.minimum(allowed, self.object_threshold / self.unit), allowed
            )
        return (np.abs(h) <= allowed).astype(np.int64)

    def predict(self, X):
        """Label points of ``X`` 1 (ground) or 0 (other) against the fitted terrain.

        Parameters
        ----------
        X : array-like of shape (n_points, d)

        Returns
        -------
        labels : ndarray of int64, shape (n_points,)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=_DTYPES, reset=False)
        self._warn_precision(X)
        return self._predict(*_xy_z(X))

    def fit_predict(self, X, y=None):
        """Fit the terrain to ``X`` and label its points (1 ground, 0 other).

        Parameters
        ----------
        X : array-like of shape (n_points, d)
        y : None
            Ignored.

        Returns
        -------
        labels : ndarray of int64, shape (n_points,)
        """
        return self.fit(X).labels_.copy()

    def height_above_ground(self, X):
        """Height of each point above the fitted terrain, in coordinate units.

        Parameters
        ----------
        X : array-like of shape (n_points, d)

        Returns
        -------
        height : ndarray of shape (n_points,)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=_DTYPES, reset=False)
        self._warn_precision(X)
        xy, z = _xy_z(X)
        return z - self._terrain(xy)[0]


def _check_points(estimator, X):
    """Refuse one-column input: a scan is x, y (, z, ...) per row."""
    if X.shape[1] < 2:
        raise ValueError(
            f"{type(estimator).__name__}: X has 1 column (1 feature(s)); points "
            "need x, y, z columns (two columns: x-y points, or a profile for "
            "GroundFilter)."
        )
    return X


def _xy_z(X):
    """Horizontal coordinates and height; two columns are a profile (s, z)."""
    if X.shape[1] == 2:
        xy = np.zeros((X.shape[0], 2))
        xy[:, 0] = X[:, 0]
        return xy, np.asarray(X[:, 1], dtype=np.float64)
    return np.asarray(X[:, :2], dtype=np.float64), np.asarray(X[:, 2], dtype=np.float64)


def _refine_job(xyz, radius, min_points):
    labels, k = _ccl.radius_components(xyz, radius)
    if k == 0:
        return labels
    counts = np.bincount(labels, minlength=k)
    labels = np.where(counts[labels] >= min_points, labels, -1)
    return _ccl.canonical_labels(labels)


class ConnectedComponentSegmenter(ClusterMixin, BaseEstimator):
    """Segment a (ground-free) scan into radius-graph connected components.

    Two points are linked when they lie within ``max_distance`` of each
    other; a segment is a connected component of these links (exact
    Euclidean clustering: the partition DBSCAN gives with ``min_samples=1``),
    kept when it has at least ``min_points`` points. Components computed by a
    compiled grid union-find on spatially sorted points (see
    ``sklearn_mls._ccl``): exact, linear in the number of points.

    Then, in order:

    1. *refinement* (``refine=True``): a component whose horizontal extent
       exceeds ``refine_extent`` (objects that touch: a tree and a lamp post,
       cars parked bumper to bumper) is split again with the tighter
       ``refine_distance``; its parts with at least ``refine_min_points``
       points are kept;
    2. *removal*: components whose horizontal extent exceeds ``max_extent``
       (road remnants, facades, rows of canopies) or with more than
       ``max_points`` points are discarded.

    Discarded points get the label -1. Labels are numbered by first
    appearance in ``X``, so they do not depend on tiling or ``n_jobs``.

    Parameters
    ----------
    max_distance : float, default=0.2
        Link distance, in metres.
    min_points : int, default=500
        Smallest segment kept.
    refine : bool, default=True
        Split oversized components again with ``refine_distance``.
    refine_distance : float, default=0.15
        Link distance of the refinement, in metres.
    refine_min_points : int, default=100
        Smallest part kept by the refinement.
    refine_extent : float, default=8.0
        Components wider than this (metres, larger of the x and y extents)
        are refined.
    max_extent : float or None, default=30.0
        Components still wider than this (metres) are discarded; ``None``
        keeps them.
    max_points : int or None, default=None
        Components with more points are discarded; ``None`` keeps them.
    unit : float, default=1.0
        Length of one coordinate unit in metres (0.3048 for feet).
    tile_size : float or None, default=None
        Process the scan in square tiles of this size (metres, x-y plane),
        then stitch components across tile borders: the same segments as
        untiled, with tiles distributed by joblib. ``None``: one piece.
    n_jobs : int or None, default=None
        Parallel jobs over tiles and refined components (joblib; ``None``
        means 1 unless in a :func:`joblib.parallel_config` context, whose
        backend — threads, loky, dask — is used unchanged).
    verbose : int, default=0
        Progress bars over tiles and refined components.

    Attributes
    ----------
    labels_ : ndarray of int64, shape (n_points,)
        Segment of each point, -1 for discarded points.
    n_segments_ : int
        Number of segments.
    n_components_ : int
        Number of components at ``max_distance`` before any rule.
    n_features_in_ : int
    fit_time_ : float
        Seconds spent in the last ``fit``.

    See Also
    --------
    sklearn.cluster.DBSCAN : the same partition with ``min_samples=1``, far slower.
    SceneSegmenter : ground filter then this segmenter.

    Notes
    -----
    Columns after the third (intensity, ...) are ignored; with two columns
    the points are taken as 2-D (x, y); one column is refused.

    Coordinates are recentred in float64 before linking, so float64 input at
    map-projection magnitudes (UTM) gives the same segments as the same points
    near the origin. Float32 input at such magnitudes is already rounded to
    steps wider than the link distance: a
    :class:`~sklearn_mls.exceptions.PrecisionWarning` says so.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import ConnectedComponentSegmenter
    >>> rng = np.random.default_rng(0)
    >>> X = np.vstack([rng.uniform(0, 1, (2000, 3)), rng.uniform(3, 4, (2000, 3))])
    >>> seg = ConnectedComponentSegmenter(min_points=100).fit(X)
    >>> seg.n_segments_, np.bincount(seg.labels_).tolist()
    (2, [2000, 2000])
    """

    _parameter_constraints = {
        "max_distance": [Interval(Real, 0, None, closed="neither")],
        "min_points": [Interval(Integral, 1, None, closed="left")],
        "refine": ["boolean"],
        "refine_distance": [Interval(Real, 0, None, closed="neither")],
        "refine_min_points": [Interval(Integral, 1, None, closed="left")],
        "refine_extent": [Interval(Real, 0, None, closed="left")],
        "max_extent": [Interval(Real, 0, None, closed="neither"), None],
        "max_points": [Interval(Integral, 1, None, closed="left"), None],
        "unit": [Interval(Real, 0, None, closed="neither")],
        "tile_size": [Interval(Real, 0, None, closed="neither"), None],
        "n_jobs": [Integral, None],
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        max_distance=0.2,
        min_points=500,
        *,
        refine=True,
        refine_distance=0.15,
        refine_min_points=100,
        refine_extent=8.0,
        max_extent=30.0,
        max_points=None,
        unit=1.0,
        tile_size=None,
        n_jobs=None,
        verbose=0,
    ):
        self.max_distance = max_distance
        self.min_points = min_points
        self.refine = refine
        self.refine_distance = refine_distance
        self.refine_min_points = refine_min_points
        self.refine_extent = refine_extent
        self.max_extent = max_extent
        self.max_points = max_points
        self.unit = unit
        self.tile_size = tile_size
        self.n_jobs = n_jobs
        self.verbose = verbose

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Segment the points ``X``.

        Parameters
        ----------
        X : array-like of shape (n_points, d)
            Points as rows, x, y, z first.
        y : None
            Ignored.

        Returns
        -------
        self
        """
        t0 = time.perf_counter()
        X = _check_points(self, validate_data(self, X, dtype=_DTYPES))
        unit = float(self.unit)
        distances = [("max_distance", self.max_distance)]
        if self.refine:
            distances.append(("refine_distance", self.refine_distance))
        name, value = min(distances, key=lambda p: p[1])
        warn_if_float32_too_coarse(
            X,
            float(value) / unit,
            estimator=type(self).__name__,
            what=f"{name}={value} m",
            stacklevel=4,
        )
        xyz = _ccl._xyz3(X)
        radius = float(self.max_distance) / unit
        if self.tile_size is None:
            labels, k = _ccl.radius_components(xyz, radius)
        else:
            labels, k = _ccl.tiled_radius_components(
                xyz,
                radius,
                float(self.tile_size) / unit,
                n_jobs=self.n_jobs,
                verbose=self.verbose,
            )
        self.n_components_ = k
        counts, lo, hi = _ccl.component_boxes(labels, xyz, k)
        width = (hi[:, :2] - lo[:, :2]).max(axis=1) if k else np.zeros(0)
        keep = counts >= self.min_points
        labels = np.where(keep[labels], labels, -1) if k else labels
        if self.refine and k:
            over = np.flatnonzero(keep & (width > self.refine_extent / unit))
            if over.size:
                labels = self._refine(xyz, labels, over, k)
        labels = _ccl.canonical_labels(labels)
        n = int(labels.max()) + 1 if labels.size else 0
        if n and (self.max_extent is not None or self.max_points is not None):
            counts, lo, hi = _ccl.component_boxes(labels, xyz, n)
            width = (hi[:, :2] - lo[:, :2]).max(axis=1)
            drop = np.zeros(n, dtype=bool)
            if self.max_extent is not None:
                drop |= width > self.max_extent / unit
            if self.max_points is not None:
                drop |= counts > self.max_points
            if drop.any():
                labels = np.where(
                    (labels >= 0) & ~drop[np.maximum(labels, 0)], labels, -1
                )
                labels = _ccl.canonical_labels(labels)
                n = int(labels.max()) + 1 if (labels >= 0).any() else 0
        self.labels_ = labels
        self.n_segments_ = n
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _refine(self, xyz, labels, over, k):
        # points of each oversized component, without a per-component scan
        member = np.zeros(k, dtype=bool)
        member[over] = True
        idx = np.flatnonzero(member[np.maximum(labels, 0)] & (labels >= 0))
        idx = idx[np.argsort(labels[idx], kind="stable")]
        groups = np.split(idx, np.flatnonzero(np.diff(labels[idx])) + 1)
        radius = float(self.refine_distance) / float(self.unit)
        jobs = (
            delayed(_refine_job)(xyz[g], radius, self.refine_min_points) for g in groups
        )
        parts = Parallel(n_jobs=self.n_jobs, prefer="threads")(
            progress(jobs, verbose=self.verbose, desc="refine", total=len(groups))
        )
        labels = labels.copy()
        next_id = k
        for g, sub in zip(groups, parts):
            n_sub = int(sub.max()) + 1 if sub.size and sub.max() >= 0 else 0
            labels[g] = np.where(sub >= 0, sub + next_id, -1)
            next_id += n_sub
        return labels


class SceneSegmenter(ClusterMixin, BaseEstimator):
    """Ground filter then connected-component segmenter: a scan in, segments out.

    ``segment(points)`` returns the segments as a
    :class:`~sklearn_mls.SegmentArray` (all columns of the input, segment
    ``i`` holding the points labelled ``i``) and each input point's segment
    index (-1 for ground and discarded points), so per-segment predictions can
    be written back point by point. As a scikit-learn estimator it is a
    clusterer: ``fit`` sets ``labels_`` (the same per-point index).

    Parameters
    ----------
    ground_filter : estimator, "passthrough" or None, default=None
        Has ``fit_predict`` returning 1 for ground; ``None`` uses
        :class:`GroundFilter` with its defaults; ``"passthrough"`` takes the
        points as already ground-free.
    segmenter : estimator or None, default=None
        A clusterer (``fit`` then ``labels_``, -1 discarded); ``None`` uses
        :class:`ConnectedComponentSegmenter` with its defaults.
    verbose : int, default=0
        Print the time of each stage.

    Attributes
    ----------
    ground_filter_ : estimator or None
        The fitted ground filter (None for ``"passthrough"``).
    segmenter_ : estimator
        The fitted segmenter.
    ground_ : ndarray of bool, shape (n_points,)
        Ground mask.
    labels_ : ndarray of int64, shape (n_points,)
        Segment index per point, -1 for ground and discarded points.
    segments_ : SegmentArray
        The segments.
    n_segments_ : int
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import SceneSegmenter, ConnectedComponentSegmenter
    >>> rng = np.random.default_rng(0)
    >>> xy, z = rng.uniform(0, 20, (8000, 2)), rng.normal(0, 0.01, 8000)
    >>> road = np.column_stack([xy, z])
    >>> pole = np.column_stack([rng.normal(5, 0.05, (600, 2)), rng.uniform(0, 4, 600)])
    >>> scene = SceneSegmenter(segmenter=ConnectedComponentSegmenter(min_points=200))
    >>> segments, index = scene.segment(np.vstack([road, pole]))
    >>> len(segments), int((index >= 0).sum()) > 500
    (1, True)
    """

    _parameter_constraints = {
        "ground_filter": [
            HasMethods(["fit_predict"]),
            StrOptions({"passthrough"}),
            None,
        ],
        "segmenter": [HasMethods(["fit"]), None],
        "verbose": ["verbose"],
    }

    def __init__(self, ground_filter=None, segmenter=None, *, verbose=0):
        self.ground_filter = ground_filter
        self.segmenter = segmenter
        self.verbose = verbose

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y=None):
        """Remove the ground of ``X`` and segment the rest.

        Parameters
        ----------
        X : array-like of shape (n_points, d)
        y : None
            Ignored.

        Returns
        -------
        self
        """
        X = _check_points(self, validate_data(self, X, dtype=_DTYPES))
        n = X.shape[0]
        t0 = time.perf_counter()
        if isinstance(self.ground_filter, str):
            self.ground_filter_ = None
            ground = np.zeros(n, dtype=bool)
        else:
            gf = (
                GroundFilter()
                if self.ground_filter is None
                else clone(self.ground_filter)
            )
            ground = np.asarray(gf.fit_predict(X)) == 1
            self.ground_filter_ = gf
        t1 = time.perf_counter()
        seg = (
            ConnectedComponentSegmenter()
            if self.segmenter is None
            else clone(self.segmenter)
        )
        rest = np.flatnonzero(~ground)
        labels = np.full(n, -1, dtype=np.int64)
        if rest.size:
            seg.fit(X[rest])
            labels[rest] = seg.labels_
        self.segmenter_ = seg
        t2 = time.perf_counter()
        if self.verbose:
            print(
                f"[SceneSegmenter] ground {ground.sum()} of {n} points in "
                f"{t1 - t0:.2f} s; segmentation in {t2 - t1:.2f} s"
            )
        self.ground_ = ground
        self.labels_ = labels
        self.segments_ = _segments_from_labels(X, labels)
        self.n_segments_ = len(self.segments_)
        return self

    def segment(self, X):
        """Segment the scan ``X``.

        Parameters
        ----------
        X : array-like of shape (n_points, d)

        Returns
        -------
        segments : SegmentArray
            Segment ``i`` holds the points labelled ``i``, in input order.
        index : ndarray of int64, shape (n_points,)
            Segment of each point, -1 for ground and discarded points.
        """
        self.fit(X)
        return self.segments_, self.labels_


def _segments_from_labels(X, labels):
    """Group the rows of ``X`` by label (>= 0) into a SegmentArray."""
    kept = np.flatnonzero(labels >= 0)
    order = kept[np.argsort(labels[kept], kind="stable")]
    k = int(labels.max()) + 1 if kept.size else 0
    offsets = np.zeros(k + 1, dtype=np.int64)
    if k:
        np.cumsum(np.bincount(labels[kept], minlength=k), out=offsets[1:])
    return SegmentArray(np.asarray(X)[order], offsets)
