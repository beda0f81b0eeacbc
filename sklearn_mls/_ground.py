"""Ground filter (a simple morphological filter, SMRF): estimator and kernels.

:class:`GroundFilter` is an unsupervised binary *point classifier*: ``fit``
learns a terrain model (a raster DTM), ``predict`` labels points 1 (ground)
or 0 (other) by their height above it, ``fit_predict`` does both on one
scan. It mirrors scikit-learn's outlier detectors (``fit`` / ``predict`` /
``fit_predict``) but with 1/0 labels, so it does not claim ``OutlierMixin``
(whose checks require -1/1). :func:`fit_predict_buckets` is its out-of-core
fit, over points spilled to disk in buckets.

All lengths in the raster kernels are in the coordinates' own unit; the
estimator converts its metric parameters with its ``unit`` parameter.
"""

from __future__ import annotations

import copy
import warnings
from numbers import Real

import numpy as np
from joblib import Parallel, delayed
from numba import prange
from scipy import ndimage
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ._jit import njit, parallel_kernel
from .utils._dask import local_map
from .utils._precision import warn_if_float32_too_coarse
from .utils._progress import progress
from .utils._sklearn import N_JOBS, Interval, StrOptions, _fit_context
from .utils._spatial import validate_scan_points

__all__ = [
    "GroundFilter",
    "fit_predict_buckets",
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


@njit(cache=True, nogil=True, inline="always")
def _cell_of(g, n):
    """Cell of grid coordinate ``g`` (``floor``, clipped to ``0 .. n - 1``)."""
    return min(max(np.int64(np.floor(g)), 0), n - 1)


@parallel_kernel
def _cell_index(xy, ox, oy, cell, nx, ny):
    """Column and row of each point's cell, in parallel over the points."""
    ix = np.empty(xy.shape[0], dtype=np.int64)
    iy = np.empty(xy.shape[0], dtype=np.int64)
    for k in prange(xy.shape[0]):
        ix[k] = _cell_of((xy[k, 0] - ox) / cell, nx)
        iy[k] = _cell_of((xy[k, 1] - oy) / cell, ny)
    return ix, iy


def cell_index(xy, origin, cell, shape):
    """Column and row of each point's cell (clipped to the grid)."""
    ny, nx = shape
    if isinstance(xy, np.ndarray) and xy.dtype == np.float64 and xy.ndim == 2:
        # one pass, no temporaries; the same arithmetic as below
        o = np.asarray(origin, dtype=np.float64)
        return _cell_index(xy, float(o[0]), float(o[1]), float(cell), nx, ny)
    ij = np.floor((xy - origin) / cell).astype(np.int64)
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
    out = np.empty(gx.shape[0])
    for k in range(gx.shape[0]):
        out[k] = _bilinear_at(surface, gx[k], gy[k])
    return out


@njit(cache=True, nogil=True, inline="always")
def _bilinear_at(surface, gx, gy):
    """The cell-centred raster ``surface`` at grid coordinates ``gx, gy``."""
    ny, nx = surface.shape
    u = gx - 0.5
    v = gy - 0.5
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
    return a * (1 - fv) + b * fv


@parallel_kernel
def _raster_labels(xy, z, ox, oy, cell, surface, slopes, tight, params):
    """1 (ground) / 0 of each point against one terrain raster, in one pass:
    :meth:`GroundFilter._predict` with :func:`sample_surface` and
    :func:`cell_index`, the same arithmetic in the same order. ``params``:
    threshold, slope scaling, unit and the tight limit (NaN: none). In
    parallel over the points (each writes its own label)."""
    threshold, scaling, unit, limit = params[0], params[1], params[2], params[3]
    ny, nx = surface.shape
    out = np.empty(xy.shape[0], dtype=np.int64)
    for k in prange(xy.shape[0]):
        gx = (xy[k, 0] - ox) / cell
        gy = (xy[k, 1] - oy) / cell
        h = z[k] - _bilinear_at(surface, gx, gy)
        allowed = (threshold + scaling * _bilinear_at(slopes, gx, gy)) / unit
        # as np.minimum: a NaN ``allowed`` stays NaN
        if (
            not np.isnan(limit)
            and tight[_cell_of(gy, ny), _cell_of(gx, nx)]
            and allowed > limit
        ):
            allowed = limit
        out[k] = 1 if abs(h) <= allowed else 0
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


_OBJECT_HEIGHT = 0.5  # metres: a cell holding points this high holds an object
_MAX_CELLS = 30_000_000  # ~240 MB per raster; the filter holds a few
_AUTO_MAX_CELLS = 4_000_000  # tile_size="auto": one raster up to this size
_AUTO_TILE_CELLS = 500  # tile edge of tile_size="auto" beyond it
_SPARSE_TILE_POINTS = 1000  # fewer per occupied tile: warn (mostly empty)


class GroundFilter(BaseEstimator):
    """Label ground points of a scan with a simple morphological filter (SMRF).

    The filter follows Pingel, Clarke & McBride (2013, "An improved simple
    morphological filter for the terrain classification of airborne LIDAR
    data"): the lowest point of every ``cell_size`` cell forms a minimum
    surface; empty cells are filled from their neighbours; the surface is
    opened (grey-scale erosion then dilation) with windows growing one cell at
    a time up to ``max_window``, and a cell whose height drops by more than
    ``slope`` times the window radius in one step stands *on* the terrain
    (car, wall, trunk, canopy) rather than being it. The remaining cells give
    the terrain model (voids linearly interpolated from their rims); a point
    is ground when it lies within ``threshold + slope_scaling * local slope``
    of that surface.

    Why this filter for streets: an opening with a flat window preserves any
    plane, so a sloped street is never cut, and it only shaves convex bumps
    (a cambered road's crown, a few centimetres) by far less than the slope
    threshold of the windows that reach them; a curb is a 0.1-0.2 m step
    between two terrain plateaus wider than the first window, so neither the
    road nor the raised sidewalk is flagged, while the final comparison
    against an interpolated — not planar — terrain follows the camber, the
    grade and the curb line. A single plane (RANSAC) cannot follow camber,
    grade changes or curbs; a cloth simulation needs rigidity tuning per slope
    and iterates per point; the progressive morphological filter (Zhang 2003)
    is SMRF with a coarser window schedule. The windows are squares, so every
    opening is separable and linear in the raster size.

    Parameters
    ----------
    cell_size : float, default=0.5
        Raster cell edge, in metres.
    slope : float, default=0.15
        Terrain slope (rise over run) the opening tolerates; raise it for
        steep terrain.
    max_window : float, default=16.0
        Largest opening radius, in metres: should exceed half the width of the
        largest object standing on the ground (buildings in airborne scans,
        buses in street scans).
    threshold : float, default=0.2
        Largest height above (or below) the terrain of a ground point, in
        metres, on flat terrain.
    slope_scaling : float, default=1.25
        Extra height allowance per unit of local terrain slope (metres per
        rise-over-run), for steep or rough ground.
    object_threshold : float or None, default=0.05
        In cells that also hold points more than 0.5 m above the terrain
        (the foot of a wall, a wheel, a pole), the largest height of a ground
        point, in metres: the lowest centimetres of an object are not ground.
        ``None`` applies ``threshold`` everywhere.
    low_outlier : float or None, default=1.0
        Cells whose lowest point lies more than this many metres below all
        eight neighbours are treated as noise (multipath, low outliers) when
        building the terrain; ``None`` keeps every cell.
    unit : float, default=1.0
        Length of one coordinate unit in metres: 1.0 for metres, 0.3048 for
        (international) feet. All metric parameters are converted with it.
    tile_size : float, "auto" or None, default="auto"
        Build the terrain in square tiles of this edge (metres), each with
        ``2 * max_window`` of context from its neighbours, and only where the
        scan has points: a survey corridor kilometres long fills a sliver of
        its bounding box, whose single raster would not fit in memory.
        ``"auto"`` uses one raster while the bounding box needs at most
        4 million cells (1 km² at 0.5 m) and tiles of 500 cells beyond;
        ``None`` always uses one raster (and refuses one over 30 million
        cells). On dense street scans tiles give the labels of one raster
        (tested); on sparse airborne data the masked opening can reach past
        the context, and a few labels differ (137 of Autzen's 110,000).
    n_jobs : int or None, default=None
        Parallel jobs over tiles (joblib; ``None`` means 1 unless in a
        :func:`joblib.parallel_config` context, whose backend is used).
    verbose : int, default=0
        Progress bar over tiles.

    Notes
    -----
    Columns after the third are ignored. Two columns are read as a vertical
    profile (distance along the profile, height): the terrain is then 1-D.

    Attributes
    ----------
    labels_ : ndarray of int64, shape (n_points,)
        1 for ground, 0 for other points of the training scan.
    surface_ : ndarray of shape (n_rows, n_columns) or None
        Terrain model (height per cell centre, coordinate units); ``None``
        when tiled (see ``tiles_``).
    slope_ : ndarray of shape (n_rows, n_columns) or None
        Terrain slope per cell; ``None`` when tiled.
    object_cells_ : ndarray of bool, shape (n_rows, n_columns) or None
        Cells that also hold object points; ``None`` when tiled.
    tiles_ : dict or None
        When tiled: ``(tx, ty) -> (surface, slope, object_cells)`` for every
        tile holding points, each raster covering cells ``tx * tile_cells_ - 1``
        to ``(tx + 1) * tile_cells_`` from ``origin_`` (likewise in y);
        ``None`` for one raster.
    tile_cells_ : int or None
        Tile edge in cells, ``None`` for one raster.
    origin_ : ndarray of shape (2,)
        x, y of the raster's lower-left corner.
    cell_ : float
        Cell edge in coordinate units.
    n_features_in_ : int

    See Also
    --------
    ConnectedComponentSegmenter, SceneSegmenter

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import GroundFilter
    >>> rng = np.random.default_rng(0)
    >>> xy, z = rng.uniform(0, 20, (4000, 2)), rng.normal(0, 0.01, 4000)
    >>> road = np.column_stack([xy, z])
    >>> box = rng.uniform([8, 8, 0.3], [10, 10, 1.8], (500, 3))
    >>> labels = GroundFilter().fit_predict(np.vstack([road, box]))
    >>> labels[:4000].mean() > 0.99, labels[4000:].mean() < 0.01
    (np.True_, np.True_)
    """

    _parameter_constraints = {
        "cell_size": [Interval(Real, 0, None, closed="neither")],
        "slope": [Interval(Real, 0, None, closed="left")],
        "max_window": [Interval(Real, 0, None, closed="neither")],
        "threshold": [Interval(Real, 0, None, closed="left")],
        "slope_scaling": [Interval(Real, 0, None, closed="left")],
        "object_threshold": [Interval(Real, 0, None, closed="left"), None],
        "low_outlier": [Interval(Real, 0, None, closed="neither"), None],
        "unit": [Interval(Real, 0, None, closed="neither")],
        "tile_size": [
            Interval(Real, 0, None, closed="neither"),
            StrOptions({"auto"}),
            None,
        ],
        "n_jobs": N_JOBS,
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        *,
        cell_size=0.5,
        slope=0.15,
        max_window=16.0,
        threshold=0.2,
        slope_scaling=1.25,
        object_threshold=0.05,
        low_outlier=1.0,
        unit=1.0,
        tile_size="auto",
        n_jobs=None,
        verbose=0,
    ):
        self.cell_size = cell_size
        self.slope = slope
        self.max_window = max_window
        self.threshold = threshold
        self.slope_scaling = slope_scaling
        self.object_threshold = object_threshold
        self.low_outlier = low_outlier
        self.unit = unit
        self.tile_size = tile_size
        self.n_jobs = n_jobs
        self.verbose = verbose

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the terrain model of the scan ``X``.

        Parameters
        ----------
        X : array-like of shape (n_points, d), d >= 2
            Points as rows, columns x, y, z first (two columns: a vertical
            profile, distance along it and height).
        y : None
            Ignored.

        Returns
        -------
        self
        """
        X = validate_scan_points(self, X)
        self._warn_precision(X, stacklevel=5)  # under fit's _fit_context
        xy, z = _xy_z(X)
        # column by column: several times faster than reducing over axis 0
        lo = np.array([xy[:, 0].min(), xy[:, 1].min()])
        hi = np.array([xy[:, 0].max(), xy[:, 1].max()])
        shape, tile, kw = self._start_fit(lo, hi)
        cells = cell_index(xy, self.origin_, self.cell_, shape)
        if tile is None:
            self.surface_, self.slope_, self.object_cells_ = fit_terrain(
                *cells, z, shape, self.cell_, **kw
            )
        else:
            cells = np.column_stack(cells)
            self._warn_sparse(cells, tile, shape)
            self.tiles_ = fit_tiles(
                cells,
                z,
                shape,
                tile,
                self.cell_,
                kw,
                n_jobs=self.n_jobs,
                verbose=self.verbose,
            )
        self.labels_ = self._predict(xy, z)
        return self

    def _warn_sparse(self, cells, tile, shape):
        """Warn when the points are so sparse for the cell size that the
        terrain is computed on rasters that are almost all empty (slowly):
        fewer than ``_SPARSE_TILE_POINTS`` points per tile that holds any."""
        tij = cells // tile
        n_tiles = np.unique(tij[:, 0] + (shape[1] // tile + 1) * tij[:, 1]).size
        per_tile = len(cells) / n_tiles
        if per_tile < _SPARSE_TILE_POINTS:
            warnings.warn(
                f"GroundFilter: {len(cells):,} points over {n_tiles} tiles of "
                f"{tile} x {tile} cells ({per_tile:.0f} points per tile): at "
                f"cell_size={self.cell_size} m the terrain rasters are almost "
                "empty and slow to filter; for a scan this sparse raise "
                "cell_size (and check `unit`).",
                UserWarning,
                stacklevel=6,
            )

    def _start_fit(self, lo, hi):
        """Set the layout of a scan spanning ``lo``-``hi`` in x-y (``origin_``,
        ``cell_``, ``tile_cells_``; the terrain attributes ``None``); return
        the raster shape, the tile edge in cells and the terrain keywords."""
        cell, shape, tile = self._layout(lo, hi)
        self.origin_ = lo
        self.cell_ = cell
        self.tile_cells_ = tile
        self.surface_ = self.slope_ = self.object_cells_ = self.tiles_ = None
        return shape, tile, self._terrain_kwargs()

    def _layout(self, lo, hi):
        """Cell edge (coordinate units), raster shape ``(ny, nx)`` and tile
        edge in cells (``None``: one raster) for a scan spanning ``lo``-``hi``
        in x-y."""
        unit = float(self.unit)
        cell = float(self.cell_size) / unit
        nx, ny = (int(v) for v in np.floor((hi - lo) / cell) + 1)
        if self.tile_size == "auto":
            tile = _AUTO_TILE_CELLS if nx * ny > _AUTO_MAX_CELLS else None
        elif self.tile_size is None:
            tile = None
        else:
            tile = max(1, int(round(float(self.tile_size) / unit / cell)))
        if tile is None and nx * ny > _MAX_CELLS:
            raise ValueError(
                f"GroundFilter: the scan's extent needs a {nx} x {ny} raster at "
                f"cell_size={self.cell_size} m (more than {_MAX_CELLS} cells); "
                "raise cell_size, check `unit` (coordinates in feet need "
                "unit=0.3048), or set tile_size (e.g. 'auto')."
            )
        return cell, (ny, nx), tile

    def _warn_precision(self, X, stacklevel=4):
        sizes = [("cell_size", self.cell_size), ("threshold", self.threshold)]
        name, size = min((p for p in sizes if p[1] > 0), key=lambda p: p[1])
        warn_if_float32_too_coarse(
            X,
            float(size) / float(self.unit),
            estimator=type(self).__name__,
            what=f"{name}={size} m",
            stacklevel=stacklevel,
        )

    def _terrain_kwargs(self):
        """Keyword arguments of :func:`fit_terrain`, in coordinate units."""
        unit = float(self.unit)
        return {
            "slope": float(self.slope),
            "max_window": float(self.max_window) / unit,
            "low_outlier": None
            if self.low_outlier is None
            else float(self.low_outlier) / unit,
            "object_height": None
            if self.object_threshold is None
            else _OBJECT_HEIGHT / unit,
        }

    def _terrain(self, xy):
        """Terrain height, slope and object-cell flag under each point."""
        if self.tiles_ is not None:
            grid = (np.asarray(xy, dtype=np.float64) - self.origin_) / self.cell_
            return terrain_at(self.tiles_, self.tile_cells_, grid)
        height = sample_surface(self.surface_, self.origin_, self.cell_, xy)
        slope = sample_surface(self.slope_, self.origin_, self.cell_, xy)
        ix, iy = cell_index(xy, self.origin_, self.cell_, self.surface_.shape)
        return height, slope, self.object_cells_[iy, ix]

    def _predict(self, xy, z):
        if self.tiles_ is None and xy.dtype == z.dtype == np.float64:
            limit = np.nan
            if self.object_threshold is not None:
                limit = self.object_threshold / self.unit
            params = np.array(
                [self.threshold, self.slope_scaling, self.unit, limit], dtype=float
            )
            o = np.asarray(self.origin_, dtype=np.float64)
            return _raster_labels(
                xy, z, float(o[0]), float(o[1]), float(self.cell_),
                self.surface_, self.slope_, self.object_cells_, params,
            )  # fmt: skip
        terrain, s, tight = self._terrain(xy)
        h = z - terrain
        allowed = (self.threshold + self.slope_scaling * s) / self.unit
        if self.object_threshold is not None:
            allowed = np.where(
                tight, np.minimum(allowed, self.object_threshold / self.unit), allowed
            )
        return (np.abs(h) <= allowed).astype(np.int64)

    def predict(self, X):
        """Label points of ``X`` 1 (ground) or 0 (other) against the fitted terrain.

        Parameters
        ----------
        X : array-like of shape (n_points, d)
            Points in the frame and columns of the scan given to :meth:`fit`.

        Returns
        -------
        labels : ndarray of int64, shape (n_points,)
        """
        return self._predict(*self._fitted_points(X))

    def fit_predict(self, X, y=None):
        """Fit the terrain to ``X`` and label its points (1 ground, 0 other).

        Parameters
        ----------
        X : array-like of shape (n_points, d)
            The scan, as for :meth:`fit`.
        y : None
            Ignored.

        Returns
        -------
        labels : ndarray of int64, shape (n_points,)
        """
        return self.fit(X).labels_.copy()

    def height_above_ground(self, X):
        """Height of each point above the fitted terrain, in coordinate units.

        Parameters
        ----------
        X : array-like of shape (n_points, d)
            Points, as for :meth:`predict`.

        Returns
        -------
        height : ndarray of shape (n_points,)
        """
        xy, z = self._fitted_points(X)
        return z - self._terrain(xy)[0]

    def _fitted_points(self, X):
        """x-y and heights of the points ``X`` given to a fitted filter."""
        check_is_fitted(self)
        X = validate_scan_points(self, X, reset=False)
        self._warn_precision(X, stacklevel=5)  # the caller of predict & co
        return _xy_z(X)


def _xy_z(X):
    """Horizontal coordinates and height; two columns are a profile (s, z)."""
    if X.shape[1] == 2:
        xy = np.zeros((X.shape[0], 2))
        xy[:, 0] = X[:, 0]
        return xy, np.asarray(X[:, 1], dtype=np.float64)
    return np.asarray(X[:, :2], dtype=np.float64), np.asarray(X[:, 2], dtype=np.float64)


def _predict_bucket(key, gf, buckets):
    """Scan indices and ground flags of one bucket's points."""
    xyz, idx = buckets.read(key)
    return idx, gf._predict(xyz[:, :2], xyz[:, 2]) == 1


def _predict_tile(t, gf, buckets, layout):
    """Scan indices and ground flags of the points of one terrain tile,
    built from the points within its context (``layout``: origin, raster
    shape, tile, cell, terrain arguments, margin in cells)."""
    origin, shape, tile, cell, kw, margin = layout
    start = origin + np.asarray(t) * tile * cell
    xyz, idx = buckets.load(
        start - (margin + 1) * cell, start + (tile + margin + 1) * cell
    )
    if not idx.size:
        return idx, np.zeros(0, dtype=bool)
    cells = np.column_stack(cell_index(xyz[:, :2], origin, cell, shape))
    core = np.all(cells // tile == tuple(t), axis=1)
    if not core.any():
        return idx[core], np.zeros(0, dtype=bool)
    g = copy.copy(gf)  # the shared filter is left as it is (threads)
    g.tiles_ = fit_tiles(cells, xyz[:, 2], shape, tile, cell, kw, only=[tuple(t)])
    return idx[core], g._predict(xyz[core, :2], xyz[core, 2]) == 1


def fit_predict_buckets(ground_filter, buckets, lo, hi, out, *, mapper=None, verbose=0):
    """Fit ``ground_filter`` to points held in buckets and label them, out of core.

    The layout is the one :meth:`GroundFilter.fit` chooses for the whole scan:
    one raster, whose lowest / highest-point rasters are accumulated bucket by
    bucket, or tiles, each built from the buckets around it with the context
    of :func:`fit_tiles`; so the labels are those of ``fit_predict`` on the
    scan in memory.

    Parameters
    ----------
    ground_filter : GroundFilter
        Fitted in place (its parameters are validated; ``labels_`` and
        ``n_features_in_`` are not set; with tiles, only ``cell_``).
    buckets : object
        The scan's points: ``counts`` (a mapping whose keys are the buckets),
        ``read(key)`` (points ``(n, 3)`` and their indices in the scan),
        ``bounds(key)`` (x-y corners of a bucket) and ``load(lo, hi)`` (the
        points in an x-y box, with their indices); picklable for a
        distributed ``mapper``.
    lo, hi : ndarrays of shape (3,)
        Lower and upper corners of the whole scan.
    out : array of bool, shape (n_points,)
        Receives the ground flag of every point, by scan index
        (``out[idx] = flags``).
    mapper : callable, default=None
        Runs the per-bucket labelling and the tiles:
        ``mapper(func, items, *shared)`` yields ``func(item, *shared)`` in
        order (see :mod:`sklearn_mls.utils._dask`); ``None``: in this process.
    verbose : int, default=0
        Progress bars.
    """
    mapper = mapper or local_map
    gf = ground_filter
    gf._validate_params()
    origin = lo[:2]
    shape, tile, kw = gf._start_fit(origin, hi[:2])
    cell = gf.cell_
    keys = sorted(buckets.counts)
    if tile is None:
        zmin = np.full(shape, np.inf)
        zmax = np.full(shape, -np.inf)
        for key in progress(keys, verbose=verbose, desc="ground raster"):
            xyz, _ = buckets.read(key)
            ix, iy = cell_index(xyz[:, :2], origin, cell, shape)
            lo_z, hi_z = height_rasters(ix, iy, xyz[:, 2], shape)
            np.minimum(zmin, lo_z, out=zmin)
            np.maximum(zmax, hi_z, out=zmax)
        gf.surface_, gf.slope_, gf.object_cells_ = terrain_from_rasters(
            zmin, zmax, cell, **kw
        )
        del zmin, zmax
        done = mapper(_predict_bucket, keys, gf, buckets)
        for idx, flags in progress(
            done, verbose=verbose, desc="ground", total=len(keys)
        ):
            out[idx] = flags
        return
    margin = terrain_margin(cell, kw["max_window"])
    # the tiles holding points: those the non-empty buckets overlap
    tiles = set()
    for key in keys:
        b_lo, b_hi = buckets.bounds(key)
        t0 = np.floor((np.maximum(b_lo, origin) - origin) / cell / tile).astype(int)
        t1 = np.floor((np.minimum(b_hi, hi[:2]) - origin) / cell / tile).astype(int)
        tiles.update(
            (tx, ty) for tx in range(t0[0], t1[0] + 1) for ty in range(t0[1], t1[1] + 1)
        )
    layout = (origin, shape, tile, cell, kw, margin)
    done = mapper(_predict_tile, sorted(tiles), gf, buckets, layout)
    for idx, flags in progress(
        done, verbose=verbose, desc="ground tiles", total=len(tiles)
    ):
        if idx.size:
            out[idx] = flags
