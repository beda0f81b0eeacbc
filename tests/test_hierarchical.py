"""Tests of TwoStepHierarchicalClassifier."""

import numpy as np
import pytest
import sklearn
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import LinearSVC
from sklearn.utils.estimator_checks import check_estimator

from sklearn_mls import TwoStepHierarchicalClassifier

LR = LogisticRegression


def _data(n=30, seed=0):
    """tree far away; lamp / sign / light close together (pole-like)."""
    rng = np.random.default_rng(seed)
    y = np.repeat(["tree", "lamp", "sign", "light"], n)
    centre = {
        "tree": [6, 0, 0],
        "lamp": [0, 0, 0],
        "sign": [0.6, 0.6, 0],
        "light": [0, 0.8, 0.5],
    }
    X = np.array([centre[c] for c in y], dtype=float) + rng.normal(
        scale=0.5, size=(len(y), 3)
    )
    return X, y


def _clf(**kw):
    kw.setdefault("coarse_estimator", LR())
    kw.setdefault("fine_estimator", LR())
    return TwoStepHierarchicalClassifier(**kw)


# --------------------------------------------------------------- conformance
# check_estimator on TEST_PARAMS (groups learnt) runs in tests/test_common.py
def test_check_estimator_cascade():
    # sub-estimators without predict_proba (hard cascade). Fixed groups are not
    # run through check_estimator: its data sets use different class labels,
    # and a group naming a label absent from y is an error
    check_estimator(
        TwoStepHierarchicalClassifier(
            coarse_estimator=LinearSVC(), fine_estimator=LinearSVC(), cv=3
        )
    )


@pytest.mark.parametrize(
    "groups", [{"pole": ["lamp", "sing"]}, [["lamp", "sing"]], {"g": ["tree", 7]}]
)
def test_group_naming_an_unknown_class_raises(groups):
    X, y = _data()
    bad = "sing" if "sing" in str(groups) else "7"
    with pytest.raises(ValueError, match=rf"names '?{bad}'?, which is not a class"):
        _clf(groups=groups).fit(X, y)


# --------------------------------------------------------------- behaviour
def test_predict_proba_is_product_and_consistent_with_predict():
    X, y = _data()
    clf = _clf(groups={"pole": ["lamp", "sign", "light"]}).fit(X, y)
    assert clf.coarse_classes_.tolist() == ["pole", "tree"]
    assert clf.classes_.tolist() == ["lamp", "light", "sign", "tree"]
    P = clf.predict_proba(X)
    np.testing.assert_allclose(P.sum(axis=1), 1.0)
    np.testing.assert_array_equal(clf.classes_[P.argmax(axis=1)], clf.predict(X))
    Pc = clf.coarse_estimator_.predict_proba(X)
    pole = [0, 1, 2]
    np.testing.assert_allclose(P[:, pole].sum(axis=1), Pc[:, 0])
    Pf = clf.fine_estimators_["pole"].predict_proba(X)
    np.testing.assert_allclose(P[:, pole], Pc[:, [0]] * Pf)
    np.testing.assert_allclose(P[:, 3], Pc[:, 1])
    Xt, _ = _data(seed=5)
    np.testing.assert_array_equal(
        clf.classes_[clf.predict_proba(Xt).argmax(axis=1)], clf.predict(Xt)
    )


def test_fine_step_trained_on_true_group_members_only():
    X, y = _data()
    clf = _clf(groups={"pole": ["lamp", "sign"]}).fit(X, y)
    fine = clf.fine_estimators_["pole"]
    # fine model classes are codes into classes_: lamp (0), sign (2)
    assert clf.classes_[fine.classes_].tolist() == ["lamp", "sign"]
    n_members = np.isin(y, ["lamp", "sign"]).sum()
    assert fine.coef_.shape == (1, 3)
    assert clf.groups_ == {"pole": ["lamp", "sign"]}
    # light is a pass-through class of the coarse step
    assert sorted(clf.coarse_classes_.tolist()) == ["light", "pole", "tree"]
    rec = _Recorder(name="fine_members")
    _RECORDS.clear()
    _clf(groups={"pole": ["lamp", "sign"]}, fine_estimator=rec).fit(X, y)
    (entry,) = [r for r in _RECORDS if r["name"] == "fine_members"]
    assert len(entry["y"]) == n_members
    assert sorted(set(clf.classes_[entry["y"]])) == ["lamp", "sign"]


def test_group_named_after_a_class_outside_it_raises():
    # "tree" as the name of a group of other classes would give two coarse
    # classes of one name
    X, y = _data()
    with pytest.raises(ValueError, match="named after the class 'tree'"):
        _clf(groups={"tree": ["lamp", "sign"]}).fit(X, y)


def test_groups_as_list_and_overrides():
    X, y = _data()
    over = LR(C=0.01)
    clf = _clf(
        groups=[["lamp", "sign"], ["light", "tree"]],
        fine_estimators={"lamp+sign": over},
    )
    clf.fit(X, y)
    assert set(clf.groups_) == {"lamp+sign", "light+tree"}
    assert clf.fine_estimators_["lamp+sign"].C == 0.01
    assert clf.fine_estimators_["light+tree"].C == 1.0
    assert over is not clf.fine_estimators_["lamp+sign"]
    assert not hasattr(over, "coef_")


def test_group_validation():
    X, y = _data()
    with pytest.raises(ValueError, match="'lamp' is in groups 'a' and 'b'"):
        _clf(groups={"a": ["lamp", "sign"], "b": ["lamp"]}).fit(X, y)
    with pytest.raises(ValueError, match="empty"):
        _clf(groups={"a": []}).fit(X, y)
    with pytest.raises(ValueError, match="list of fine labels"):
        _clf(groups={"a": "lamp"}).fit(X, y)
    # a label not in y is an error (test_group_naming_an_unknown_class_raises);
    # a group of one member is trivial
    clf = _clf(groups={"pole": ["lamp"]}).fit(X, y)
    assert clf.groups_ == {"pole": ["lamp"]}
    assert clf.fine_estimators_ == {}
    assert set(clf.predict(X)) <= set(clf.classes_)
    with pytest.raises(ValueError, match="at least 2 classes"):
        _clf().fit(X[:10], y[:10])


def test_one_coarse_class_and_string_or_int_labels():
    X, y = _data()
    clf = _clf(groups={"all": ["tree", "lamp", "sign", "light"]}).fit(X, y)
    assert clf.coarse_estimator_ is None
    P = clf.predict_proba(X)
    np.testing.assert_allclose(P, clf.fine_estimators_["all"].predict_proba(X))
    yi = np.unique(y, return_inverse=True)[1] + 10
    clf = _clf(groups={"pole": [10, 11, 12]}).fit(X, yi)
    assert clf.classes_.tolist() == [10, 11, 12, 13]
    assert set(clf.predict(X)) <= {10, 11, 12, 13}
    assert clf.coarse_classes_.tolist() == [13, "pole"] or set(clf.coarse_classes_) == {
        13,
        "pole",
    }


def test_learns_pole_group_from_confusion():
    X, y = _data()
    clf = _clf(random_state=0).fit(X, y)
    assert clf.confusion_.shape == (4, 4)
    assert clf.confusion_.sum() == len(y)
    (members,) = clf.groups_.values()
    assert sorted(members) == ["lamp", "light", "sign"]
    assert "tree" in clf.coarse_classes_.tolist()
    # threshold 1: nothing is ever merged (one-step)
    one = _clf(confusion_threshold=1.0, random_state=0).fit(X, y)
    assert one.groups_ == {} and one.fine_estimators_ == {}
    np.testing.assert_allclose(one.predict_proba(X).sum(axis=1), 1.0)
    # never collapses to a single coarse class
    zero = _clf(confusion_threshold=0.0, random_state=0).fit(X, y)
    assert len(zero.coarse_classes_) == 2
    # deterministic under random_state
    again = _clf(random_state=0).fit(X, y)
    np.testing.assert_array_equal(again.confusion_, clf.confusion_)


def test_learn_groups_tiny_class_warns():
    X, y = _data()
    y = y.copy()
    keep = np.r_[np.flatnonzero(y != "sign"), np.flatnonzero(y == "sign")[:1]]
    with pytest.warns(UserWarning, match="too few to cross-validate"):
        clf = _clf().fit(X[keep], y[keep])
    assert clf.groups_ == {}


def test_cascade_without_predict_proba():
    X, y = _data()
    clf = TwoStepHierarchicalClassifier(
        groups={"pole": ["lamp", "sign", "light"]},
        coarse_estimator=LinearSVC(),
        fine_estimator=LinearSVC(),
    )
    assert not hasattr(clf, "predict_proba")
    clf.fit(X, y)
    assert not hasattr(clf, "predict_proba")
    pred = clf.predict(X)
    coarse = clf.coarse_classes_[clf.coarse_estimator_.predict(X)]
    is_pole = coarse == "pole"
    np.testing.assert_array_equal(pred[~is_pole], "tree")
    fine = clf.classes_[clf.fine_estimators_["pole"].predict(X[is_pole])]
    np.testing.assert_array_equal(pred[is_pole], fine)
    assert (pred == y).mean() > 0.6


def test_default_estimators_and_cross_validation():
    X, y = _data(n=12)
    clf = TwoStepHierarchicalClassifier(
        groups={"pole": ["lamp", "sign", "light"]}, random_state=0
    )
    a = clone(clf).fit(X, y)
    assert a.coarse_estimator_.n_estimators == 100
    np.testing.assert_array_equal(
        a.predict_proba(X), clone(clf).fit(X, y).predict_proba(X)
    )
    fast = _clf(groups={"pole": ["lamp", "sign", "light"]})
    scores = cross_val_score(make_pipeline(StandardScaler(), fast), X, y, cv=3)
    assert scores.mean() > 0.5
    p1 = clone(fast).fit(X, y).predict_proba(X)
    p2 = clone(fast).set_params(n_jobs=2).fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(p1, p2)


# --------------------------------------------------------------- metadata
_RECORDS = []


class _Recorder(ClassifierMixin, BaseEstimator):
    """Logistic regression that records the metadata its fit receives."""

    def __init__(self, name="rec"):
        self.name = name

    def fit(self, X, y, sample_weight=None, sample_domain=None):
        _RECORDS.append(
            {
                "name": self.name,
                "y": np.asarray(y).copy(),
                "sample_weight": None
                if sample_weight is None
                else np.asarray(sample_weight).copy(),
                "sample_domain": None
                if sample_domain is None
                else np.asarray(sample_domain).copy(),
            }
        )
        self.lr_ = LogisticRegression().fit(X, y, sample_weight=sample_weight)
        self.classes_ = self.lr_.classes_
        return self

    def predict(self, X):
        return self.lr_.predict(X)

    def predict_proba(self, X):
        return self.lr_.predict_proba(X)


def test_sample_weight_without_routing():
    X, y = _data()
    sw = np.linspace(0.5, 2.0, len(y))
    sw_copy = sw.copy()
    _RECORDS.clear()
    _clf(
        groups={"pole": ["lamp", "sign"]},
        coarse_estimator=_Recorder("coarse"),
        fine_estimator=_Recorder("fine"),
    ).fit(X, y, sample_weight=sw)
    np.testing.assert_array_equal(sw, sw_copy)
    rec = {r["name"]: r for r in _RECORDS}
    np.testing.assert_allclose(rec["coarse"]["sample_weight"], sw)
    members = np.isin(y, ["lamp", "sign"])
    np.testing.assert_allclose(rec["fine"]["sample_weight"], sw[members])
    assert rec["coarse"]["sample_domain"] is None
    # no sample_weight given: none passed
    _RECORDS.clear()
    _clf(groups={"pole": ["lamp", "sign"]}, fine_estimator=_Recorder("fine")).fit(X, y)
    assert _RECORDS[0]["sample_weight"] is None
    with pytest.raises(ValueError, match="enable_metadata_routing=True"):
        _clf().fit(X, y, sample_domain=np.ones(len(y), dtype=int))


def test_metadata_routing_sample_weight_and_domain():
    X, y = _data()
    sw = np.linspace(0.5, 2.0, len(y))
    sd = np.where(np.arange(len(y)) % 3 == 0, 1, -1)
    sd_copy = sd.copy()
    with sklearn.config_context(enable_metadata_routing=True):
        coarse = _Recorder("coarse").set_fit_request(
            sample_weight=True, sample_domain=True
        )
        fine = _Recorder("fine").set_fit_request(
            sample_weight=False, sample_domain=True
        )
        over = _Recorder("override").set_fit_request(
            sample_weight=True, sample_domain=True
        )
        _RECORDS.clear()
        clf = TwoStepHierarchicalClassifier(
            groups={"pole": ["lamp", "sign"], "other": ["light", "tree"]},
            coarse_estimator=coarse,
            fine_estimator=fine,
            fine_estimators={"other": over},
        )
        router = clf.get_metadata_routing()
        assert "fine_estimators['other']" in str(router)
        clf.fit(X, y, sample_weight=sw, sample_domain=sd)
        rec = {r["name"]: r for r in _RECORDS}
        np.testing.assert_allclose(rec["coarse"]["sample_weight"], sw)
        np.testing.assert_array_equal(rec["coarse"]["sample_domain"], sd)
        pole = np.isin(y, ["lamp", "sign"])
        assert rec["fine"]["sample_weight"] is None
        np.testing.assert_array_equal(rec["fine"]["sample_domain"], sd[pole])
        other = ~pole
        np.testing.assert_allclose(rec["override"]["sample_weight"], sw[other])
        np.testing.assert_array_equal(rec["override"]["sample_domain"], sd[other])
        np.testing.assert_array_equal(sd, sd_copy)

        # groups learnt: the one-step model gets the coarse estimator's metadata
        _RECORDS.clear()
        TwoStepHierarchicalClassifier(
            coarse_estimator=coarse, fine_estimator=fine, cv=3, random_state=0
        ).fit(X, y, sample_domain=sd)
        coarse_calls = [r for r in _RECORDS if r["name"] == "coarse"]
        assert len(coarse_calls) == 4  # 3 folds + the final coarse fit
        assert all(r["sample_domain"] is not None for r in coarse_calls)
        assert sum(len(r["sample_domain"]) for r in coarse_calls[:3]) == 2 * len(y)

        # default sub-estimators request sample_weight
        TwoStepHierarchicalClassifier(
            groups={"pole": ["lamp", "sign"]}, random_state=0
        ).fit(X, y, sample_weight=sw)
        # an unrequested metadata raises like any sklearn router
        with pytest.raises(Exception, match="sample_domain"):
            TwoStepHierarchicalClassifier(
                groups={"pole": ["lamp", "sign"]},
                coarse_estimator=_Recorder("x"),
                fine_estimator=fine,
            ).fit(X, y, sample_domain=sd)


def test_an_override_for_no_group_is_refused_or_warned():
    X, y = _data()
    with pytest.raises(ValueError, match=r"fine_estimators names 'p_p'.*'pp'"):
        _clf(groups={"pp": ["lamp", "sign"]}, fine_estimators={"p_p": LR()}).fit(X, y)
    # learned groups: the data decide which form, so only a warning
    with pytest.warns(UserWarning, match="fine_estimators names 'p_p'"):
        _clf(fine_estimators={"p_p": LR()}, cv=3, random_state=0).fit(X, y)
    # a one-class group is kept in groups_ and needs no second step
    clf = _clf(groups={"solo": ["tree"], "pp": ["lamp", "sign"]}).fit(X, y)
    assert clf.groups_ == {"solo": ["tree"], "pp": ["lamp", "sign"]}
    assert set(clf.fine_estimators_) == {"pp"}
