"""Warnings specific to sklearn_mls.

Examples
--------
>>> from sklearn_mls.exceptions import LasFormatWarning, PrecisionWarning
>>> issubclass(PrecisionWarning, UserWarning), issubclass(LasFormatWarning, UserWarning)
(True, True)
"""

__all__ = ["LasFormatWarning", "PrecisionWarning"]


class PrecisionWarning(UserWarning):
    """Input whose numeric precision is too coarse for the requested distances.

    Raised, for example, for float32 coordinates at map-projection magnitudes
    (x ~ 500,000, y ~ 5,000,000 in UTM), where float32 values are 0.03 to
    0.5 m apart: the rounding already in the input changes which points are
    linked, which cell a point falls in and every local geometric feature.
    Pass float64 coordinates, or subtract a float64 origin before casting to
    float32.
    """


class LasFormatWarning(UserWarning):
    """A LAS/LAZ output cannot keep the point format of the input it is
    written like.

    Point formats 0-5 store class codes 0..31 only; classes with higher codes
    are written in the LAS 1.4 format that holds the same fields (3 -> 7,
    ...). The warning names the formats and what changed.
    """
