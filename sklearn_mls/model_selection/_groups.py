"""Group ids for cross-validation: identical segments share one.

Published object folders sometimes hold the same object twice (the same
points saved under two names). Folds that put one copy in training and the
other in test score a model on an object it was trained on, and the score
comes out too high. :func:`duplicate_groups` gives every set of identical
segments one group id, for ``StratifiedGroupKFold`` and the like.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .._segments import SegmentArray

__all__ = ["duplicate_groups"]


def duplicate_groups(X, *, n_columns=3):
    """One group id per segment; identical segments get the same id.

    Two segments are identical when they hold the same points (their first
    ``n_columns`` columns, bit for bit) in any order.

    Parameters
    ----------
    X : SegmentArray or list of ndarray of shape (n_points_i, >= n_columns)
        The segments.
    n_columns : int, default=3
        Columns compared (x, y, z by default: other attributes of two copies
        of one object may differ).

    Returns
    -------
    groups : ndarray of shape (n_segments,), dtype=intp
        ``0 .. n_distinct - 1``, numbered in order of first appearance, so
        ``groups.max() + 1`` distinct segments are among ``len(X)``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import duplicate_groups
    >>> a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 2.0]])
    >>> duplicate_groups([a, a[::-1], a + 1]).tolist()
    [0, 0, 1]
    """
    if not isinstance(n_columns, (int, np.integer)) or n_columns < 1:
        raise ValueError(f"n_columns must be a positive integer, got {n_columns!r}")
    segments = X if isinstance(X, SegmentArray) else list(X)
    ids, groups = {}, np.empty(len(segments), dtype=np.intp)
    for i in range(len(segments)):
        p = np.asarray(segments[i])
        if p.ndim != 2 or p.shape[1] < n_columns:
            raise ValueError(
                f"segment {i} of X has shape {p.shape}; duplicate_groups needs "
                f"(n_points, >= {n_columns}) (argument n_columns={n_columns})"
            )
        # + 0.0 makes -0.0 equal to 0.0 bit for bit
        p = np.ascontiguousarray(p[:, :n_columns], dtype=np.float64) + 0.0
        p = p[np.lexsort(p.T[::-1])] if len(p) else p
        key = hashlib.blake2b(p.tobytes(), digest_size=16).digest() + bytes(
            str(p.shape), "ascii"
        )
        groups[i] = ids.setdefault(key, len(ids))
    return groups
