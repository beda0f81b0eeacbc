"""Raster kernels of the ground filter (a simple morphological filter, SMRF).

Private helpers behind :class:`sklearn_mls.GroundFilter`. All lengths here
are in the coordinates' own unit; the estimator converts its metric
parameters with its ``unit`` parameter.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy import ndimage
from scipy.spatial import cKDTree

__all__ = ["min_raster", "progressive_opening", "fill_surface", "sample_surface"]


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


def min_raster(xy, z, origin, cell, shape):
    """Lowest ``z`` per cell of a ``shape = (ny, nx)`` grid (inf where empty)."""
    ix, iy = cell_index(xy, origin, cell, shape)
    ny, nx = shape
    return _min_raster(ix, iy, np.ascontiguousarray(z, dtype=np.float64), nx, ny)


def max_raster(xy, z, origin, cell, shape):
    """Highest ``z`` per cell (-inf where empty)."""
    ix, iy = cell_index(xy, origin, cell, shape)
    ny, nx = shape
    return -_min_raster(ix, iy, -np.ascontiguousarray(z, dtype=np.float64), nx, ny)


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


def fill_surface(zmin, ground_cells, k=8):
    """Terrain raster: ground cells keep their lowest point, others interpolated.

    Each void cell takes the inverse-distance-weighted mean (power 2) of the
    ``k`` nearest ground cells (a k-d tree over the ground cells that border
    a void), which follows slopes across voids under cars and buildings.
    """
    holes = ~ground_cells
    if not holes.any() or not ground_cells.any():
        return _nearest_fill(zmin, ground_cells)
    surface = zmin.copy()
    rim = ground_cells & ndimage.binary_dilation(holes, structure=np.ones((3, 3), bool))
    rj, ri = np.nonzero(rim)
    hj, hi = np.nonzero(holes)
    k = min(k, rj.size)
    dist, idx = cKDTree(np.column_stack([ri, rj])).query(
        np.column_stack([hi, hj]), k=k, workers=-1
    )
    if k == 1:
        dist, idx = dist[:, None], idx[:, None]
    w = 1.0 / np.maximum(dist, 1e-12) ** 2
    surface[hj, hi] = (w * zmin[rj[idx], ri[idx]]).sum(axis=1) / w.sum(axis=1)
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
