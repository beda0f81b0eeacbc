"""Datasets and loaders for the voxel-grid deep estimators.

The grids of a data set reach the networks through a *grid source*: an
object with ``len()``, ``grid_shape`` ``(C, G, G, G)``, ``n_rotations`` and
``batch(indices, rotations=0) -> float32 ndarray (m, C, G, G, G)``. Sources
are :class:`~sklearn_mls._voxel.LazyVoxelGrids` (points + settings,
voxelised per batch, any rotation), :class:`~sklearn_mls._voxel.SparseVoxelGrids`
and :class:`DenseGrids` (an in-memory array). :func:`as_grid_source` turns
any accepted ``X`` into one.

:class:`VoxelDataset` is the torch ``Dataset`` over a source, with rotation
augmentation made on the fly: a batch is voxelised in one call of the
compiled kernel (``__getitems__``), so memory holds the points plus one batch
of grids (``batch_size * G^3`` floats), never ``n_rotations`` copies of the
data set.

Accepted ``X`` (the networks' input contract)
--------------------------------------------
* ``(n, C, G, G, G)`` array: grids.
* ``(n, G, G, G)`` array: one channel, added.
* ``(n, f)`` array: flattened grids. When ``f = g^3`` (C order, the layout of
  ``grids.reshape(n, -1)``) it is reshaped to ``(n, 1, g, g, g)``; otherwise
  it is zero-padded at the end to the next cube ``g = ceil(f^(1/3))``. Either
  way a grid smaller than ``min_grid`` (12, VoxNet's smallest input) is
  zero-padded at the high end of each axis to ``min_grid``
  (:func:`flat_grid_size`). This makes any 2-D feature matrix a valid input.
* a lazy or sparse container from :class:`~sklearn_mls.VoxelGridTransformer`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, default_collate

from .._voxel import LazyVoxelGrids, SparseVoxelGrids, _StoredGrids, is_grid_source

__all__ = [
    "DenseGrids",
    "LazyVoxelGrids",
    "SparseVoxelGrids",
    "VoxelDataset",
    "as_grid_source",
    "flat_grid_size",
    "make_voxel_loader",
    "voxel_collate",
]

MIN_GRID = 12


def flat_grid_size(n_features, min_grid=MIN_GRID):
    """Grid edge ``(g_data, g)`` used for a flat input of ``n_features``.

    ``g_data = ceil(n_features ** (1/3))`` is the cube the features are
    reshaped into (after zero-padding to ``g_data ** 3``); ``g =
    max(g_data, min_grid)`` the edge of the grid given to the network.
    """
    n_features = int(n_features)
    g = max(1, round(n_features ** (1.0 / 3.0)))
    while g**3 < n_features:
        g += 1
    while g > 1 and (g - 1) ** 3 >= n_features:
        g -= 1
    return g, max(g, int(min_grid))


class DenseGrids(_StoredGrids):
    """A grid source over an in-memory array ``(n, C, G, G, G)``.

    Built by :func:`as_grid_source`; a flat ``(n, f)`` array is kept flat
    and reshaped / padded per batch (see the module docstring).
    """

    def __init__(self, X, grid_shape, flat_cube=None):
        self.X = X
        self._grid_shape = tuple(int(v) for v in grid_shape)
        self._flat_cube = flat_cube

    def __len__(self):
        return self.X.shape[0]

    def _take(self, idx):
        return DenseGrids(self.X[idx], self._grid_shape, self._flat_cube)

    _rotation_error = (
        "rotations of in-memory grids are not exact; pass the "
        "LazyVoxelGrids of VoxelGridTransformer(n_rotations=...) instead."
    )

    def _dense(self, idx):
        X = self.X
        if (
            type(X) is np.ndarray
            and X.dtype == np.float32
            and X.flags.c_contiguous
            and X.flags.writeable
        ):
            # torch's gather: its (64-byte aligned) buffers feed the conv
            # kernels a little faster than NumPy's fancy-indexing copy
            x = torch.from_numpy(X)[torch.from_numpy(idx)].numpy()
        else:
            x = np.asarray(X[idx], dtype=np.float32)
        if self._flat_cube is None:
            return x.reshape(idx.size, *self._grid_shape)
        gd = self._flat_cube
        c, g = self._grid_shape[0], self._grid_shape[1]
        f = x.shape[1]
        if f != gd**3:
            x = np.concatenate([x, np.zeros((idx.size, gd**3 - f), np.float32)], 1)
        x = x.reshape(idx.size, c, gd, gd, gd)
        if gd == g:
            return x
        out = np.zeros((idx.size, c, g, g, g), dtype=np.float32)
        out[:, :, :gd, :gd, :gd] = x
        return out


def as_grid_source(X, *, min_grid=MIN_GRID, validate=True):
    """Wrap ``X`` (see the module docstring) as a grid source.

    Raises
    ------
    ValueError
        For arrays of another dimensionality, or non-finite values.
    """
    if is_grid_source(X) or isinstance(X, DenseGrids):
        return X
    if isinstance(X, torch.Tensor):
        X = X.detach().cpu().numpy()
    X = np.asarray(X)
    if X.dtype == object or not (np.issubdtype(X.dtype, np.number) or X.dtype == bool):
        raise ValueError(
            f"X must be a numeric array of voxel grids, got dtype {X.dtype}."
        )
    inexact = np.issubdtype(X.dtype, np.inexact)
    if validate and inexact and X.size and not np.isfinite(X).all():
        raise ValueError("X contains NaN or infinity; voxel grids must be finite.")
    if X.ndim == 5:
        return DenseGrids(X, X.shape[1:])
    if X.ndim == 4:
        return DenseGrids(X, (1, *X.shape[1:]))
    if X.ndim == 2:
        gd, g = flat_grid_size(X.shape[1], min_grid)
        flat = None if (gd == g and gd**3 == X.shape[1]) else gd
        return DenseGrids(X, (1, g, g, g), flat_cube=flat)
    raise ValueError(
        "X must be voxel grids (n, C, G, G, G) or (n, G, G, G), flattened grids "
        f"(n, G**3), or a VoxelGridTransformer container; got shape {X.shape}."
    )


class _Batch(list):
    """A batch fetched in one call: a list of ``(x_i, y_i)`` views (so any
    collate function works) that also carries the stacked tensors, which
    :func:`voxel_collate` returns without a copy."""

    __slots__ = ("x", "y")


def voxel_collate(batch):
    """Collate function for :class:`VoxelDataset` loaders: the batch tensors
    as voxelised (no stacking copy); other input goes to ``default_collate``."""
    if isinstance(batch, _Batch):
        return batch.x, batch.y
    return default_collate(batch)


class VoxelDataset(Dataset):
    """Torch dataset over a grid source with on-the-fly rotation augmentation.

    Parameters
    ----------
    X : grid source or array
        See :func:`as_grid_source`.
    y : array-like of shape (n,) or (n, k), default=None
        Targets per sample (e.g. encoded labels; the CDAN net may stack
        ``[label, domain]`` columns). ``None`` yields 0 placeholders.
    augment : {"none", "all", "random"}, default="none"
        ``"none"``: ``n`` items, every one at rotation ``rotation``.
        ``"all"``: ``n * R`` items (``R = X.n_rotations``); item ``k`` is
        sample ``k % n`` at rotation index ``k // n``: one epoch visits every
        rotated copy once (the thesis' 18-fold augmentation).
        ``"random"``: ``n`` items, each at a rotation index drawn uniformly
        from ``0 .. R - 1`` every time it is fetched (once per epoch).
    rotation : int, default=0
        Rotation index for ``augment="none"`` (test-time voting iterates it).
    random_state : int, Generator or None, default=None
        Seeds the draws of ``augment="random"``.
    n_jobs : int or None, default=1
        Threads of the per-batch voxelisation of lazy sources. 1 leaves the
        cores to torch (two OpenMP pools spinning on the same cores slow
        training down); None uses the source's own setting.

    Notes
    -----
    ``__getitems__`` (used by ``DataLoader`` for whole batches) voxelises the
    batch in one kernel call; the only grid memory is that batch. Item
    ``(x, y)``: ``x`` a float32 tensor ``(C, G, G, G)``, ``y`` the target.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import VoxelGridTransformer
    >>> from sklearn_mls.deep._data import VoxelDataset, make_voxel_loader
    >>> segs = [np.random.rand(30, 3) for _ in range(5)]
    >>> grids = VoxelGridTransformer(12, n_rotations=18).fit_transform(segs)
    >>> ds = VoxelDataset(grids, np.arange(5), augment="all")
    >>> len(ds), ds.locate([7])
    (90, (array([2]), array([1])))
    >>> xb, yb = next(iter(make_voxel_loader(ds, batch_size=4)))
    >>> tuple(xb.shape), yb.tolist()
    ((4, 1, 12, 12, 12), [0, 1, 2, 3])
    """

    def __init__(
        self, X, y=None, *, augment="none", rotation=0, random_state=None, n_jobs=1
    ):
        if augment not in ("none", "all", "random"):
            raise ValueError(
                f"augment must be 'none', 'all' or 'random', got {augment!r}."
            )
        self.X = as_grid_source(X)
        self.n_samples = len(self.X)
        self.y = None if y is None else np.asarray(y)
        if self.y is not None and len(self.y) != self.n_samples:
            raise ValueError(
                f"y has {len(self.y)} entries for {self.n_samples} samples."
            )
        self.augment = augment
        self.rotation = int(rotation)
        self.n_rotations = int(getattr(self.X, "n_rotations", 1))
        self._rng = np.random.default_rng(random_state)
        self.n_jobs = n_jobs

    def __len__(self):
        if self.augment == "all":
            return self.n_samples * self.n_rotations
        return self.n_samples

    def locate(self, items):
        """(sample indices, rotation indices) of dataset ``items``."""
        items = np.asarray(items, dtype=np.int64).ravel()
        if items.size and (items.min() < 0 or items.max() >= len(self)):
            raise IndexError(f"item out of range for a dataset of {len(self)}.")
        if self.augment == "all":
            return items % self.n_samples, items // self.n_samples
        if self.augment == "random":
            return items, self._rng.integers(0, self.n_rotations, size=items.size)
        return items, np.full(items.size, self.rotation, dtype=np.int64)

    def get_batch(self, items):
        """Voxelised ``(x, y)`` tensors of dataset ``items`` (one kernel call)."""
        idx, rot = self.locate(items)
        x = torch.from_numpy(self.X.batch(idx, rot, n_jobs=self.n_jobs))
        if self.y is None:
            y = torch.zeros(idx.size, dtype=torch.int64)
        else:
            y = torch.as_tensor(self.y[idx])
        return x, y

    def __getitems__(self, items):
        x, y = self.get_batch(items)
        out = _Batch(zip(x, y))
        out.x, out.y = x, y
        return out

    def __getitem__(self, item):
        x, y = self.get_batch([int(item)])
        return x[0], y[0]


def rotation_vote(predict_proba, dataset, n_rotations):
    """Soft vote over test-time rotations.

    The mean of ``predict_proba(dataset(r))`` for ``r`` in
    ``range(n_rotations)``; ``n_rotations=1`` is rotation 0 alone.
    """
    proba = predict_proba(dataset(0))
    for r in range(1, n_rotations):
        proba = proba + predict_proba(dataset(r))
    return proba / n_rotations


def make_voxel_loader(
    dataset, *, batch_size=32, shuffle=False, random_state=None, **kwargs
):
    """A ``DataLoader`` over a :class:`VoxelDataset` (batched fetching,
    :func:`voxel_collate` unless ``collate_fn`` is given).

    ``random_state`` seeds the shuffling through a private
    ``torch.Generator`` (the global torch generator is left alone).
    """
    kwargs.setdefault("collate_fn", voxel_collate)
    gen = None
    if random_state is not None:
        gen = torch.Generator()
        seed = (
            int(random_state)
            if not isinstance(random_state, np.random.Generator)
            else int(random_state.integers(2**31))
        )
        gen.manual_seed(seed)
    return DataLoader(
        dataset, batch_size=batch_size, shuffle=shuffle, generator=gen, **kwargs
    )
