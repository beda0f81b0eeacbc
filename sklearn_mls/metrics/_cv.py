"""Fold-wise cross-validated reports."""

from __future__ import annotations

import inspect

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import clone, is_classifier
from sklearn.model_selection import check_cv

from ..utils._progress import progress
from ..utils._sklearn import _safe_indexing
from ._report import classification_report, format_table

__all__ = ["CrossValReport", "cross_val_report"]


class CrossValReport:
    """Result of :func:`cross_val_report`.

    Attributes
    ----------
    fold_reports : list of ClassificationReport
        One per fold, on that fold's test samples.
    report : ClassificationReport
        All out-of-fold predictions pooled.
    y_pred : ndarray
        The out-of-fold prediction of each sample (NaN-free only where every
        sample was tested once; samples in no test fold keep ``None``).
    test_mask : ndarray of bool
        Samples that were in a test fold.
    """

    def __init__(self, fold_reports, report, y_pred, test_mask):
        self.fold_reports = fold_reports
        self.report = report
        self.y_pred = y_pred
        self.test_mask = test_mask

    @property
    def fold_macro_f1(self):
        return np.array([r.macro_f1 for r in self.fold_reports])

    @property
    def fold_weighted_f1(self):
        return np.array([r.weighted_f1 for r in self.fold_reports])

    @property
    def fold_accuracy(self):
        return np.array([r.accuracy for r in self.fold_reports])

    def summary(self, fmt="text"):
        """Per-fold macro/weighted F1 and accuracy, then mean and std."""
        rows = [
            [
                f"fold {i}",
                r.macro_f1,
                r.weighted_f1,
                r.accuracy,
                r.n_samples,
            ]
            for i, r in enumerate(self.fold_reports)
        ]
        for name, fn in (("mean", np.mean), ("std", np.std)):
            rows.append(
                [
                    name,
                    fn(self.fold_macro_f1),
                    fn(self.fold_weighted_f1),
                    fn(self.fold_accuracy),
                    "",
                ]
            )
        return format_table(
            rows, ["fold", "macro F1", "weighted F1", "accuracy", "n test"], fmt=fmt
        )

    def __str__(self):
        return self.report.to_string() + "\n" + self.summary()


def _fit_predict(estimator, X, y, train, test, params):
    est = clone(estimator)
    fit_params = {k: _safe_indexing(v, train) for k, v in params.items()}
    est.fit(_safe_indexing(X, train), _safe_indexing(y, train), **fit_params)
    return est.predict(_safe_indexing(X, test))


def cross_val_report(
    estimator,
    X,
    y,
    *,
    cv=5,
    params=None,
    split_params=None,
    labels=None,
    n_jobs=None,
    verbose=0,
):
    """Cross-validate ``estimator`` and report per fold and pooled.

    Parameters
    ----------
    estimator : classifier
    X : array-like or SegmentArray
    y : array-like of shape (n_samples,)
    cv : int, splitter or iterable, default=5
        As in scikit-learn (stratified K-fold for an int and a classifier);
        domain-aware splitters from :mod:`sklearn_mls.model_selection` work
        with ``split_params={"sample_domain": sd}``.
    params : dict, default=None
        Per-sample fit parameters (e.g. ``sample_domain``, ``sample_weight``),
        indexed per fold and passed to ``fit``.
    split_params : dict, default=None
        Passed to ``cv.split`` (e.g. ``sample_domain``).
    labels : array-like, default=None
        Classes to report, in order (the confusion matrix has these rows and
        columns only). ``None``: the classes of the tested samples and every
        predicted label, so that an open-set model's ``unknown`` and a class
        only the training folds hold have their row and column.
    n_jobs : int, default=None
        Folds in parallel through joblib.
    verbose : int, default=0
        Show a progress bar over the folds.

    Returns
    -------
    CrossValReport

    Examples
    --------
    >>> from sklearn.datasets import load_iris
    >>> from sklearn.tree import DecisionTreeClassifier
    >>> from sklearn_mls.metrics import cross_val_report
    >>> X, y = load_iris(return_X_y=True)
    >>> rep = cross_val_report(DecisionTreeClassifier(random_state=0), X, y, cv=3)
    >>> len(rep.fold_reports), rep.report.accuracy > 0.9
    (3, True)
    """
    y = np.asarray(y)
    params = dict(params or {})
    split_params = dict(split_params or {})
    cv = check_cv(cv, y, classifier=is_classifier(estimator))
    sig = inspect.signature(cv.split).parameters
    unknown = set(split_params) - set(sig)
    if unknown:
        raise ValueError(f"cv.split does not accept {sorted(unknown)}")
    splits = list(cv.split(X, y, **split_params))
    preds = Parallel(n_jobs=n_jobs)(
        delayed(_fit_predict)(estimator, X, y, train, test, params)
        for train, test in progress(splits, verbose=verbose, desc="folds", unit="fold")
    )
    y_pred = np.empty(len(y), dtype=object)
    test_mask = np.zeros(len(y), dtype=bool)
    for (_, test), pred in zip(splits, preds):
        y_pred[test] = pred
        test_mask[test] = True
    # every fold's predictions pooled (a sample tested in several folds, as
    # with repeated or shuffled splits, counts each time); they keep their
    # own type: cast to ``y``'s, a '<U4' of "car" / "pole" would cut
    # "unknown" to "unkn"
    tested = [y[test] for _, test in splits]
    preds = [np.asarray(list(pred)) for pred in preds]
    pooled_true = np.concatenate(tested) if tested else y[:0]
    pooled_pred = np.asarray([p for pred in preds for p in pred])
    if labels is None:
        labels = _tested_labels(pooled_true, pooled_pred)
        if labels is None:  # numbers and strings: reported as text
            tested = [t.astype(str) for t in tested]
            preds = [p.astype(str) for p in preds]
            pooled_true, pooled_pred = pooled_true.astype(str), pooled_pred.astype(str)
            labels = _tested_labels(pooled_true, pooled_pred)
    folds = [
        classification_report(t, pred, labels=labels) for t, pred in zip(tested, preds)
    ]
    pooled = classification_report(pooled_true, pooled_pred, labels=labels)
    return CrossValReport(folds, pooled, y_pred, test_mask)


def _tested_labels(y_true, y_pred):
    """The classes of the tested samples and every predicted label (an
    ``unknown`` of an open-set model, a class only the training folds
    have), sorted; ``None`` when the two kinds do not sort together (numbers
    and strings: the caller reports them as text)."""
    from sklearn.utils.multiclass import unique_labels

    try:
        return unique_labels(y_true, y_pred)
    except (TypeError, ValueError):
        return None
