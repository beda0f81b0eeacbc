"""Tests of MultiClassTrAdaBoostClassifier."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import sklearn
from sklearn.base import clone
from sklearn.datasets import make_classification
from sklearn.ensemble import AdaBoostClassifier
from sklearn.metrics import f1_score
from sklearn.model_selection import GridSearchCV
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.estimator_checks import check_estimator

from sklearn_mls import (
    UNLABELED,
    MultiClassTrAdaBoostClassifier,
    TransferLearningWarning,
)
from sklearn_mls.model_selection import StratifiedTargetKFold, make_target_scorer
from sklearn_mls.utils import unlabeled_mask


def _data(n=150, n_classes=3, seed=0, n_features=6):
    return make_classification(
        n_samples=n,
        n_features=n_features,
        n_informative=4,
        n_redundant=0,
        n_classes=n_classes,
        n_clusters_per_class=1,
        random_state=seed,
    )


def _shifted_domains(seed=0, n_source=400, n_target=60, n_test=300, shift=0.6):
    """Three-class source and target; the target is the source shifted."""
    rng = np.random.RandomState(seed)
    centres = np.array([[0, 0], [2.5, 0], [0, 2.5]], dtype=float)

    def draw(n, offset):
        y = rng.randint(3, size=n)
        return centres[y] + offset + rng.normal(scale=1.0, size=(n, 2)), y

    Xs, ys = draw(n_source, 0.0)
    Xt, yt = draw(n_target, shift)
    Xte, yte = draw(n_test, shift)
    return Xs, ys, Xt, yt, Xte, yte


# --------------------------------------------------------------- equivalence
@pytest.mark.parametrize(
    "estimator, n_classes, learning_rate",
    [
        (None, 3, 1.0),
        (DecisionTreeClassifier(max_depth=1), 2, 1.0),
        (DecisionTreeClassifier(max_depth=2, max_features=2), 4, 0.5),
        (DecisionTreeClassifier(max_depth=3), 3, 2.0),
    ],
)
def test_all_target_equals_sklearn_adaboost(estimator, n_classes, learning_rate):
    X, y = _data(n_classes=n_classes)
    base = DecisionTreeClassifier(max_depth=2) if estimator is None else estimator
    ref = AdaBoostClassifier(
        base, n_estimators=15, learning_rate=learning_rate, random_state=7
    ).fit(X, y)
    ours = MultiClassTrAdaBoostClassifier(
        estimator, n_estimators=15, learning_rate=learning_rate, random_state=7
    ).fit(X, y)
    assert len(ours.estimators_) == len(ref.estimators_)
    np.testing.assert_array_equal(ours.predict(X), ref.predict(X))
    np.testing.assert_array_equal(ours.estimator_weights_, ref.estimator_weights_)
    np.testing.assert_array_equal(ours.estimator_errors_, ref.estimator_errors_)
    np.testing.assert_allclose(ours.predict_proba(X), ref.predict_proba(X), rtol=1e-12)
    np.testing.assert_allclose(
        ours.decision_function(X), ref.decision_function(X), rtol=1e-12
    )
    np.testing.assert_allclose(ours.feature_importances_, ref.feature_importances_)
    for a, b in zip(ours.staged_predict_proba(X), ref.staged_predict_proba(X)):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    for a, b in zip(ours.staged_score(X, y), ref.staged_score(X, y)):
        assert a == b
    # an explicit all-target sample_domain and sample_weight give the same
    sw = np.random.RandomState(0).uniform(0.5, 2.0, size=len(y))
    ref_w = clone(ref).fit(X, y, sample_weight=sw)
    ours_w = clone(ours).fit(
        X, y, sample_domain=-np.ones(len(y), int), sample_weight=sw
    )
    np.testing.assert_array_equal(ours_w.predict(X), ref_w.predict(X))
    np.testing.assert_array_equal(ours_w.estimator_weights_, ref_w.estimator_weights_)


def test_all_target_equals_sklearn_on_sparse_input():
    X, y = _data(n_classes=3)
    Xs = sp.csr_matrix(X)
    ref = AdaBoostClassifier(
        DecisionTreeClassifier(max_depth=2), n_estimators=20, random_state=0
    ).fit(Xs, y)
    ours = MultiClassTrAdaBoostClassifier(n_estimators=20, random_state=0).fit(Xs, y)
    np.testing.assert_array_equal(ours.predict(Xs), ref.predict(Xs))


# (plain check_estimator, all target, runs in tests/test_common.py)
class _MadeUpDomains(MultiClassTrAdaBoostClassifier):
    """Assigns domains from the row content, so check_estimator's data has a
    source part (duplicated rows keep their domain). With domains, -1 is the
    unlabelled marker (refused on source samples): check_estimator's data
    sets whose classes include -1 are fit without domains."""

    def fit(self, X, y, sample_weight=None):
        from sklearn.utils.validation import check_array

        if np.any(unlabeled_mask(np.asarray(y))):
            return super().fit(X, y, sample_weight=sample_weight)
        A = check_array(X, accept_sparse="csr", dtype=np.float64)
        col = A[:, 0].toarray().ravel() if sp.issparse(A) else A[:, 0]
        sd = np.where(np.floor(np.abs(col) * 1000) % 3 == 0, 1, -1)
        if (sd < 0).sum() == 0:
            sd[:] = -1
        return super().fit(X, y, sample_domain=sd, sample_weight=sample_weight)


def test_check_estimator_with_made_up_source_domain():
    check_estimator(_MadeUpDomains(n_estimators=5))


# ------------------------------------------------------------- Algorithm 1
class _RecordingTree(DecisionTreeClassifier):
    def fit(self, X, y, sample_weight=None, check_input=True):
        self.seen_weight_ = np.array(sample_weight, copy=True)
        return super().fit(X, y, sample_weight=sample_weight, check_input=check_input)


@pytest.mark.parametrize("correction", ["binary", "multiclass", None])
@pytest.mark.parametrize("source_weight", [1.0, 0.5, "balanced"])
def test_weight_updates_follow_algorithm_1(correction, source_weight):
    Xs, ys, Xt, yt, _, _ = _shifted_domains(n_source=150, n_target=50)
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    n_est = 6
    clf = MultiClassTrAdaBoostClassifier(
        _RecordingTree(max_depth=2),
        n_estimators=n_est,
        correction=correction,
        source_weight=source_weight,
        random_state=0,
    ).fit(X, y, sample_domain=sd)
    src, tgt = sd > 0, sd < 0
    K, m = 3, src.sum()
    beta = 1 / (1 + np.sqrt(2 * np.log(m) / n_est))
    assert clf.beta_ == pytest.approx(beta)

    w0 = np.where(
        src, len(yt) / len(ys) if source_weight == "balanced" else source_weight, 1.0
    )
    np.testing.assert_allclose(clf.estimators_[0].seen_weight_, w0 / w0.sum())
    assert len(clf.estimators_) >= 3
    for t in range(len(clf.estimators_) - 1):
        p = clf.estimators_[t].seen_weight_
        assert p.sum() == pytest.approx(1.0)
        assert clf.source_weight_share_[t] == pytest.approx(p[src].sum())
        wrong = clf.estimators_[t].predict(X) != y
        eps = np.sum(p[tgt] * wrong[tgt]) / p[tgt].sum()
        assert clf.estimator_errors_[t] == pytest.approx(eps)
        alpha = np.log((1 - eps) / eps) + np.log(K - 1)
        assert clf.estimator_weights_[t] == pytest.approx(alpha)
        C = {"binary": 2 * (1 - eps), "multiclass": K * (1 - eps), None: 1.0}[
            correction
        ]
        assert clf.correction_factors_[t] == pytest.approx(C)
        new = p.copy()
        new[tgt] *= np.exp(alpha * wrong[tgt])
        new[src] *= C * beta ** wrong[src]
        np.testing.assert_allclose(
            clf.estimators_[t + 1].seen_weight_, new / new.sum(), rtol=1e-9
        )
    np.testing.assert_allclose(clf.target_weight_share_, 1 - clf.source_weight_share_)


def test_prediction_is_alpha_weighted_vote_over_all_rounds():
    Xs, ys, Xt, yt, Xte, _ = _shifted_domains()
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    clf = MultiClassTrAdaBoostClassifier(n_estimators=15, random_state=0)
    clf.fit(X, y, sample_domain=sd)
    votes = np.zeros((len(Xte), 3))
    for a, est in zip(clf.estimator_weights_, clf.estimators_):
        votes[np.arange(len(Xte)), np.searchsorted(clf.classes_, est.predict(Xte))] += a
    np.testing.assert_array_equal(clf.predict(Xte), clf.classes_[votes.argmax(1)])
    proba = clf.predict_proba(Xte)
    np.testing.assert_allclose(proba.sum(1), 1.0)
    np.testing.assert_array_equal(proba.argmax(1), votes.argmax(1))
    staged = list(clf.staged_predict(Xte))
    assert len(staged) == len(clf.estimators_)
    np.testing.assert_array_equal(staged[-1], clf.predict(Xte))
    np.testing.assert_allclose(
        list(clf.staged_decision_function(Xte))[-1], clf.decision_function(Xte)
    )


def test_corrections_order_the_source_weight_drift():
    """None lets the source share collapse fastest, K(1-e) holds it longest."""
    Xs, ys, Xt, yt, _, _ = _shifted_domains(shift=0.0, n_source=150)
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    share = {}
    for c in [None, "binary", "multiclass"]:
        clf = MultiClassTrAdaBoostClassifier(
            n_estimators=10, correction=c, random_state=0
        ).fit(X, y, sample_domain=sd)
        assert len(clf.estimators_) == 10
        share[c] = clf.source_weight_share_
        assert share[c][0] == pytest.approx(len(ys) / len(y))
    assert share[None][-1] < share["binary"][-1] < share["multiclass"][-1]


# ------------------------------------------------------------ stopping rules
def test_stops_when_target_is_fit_perfectly():
    X = np.r_[np.zeros((10, 1)), np.ones((10, 1))]
    y = np.r_[np.zeros(10, int), np.ones(10, int)]
    clf = MultiClassTrAdaBoostClassifier(n_estimators=10).fit(X, y)
    assert len(clf.estimators_) == 1
    assert clf.estimator_errors_[0] == 0 and clf.estimator_weights_[0] == 1.0


def _contradicting_source(n_source=200, n_target=20):
    # source labels disagree with the target everywhere and outweigh it: the
    # first learner follows the source and is worse than chance on the target
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(n_source + n_target, 1))
    y = (X[:, 0] > 0).astype(int)
    y[:n_source] = 1 - y[:n_source]
    sd = np.r_[np.ones(n_source, int), -np.ones(n_target, int)]
    return X, y, sd


def test_worse_than_chance_thesis_mode_raises_and_warns():
    X, y, sd = _contradicting_source()
    with pytest.raises(ValueError, match="round 1 is no better than chance"):
        MultiClassTrAdaBoostClassifier(n_estimators=5, on_chance="stop").fit(
            X, y, sample_domain=sd
        )
    # with a small initial source weight round 1 fits the target perfectly;
    # pooled boosting at that source weight does too, and is kept
    clf = MultiClassTrAdaBoostClassifier(n_estimators=5, source_weight=0.01)
    with pytest.warns(TransferLearningWarning, match="20 labelled target samples"):
        clf.fit(X, y, sample_domain=sd)
    assert clf.score(X[200:], y[200:]) == 1.0
    assert clf.fit_strategy_ == "pooled"


def test_perfect_on_targets_kept_when_pooled_fits_them_worse():
    # the source contradicts the target on 0 < x < 0.5: pooled boosting
    # follows it there, TrAdaBoost's early stop is kept, silently
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(220, 1))
    y = (X[:, 0] > 0).astype(int)
    y[:200] = (X[:200, 0] > 0.5).astype(int)
    sd = np.r_[np.ones(200, int), -np.ones(20, int)]
    clf = MultiClassTrAdaBoostClassifier(
        n_estimators=20, source_weight=0.1, random_state=0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", TransferLearningWarning)
        clf.fit(X, y, sample_domain=sd)
    assert clf.fit_strategy_ == "tradaboost" and len(clf.estimators_) == 2
    assert clf.estimator_errors_[1] == 0 and clf.estimator_errors_[2] == 1
    assert np.isnan(clf.source_weight_share_[2])
    assert clf.score(X[200:], y[200:]) == pytest.approx(0.9)


@pytest.mark.parametrize(
    "on_chance, strategy",
    [("pooled", "pooled"), ("balanced", "tradaboost-balanced")],
)
def test_worse_than_chance_restarts_or_falls_back(on_chance, strategy):
    X, y, sd = _contradicting_source()
    clf = MultiClassTrAdaBoostClassifier(n_estimators=5, on_chance=on_chance)
    with pytest.warns(TransferLearningWarning) as record:
        clf.fit(X, y, sample_domain=sd)
    msg = str(record[0].message)
    assert "round 1 is no better than chance" in msg
    assert ("pooled boosting" if on_chance == "pooled" else "same total") in msg
    assert clf.fit_strategy_ == strategy
    assert len(clf.estimators_) >= 1


def test_perfect_on_few_targets_falls_back_to_pooled_when_as_good():
    """A learner perfect on 6 target samples stops TrAdaBoost at round 1;
    pooled boosting fits those targets as well, so it is kept, with a
    warning; the thesis' Algorithm 1 keeps the single learner, silently."""
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(206, 2))
    y = (X[:, 0] + 0.3 * rng.normal(size=206) > 0).astype(int)
    y[200:] = (X[200:, 0] > 0).astype(int)  # the noise-free target concept
    sd = np.r_[np.ones(200, int), -np.ones(6, int)]
    clf = MultiClassTrAdaBoostClassifier(n_estimators=50, random_state=0)
    with pytest.warns(TransferLearningWarning, match="fits the 6 labelled target"):
        clf.fit(X, y, sample_domain=sd)
    assert clf.fit_strategy_ == "pooled" and len(clf.estimators_) > 1
    pooled = AdaBoostClassifier(
        DecisionTreeClassifier(max_depth=2), n_estimators=50, random_state=0
    ).fit(X, y)
    np.testing.assert_array_equal(clf.estimator_weights_, pooled.estimator_weights_)
    thesis = MultiClassTrAdaBoostClassifier(
        n_estimators=50, on_chance="stop", random_state=0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", TransferLearningWarning)
        thesis.fit(X, y, sample_domain=sd)
    assert thesis.fit_strategy_ == "tradaboost" and len(thesis.estimators_) == 1
    assert thesis.estimator_errors_[0] == 0


def _collapse_data(seed=2):
    """The collapse seen on real PFH + bag-of-features data, in miniature.

    240 source samples outweigh 15 target samples whose classes 1 and 2 sit
    where the source has 2 and 1: round 1's depth-2 tree follows the source
    (target error 0.6, just better than chance) and round 2's is at chance,
    so Algorithm 1 as written keeps a single learner.
    """
    rng = np.random.RandomState(seed)
    centres = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    ys = rng.randint(3, size=240)
    Xs = centres[ys] + rng.normal(scale=0.5, size=(240, 2))
    yt = np.repeat([0, 1, 2], 5)
    at = np.r_[[0] * 5, [2] * 4, [1] * 6]  # one class-1 target where the source agrees
    Xt = centres[at] + rng.normal(scale=0.5, size=(15, 2))
    yte = np.repeat([0, 1, 2], 100)
    Xte = centres[np.array([0, 2, 1])[yte]] + rng.normal(scale=0.5, size=(300, 2))
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(240, int), -np.ones(15, int)]
    return X, y, sd, Xte, yte


@pytest.mark.parametrize("seed", [1, 2])
def test_collapse_is_detected_and_falls_back_to_pooled(seed):
    X, y, sd, Xte, yte = _collapse_data(seed)
    thesis = MultiClassTrAdaBoostClassifier(on_chance="stop", random_state=0)
    with pytest.warns(TransferLearningWarning, match="round 2 is no better"):
        thesis.fit(X, y, sample_domain=sd)
    assert len(thesis.estimators_) == 1 and thesis.fit_strategy_ == "tradaboost"

    clf = MultiClassTrAdaBoostClassifier(random_state=0)
    with pytest.warns(TransferLearningWarning, match="falling back to pooled"):
        clf.fit(X, y, sample_domain=sd)
    assert clf.fit_strategy_ == "pooled" and len(clf.estimators_) > 1
    pooled = AdaBoostClassifier(
        DecisionTreeClassifier(max_depth=2), n_estimators=200, random_state=0
    ).fit(X, y)
    # the fallback is scikit-learn's AdaBoost on the pooled samples
    np.testing.assert_array_equal(clf.predict(Xte), pooled.predict(Xte))
    np.testing.assert_array_equal(clf.estimator_weights_, pooled.estimator_weights_)


def test_no_warning_without_source_or_when_boosting_is_fine():
    X, y = _data(n_classes=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TransferLearningWarning)
        MultiClassTrAdaBoostClassifier(n_estimators=20, random_state=0).fit(X, y)
        Xs, ys, Xt, yt, _, _ = _shifted_domains()
        sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
        clf = MultiClassTrAdaBoostClassifier(n_estimators=20, random_state=0)
        clf.fit(np.r_[Xs, Xt], np.r_[ys, yt], sample_domain=sd)
    assert clf.fit_strategy_ == "tradaboost"


# ------------------------------------------------------------ inputs
def test_resampling_fallback_without_sample_weight():
    Xs, ys, Xt, yt, Xte, yte = _shifted_domains()
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    clf = MultiClassTrAdaBoostClassifier(
        KNeighborsClassifier(5), n_estimators=5, random_state=0
    ).fit(X, y, sample_domain=sd)
    again = clone(clf).fit(X, y, sample_domain=sd)
    np.testing.assert_array_equal(clf.predict(Xte), again.predict(Xte))
    assert clf.score(Xte, yte) > 0.6
    with pytest.raises(AttributeError, match="feature_importances_"):
        _ = clf.feature_importances_


def test_unlabelled_and_zero_weight_samples_are_left_out():
    Xs, ys, Xt, yt, Xte, _ = _shifted_domains()
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    ref = MultiClassTrAdaBoostClassifier(n_estimators=10, random_state=0)
    ref.fit(X, y, sample_domain=sd)
    # add unlabelled targets and zero-weight samples: nothing changes
    X2 = np.r_[X, Xte[:30], Xte[30:40]]
    y2 = np.r_[y, np.full(30, UNLABELED), yt[:10]]
    sd2 = np.r_[sd, -np.ones(40, int)]
    sw2 = np.r_[np.ones(len(y) + 30), np.zeros(10)]
    X2c, y2c, sd2c, sw2c = X2.copy(), y2.copy(), sd2.copy(), sw2.copy()
    clf = clone(ref).fit(X2, y2, sample_domain=sd2, sample_weight=sw2)
    np.testing.assert_array_equal(clf.predict(Xte), ref.predict(Xte))
    np.testing.assert_array_equal(clf.classes_, [0, 1, 2])
    assert clf.n_target_samples_ == len(yt) and clf.n_source_samples_ == len(ys)
    # inputs untouched
    for a, b in [(X2, X2c), (y2, y2c), (sd2, sd2c), (sw2, sw2c)]:
        np.testing.assert_array_equal(a, b)


def test_string_labels_and_unlabelled_marker():
    from sklearn_mls import UNLABELED_STR

    Xs, ys, Xt, yt, Xte, _ = _shifted_domains()
    names = np.array(["car", "pole", "tree"], dtype=object)
    X = np.r_[Xs, Xt, Xte[:20]]
    y = np.r_[names[ys], names[yt], np.full(20, UNLABELED_STR, dtype=object)]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt) + 20, int)]
    clf = MultiClassTrAdaBoostClassifier(n_estimators=10, random_state=0)
    clf.fit(X, y, sample_domain=sd)
    assert list(clf.classes_) == ["car", "pole", "tree"]
    assert set(clf.predict(Xte)) <= set(names)


def test_bad_domains():
    X, y = _data(n=40)
    clf = MultiClassTrAdaBoostClassifier(n_estimators=3)
    with pytest.raises(ValueError, match="labelled target"):
        clf.fit(X, y, sample_domain=np.ones(40, int))
    with pytest.raises(ValueError, match="is 0"):
        clf.fit(X, y, sample_domain=np.zeros(40, int))
    with pytest.raises(ValueError, match="entries"):
        clf.fit(X, y, sample_domain=np.ones(39, int))
    with pytest.raises(ValueError, match="correction"):
        MultiClassTrAdaBoostClassifier(correction="K(1-e)").fit(X, y)


# ------------------------------------------------------------ routing
def test_sample_domain_routed_through_pipeline_and_grid_search():
    Xs, ys, Xt, yt, Xte, yte = _shifted_domains()
    X, y = np.r_[Xs, Xt], np.r_[ys, yt]
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
    direct = MultiClassTrAdaBoostClassifier(n_estimators=10, random_state=0).fit(
        StandardScaler().fit_transform(X), y, sample_domain=sd
    )
    with sklearn.config_context(enable_metadata_routing=True):
        pipe = make_pipeline(
            StandardScaler(),
            MultiClassTrAdaBoostClassifier(n_estimators=10, random_state=0),
        )
        pipe.fit(X, y, sample_domain=sd)
        tra = pipe[-1]
        np.testing.assert_array_equal(
            tra.source_weight_share_, direct.source_weight_share_
        )
        assert tra.n_source_samples_ == len(ys)
        gs = GridSearchCV(
            pipe,
            {"multiclasstradaboostclassifier__correction": ["binary", "multiclass"]},
            cv=StratifiedTargetKFold(3),
            scoring=make_target_scorer(f1_score, average="macro"),
        ).fit(X, y, sample_domain=sd)
    best = gs.best_estimator_[-1]
    assert best.n_source_samples_ == len(ys) and best.n_target_samples_ == len(yt)
    assert gs.score(Xte, yte) > 0.5


# ------------------------------------------------------------ negative transfer
@pytest.mark.parametrize("source_weight", ["balanced", 1.0])
def test_negative_transfer_guard_shuffled_source_labels(source_weight):
    """A source with shuffled labels must not drag the target below target-only
    (macro-F1 within the seed-to-seed noise), with the default correction."""
    f_tr, f_to = [], []
    for seed in range(5):
        Xs, ys, Xt, yt, Xte, yte = _shifted_domains(
            seed=seed, n_source=300, n_target=45, n_test=300
        )
        ys = np.random.RandomState(seed).permutation(ys)
        X, y = np.r_[Xs, Xt], np.r_[ys, yt]
        sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
        clf = MultiClassTrAdaBoostClassifier(
            n_estimators=30, source_weight=source_weight, random_state=seed
        ).fit(X, y, sample_domain=sd)
        only = AdaBoostClassifier(
            DecisionTreeClassifier(max_depth=2), n_estimators=30, random_state=seed
        ).fit(Xt, yt)
        f_tr.append(f1_score(yte, clf.predict(Xte), average="macro"))
        f_to.append(f1_score(yte, only.predict(Xte), average="macro"))
        # the source's share drifts away from its initial half
        assert clf.source_weight_share_[len(clf.estimators_) - 1] < 0.2
    noise = np.std(np.array(f_to) - np.array(f_tr)) + 0.02
    assert np.mean(f_tr) >= np.mean(f_to) - noise, (f_tr, f_to)


def test_one_class_fit_still_validates_input():
    """Fitted on one class, predict_proba checks X like every method (a wrong
    number of features was accepted) and decision_function is numeric for
    sparse input (it was an object array)."""
    X = np.random.RandomState(0).normal(size=(20, 3))
    clf = MultiClassTrAdaBoostClassifier(n_estimators=3).fit(X, np.zeros(20, int))
    np.testing.assert_array_equal(clf.predict_proba(X[:2]), np.ones((2, 1)))
    with pytest.raises(ValueError, match="features"):
        clf.predict_proba(X[:2, :2])
    d = clf.decision_function(sp.csr_matrix(X[:2]))
    assert d.dtype == np.float64 and d.shape == (2, 1)
    # the staged methods answer as the others (they divided by K - 1 = 0)
    staged = list(clf.staged_predict_proba(X[:2]))
    assert len(staged) == len(clf.estimators_)
    np.testing.assert_array_equal(staged[-1], np.ones((2, 1)))
    np.testing.assert_array_equal(list(clf.staged_predict(X[:2]))[-1], [0, 0])
    assert list(clf.staged_score(X, np.zeros(20, int)))[-1] == 1.0


def test_unlabelled_marker_on_a_source_sample_is_refused():
    X, y, sd, _, _ = _collapse_data(2)
    y = y.copy()
    y[3] = UNLABELED
    with pytest.raises(ValueError, match=r"y\[3\] is the unlabelled marker"):
        MultiClassTrAdaBoostClassifier(n_estimators=3).fit(X, y, sample_domain=sd)


def test_a_dropped_round_has_no_source_error():
    X, y, sd, _, _ = _collapse_data(2)
    clf = MultiClassTrAdaBoostClassifier(on_chance="stop", random_state=0)
    with pytest.warns(TransferLearningWarning):
        clf.fit(X, y, sample_domain=sd)
    kept = len(clf.estimators_)
    assert np.isfinite(clf.source_errors_[:kept]).all()
    assert np.isnan(clf.source_errors_[kept:]).all()
