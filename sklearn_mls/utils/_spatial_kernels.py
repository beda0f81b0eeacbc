"""Compiled (numba) kernels of the spatial helpers.

:mod:`sklearn_mls.utils._spatial` is their pure-Python side (and imports
them on first use only, so that importing the package does not import
numba). Here:

- Morton (Z-order) keys: :func:`morton_codes_kernel` (one grid over all
  points) and :func:`morton_keys` (one cube per segment), both built on the
  one bit interleaving, :func:`~sklearn_mls.utils._morton.spread_bits`;
  :func:`argsort_within` and :func:`gather_local` sort each segment by it;
- exact grid k nearest neighbours within segments (:func:`grid_levels`,
  :func:`build_cells`, :func:`grid_knn`) and CSR neighbourhood helpers
  (:func:`collect_neighbours`, :func:`sort_by_distance`);
- PCA normals over those neighbourhoods (:func:`pca_normals`);
- voxel keypoints (:func:`voxel_keypoints`).

The segment kernels work on flat arrays of one *block* of segments whose
points are already spatially sorted within each segment (Morton order), plus
``offsets`` (segment ``s`` is rows ``offsets[s]:offsets[s + 1]``) and
``seg`` (the segment of each row). Neighbourhoods come as a CSR structure
``(nbr, ptr)``: the candidate neighbours of row ``i`` are
``nbr[ptr[i]:ptr[i + 1]]`` in ascending distance, the query itself first;
entries outside the row's own segment (or ``>= n``, scipy's "missing
neighbour" marker) are ignored, so a neighbourhood never crosses a segment
boundary. Parallel loops run over fixed blocks of rows; each block writes
only its own output rows, so results do not depend on the number of threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .._jit import PARALLEL_BLOCK as _BLOCK
from .._jit import njit
from .._jit import parallel_kernel as _parallel
from ._morton import spread_bits

# orientation codes of the normals
ORIENT_VIEWPOINT = 0
ORIENT_OUTWARD = 1
ORIENT_UP = 2
ORIENT_NONE = 3

# relative size below which an orientation product counts as a tie
_TIE = 1e-9

_MORTON_BITS = 21
_TOP_F = float((1 << _MORTON_BITS) - 1)

_spread = njit(cache=True, inline="always")(spread_bits)


@njit(cache=True)
def morton_codes_kernel(xyz, lo, cell, out):  # pragma: no cover - compiled
    """Morton key of each row of ``xyz`` (float64, C order) into ``out``."""
    for i in range(xyz.shape[0]):
        code = 0
        for a in range(3):
            q = np.floor((xyz[i, a] - lo[a]) / cell)
            q = min(max(q, 0.0), _TOP_F)
            code |= _spread(int(q)) << a
        out[i] = code


# ---------------------------------------------------------------- ordering
@_parallel
def morton_keys(xyz, seg, segmin, scale):
    """Morton key (21 bits per axis) of each point in its segment's cube."""
    n = xyz.shape[0]
    keys = np.empty(n, dtype=np.int64)
    top = (1 << _MORTON_BITS) - 1
    for i in prange(n):
        s = seg[i]
        code = 0
        for a in range(3):
            q = int((xyz[i, a] - segmin[s, a]) * scale[s])
            if q < 0:
                q = 0
            elif q > top:
                q = top
            code |= _spread(q) << a
        keys[i] = code
    return keys


@_parallel
def argsort_within(keys, offsets):
    """Stable argsort of ``keys`` inside each segment (global row indices)."""
    n_seg = offsets.shape[0] - 1
    perm = np.empty(keys.shape[0], dtype=np.int64)
    for s in prange(n_seg):
        lo = offsets[s]
        hi = offsets[s + 1]
        o = np.argsort(keys[lo:hi], kind="mergesort")
        for t in range(hi - lo):
            perm[lo + t] = lo + o[t]
    return perm


@_parallel
def gather_local(points, perm, seg, segmin, origin):
    """Sorted coordinates relative to each segment's minimum, and shifted copy.

    Returns ``local`` (segment-local coordinates, used by every feature) and
    ``shifted = local + origin[seg]`` (segments laid out on a lattice far
    apart, used only to search neighbours in one tree).
    """
    n = perm.shape[0]
    local = np.empty((n, 3))
    shifted = np.empty((n, 3))
    for i in prange(n):
        j = perm[i]
        s = seg[i]
        for a in range(3):
            v = points[j, a] - segmin[s, a]
            local[i, a] = v
            shifted[i, a] = v + origin[s, a]
    return local, shifted


# -------------------------------------------------------------- neighbours
@njit(cache=True, inline="always")
def collect_neighbours(nbr, ptr, i, lo, hi, kmax, ids):
    """Valid neighbours of row ``i`` (same segment) into ``ids``; their count."""
    m = 0
    for t in range(ptr[i], ptr[i + 1]):
        j = nbr[t]
        if j < lo or j >= hi:
            continue
        ids[m] = j
        m += 1
        if m == kmax:
            break
    return m


@_parallel
def sort_by_distance(xyz, nbr, ptr):
    """Sort each CSR neighbourhood by distance to its query (ties: index)."""
    n = ptr.shape[0] - 1
    for i in prange(n):
        lo = ptr[i]
        hi = ptr[i + 1]
        if hi - lo < 2:
            continue
        d = np.empty(hi - lo)
        for t in range(lo, hi):
            j = nbr[t]
            dx = xyz[j, 0] - xyz[i, 0]
            dy = xyz[j, 1] - xyz[i, 1]
            dz = xyz[j, 2] - xyz[i, 2]
            d[t - lo] = dx * dx + dy * dy + dz * dz
        o = np.argsort(d, kind="mergesort")
        tmp = nbr[lo:hi].copy()
        for t in range(hi - lo):
            nbr[lo + t] = tmp[o[t]]


# ----------------------------------------------------------------- normals
@njit(cache=True)
def _jacobi_smallest(a, v):
    """Smallest eigenpair of the symmetric 3x3 ``a`` (overwritten) by Jacobi.

    Returns ``(lam0, lam_sum)``; the eigenvector is left in ``v[:, argmin]``
    and its column index is returned as the third value.
    """
    for r in range(3):
        for c in range(3):
            v[r, c] = 1.0 if r == c else 0.0
    scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
    scale += 2.0 * (a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2])
    for _sweep in range(32):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        if off <= 1e-26 * scale or off == 0.0:
            break
        for pq in range(3):
            if pq == 0:
                p, q = 0, 1
            elif pq == 1:
                p, q = 0, 2
            else:
                p, q = 1, 2
            apq = a[p, q]
            if apq == 0.0:
                continue
            theta = (a[q, q] - a[p, p]) / (2.0 * apq)
            t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                t = -t
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for r in range(3):
                arp = a[r, p]
                arq = a[r, q]
                a[r, p] = c * arp - s * arq
                a[r, q] = s * arp + c * arq
            for r in range(3):
                apr = a[p, r]
                aqr = a[q, r]
                a[p, r] = c * apr - s * aqr
                a[q, r] = s * apr + c * aqr
            for r in range(3):
                vrp = v[r, p]
                vrq = v[r, q]
                v[r, p] = c * vrp - s * vrq
                v[r, q] = s * vrp + c * vrq
    best = 0
    if a[1, 1] < a[best, best]:
        best = 1
    if a[2, 2] < a[best, best]:
        best = 2
    return a[best, best], a[0, 0] + a[1, 1] + a[2, 2], best


@_parallel
def pca_normals(xyz, nbr, ptr, kmax, seg, offsets, mode, ref, tie, normals, curvature):
    """PCA normal (smallest covariance eigenvector) of each row's neighbourhood.

    ``mode``: ORIENT_VIEWPOINT flips ``n`` so that ``n . (ref[seg] - p) >= 0``
    (PCL's ``flipNormalTowardsViewpoint``); ORIENT_OUTWARD so that
    ``n . (p - ref[seg]) >= 0`` (``ref`` = segment centroid), ties upward;
    ORIENT_UP so that ``n_z >= 0``, ties outward; ORIENT_NONE keeps the
    eigensolver's sign. A tie is a product below ``_TIE`` of the lengths (a
    planar neighbourhood level with the centroid: its sign is round-off);
    the last tie-break is ``n . tie[seg] >= 0`` (one direction per segment),
    so the normals of a flat segment agree. Neighbourhoods of fewer than 3
    points give NaN normals and curvature.
    """
    n = xyz.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    maxlen = 0
    for i in range(n):
        maxlen = max(maxlen, ptr[i + 1] - ptr[i])
    for b in prange(n_blocks):
        ids = np.empty(max(maxlen, 1), dtype=np.int64)
        a = np.empty((3, 3))
        v = np.empty((3, 3))
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            s = seg[i]
            m = collect_neighbours(nbr, ptr, i, offsets[s], offsets[s + 1], kmax, ids)
            if m < 3:
                normals[i, 0] = normals[i, 1] = normals[i, 2] = np.nan
                curvature[i] = np.nan
                continue
            mx = my = mz = 0.0
            for t in range(m):
                j = ids[t]
                mx += xyz[j, 0]
                my += xyz[j, 1]
                mz += xyz[j, 2]
            mx /= m
            my /= m
            mz /= m
            cxx = cxy = cxz = cyy = cyz = czz = 0.0
            for t in range(m):
                j = ids[t]
                dx = xyz[j, 0] - mx
                dy = xyz[j, 1] - my
                dz = xyz[j, 2] - mz
                cxx += dx * dx
                cxy += dx * dy
                cxz += dx * dz
                cyy += dy * dy
                cyz += dy * dz
                czz += dz * dz
            a[0, 0] = cxx / m
            a[0, 1] = a[1, 0] = cxy / m
            a[0, 2] = a[2, 0] = cxz / m
            a[1, 1] = cyy / m
            a[1, 2] = a[2, 1] = cyz / m
            a[2, 2] = czz / m
            lam0, lsum, col = _jacobi_smallest(a, v)
            nx = v[0, col]
            ny = v[1, col]
            nz = v[2, col]
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            nx /= nn
            ny /= nn
            nz /= nn
            flip = False
            if mode != ORIENT_NONE:
                ox = xyz[i, 0] - ref[s, 0]
                oy = xyz[i, 1] - ref[s, 1]
                oz = xyz[i, 2] - ref[s, 2]
                dot = nx * ox + ny * oy + nz * oz
                if mode == ORIENT_VIEWPOINT:
                    flip = dot > 0.0  # (ref - p) . n < 0
                else:
                    tol = _TIE * math.sqrt(ox * ox + oy * oy + oz * oz)
                    so = 0 if abs(dot) <= tol else (1 if dot > 0.0 else -1)
                    sz = 0 if abs(nz) <= _TIE else (1 if nz > 0.0 else -1)
                    first, second = (so, sz) if mode == ORIENT_OUTWARD else (sz, so)
                    if first != 0:
                        flip = first < 0
                    elif second != 0:
                        flip = second < 0
                    else:
                        t = tie[s, 0] * nx + tie[s, 1] * ny + tie[s, 2] * nz
                        flip = t < 0.0
            if flip:
                nx = -nx
                ny = -ny
                nz = -nz
            normals[i, 0] = nx
            normals[i, 1] = ny
            normals[i, 2] = nz
            curvature[i] = lam0 / lsum if lsum > 0.0 else 0.0


# ---------------------------------------------------------------- keypoints
@_parallel
def voxel_keypoints(xyz, offsets, voxel_size):
    """One keypoint per occupied voxel of each segment (segment-local grid).

    The grid starts at the segment's minimum corner (``xyz`` is
    segment-local). The keypoint of a voxel is its point nearest to the
    voxel's centre (the centroid would tie exactly for two-point voxels;
    ties: the earlier row). Returns a boolean mask over rows.
    """
    n = xyz.shape[0]
    n_seg = offsets.shape[0] - 1
    mask = np.zeros(n, dtype=np.bool_)
    for s in prange(n_seg):
        lo = offsets[s]
        hi = offsets[s + 1]
        m = hi - lo
        ix = np.empty((m, 3), dtype=np.int64)
        dims = np.zeros(3, dtype=np.int64)
        for t in range(m):
            for a in range(3):
                q = int(math.floor(xyz[lo + t, a] / voxel_size))
                if q < 0:
                    q = 0
                ix[t, a] = q
                dims[a] = max(dims[a], q + 1)
        keys = np.empty(m, dtype=np.int64)
        for t in range(m):
            keys[t] = ix[t, 0] + dims[0] * (ix[t, 1] + dims[1] * ix[t, 2])
        o = np.argsort(keys, kind="mergesort")
        start = 0
        while start < m:
            stop = start + 1
            while stop < m and keys[o[stop]] == keys[o[start]]:
                stop += 1
            t0 = o[start]
            cx = (ix[t0, 0] + 0.5) * voxel_size
            cy = (ix[t0, 1] + 0.5) * voxel_size
            cz = (ix[t0, 2] + 0.5) * voxel_size
            best = -1
            bestd = np.inf
            for t in range(start, stop):
                j = lo + o[t]
                dx = xyz[j, 0] - cx
                dy = xyz[j, 1] - cy
                dz = xyz[j, 2] - cz
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < bestd or (d2 == bestd and j < best):
                    bestd = d2
                    best = j
            mask[best] = True
            start = stop
    return mask


# ------------------------------------------------------------ grid k-NN
# Exact k nearest neighbours within each segment on the Morton-sorted rows.
# Each segment gets a grid level L (cells of 2**(21 - L) Morton quanta, so a
# cell is a contiguous run of rows); a hash table maps (segment, cell) to its
# run. Queries of one cell share the candidate runs of the 3x3x3 cells
# around it; a query whose k-th distance exceeds the distance to that block's
# faces widens ring by ring (brute force over the segment after a few rings).
_TOP = (1 << _MORTON_BITS) - 1
_EMPTY = -1
_NEAR = np.array(
    sorted(
        ((dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)),
        key=lambda o: (abs(o[0]) + abs(o[1]) + abs(o[2]), o),
    ),
    dtype=np.int64,
)


@njit(cache=True, inline="always")
def _morton3(cx, cy, cz):
    return _spread(cx) | (_spread(cy) << 1) | (_spread(cz) << 2)


@njit(cache=True, inline="always")
def _quant(v, scale):
    q = int(v * scale)
    if q < 0:
        return 0
    if q > _TOP:
        return _TOP
    return q


_MAX_LEVEL = 16  # cells no finer than 2**-16 of a segment's extent


@njit(cache=True, inline="always")
def _high_bit(x):
    """Index of the highest set bit of ``x > 0`` (int64)."""
    hb = math.frexp(float(x))[1] - 1
    if hb > 62 or (1 << hb) > x:
        hb -= 1
    elif hb < 62 and (1 << (hb + 1)) <= x:
        hb += 1
    return hb


@_parallel
def grid_levels(keys, offsets, target):
    """Finest grid level at which a point's cell holds >= ``target`` points.

    The occupancy is the one points see (``sum n_c**2 / n`` over the
    occupied cells ``c``), computed for every level in one pass over the
    Morton-sorted keys.
    """
    n_seg = offsets.shape[0] - 1
    n_lev = _MAX_LEVEL + 1
    levels = np.zeros(n_seg, dtype=np.int64)
    for s in prange(n_seg):
        lo = offsets[s]
        hi = offsets[s + 1]
        cstart = np.full(n_lev, lo, dtype=np.int64)
        sumsq = np.zeros(n_lev)
        for i in range(lo + 1, hi):
            x = keys[i] ^ keys[i - 1]
            if x == 0:
                continue
            first = _MORTON_BITS - _high_bit(x) // 3  # new cell from this level
            for lev in range(first, n_lev):
                ln = i - cstart[lev]
                sumsq[lev] += ln * ln
                cstart[lev] = i
        n = hi - lo
        best = 0
        for lev in range(n_lev):
            ln = hi - cstart[lev]
            if sumsq[lev] + ln * ln >= target * n:
                best = lev
        levels[s] = best
    return levels


@njit(cache=True, inline="always")
def _hash(s, pre, mask):
    h = np.uint64(pre) * np.uint64(0x9E3779B97F4A7C15)
    h ^= np.uint64(s) * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= h >> np.uint64(29)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(32)
    return np.int64(h & np.uint64(mask))


@njit(cache=True)
def build_cells(keys, offsets, seg, levels):
    """Cell runs of every segment at its level, and the hash table over them."""
    n = keys.shape[0]
    start = np.empty(n + 1, dtype=np.int64)
    n_cells = 0
    for i in range(n):
        s = seg[i]
        sh = 3 * (_MORTON_BITS - levels[s])
        if i == offsets[s] or (keys[i] >> sh) != (keys[i - 1] >> sh):
            start[n_cells] = i
            n_cells += 1
    start[n_cells] = n
    cap = 1
    while cap < 2 * n_cells:
        cap *= 2
    mask = cap - 1
    t_seg = np.full(cap, _EMPTY, dtype=np.int64)
    t_pre = np.empty(cap, dtype=np.int64)
    t_cell = np.empty(cap, dtype=np.int64)
    for c in range(n_cells):
        i = start[c]
        s = seg[i]
        pre = keys[i] >> (3 * (_MORTON_BITS - levels[s]))
        h = _hash(s, pre, mask)
        while t_seg[h] != _EMPTY:
            h = (h + 1) & mask
        t_seg[h] = s
        t_pre[h] = pre
        t_cell[h] = c
    return start[: n_cells + 1].copy(), t_seg, t_pre, t_cell


@njit(cache=True, inline="always")
def _lookup(s, pre, t_seg, t_pre, t_cell):
    mask = t_seg.shape[0] - 1
    h = _hash(s, pre, mask)
    while True:
        ts = t_seg[h]
        if ts == _EMPTY:
            return -1
        if ts == s and t_pre[h] == pre:
            return t_cell[h]
        h = (h + 1) & mask


@njit(cache=True, inline="always")
def _push(bd, bi, k, cnt, d2, j):
    """Insert (d2, j) into the sorted top-k (ties by index); new count."""
    if cnt == k:
        if d2 > bd[k - 1] or (d2 == bd[k - 1] and j > bi[k - 1]):
            return cnt
        pos = k - 1
    else:
        pos = cnt
        cnt += 1
    while pos > 0 and (bd[pos - 1] > d2 or (bd[pos - 1] == d2 and bi[pos - 1] > j)):
        bd[pos] = bd[pos - 1]
        bi[pos] = bi[pos - 1]
        pos -= 1
    bd[pos] = d2
    bi[pos] = j
    return cnt


@njit(cache=True)
def _shell(xyz, i, s, lev, qc, r, scale_s, t_seg, t_pre, t_cell, start, bd, bi, k, cnt):
    """Add the cells at Chebyshev ring ``r`` around cell ``qc`` of query i."""
    side = 1 << lev
    for dx in range(-r, r + 1):
        cx = qc[0] + dx
        if cx < 0 or cx >= side:
            continue
        for dy in range(-r, r + 1):
            cy = qc[1] + dy
            if cy < 0 or cy >= side:
                continue
            for dz in range(-r, r + 1):
                if max(abs(dx), abs(dy), abs(dz)) != r:
                    continue
                cz = qc[2] + dz
                if cz < 0 or cz >= side:
                    continue
                c = _lookup(s, _morton3(cx, cy, cz), t_seg, t_pre, t_cell)
                if c < 0:
                    continue
                for j in range(start[c], start[c + 1]):
                    ex = xyz[j, 0] - xyz[i, 0]
                    ey = xyz[j, 1] - xyz[i, 1]
                    ez = xyz[j, 2] - xyz[i, 2]
                    cnt = _push(bd, bi, k, cnt, ex * ex + ey * ey + ez * ez, j)
    return cnt


@njit(cache=True, inline="always")
def _guaranteed(xyz, i, qc, r, side, hq):
    """Distance from query i to the faces of the (2r+1)**3 block (inf outside)."""
    g = np.inf
    for a in range(3):
        if qc[a] - r > 0:
            g = min(g, xyz[i, a] - (qc[a] - r) * hq)
        if qc[a] + r + 1 < side:
            g = min(g, (qc[a] + r + 1) * hq - xyz[i, a])
    return g


@_parallel
def grid_knn(xyz, seg, offsets, scale, levels, start, t_seg, t_pre, t_cell, k, out):
    """k nearest rows of the same segment for every row (query included).

    ``out`` (n * k) gets them in ascending distance (ties: lower row first);
    segments with fewer than ``k`` rows pad with ``n``.
    """
    n = xyz.shape[0]
    n_cells = start.shape[0] - 1
    n_blocks = (n_cells + 63) // 64
    for b in prange(n_blocks):
        bd = np.empty(k)
        bi = np.empty(k, dtype=np.int64)
        cand = np.empty((27, 5), dtype=np.int64)
        qc = np.empty(3, dtype=np.int64)
        for c0 in range(b * 64, min(n_cells, (b + 1) * 64)):
            r0 = start[c0]
            r1 = start[c0 + 1]
            s = seg[r0]
            lev = levels[s]
            side = 1 << lev
            sh = _MORTON_BITS - lev
            sc = scale[s]
            n_s = offsets[s + 1] - offsets[s]
            hq = (1 << sh) / sc if sc > 0 else np.inf
            for a in range(3):
                qc[a] = _quant(xyz[r0, a], sc) >> sh
            # the 3x3x3 cells around, nearest first (own cell, faces, edges,
            # corners), so that far cells can be pruned per query
            nc = 0
            for t in range(27):
                dx = _NEAR[t, 0]
                dy = _NEAR[t, 1]
                dz = _NEAR[t, 2]
                cx = qc[0] + dx
                cy = qc[1] + dy
                cz = qc[2] + dz
                if cx < 0 or cx >= side or cy < 0 or cy >= side or cz < 0 or cz >= side:
                    continue
                c = _lookup(s, _morton3(cx, cy, cz), t_seg, t_pre, t_cell)
                if c >= 0:
                    cand[nc, 0] = start[c]
                    cand[nc, 1] = start[c + 1]
                    cand[nc, 2] = dx
                    cand[nc, 3] = dy
                    cand[nc, 4] = dz
                    nc += 1
            lo0 = qc[0] * hq
            lo1 = qc[1] * hq
            lo2 = qc[2] * hq
            for i in range(r0, r1):
                cnt = 0
                found = 0
                worst = np.inf  # k-th distance so far (inf until k found)
                qx = xyz[i, 0]
                qy = xyz[i, 1]
                qz = xyz[i, 2]
                # gaps from the query to its own cell's faces
                gx0 = qx - lo0
                gy0 = qy - lo1
                gz0 = qz - lo2
                gx1 = hq - gx0
                gy1 = hq - gy0
                gz1 = hq - gz0
                for t in range(nc):
                    found += cand[t, 1] - cand[t, 0]
                    if cnt == k:
                        lb = 0.0
                        if cand[t, 2] < 0:
                            lb += gx0 * gx0
                        elif cand[t, 2] > 0:
                            lb += gx1 * gx1
                        if cand[t, 3] < 0:
                            lb += gy0 * gy0
                        elif cand[t, 3] > 0:
                            lb += gy1 * gy1
                        if cand[t, 4] < 0:
                            lb += gz0 * gz0
                        elif cand[t, 4] > 0:
                            lb += gz1 * gz1
                        if lb > worst:
                            continue
                    for j in range(cand[t, 0], cand[t, 1]):
                        ex = xyz[j, 0] - qx
                        ey = xyz[j, 1] - qy
                        ez = xyz[j, 2] - qz
                        dd = ex * ex + ey * ey + ez * ez
                        if dd <= worst:  # the common case (farther) skips here
                            cnt = _push(bd, bi, k, cnt, dd, j)
                            if cnt == k:
                                worst = bd[k - 1]
                r = 1
                while found < n_s:
                    g = _guaranteed(xyz, i, qc, r, side, hq)
                    if cnt == k and bd[k - 1] <= g * g:
                        break
                    r += 1
                    if r > 4 or r > side:
                        # far from everything at this level: brute force
                        cnt = 0
                        for j in range(offsets[s], offsets[s + 1]):
                            ex = xyz[j, 0] - xyz[i, 0]
                            ey = xyz[j, 1] - xyz[i, 1]
                            ez = xyz[j, 2] - xyz[i, 2]
                            cnt = _push(bd, bi, k, cnt, ex * ex + ey * ey + ez * ez, j)
                        break
                    cnt = _shell(
                        xyz,
                        i,
                        s,
                        lev,
                        qc,
                        r,
                        sc,
                        t_seg,
                        t_pre,
                        t_cell,
                        start,
                        bd,
                        bi,
                        k,
                        cnt,
                    )
                    found = 0  # unknown after a shell; stop only by distance
                    if (
                        qc[0] - r <= 0
                        and qc[1] - r <= 0
                        and qc[2] - r <= 0
                        and qc[0] + r + 1 >= side
                        and qc[1] + r + 1 >= side
                        and qc[2] + r + 1 >= side
                    ):
                        break  # the block covers the whole segment
                for t in range(k):
                    out[i * k + t] = bi[t] if t < cnt else n
