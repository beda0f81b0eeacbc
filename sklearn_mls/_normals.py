"""Surface normals of segment points by PCA over their neighbourhoods.

The machinery here (spatial sort, one neighbour search for a whole block of
segments, neighbourhoods that never cross a segment boundary) is shared with
:class:`~sklearn_mls.PFHExtractor`.
"""

from __future__ import annotations

import numbers

import numpy as np
from scipy.spatial import cKDTree

from ._segments import SegmentArray, check_segments
from .utils import _spatial_kernels as _k
from .utils._spatial import n_threads, numba_threads

__all__ = ["estimate_normals"]

_ORIENT = {
    "outward": _k.ORIENT_OUTWARD,
    "up": _k.ORIENT_UP,
    None: _k.ORIENT_NONE,
    "none": _k.ORIENT_NONE,
}
_QUERY_CHUNK = 1 << 18  # query rows per cKDTree call (bounds temporaries)
NORMAL_COLUMNS = ("nx", "ny", "nz")


# -------------------------------------------------------------- the blocks
class _SortedBlock:
    """A block of whole segments, spatially sorted, with its neighbourhoods.

    Attributes: ``offsets`` (block-local), ``seg`` (segment of each sorted
    row), ``perm`` (sorted row -> block row), ``segmin`` (per-segment minimum
    corner), ``xyz`` (sorted, segment-local coordinates: every feature is
    computed from these, so it is translation invariant), ``nbr``/``ptr``
    (CSR neighbourhoods in ascending distance, query first).
    """

    def __init__(self, points, offsets, *, workers):
        pts = np.asarray(points)
        xyz_in = pts[:, :3]
        n = xyz_in.shape[0]
        self.offsets = np.ascontiguousarray(offsets, dtype=np.int64)
        n_seg = len(self.offsets) - 1
        lens = np.diff(self.offsets)
        self.seg = np.repeat(np.arange(n_seg, dtype=np.int64), lens)
        starts = self.offsets[:-1]
        x64 = np.ascontiguousarray(xyz_in, dtype=np.float64)
        self.segmin = np.minimum.reduceat(x64, starts, axis=0)
        segmax = np.maximum.reduceat(x64, starts, axis=0)
        ext = segmax - self.segmin
        cube = ext.max(axis=1)
        scale = np.where(cube > 0, ((1 << 21) - 1) / np.where(cube > 0, cube, 1), 0.0)
        keys = _k.morton_keys(x64, self.seg, self.segmin, scale)
        self.perm = _k.argsort_within(keys, self.offsets)
        self.keys = keys[self.perm]
        self.scale = scale
        self.diag = float(np.sqrt((ext**2).sum(axis=1)).max()) if n else 0.0
        self.workers = workers
        self._x64 = x64
        self.xyz = None
        self.shifted = None
        self.n = n
        self.n_seg = n_seg

    def layout(self, radius=None):
        """Local coordinates, and segments laid out on a lattice far apart."""
        reach = max(self.diag, radius or 0.0)
        spacing = 2.0 * reach + 1.0
        side = max(1, int(np.ceil(self.n_seg ** (1.0 / 3.0) - 1e-9)))
        s = np.arange(self.n_seg, dtype=np.int64)
        cell = np.stack([s % side, (s // side) % side, s // (side * side)], axis=1)
        origin = cell.astype(np.float64) * spacing
        self.xyz, self.shifted = _k.gather_local(
            self._x64, self.perm, self.seg, self.segmin, origin
        )
        # points of other segments are at least reach + 1 away
        self.bound = reach + 0.5

    def _k_eff(self, k):
        """``k``, or the largest segment's size when that is smaller: the
        neighbours come from the query's own segment only (a ``k`` beyond
        every segment would size the arrays by ``k`` alone)."""
        longest = int(np.diff(self.offsets).max(initial=1))
        return max(1, min(int(k), longest))

    def search(self, k=None, radius=None, method="grid"):
        """CSR neighbourhoods: the ``k`` nearest (query included) or a ball.

        kNN runs on the package's grid search by default (exact; the rows'
        Morton order makes every grid cell a contiguous run); ``method="kdtree"``
        (and every radius search) uses scipy's cKDTree on the lattice layout.
        """
        if self.shifted is None:
            self.layout(radius)
        n = self.n
        if radius is None and method == "grid":
            k_eff = self._k_eff(k)
            levels = _k.grid_levels(self.keys, self.offsets, 1.5 * k_eff + 2.0)
            start, t_seg, t_pre, t_cell = _k.build_cells(
                self.keys, self.offsets, self.seg, levels
            )
            nbr = np.empty(n * k_eff, dtype=np.int64)
            _k.grid_knn(
                self.xyz,
                self.seg,
                self.offsets,
                self.scale,
                levels,
                start,
                t_seg,
                t_pre,
                t_cell,
                k_eff,
                nbr,
            )
            self.nbr = nbr
            self.ptr = np.arange(0, n * k_eff + 1, k_eff, dtype=np.int64)
            return self.nbr, self.ptr
        tree = cKDTree(self.shifted, balanced_tree=False, compact_nodes=False)
        if radius is None:
            k_eff = self._k_eff(k)
            nbr = np.empty(n * k_eff, dtype=np.int64)
            for c in range(0, n, _QUERY_CHUNK):
                stop = min(n, c + _QUERY_CHUNK)
                _, idx = tree.query(
                    self.shifted[c:stop],
                    k=k_eff,
                    distance_upper_bound=self.bound,
                    workers=self.workers,
                )
                nbr[c * k_eff : stop * k_eff] = np.asarray(idx).reshape(-1)
            ptr = np.arange(0, n * k_eff + 1, k_eff, dtype=np.int64)
        else:
            lens = np.empty(n, dtype=np.int64)
            parts = []
            for c in range(0, n, _QUERY_CHUNK):
                stop = min(n, c + _QUERY_CHUNK)
                res = tree.query_ball_point(
                    self.shifted[c:stop], float(radius), workers=self.workers
                )
                lens[c:stop] = np.fromiter(
                    map(len, res), dtype=np.int64, count=stop - c
                )
                parts.append(
                    np.concatenate([np.asarray(r, dtype=np.int64) for r in res])
                )
            nbr = np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)
            ptr = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(lens, out=ptr[1:])
            _k.sort_by_distance(self.xyz, nbr, ptr)
        del tree
        self.nbr, self.ptr = nbr, ptr
        return nbr, ptr

    def release(self):
        """Drop the search-only arrays."""
        self.shifted = None
        self._x64 = None

    def normals(self, kmax, orient, viewpoint):
        """PCA normals (sorted rows), oriented; and curvature."""
        n = self.n
        nrm = np.empty((n, 3))
        curv = np.empty(n)
        if viewpoint is not None:
            vp = np.asarray(viewpoint, dtype=np.float64)
            if vp.ndim == 1:
                vp = np.broadcast_to(vp, (self.n_seg, 3))
            ref = np.ascontiguousarray(vp - self.segmin)
            mode = _k.ORIENT_VIEWPOINT
            tie = ref
        else:
            mode = _ORIENT[orient]
            ref = np.add.reduceat(self.xyz, self.offsets[:-1], axis=0)
            ref /= np.diff(self.offsets)[:, None]
            tie = (
                ref
                if mode == _k.ORIENT_NONE
                else _segment_normals(self.xyz, self.offsets, ref)
            )
        _k.pca_normals(
            self.xyz,
            self.nbr,
            self.ptr,
            kmax,
            self.seg,
            self.offsets,
            mode,
            ref,
            tie,
            nrm,
            curv,
        )
        return nrm, curv


def _segment_normals(xyz, offsets, centroids):
    """Smallest principal axis of each whole segment, signed so that its
    largest component is positive: the orientation's last tie-break, one
    direction per segment (so a flat segment's normals agree)."""
    d = xyz - np.repeat(centroids, np.diff(offsets), axis=0)
    cov = np.empty((len(centroids), 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.add.reduceat(
                d[:, a] * d[:, b], offsets[:-1]
            )
    _, vec = np.linalg.eigh(cov)
    axis = vec[:, :, 0]
    big = np.abs(axis).argmax(axis=1)
    axis *= np.where(axis[np.arange(len(axis)), big] < 0, -1.0, 1.0)[:, None]
    return np.ascontiguousarray(axis)


def _iter_blocks(offsets, chunk_size):
    """Consecutive segment ranges of at most ``chunk_size`` points (>= 1 segment)."""
    n_seg = len(offsets) - 1
    start = 0
    while start < n_seg:
        limit = offsets[start] + max(int(chunk_size), 1)
        stop = int(np.searchsorted(offsets, limit, side="right")) - 1
        stop = min(max(stop, start + 1), n_seg)
        yield start, stop
        start = stop


def _check_viewpoint(viewpoint, n_segments):
    if viewpoint is None:
        return None
    vp = np.asarray(viewpoint, dtype=np.float64)
    if vp.shape not in ((3,), (n_segments, 3)) or not np.all(np.isfinite(vp)):
        raise ValueError(
            f"viewpoint must be a finite array of shape (3,) or (n_segments, 3) = "
            f"({n_segments}, 3), got shape {vp.shape}."
        )
    return vp


def _check_neighbourhood(k, radius, name="k"):
    if radius is not None:
        if not (
            isinstance(radius, numbers.Real) and np.isfinite(radius) and radius > 0
        ):
            raise ValueError(
                f"radius must be a positive number or None, got {radius!r}."
            )
        return
    if not isinstance(k, numbers.Integral) or isinstance(k, bool) or k < 1:
        raise ValueError(f"{name} must be a positive int, got {k!r}.")


def estimate_normals(
    segments,
    k=10,
    radius=None,
    viewpoint=None,
    orient="outward",
    *,
    return_curvature=False,
    as_columns=False,
    chunk_size=1 << 21,
    n_jobs=None,
):
    """Estimate a unit normal at every point by PCA of its neighbourhood.

    The normal of a point is the eigenvector of the smallest eigenvalue of
    the covariance matrix of its neighbourhood (PCL's ``NormalEstimation``):
    the ``k`` nearest points of the same segment, the point itself included
    (PCL's ``setKSearch(k)``), or every point of the segment within
    ``radius``. Neighbourhoods never cross a segment boundary.

    Parameters
    ----------
    segments : SegmentArray, list of arrays or 1-D object array
        Segments of shape ``(n_points, d)``, ``x, y, z`` first.
    k : int, default=10
        Neighbourhood size, the query point included. A segment with fewer
        points uses all of them.
    radius : float, default=None
        When set, the neighbourhood is every point within ``radius``
        (``k`` is ignored).
    viewpoint : array-like of shape (3,) or (n_segments, 3), default=None
        Sensor position (same frame as the points). When given, every normal
        points towards it: ``n . (viewpoint - p) >= 0`` (PCL's
        ``flipNormalTowardsViewpoint``); ``orient`` is then ignored.
    orient : {"outward", "up", None}, default="outward"
        Orientation without a viewpoint. ``"outward"``: away from the
        segment's centroid ``c``, ``n . (p - c) >= 0`` (ties upward); it
        rotates with the segment, so descriptors built on it are rotation
        invariant. ``"up"``: ``n_z >= 0`` (ties outward), consistent on
        near-horizontal surfaces. ``None``: the eigensolver's arbitrary sign.
        A tie is a product below ``1e-9`` of the lengths (a flat
        neighbourhood level with the centroid, whose sign is round-off); the
        last tie-break is the segment's own smallest principal axis, signed
        so that its largest component is positive, so the normals of an
        exactly flat segment all take one side. That side does not turn with
        the segment (a flat vertical wall has no side to turn with), so
        exactly flat segments are the exception to the rotation invariance.
    return_curvature : bool, default=False
        Also return the surface variation ``l0 / (l0 + l1 + l2)`` of the
        covariance eigenvalues (PCL's curvature).
    as_columns : bool, default=False
        Return the segments with columns ``nx, ny, nz`` appended (replacing
        existing ones) instead of a bare array.
    chunk_size : int, default=2**21
        Segments are processed in consecutive blocks of about this many
        points (a single larger segment is one block): memory stays linear.
    n_jobs : int, default=None
        Threads for the neighbour search and the kernels. ``None``: 1 unless
        in a :func:`joblib.parallel_config` context; ``-1`` all cores; a
        positive int that many (:func:`~sklearn_mls.utils._spatial.n_threads`).

    Returns
    -------
    normals : ndarray of shape (n_points, 3) or SegmentArray
        Unit normals in the input's point order. Points whose neighbourhood
        has fewer than 3 points (segments of 1 or 2 points) get NaN.
    curvature : ndarray of shape (n_points,)
        Only with ``return_curvature=True``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import estimate_normals
    >>> rng = np.random.default_rng(0)
    >>> plane = np.c_[rng.random((50, 2)), np.zeros(50)]
    >>> n = estimate_normals([plane], k=8, orient="up")
    >>> np.allclose(n, [0, 0, 1])
    True
    """
    X = check_segments(segments, input_name="segments")
    _check_neighbourhood(k, radius)
    if orient not in _ORIENT:
        raise ValueError(f"orient must be 'outward', 'up' or None, got {orient!r}.")
    vp = _check_viewpoint(viewpoint, len(X))
    workers = n_threads(n_jobs)
    normals = np.empty((X.n_points, 3))
    curvature = np.empty(X.n_points) if return_curvature else None
    with numba_threads(workers):
        for s0, s1 in _iter_blocks(X.offsets, chunk_size):
            lo, hi = int(X.offsets[s0]), int(X.offsets[s1])
            block = _SortedBlock(
                X.points[lo:hi], X.offsets[s0 : s1 + 1] - lo, workers=workers
            )
            block.search(k=k, radius=radius)
            kmax = block.n if radius is not None else int(k)
            vpb = vp if vp is None or vp.ndim == 1 else vp[s0:s1]
            nrm, curv = block.normals(kmax, orient, vpb)
            block.release()
            normals[lo + block.perm] = nrm
            if curvature is not None:
                curvature[lo + block.perm] = curv
    if as_columns:
        cols = list(X.columns)
        pts = X.points
        keep = [i for i, c in enumerate(cols) if c not in NORMAL_COLUMNS]
        new = np.concatenate(
            [pts[:, keep], normals.astype(pts.dtype, copy=False)], axis=1
        )
        out = SegmentArray(
            new, X.offsets, [cols[i] for i in keep] + list(NORMAL_COLUMNS)
        )
        return (out, curvature) if return_curvature else out
    return (normals, curvature) if return_curvature else normals
