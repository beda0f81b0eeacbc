"""The segment conformance suite catches what it claims to catch."""

import numpy as np
import pytest
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from sklearn_mls import GlobalShapeFeatures, check_segments
from sklearn_mls.base import SegmentInputMixin
from sklearn_mls.utils.estimator_checks import (
    check_segment_estimator,
    make_check_segments,
)


class GoodMeans(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Per-segment centroid height and point count: a well-behaved stage."""

    _segment_min_points = 3

    def __init__(self, scale=1.0, n_jobs=None, random_state=None):
        self.scale = scale
        self.n_jobs = n_jobs
        self.random_state = random_state

    def fit(self, X, y=None):
        seg = self._validate_segments(X)
        self.n_seen_ = len(seg)
        return self

    def transform(self, X):
        check_is_fitted(self)
        seg = self._validate_segments(X)
        z = np.bincount(seg.segment_ids(), seg.points[:, 2]) / seg.lengths
        return np.c_[z * self.scale, seg.lengths]


class Mutating(GoodMeans):
    def transform(self, X):
        if isinstance(X, list):
            X[0][0, 0] += 1.0
        return super().transform(X)


class Unvalidated(GoodMeans):
    def fit(self, X, y=None):
        self.n_seen_ = len(X)
        return self

    def transform(self, X):
        check_is_fitted(self)
        return np.array([[np.mean(np.asarray(s)[:, 2]), len(s)] for s in X])


class OrderDependent(GoodMeans):
    def transform(self, X):
        seg = self._validate_segments(X)
        return np.c_[super().transform(X), seg.points[seg.offsets[:-1], 0]]


class ClaimsTranslationInvariance(GoodMeans):
    _segment_translation_invariant = True


class Random(GoodMeans):
    def transform(self, X):
        return super().transform(X) + np.random.default_rng().random()


def test_good_estimator_and_shape_features_pass():
    check_segment_estimator(GoodMeans())
    check_segment_estimator(GlobalShapeFeatures(with_count=False))


@pytest.mark.parametrize(
    "estimator, check",
    [
        (Mutating(), "check_segment_no_mutation"),
        (Unvalidated(), "check_segment_bad_input"),
        (OrderDependent(), "check_segment_order_invariance"),
        (ClaimsTranslationInvariance(), "check_segment_translation_invariance"),
        (Random(), "check_segment_pickle"),
    ],
    ids=lambda v: v if isinstance(v, str) else type(v).__name__,
)
def test_broken_estimators_fail_the_right_check(estimator, check):
    with pytest.raises(AssertionError, match=check):
        check_segment_estimator(estimator)


def test_rejects_2d_estimators_and_data_is_learnable():
    from sklearn.preprocessing import StandardScaler

    with pytest.raises(TypeError, match="check_estimator"):
        check_segment_estimator(StandardScaler())
    X, y = make_check_segments()
    assert len(X) == len(y) == 18 and set(y) == {"pole", "box", "blob"}
    assert check_segments(X).lengths.min() >= 60
