"""Distinct values of an integer array by one sort.

NumPy 2.3 and later send a plain ``np.unique`` of integers (no ``return_*``
argument) to a hash table, which is tens of times slower than a sort when
most keys are distinct, as per-cell or per-component keys of many small
segments are. :func:`unique_sorted` gives the same sorted result by sorting.
"""

from __future__ import annotations

import numpy as np

__all__ = ["unique_sorted"]


def unique_sorted(a):
    """The sorted distinct values of the 1-D array ``a`` (``np.unique(a)``).

    Parameters
    ----------
    a : array-like of shape (n,)

    Returns
    -------
    values : ndarray of shape (n_distinct,)

    Examples
    --------
    >>> from sklearn_mls.utils._unique import unique_sorted
    >>> unique_sorted([3, 1, 3, 2, 1]).tolist()
    [1, 2, 3]
    """
    s = np.sort(np.asarray(a).reshape(-1))
    if s.size == 0:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]
