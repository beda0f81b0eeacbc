"""Connected-component segmentation: the estimator, its rules and its kernels.

:class:`ConnectedComponentSegmenter` cuts a (ground-free) scan into
radius-graph connected components, then applies the segment rules
(:func:`segment_rules`: minimum size, refinement of oversized components,
extent and point-count limits). The out-of-core path
(:func:`sklearn_mls._scene_stream.segment_las`) applies the same rules to
component statistics merged over its buckets.

Algorithm
---------
Two points are *linked* when their Euclidean distance is at most ``radius``;
the segments are the connected components of that radius graph (exact
Euclidean clustering, the same partition as DBSCAN with ``min_samples=1``).

1. Points are binned in a cubic grid of edge ``c = radius / sqrt(3)``: any two
   points of one cell are within ``radius`` of each other, so a cell is
   connected by construction and the union-find runs on *cells*, not points.
2. Cells are sorted by a linear key ``(ix * ny + iy) * nz + iz`` (the points
   are sorted with them: spatially sorted, cache-friendly). Two linked points
   lie at most two cells apart along every axis, so each cell is compared
   with its 62 forward neighbours among the 124 around it. Neighbour cells are
   found without hashing or binary search: for each ``(dx, dy)`` column the
   wanted keys grow with the cell's own key, so one pointer per column sweeps
   forward once over the sorted cells (a merge).
3. A pair of cells is tested only when their roots differ; the test stops at
   the first linked pair of points and skips points farther than ``radius``
   from the other cell's box. Face/edge/corner neighbours (offsets in
   ``{-1, 0, 1}``) are processed in a first sweep, the two-cell offsets in a
   second, when dense surfaces are mostly joined already and the root check
   skips them.
4. The sorted cells are cut into slabs between x columns; the slabs are
   joined in parallel (numba threads, in the calling thread's numba thread
   count; from other threads than the main one, serially), then the links
   across the cuts, which start within two x columns before a cut. A root
   is the smallest cell of its set whatever the order of the unions, so
   the result does not depend on the cut or the thread count.

Labels are canonical (numbered by first appearance in the input order), so
tiled and untiled runs, or runs on permuted input, compare exactly.
"""

from __future__ import annotations

import math
import threading
import time
from numbers import Integral, Real

import numba
import numpy as np
from joblib import Parallel, delayed
from numba import prange
from sklearn.base import BaseEstimator, ClusterMixin

from ._jit import njit, parallel_kernel
from .utils._precision import warn_if_float32_too_coarse
from .utils._progress import progress
from .utils._sklearn import N_JOBS, Interval, _fit_context
from .utils._spatial import validate_scan_points

__all__ = [
    "ConnectedComponentSegmenter",
    "radius_components",
    "tiled_radius_components",
    "join_components",
    "canonical_labels",
    "component_stats",
    "segment_rules",
]

# (dx, dy) columns of the forward half-neighbourhood, dz in [-2, 2] each;
# the (0, 0) column (dz = 1, 2 only) is handled separately in the kernel.
_COLUMNS = np.array(
    [(0, 1), (0, 2)] + [(dx, dy) for dx in (1, 2) for dy in (-2, -1, 0, 1, 2)],
    dtype=np.int64,
)


@njit(cache=True, nogil=True, inline="always")
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@njit(cache=True, inline="always")
def _gap2(v, lo, hi):
    """Squared distance from ``v`` to the interval ``[lo, hi]`` (0 inside)."""
    t = lo - v
    if t > 0.0:
        return t * t
    t = v - hi
    if t > 0.0:
        return t * t
    return 0.0


@njit(cache=True, nogil=True)
def _cells_linked(xyz, s0, e0, s1, e1, lo, hi, r2):
    """Whether some point of cell 0 is within sqrt(r2) of some point of cell 1.

    ``lo``/``hi`` bound cell 1's box; points of cell 0 farther than the radius
    from that box are skipped.
    """
    for a in range(s0, e0):
        xa = xyz[a, 0]
        ya = xyz[a, 1]
        za = xyz[a, 2]
        g = _gap2(xa, lo[0], hi[0])
        g += _gap2(ya, lo[1], hi[1])
        g += _gap2(za, lo[2], hi[2])
        if g > r2:
            continue
        for b in range(s1, e1):
            dx = xyz[b, 0] - xa
            dy = xyz[b, 1] - ya
            dz = xyz[b, 2] - za
            if dx * dx + dy * dy + dz * dz <= r2:
                return True
    return False


@njit(cache=True, nogil=True)
def _try_link(parent, xyz, start, key, i, ri, q, rq, ny, nz, c, r2, lo, hi):
    """Join cell ``i`` (of root ``ri``) and cell ``q`` (of another root,
    ``rq``) when linked; returns the root of ``i`` afterwards."""
    kq = key[q]
    iz = kq % nz
    iy = (kq // nz) % ny
    ix = kq // (nz * ny)
    tol = 1e-7 * c  # round-off of the binning: never prune a true link
    lo[0] = ix * c - tol
    lo[1] = iy * c - tol
    lo[2] = iz * c - tol
    hi[0] = lo[0] + c + 2 * tol
    hi[1] = lo[1] + c + 2 * tol
    hi[2] = lo[2] + c + 2 * tol
    if _cells_linked(xyz, start[i], start[i + 1], start[q], start[q + 1], lo, hi, r2):
        if ri < rq:
            parent[rq] = ri
            return ri
        parent[ri] = rq
        return rq
    return ri


@njit(cache=True, nogil=True)
def _union_cells(parent, xyz, start, key, columns, ny, nz, c, r2, i0, i1, q0, q1):
    """Join the cells ``i`` in ``[i0, i1)`` with their linked forward
    neighbours ``q`` in ``[q0, q1)`` (``parent``: the union-find forest)."""
    n_col = columns.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    base = np.empty(n_col, dtype=np.int64)
    for j in range(n_col):
        base[j] = (columns[j, 0] * ny + columns[j, 1]) * nz
    for sweep in range(2):
        ptr = np.full(n_col, q0, dtype=np.int64)
        for i in range(i0, i1):
            ki = key[i]
            # the root of cell i, kept up to date by _try_link (only the
            # unions made here change it)
            ri = _find(parent, i)
            # same (x, y) column, dz = 1 (sweep 0) or 2 (sweep 1)
            for q in range(max(i + 1, q0), min(i + 3, q1)):
                dz = key[q] - ki
                if dz > 2:
                    break
                if (dz == 1) == (sweep == 0):
                    # the root test inline: a call per pair costs more
                    rq = _find(parent, q)
                    if rq != ri:
                        ri = _try_link(
                            parent, xyz, start, key, i, ri, q, rq, ny, nz, c, r2, lo, hi
                        )
            for j in range(n_col):
                far_col = abs(columns[j, 0]) == 2 or abs(columns[j, 1]) == 2
                if sweep == 0 and far_col:
                    continue
                lo_key = ki + base[j] - 2
                p = ptr[j]
                while p < q1 and key[p] < lo_key:
                    p += 1
                ptr[j] = p
                while p < q1 and key[p] <= lo_key + 4:
                    dz = key[p] - lo_key - 2
                    near = not far_col and abs(dz) <= 1
                    if near == (sweep == 0):
                        rq = _find(parent, p)
                        if rq != ri:
                            ri = _try_link(
                                parent, xyz, start, key, i, ri, p, rq,
                                ny, nz, c, r2, lo, hi,
                            )  # fmt: skip
                    p += 1


@parallel_kernel
def _union_slabs(xyz, start, key, columns, ny, nz, c, r2, bounds, parent):
    """Each slab of cells ``[bounds[s], bounds[s + 1])`` joined on its own.

    A slab's unions and path compressions only touch its own cells (a root
    is the smallest cell of its set), so the slabs run in parallel.
    """
    for s in prange(bounds.shape[0] - 1):
        a = bounds[s]
        b = bounds[s + 1]
        _union_cells(parent, xyz, start, key, columns, ny, nz, c, r2, a, b, a, b)


@njit(cache=True, nogil=True)
def _union_across(parent, xyz, start, key, columns, ny, nz, c, r2, bounds, col):
    """Join the links that cross the slab boundaries ``bounds[1:-1]``.

    A link spans at most two x columns of cells (``col`` cells per x
    column), so only the cells within two columns before a boundary can
    link past it.
    """
    n_cells = key.shape[0]
    for s in range(1, bounds.shape[0] - 1):
        b = bounds[s]
        first = (key[b] // col - 2) * col
        a = b
        while a > 0 and key[a - 1] >= first:
            a -= 1
        _union_cells(parent, xyz, start, key, columns, ny, nz, c, r2, a, b, b, n_cells)
    for i in range(n_cells):
        parent[i] = _find(parent, i)


# cells per parallel slab of the union-find (at least); the slabs are cut
# between x columns of cells, about this many per numba thread and more
_SLAB_CELLS = 20_000
_SLABS_PER_THREAD = 4


def _slab_bounds(start, key, col):
    """Cell indices that cut the sorted cells into slabs of about equal point
    counts, each cut at the start of an x column of cells."""
    n_cells = key.shape[0]
    slabs = min(numba.get_num_threads() * _SLABS_PER_THREAD, n_cells // _SLAB_CELLS)
    if slabs < 2:
        return np.array([0, n_cells], dtype=np.int64)
    targets = start[-1] * np.arange(1, slabs) // slabs
    cells = np.searchsorted(start, targets, side="right") - 1
    ix = key // col
    cuts = np.searchsorted(ix, ix[cells], side="left")
    return np.unique(np.concatenate(([0], cuts, [n_cells]))).astype(np.int64)


def _grid_union_find(xyz, start, key, columns, ny, nz, c, r2):
    """Union-find over occupied cells; returns each cell's root index.

    The sorted cells are cut into slabs along x (:func:`_slab_bounds`),
    joined slab by slab in parallel, then across the slab boundaries; the
    roots (and so the partition) do not depend on the cut.
    """
    parent = np.arange(key.shape[0], dtype=np.int64)
    col = ny * nz
    if threading.current_thread() is threading.main_thread():
        bounds = _slab_bounds(start, key, col)
        kernel = _union_slabs
    else:  # e.g. joblib's threads over tiles: no parallel launch from them
        bounds = np.array([0, key.shape[0]], dtype=np.int64)
        kernel = _union_slabs.serial
    args = (columns, ny, nz, c, r2, bounds)
    kernel(xyz, start, key, *args, parent)
    _union_across(parent, xyz, start, key, *args, col)
    return parent


@njit(cache=True, nogil=True)
def _point_labels(order, start, root, n_points):
    """Per-point canonical labels (numbered by first appearance in input order)."""
    n_cells = root.shape[0]
    cell_label = np.empty(n_cells, dtype=np.int64)
    for i in range(n_cells):
        cell_label[i] = root[i]
    raw = np.empty(n_points, dtype=np.int64)
    for i in range(n_cells):
        lab = cell_label[i]
        for k in range(start[i], start[i + 1]):
            raw[order[k]] = lab
    return _canonical(raw)


@njit(cache=True, nogil=True)
def _canonical(raw):
    """Renumber non-negative labels 0..k-1 by first appearance; keep -1."""
    n = raw.shape[0]
    top = 0
    for i in range(n):
        if raw[i] > top:
            top = raw[i]
    remap = np.full(top + 1, -1, dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        r = raw[i]
        if r < 0:
            out[i] = -1
            continue
        if remap[r] < 0:
            remap[r] = k
            k += 1
        out[i] = remap[r]
    return out


def canonical_labels(labels):
    """Renumber labels by first appearance (``-1`` kept); int64 copy."""
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    if labels.size == 0:
        return labels.copy()
    return _canonical(labels)


def _xyz3(points):
    """x, y, z as a C-contiguous float64 array (fewer columns padded with 0)."""
    points = np.asarray(points)
    d = points.shape[1]
    out = np.zeros((points.shape[0], 3), dtype=np.float64)
    out[:, : min(d, 3)] = points[:, : min(d, 3)]
    return out


@njit(cache=True, nogil=True)
def _shift_and_top_cells(xyz, inv_c):
    """Shift ``xyz`` in place by its per-axis minimum; the largest cell
    index ``floor(x / c) + 2`` per axis."""
    n = xyz.shape[0]
    lo = xyz[0].copy()
    for k in range(1, n):
        for j in range(3):
            if xyz[k, j] < lo[j]:
                lo[j] = xyz[k, j]
    top = np.zeros(3, dtype=np.int64)
    for k in range(n):
        for j in range(3):
            xyz[k, j] -= lo[j]
            cell = np.int64(np.floor(xyz[k, j] * inv_c)) + 2
            if cell > top[j]:
                top[j] = cell
    return top


@parallel_kernel
def _cell_keys(xyz, inv_c, ny, nz):
    """Grid key ``(cx * ny + cy) * nz + cz`` of each point's cell."""
    key = np.empty(xyz.shape[0], dtype=np.int64)
    for k in prange(xyz.shape[0]):
        cx = np.int64(np.floor(xyz[k, 0] * inv_c)) + 2
        cy = np.int64(np.floor(xyz[k, 1] * inv_c)) + 2
        cz = np.int64(np.floor(xyz[k, 2] * inv_c)) + 2
        key[k] = (cx * ny + cy) * nz + cz
    return key


@parallel_kernel
def _gather_shifted(xyz, order, shift):
    """``xyz[order] + shift``."""
    out = np.empty((order.shape[0], 3))
    for i in prange(order.shape[0]):
        for j in range(3):
            out[i, j] = xyz[order[i], j] + shift
    return out


def radius_components(xyz, radius):
    """Connected components of the radius graph of ``xyz``.

    Parameters
    ----------
    xyz : ndarray of shape (n_points, 3)
        Coordinates (only the first three columns are used).
    radius : float
        Link distance (inclusive).

    Returns
    -------
    labels : ndarray of int64, shape (n_points,)
        Component of each point, numbered 0, 1, ... by first appearance.
    n_components : int
    """
    xyz = _xyz3(xyz)
    n = xyz.shape[0]
    if n == 0:
        return np.empty(0, dtype=np.int64), 0
    radius = float(radius)
    c = radius / math.sqrt(3.0) * (1.0 - 1e-9)
    # cells: floor((xyz - min) / c) + 2 (margin: offsets of -2 never wrap
    # into another column)
    nx, ny, nz = (int(v) + 3 for v in _shift_and_top_cells(xyz, 1.0 / c))
    if float(nx) * ny * nz >= 2.0**62:
        raise ValueError(
            f"the point cloud's extent is too large for radius {radius} "
            "(grid keys overflow); use tiles (tile_size=...)."
        )
    key = _cell_keys(xyz, 1.0 / c, ny, nz)
    order = np.argsort(key, kind="stable")
    key = key[order]
    # the same margin in coordinates: cell k spans [k c, (k+1) c)
    xyz = _gather_shifted(xyz, order, 2 * c)
    first = np.empty(n, dtype=bool)
    first[0] = True
    np.not_equal(key[1:], key[:-1], out=first[1:])
    start = np.flatnonzero(first)
    cell_key = key[start]
    del key, first
    start = np.append(start, n).astype(np.int64)
    root = _grid_union_find(xyz, start, cell_key, _COLUMNS, ny, nz, c, radius * radius)
    labels = _point_labels(order, start, root, n)
    n_comp = int(labels.max()) + 1
    return labels, n_comp


@njit(cache=True, nogil=True)
def join_components(strip_comp, strip_labels, n_comp):
    """Root of each of ``n_comp`` tile components after joining those that a
    strip component links (``strip_comp``: each strip point's tile component,
    ``strip_labels``: its component among the strip points)."""
    parent = np.arange(n_comp)
    n_strip = 0
    for i in range(strip_labels.shape[0]):
        if strip_labels[i] + 1 > n_strip:
            n_strip = strip_labels[i] + 1
    rep = np.full(n_strip, -1, dtype=np.int64)
    for i in range(strip_labels.shape[0]):
        g = strip_comp[i]
        s = strip_labels[i]
        if rep[s] < 0:
            rep[s] = g
            continue
        ra = _find(parent, rep[s])
        rb = _find(parent, g)
        if ra != rb:
            if ra < rb:
                parent[rb] = ra
            else:
                parent[ra] = rb
    for i in range(n_comp):
        parent[i] = _find(parent, i)
    return parent


def tiled_radius_components(xyz, radius, tile_size, *, n_jobs=None, verbose=0):
    """:func:`radius_components` computed tile by tile, then stitched.

    The scene is cut into square ``tile_size`` x ``tile_size`` tiles in the
    x-y plane, each tile's components are computed independently (through
    joblib, so any joblib backend — loky, threads, dask — distributes them),
    and components are joined across tile borders: every link that crosses a
    border has both ends within ``radius`` of it, so the components of the
    points in those border strips, computed exactly, say which tile
    components meet. The result is the same partition, with the same
    canonical labels, as the untiled computation.
    """
    xyz = _xyz3(xyz)
    n = xyz.shape[0]
    if n == 0:
        return np.empty(0, dtype=np.int64), 0
    radius = float(radius)
    tile_size = float(tile_size)
    rel = xyz[:, :2] - xyz[:, :2].min(axis=0)
    tij = np.floor(rel / tile_size).astype(np.int64)
    ntx = int(tij[:, 0].max()) + 1
    tile_id = tij[:, 0] + ntx * tij[:, 1]
    order = np.argsort(tile_id, kind="stable")
    bounds = np.flatnonzero(np.diff(tile_id[order])) + 1
    groups = np.split(order, bounds)
    jobs = (delayed(radius_components)(xyz[g], radius) for g in groups)
    results = Parallel(n_jobs=n_jobs, prefer="threads")(
        progress(jobs, verbose=verbose, desc="tiles", total=len(groups))
    )
    tile_labels = np.empty(n, dtype=np.int64)
    offset = 0
    for g, (lab, k) in zip(groups, results):
        tile_labels[g] = lab + offset
        offset += k
    # points within `radius` of a tile border (with a round-off margin)
    frac = rel - tij * tile_size
    eps = radius + 1e-9 * max(tile_size, 1.0) + 1e-12
    near = np.any((frac <= eps) | (tile_size - frac <= eps), axis=1)
    strip_idx = np.flatnonzero(near)
    if strip_idx.size:
        strip_labels, _ = radius_components(xyz[strip_idx], radius)
        root = join_components(tile_labels[strip_idx], strip_labels, offset)
        merged = root[tile_labels]
    else:
        merged = tile_labels
    labels = _canonical(merged)
    return labels, int(labels.max()) + 1


@njit(cache=True, nogil=True)
def _stats(labels, xyz, index, k):
    counts = np.zeros(k, dtype=np.int64)
    lo = np.full((k, 2), np.inf)
    hi = np.full((k, 2), -np.inf)
    first = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
    for i in range(labels.shape[0]):
        lab = labels[i]
        if lab < 0:
            continue
        counts[lab] += 1
        for j in range(2):
            v = xyz[i, j]
            if v < lo[lab, j]:
                lo[lab, j] = v
            if v > hi[lab, j]:
                hi[lab, j] = v
        if index[i] < first[lab]:
            first[lab] = index[i]
    return counts, lo, hi, first


def component_stats(labels, xyz, k, index=None):
    """Point count, x-y box and first point of each of the labels 0..k-1.

    Parameters
    ----------
    labels : ndarray of int, shape (n_points,)
        Component of each point (-1: none).
    xyz : ndarray of shape (n_points, d), d >= 2
        Coordinates; only x and y are read.
    k : int
        Number of labels.
    index : ndarray of int64, shape (n_points,), default=None
        Index of each point in the whole scan (``None``: its row), whose
        minimum per label is ``first``.

    Returns
    -------
    counts : ndarray of int64, shape (k,)
    lo, hi : ndarrays of shape (k, 2)
        x-y box corners.
    first : ndarray of int64, shape (k,)
    """
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    if index is None:
        index = np.arange(labels.shape[0], dtype=np.int64)
    xy = np.ascontiguousarray(np.asarray(xyz)[:, :2], dtype=np.float64)
    return _stats(labels, xy, np.ascontiguousarray(index, dtype=np.int64), int(k))


# ------------------------------------------------------------ segment rules
def _refine_candidates(segmenter, count, width):
    """Components kept by ``min_points`` and those the refinement splits."""
    keep = count >= segmenter.min_points
    if not segmenter.refine:
        return keep, np.zeros(keep.shape, dtype=bool)
    return keep, keep & (width > segmenter.refine_extent / float(segmenter.unit))


def segment_rules(segmenter, coarse, fine=None):
    """Segments of the components, by the rules of a segmenter.

    The rules of :class:`ConnectedComponentSegmenter`, in order: components
    with fewer than ``min_points`` points are dropped; with ``refine``, a
    kept component wider than ``refine_extent`` is replaced by its parts at
    ``refine_distance`` that have at least ``refine_min_points`` points;
    then components or parts wider than ``max_extent`` or with more than
    ``max_points`` points are dropped. Segments are numbered by their first
    point.

    Parameters
    ----------
    segmenter : ConnectedComponentSegmenter
        Its parameters are the rules (lengths in metres, ``unit`` converts).
    coarse : tuple of arrays ``(count, width, first)``
        Per component at ``max_distance``: points, x-y extent (larger of the
        x and y widths, coordinate units) and first point index.
    fine : tuple of arrays ``(count, width, first, parent)`` or None
        Per part at ``refine_distance`` (each lies inside one component,
        ``parent``, an index into ``coarse``); parts of components that are
        not refined are ignored.

    Returns
    -------
    rank : ndarray of int64
        Segment of each component, -1 when dropped or refined.
    fine_rank : ndarray of int64
        Segment of each part, -1 when dropped or not used.
    refined : ndarray of bool
        The components replaced by their parts.
    n_segments : int
    """
    count, width, first = coarse
    keep, refined = _refine_candidates(segmenter, count, width)
    alive = [keep & ~refined]
    counts, widths, firsts = [count], [width], [first]
    if fine is not None:
        f_count, f_width, f_first, parent = fine
        alive.append((f_count >= segmenter.refine_min_points) & refined[parent])
        counts.append(f_count)
        widths.append(f_width)
        firsts.append(f_first)
    alive = np.concatenate(alive)
    count, width, first = (np.concatenate(a) for a in (counts, widths, firsts))
    unit = float(segmenter.unit)
    if segmenter.max_extent is not None:
        alive &= ~(width > segmenter.max_extent / unit)
    if segmenter.max_points is not None:
        alive &= ~(count > segmenter.max_points)
    ids = np.flatnonzero(alive)
    ids = ids[np.argsort(first[ids], kind="stable")]
    rank = np.full(alive.size, -1, dtype=np.int64)
    rank[ids] = np.arange(ids.size)
    n_coarse = refined.size
    return rank[:n_coarse], rank[n_coarse:], refined, int(ids.size)


def _width(lo, hi):
    return (hi - lo).max(axis=1) if lo.shape[0] else np.zeros(0)


def _refine_job(xyz, index, radius):
    """Parts of one component at the refinement distance, with their stats."""
    labels, k = radius_components(xyz, radius)
    count, lo, hi, first = component_stats(labels, xyz, k, index)
    return labels, (count, _width(lo, hi), first)


class ConnectedComponentSegmenter(ClusterMixin, BaseEstimator):
    """Segment a (ground-free) scan into radius-graph connected components.

    Two points are linked when they lie within ``max_distance`` of each
    other; a segment is a connected component of these links (exact
    Euclidean clustering: the partition DBSCAN gives with ``min_samples=1``),
    kept when it has at least ``min_points`` points. Components computed by a
    compiled grid union-find on spatially sorted points (see
    this module): exact, linear in the number of points.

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
        "n_jobs": N_JOBS,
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
        X = validate_scan_points(self, X)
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
        # read only here (radius_components works on its own copy)
        three = X.dtype == np.float64 and X.ndim == 2 and X.shape[1] == 3
        xyz = X if three and X.flags.c_contiguous else _xyz3(X)
        radius = float(self.max_distance) / unit
        if self.tile_size is None:
            labels, k = radius_components(xyz, radius)
        else:
            labels, k = tiled_radius_components(
                xyz,
                radius,
                float(self.tile_size) / unit,
                n_jobs=self.n_jobs,
                verbose=self.verbose,
            )
        self.n_components_ = k
        count, lo, hi, first = component_stats(labels, xyz, k)
        coarse = (count, _width(lo, hi), first)
        _, refined = _refine_candidates(self, count, coarse[1])
        fine, part = self._refine(xyz, labels, np.flatnonzero(refined))
        rank, fine_rank, refined, n = segment_rules(self, coarse, fine)
        out = rank[labels] if k else labels.copy()
        if part is not None:
            split = part >= 0
            out[split] = fine_rank[part[split]]
        self.labels_ = out
        self.n_segments_ = n
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _refine(self, xyz, labels, over):
        """Parts at ``refine_distance`` of the components ``over``: their
        statistics (with each part's component) and each point's part (-1
        outside ``over``); ``(None, None)`` when ``over`` is empty."""
        if not over.size:
            return None, None
        # points of each oversized component, without a per-component scan
        member = np.zeros(int(labels.max()) + 1, dtype=bool)
        member[over] = True
        idx = np.flatnonzero(member[labels])
        idx = idx[np.argsort(labels[idx], kind="stable")]
        groups = np.split(idx, np.flatnonzero(np.diff(labels[idx])) + 1)
        radius = float(self.refine_distance) / float(self.unit)
        jobs = (delayed(_refine_job)(xyz[g], g, radius) for g in groups)
        results = Parallel(n_jobs=self.n_jobs, prefer="threads")(
            progress(jobs, verbose=self.verbose, desc="refine", total=len(groups))
        )
        part = np.full(labels.shape[0], -1, dtype=np.int64)
        stats, parents, next_id = [], [], 0
        for g, (sub, st) in zip(groups, results):
            part[g] = sub + next_id
            next_id += st[0].size
            stats.append(st)
            parents.append(np.full(st[0].size, labels[g[0]], dtype=np.int64))
        fine = tuple(np.concatenate([st[j] for st in stats]) for j in range(3))
        return (*fine, np.concatenate(parents)), part
