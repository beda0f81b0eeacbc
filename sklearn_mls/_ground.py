"""Raster kernels of the ground filter (a simple morphological filter, SMRF).

Private helpers behind :class:`sklearn_mls.GroundFilter`. All lengths here
are in the coordinates' own unit; the estimator converts its metric
parameters with its ``unit`` parameter.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ._jit import njit

__all__ = [
    "cell_index",
    "progressive_opening",
    "fill_surface",
    "sample_surface",
    "fit_terrain",
    "fit_tiles",
    "terrain_at",
]


@njit(cache=True, nogil=True)
def _min_raster(ix, iy, z, nx, ny):
    out = np.full((ny, nx), np.inf)
    for k in range(z.shape[0]):
        j = iy[k]
        i = ix[k]
        if z[k] < out[j, i]:
            out[j, i] = z[k]
    return out


def cell_index(xy, origin, cell, shape):
    """Column and row of each point's cell (clipped to the grid)."""
    ij = np.floor((xy - origin) / cell).astype(np.int64)
    ny, nx = shape
    np.clip(ij[:, 0], 0, nx - 1, out=ij[:, 0])
    np.clip(ij[:, 1], 0, ny - 1, out=ij[:, 1])
    return ij[:, 0], ij[:, 1]


def _nearest_fill(values, valid):
    """Fill invalid cells with the value of the nearest valid cell."""
    if valid.all():
        return values.copy()
    if not valid.any():
        return np.zeros_like(values)
    _, (ii, jj) = ndimage.distance_transform_edt(~valid, return_indices=True)
    return values[ii, jj]


def _low_outliers(zmin, valid, cell, threshold):
    """Cells far below all their neighbours (multipath, noise) -> invalid."""
    filled = _nearest_fill(zmin, valid)
    neigh = ndimage.grey_erosion(
        np.where(valid, filled, np.inf),
        footprint=np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=bool),
        mode="nearest",
    )
    with np.errstate(invalid="ignore"):
        low = np.isfinite(neigh) & (neigh - zmin > threshold)
    return valid & low


def progressive_opening(zmin, valid, cell, slope, max_window):
    """SMRF's progressive opening: flag cells standing above the terrain.

    Windows of radius ``1, 2, ..., max_window / cell`` cells open the minimum
    surface in turn; a cell whose height drops by more than ``slope * radius``
    at some step is an object, not terrain. The opening is *masked*: empty
    cells take part in neither the erosion nor the dilation, so a facade whose
    foot is hidden (empty cells behind it, occluded ground in front) is not
    propped up by filled-in voids. Square windows keep every opening separable
    (linear in the raster size).
    """
    surface = np.where(valid, zmin, np.inf)
    objects = np.zeros(zmin.shape, dtype=bool)
    n_steps = max(1, int(np.ceil(max_window / cell)))
    for w in range(1, n_steps + 1):
        size = (2 * w + 1, 2 * w + 1)
        eroded = ndimage.minimum_filter(surface, size=size, mode="nearest")
        eroded[~valid] = -np.inf
        opened = ndimage.maximum_filter(eroded, size=size, mode="nearest")
        with np.errstate(invalid="ignore"):
            objects |= valid & ((surface - opened) > slope * w * cell)
        surface = np.where(valid, opened, np.inf)
    return objects & valid


def fill_surface(zmin, ground_cells, k=8, reach=3):
    """Terrain raster: ground cells keep their lowest point, others interpolated.

    Each void cell within ``reach`` cells of a cell holding points takes the
    inverse-distance-weighted mean (power 2) of the ``k`` nearest ground
    cells (a k-d tree over the ground cells that border a void), which
    follows slopes across voids under cars and buildings. Every point, its
    bilinear neighbours and their slope stencil lie within that reach; the
    rest of the raster (empty land far from the scan: most of a corridor's
    bounding box) copies its nearest interpolated cell.
    """
    holes = ~ground_cells
    if not holes.any() or not ground_cells.any():
        return _nearest_fill(zmin, ground_cells)
    occupied = np.isfinite(zmin)
    near = ndimage.binary_dilation(
        occupied, structure=np.ones((3, 3), bool), iterations=reach
    )
    surface = zmin.copy()
    rim = ground_cells & ndimage.binary_dilation(holes, structure=np.ones((3, 3), bool))
    rj, ri = np.nonzero(rim)
    hj, hi = np.nonzero(holes & near)
    if hj.size:
        k = min(k, rj.size)
        dist, idx = cKDTree(np.column_stack([ri, rj])).query(
            np.column_stack([hi, hj]), k=k, workers=-1
        )
        if k == 1:
            dist, idx = dist[:, None], idx[:, None]
        w = 1.0 / np.maximum(dist, 1e-12) ** 2
        surface[hj, hi] = (w * zmin[rj[idx], ri[idx]]).sum(axis=1) / w.sum(axis=1)
    known = ground_cells | near
    if not known.all():
        surface = _nearest_fill(surface, known)
    return surface


@njit(cache=True, nogil=True)
def _bilinear(surface, gx, gy):
    ny, nx = surface.shape
    out = np.empty(gx.shape[0])
    for k in range(gx.shape[0]):
        u = gx[k] - 0.5
        v = gy[k] - 0.5
        i0 = int(np.floor(u))
        j0 = int(np.floor(v))
        fu = u - i0
        fv = v - j0
        i1 = i0 + 1
        j1 = j0 + 1
        i0 = min(max(i0, 0), nx - 1)
        i1 = min(max(i1, 0), nx - 1)
        j0 = min(max(j0, 0), ny - 1)
        j1 = min(max(j1, 0), ny - 1)
        fu = min(max(fu, 0.0), 1.0)
        fv = min(max(fv, 0.0), 1.0)
        a = surface[j0, i0] * (1 - fu) + surface[j0, i1] * fu
        b = surface[j1, i0] * (1 - fu) + surface[j1, i1] * fu
        out[k] = a * (1 - fv) + b * fv
    return out


def sample_surface(surface, origin, cell, xy):
    """Bilinear interpolation of a cell-centred raster at points ``xy``."""
    g = (np.asarray(xy, dtype=np.float64) - origin) / cell
    return _bilinear(
        surface, np.ascontiguousarray(g[:, 0]), np.ascontiguousarray(g[:, 1])
    )


def slope_raster(surface, cell):
    """Terrain slope (rise over run) per cell."""
    gy = np.gradient(surface, cell, axis=0) if surface.shape[0] > 1 else 0.0
    gx = np.gradient(surface, cell, axis=1) if surface.shape[1] > 1 else 0.0
    return np.broadcast_to(np.hypot(gx, gy), surface.shape).copy()


def fit_terrain(
    ix, iy, z, shape, cell, *, slope, max_window, low_outlier, object_height
):
    """Terrain of one raster from each point's cell ``(ix, iy)`` and height.

    Returns the terrain surface, its slope and the cells that also hold
    points more than ``object_height`` above it (``object_height=None``: no
    such cells). Lengths in coordinate units.
    """
    zmin, zmax = height_rasters(ix, iy, z, shape)
    return terrain_from_rasters(
        zmin,
        zmax,
        cell,
        slope=slope,
        max_window=max_window,
        low_outlier=low_outlier,
        object_height=object_height,
    )


def height_rasters(ix, iy, z, shape):
    """Lowest and highest ``z`` per cell (``inf`` / ``-inf`` where empty);
    rasters of parts of a scan combine with ``np.minimum`` / ``np.maximum``."""
    ny, nx = shape
    z = np.ascontiguousarray(z, dtype=np.float64)
    return _min_raster(ix, iy, z, nx, ny), -_min_raster(ix, iy, -z, nx, ny)


def terrain_from_rasters(
    zmin, zmax, cell, *, slope, max_window, low_outlier, object_height
):
    """:func:`fit_terrain` from the height rasters (:func:`height_rasters`)."""
    valid = np.isfinite(zmin)
    if low_outlier is not None:
        valid &= ~_low_outliers(zmin, valid, cell, low_outlier)
    objects = progressive_opening(zmin, valid, cell, slope, max_window)
    surface = fill_surface(zmin, valid & ~objects)
    slopes = slope_raster(surface, cell)
    if object_height is not None:
        object_cells = valid & (zmax - surface > object_height)
    else:
        object_cells = np.zeros(zmin.shape, dtype=bool)
    return surface, slopes, object_cells


def terrain_margin(cell, max_window):
    """Cells of context a tile needs around its core: the widest opening
    (erosion then dilation, ``2 * max_window``) plus the outlier test and
    the bilinear interpolation's neighbour."""
    return 2 * max(1, int(np.ceil(max_window / cell))) + 3


def _tile_job(ix, iy, z, lo, hi, frame, cell, kw):
    """Terrain of the cells ``lo <= (i, j) < hi`` (the tile with its context,
    clipped to the scan's raster), edge-padded to ``frame = (before, after)``
    cells and cut to the tile core plus one cell (the bilinear neighbours).
    Clipping and edge padding reproduce one raster's borders exactly."""
    shape = (hi[1] - lo[1], hi[0] - lo[0])
    surface, slopes, objects = fit_terrain(ix, iy, z, shape, cell, **kw)
    (bx, by), (ax, ay), (cx, cy) = frame
    pad = ((by, ay), (bx, ax))
    out = []
    for a in (surface, slopes, objects):
        a = np.pad(a, pad, mode="edge")
        out.append(np.ascontiguousarray(a[cy[0] : cy[1], cx[0] : cx[1]]))
    return tuple(out)


def fit_tiles(cells, z, shape, tile, cell, kw, *, only=None, n_jobs=None, verbose=0):
    """Terrain tile by tile over the global cell indices ``cells`` (n, 2) of a
    ``shape = (ny, nx)`` raster.

    Each ``tile`` x ``tile``-cell tile holding points is filtered with
    :func:`terrain_margin` cells of context from its neighbours, so its core
    matches the one-raster result; only tiles with points are built, which
    keeps a long, thin corridor scan (whose bounding box is mostly empty)
    within memory. Tiles go through joblib, so any backend distributes them.
    Returns ``{(tx, ty): (surface, slope, object_cells)}``, each array
    covering cells ``tx * tile - 1 ... (tx + 1) * tile`` (and likewise in y).
    ``only``: build just these tiles (the others' points serve as context).
    """
    from joblib import Parallel, delayed

    from .utils._progress import progress

    n_cells = np.array([shape[1], shape[0]])
    margin = terrain_margin(cell, kw["max_window"])
    tij = cells // tile
    ntx = int(tij[:, 0].max()) + 1
    key = tij[:, 0] + ntx * tij[:, 1]
    order = np.argsort(key, kind="stable")
    ukeys, starts = np.unique(key[order], return_index=True)
    stops = np.append(starts[1:], order.size)
    where = {int(k): (int(a), int(b)) for k, a, b in zip(ukeys, starts, stops)}
    reach = int(np.ceil(margin / tile))
    if only is not None:
        wanted = [tx + ntx * ty for tx, ty in only if 0 <= tx < ntx]
        ukeys = np.array([k for k in wanted if k in where], dtype=np.int64)

    def jobs():
        for k in ukeys:
            tx, ty = int(k) % ntx, int(k) // ntx
            parts = [
                order[slice(*where[nk])]
                for dy in range(-reach, reach + 1)
                for dx in range(-reach, reach + 1)
                if 0 <= tx + dx < ntx and (nk := (tx + dx) + ntx * (ty + dy)) in where
            ]
            idx = np.concatenate(parts)
            start = np.array([tx * tile, ty * tile])
            want_lo, want_hi = start - margin, start + tile + margin
            lo = np.maximum(want_lo, 0)
            hi = np.minimum(want_hi, n_cells)
            local = cells[idx] - lo
            inside = np.all((local >= 0) & (local < hi - lo), axis=1)
            local = local[inside]
            before, after = lo - want_lo, want_hi - hi
            core = (margin - 1, margin + tile + 1)
            frame = (tuple(before), tuple(after), (core, core))
            yield delayed(_tile_job)(
                np.ascontiguousarray(local[:, 0]),
                np.ascontiguousarray(local[:, 1]),
                z[idx[inside]],
                lo,
                hi,
                frame,
                cell,
                kw,
            )

    keys = [(int(k) % ntx, int(k) // ntx) for k in ukeys]
    results = Parallel(n_jobs=n_jobs, prefer="threads")(
        progress(jobs(), verbose=verbose, desc="ground tiles", total=len(keys))
    )
    return dict(zip(keys, results))


def terrain_at(tiles, tile, grid):
    """Terrain height, slope and object-cell flag at continuous cell
    coordinates ``grid`` (n, 2; ``(xy - origin) / cell``) from tiles made
    by :func:`fit_tiles`. Points beyond every tile use the nearest tile."""
    n = grid.shape[0]
    height = np.empty(n)
    slope = np.empty(n)
    tight = np.zeros(n, dtype=bool)
    if n == 0:
        return height, slope, tight
    keys = np.array(list(tiles), dtype=np.int64)
    tij = np.floor(grid / tile).astype(np.int64)
    codes = (keys[:, 0] << 32) + keys[:, 1]
    by_code = np.argsort(codes)
    point_codes = (tij[:, 0] << 32) + tij[:, 1]
    pos = np.minimum(np.searchsorted(codes[by_code], point_codes), codes.size - 1)
    t_id = np.where(codes[by_code][pos] == point_codes, by_code[pos], -1)
    missing = t_id < 0
    if missing.any():
        _, nearest = cKDTree(keys).query(tij[missing])
        t_id[missing] = nearest
    order = np.argsort(t_id, kind="stable")
    ids, starts = np.unique(t_id[order], return_index=True)
    stops = np.append(starts[1:], n)
    for t, a, b in zip(ids, starts, stops):
        sel = order[a:b]
        surface, slopes, objects = tiles[tuple(keys[t].tolist())]
        g = grid[sel] - (keys[t] * tile - 1)
        gx = np.ascontiguousarray(g[:, 0])
        gy = np.ascontiguousarray(g[:, 1])
        height[sel] = _bilinear(surface, gx, gy)
        slope[sel] = _bilinear(slopes, gx, gy)
        ny, nx = objects.shape
        ci = np.clip(np.floor(gx).astype(np.int64), 0, nx - 1)
        cj = np.clip(np.floor(gy).astype(np.int64), 0, ny - 1)
        tight[sel] = objects[cj, ci]
    return height, slope, tight
