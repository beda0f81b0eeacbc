"""Domain-aware data pieces of CDAN: a dataset that carries each sample's
domain and a batch sampler whose every batch holds source AND target samples.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

__all__ = ["DomainBalancedBatchSampler", "DomainDataset", "make_domain_loader"]


def _is_grid_source(X):
    try:
        from .._voxel import is_grid_source
    except ImportError:  # pragma: no cover - voxel module absent
        return False
    return is_grid_source(X)


class DomainDataset(Dataset):
    """Samples with their encoded label and domain.

    Item ``i`` is ``(X[i], target[i])`` where ``target[i] = [label, is_target]``
    (int64): ``label`` is the class index or ``-1`` for an unlabelled sample,
    ``is_target`` is 1 for a target-domain sample and 0 for a source one.

    Parameters
    ----------
    X : ndarray (n, ...) or grid source
        Samples (voxel grids ``(n, 1, G, G, G)`` or rows ``(n, d)``; given
        as float32 tensors, from any numeric dtype such as uint8 grids),
        or a lazy / sparse container of :class:`~sklearn_mls.VoxelGridTransformer`,
        voxelised per batch (with rotation augmentation) by
        :class:`~sklearn_mls.deep._data.VoxelDataset`.
    y : ndarray of int (n,), optional
        Encoded labels, ``-1`` = unlabelled. ``None`` for prediction.
    is_target : ndarray of bool (n,), optional
    augment : {"none", "all", "random"}, default="none"
        Rotation augmentation of a grid source (see ``VoxelDataset``); with
        ``"all"`` the dataset has ``n * n_rotations`` items.
    rotation : int, default=0
        Rotation index of every item when not augmenting (test-time voting).
    random_state : int, optional
        Seeds ``augment="random"``.
    """

    def __init__(
        self, X, y=None, is_target=None, augment="none", rotation=0, random_state=None
    ):
        self.X = X
        n = len(X)
        is_target = (
            np.ones(n, dtype=bool) if is_target is None else np.asarray(is_target, bool)
        )
        if y is None:
            self.target = None
        else:
            self.target = np.stack(
                [np.asarray(y, dtype=np.int64), is_target.astype(np.int64)], axis=1
            )
        self.voxel = None
        if _is_grid_source(X):
            from ._data import VoxelDataset

            if getattr(X, "n_rotations", 1) <= 1:
                augment = "none"
            target = (
                self.target if self.target is not None else np.zeros((n, 2), np.int64)
            )
            self.voxel = VoxelDataset(
                X, target, augment=augment, rotation=rotation, random_state=random_state
            )
            if augment == "all":
                is_target = np.tile(is_target, self.voxel.n_rotations)
        self.is_target = is_target

    def __len__(self):
        return len(self.X) if self.voxel is None else len(self.voxel)

    def __getitems__(self, items):
        if self.voxel is not None:
            return self.voxel.__getitems__(items)
        return [self[i] for i in items]

    def __getitem__(self, i):
        if self.voxel is not None:
            return self.voxel[i]
        x = self.X[i]
        if x.dtype != np.float32:  # compact (uint8) grids: float32 per sample
            x = x.astype(np.float32)
        if self.target is None:
            return x, torch.zeros(2, dtype=torch.int64)
        return x, self.target[i]


class DomainBalancedBatchSampler(Sampler):
    """Batches of ``batch_size`` indices, half source and half target.

    When both domains are present, every batch holds ``batch_size // 2``
    target and ``batch_size - batch_size // 2`` source samples; each domain
    is shuffled and cycled (a fresh permutation per pass), and an epoch has
    ``ceil(max(n_source / b_s, n_target / b_t))`` batches, so the larger
    domain is seen once per epoch. With one domain only, it yields plain
    shuffled batches covering the data once (the last one may be smaller).

    Parameters
    ----------
    is_target : array of bool (n,)
    batch_size : int
    random_state : int, optional
        Seed of the sampler's own generator (one per fit: epochs differ).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.deep._domain_loader import DomainBalancedBatchSampler
    >>> s = DomainBalancedBatchSampler(np.r_[np.zeros(6), np.ones(2)], 4, 0)
    >>> len(s), [int(np.sum(np.asarray(b) >= 6)) for b in s]
    (3, [2, 2, 2])
    """

    def __init__(self, is_target, batch_size, random_state=None):
        self.is_target = np.asarray(is_target, dtype=bool)
        self.batch_size = int(batch_size)
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}.")
        self._rng = np.random.default_rng(random_state)
        self.target_idx = np.flatnonzero(self.is_target)
        self.source_idx = np.flatnonzero(~self.is_target)
        self.balanced = self.target_idx.size > 0 and self.source_idx.size > 0
        if self.balanced and self.batch_size < 2:
            raise ValueError("batch_size must be >= 2 to hold both domains.")
        self.n_target_batch = self.batch_size // 2
        self.n_source_batch = self.batch_size - self.n_target_batch

    def __len__(self):
        if not self.balanced:
            return math.ceil(self.is_target.size / self.batch_size)
        return max(
            math.ceil(self.source_idx.size / self.n_source_batch),
            math.ceil(self.target_idx.size / self.n_target_batch),
        )

    def _stream(self, idx, n_needed):
        reps = math.ceil(n_needed / idx.size)
        return np.concatenate([self._rng.permutation(idx) for _ in range(reps)])[
            :n_needed
        ]

    def __iter__(self):
        n_batches = len(self)
        if not self.balanced:
            order = self._rng.permutation(self.is_target.size)
            for b in range(n_batches):
                yield order[b * self.batch_size : (b + 1) * self.batch_size].tolist()
            return
        src = self._stream(self.source_idx, n_batches * self.n_source_batch)
        tgt = self._stream(self.target_idx, n_batches * self.n_target_batch)
        for b in range(n_batches):
            s = src[b * self.n_source_batch : (b + 1) * self.n_source_batch]
            t = tgt[b * self.n_target_batch : (b + 1) * self.n_target_batch]
            yield np.concatenate([s, t]).tolist()


def make_domain_loader(
    dataset, batch_size, random_state=None, is_target=None, **kwargs
):
    """A :class:`~torch.utils.data.DataLoader` over ``dataset`` (a
    :class:`DomainDataset`, or any dataset with ``is_target`` given) with
    :class:`DomainBalancedBatchSampler`."""
    if is_target is None:
        is_target = dataset.is_target
    sampler = DomainBalancedBatchSampler(is_target, batch_size, random_state)
    kwargs.pop("shuffle", None)
    kwargs.pop("batch_size", None)
    return DataLoader(dataset, batch_sampler=sampler, **kwargs)
