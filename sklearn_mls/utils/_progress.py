"""Progress reporting for long loops (``verbose``)."""

from __future__ import annotations

import sys

__all__ = ["progress"]


def progress(iterable, *, verbose=0, desc=None, total=None, unit="it"):
    """Wrap ``iterable`` in a tqdm progress bar when ``verbose`` is truthy.

    The bar goes to standard error and is dropped when tqdm is missing or
    ``verbose`` is 0, so library loops cost nothing extra by default.
    """
    if not verbose:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a runtime requirement
        return iterable
    return tqdm(
        iterable, desc=desc, total=total, unit=unit, file=sys.stderr, leave=False
    )
