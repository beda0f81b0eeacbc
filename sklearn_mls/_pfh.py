"""Point feature histograms (PFH) and fast PFH of segment points, PCL-exact."""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from . import _pfh_kernels as _k
from ._normals import NORMAL_COLUMNS, _check_viewpoint, _iter_blocks, _SortedBlock
from ._segments import RaggedArray, check_finite_columns
from .base import SegmentInputMixin
from .utils._precision import warn_if_float32_too_coarse
from .utils._progress import progress
from .utils._sklearn import N_JOBS, Interval, StrOptions, _fit_context
from .utils._spatial import n_threads, numba_threads
from .utils._spatial_kernels import voxel_keypoints

__all__ = ["PFHExtractor"]

_DEFAULT_CHUNK = 1 << 21


class PFHExtractor(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Local point feature histograms (PFH or FPFH) of every segment.

    For each point (dense, the default) or each keypoint of a segment, the
    descriptor histograms the Darboux-frame angles of the point pairs of its
    neighbourhood, exactly as PCL's ``PFHEstimation`` / ``FPFHEstimation``
    compute them. The output is one descriptor set per segment: the input of
    :class:`~sklearn_mls.BagOfFeaturesEncoder`.

    PCL conventions followed (``features/src/pfh.cpp`` ``computePairFeatures``
    and ``impl/pfh.hpp`` ``computePointPFHSignature``):

    - Neighbourhood: the ``k`` nearest points of the same segment *including*
      the query (PCL's ``setKSearch(k)``; ``k=6`` gives ``m = 6`` points and
      15 pairs), or every point within ``radius`` (``setRadiusSearch``), in
      ascending distance.
    - Pairs ``(p_a, p_b)``, ``b < a`` in neighbourhood order, ``p1 = p_a``,
      ``p2 = p_b``. The source ``s`` is the point whose normal makes the
      smaller angle with the connecting line: ``p1`` unless
      ``acos|n2 . d| < acos|n1 . d|`` (``d`` the unit line ``p2 - p1``), then
      the points swap. With ``u = n_s``, ``t`` the target:
      ``v = (p_t - p_s) x u`` normalised, ``w = u x v``,
      ``alpha = v . n_t``, ``phi = u . (p_t - p_s) / |p_t - p_s|``,
      ``theta = atan2(w . n_t, u . n_t)``. (PCL's ``v`` has the opposite
      sign of the formula printed in Rusu's thesis; PCL's is used.)
    - Binning: ``i = floor(n_bins * x)`` clamped to ``[0, n_bins - 1]`` with
      ``x = (theta + pi) / (2 pi)`` (``1 / (2 pi)`` rounded to float32, as
      PCL's ``d_pi_``), ``(alpha + 1) / 2`` and ``(phi + 1) / 2``; bin
      ``i_theta + n_bins i_alpha + n_bins**2 i_phi``; each pair adds
      ``100 / (m (m - 1) / 2)``. Degenerate pairs (coincident points, a line
      parallel to the source normal, a missing normal) are skipped *without*
      renormalising, as in PCL.
    - Round-off rules (where PCL's own result is decided by rounding): a
      difference of ``|cos|`` below ``1e-12`` in the source choice is a tie
      (no swap, PCL's rule for equal angles); ``w . n_t``, ``u . n_t``,
      ``alpha`` and ``phi`` within ``1e-12`` of 0 count as exact 0 (so
      opposite normals give ``theta = +pi``, not ``-pi`` by chance); exact
      kNN distance ties go to the earlier point in the canonical spatial
      order. Theta is binned by comparing directions with the bin
      boundaries instead of calling ``atan2`` (the same bins).
    - FPFH (``feature="fpfh"``): per point the SPFH (pairs query-neighbour,
      three ``n_bins`` sub-histograms, ``100 / (m - 1)`` per pair), then the
      FPFH of a query is the sum of its neighbours' SPFH weighted by
      ``1 / squared distance``, the query itself (distance 0) left out, each
      sub-histogram scaled to sum 100 -- PCL's ``weightPointSPFHSignature``
      (which, unlike Rusu's paper formula, does not add the query's own SPFH).

    Parameters
    ----------
    k : int, default=6
        Neighbourhood size, the query included (PCL's ``setKSearch``).
    radius : float, default=None
        When set, the neighbourhood is every point of the segment within
        ``radius`` (PCL's ``setRadiusSearch``) and ``k`` is ignored.
    n_bins : int, default=None
        Subdivisions per feature. ``None``: PCL's defaults, 5 for PFH
        (``5**3 = 125`` bins) and 11 for FPFH (``3 * 11 = 33`` bins).
    feature : {"pfh", "fpfh"}, default="pfh"
        Point feature histogram or fast point feature histogram.
    keypoints : float, default=None
        ``None``: a descriptor at every point (dense, as in the thesis). A
        voxel size: one descriptor per occupied voxel of a grid anchored at
        the segment's minimum corner, at the voxel's point nearest to the
        voxel centre; neighbourhoods still use every point.
    normals : {"auto", "estimate", "given"}, default="auto"
        ``"given"``: use the segment columns ``nx, ny, nz`` as they are
        (e.g. PCL's normals, for a like-for-like check); ``"estimate"``: PCA
        normals (:func:`~sklearn_mls.estimate_normals`); ``"auto"``: given
        when the input has those columns, estimated otherwise.
    normal_k : int, default=None
        Neighbourhood size of the normals; ``None`` uses ``k`` (or
        ``radius``), so one neighbour search serves both.
    orient : {"outward", "up", None}, default="outward"
        Orientation of estimated normals without a ``viewpoint``; see
        :func:`~sklearn_mls.estimate_normals`. ``"outward"`` keeps the
        descriptors rotation invariant.
    viewpoint : array-like of shape (3,), default=None
        Sensor position: estimated normals point towards it (PCL's rule).
    dtype : {"float32", "float64"}, default="float32"
        Output dtype (PCL stores histograms as float32; the computation is
        float64 throughout).
    chunk_size : int, default=None
        Segments are processed in blocks of about this many points (whole
        segments); ``None`` means ``2**21``. Bounds the temporaries.
    n_jobs : int, default=None
        Threads of the neighbour search and the kernels. ``None``: 1 unless
        in a :func:`joblib.parallel_config` context; ``-1`` all cores; a
        positive int that many (:func:`~sklearn_mls.utils._spatial.n_threads`).
        The output does not depend on it.
    verbose : int, default=0
        Progress bar over the blocks.

    Attributes
    ----------
    n_bins_ : int
        Subdivisions per feature in use.
    n_features_out_ : int
        Descriptor length (125 for PFH, 33 for FPFH with the defaults).
    feature_names_out_ : ndarray of str
        Descriptor column names, ``pfh_000 ...`` or ``fpfh_000 ...``.

    Notes
    -----
    Segment contract (``_segment_min_points = 3``, handled below it): a point
    whose neighbourhood has fewer than 3 points has no PCA normal (NaN), and
    every pair involving it is skipped; a neighbourhood of fewer than 2
    points has no pair. So segments of 1 or 2 points (with estimated normals)
    get all-zero descriptors, one per point; a segment with fewer than ``k``
    points uses all its points as the neighbourhood (``m = n``).

    Speed and memory: points are Morton-sorted within each segment; the k
    nearest neighbours come from an exact numba grid search on that order
    (cells are contiguous runs of the sorted points; tested against scipy's
    cKDTree), radius neighbourhoods from cKDTree; one search serves normals
    and descriptors; all kernels are compiled loops over the flat arrays,
    parallel over rows. Work proceeds in blocks of ``chunk_size`` points, so
    temporaries stay linear and bounded; :meth:`iter_transform` never holds
    more than one block's descriptors.

    Row ``i`` of a segment's descriptor set belongs to its point ``i`` (with
    ``keypoints``, the keypoints in input point order), as in PCL and
    Open3D; :meth:`iter_transform` with ``return_indices=True`` gives the
    point each row belongs to. Neighbourhoods are searched in a canonical
    spatial (Morton) order, so each point's descriptor does not depend on
    the order of the points (up to exact kNN ties): permuting a segment's
    points permutes its rows. Descriptors
    are invariant to translation and, with estimated ``"outward"`` normals,
    to rotation (keypoint voxels are axis-aligned, so keypoint selection is
    not rotation invariant).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import PFHExtractor
    >>> rng = np.random.default_rng(0)
    >>> segs = [rng.normal(size=(40, 3)), rng.normal(size=(25, 3))]
    >>> desc = PFHExtractor(k=6).fit_transform(segs)
    >>> desc.data.shape, desc.lengths.tolist()
    ((65, 125), [40, 25])
    >>> np.allclose(desc.data.sum(axis=1), 100, atol=1e-3)
    True
    """

    _segment_min_points = 3
    _segment_below_min = "handled"
    _segment_order_invariant = True
    _segment_rows_follow_points = True  # row order: the points' (or keypoints')
    _segment_translation_invariant = True
    _segment_rtol = 1e-6

    _parameter_constraints = {
        "k": [Interval(numbers.Integral, 1, None, closed="left")],
        "radius": [Interval(numbers.Real, 0, None, closed="neither"), None],
        "n_bins": [Interval(numbers.Integral, 1, None, closed="left"), None],
        "feature": [StrOptions({"pfh", "fpfh"})],
        "keypoints": [Interval(numbers.Real, 0, None, closed="neither"), None],
        "normals": [StrOptions({"auto", "estimate", "given"})],
        "normal_k": [Interval(numbers.Integral, 3, None, closed="left"), None],
        "orient": [StrOptions({"outward", "up"}), None],
        "viewpoint": ["array-like", None],
        "dtype": [StrOptions({"float32", "float64"}), type],
        "chunk_size": [Interval(numbers.Integral, 1, None, closed="left"), None],
        "n_jobs": N_JOBS,
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        k=6,
        radius=None,
        n_bins=None,
        feature="pfh",
        keypoints=None,
        normals="auto",
        normal_k=None,
        orient="outward",
        viewpoint=None,
        dtype="float32",
        chunk_size=None,
        n_jobs=None,
        verbose=0,
    ):
        self.k = k
        self.radius = radius
        self.n_bins = n_bins
        self.feature = feature
        self.keypoints = keypoints
        self.normals = normals
        self.normal_k = normal_k
        self.orient = orient
        self.viewpoint = viewpoint
        self.dtype = dtype
        self.chunk_size = chunk_size
        self.n_jobs = n_jobs
        self.verbose = verbose

    # ----------------------------------------------------------------- fit
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Validate the parameters and ``X``; nothing is learned.

        Parameters
        ----------
        X : SegmentArray, list of arrays or 1-D object array
            Segments ``(n_points, d)``, ``x, y, z`` first.
        y : None
            Ignored.

        Returns
        -------
        self : PFHExtractor
        """
        X = self._validate_segments(X)
        out_dtype = np.dtype(self.dtype)
        if out_dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype!r}.")
        if self.viewpoint is not None:
            _check_viewpoint(self.viewpoint, 1)
        self._normal_cols(X)  # raises for normals="given" without columns
        nb = (
            self.n_bins
            if self.n_bins is not None
            else (5 if self.feature == "pfh" else 11)
        )
        self.n_bins_ = int(nb)
        self.n_features_out_ = nb**3 if self.feature == "pfh" else 3 * nb
        width = max(3, len(str(self.n_features_out_ - 1)))
        self.feature_names_out_ = np.asarray(
            [f"{self.feature}_{i:0{width}d}" for i in range(self.n_features_out_)],
            dtype=object,
        )
        return self

    def _normal_cols(self, X):
        cols = list(X.columns)
        have = all(c in cols for c in NORMAL_COLUMNS)
        if self.normals == "given" and not have:
            raise ValueError(
                "X: normals='given' needs the segment columns 'nx', 'ny', 'nz'; got "
                f"columns {cols}. Pass a SegmentArray with them, or use "
                "normals='auto'."
            )
        if self.normals == "estimate" or not have:
            return None
        idx = [cols.index(c) for c in NORMAL_COLUMNS]
        check_finite_columns(X, idx, "normals", estimator=self)
        return idx

    # ----------------------------------------------------------- transform
    def transform(self, X):
        """Descriptor set of every segment.

        Parameters
        ----------
        X : SegmentArray, list of arrays or 1-D object array
            Segments ``(n_points, d)``, ``x, y, z`` first.

        Returns
        -------
        descriptors : RaggedArray
            ``descriptors[i]`` is the ``(n_i, n_features_out_)`` descriptor
            set of segment ``i`` (``n_i`` its number of points, or of
            keypoints), columns :attr:`feature_names_out_`.
        """
        check_is_fitted(self)
        X = self._validate_segments(X)
        dtype = np.dtype(self.dtype)
        if self.keypoints is None:
            data = np.empty((X.n_points, self.n_features_out_), dtype=dtype)
            for sl, desc, _ in self._iter(X, self._chunk(None), data):
                del sl, desc
            return RaggedArray(data, X.offsets, self.feature_names_out_)
        parts = [desc for _, desc, _ in self._iter(X, self._chunk(None), None)]
        return RaggedArray.concatenate(parts)

    def iter_transform(self, X, chunk_size=None, return_indices=False):
        """Descriptors chunk by chunk of whole segments, for huge inputs.

        Parameters
        ----------
        X : SegmentArray, list of arrays or 1-D object array
        chunk_size : int, default=None
            Points per chunk (whole segments, at least one per chunk);
            ``None`` uses the estimator's ``chunk_size``.
        return_indices : bool, default=False
            Also yield, for each descriptor row, the index of its point
            within its segment (int64, aligned with the rows).

        Yields
        ------
        segments : slice
            The segments of ``X`` this chunk covers.
        descriptors : RaggedArray
            Their descriptor sets, as :meth:`transform` returns them.
        indices : ndarray of int64
            Only with ``return_indices=True``.
        """
        check_is_fitted(self)
        X = self._validate_segments(X)
        for sl, desc, idx in self._iter(X, self._chunk(chunk_size), None):
            yield (sl, desc, idx) if return_indices else (sl, desc)

    def _chunk(self, chunk_size):
        if chunk_size is not None:
            return int(chunk_size)
        return int(self.chunk_size) if self.chunk_size is not None else _DEFAULT_CHUNK

    def _warn_precision(self, X):
        """Float32 points too coarse for the neighbourhoods warn once per call.

        The descriptors are computed from segment-local float64 coordinates
        (``_SortedBlock``), so only rounding already in float32 input matters.
        """
        pts = X.points
        if pts.dtype != np.float32 or X.n_points == 0:
            return
        if self.radius is not None:
            distance, what = float(self.radius), f"radius={self.radius}"
        else:
            # typical point spacing of a sampled surface: diagonal / sqrt(n)
            starts, lens = X.offsets[:-1], np.diff(X.offsets)
            xyz = pts[:, :3].astype(np.float64)
            ext = np.maximum.reduceat(xyz, starts, axis=0) - np.minimum.reduceat(
                xyz, starts, axis=0
            )
            many = lens > 1
            spacing = np.sqrt((ext[many] ** 2).sum(axis=1)) / np.sqrt(lens[many])
            if not spacing.size:
                return
            distance = float(np.median(spacing))
            what = f"the typical point spacing ({distance:.3g})"
        warn_if_float32_too_coarse(
            pts, distance, estimator=type(self).__name__, what=what, stacklevel=4
        )

    def _iter(self, X, chunk_size, out):
        self._warn_precision(X)
        threads = n_threads(self.n_jobs)
        ncols = self._normal_cols(X)
        blocks = list(_iter_blocks(X.offsets, chunk_size))
        with numba_threads(threads):
            for s0, s1 in progress(blocks, verbose=self.verbose, desc="PFH"):
                lo, hi = int(X.offsets[s0]), int(X.offsets[s1])
                pts = X.points[lo:hi]
                off = X.offsets[s0 : s1 + 1] - lo
                target = None if out is None else out[lo:hi]
                desc, rows_local, block_off = self._block(
                    pts, off, ncols, threads, target
                )
                yield (
                    slice(s0, s1),
                    RaggedArray(desc, block_off, self.feature_names_out_),
                    rows_local,
                )

    def _block(self, pts, off, ncols, threads, target):
        """Descriptors of one block of segments (rows in input point order)."""
        block = _SortedBlock(pts, off, workers=threads)
        radius = None if self.radius is None else float(self.radius)
        nk = self.normal_k
        k_search = max(self.k, nk or 0) if radius is None else None
        block.layout(radius)
        if radius is not None and nk is not None:
            # normals by kNN, descriptors by radius: two searches
            block.search(k=nk)
            nbr_n, ptr_n = block.nbr, block.ptr
            block.search(radius=radius)
        else:
            block.search(k=k_search, radius=radius)
            nbr_n, ptr_n = block.nbr, block.ptr
        kmax = block.n + 1 if radius is not None else int(self.k)
        if ncols is not None:
            nrm = np.ascontiguousarray(pts[:, ncols][block.perm], dtype=np.float64)
        else:
            saved = block.nbr, block.ptr
            block.nbr, block.ptr = nbr_n, ptr_n
            kn = (nk or self.k) if (radius is None or nk is not None) else block.n + 1
            vp = None if self.viewpoint is None else np.asarray(self.viewpoint, float)
            nrm, _ = block.normals(kn, self.orient, vp)
            block.nbr, block.ptr = saved
        # rows are computed in the sorted order (neighbours close in memory)
        # and written at ``dest``: the input order of their points
        if self.keypoints is None:
            rows = np.arange(block.n, dtype=np.int64)
            dest = block.perm
        else:
            self._check_keypoint_grid(block)
            rows = np.flatnonzero(
                voxel_keypoints(block.xyz, block.offsets, float(self.keypoints))
            )
            dest = np.empty(rows.size, dtype=np.int64)
            dest[np.argsort(block.perm[rows], kind="stable")] = np.arange(rows.size)
        nb = self.n_bins_
        dtype = np.dtype(self.dtype)
        if target is not None and self.keypoints is None:
            res = target  # dense rows: written in place, in input order
        else:
            res = np.empty((rows.size, self.n_features_out_), dtype=dtype)
        bc, bs = _k.theta_boundaries(nb)
        hood = (block.nbr, block.ptr, kmax, block.seg, block.offsets)
        angles = (_k.PCL_D_PI, bc, bs)
        if self.feature == "pfh":
            _k.pfh_kernel(block.xyz, nrm, *hood, rows, dest, nb, *angles, res)
        else:
            spfh = _k.spfh_kernel(block.xyz, nrm, *hood, nb, *angles)
            _k.fpfh_kernel(block.xyz, spfh, *hood, rows, dest, nb, res)
        seg_of_row = block.seg[rows]
        counts = np.bincount(seg_of_row, minlength=block.n_seg)
        block_off = np.zeros(block.n_seg + 1, dtype=np.int64)
        np.cumsum(counts, out=block_off[1:])
        indices = np.empty(rows.size, dtype=np.int64)
        indices[dest] = block.perm[rows] - block.offsets[seg_of_row]
        block.release()
        return res, indices, block_off

    def _check_keypoint_grid(self, block):
        ext = np.maximum.reduceat(block.xyz, block.offsets[:-1], axis=0)
        cells = np.floor(ext / float(self.keypoints)) + 1
        if np.any(np.prod(cells, axis=1) >= 2.0**62):
            bad = int(np.flatnonzero(np.prod(cells, axis=1) >= 2.0**62)[0])
            raise ValueError(
                f"X: segment {bad} is too large for keypoints={self.keypoints} "
                "(more than 2**62 voxels); use a larger voxel size."
            )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = True
        return tags
