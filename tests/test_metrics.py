"""Reports: per-class precision/recall/F1, macro/weighted F1, fold-wise CV."""

import numpy as np
import pytest
from sklearn.datasets import make_classification
from sklearn.metrics import f1_score, precision_score, recall_score
from sklearn.model_selection import StratifiedKFold
from sklearn.tree import DecisionTreeClassifier

from sklearn_mls.metrics import (
    classification_report,
    confusion_matrix_report,
    cross_val_report,
    format_table,
)


def _labels():
    rng = np.random.default_rng(0)
    y = rng.choice(["car", "tree", "pole", "sign"], 200, p=[0.5, 0.3, 0.15, 0.05])
    pred = np.where(rng.random(200) < 0.7, y, rng.choice(["car", "tree", "pole"], 200))
    return y, pred


def test_report_matches_sklearn():
    y, pred = _labels()
    rep = classification_report(y, pred)
    labels = list(rep.labels)
    np.testing.assert_allclose(
        rep.precision,
        precision_score(y, pred, labels=labels, average=None, zero_division=0),
    )
    np.testing.assert_allclose(
        rep.recall, recall_score(y, pred, labels=labels, average=None)
    )
    assert rep.macro_f1 == pytest.approx(f1_score(y, pred, average="macro"))
    assert rep.weighted_f1 == pytest.approx(f1_score(y, pred, average="weighted"))
    assert rep.correct.sum() == (y == pred).sum()
    assert rep.accuracy == pytest.approx((y == pred).mean())


def test_report_renderings():
    y, pred = _labels()
    rep = classification_report(y, pred, labels=["car", "pole", "sign", "tree"])
    text, md, csv = rep.to_string(), rep.to_string("markdown"), rep.to_string("csv")
    assert "macro avg" in text and "weighted avg" in text
    assert md.splitlines()[1].startswith("|:")
    assert csv.splitlines()[0] == "class,precision,recall,f1,support,correct"
    assert len(csv.splitlines()) == 1 + 4 + 3
    d = rep.to_dict()
    assert d["car"]["support"] == (y == "car").sum()
    assert d["macro avg"]["f1"] == pytest.approx(rep.macro_f1)
    df = rep.to_frame()
    assert df.loc["car", "support"] == (y == "car").sum()
    cm = confusion_matrix_report(y, pred, fmt="csv")
    assert cm.splitlines()[0].startswith("true \\ pred")
    with pytest.raises(ValueError, match="fmt"):
        format_table([[1]], ["a"], fmt="html")


def test_report_save(tmp_path):
    y, pred = _labels()
    rep = classification_report(y, pred)
    rep.save(tmp_path / "r.csv")
    rep.save(tmp_path / "r.md")
    assert (tmp_path / "r.csv").read_text().startswith("class,")
    assert (tmp_path / "r.md").read_text().startswith("| class")


def test_cross_val_report_is_fold_wise():
    X, y = make_classification(120, 6, n_informative=4, n_classes=3, random_state=0)
    cv = StratifiedKFold(4, shuffle=True, random_state=0)
    rep = cross_val_report(DecisionTreeClassifier(random_state=0), X, y, cv=cv)
    assert len(rep.fold_reports) == 4
    assert rep.test_mask.all()
    assert all(r.support.sum() == 30 for r in rep.fold_reports)
    pooled = (rep.y_pred.astype(int) == y).mean()
    assert rep.report.accuracy == pytest.approx(pooled)
    assert "mean" in rep.summary() and rep.fold_macro_f1.shape == (4,)
    with pytest.raises(ValueError, match="does not accept"):
        cross_val_report(DecisionTreeClassifier(), X, y, cv=cv, split_params={"x": 1})


def test_cross_val_report_pools_labels_longer_than_the_classes():
    # "unknown" from an open-set model beside '<U4' classes: the pooled
    # report counts it as the fold reports do (it used to be cut to "unkn")
    from sklearn.dummy import DummyClassifier

    class Unsure(DummyClassifier):
        def predict(self, X):
            return np.where(X[:, 0] > 0, "unknown", super().predict(X))

    X, y = make_classification(60, 4, n_classes=2, random_state=0)
    y = np.where(y == 1, "car", "pole")
    assert y.dtype == np.dtype("<U4")
    cv = StratifiedKFold(3, shuffle=True, random_state=0)
    labels = ["car", "pole", "unknown"]
    rep = cross_val_report(Unsure(), X, y, cv=cv, labels=labels)
    n_unknown = int((X[:, 0] > 0).sum())
    assert n_unknown > 0
    assert (rep.y_pred == "unknown").sum() == n_unknown
    folds = sum(r.confusion[:, labels.index("unknown")].sum() for r in rep.fold_reports)
    assert folds == n_unknown
    assert rep.report.confusion[:, labels.index("unknown")].sum() == n_unknown


def test_plots_write_pngs(tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    from types import SimpleNamespace

    import matplotlib.pyplot as plt

    from sklearn_mls.metrics import (
        plot_accuracy_vs_vocabulary,
        plot_confusion_matrix,
        plot_learning_curves,
        plot_per_class_bars,
        plot_segments,
        plot_weight_drift,
    )
    from sklearn_mls.utils.estimator_checks import make_check_segments

    y, pred = _labels()
    reps = {"svm": classification_report(y, pred), "rf": classification_report(y, y)}
    axes = [
        plot_confusion_matrix(y, pred),
        plot_per_class_bars(reps, metric="precision"),
        plot_accuracy_vs_vocabulary([15, 30, 50], {"svm": [0.7, 0.8, 0.82]}),
        plot_learning_curves(
            [5, 10, 20], {"tr": np.random.default_rng(0).random((3, 4))}
        ),
        plot_weight_drift(SimpleNamespace(source_weight_share_=[0.5, 0.4, 0.3])),
    ]
    assert axes[1].get_ylabel() == "precision"
    assert len(axes[0].texts) == 16
    X, labels = make_check_segments(2)
    fig = plot_segments(X, labels)
    assert len(fig.axes) == 6
    for i, ax in enumerate(axes):
        ax.figure.savefig(tmp_path / f"p{i}.png")
    fig.savefig(tmp_path / "seg.png")
    assert all(p.stat().st_size > 1000 for p in tmp_path.glob("*.png"))
    with pytest.raises(ValueError, match="metric"):
        plot_per_class_bars(reps, metric="auc")
    plt.close("all")


def test_per_class_bars_are_matched_by_class():
    """Each report's bars sit at its own classes (a report built with other
    label order drew car's recall at tree); a class one report lacks (an
    open-set 'unknown') gets a bar of 0 instead of a crash."""
    import matplotlib.pyplot as plt

    from sklearn_mls.metrics import plot_per_class_bars

    yt = ["car", "car", "tree", "tree"]
    a = classification_report(yt, ["car", "car", "car", "car"])
    b = classification_report(yt, ["car", "car", "car", "car"], labels=["tree", "car"])
    c = classification_report(yt, ["car", "unknown", "tree", "tree"])
    ax = plot_per_class_bars({"a": a, "b": b, "c": c}, metric="recall")
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks == ["car", "tree", "unknown"]
    heights = [[p.get_height() for p in bars] for bars in ax.containers]
    assert heights[0] == [1.0, 0.0, 0.0] and heights[1] == [1.0, 0.0, 0.0]
    assert heights[2] == [0.5, 1.0, 0.0]
    plt.close("all")


def test_report_keeps_fractional_sample_weights():
    """Weighted support and correct counts are sums of weights, not rounded
    down: with every weight 0.5 the accuracy is scikit-learn's 2/3, not 0."""
    from sklearn.metrics import accuracy_score

    yt = np.array(["car", "car", "tree", "tree", "pole", "pole"])
    yp = np.array(["car", "pole", "tree", "car", "pole", "pole"])
    for w in (np.full(6, 0.5), np.array([1, 2.5, 1, 1, 3.7, 1])):
        rep = classification_report(yt, yp, sample_weight=w)
        assert rep.accuracy == pytest.approx(accuracy_score(yt, yp, sample_weight=w))
        assert rep.weighted_f1 == pytest.approx(
            f1_score(yt, yp, average="weighted", sample_weight=w)
        )
        assert rep.support.sum() == pytest.approx(w.sum())
        assert rep.to_dict()["car"]["support"] == pytest.approx(w[:2].sum())
    rep = classification_report(yt, yp, sample_weight=np.full(6, 2.0))
    assert rep.support.dtype.kind == "i" and rep.to_dict()["car"]["support"] == 4


def test_report_macro_average_is_over_true_classes():
    """A class that is only predicted (an open-set 'unknown') has its row but
    stays out of the macro average, as the docstring says; scikit-learn's
    macro average over the true classes' labels is the same number."""
    yt = np.array(["car", "car", "tree", "tree"])
    yp = np.array(["car", "unknown", "tree", "tree"])
    rep = classification_report(yt, yp)
    assert list(rep.labels) == ["car", "tree", "unknown"]
    assert rep.macro_f1 == pytest.approx(
        f1_score(yt, yp, labels=["car", "tree"], average="macro")
    )
    assert rep.macro_f1 > f1_score(yt, yp, average="macro")


def test_cross_val_report_pools_every_fold_of_repeated_splits():
    from sklearn.metrics import accuracy_score
    from sklearn.model_selection import RepeatedStratifiedKFold

    X, y = make_classification(30, 4, random_state=0)
    cv = RepeatedStratifiedKFold(n_splits=3, n_repeats=2, random_state=0)
    rep = cross_val_report(DecisionTreeClassifier(random_state=0), X, y, cv=cv)
    truth, pred = [], []
    for train, test in cv.split(X, y):
        clf = DecisionTreeClassifier(random_state=0).fit(X[train], y[train])
        truth.append(y[test])
        pred.append(clf.predict(X[test]))
    assert rep.report.support.sum() == 60 == rep.report.n_samples
    assert rep.report.accuracy == pytest.approx(
        accuracy_score(np.concatenate(truth), np.concatenate(pred))
    )


def test_accuracy_is_over_every_sample_when_labels_leave_classes_out():
    from sklearn.metrics import accuracy_score

    yt = ["a", "a", "b", "c", "c", "c"]
    yp = ["a", "b", "b", "a", "a", "a"]
    rep = classification_report(yt, yp, labels=["a", "b"])
    assert rep.accuracy == pytest.approx(accuracy_score(yt, yp))
    assert rep.rows()[-1][4:] == [6, 2]
    w = [1.0, 2.0, 1.0, 1.0, 1.0, 3.0]
    rep = classification_report(yt, yp, labels=["a", "b"], sample_weight=w)
    assert rep.accuracy == pytest.approx(accuracy_score(yt, yp, sample_weight=w))


def test_cross_val_report_of_number_classes_with_a_text_unknown():
    from sklearn.dummy import DummyClassifier

    class Unsure(DummyClassifier):
        def predict(self, X):
            return np.where(X[:, 0] > 0, "unknown", super().predict(X).astype(object))

    X, y = make_classification(30, 4, random_state=0)
    rep = cross_val_report(Unsure(strategy="most_frequent"), X, y, cv=3)
    assert rep.report.labels.tolist() == ["0", "1", "unknown"]
    assert rep.report.n_samples == 30


def test_per_class_bars_refuse_no_report():
    from sklearn_mls.metrics import plot_per_class_bars

    with pytest.raises(ValueError, match="reports is empty"):
        plot_per_class_bars({})
