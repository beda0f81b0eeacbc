"""Tests of sklearn_mls.model_selection: target-only folds and scorers (issue 7)."""

import numpy as np
import pytest
import sklearn
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.dummy import DummyClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import accuracy_score, f1_score
from sklearn.model_selection import (
    GridSearchCV,
    KFold,
    PredefinedSplit,
    ShuffleSplit,
    StratifiedKFold,
    cross_validate,
)
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from sklearn_mls import UNLABELED, UNLABELED_STR, MultiClassTrAdaBoostClassifier
from sklearn_mls._domain import DomainAwareMixin
from sklearn_mls.model_selection import (
    PredefinedTargetSplit,
    StratifiedTargetKFold,
    StratifiedTargetShuffleSplit,
    TargetKFold,
    TargetShuffleSplit,
    make_target_scorer,
)


def _domains(n_source=20, n_target=30, n_unlabelled=0, seed=0):
    """Interleaved source / target / unlabelled-target samples."""
    rng = np.random.RandomState(seed)
    n = n_source + n_target + n_unlabelled
    sd = np.r_[np.ones(n_source, int), -np.ones(n_target + n_unlabelled, int)]
    y = rng.randint(3, size=n)
    y[n_source + n_target :] = UNLABELED
    perm = rng.permutation(n)
    X = rng.normal(size=(n, 2))
    return X, y[perm], sd[perm]


SPLITTERS = [
    TargetKFold(3),
    TargetKFold(4, shuffle=True, random_state=0),
    StratifiedTargetKFold(3),
    StratifiedTargetKFold(3, shuffle=True, random_state=1),
    TargetShuffleSplit(4, test_size=0.3, random_state=0),
    StratifiedTargetShuffleSplit(4, train_size=9, random_state=0),
    PredefinedTargetSplit(np.arange(30) % 3),
]


@pytest.mark.parametrize("cv", SPLITTERS, ids=repr)
def test_source_always_trains_test_is_labelled_target(cv):
    X, y, sd = _domains(n_unlabelled=6)
    labelled_target = (sd < 0) & (y != UNLABELED)
    always = np.flatnonzero(~labelled_target)
    splits = list(cv.split(X, y, sample_domain=sd))
    assert len(splits) == cv.get_n_splits(X, y, sample_domain=sd)
    tested = []
    for train, test in splits:
        assert np.isin(always, train).all()  # source + unlabelled targets
        assert labelled_target[test].all()
        assert np.intersect1d(train, test).size == 0
        assert np.all(np.diff(train) > 0)
        tested.append(test)
    if not isinstance(cv, (TargetShuffleSplit,)):
        # K-fold style: every labelled target sample tested exactly once
        np.testing.assert_array_equal(
            np.sort(np.concatenate(tested)), np.flatnonzero(labelled_target)
        )
        for train, test in splits:
            assert len(train) + len(test) == len(y)


@pytest.mark.parametrize(
    "ours, theirs",
    [
        (TargetKFold(3), KFold(3)),
        (
            TargetKFold(3, shuffle=True, random_state=2),
            KFold(3, shuffle=True, random_state=2),
        ),
        (StratifiedTargetKFold(3), StratifiedKFold(3)),
        (
            TargetShuffleSplit(3, test_size=0.25, random_state=0),
            ShuffleSplit(3, test_size=0.25, random_state=0),
        ),
        (PredefinedTargetSplit(np.arange(30) % 3), PredefinedSplit(np.arange(30) % 3)),
    ],
    ids=repr,
)
def test_without_sample_domain_equals_sklearn(ours, theirs):
    X, y, _ = _domains(n_source=0, n_target=30)
    for (a, b), (c, d) in zip(ours.split(X, y), theirs.split(X, y)):
        np.testing.assert_array_equal(a, np.sort(c))  # ours: sorted train indices
        np.testing.assert_array_equal(b, d)


def test_target_folds_equal_sklearn_folds_of_the_targets():
    X, y, sd = _domains()
    tgt = np.flatnonzero(sd < 0)
    ours = StratifiedTargetKFold(3, shuffle=True, random_state=0)
    ref = StratifiedKFold(3, shuffle=True, random_state=0).split(tgt, y[tgt])
    for (train, test), (_, ref_test) in zip(ours.split(X, y, sample_domain=sd), ref):
        np.testing.assert_array_equal(test, tgt[ref_test])
        assert set(train) == set(range(len(y))) - set(test)


def test_stratified_shuffle_split_sizes_count_targets():
    X, y, sd = _domains(n_source=50, n_target=30)
    cv = StratifiedTargetShuffleSplit(3, train_size=9, test_size=12, random_state=0)
    for train, test in cv.split(X, y, sample_domain=sd):
        assert (sd[train] < 0).sum() == 9 and len(test) == 12
        assert (sd[train] > 0).sum() == 50


def test_predefined_folds_per_sample_and_per_target():
    X, y, sd = _domains(n_source=4, n_target=8)
    tgt = np.flatnonzero(sd < 0)
    per_target = np.array([0, 1, 2, 0, 1, 2, -1, 0])
    per_sample = np.full(len(y), 7)  # source entries are ignored
    per_sample[tgt] = per_target
    a = list(PredefinedTargetSplit(per_target).split(X, y, sample_domain=sd))
    b = list(PredefinedTargetSplit(per_sample).split(X, y, sample_domain=sd))
    assert len(a) == 3 == PredefinedTargetSplit(per_target).get_n_splits()
    # the source samples' id 7 makes no split (its test fold would be empty)
    assert (
        len(b)
        == 3
        == PredefinedTargetSplit(per_sample).get_n_splits(X, y, sample_domain=sd)
    )
    assert all(len(te) for _, te in b)
    for (tr1, te1), (tr2, te2), f in zip(a, b, [0, 1, 2]):
        np.testing.assert_array_equal(te1, tgt[per_target == f])
        np.testing.assert_array_equal(tr1, tr2)
        np.testing.assert_array_equal(te1, te2)
        assert tgt[6] in tr1  # fold -1: always training
    with pytest.raises(ValueError, match="entries"):
        list(PredefinedTargetSplit([0, 1]).split(X, y, sample_domain=sd))
    with pytest.raises(ValueError, match="integer"):
        list(PredefinedTargetSplit([0.5] * 8).split(X, y, sample_domain=sd))


def test_splitters_errors_and_metadata_request():
    X, y, sd = _domains()
    with pytest.raises(ValueError, match="no labelled target"):
        list(TargetKFold(3).split(X, y, sample_domain=np.ones(len(y), int)))
    with pytest.raises(ValueError, match="needs y"):
        list(StratifiedTargetKFold(3).split(X, sample_domain=sd))
    with pytest.raises(ValueError, match="is 0"):
        list(TargetKFold(3).split(X, y, sample_domain=np.zeros(len(y), int)))
    with sklearn.config_context(enable_metadata_routing=True):
        for cv in SPLITTERS:
            req = cv.get_metadata_routing()
            assert req.split.requests["sample_domain"] is True
    assert "StratifiedTargetKFold(n_splits=3" in repr(StratifiedTargetKFold(3))


def test_unlabelled_marker_only_with_sample_domain():
    # without sample_domain, -1 is an ordinary class label (binary {-1, 1})
    X = np.zeros((8, 1))
    y = np.array([-1, 1] * 4)
    tested = np.concatenate([te for _, te in StratifiedTargetKFold(2).split(X, y)])
    assert len(tested) == 8
    scorer = make_target_scorer(accuracy_score)
    clf = DummyClassifier(strategy="constant", constant=1).fit(X, y)
    assert scorer(clf, X, y) == 0.5
    assert scorer(clf, X, y, sample_domain=-np.ones(8, int)) == 1.0


# -------------------------------------------------------------- scorers
def test_target_scorer_scores_labelled_targets_only():
    X, y, sd = _domains(n_unlabelled=5)
    clf = LogisticRegression().fit(X, np.where(y == UNLABELED, 0, y))
    keep = (sd < 0) & (y != UNLABELED)
    scorer = make_target_scorer(f1_score, average="macro")
    expected = f1_score(y[keep], clf.predict(X[keep]), average="macro")
    assert scorer(clf, X, y, sample_domain=sd) == pytest.approx(expected)
    # names, scorer objects, losses and probability metrics
    assert make_target_scorer("f1_macro")(clf, X, y, sample_domain=sd) == pytest.approx(
        expected
    )
    from sklearn.metrics import get_scorer, log_loss

    acc = make_target_scorer(get_scorer("accuracy"))(clf, X, y, sample_domain=sd)
    assert acc == pytest.approx(accuracy_score(y[keep], clf.predict(X[keep])))
    nll = make_target_scorer(
        log_loss,
        response_method="predict_proba",
        greater_is_better=False,
        labels=[0, 1, 2],
    )(clf, X, y, sample_domain=sd)
    assert nll == pytest.approx(
        -log_loss(y[keep], clf.predict_proba(X[keep]), labels=[0, 1, 2])
    )
    # a plain scorer callable
    calls = []

    def my_scorer(estimator, X_, y_):
        calls.append(len(y_))
        return 0.0

    make_target_scorer(my_scorer)(clf, X, y, sample_domain=sd)
    assert calls == [keep.sum()]
    with pytest.raises(ValueError, match="no labelled target"):
        scorer(clf, X, y, sample_domain=np.ones(len(y), int))
    with pytest.raises(TypeError):
        make_target_scorer(42)
    assert "make_target_scorer" in repr(scorer)


def test_target_scorer_string_labels_and_sample_weight():
    X = np.arange(8, dtype=float)[:, None]
    y = np.array(["a", "b", "a", "b", UNLABELED_STR, "a", "b", "a"], dtype=object)
    sd = np.array([1, 1, -1, -1, -1, -1, -1, -1])
    clf = DummyClassifier(strategy="constant", constant="a").fit(X, y)
    scorer = make_target_scorer(accuracy_score)
    assert scorer(clf, X, y, sample_domain=sd) == pytest.approx(3 / 5)
    sw = np.array([9, 9, 1, 3, 9, 1, 1, 1], dtype=float)
    assert scorer(clf, X, y, sample_domain=sd, sample_weight=sw) == pytest.approx(3 / 7)


def test_target_scorer_in_multimetric_with_cache():
    X, y, sd = _domains()
    clf = LogisticRegression().fit(X, y)
    with sklearn.config_context(enable_metadata_routing=True):
        res = cross_validate(
            LogisticRegression(),
            X,
            y,
            cv=KFold(3),  # test folds mix source and target
            scoring={
                "tgt_acc": make_target_scorer(accuracy_score),
                "tgt_f1": make_target_scorer(f1_score, average="macro"),
                "acc": "accuracy",
            },
            params={"sample_domain": sd},
            return_estimator=True,
        )
    for i, (_, test) in enumerate(KFold(3).split(X)):
        est = res["estimator"][i]
        t = test[sd[test] < 0]
        assert res["test_tgt_acc"][i] == pytest.approx(
            accuracy_score(y[t], est.predict(X[t]))
        )
        assert res["test_acc"][i] == pytest.approx(
            accuracy_score(y[test], est.predict(X[test]))
        )
    assert clf is not None


# ------------------------------------------------- routing to all three
_LOG = {"fit": [], "score": []}


class _RecordingClassifier(DomainAwareMixin, ClassifierMixin, BaseEstimator):
    """Majority class of the target samples; records the sample_domain seen."""

    def __init__(self, c=1.0):
        self.c = c

    def fit(self, X, y, sample_domain=None):
        _LOG["fit"].append(None if sample_domain is None else np.asarray(sample_domain))
        self.classes_ = np.unique(y)
        self.n_features_in_ = X.shape[1]
        return self

    def predict(self, X):
        return np.full(len(X), self.classes_[0])


def _recording_metric(y_true, y_pred):
    _LOG["score"].append(len(y_true))
    return accuracy_score(y_true, y_pred)


def test_grid_search_routes_sample_domain_to_splitter_estimator_scorer():
    _LOG["fit"].clear()
    _LOG["score"].clear()
    X, y, sd = _domains(n_source=20, n_target=30, n_unlabelled=4)
    cv = StratifiedTargetKFold(3)
    pipe = make_pipeline(StandardScaler(), _RecordingClassifier())
    with sklearn.config_context(enable_metadata_routing=True):
        gs = GridSearchCV(
            pipe,
            {"_recordingclassifier__c": [1.0, 2.0]},
            cv=cv,
            scoring=make_target_scorer(_recording_metric),
        ).fit(X, y, sample_domain=sd)
    splits = list(cv.split(X, y, sample_domain=sd))
    # 2 candidates x 3 folds + refit; the estimator saw each fold's domains
    assert len(_LOG["fit"]) == 7
    for seen, (train, _) in zip(_LOG["fit"][:3], splits):
        np.testing.assert_array_equal(seen, sd[train])
    np.testing.assert_array_equal(_LOG["fit"][-1], sd)  # refit on everything
    # the scorer saw labelled targets of each test fold only
    assert _LOG["score"][:3] == [len(te) for _, te in splits]
    assert all((sd[te] < 0).all() for _, te in splits)
    assert gs.n_splits_ == 3


def test_grid_search_with_tradaboost_end_to_end():
    rng = np.random.RandomState(0)
    X = rng.normal(size=(150, 3))
    y = (X[:, 0] + 0.3 * rng.normal(size=150) > 0).astype(int)
    sd = np.r_[np.ones(100, int), -np.ones(50, int)]
    with sklearn.config_context(enable_metadata_routing=True):
        gs = GridSearchCV(
            MultiClassTrAdaBoostClassifier(n_estimators=5, random_state=0),
            {"correction": ["binary", None]},
            cv=TargetKFold(3, shuffle=True, random_state=0),
            scoring=make_target_scorer(f1_score, average="macro"),
        ).fit(X, y, sample_domain=sd)
    assert gs.best_estimator_.n_source_samples_ == 100
    assert 0.5 < gs.best_score_ <= 1.0


# ---------------------------------------------------- skada interoperation
def _import_skada():
    """Import skada, undoing the global config change its import makes.

    skada's ``__init__`` calls ``sklearn.set_config(enable_metadata_routing=
    True)``; left in place, it would change every later test in the worker.
    """
    before = sklearn.get_config()
    try:
        skada = pytest.importorskip("skada")
        pytest.importorskip("skada.metrics")
        pytest.importorskip("skada.model_selection")
    finally:
        sklearn.set_config(**before)
    return skada


def test_skada_interoperates():
    skada = _import_skada()
    from skada import make_da_pipeline
    from skada.metrics import SupervisedScorer
    from skada.model_selection import SourceTargetShuffleSplit

    assert not sklearn.get_config()["enable_metadata_routing"]

    X, y, sd = _domains(n_source=40, n_target=40)
    clf = LogisticRegression()
    with sklearn.config_context(enable_metadata_routing=True):
        # skada's splitter (test folds hold source and target) + our scorer
        res = cross_validate(
            clf,
            X,
            y,
            cv=SourceTargetShuffleSplit(3, test_size=0.25, random_state=0),
            scoring=make_target_scorer(accuracy_score),
            params={"sample_domain": sd},
            return_estimator=True,
            return_indices=True,
        )
        for est, test, score in zip(
            res["estimator"], res["indices"]["test"], res["test_score"]
        ):
            assert (sd[test] > 0).any()
            t = test[sd[test] < 0]
            assert score == pytest.approx(accuracy_score(y[t], est.predict(X[t])))

        # our splitter + skada's supervised scorer (target labels as metadata)
        # and ours: the same numbers
        cv = StratifiedTargetKFold(4)
        common = dict(cv=cv, params={"sample_domain": sd, "target_labels": y})
        # (skada 0.6 calls set_score_request twice; scikit-learn >= 1.8 keeps
        # only the last request, so request both again in one call)
        sup = SupervisedScorer(make_target_scorer(accuracy_score))
        sup.set_score_request(sample_domain=True, target_labels=True)
        skada_res = cross_validate(clf, X, y, scoring=sup, **common)
        ours_res = cross_validate(
            clf,
            X,
            y,
            scoring=make_target_scorer(accuracy_score),
            cv=cv,
            params={"sample_domain": sd},
        )
        np.testing.assert_allclose(skada_res["test_score"], ours_res["test_score"])

        # skada's DA pipeline receives sample_domain through our splitter
        da = make_da_pipeline(StandardScaler(), LogisticRegression())
        da_res = cross_validate(
            da,
            X,
            y,
            cv=cv,
            scoring=make_target_scorer(accuracy_score),
            params={"sample_domain": sd},
        )
        assert da_res["test_score"].shape == (4,)
    assert skada.__version__
    assert not sklearn.get_config()["enable_metadata_routing"]


def test_duplicate_groups_finds_identical_segments_in_any_order():
    from sklearn_mls import SegmentArray
    from sklearn_mls.model_selection import duplicate_groups

    rng = np.random.RandomState(0)
    a, b = rng.normal(size=(7, 4)), rng.normal(size=(5, 3))
    negzero = np.zeros((2, 3))
    negzero[0, 0] = -0.0
    segs = [a, b, a[::-1], a[:, :3] + 1e-9, b.copy(), np.zeros((2, 3)), negzero]
    # a[::-1] is a in another order; b.copy() equal bits; -0.0 equals 0.0
    expected = [0, 1, 0, 2, 1, 3, 3]
    assert duplicate_groups(segs).tolist() == expected
    xyz = SegmentArray.from_list([np.asarray(s_)[:, :3] for s_ in segs])
    assert duplicate_groups(xyz).tolist() == expected
    # only the compared columns count: the 4th column of a differs here
    a2 = a.copy()
    a2[:, 3] += 1.0
    assert duplicate_groups([a, a2]).tolist() == [0, 0]
    assert duplicate_groups([a, a2], n_columns=4).tolist() == [0, 1]
    assert duplicate_groups([]).tolist() == []
    # the input is not modified
    assert np.array_equal(segs[2], a[::-1])


def test_duplicate_groups_bad_input_names_the_segment():
    from sklearn_mls.model_selection import duplicate_groups

    with pytest.raises(ValueError, match="segment 1 of X has shape"):
        duplicate_groups([np.zeros((3, 3)), np.zeros((3, 2))])
    with pytest.raises(ValueError, match="n_columns"):
        duplicate_groups([np.zeros((3, 3))], n_columns=0)


def test_group_target_folds_keep_every_copy_of_a_tested_sample_out_of_training():
    from sklearn_mls.model_selection import StratifiedGroupTargetKFold

    X, y, sd = _domains(n_source=20, n_target=30, n_unlabelled=4, seed=3)
    groups = np.arange(len(y))
    src, tgt = np.flatnonzero(sd > 0), np.flatnonzero((sd < 0) & (y != UNLABELED))
    groups[tgt[:5]] = groups[src[:5]]  # targets copied from the source
    groups[tgt[5:10]] = groups[tgt[10:15]]  # and targets repeated
    y[tgt[5:10]] = y[tgt[10:15]]
    cv = StratifiedGroupTargetKFold(3, shuffle=True, random_state=0)
    tested = []
    for train, test in cv.split(X, y, groups, sample_domain=sd):
        assert (sd[test] < 0).all() and (y[test] != UNLABELED).all()
        assert not np.isin(groups[train], groups[test]).any()
        # everything else stays in training: the other source samples too
        rest = np.setdiff1d(np.arange(len(y)), test)
        assert np.array_equal(train, rest[~np.isin(groups[rest], groups[test])])
        tested.append(test)
    assert np.array_equal(np.sort(np.concatenate(tested)), tgt)
    with pytest.raises(ValueError, match="needs groups"):
        next(cv.split(X, y, sample_domain=sd))
    # with routing on, GridSearchCV-style callers route groups to it
    assert cv.get_metadata_routing().split.requests == {
        "groups": True,
        "sample_domain": True,
    }


def test_target_scorer_takes_a_scorer_whatever_its_parameter_names():
    X, y, sd = _domains(seed=4)
    clf = LogisticRegression().fit(X, y)
    target = sd < 0

    def my_scorer(est, X, y):
        return accuracy_score(y, est.predict(X))

    expected = accuracy_score(y[target], clf.predict(X[target]))
    for func in (my_scorer, lambda e, X, y: accuracy_score(y, e.predict(X))):
        scorer = make_target_scorer(func)
        assert scorer(clf, X, y, sample_domain=sd) == pytest.approx(expected)
    # a metric with other names stays a metric
    scorer = make_target_scorer(lambda a, b: accuracy_score(a, b))
    assert scorer(clf, X, y, sample_domain=sd) == pytest.approx(expected)
