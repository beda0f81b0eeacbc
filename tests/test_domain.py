"""sample_domain validation, masks, the unlabelled marker, and metadata routing."""

import numpy as np
import pytest
import sklearn
from sklearn.base import BaseEstimator, ClassifierMixin, TransformerMixin
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.pipeline import Pipeline

from sklearn_mls import UNLABELED, UNLABELED_STR
from sklearn_mls._domain import DomainAwareMixin
from sklearn_mls.utils import (
    check_sample_domain,
    source_mask,
    target_mask,
    unlabeled_mask,
)


def test_check_sample_domain_valid_and_copies():
    sd = np.array([1, 2, -1, -2], dtype=np.int32)
    out = check_sample_domain(sd, 4)
    assert out.dtype == np.int64 and out.tolist() == [1, 2, -1, -2]
    out[0] = 99
    assert sd[0] == 1, "the caller's array must not be modified"
    assert check_sample_domain(None, 3).tolist() == [-1, -1, -1]
    assert check_sample_domain([1, -1], 2).tolist() == [1, -1]


@pytest.mark.parametrize(
    "sd, n, exc, match",
    [
        ([1, -1, 1], 2, ValueError, "3 entries but there are 2 samples"),
        ([[1, -1]], 2, ValueError, "1-D"),
        ([1.0, -1.0], 2, TypeError, "integer dtype"),
        ([True, False], 2, TypeError, "integer dtype"),
        (["1", "-1"], 2, TypeError, "integer dtype"),
        ([1, 0, -1, 0], 4, ValueError, r"sample_domain\[1\] is 0.*2 zero entries"),
    ],
)
def test_check_sample_domain_errors(sd, n, exc, match):
    with pytest.raises(exc, match=match):
        check_sample_domain(sd, n)


def test_masks_and_unlabeled():
    sd = np.array([1, -1, 2, -2])
    assert source_mask(sd).tolist() == [True, False, True, False]
    assert target_mask(sd).tolist() == [False, True, False, True]
    with pytest.raises(ValueError):
        source_mask(None)
    assert unlabeled_mask([0, UNLABELED, 2]).tolist() == [False, True, False]
    assert unlabeled_mask(["car", UNLABELED_STR]).tolist() == [False, True]
    assert unlabeled_mask(np.array(["car", UNLABELED_STR], dtype=object)).tolist() == [
        False,
        True,
    ]
    assert not unlabeled_mask(np.array([True, False])).any()


# --------------------------------------------------------------- routing
class RecordingTransformer(DomainAwareMixin, TransformerMixin, BaseEstimator):
    """Test double: records the sample_domain its fit received."""

    records = []

    def fit(self, X, y=None, sample_domain=None):
        type(self).records.append(
            (
                "fit",
                len(X),
                None if sample_domain is None else np.asarray(sample_domain),
            )
        )
        return self

    def transform(self, X):
        return np.asarray(X)


class RecordingClassifier(DomainAwareMixin, ClassifierMixin, BaseEstimator):
    """Test double: a majority classifier recording sample_domain."""

    records = []

    def __init__(self, alpha=1.0):
        self.alpha = alpha

    def fit(self, X, y, sample_domain=None):
        type(self).records.append(
            (
                "fit",
                len(X),
                None if sample_domain is None else np.asarray(sample_domain),
            )
        )
        self.classes_, counts = np.unique(y, return_counts=True)
        self.majority_ = self.classes_[np.argmax(counts)]
        return self

    def predict(self, X):
        return np.full(len(X), self.majority_)


def _data(n=20):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(n, 3))
    y = np.arange(n) % 2
    # sample_domain encodes the sample index so per-fold subsets can be checked
    sd = np.where(np.arange(n) < n // 2, 1, -1) * (1 + np.arange(n))
    return X, y, sd


@pytest.fixture(autouse=True)
def _clear_records():
    RecordingTransformer.records.clear()
    RecordingClassifier.records.clear()


def _pipe():
    return Pipeline([("t", RecordingTransformer()), ("c", RecordingClassifier())])


def test_pipeline_routes_sample_domain_when_enabled():
    X, y, sd = _data()
    sd_copy = sd.copy()
    with sklearn.config_context(enable_metadata_routing=True):
        _pipe().fit(X, y, sample_domain=sd)
    ((_, n_t, got_t),) = RecordingTransformer.records
    ((_, n_c, got_c),) = RecordingClassifier.records
    np.testing.assert_array_equal(got_t, sd)
    np.testing.assert_array_equal(got_c, sd)
    np.testing.assert_array_equal(sd, sd_copy)


def test_grid_search_splits_sample_domain_per_fold():
    X, y, sd = _data()
    cv = KFold(4, shuffle=True, random_state=0)
    with sklearn.config_context(enable_metadata_routing=True):
        gs = GridSearchCV(_pipe(), {"c__alpha": [1.0, 2.0]}, cv=cv, refit=True)
        gs.fit(X, y, sample_domain=sd)
    train_sets = [np.sort(train) for train, _ in cv.split(X)]
    fold_records = RecordingClassifier.records[:-1]  # last one is the refit
    assert len(fold_records) == 8
    for _, n, got in fold_records:
        idx = np.sort(np.abs(got) - 1)
        assert any(np.array_equal(idx, t) for t in train_sets), idx
        assert n == len(got)
        # the domain sign travels with each sample
        np.testing.assert_array_equal(got, sd[np.abs(got) - 1])
    np.testing.assert_array_equal(RecordingClassifier.records[-1][2], sd)


def test_without_routing_sklearn_raises_clear_error_and_legacy_path_works():
    X, y, sd = _data()
    assert not sklearn.get_config()["enable_metadata_routing"]
    with pytest.raises((TypeError, ValueError), match="sample_domain"):
        _pipe().fit(X, y, sample_domain=sd)
    _pipe().fit(X, y, c__sample_domain=sd)
    np.testing.assert_array_equal(RecordingClassifier.records[-1][2], sd)
    assert RecordingTransformer.records[-1][2] is None


def test_class_level_request_needs_no_set_fit_request():
    with sklearn.config_context(enable_metadata_routing=True):
        routing = RecordingClassifier().get_metadata_routing()
        assert routing.fit.requests["sample_domain"] is True
