"""Global shape features of whole segments (a fast, simple baseline)."""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from .base import SegmentInputMixin
from .utils._sklearn import _fit_context

__all__ = ["GlobalShapeFeatures"]

_FEATURES = (
    "height",
    "extent_major",
    "extent_minor",
    "z_std",
    "linearity",
    "planarity",
    "scattering",
    "verticality",
    "log_n_points",
    "z_centroid_rel",
    "radial_std",
)


def _segment_min_max(values, ids, offsets):
    """Smallest and largest of ``values`` in each segment (``inf`` / ``-inf``
    where empty)."""
    n = len(offsets) - 1
    lens = np.diff(offsets)
    if n and lens.min() > 0 and offsets[0] == 0:
        # contiguous segments: one reduction per segment, not one per point
        start = np.asarray(offsets[:-1], dtype=np.intp)
        return np.minimum.reduceat(values, start), np.maximum.reduceat(values, start)
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    np.minimum.at(lo, ids, values)
    np.maximum.at(hi, ids, values)
    return lo, hi


def _shape_features(points, offsets, with_count):
    """Vectorised per-segment features over the flat arrays (no Python loop)."""
    n = len(offsets) - 1
    lens = np.diff(offsets).astype(np.float64)
    ids = np.repeat(np.arange(n), np.diff(offsets))
    xyz = points[:, :3].astype(np.float64, copy=False)

    def seg_sum(v):
        return np.bincount(ids, weights=v, minlength=n)

    mean = np.stack([seg_sum(xyz[:, j]) for j in range(3)], axis=1) / lens[:, None]
    c = xyz - mean[ids]
    cov = np.empty((n, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = seg_sum(c[:, a] * c[:, b]) / lens
    evals, evecs = np.linalg.eigh(cov)  # ascending
    evals = np.clip(evals, 0.0, None)
    l1, l2, l3 = evals[:, 2], evals[:, 1], evals[:, 0]
    denom = np.where(l1 > 0, l1, 1.0)
    linearity = (l1 - l2) / denom
    planarity = (l2 - l3) / denom
    scattering = l3 / denom
    verticality = np.abs(evecs[:, 2, 2])  # |z| of the principal axis
    few = lens < 3  # no plane, no scatter: the eigenvalue features are 0
    for values in (linearity, planarity, scattering, verticality):
        values[few] = 0.0

    zmin, zmax = _segment_min_max(xyz[:, 2], ids, offsets)
    height = zmax - zmin

    # horizontal extents along the principal horizontal axes
    cxx, cyy, cxy = cov[:, 0, 0], cov[:, 1, 1], cov[:, 0, 1]
    angle = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    ca, sa = np.cos(angle)[ids], np.sin(angle)[ids]
    u = c[:, 0] * ca + c[:, 1] * sa
    v = -c[:, 0] * sa + c[:, 1] * ca
    umin, umax = _segment_min_max(u, ids, offsets)
    vmin, vmax = _segment_min_max(v, ids, offsets)
    ext_a, ext_b = umax - umin, vmax - vmin
    major, minor = np.maximum(ext_a, ext_b), np.minimum(ext_a, ext_b)

    z_std = np.sqrt(np.clip(cov[:, 2, 2], 0, None))
    z_rel = (mean[:, 2] - zmin) / np.where(height > 0, height, 1.0)
    radial = np.sqrt(seg_sum(c[:, 0] ** 2 + c[:, 1] ** 2) / lens)
    cols = [
        height,
        major,
        minor,
        z_std,
        linearity,
        planarity,
        scattering,
        verticality,
        np.log(lens),
        z_rel,
        radial,
    ]
    out = np.stack(cols, axis=1)
    if not with_count:
        out = np.delete(out, _FEATURES.index("log_n_points"), axis=1)
    return out


class GlobalShapeFeatures(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Describe each segment by a few global shape features.

    Height, horizontal extents along the principal axes, vertical spread,
    eigenvalue features of the 3-D covariance (linearity, planarity,
    scattering), verticality of the principal axis, point count (log),
    relative height of the centroid and horizontal spread. A fast baseline
    and the features of the simulator's realism benchmark; the thesis' local
    features are :class:`~sklearn_mls.PFHExtractor` +
    :class:`~sklearn_mls.BagOfFeaturesEncoder`.

    Parameters
    ----------
    with_count : bool, default=True
        Include ``log_n_points`` (sensor-dependent: drop it to compare
        sensors on shape alone).

    Attributes
    ----------
    n_features_out_ : int
        Number of output features.

    Notes
    -----
    Needs at least 1 point per segment (fewer raise ``ValueError``); with
    fewer than 3 points the eigenvalue features (linearity, planarity,
    scattering, verticality) are 0. Invariant to point
    order and translation; rotation about z changes nothing but the
    floating-point round-off.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import GlobalShapeFeatures
    >>> rng = np.random.default_rng(0)
    >>> pole = rng.normal(size=(50, 3)) * [0.05, 0.05, 2.0]
    >>> GlobalShapeFeatures().fit_transform([pole]).shape
    (1, 11)
    """

    _segment_translation_invariant = True
    _segment_rtol = 1e-6

    _parameter_constraints = {"with_count": ["boolean"]}

    def __init__(self, with_count=True):
        self.with_count = with_count

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Validate the segments; nothing is learnt.

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays
            Segments, ``x, y, z`` first, of at least one point each.
        y : None
            Ignored.

        Returns
        -------
        self
        """
        self._validate_segments(X)
        self.n_features_out_ = len(self._names())
        return self

    def _names(self):
        names = list(_FEATURES)
        if not self.with_count:
            names.remove("log_n_points")
        return names

    def transform(self, X):
        """Features of each segment, shape ``(n_segments, n_features_out_)``."""
        check_is_fitted(self)
        seg = self._validate_segments(X)
        return _shape_features(seg.points, seg.offsets, self.with_count)

    def get_feature_names_out(self, input_features=None):
        check_is_fitted(self)
        return np.asarray(self._names(), dtype=object)
