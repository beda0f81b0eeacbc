"""Is float32 input precise enough for the distances an estimator works at?"""

from __future__ import annotations

import warnings

import numpy as np

from ..exceptions import PrecisionWarning

__all__ = ["FLOAT32_TOLERANCE", "warn_if_float32_too_coarse"]

#: Largest float32 step tolerated, as a fraction of the working distance.
FLOAT32_TOLERANCE = 0.01


def warn_if_float32_too_coarse(
    xyz, distance, *, estimator, what, input_name="X", stacklevel=3
):
    """Warn (:class:`~sklearn_mls.exceptions.PrecisionWarning`) when float32
    coordinates are too coarse for ``distance``.

    The step between neighbouring float32 values at the largest coordinate
    magnitude of ``xyz`` (its first three columns) is compared with
    ``FLOAT32_TOLERANCE * distance``. Other dtypes never warn: float64 input
    is recentred in float64 by the estimators.

    Parameters
    ----------
    xyz : ndarray of shape (n_points, d)
    distance : float
        The smallest distance the estimator resolves, in coordinate units.
    estimator : str
        Named in the message.
    what : str
        The parameter(s) ``distance`` comes from, named in the message.
    input_name : str, default="X"
    stacklevel : int, default=3

    Returns
    -------
    warned : bool

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> utm = np.array([[500_000.0, 5_000_000.0, 100.0]], dtype=np.float32)
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     warn_if_float32_too_coarse(utm, 0.2, estimator="E", what="d=0.2")
    True
    >>> warn_if_float32_too_coarse(utm - utm.min(axis=0), 0.2, estimator="E",
    ...                            what="d=0.2")
    False
    """
    if xyz.dtype != np.float32 or xyz.size == 0 or not distance > 0:
        return False
    with np.errstate(invalid="ignore"):
        magnitude = float(np.nanmax(np.abs(xyz[:, :3])))
    if not np.isfinite(magnitude):
        return False
    step = float(np.spacing(np.float32(magnitude)))
    if step <= FLOAT32_TOLERANCE * distance:
        return False
    warnings.warn(
        f"{estimator}: {input_name} is float32 with coordinates up to "
        f"{magnitude:.6g}, where consecutive float32 values are {step:.3g} apart, "
        f"more than {FLOAT32_TOLERANCE:.0%} of {what}. The rounding already in "
        "the input changes the results; pass float64 coordinates, or subtract a "
        "float64 origin (e.g. xyz - xyz.min(axis=0)) before casting to float32.",
        PrecisionWarning,
        stacklevel=stacklevel,
    )
    return True
