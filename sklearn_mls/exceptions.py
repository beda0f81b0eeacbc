"""Warnings specific to sklearn_mls.

Examples
--------
>>> import warnings
>>> from sklearn_mls.exceptions import PrecisionWarning
>>> warnings.simplefilter("error", PrecisionWarning)  # make them errors
>>> warnings.resetwarnings()
"""

__all__ = ["PrecisionWarning"]


class PrecisionWarning(UserWarning):
    """Input whose numeric precision is too coarse for the requested distances.

    Raised, for example, for float32 coordinates at map-projection magnitudes
    (x ~ 500,000, y ~ 5,000,000 in UTM), where float32 values are 0.03 to
    0.5 m apart: the rounding already in the input changes which points are
    linked, which cell a point falls in and every local geometric feature.
    Pass float64 coordinates, or subtract a float64 origin before casting to
    float32.
    """
