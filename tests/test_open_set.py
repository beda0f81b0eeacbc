import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression

from sklearn_mls import OpenSetClassifier


def _blobs(seed=0, n=40):
    rng = np.random.default_rng(seed)
    X = np.r_[rng.normal(0, 1, (n, 3)), rng.normal(8, 1, (n, 3))]
    y = np.array(["car"] * n + ["tree"] * n)
    return X, y


def test_in_distribution_samples_keep_their_class():
    X, y = _blobs()
    clf = OpenSetClassifier(random_state=0).fit(X, y)
    Xt, yt = _blobs(seed=1)
    labels, proba, rule = clf.predict_with_rule(Xt)
    assert (labels == yt).mean() >= 0.97
    assert (rule == "classifier").mean() >= 0.97
    assert proba.shape == (len(Xt),) and np.all((proba >= 0) & (proba <= 1))


def test_far_samples_are_unknown_by_novelty():
    X, y = _blobs()
    clf = OpenSetClassifier(random_state=0).fit(X, y)
    far = np.array([[40.0, -40.0, 0.0], [0.0, 0.0, 30.0]])
    labels, _, rule = clf.predict_with_rule(far)
    assert labels.tolist() == ["unknown", "unknown"]
    assert rule.tolist() == ["novelty", "novelty"]
    # without the rule the classifier is forced to pick a trained class
    plain = OpenSetClassifier(novelty=None, random_state=0).fit(X, y)
    assert set(plain.predict(far)) <= {"car", "tree"}


def test_min_probability_rule_fires_between_classes():
    X, y = _blobs()
    clf = OpenSetClassifier(
        LogisticRegression(), min_probability=0.9, novelty=None
    ).fit(X, y)
    mid = np.full((1, 3), 4.0)  # half way between the two blobs
    labels, proba, rule = clf.predict_with_rule(mid)
    assert proba[0] < 0.9
    assert labels.tolist() == ["unknown"] and rule.tolist() == ["min_probability"]


def test_novelty_factor_makes_the_rule_lenient():
    X, y = _blobs()
    near = np.array([[3.5, 3.5, 3.5]])
    strict = OpenSetClassifier(novelty_factor=0.5, random_state=0).fit(X, y)
    lenient = OpenSetClassifier(novelty_factor=20.0, random_state=0).fit(X, y)
    assert strict.predict_with_rule(near)[2][0] == "novelty"
    assert lenient.predict_with_rule(near)[2][0] == "classifier"
    assert lenient.novelty_threshold_ > strict.novelty_threshold_


def test_integer_classes_get_an_integer_unknown():
    X, y = _blobs()
    yi = (y == "tree").astype(int)
    clf = OpenSetClassifier(random_state=0).fit(X, yi)
    assert clf.unknown_label_ == -1
    assert clf.predict([[50.0, 50.0, 50.0]]).tolist() == [-1]
    clf = OpenSetClassifier(random_state=0).fit(X, yi - 1)  # classes -1, 0
    assert clf.unknown_label_ == -2


@pytest.mark.parametrize(
    "y_of, dtype",
    [
        (lambda t: t, np.bool_),  # True / False classes
        (lambda t: t.astype(np.uint8), np.uint8),  # -1 does not fit uint8
        (lambda t: t.astype(float), np.float64),
    ],
)
def test_number_classes_keep_rejections_apart(y_of, dtype):
    # a rejected sample never reads as a class: not True for booleans, not
    # an overflow for unsigned classes, not a string for float classes
    X, y = _blobs()
    yy = y_of(y == "tree")
    assert yy.dtype == dtype
    clf = OpenSetClassifier(random_state=0).fit(X, yy)
    labels = clf.predict(np.array([[50.0, 50.0, 50.0], [0.0, 0.0, 0.0]]))
    assert clf.unknown_label_ == -1
    assert labels[0] == -1 and labels[0] is not True and labels[0] is not False
    assert labels[1] == yy[0]
    assert labels.dtype.kind != "U"
    assert set(labels[1:].tolist()) <= set(yy.tolist())


@pytest.mark.parametrize(
    "label, match", [("car", "one of the trained classes"), (7, "type")]
)
def test_bad_unknown_label_is_refused(label, match):
    X, y = _blobs()
    with pytest.raises(ValueError, match=match):
        OpenSetClassifier(unknown_label=label).fit(X, y)


def test_inputs_are_not_modified_and_fit_params_reach_the_classifier():
    X, y = _blobs()
    X0, y0 = X.copy(), y.copy()
    w = np.ones(len(y))
    w[:40] = 1e-6  # almost no weight on "car"
    clf = OpenSetClassifier(
        LogisticRegression(), novelty=None, min_probability=0.0
    ).fit(X, y, sample_weight=w)
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(y, y0)
    # the weights moved the boundary toward the car blob
    assert clf.predict_proba([[2.0, 2.0, 2.0]])[0, 1] > 0.5


def _segments_model(final):
    from sklearn.pipeline import make_pipeline

    from sklearn_mls import GlobalShapeFeatures
    from sklearn_mls.datasets import make_street_objects

    X, y = make_street_objects(6, classes=["car", "pole"], random_state=0)
    return X, y, make_pipeline(GlobalShapeFeatures(), final).fit(X, y)


def test_classify_segments_batches_equal_one_batch():
    from sklearn_mls._open_set import classify_segments

    X, y, model = _segments_model(OpenSetClassifier(random_state=0))
    one = classify_segments(model, X)
    small = classify_segments(model, X, batch_size=5)
    for a, b in zip(one, small):
        np.testing.assert_array_equal(a, b)
    labels, proba, rule = one
    assert labels.dtype.kind == "U" and (labels == y).mean() >= 0.9
    assert set(rule) <= {"classifier", "min_probability", "novelty"}
    np.testing.assert_allclose(proba, model.predict_proba(X).max(axis=1))


def test_classify_segments_reports_open_set_rejections():
    from sklearn_mls import SegmentArray
    from sklearn_mls._open_set import classify_segments

    X, _, model = _segments_model(OpenSetClassifier(random_state=0))
    # a 40 m x 40 m flat slab: nothing like a car or a pole
    rng = np.random.default_rng(0)
    slab = np.c_[rng.uniform(0, 40, (2000, 2)), rng.normal(0, 0.02, 2000)]
    labels, _, rule = classify_segments(model, SegmentArray.from_list([slab]))
    assert labels.tolist() == ["unknown"] and rule.tolist() == ["novelty"]


def test_classify_segments_plain_models():
    from sklearn.svm import SVC

    from sklearn_mls._open_set import classify_segments

    X, y, model = _segments_model(SVC())  # no predict_proba
    labels, proba, rule = classify_segments(model, X)
    np.testing.assert_array_equal(labels, model.predict(X).astype(str))
    assert np.isnan(proba).all() and set(rule) == {"classifier"}
    with pytest.raises(ValueError, match="batch_size"):
        classify_segments(model, X, batch_size=0)
    # a pipeline of one step (here a whole pipeline nested) takes segments
    from sklearn.pipeline import Pipeline

    _, _, inner = _segments_model(OpenSetClassifier(random_state=0))
    outer = Pipeline([("model", inner)])
    for a, b in zip(classify_segments(outer, X), classify_segments(inner, X)):
        np.testing.assert_array_equal(a, b)


def _facade_and_fence(seed=0):
    rng = np.random.default_rng(seed)
    # a 12 m x 5 m facade seen from one side, with window recesses
    n = 6000
    x = rng.uniform(0, 12, n)
    z = rng.uniform(0, 5, n)
    y = rng.normal(0, 0.02, n) + 0.15 * ((x % 2 < 1) & (z % 1.5 > 0.7))
    facade = np.c_[x, y, z]
    # an 8 m x 1.2 m fence: rails and posts every 2 m
    rail = np.c_[
        rng.uniform(0, 8, 1500),
        rng.normal(0, 0.01, 1500),
        rng.choice([0.3, 0.7, 1.1], 1500) + rng.normal(0, 0.01, 1500),
    ]
    posts = np.c_[
        rng.choice(np.arange(0, 8.1, 2.0), 500) + rng.normal(0, 0.02, 500),
        rng.normal(0, 0.02, 500),
        rng.uniform(0, 1.2, 500),
    ]
    return [facade + [0, 0, 0.05], np.r_[rail, posts]]


def test_facade_and_fence_are_not_called_vehicles():
    """Trained on simulated objects with the clutter class five times as
    many as each class (what ``simulate objects`` writes by default), the
    default model never calls a facade or a fence a vehicle: it says
    "building" or "other" (clutter), or "unknown" (open-set rule)."""
    from sklearn_mls import SegmentArray
    from sklearn_mls.datasets import CLASSES, make_street_objects
    from sklearn_mls.pipeline import make_segment_classifier

    counts = {**dict.fromkeys(CLASSES, 6), "other": 30}
    X, y = make_street_objects(counts, sensor="hdl64e", random_state=0)
    assert "other" in set(y)
    model = make_segment_classifier(random_state=0).fit(X, y)
    labels = model.predict(SegmentArray.from_list(_facade_and_fence()))
    vehicles = {"car", "van", "ute", "4wd", "truck", "bus"}
    assert not set(labels) & vehicles, labels


def test_classify_segments_min_probability_overrides_the_classifier():
    from sklearn_mls._open_set import classify_segments

    X, _, model = _segments_model(OpenSetClassifier(random_state=0))
    labels, proba, rule = classify_segments(model, X)
    strict = classify_segments(model, X, min_probability=0.99)
    low = proba < 0.99
    assert low.any()
    assert (strict[0][low] == "unknown").all()
    assert (strict[2][low] == "min_probability").all()
    np.testing.assert_array_equal(strict[0][~low], labels[~low])
    np.testing.assert_array_equal(strict[1], proba)


def test_transfer_models_carry_the_probability_rule():
    """``make_transfer_classifier`` wraps every candidate's classifier in an
    OpenSetClassifier with the probability rule (no novelty rule): the
    guard's refit model answers ``unknown`` below it, and classify_segments
    says which rule fired."""
    import sklearn

    from sklearn_mls import DomainAdaptiveClassifier, SegmentArray
    from sklearn_mls._open_set import classify_segments
    from sklearn_mls.datasets import make_street_objects
    from sklearn_mls.pipeline import make_transfer_classifier

    classes = ["car", "pole"]
    Xs, ys = make_street_objects(8, classes=classes, random_state=0)
    Xt, yt = make_street_objects(3, classes=classes, sensor="hdl64e", random_state=1)
    X = SegmentArray.concatenate([Xs, Xt])
    y = np.r_[ys, yt]
    domain = np.r_[np.ones(len(ys)), -np.ones(len(yt))].astype(int)
    model = make_transfer_classifier("pooled", n_jobs=1)
    guard = model[-1]
    assert isinstance(guard, DomainAdaptiveClassifier)
    assert isinstance(guard.estimator, OpenSetClassifier)
    assert guard.estimator.novelty is None
    assert guard.estimator.min_probability == 0.25
    assert not hasattr(guard, "predict_with_rule")  # not fitted yet
    with sklearn.config_context(enable_metadata_routing=True):
        model.fit(X, y, sample_domain=domain)
    assert isinstance(guard.best_estimator_, OpenSetClassifier)
    labels, proba, rule = classify_segments(model, Xt)
    np.testing.assert_allclose(proba, model.predict_proba(Xt).max(axis=1))
    assert set(rule) <= {"classifier", "min_probability"}
    assert np.array_equal(labels == "unknown", rule != "classifier")
    # a threshold above every probability: every segment is rejected by it
    model.set_params(domainadaptiveclassifier__estimator__min_probability=1.0)
    with sklearn.config_context(enable_metadata_routing=True):
        model.fit(X, y, sample_domain=domain)
    labels, _, rule = classify_segments(model, Xt)
    low = proba < 1.0
    assert low.any() and set(rule[low]) == {"min_probability"}
    assert set(labels[low]) == {"unknown"}
    # a guard whose candidates have no open-set step has no predict_with_rule
    plain = DomainAdaptiveClassifier(methods=["pooled"], random_state=0)
    F = np.random.default_rng(1).normal(size=(20, 3))
    plain.fit(F, np.repeat(["a", "b"], 10), sample_domain=np.repeat([1, -1], 10))
    assert not hasattr(plain, "predict_with_rule")


def test_metadata_routing_reaches_a_domain_aware_classifier():
    # with routing on, sample_domain goes through a Pipeline and the open-set
    # wrapper to the classifier that requests it (and nowhere else)
    import sklearn
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from sklearn_mls import DomainAdaptiveClassifier

    X, y = _blobs()
    sd = np.where(np.arange(len(y)) % 4 == 0, -1, 1)
    with sklearn.config_context(enable_metadata_routing=True):
        inner = DomainAdaptiveClassifier(methods=["pooled"], random_state=0)
        model = make_pipeline(StandardScaler(), OpenSetClassifier(inner))
        model.fit(X, y, sample_domain=sd)
        fitted = model[-1].estimator_
        assert fitted.n_source_samples_ == int((sd > 0).sum())
        # sample_weight reaches the classifier, requested or not
        w = OpenSetClassifier(random_state=0).fit(X, y, sample_weight=np.ones(len(y)))
        assert (w.predict(X) == y).mean() > 0.95
        with pytest.raises(TypeError, match="sample_domain"):
            OpenSetClassifier(random_state=0).fit(X, y, sample_domain=sd)


@pytest.mark.parametrize("which", ["open_set", "two_step"])
def test_pipeline_ending_in_the_estimator_scores_with_routing_on(which):
    """With metadata routing on, a Pipeline ending in OpenSetClassifier or
    TwoStepHierarchicalClassifier scores like any classifier (the router
    lacked the estimator's own requests: Pipeline.score raised and
    cross_val_score returned nan)."""
    import sklearn
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from sklearn_mls import TwoStepHierarchicalClassifier

    rng = np.random.RandomState(0)
    y = np.tile(["a", "b", "c"], 20)
    X = rng.normal(size=(60, 3)) + (y == "b")[:, None] + 2 * (y == "c")[:, None]
    if which == "open_set":
        est = OpenSetClassifier(LogisticRegression())
    else:
        est = TwoStepHierarchicalClassifier(
            groups={"ab": ["a", "b"]},
            coarse_estimator=LogisticRegression(),
            fine_estimator=LogisticRegression(),
        )
    with sklearn.config_context(enable_metadata_routing=True):
        pipe = make_pipeline(StandardScaler(), est).fit(X, y)
        assert 0.0 < pipe.score(X, y) <= 1.0
        scores = cross_val_score(pipe, X, y, cv=2, error_score="raise")
    assert np.all(np.isfinite(scores))


def test_novelty_threshold_with_repeated_training_samples():
    """Duplicated samples (an object exported twice, count features) do not
    make the novelty threshold 0, which rejected every sample not exactly
    on a training one."""
    from sklearn.linear_model import LogisticRegression

    rng = np.random.default_rng(0)
    X = np.r_[rng.normal(0, 1, (40, 2)), rng.normal(6, 1, (40, 2))]
    y = np.array(["car"] * 40 + ["tree"] * 40)
    once = OpenSetClassifier(LogisticRegression(), n_neighbors=1).fit(X, y)
    twice = OpenSetClassifier(LogisticRegression(), n_neighbors=1)
    twice.fit(np.r_[X, X], np.r_[y, y])
    assert twice.novelty_threshold_ == pytest.approx(once.novelty_threshold_)
    assert twice.novelty_threshold_ > 0
    assert twice.predict(X[:5] + 1e-3).tolist() == ["car"] * 5
    counts = rng.integers(0, 3, size=(200, 2)).astype(float)
    clf = OpenSetClassifier(LogisticRegression())
    clf.fit(counts, np.where(counts[:, 0] > 0, "a", "b"))
    assert clf.novelty_threshold_ > 0
    assert clf.predict([[1.0, 1.01]]).tolist() == ["a"]
    # fewer than 3 distinct samples: no novelty rule, as for 2 samples
    few = OpenSetClassifier(LogisticRegression()).fit(
        [[0.0], [0.0], [1.0]] * 3, [0, 0, 1] * 3
    )
    assert few.novelty_threshold_ is None


def test_uint64_classes_come_back_unchanged():
    from sklearn.linear_model import LogisticRegression

    X = np.random.RandomState(0).normal(size=(20, 3))
    y = np.where(X[:, 0] > 0, 2**60 + 1, 2**60 + 3).astype(np.uint64)
    clf = OpenSetClassifier(LogisticRegression()).fit(X, y)
    pred = clf.predict(X)
    assert set(pred.tolist()) <= {2**60 + 1, 2**60 + 3}  # float64 rounded them
    assert np.array_equal(pred.astype(np.uint64), clf.estimator_.predict(X))
