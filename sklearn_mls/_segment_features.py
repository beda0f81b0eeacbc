"""One fixed-length description of each segment: global shape, height and
width profiles, occupancy, and optional multi-scale local descriptors."""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from ._bof import BagOfFeaturesEncoder
from ._normals import estimate_normals
from ._pfh import PFHExtractor
from ._segments import SegmentArray
from ._shape import _FEATURES as _SHAPE_FEATURES
from ._shape import _shape_features
from .base import SegmentInputMixin
from .utils._sklearn import N_JOBS, Interval, StrOptions, _fit_context
from .utils._unique import unique_sorted

__all__ = ["SegmentFeatures"]

_QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
_SLICE_FEATURES = ("std_major", "std_minor", "offset")
_N_NORMAL_BINS = 5
_OCCUPANCY_FEATURES = (
    "footprint_area",
    "volume",
    "footprint_fill",
    "volume_fill",
    "n_levels",
)


# ------------------------------------------------------------------ kernels
def _ids(offsets):
    return np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))


def _segment_quantiles(values, ids, n):
    """Quantiles ``_QUANTILES`` of ``values`` per segment id (linear
    interpolation; 0 for a segment without values)."""
    order = np.lexsort((values, ids))
    v, sid = values[order], ids[order]
    lens = np.bincount(sid, minlength=n)
    start = np.concatenate(([0], np.cumsum(lens)[:-1]))
    last = np.maximum(lens - 1, 0)
    out = np.zeros((n, len(_QUANTILES)))
    has = lens > 0
    if not has.any():
        return out
    for j, q in enumerate(_QUANTILES):
        pos = q * last[has]
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, last[has])
        frac = pos - lo
        s0 = start[has]
        out[has, j] = v[s0 + lo] * (1 - frac) + v[s0 + hi] * frac
    return out


def _height_quantiles(z, zmin, offsets):
    """Quantiles of ``z - zmin`` per segment (linear interpolation)."""
    ids = _ids(offsets)
    return _segment_quantiles(z - zmin[ids], ids, len(offsets) - 1)


def _level(z, zmin, height, ids, n_levels):
    """Equal-height level of each point within its segment (0 .. n_levels-1)."""
    h = np.where(height > 0, height, 1.0)[ids]
    lev = np.floor((z - zmin[ids]) / h * n_levels).astype(np.int64)
    return np.clip(lev, 0, n_levels - 1)


def _height_profile(z, zmin, height, offsets, n_bins):
    """Share of each segment's points in ``n_bins`` equal-height bins."""
    ids = _ids(offsets)
    n = len(offsets) - 1
    key = ids * n_bins + _level(z, zmin, height, ids, n_bins)
    counts = np.bincount(key, minlength=n * n_bins).reshape(n, n_bins)
    return counts / np.diff(offsets)[:, None]


def _slice_features(xyz, zmin, height, offsets, n_slices):
    """Horizontal spread of each of ``n_slices`` equal-height slices.

    Per slice: the standard deviations along its principal horizontal axes
    and the horizontal distance of its centroid from the segment's (metres;
    0 for an empty slice). Invariant to rotation about z and translation.
    """
    ids = _ids(offsets)
    n = len(offsets) - 1
    m = n * n_slices
    key = ids * n_slices + _level(xyz[:, 2], zmin, height, ids, n_slices)
    cnt = np.bincount(key, minlength=m).astype(np.float64)
    safe = np.where(cnt > 0, cnt, 1.0)
    lens = np.diff(offsets).astype(np.float64)
    seg_mean = np.stack(
        [np.bincount(ids, xyz[:, j], minlength=n) / lens for j in range(2)], axis=1
    )
    c = xyz[:, :2] - seg_mean[ids]  # centred on the segment: no cancellation
    mx = np.bincount(key, c[:, 0], minlength=m) / safe
    my = np.bincount(key, c[:, 1], minlength=m) / safe
    dx, dy = c[:, 0] - mx[key], c[:, 1] - my[key]
    sxx = np.bincount(key, dx * dx, minlength=m) / safe
    syy = np.bincount(key, dy * dy, minlength=m) / safe
    sxy = np.bincount(key, dx * dy, minlength=m) / safe
    half = 0.5 * (sxx + syy)
    root = np.sqrt(np.clip(0.25 * (sxx - syy) ** 2 + sxy**2, 0, None))
    major = np.sqrt(np.clip(half + root, 0, None))
    minor = np.sqrt(np.clip(half - root, 0, None))
    offset = np.hypot(mx, my)
    out = np.stack([major, minor, offset], axis=1).reshape(n, n_slices * 3)
    return out


def _occupancy(xyz, zmin, height, offsets, cell):
    """Occupied-cell measures of each segment (robust to point density).

    Cells of size ``cell`` in the frame of the segment's principal
    horizontal axes, centred on its bounding-box centre (so the counts do
    not depend on a rotation about z or a translation, up to points on cell
    boundaries): footprint area (m2), occupied volume (m3), their fill of
    the bounding rectangle and box, and the number of occupied height
    levels.
    """
    ids = _ids(offsets)
    n = len(offsets) - 1
    lens = np.diff(offsets).astype(np.float64)
    mean = np.stack(
        [np.bincount(ids, xyz[:, j], minlength=n) / lens for j in range(2)], axis=1
    )
    c = xyz[:, :2] - mean[ids]
    sxx = np.bincount(ids, c[:, 0] ** 2, minlength=n)
    syy = np.bincount(ids, c[:, 1] ** 2, minlength=n)
    sxy = np.bincount(ids, c[:, 0] * c[:, 1], minlength=n)
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    ca, sa = np.cos(angle)[ids], np.sin(angle)[ids]
    uv = np.stack([c[:, 0] * ca + c[:, 1] * sa, -c[:, 0] * sa + c[:, 1] * ca], 1)
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    for j in range(2):
        np.minimum.at(lo[:, j], ids, uv[:, j])
        np.maximum.at(hi[:, j], ids, uv[:, j])
    centre = 0.5 * (lo + hi)
    iuv = np.rint((uv - centre[ids]) / cell).astype(np.int64)
    iz = np.floor((xyz[:, 2] - zmin[ids]) / cell).astype(np.int64)
    span = int(max(np.abs(iuv).max(initial=0), iz.max(initial=0))) + 1
    w = 2 * span + 1
    foot_key = (ids * w + iuv[:, 0] + span) * w + iuv[:, 1] + span
    cells = unique_sorted(foot_key)
    n_cells = np.bincount(cells // (w * w), minlength=n)
    vox = unique_sorted(foot_key * w + iz)
    n_vox = np.bincount(vox // (w**3), minlength=n)
    levels = unique_sorted(ids * w + iz)
    n_levels = np.bincount(levels // w, minlength=n)
    area = n_cells * cell**2
    volume = n_vox * cell**3
    # the cells the rounding about the centre can reach: 2 * round(half
    # extent / cell) + 1 per axis, so neither fill exceeds 1
    rect = np.prod(2 * np.rint(0.5 * (hi - lo) / cell) + 1, axis=1) * cell**2
    box = rect * (np.floor(height / cell) + 1) * cell
    return np.stack([area, volume, area / rect, volume / box, n_levels * 1.0], 1)


def _even_subsample(seg, max_points):
    """Every ``m``-th point of each segment larger than ``max_points``.

    Points are taken in their ``(u, v, z)`` lexicographic order, ``u`` and
    ``v`` the coordinates along the segment's principal horizontal axes
    (:func:`_principal_frame`), with the stride ``m = ceil(n /
    max_points)``: the choice depends on the points, not on their order in
    the input nor on a rotation about z or a translation of the segment,
    and keeps between ``max_points / 2`` and ``max_points`` of them (evenly
    along the segment). Smaller segments are kept whole.
    """
    off = np.asarray(seg.offsets, dtype=np.int64)
    lens = np.diff(off)
    big = np.flatnonzero(lens > max_points)
    if not big.size:
        return seg
    xyz = seg.points
    keep = np.ones(len(xyz), dtype=bool)
    counts = lens.copy()
    for i in big:  # only the large segments are sorted, each on its own
        a, b = off[i], off[i + 1]
        u, v = _principal_frame(xyz[a:b, :2])
        order = np.lexsort((xyz[a:b, 2], v, u))
        taken = order[:: -(-(b - a) // max_points)]  # stride: ceil
        keep[a:b] = False
        keep[a + taken] = True
        counts[i] = taken.size
    new_off = np.concatenate(([0], np.cumsum(counts)))
    return SegmentArray(xyz[np.flatnonzero(keep)], new_off, seg.columns)


def _principal_frame(xy):
    """Coordinates ``(u, v)`` of the points ``xy`` along their principal
    horizontal axes, from their centroid; each axis points to the side its
    coordinates are skewed to (a rotation about z or a translation of the
    points gives the same ``u, v`` up to round-off)."""
    c = xy - xy.mean(axis=0)
    cov = c.T @ c
    angle = 0.5 * np.arctan2(2 * cov[0, 1], cov[0, 0] - cov[1, 1])
    ca, sa = np.cos(angle), np.sin(angle)
    u = c[:, 0] * ca + c[:, 1] * sa
    v = -c[:, 0] * sa + c[:, 1] * ca
    u = -u if np.sum(u**3) < 0 else u
    v = -v if np.sum(v**3) < 0 else v
    return u, v


def _surface_features(seg, k, max_points, n_jobs):
    """Local surface shape of each segment, from PCA of point neighbourhoods.

    For every point, the covariance of its ``k`` nearest points of the same
    segment gives a normal and the surface variation ``l0 / (l0 + l1 +
    l2)`` (:func:`~sklearn_mls.estimate_normals`). Per segment: the share of
    points in 5 equal bins of ``|n_z|`` (0 = a wall, 1 = a roof) and their
    mean, then the quantiles and the mean of the surface variation (near 0
    on a car's panels, larger in foliage). Points whose neighbourhood has
    fewer than 3 points are left out; a segment with none gets zeros.
    Counts of neighbours, not radii, so the measure adapts to the point
    density (a near object is sampled far more densely than a far one).
    A segment of more than ``max_points`` points is described by an even
    subsample of about that many (:func:`_even_subsample`), which bounds
    the cost on dense scans.
    """
    if max_points:
        seg = _even_subsample(seg, max_points)
    off = np.asarray(seg.offsets, dtype=np.int64)
    n = len(off) - 1
    normals, curv = estimate_normals(
        seg, k=k, orient="up", return_curvature=True, n_jobs=n_jobs
    )
    ids = _ids(off)
    ok = np.isfinite(curv) & np.isfinite(normals[:, 2])
    ids, nz, curv = ids[ok], np.abs(normals[ok, 2]), curv[ok]
    cnt = np.bincount(ids, minlength=n).astype(np.float64)
    safe = np.where(cnt > 0, cnt, 1.0)
    b = np.minimum((nz * _N_NORMAL_BINS).astype(np.int64), _N_NORMAL_BINS - 1)
    hist = np.bincount(ids * _N_NORMAL_BINS + b, minlength=n * _N_NORMAL_BINS).reshape(
        n, _N_NORMAL_BINS
    )
    return np.column_stack(
        [
            hist / safe[:, None],
            np.bincount(ids, nz, minlength=n) / safe,
            _segment_quantiles(curv, ids, n),
            np.bincount(ids, curv, minlength=n) / safe,
        ]
    )


# -------------------------------------------------------------- estimator
def _encode(bof, desc, seg):
    """Bag-of-features words of each segment; 0 for a segment under 3 points
    (its descriptors are placeholders of 0, not a surface)."""
    words = bof.transform(desc)
    words[seg.lengths < 3] = 0.0
    return words


class SegmentFeatures(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Describe each segment by global shape, profiles and local descriptors.

    The union of what classifies street objects from mobile lidar, each part
    switchable and each usable on its own (coordinates in metres, z up). The
    default is the global shape part and the surface part: in
    ``benchmarks/bench_real.py`` and ``benchmarks/bench_sim2real.py`` the
    surface part lifted real mobile lidar (LiDARNet), real airborne lidar
    (DALES) and simulated-to-real street scans, while the other parts gained
    nothing on LiDARNet and lost in transfer between scanners, where the
    height and width profiles of one viewpoint do not carry over; they help
    within one airborne or simulated data set and are options. Between an
    airborne and a mobile scanner with no target labels, the surface part
    does not carry over either (an aircraft sees roofs, a street scanner
    sides): there ``surface_k=0`` (the shape part alone) transfers far
    better:

    - ``shape``: the global shape features of
      :class:`~sklearn_mls.GlobalShapeFeatures` (height, principal
      horizontal extents, eigenvalue features, verticality, ...).
    - ``surface_k``: local surface shape from PCA normals of each point's
      ``surface_k`` nearest neighbours: the distribution of ``|n_z|`` (walls,
      roofs) and quantiles of the surface variation (smooth panels against
      foliage). Neighbour counts, not radii, so it adapts to the density.
    - ``height_quantiles``: heights above the segment's lowest point at
      which 10, 25, 50, 75 and 90 % of its points lie (metres).
    - ``height_bins``: the vertical profile, the share of points in that
      many equal-height bins (a density-normalised histogram).
    - ``n_slices``: per equal-height slice, the standard deviations along
      its principal horizontal axes and its centroid's horizontal offset
      from the segment's centroid (a width profile: crown on a trunk, arm
      of a street light, a car's roof).
    - ``occupancy``: footprint area, occupied volume, their fill of the
      bounding rectangle / box and the number of occupied levels, counted
      on cells of ``cell_size`` metres, so they do not grow with the point
      density (a near object has many more points than a far one).
    - ``local``: bag-of-features histograms of FPFH or PFH descriptors at
      each radius of ``radii`` (:class:`~sklearn_mls.PFHExtractor` then
      :class:`~sklearn_mls.BagOfFeaturesEncoder`, one vocabulary per
      radius).

    Every part is invariant to point order, translation and rotation about
    z (up to float round-off and points on a cell boundary). The point count
    is left out unless ``with_count``: it depends on the range and the
    sensor, which hurts a model trained on one scanner and applied to
    another.

    Parameters
    ----------
    shape : bool, default=True
        Include the global shape features.
    with_count : bool, default=False
        Include ``log_n_points`` among the shape features.
    surface_k : int, default=20
        Neighbours of the surface part (at least 3); 0 leaves it out.
    surface_max_points : int or None, default=2048
        The surface part of a segment with more points is computed on an
        even subsample of about this many (its cost is linear in the
        points; dense near objects of a scan have tens of thousands).
        ``None``: every point.
    height_quantiles : bool, default=False
        Include the height quantiles.
    height_bins : int, default=0
        Bins of the vertical profile (e.g. 8); 0 leaves it out.
    n_slices : int, default=0
        Slices of the width profile (e.g. 4); 0 leaves it out.
    occupancy : bool, default=False
        Include the occupied-cell measures.
    cell_size : float, default=0.25
        Cell edge of the occupancy measures (metres).
    local : {"none", "fpfh", "pfh"}, default="none"
        Local descriptors to encode. ``"none"``: global features only (the
        measured default: as accurate on real mobile lidar and many times
        faster, see ``benchmarks/bench_real.py``).
    radii : tuple of float, default=(0.25, 0.5)
        Neighbourhood radii (metres) of the local descriptors.
    n_words : int, default=20
        Vocabulary size per radius.
    assignment : {"hard", "soft"}, default="soft"
        Word assignment of the bag of features.
    max_descriptors : int, default=50_000
        Descriptors each vocabulary is fitted on (a random sample).
    random_state : int, RandomState instance or None, default=None
        Seed of the vocabularies' sampling and k-means.
    n_jobs : int, default=None
        Threads of the local descriptors (see
        :class:`~sklearn_mls.PFHExtractor`).

    Attributes
    ----------
    n_features_out_ : int
        Number of output features.
    feature_names_out_ : ndarray of str
        Output feature names.
    local_extractors_ : list of (PFHExtractor, BagOfFeaturesEncoder)
        The fitted local stages, one pair per radius (empty without
        ``local``).

    Notes
    -----
    Segments need at least 1 point (fewer raise ``ValueError`` naming the
    segment); with fewer than 3 points the eigenvalue and surface features
    are 0 and the local histograms are 0. Columns after ``x, y, z`` are ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import SegmentFeatures
    >>> rng = np.random.default_rng(0)
    >>> pole = rng.normal(size=(200, 3)) * [0.05, 0.05, 2.0]
    >>> bush = rng.normal(size=(200, 3)) * [0.6, 0.5, 0.4]
    >>> F = SegmentFeatures().fit_transform([pole, bush])
    >>> F.shape
    (2, 22)
    >>> SegmentFeatures(height_quantiles=True, height_bins=8, n_slices=4,
    ...                 occupancy=True).fit([pole, bush]).n_features_out_
    52
    >>> SegmentFeatures(local="fpfh", n_words=4, random_state=0).fit(
    ...     [pole, bush]).n_features_out_
    30
    """

    _segment_translation_invariant = True
    _segment_rtol = 1e-6

    _parameter_constraints = {
        "shape": ["boolean"],
        "with_count": ["boolean"],
        "surface_k": [Interval(numbers.Integral, 0, None, closed="left")],
        "surface_max_points": [
            Interval(numbers.Integral, 1, None, closed="left"),
            None,
        ],
        "height_quantiles": ["boolean"],
        "height_bins": [Interval(numbers.Integral, 0, None, closed="left")],
        "n_slices": [Interval(numbers.Integral, 0, None, closed="left")],
        "occupancy": ["boolean"],
        "cell_size": [Interval(numbers.Real, 0, None, closed="neither")],
        "local": [StrOptions({"none", "fpfh", "pfh"})],
        "radii": ["array-like"],
        "n_words": [Interval(numbers.Integral, 1, None, closed="left")],
        "assignment": [StrOptions({"hard", "soft"})],
        "max_descriptors": [Interval(numbers.Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
        "n_jobs": N_JOBS,
    }

    def __init__(
        self,
        *,
        shape=True,
        with_count=False,
        surface_k=20,
        surface_max_points=2048,
        height_quantiles=False,
        height_bins=0,
        n_slices=0,
        occupancy=False,
        cell_size=0.25,
        local="none",
        radii=(0.25, 0.5),
        n_words=20,
        assignment="soft",
        max_descriptors=50_000,
        random_state=None,
        n_jobs=None,
    ):
        self.shape = shape
        self.with_count = with_count
        self.surface_k = surface_k
        self.surface_max_points = surface_max_points
        self.height_quantiles = height_quantiles
        self.height_bins = height_bins
        self.n_slices = n_slices
        self.occupancy = occupancy
        self.cell_size = cell_size
        self.local = local
        self.radii = radii
        self.n_words = n_words
        self.assignment = assignment
        self.max_descriptors = max_descriptors
        self.random_state = random_state
        self.n_jobs = n_jobs

    # ------------------------------------------------------------- fit
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the local vocabularies (if any) from the segments.

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays
            Segments, ``x, y, z`` first (metres, z up).
        y : ignored

        Returns
        -------
        self : SegmentFeatures
        """
        self._fit(X)
        return self

    @_fit_context(prefer_skip_nested_validation=True)
    def fit_transform(self, X, y=None):
        """Fit, then return the features (the descriptors computed once).

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays
        y : ignored

        Returns
        -------
        F : ndarray of shape (n_segments, n_features_out)
        """
        return self._fit(X, return_features=True)

    def _fit(self, X, return_features=False):
        seg = self._validate_segments(X)
        if 0 < self.surface_k < 3:
            raise ValueError(
                f"surface_k must be 0 (no surface part) or at least 3 neighbours, "
                f"got {self.surface_k}."
            )
        radii = self._check_radii()
        names = self._global_names()
        if not names and self.local == "none":
            raise ValueError(
                "SegmentFeatures: every part is switched off; enable at least one "
                "of shape, surface_k, height_quantiles, height_bins, n_slices, "
                "occupancy, local."
            )
        parts = [self._global(seg)] if return_features else []
        # built aside and assigned with the names below: a fit that raises
        # leaves the estimator as it was
        extractors = []
        if self.local != "none":
            rs = check_random_state(self.random_state)
            for r in radii:
                pfh = PFHExtractor(
                    radius=r, feature=self.local, dtype="float64", n_jobs=self.n_jobs
                ).fit(seg)
                desc = pfh.transform(seg)
                if desc.n_rows < self.n_words:
                    raise ValueError(
                        f"X has {desc.n_rows} points in all; local descriptors "
                        f"need at least n_words={self.n_words}."
                    )
                bof = BagOfFeaturesEncoder(
                    self.n_words,
                    assignment=self.assignment,
                    max_descriptors=self.max_descriptors,
                    random_state=rs.randint(2**31 - 1),
                ).fit(desc)
                extractors.append((pfh, bof))
                names += [f"{self.local}_r{r:g}_word_{j}" for j in range(self.n_words)]
                if return_features:
                    parts.append(_encode(bof, desc, seg))
        self.local_extractors_ = extractors
        self.feature_names_out_ = np.asarray(names, dtype=object)
        self.n_features_out_ = len(names)
        if return_features:
            return np.hstack(parts)
        return None

    def _check_radii(self):
        radii = np.atleast_1d(np.asarray(self.radii, dtype=np.float64))
        if self.local != "none" and (
            radii.ndim != 1 or radii.size == 0 or not np.all(radii > 0)
        ):
            raise ValueError(
                f"radii must be a non-empty sequence of positive numbers, got "
                f"{self.radii!r}."
            )
        return [float(r) for r in radii]

    # ------------------------------------------------------- transform
    def transform(self, X):
        """Features of each segment.

        Parameters
        ----------
        X : SegmentArray or list of (n_points, d) arrays

        Returns
        -------
        F : ndarray of shape (n_segments, n_features_out)
        """
        check_is_fitted(self)
        seg = self._validate_segments(X)
        parts = [self._global(seg)]
        for pfh, bof in self.local_extractors_:
            parts.append(_encode(bof, pfh.transform(seg), seg))
        return np.hstack(parts)

    def _global(self, seg):
        xyz = np.ascontiguousarray(seg.points[:, :3], dtype=np.float64)
        off = np.asarray(seg.offsets, dtype=np.int64)
        n = len(off) - 1
        parts = []
        if self.shape:
            parts.append(_shape_features(xyz, off, self.with_count))
        if self.surface_k and n:
            parts.append(
                _surface_features(
                    seg, int(self.surface_k), self.surface_max_points, self.n_jobs
                )
            )
        need_z = (
            self.height_quantiles or self.height_bins or self.n_slices or self.occupancy
        )
        if need_z and n:
            zmin = np.minimum.reduceat(xyz[:, 2], off[:-1])
            height = np.maximum.reduceat(xyz[:, 2], off[:-1]) - zmin
            if self.height_quantiles:
                parts.append(_height_quantiles(xyz[:, 2], zmin, off))
            if self.height_bins:
                parts.append(
                    _height_profile(xyz[:, 2], zmin, height, off, self.height_bins)
                )
            if self.n_slices:
                parts.append(_slice_features(xyz, zmin, height, off, self.n_slices))
            if self.occupancy:
                parts.append(_occupancy(xyz, zmin, height, off, float(self.cell_size)))
        width = len(self._global_names())
        if not parts or not n:
            return np.zeros((n, width))
        return np.hstack(parts)

    def _global_names(self):
        names = []
        if self.shape:
            names += [
                f"shape_{f}"
                for f in _SHAPE_FEATURES
                if self.with_count or f != "log_n_points"
            ]
        if self.surface_k:
            names += [f"surface_nz_bin_{i}" for i in range(_N_NORMAL_BINS)]
            names += ["surface_nz_mean"]
            names += [f"surface_curv_q{round(q * 100):02d}" for q in _QUANTILES]
            names += ["surface_curv_mean"]
        if self.height_quantiles:
            names += [f"height_q{round(q * 100):02d}" for q in _QUANTILES]
        names += [f"height_bin_{i}" for i in range(self.height_bins)]
        names += [
            f"slice_{i}_{f}" for i in range(self.n_slices) for f in _SLICE_FEATURES
        ]
        if self.occupancy:
            names += list(_OCCUPANCY_FEATURES)
        return names

    def get_feature_names_out(self, input_features=None):
        """Names of the output features.

        Parameters
        ----------
        input_features : ignored

        Returns
        -------
        names : ndarray of str
        """
        check_is_fitted(self)
        return self.feature_names_out_.copy()
