"""Scene segmentation: a ground filter, then a connected-component segmenter.

A scan is one ``(n_points, d)`` array (x, y, z first, attributes after). The
scene estimators take it as scikit-learn takes any data set (points as rows),
so they pass :func:`sklearn.utils.estimator_checks.check_estimator`:

- :class:`~sklearn_mls.GroundFilter` (in :mod:`sklearn_mls._ground`) labels
  ground points 1 and others 0;
- :class:`~sklearn_mls.ConnectedComponentSegmenter` (in
  :mod:`sklearn_mls._components`) is a clusterer like
  :class:`sklearn.cluster.DBSCAN` (``fit``, ``labels_``, ``fit_predict``; -1
  for discarded points);
- :class:`SceneSegmenter`, here, chains the two; ``segment(points)`` returns
  a :class:`~sklearn_mls.SegmentArray` and each point's segment index, so
  per-segment predictions can be written back point by point.

:func:`make_scene_segmenter` builds the scene segmenter the command line uses,
from a preset (``"mobile"`` for dense side-on scans, ``"airborne"`` for sparse
top-down ones, ``"auto"`` choosing by :func:`scan_density`).
"""

from __future__ import annotations

import time

import numpy as np
from sklearn.base import BaseEstimator, ClusterMixin, clone

from ._components import ConnectedComponentSegmenter
from ._ground import GroundFilter
from ._scene_presets import AIRBORNE_DENSITY, SEGMENTATION_PRESETS
from ._segments import SegmentArray
from .utils._sklearn import HasMethods, StrOptions, _fit_context
from .utils._spatial import validate_scan_points

__all__ = [
    "AIRBORNE_DENSITY",
    "SEGMENTATION_PRESETS",
    "SceneSegmenter",
    "make_scene_segmenter",
    "scan_density",
]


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
            The scan's points as rows, x, y, z first.
        y : None
            Ignored.

        Returns
        -------
        self
        """
        X = validate_scan_points(self, X)
        n = X.shape[0]
        seg = (
            ConnectedComponentSegmenter()
            if self.segmenter is None
            else clone(self.segmenter)
        )
        if hasattr(seg, "_validate_params"):
            seg._validate_params()  # a bad parameter stops before the ground filter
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
            The scan, as for :meth:`fit` (which this calls).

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


def scan_density(xyz):
    """Points per square metre of a scan over its horizontal bounding box.

    Examples
    --------
    >>> import numpy as np
    >>> scan_density(np.array([[0.0, 0, 0], [10, 0, 1], [10, 10, 0], [0, 10, 2]]))
    0.04
    """
    xyz = np.asarray(xyz)
    # column by column: several times faster than reducing over axis 0
    span = [np.ptp(xyz[:, 0]), np.ptp(xyz[:, 1])]
    area = max(float(span[0]) * float(span[1]), 1.0)
    return len(xyz) / area


def make_scene_segmenter(
    preset="auto",
    *,
    points=None,
    density=None,
    max_distance=None,
    min_points=None,
    max_extent=None,
    cell_size=0.5,
    max_window=16.0,
    ground_threshold=0.2,
    ground=True,
    n_jobs=None,
    verbose=0,
):
    """The scene segmenter ``sklearn-mls segment`` and ``predict`` use.

    Parameters
    ----------
    preset : {"auto", "mobile", "airborne"}, default="auto"
        Connected-component parameters (:data:`SEGMENTATION_PRESETS`);
        ``"auto"``: ``"airborne"`` when the density is below
        :data:`AIRBORNE_DENSITY` points per square metre, else ``"mobile"``.
    points : array-like of shape (n_points, >=2), default=None
        The scan (metres), to measure its density for ``"auto"``.
    density : float, default=None
        Points per square metre, instead of measuring ``points``.
    max_distance, min_points, max_extent : default=None
        Override the preset (``max_extent=0``: no limit).
    cell_size, max_window, ground_threshold : float
        :class:`~sklearn_mls.GroundFilter` parameters (``threshold`` is
        ``ground_threshold``).
    ground : bool, default=True
        ``False``: the scan has no ground (``"passthrough"``).
    n_jobs, verbose
        Of both estimators.

    Returns
    -------
    segmenter : SceneSegmenter
        Unfitted.
    preset : str
        The preset used (``"mobile"`` or ``"airborne"``).

    Examples
    --------
    >>> scene, preset = make_scene_segmenter("auto", density=8.0)
    >>> preset, scene.segmenter.max_distance
    ('airborne', 1.5)
    """
    if preset == "auto":
        if density is None:
            if points is None:
                raise ValueError("preset='auto' needs points or density.")
            density = scan_density(points)
        preset = "airborne" if density < AIRBORNE_DENSITY else "mobile"
    if preset not in SEGMENTATION_PRESETS:
        raise ValueError(
            f"preset must be 'auto' or one of {sorted(SEGMENTATION_PRESETS)}, "
            f"got {preset!r}."
        )
    params = dict(SEGMENTATION_PRESETS[preset])
    overrides = dict(
        max_distance=max_distance, min_points=min_points, max_extent=max_extent
    )
    params.update({k: v for k, v in overrides.items() if v is not None})
    if params["max_extent"] == 0:
        params["max_extent"] = None
    gf = (
        GroundFilter(
            cell_size=cell_size,
            max_window=max_window,
            threshold=ground_threshold,
            n_jobs=n_jobs,
            verbose=verbose,
        )
        if ground
        else "passthrough"
    )
    seg = ConnectedComponentSegmenter(**params, n_jobs=n_jobs, verbose=verbose)
    return SceneSegmenter(gf, seg), preset
