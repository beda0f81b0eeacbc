"""Tests of sklearn_mls.pipeline: the model the command line trains."""

import argparse

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.dummy import DummyClassifier

from sklearn_mls import SegmentArray
from sklearn_mls._cli._common import build_model
from sklearn_mls.pipeline import (
    CLASSIFIERS,
    FEATURES,
    make_classifier,
    make_feature_steps,
    make_segment_classifier,
)


def _objects(n=6, seed=0):
    rng = np.random.default_rng(seed)
    X, y = [], []
    for _ in range(n):
        X.append(rng.normal(size=(80, 3)) * [0.05, 0.05, 2.0] + [0, 0, 2])
        y.append("pole")
        X.append(rng.normal(size=(80, 3)) * [1.5, 0.8, 0.5] + [0, 0, 0.7])
        y.append("car")
    return SegmentArray.from_list(X), np.array(y)


def test_default_model_fits_and_predicts():
    X, y = _objects()
    model = make_segment_classifier(random_state=0)
    assert [n for n, _ in model.steps] == [
        "segmentfeatures",
        "standardscaler",
        "opensetclassifier",
    ]
    assert type(model[-1].estimator).__name__ == "RandomForestClassifier"
    plain = make_segment_classifier(open_set=False)
    assert plain.steps[-1][0] == "randomforestclassifier"
    model.fit(X, y)
    assert (model.predict(X) == y).all()
    proba = model.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # equal seeds, equal models
    again = make_segment_classifier(random_state=0).fit(X, y)
    np.testing.assert_array_equal(again.predict_proba(X), proba)


def test_default_model_rejects_spread_votes():
    # many look-alike classes: the forest's votes on an object spread over
    # them, and the default probability rule answers "unknown" where the most
    # likely class has less than 0.25 of them
    rng = np.random.default_rng(0)
    X, y = [], []
    for c in range(6):
        for _ in range(6):
            X.append(rng.normal(size=(60, 3)) * [1.0, 1.0, 1.0] + [0, 0, 1])
            y.append(f"blob{c}")
    X, y = SegmentArray.from_list(X), np.array(y)
    model = make_segment_classifier(random_state=0).fit(X, y)
    assert model[-1].min_probability == 0.25
    Xt = SegmentArray.from_list(
        [rng.normal(size=(60, 3)) + [0, 0, 1] for _ in range(20)]
    )
    top = model.predict_proba(Xt).max(axis=1)
    pred = model.predict(Xt)
    assert (top < 0.25).any()
    np.testing.assert_array_equal(pred == "unknown", top < 0.25)
    off = make_segment_classifier(random_state=0, min_probability=0.0).fit(X, y)
    assert "unknown" not in off.predict(Xt)


@pytest.mark.parametrize(
    "features, first",
    [
        ("auto", ["segmentfeatures"]),
        ("pfh", ["pfhextractor", "bagoffeaturesencoder"]),
        ("shape", ["globalshapefeatures"]),
        ("voxnet", ["voxelgridtransformer", "voxnetfeaturizer"]),
    ],
)
def test_feature_choices(features, first):
    model = make_segment_classifier(features, "rf")
    names = [n for n, _ in model.steps]
    assert names[: len(first)] == first
    assert names[len(first) :] == ["standardscaler", "opensetclassifier"]


def test_pfh_is_the_thesis_path():
    pfh, bof = make_feature_steps("pfh", n_words=50, random_state=3)
    assert (pfh.k, pfh.n_bins, pfh.feature, pfh.radius) == (6, 5, "pfh", None)
    assert (bof.n_words, bof.assignment, bof.random_state) == (50, "hard", 3)


def test_classifier_choices():
    assert make_classifier("auto").n_estimators == 300
    assert make_classifier("rf").n_estimators == 200
    assert type(make_classifier("et")).__name__ == "ExtraTreesClassifier"
    assert type(make_classifier("svm")).__name__ == "CalibratedClassifierCV"
    two = make_classifier("two-step", groups={"g": ["a", "b"]})
    assert two.groups == {"g": ["a", "b"]}
    assert set(CLASSIFIERS) == {"auto", "rf", "et", "svm", "two-step"}
    assert set(FEATURES) == {"auto", "pfh", "shape", "voxnet"}


def test_final_estimator_replaces_the_classifier():
    model = make_segment_classifier("shape", final_estimator=DummyClassifier())
    assert isinstance(model.steps[-1][1], DummyClassifier)


def test_unknown_choices_raise():
    with pytest.raises(ValueError, match="unknown features 'fpfh'"):
        make_segment_classifier("fpfh")
    with pytest.raises(ValueError, match="unknown classifier 'knn'"):
        make_segment_classifier(classifier="knn")


def test_cli_builds_the_library_model():
    args = argparse.Namespace(
        features="auto",
        classifier="auto",
        random_state=4,
        n_jobs=1,
        n_words=50,
        groups=None,
        epochs=8,
        device="cpu",
    )
    cli = build_model(args, np.array(["car", "pole"]))
    lib = make_segment_classifier(random_state=4, n_jobs=1)
    assert [n for n, _ in cli.steps] == [n for n, _ in lib.steps]
    for (_, a), (_, b) in zip(cli.steps, lib.steps):
        assert repr(clone(a).get_params()) == repr(clone(b).get_params())
