"""Base classes and mixins shared by the package's estimators."""

from __future__ import annotations

from ._segments import check_segments

__all__ = ["SegmentInputMixin"]


class SegmentInputMixin:
    """Mixin for estimators whose ``X`` is a collection of segments.

    Segment estimators accept a :class:`~sklearn_mls.SegmentArray`, a list or
    tuple of ``(n_points, d)`` arrays, or a 1-D object array of arrays, and
    convert once with :meth:`_validate_segments`. They are checked by
    :func:`sklearn_mls.utils.estimator_checks.check_segment_estimator`
    instead of scikit-learn's 2-D checks.

    Class attributes (the *segment tags*) tell the conformance suite what to
    expect; subclasses override them and document the same in their
    docstring:

    ``_segment_min_points`` : int
        The stage's minimum number of points per segment.
    ``_segment_below_min`` : {"raise", "handled"}
        ``"raise"``: fewer points raise ``ValueError`` naming the segment;
        ``"handled"``: the stage documents another treatment (e.g. zeros).
    ``_segment_order_invariant`` : bool
        Output does not depend on the order of points within a segment.
    ``_segment_translation_invariant`` : bool
        Output does not depend on a translation of a segment (stages that
        centre each segment).
    ``_segment_rtol`` : float
        Relative tolerance of the invariance checks (float round-off, ties).
    ``_input_kind`` : {"points", "ragged"}
        ``"points"``: segments of points (``x, y, z`` first); ``"ragged"``:
        per-segment sets of descriptors (a :class:`~sklearn_mls.RaggedArray`,
        where empty sets and any width are valid).
    """

    _segment_min_points = 1
    _segment_below_min = "raise"
    _segment_order_invariant = True
    _segment_translation_invariant = False
    _segment_rtol = 1e-7
    _input_kind = "points"

    def _validate_segments(self, X, *, dtype=None, input_name="X"):
        return check_segments(
            X,
            min_points=self._segment_min_points
            if self._segment_below_min == "raise"
            else 1,
            dtype=dtype,
            estimator=self,
            input_name=input_name,
        )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        return tags
