"""Numba kernels of :class:`~sklearn_mls.VoxelGridTransformer`.

All kernels run on the flat ``(N, d)`` points plus ``offsets`` of a
:class:`~sklearn_mls.SegmentArray`, in parallel over the (segment, rotation)
tasks; each task writes its own grid, so there are no write races and the
result does not depend on the number of threads.

Grid geometry (shared by every kernel)
--------------------------------------
For one task (segment ``s`` rotated by angle ``a`` about the vertical axis):

1. ``q = R(a) @ (p - p0)`` for each point ``p`` (``p0`` = the segment's first
   point, subtracted for round-off only; ``R(a)`` rotates x, y, keeps z).
2. A centre ``c`` of the rotated points: centroid, bounding-box centre, or
   bottom-centre (bounding-box centre in x, y and the lowest z).
3. The voxel size ``r``: the given resolution, or (``fit``) the largest
   bounding-box edge divided by ``G - 1``, so the whole segment fits.
4. Continuous grid coordinates ``u = (q - c) / r + h`` with ``h = G / 2`` on
   every axis except z under bottom centring (``h = 0``: the lowest point is
   in layer 0); voxel ``(i, j, k) = floor(u)``; ``i`` is x, ``j`` y, ``k`` z.
5. Points with a coordinate outside ``[0, G)`` are dropped, or clipped to the
   border voxel (``clip``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._jit import njit

# centring codes
CENTROID = 0
BBOX = 1
BOTTOM = 2
# occupancy codes
HIT = 0
DENSITY = 1
FREE_SPACE = 2


@njit(cache=True, inline="always")
def _rotated(points, p, cx, cy, cz, x0, y0, z0, c, s):
    """Columns ``cx, cy, cz`` of point ``p`` minus ``p0``, rotated by
    ``(c, s)`` about the vertical axis (step 1 of the grid geometry)."""
    x = points[p, cx] - x0
    y = points[p, cy] - y0
    z = points[p, cz] - z0
    return c * x - s * y, s * x + c * y, z


#: The x, y, z columns of the points.
_XYZ = (0, 1, 2)


@njit(cache=True, inline="always")
def _grid_coords(points, p, cols, frame, c, s):
    """Continuous grid coordinates ``u`` of columns ``cols`` of point ``p``
    (steps 1 and 4; ``frame`` is :func:`_task_frame`'s result)."""
    x0, y0, z0, cx, cy, cz, inv, half, hz = frame
    xr, yr, z = _rotated(points, p, cols[0], cols[1], cols[2], x0, y0, z0, c, s)
    return (xr - cx) * inv + half, (yr - cy) * inv + half, (z - cz) * inv + hz


@njit(cache=True, inline="always")
def _task(tasks, t):
    """Point range, rotation and :func:`_task_frame` of task ``t``.

    ``tasks`` is ``(points, offsets, seg_idx, cos_a, sin_a, grid_size,
    resolution, fit, centering)``: ``seg_idx[t]`` is the segment of task
    ``t``, ``cos_a[t]``, ``sin_a[t]`` its rotation.
    """
    points, offsets, seg_idx, cos_a, sin_a, g, res, fit, centering = tasks
    sgi = seg_idx[t]
    lo = offsets[sgi]
    hi = offsets[sgi + 1]
    c = cos_a[t]
    s = sin_a[t]
    frame = _task_frame(points, lo, hi, c, s, centering, fit, res, g)
    return lo, hi, c, s, frame


@njit(cache=True)
def _task_frame(points, lo, hi, c, s, centering, fit, resolution, grid_size):
    """Centre (cx, cy, cz), inverse voxel size, x-y and z offsets of one task."""
    x0 = points[lo, 0]
    y0 = points[lo, 1]
    z0 = points[lo, 2]
    mnx = mny = mnz = np.inf
    mxx = mxy = mxz = -np.inf
    sx = sy = sz = 0.0
    for p in range(lo, hi):
        xr, yr, z = _rotated(points, p, 0, 1, 2, x0, y0, z0, c, s)
        mnx = min(mnx, xr)
        mxx = max(mxx, xr)
        mny = min(mny, yr)
        mxy = max(mxy, yr)
        mnz = min(mnz, z)
        mxz = max(mxz, z)
        sx += xr
        sy += yr
        sz += z
    n = hi - lo
    if centering == CENTROID:
        cx = sx / n
        cy = sy / n
        cz = sz / n
    else:
        cx = 0.5 * (mnx + mxx)
        cy = 0.5 * (mny + mxy)
        cz = 0.5 * (mnz + mxz) if centering == BBOX else mnz
    if fit and centering == CENTROID:
        # about a centroid the reach on one side can pass half the edge
        reach = max(max(cx - mnx, mxx - cx), max(cy - mny, mxy - cy))
        reach = max(reach, max(cz - mnz, mxz - cz))
        r = 2.0 * reach / (grid_size - 1) if reach > 0 else 1.0
    elif fit:
        ext = max(mxx - mnx, max(mxy - mny, mxz - mnz))
        r = ext / (grid_size - 1) if ext > 0 else 1.0
    else:
        r = resolution
    half = 0.5 * grid_size
    hz = 0.0 if centering == BOTTOM else half
    return x0, y0, z0, cx, cy, cz, 1.0 / r, half, hz


@njit(cache=True)
def _cell(u, g, clip):
    """Voxel index of continuous coordinate ``u``; -1 when outside (drop)."""
    if u >= 0.0 and u < g:
        return int(u)
    if not clip:
        return -1
    if u < 0.0:
        return 0
    if u >= g:
        return g - 1
    return -1  # NaN


@njit(parallel=True, cache=True)
def voxelize_counts(tasks, occupancy, clip, out):
    """Hit or density grids: ``out[t, 0]`` for task ``t`` (zero-filled).

    ``tasks`` as for :func:`_task`. ``occupancy`` is ``HIT`` (1 where any
    point falls) or ``DENSITY`` (point count divided by the task's largest
    count).
    """
    points, g = tasks[0], tasks[5]
    for t in prange(tasks[2].shape[0]):
        lo, hi, c, s, frame = _task(tasks, t)
        grid = out[t, 0]
        for p in range(lo, hi):
            ux, uy, uz = _grid_coords(points, p, _XYZ, frame, c, s)
            i, j, k = _cell(ux, g, clip), _cell(uy, g, clip), _cell(uz, g, clip)
            if i < 0 or j < 0 or k < 0:
                continue
            if occupancy == HIT:
                grid[i, j, k] = 1.0
            else:
                grid[i, j, k] += 1.0
        if occupancy == DENSITY:
            mx = 0.0
            for i in range(g):
                for j in range(g):
                    for k in range(g):
                        mx = max(mx, grid[i, j, k])
            if mx > 0:
                sc = 1.0 / mx
                for i in range(g):
                    for j in range(g):
                        for k in range(g):
                            grid[i, j, k] *= sc


@njit(cache=True, inline="always")
def _walk_axis(t0, p, i, d):
    """One axis of the walk: step, ``t`` between crossings, first crossing
    (entry point ``p`` at ``t0`` in voxel ``i``, direction ``d``)."""
    step = 1 if d > 0 else -1
    t_delta = abs(1.0 / d) if d != 0.0 else np.inf
    if d > 0:
        t_max = t0 + (i + 1 - p) / d
    elif d < 0:
        t_max = t0 + (i - p) / d
    else:
        t_max = np.inf
    return step, t_delta, t_max


@njit(cache=True)
def _traverse(ax, ay, az, bx, by, bz, g, passes, ei, ej, ek):
    """Amanatides-Woo walk from ``a`` to ``b`` (grid units), clipped to the
    box ``[0, g)^3``; counts a pass in every voxel before the end voxel
    ``(ei, ej, ek)``."""
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    t0 = 0.0
    t1 = 1.0
    # slab clipping
    for axis in range(3):
        if axis == 0:
            a, d = ax, dx
        elif axis == 1:
            a, d = ay, dy
        else:
            a, d = az, dz
        if d == 0.0:
            if a < 0.0 or a >= g:
                return
        else:
            ta = (0.0 - a) / d
            tb = (g - a) / d
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
    if t0 >= t1:
        return
    px = ax + t0 * dx
    py = ay + t0 * dy
    pz = az + t0 * dz
    i = min(max(int(math.floor(px)), 0), g - 1)
    j = min(max(int(math.floor(py)), 0), g - 1)
    k = min(max(int(math.floor(pz)), 0), g - 1)
    si, tdx, tmx = _walk_axis(t0, px, i, dx)
    sj, tdy, tmy = _walk_axis(t0, py, j, dy)
    sk, tdz, tmz = _walk_axis(t0, pz, k, dz)
    for _ in range(3 * g + 3):
        if i == ei and j == ej and k == ek:
            return
        passes[i, j, k] += 1.0
        if tmx <= tmy and tmx <= tmz:
            if tmx > t1:
                return
            i += si
            tmx += tdx
        elif tmy <= tmz:
            if tmy > t1:
                return
            j += sj
            tmy += tdy
        else:
            if tmz > t1:
                return
            k += sk
            tmz += tdz
        if i < 0 or j < 0 or k < 0 or i >= g or j >= g or k >= g:
            return


@njit(parallel=True, cache=True)
def voxelize_free_space(tasks, clip, sensor_cols, out):
    """Free-space-aware grids (VoxNet's density model with a flat prior).

    ``tasks`` as for :func:`_task`. Each point casts a ray from its sensor
    position (columns ``sensor_cols``, same frame as x, y, z) to itself.
    With ``h`` hits and ``m`` passes (rays through without a hit) a voxel
    holds ``(h - m) / (h + m + 2)``: the Beta(1, 1) posterior mean of the
    occupancy probability, ``2 * mu - 1`` so that an unobserved voxel is 0,
    an observed-free one negative and an occupied one positive.
    """
    points, g = tasks[0], tasks[5]
    for t in prange(tasks[2].shape[0]):
        lo, hi, c, s, frame = _task(tasks, t)
        hits = out[t, 0]
        passes = np.zeros((g, g, g), dtype=np.float32)
        for p in range(lo, hi):
            ux, uy, uz = _grid_coords(points, p, _XYZ, frame, c, s)
            vx, vy, vz = _grid_coords(points, p, sensor_cols, frame, c, s)
            i, j, k = _cell(ux, g, clip), _cell(uy, g, clip), _cell(uz, g, clip)
            inside = i >= 0 and j >= 0 and k >= 0
            if inside:
                hits[i, j, k] += 1.0
            _traverse(vx, vy, vz, ux, uy, uz, g, passes, i, j, k)
        for i in range(g):
            for j in range(g):
                for k in range(g):
                    h = hits[i, j, k]
                    m = passes[i, j, k]
                    hits[i, j, k] = (h - m) / (h + m + 2.0) if h + m > 0 else 0.0


def voxelize_numpy_loop(points, offsets, grid_size, resolution):
    """Reference peer: per-object NumPy loop (hit grids, bottom centring).

    Used by the tests (as an oracle) and the benchmark (as a peer).
    """
    n = len(offsets) - 1
    g = grid_size
    out = np.zeros((n, 1, g, g, g), dtype=np.float32)
    for s in range(n):
        p = points[offsets[s] : offsets[s + 1], :3]
        mn = p.min(axis=0)
        mx = p.max(axis=0)
        cx, cy = 0.5 * (mn[:2] + mx[:2])
        u = np.empty_like(p)
        u[:, 0] = (p[:, 0] - cx) / resolution + 0.5 * g
        u[:, 1] = (p[:, 1] - cy) / resolution + 0.5 * g
        u[:, 2] = (p[:, 2] - mn[2]) / resolution
        keep = np.all((u >= 0) & (u < g), axis=1)
        ijk = u[keep].astype(np.int64)
        out[s, 0, ijk[:, 0], ijk[:, 1], ijk[:, 2]] = 1.0
    return out


def voxelize_numpy_vectorized(points, offsets, grid_size, resolution):
    """Reference peer: one vectorised NumPy pass over all points (hit grids,
    bottom centring)."""
    n = len(offsets) - 1
    g = grid_size
    p = points[:, :3]
    seg = np.repeat(np.arange(n), np.diff(offsets))
    starts = offsets[:-1]
    mn = np.minimum.reduceat(p, starts, axis=0)
    mx = np.maximum.reduceat(p, starts, axis=0)
    ctr = 0.5 * (mn + mx)
    ctr[:, 2] = mn[:, 2]
    h = np.array([0.5 * g, 0.5 * g, 0.0])
    u = (p - ctr[seg]) / resolution + h
    keep = np.all((u >= 0) & (u < g), axis=1)
    ijk = u[keep].astype(np.int64)
    flat = ((seg[keep] * g + ijk[:, 0]) * g + ijk[:, 1]) * g + ijk[:, 2]
    out = np.zeros(n * g**3, dtype=np.float32)
    out[flat] = 1.0
    return out.reshape(n, 1, g, g, g)
