"""Compiled radius-graph connected components (grid union-find).

Private kernels behind :class:`sklearn_mls.ConnectedComponentSegmenter`.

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

Labels are canonical (numbered by first appearance in the input order), so
tiled and untiled runs, or runs on permuted input, compare exactly.
"""

from __future__ import annotations

import math

import numpy as np
from joblib import Parallel, delayed

from ._jit import njit
from .utils._progress import progress

__all__ = [
    "radius_components",
    "tiled_radius_components",
    "canonical_labels",
    "component_boxes",
]

# (dx, dy) columns of the forward half-neighbourhood, dz in [-2, 2] each;
# the (0, 0) column (dz = 1, 2 only) is handled separately in the kernel.
_COLUMNS = np.array(
    [(0, 1), (0, 2)] + [(dx, dy) for dx in (1, 2) for dy in (-2, -1, 0, 1, 2)],
    dtype=np.int64,
)


@njit(cache=True, nogil=True)
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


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
        g = 0.0
        t = lo[0] - xa
        if t > 0.0:
            g += t * t
        t = xa - hi[0]
        if t > 0.0:
            g += t * t
        t = lo[1] - ya
        if t > 0.0:
            g += t * t
        t = ya - hi[1]
        if t > 0.0:
            g += t * t
        t = lo[2] - za
        if t > 0.0:
            g += t * t
        t = za - hi[2]
        if t > 0.0:
            g += t * t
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
def _try_link(parent, xyz, start, key, i, q, ny, nz, c, r2, lo, hi):
    ri = _find(parent, i)
    rq = _find(parent, q)
    if ri == rq:
        return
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
        else:
            parent[ri] = rq


@njit(cache=True, nogil=True)
def _grid_union_find(xyz, start, key, columns, ny, nz, c, r2):
    """Union-find over occupied cells; returns each cell's root index."""
    n_cells = key.shape[0]
    parent = np.arange(n_cells)
    n_col = columns.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    base = np.empty(n_col, dtype=np.int64)
    for j in range(n_col):
        base[j] = (columns[j, 0] * ny + columns[j, 1]) * nz
    for sweep in range(2):
        ptr = np.zeros(n_col, dtype=np.int64)
        for i in range(n_cells):
            ki = key[i]
            # same (x, y) column, dz = 1 (sweep 0) or 2 (sweep 1)
            for q in range(i + 1, min(i + 3, n_cells)):
                dz = key[q] - ki
                if dz > 2:
                    break
                if (dz == 1) == (sweep == 0):
                    _try_link(parent, xyz, start, key, i, q, ny, nz, c, r2, lo, hi)
            for j in range(n_col):
                far_col = abs(columns[j, 0]) == 2 or abs(columns[j, 1]) == 2
                if sweep == 0 and far_col:
                    continue
                lo_key = ki + base[j] - 2
                p = ptr[j]
                while p < n_cells and key[p] < lo_key:
                    p += 1
                ptr[j] = p
                while p < n_cells and key[p] <= lo_key + 4:
                    dz = key[p] - lo_key - 2
                    near = not far_col and abs(dz) <= 1
                    if near == (sweep == 0):
                        _try_link(parent, xyz, start, key, i, p, ny, nz, c, r2, lo, hi)
                    p += 1
    for i in range(n_cells):
        parent[i] = _find(parent, i)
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
    xyz -= xyz.min(axis=0)
    cells = np.floor(xyz * (1.0 / c)).astype(np.int64)
    cells += 2  # margin: offsets of -2 never wrap into another column
    nx, ny, nz = (int(v) + 3 for v in cells.max(axis=0))
    if float(nx) * ny * nz >= 2.0**62:
        raise ValueError(
            f"the point cloud's extent is too large for radius {radius} "
            "(grid keys overflow); use tiles (tile_size=...)."
        )
    key = (cells[:, 0] * ny + cells[:, 1]) * nz + cells[:, 2]
    del cells
    order = np.argsort(key, kind="stable")
    key = key[order]
    xyz = xyz[order]
    xyz += 2 * c  # the same margin in coordinates: cell k spans [k c, (k+1) c)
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


def _tile_job(xyz, radius):
    labels, n = radius_components(xyz, radius)
    return labels, n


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
    jobs = (delayed(_tile_job)(xyz[g], radius) for g in groups)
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
def _boxes(labels, xyz, k):
    counts = np.zeros(k, dtype=np.int64)
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    for i in range(labels.shape[0]):
        lab = labels[i]
        if lab < 0:
            continue
        counts[lab] += 1
        for j in range(3):
            v = xyz[i, j]
            if v < lo[lab, j]:
                lo[lab, j] = v
            if v > hi[lab, j]:
                hi[lab, j] = v
    return counts, lo, hi


def component_boxes(labels, xyz, k):
    """Point counts and axis-aligned boxes (``lo``, ``hi``) of labels 0..k-1."""
    return _boxes(np.ascontiguousarray(labels, dtype=np.int64), _xyz3(xyz), int(k))
