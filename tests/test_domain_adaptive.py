"""Tests of DomainAdaptiveClassifier (the negative-transfer guard)."""

import numpy as np
import pytest
import sklearn
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import f1_score
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from sklearn_mls import (
    UNLABELED_STR,
    DomainAdaptiveClassifier,
    OpenSetClassifier,
    TransferLearningWarning,
    _domain_adaptive,
)
from sklearn_mls._domain_adaptive import DEFAULT_METHODS, METHODS

NAMES = np.array(["car", "pole", "tree"])


def _domains(seed=0, k=5, n_source=150, n_test=300, shift=1.0, shuffle=False):
    """Three string classes; the target is the source shifted by ``shift``."""
    rng = np.random.RandomState(seed)
    centres = np.array([[0, 0], [3, 0], [0, 3]], dtype=float)
    ys = rng.randint(3, size=n_source)
    Xs = centres[ys] + rng.normal(scale=0.9, size=(n_source, 2))
    if shuffle:
        ys = rng.permutation(ys)
    yt = np.repeat([0, 1, 2], k)
    Xt = centres[yt] + shift + rng.normal(scale=0.9, size=(len(yt), 2))
    yte = rng.randint(3, size=n_test)
    Xte = centres[yte] + shift + rng.normal(scale=0.9, size=(n_test, 2))
    X = np.r_[Xs, Xt]
    y = NAMES[np.r_[ys, yt]]
    sd = np.r_[np.ones(n_source, int), -np.ones(len(yt), int)]
    return X, y, sd, Xte, NAMES[yte]


def _small(**kw):
    kw.setdefault("estimator", RandomForestClassifier(n_estimators=20))
    kw.setdefault("random_state", 0)
    return DomainAdaptiveClassifier(**kw)


def test_cv_results_list_every_candidate_and_best_is_refit():
    X, y, sd, Xte, yte = _domains()
    Xu = Xte[:60]
    Xa = np.r_[X, Xu]
    ya = np.r_[y, np.full(60, UNLABELED_STR)]
    sda = np.r_[sd, -np.ones(60, int)]
    before = (Xa.copy(), ya.copy(), sda.copy())
    clf = _small().fit(Xa, ya, sample_domain=sda)
    res = clf.cv_results_
    assert set(res["method"]) == set(DEFAULT_METHODS)
    assert set(METHODS) - set(DEFAULT_METHODS) == {"source_only"}  # opt-in
    n = len(res["method"])
    for key in ("mean_test_score", "std_test_score", "rank_test_score", "params"):
        assert len(res[key]) == n
    assert not np.isnan(res["mean_test_score"]).any(), res["fit_error"]
    best = np.flatnonzero(
        (res["method"] == clf.best_method_)
        & np.array([p == clf.best_params_ for p in res["params"]])
    )
    assert res["mean_test_score"][best[0]] == clf.best_score_
    # the reference (self-training from the target alone: unlabelled samples
    # are given) or a candidate that clears it, the best eligible mean
    ref = np.flatnonzero(res["is_reference"])
    assert res["method"][ref[0]] == "self_training"
    assert res["params"][ref[0]]["source_weight"] == 0.0
    assert res["gain_over_reference"][ref[0]] == 0
    assert res["eligible"][ref[0]] and res["eligible"][best[0]]
    assert clf.best_score_ == np.max(res["mean_test_score"][res["eligible"]])
    assert list(clf.classes_) == list(NAMES)
    assert clf.n_unlabeled_samples_ == 60 and clf.n_target_samples_ == 15
    np.testing.assert_array_equal(clf.predict(Xte), clf.best_estimator_.predict(Xte))
    proba = clf.predict_proba(Xte)
    assert proba.shape == (len(Xte), 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    for a, b in zip((Xa, ya, sda), before):  # inputs untouched
        np.testing.assert_array_equal(a, b)


def test_helpful_source_is_used_and_beats_target_only():
    f_da, f_to, chosen = [], [], []
    for seed in range(3):
        X, y, sd, Xte, yte = _domains(seed=seed, k=2, shift=0.3)
        clf = _small(methods=["target_only", "pooled"], random_state=seed)
        clf.fit(X, y, sample_domain=sd)
        tgt = sd < 0
        only = RandomForestClassifier(20, random_state=seed).fit(X[tgt], y[tgt])
        f_da.append(f1_score(yte, clf.predict(Xte), average="macro"))
        f_to.append(f1_score(yte, only.predict(Xte), average="macro"))
        chosen.append(clf.best_method_)
    assert chosen.count("pooled") >= 2, chosen
    assert np.mean(f_da) > np.mean(f_to) + 0.02, (f_da, f_to)


def test_harmful_source_is_not_chosen():
    X, y, sd, Xte, yte = _domains(k=10, shuffle=True)
    clf = _small(methods=["target_only", "pooled"], source_weights=[None])
    clf.fit(X, y, sample_domain=sd)
    assert clf.best_method_ == "target_only", clf.cv_results_["mean_test_score"]
    assert f1_score(yte, clf.predict(Xte), average="macro") > 0.8


def test_ties_go_to_the_simpler_candidate():
    X, y, sd, _, _ = _domains(k=4, shift=0.2)
    methods = ["pooled", "target_only", "align"]
    clf = _small(methods=methods, min_gain_std_errors=0).fit(X, y, sample_domain=sd)
    res = clf.cv_results_
    assert list(res["complexity"]) == sorted(res["complexity"])
    assert clf.best_score_ == np.max(res["mean_test_score"])
    # everything within the tolerance ties: the simplest wins
    tied = _small(methods=methods, tie_tolerance=1.0).fit(X, y, sample_domain=sd)
    assert tied.best_method_ == "target_only"
    # exact ties within a family: the earliest listed
    same = _small(methods=["pooled"], source_weights=[0.1, 0.1]).fit(
        X, y, sample_domain=sd
    )
    assert same.best_params_ == {"source_weight": 0.1}
    assert same.cv_results_["mean_test_score"][0] == same.best_score_


def test_paired_test_against_the_reference():
    """A candidate replaces the reference only when it predicts clearly more
    labelled target samples right (paired, in standard errors)."""
    clf = _small(min_gain_std_errors=1.5, reference="target_only")
    cands = clf._candidates(has_source=True)[:4]  # target_only, 3 x pooled
    mean = np.array([0.80, 0.87, 0.99, np.nan])
    correct = np.ones((4, 15))
    correct[0, :8] = 0  # the reference: 7 of 15 right
    correct[1, :7] = 0  # 8 of 15: one sample more, gain 1/15 = 1.0 SE
    correct[3] = np.nan  # a failed candidate
    elig, is_ref, gain, se = clf._eligible(cands, mean, correct)
    assert is_ref.tolist() == [True, False, False, False]
    assert elig.tolist() == [True, False, True, False]
    np.testing.assert_allclose(gain[:3], [0, 1 / 15, 8 / 15])
    np.testing.assert_allclose(se[1], 1 / 15)
    # one standard error more clears z=0.9, not z=1
    assert clf.set_params(min_gain_std_errors=0.9)._eligible(cands, mean, correct)[0][1]
    assert not clf.set_params(min_gain_std_errors=1.0)._eligible(cands, mean, correct)[
        0
    ][1]
    # 0 turns the test off: every scored candidate is eligible
    off = clf.set_params(min_gain_std_errors=0)._eligible(cands, mean, correct)[0]
    assert off.tolist() == [True, True, True, False]
    # a reference that failed: the simplest scored candidate
    mean[0] = np.nan
    assert clf._eligible(cands, mean, correct)[1].tolist() == [0, 1, 0, 0]


def test_noisy_lead_of_an_elaborate_candidate_goes_to_target_only():
    """Unrelated source, 5 labelled target samples per class: the rule keeps
    target-only unless a source candidate is clearly better; ``min_gain_std_errors=0``
    takes the best mean."""
    X, y, sd, Xte, yte = _domains(seed=1, k=5, shuffle=True)
    kw = dict(methods=["target_only", "pooled"], source_weights=[0.3, 1.0])
    clf = _small(**kw).fit(X, y, sample_domain=sd)
    res = clf.cv_results_
    assert clf.best_method_ == "target_only"
    assert res["is_reference"][0] and not res["eligible"][1:].any()
    plain = _small(min_gain_std_errors=0, **kw).fit(X, y, sample_domain=sd)
    assert plain.best_score_ == np.nanmax(plain.cv_results_["mean_test_score"])
    assert plain.best_method_ == "pooled" and clf.best_score_ < plain.best_score_


@pytest.mark.parametrize("k", [1, 2, 3])
def test_tiny_targets_choose_sensibly(k):
    """1-3 labelled target samples per class, helpful source: the choice uses
    the source, and the folds are leave-one-out (k=1) or repeated."""
    X, y, sd, Xte, yte = _domains(k=k, shift=0.2)
    clf = _small(methods=["target_only", "pooled"]).fit(X, y, sample_domain=sd)
    if k == 1:
        assert clf.n_splits_ == 3  # leave-one-out over the 3 target samples
        assert "split1_test_score" not in clf.cv_results_
    else:
        assert clf.n_splits_ == k
        assert "split1_test_score" in clf.cv_results_  # repeated
    assert clf.best_method_ == "pooled"
    assert f1_score(yte, clf.predict(Xte), average="macro") > 0.8


def test_source_only_is_fit_once_and_chosen_when_target_labels_cannot_train():
    """One labelled target sample per class: target-only never predicts the
    held-out sample's class (leave-one-out), the source alone does."""
    X, y, sd, Xte, yte = _domains(k=1, shift=0.0)
    clf = _small(methods=["target_only", "source_only"]).fit(X, y, sample_domain=sd)
    res = clf.cv_results_
    assert list(res["method"]) == ["target_only", "source_only"]
    assert list(res["complexity"]) == [0, 1]
    assert res["mean_test_score"][0] == 0.0
    assert clf.best_method_ == "source_only" and clf.best_params_ == {}
    src = sd > 0
    only = RandomForestClassifier(20, random_state=0)
    only.set_params(random_state=clf.best_estimator_.random_state)
    only.fit(X[src], y[src])
    np.testing.assert_array_equal(clf.predict(Xte), only.predict(Xte))
    # the source-only model is the same in every fold: its score is that of
    # the source model on the labelled target samples
    tgt = sd < 0
    expected = f1_score(y[tgt], only.predict(X[tgt]), average="macro")
    assert res["mean_test_score"][1] == pytest.approx(expected)
    assert f1_score(yte, clf.predict(Xte), average="macro") > 0.8
    # without source samples it is not a candidate
    alone = _small(methods=METHODS).fit(X[tgt], y[tgt])
    assert "source_only" not in set(alone.cv_results_["method"])


def test_single_target_sample_falls_back_with_warning():
    X, y, sd, Xte, yte = _domains(k=1)
    keep = np.r_[np.flatnonzero(sd > 0), np.flatnonzero(sd < 0)[:1]]
    with pytest.warns(TransferLearningWarning, match="cannot be cross-validated"):
        clf = _small().fit(X[keep], y[keep], sample_domain=sd[keep])
    assert clf.best_method_ == "pooled" and clf.best_params_["source_weight"] == 1.0
    assert clf.n_splits_ == 0
    assert f1_score(yte, clf.predict(Xte), average="macro") > 0.7


@pytest.mark.parametrize("methods", [None, ["self_training"], ["coral"]])
def test_no_labelled_target_sample_learns_from_the_source(methods):
    # only unlabelled target samples: the source is all there is to learn
    # from (its weights used to be scaled by the target's count, 0)
    X, y, sd, Xte, yte = _domains(k=2)
    y = np.where(sd < 0, UNLABELED_STR, y)
    kw = {} if methods is None else {"methods": methods}
    with pytest.warns(TransferLearningWarning, match="0 labelled target"):
        clf = _small(**kw).fit(X, y, sample_domain=sd)
    assert f1_score(yte, clf.predict(Xte), average="macro") > 0.6
    with pytest.raises(ValueError, match="target_only needs labelled target"):
        _small(methods=["target_only"]).fit(X, y, sample_domain=sd)


@pytest.mark.parametrize("method", ["align", "coral"])
def test_alignment_without_any_target_sample_is_refused(method):
    # the target scaler was fitted on no sample (NaN) and every test sample
    # got one class; the default methods still fall back to pooled
    X, y, sd, Xte, yte = _domains(k=2)
    src = sd > 0
    with pytest.raises(ValueError, match=f"{method} needs target samples"):
        _small(methods=[method]).fit(X[src], y[src], sample_domain=sd[src])
    with pytest.warns(TransferLearningWarning):
        clf = _small().fit(X[src], y[src], sample_domain=sd[src])
    assert clf.best_method_ == "pooled"


def test_differing_label_sets_predict_the_union():
    """The target brings 'other' (absent from the source), the source brings
    'fence' (absent from the target): both can be predicted."""
    rng = np.random.RandomState(0)
    X, y, sd, Xte, yte = _domains(k=6, shift=0.2)
    y = y.astype(object)
    fence = rng.normal(size=(50, 2)) * 0.5 + [-4, -4]
    other = rng.normal(size=(8, 2)) * 0.5 + [6, 6]
    X2 = np.r_[X, fence, other]
    y2 = np.r_[y, ["fence"] * 50, ["other"] * 8].astype(object)
    sd2 = np.r_[sd, np.ones(50, int), -np.ones(8, int)]
    # the best mean candidate (no one-standard-error preference for
    # target-only, which cannot predict "fence")
    clf = _small(methods=["target_only", "pooled", "coral"], min_gain_std_errors=0)
    clf.fit(X2, y2, sample_domain=sd2)
    assert list(clf.classes_) == ["car", "fence", "other", "pole", "tree"]
    assert clf.best_method_ in ("pooled", "coral")
    pred = clf.predict(np.array([[-4.0, -4.0], [6.0, 6.0]]))
    assert list(pred) == ["fence", "other"]
    assert clf.predict_proba(Xte).shape == (len(Xte), 5)
    # target-only never sees 'fence'; its probability column is 0
    only = _small(methods=["target_only"]).fit(X2, y2, sample_domain=sd2)
    assert np.all(only.predict_proba(Xte)[:, 1] == 0)


def test_finer_source_classes_are_scored_among_the_target_classes(monkeypatch):
    """The source splits the target's 'car' into 'car' and 'van': a pooled
    candidate is scored by its most probable class among the target's own
    labels, so naming 'van' for a target car does not count against it."""
    rng = np.random.RandomState(0)
    n = 120
    ys = rng.randint(2, size=n)
    Xs = np.where(ys[:, None] == 0, 0.0, 4.0) + rng.normal(scale=0.6, size=(n, 2))
    ys = np.where(ys == 0, rng.choice(["car", "van"], size=n), "other")
    yt = np.repeat(["car", "other"], 5)
    Xt = np.where(yt[:, None] == "car", 0.0, 4.0) + rng.normal(scale=0.6, size=(10, 2))
    X, y = np.r_[Xs, Xt], np.r_[ys, yt].astype(object)
    sd = np.r_[np.ones(n, int), -np.ones(10, int)]
    clf = _small(methods=["pooled"], source_weights=[None]).fit(X, y, sample_domain=sd)
    assert clf.cv_results_["mean_test_score"][0] == 1.0
    # the refit model still names the source's finer class
    assert list(clf.classes_) == ["car", "other", "van"]
    proba = clf.predict_proba(np.zeros((1, 2)))
    assert proba[0, 2] > 0 and proba[0, 1] < 0.1
    # scored on every class instead, the same candidate looks worse
    monkeypatch.setattr(
        _domain_adaptive, "_predict_among", lambda model, X, labels: model.predict(X)
    )
    plain = _small(methods=["pooled"], source_weights=[None]).fit(
        X, y, sample_domain=sd
    )
    assert plain.cv_results_["mean_test_score"][0] < 0.9


def test_self_training_uses_unlabelled_target_samples():
    X, y, sd, Xte, yte = _domains(k=3, shift=1.5)
    Xa = np.r_[X, Xte[:150]]
    ya = np.r_[y, np.full(150, UNLABELED_STR)]
    sda = np.r_[sd, -np.ones(150, int)]
    clf = _small(methods=["self_training"]).fit(Xa, ya, sample_domain=sda)
    assert clf.best_method_ == "self_training"
    res = clf.cv_results_
    assert [p["source_weight"] for p in res["params"]] == [0.0, 0.3]
    assert not np.isnan(res["mean_test_score"]).any()
    assert f1_score(yte[150:], clf.predict(Xte[150:]), average="macro") > 0.8
    # without unlabelled samples the candidates are skipped, not failed
    clf = _small(methods=["target_only", "self_training"]).fit(X, y, sample_domain=sd)
    assert clf.best_method_ == "target_only"
    assert all("skipped" in e for e in clf.cv_results_["fit_error"][1:])


def test_any_classifier_and_integer_labels():
    X, y, sd, Xte, yte = _domains(k=4, shift=0.3)
    yi = np.searchsorted(NAMES, y)
    clf = DomainAdaptiveClassifier(
        KNeighborsClassifier(3),
        methods=["target_only", "pooled", "align", "tradaboost"],
        random_state=0,
    ).fit(X, yi, sample_domain=sd)
    assert not any(clf.cv_results_["fit_error"]), clf.cv_results_["fit_error"]
    assert (
        f1_score(np.searchsorted(NAMES, yte), clf.predict(Xte), average="macro") > 0.7
    )


def test_no_domain_means_target_only():
    X, y, _, Xte, yte = _domains(k=10)
    clf = _small().fit(X, y)
    assert set(clf.cv_results_["method"]) == {"target_only", "self_training"}
    assert clf.best_method_ == "target_only"


def test_sample_domain_routed_through_pipeline():
    X, y, sd, Xte, yte = _domains(k=3, shift=0.2)
    with sklearn.config_context(enable_metadata_routing=True):
        pipe = make_pipeline(
            StandardScaler(), _small(methods=["target_only", "pooled"])
        )
        pipe.fit(X, y, sample_domain=sd)
    assert pipe[-1].n_source_samples_ == 150
    assert pipe[-1].n_target_samples_ == 9


def test_bad_input():
    X, y, sd, _, _ = _domains(k=2)
    bad = y.astype(object)
    bad[0] = UNLABELED_STR  # sample 0 is source
    with pytest.raises(ValueError, match=r"y\[0\].*source"):
        _small().fit(X, bad, sample_domain=sd)
    with pytest.raises(ValueError, match="methods"):
        _small(methods=["magic"]).fit(X, y, sample_domain=sd)
    with pytest.raises(ValueError, match="source_weights"):
        _small(source_weights=[-1.0]).fit(X, y, sample_domain=sd)


def test_n_jobs_gives_the_same_results():
    X, y, sd, Xte, _ = _domains(k=3, shift=0.2)
    kw = dict(methods=["target_only", "pooled", "coral"])
    one = _small(**kw).fit(X, y, sample_domain=sd)
    two = _small(n_jobs=2, **kw).fit(X, y, sample_domain=sd)
    np.testing.assert_array_equal(
        one.cv_results_["mean_test_score"], two.cv_results_["mean_test_score"]
    )
    np.testing.assert_array_equal(one.predict(Xte), two.predict(Xte))


def test_source_with_more_classes_keeps_the_choice_to_the_source():
    """When the source names classes the labelled target lacks, a model
    learnt from the target alone cannot predict the union: reference="auto"
    makes plain pooling the reference and never chooses target-only or
    self-training without the source; an explicit reference keeps them."""
    rng = np.random.RandomState(0)
    X, y, sd, Xte, _ = _domains(k=4, shift=0.3)
    y = y.astype(object)
    fence = rng.normal(size=(40, 2)) * 0.5 + [-4, -4]
    X2, y2 = np.r_[X, fence, Xte[:30]], np.r_[y, ["fence"] * 40, [UNLABELED_STR] * 30]
    sd2 = np.r_[sd, np.ones(40, int), -np.ones(30, int)]
    clf = _small().fit(X2, y2.astype(object), sample_domain=sd2)
    assert list(clf.source_only_classes_) == ["fence"]
    r = clf.cv_results_
    free = [
        m == "target_only" or (m == "self_training" and not p["source_weight"])
        for m, p in zip(r["method"], r["params"])
    ]
    assert not np.any(r["eligible"][free])
    ref = np.flatnonzero(r["is_reference"])[0]
    assert r["method"][ref] == "pooled" and r["params"][ref]["source_weight"] is None
    assert clf.best_method_ != "target_only" and "fence" in clf.classes_
    # the same label sets: the reference is the source-free one
    same = _small().fit(
        np.r_[X, Xte[:30]],
        np.r_[y, [UNLABELED_STR] * 30].astype(object),
        sample_domain=np.r_[sd, -np.ones(30, int)],
    )
    assert len(same.source_only_classes_) == 0
    ref = np.flatnonzero(same.cv_results_["is_reference"])[0]
    assert same.cv_results_["method"][ref] == "self_training"


@pytest.mark.parametrize("method", ["align", "coral"])
def test_predict_with_rule_after_a_feature_alignment(method):
    """When the chosen candidate standardises or re-colours the features,
    predict_with_rule works like predict (its pipeline's scaler, fitted by
    hand, read as not fitted)."""
    import warnings

    from sklearn.linear_model import LogisticRegression

    rng = np.random.RandomState(0)
    y = np.r_[np.repeat(["car", "pole"], 30), np.repeat(["car", "pole"], 6)]
    X = rng.normal(size=(72, 3)) + (y == "pole")[:, None] * 2
    X[60:] += 0.5
    sd = np.r_[np.ones(60, int), -np.ones(12, int)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clf = DomainAdaptiveClassifier(
            OpenSetClassifier(LogisticRegression()), methods=[method], random_state=0
        ).fit(X, y, sample_domain=sd)
    assert clf.best_method_ == method
    labels, proba, rule = clf.predict_with_rule(X[60:])
    np.testing.assert_array_equal(labels, clf.predict(X[60:]))
    assert proba.shape == (12,) and set(rule) <= {
        "classifier",
        "min_probability",
        "novelty",
    }


@pytest.mark.parametrize("n_jobs", [0, 1.5])
def test_n_jobs_zero_is_refused_by_name(n_jobs):
    """n_jobs=0 means nothing: refused at fit naming the parameter and the
    estimator (it failed inside joblib without either)."""
    from sklearn.linear_model import LogisticRegression

    from sklearn_mls import TwoStepHierarchicalClassifier

    X, y = np.random.default_rng(0).random((20, 3)), np.array(["a", "b"] * 10)
    for est in (
        TwoStepHierarchicalClassifier(n_jobs=n_jobs),
        DomainAdaptiveClassifier(LogisticRegression(), n_jobs=n_jobs),
    ):
        with pytest.raises(
            ValueError, match=f"'n_jobs' parameter of {type(est).__name__}"
        ):
            est.fit(X, y)
