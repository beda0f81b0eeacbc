"""Per-class reports as the field reports them (precision, recall, F1, support)."""

from __future__ import annotations

import io

import numpy as np
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support
from sklearn.utils.multiclass import unique_labels

__all__ = [
    "ClassificationReport",
    "classification_report",
    "confusion_matrix_report",
    "format_table",
]


def format_table(rows, columns, fmt="text", floatfmt=".3f"):
    """Render ``rows`` (list of sequences) under ``columns`` as text/markdown/csv."""
    if fmt not in ("text", "markdown", "csv"):
        raise ValueError(f"fmt must be 'text', 'markdown' or 'csv', got {fmt!r}")

    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "" if np.isnan(v) else format(float(v), floatfmt)
        return str(v)

    cells = [[cell(v) for v in r] for r in rows]
    header = [str(c) for c in columns]
    if fmt == "csv":
        buf = io.StringIO()
        import csv

        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        w.writerows(cells)
        return buf.getvalue()
    widths = [
        max(len(h), *(len(r[j]) for r in cells)) if cells else len(h)
        for j, h in enumerate(header)
    ]
    if fmt == "markdown":
        line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |"
        sep = (
            "|"
            + "|".join(
                (":" + "-" * (w + 1)) if j == 0 else ("-" * (w + 1) + ":")
                for j, w in enumerate(widths)
            )
            + "|"
        )
        body = [
            "| "
            + " | ".join(
                c.ljust(w) if j == 0 else c.rjust(w)
                for j, (c, w) in enumerate(zip(r, widths))
            )
            + " |"
            for r in cells
        ]
        return "\n".join([line, sep, *body]) + "\n"
    line = "  ".join(
        h.ljust(w) if j == 0 else h.rjust(w)
        for j, (h, w) in enumerate(zip(header, widths))
    )
    body = [
        "  ".join(
            c.ljust(w) if j == 0 else c.rjust(w)
            for j, (c, w) in enumerate(zip(r, widths))
        )
        for r in cells
    ]
    return "\n".join([line, "-" * len(line), *body]) + "\n"


def _counts(values):
    """Per-class counts as integers, or as floats when they are sums of
    sample weights that are not whole."""
    values = np.asarray(values)
    if values.dtype.kind == "f" and not np.all(values == np.round(values)):
        return values.astype(float)
    return values.astype(int)


def _count(value):
    """A count for a table or a dict: ``int`` when whole, else ``float``."""
    return int(value) if float(value).is_integer() else float(value)


class ClassificationReport:
    """Per-class precision/recall/F1/support plus macro and weighted averages.

    Attributes
    ----------
    labels : ndarray
        Class labels, in row order.
    precision, recall, f1, support, correct : ndarray of shape (n_classes,)
        ``correct`` counts the correctly recognised samples per class (the
        thesis' tables). ``support`` and ``correct`` are integers, or the
        sums of the sample weights (floats) when weights are not whole.
    macro_f1, weighted_f1, accuracy : float
        The macro averages are taken over the classes with true samples
        (``support > 0``): a class that is only predicted, such as the
        ``unknown`` of an open-set model, has a row of zeros but does not
        enter the average (its errors already lower the recall of the
        classes it took samples from), and a class named in ``labels`` that
        the data lacks does not either. :func:`sklearn.metrics.f1_score`
        with ``average="macro"`` averages over every label instead; both
        agree when every predicted class has true samples.
    confusion : ndarray of shape (n_classes, n_classes)
        Rows are true classes, columns predicted classes.
    n_samples, n_correct : int or float
        The samples reported on and those predicted right (weight sums with
        weights). ``accuracy`` is their ratio: over every sample, also those
        of classes left out of ``labels`` (scikit-learn's
        :func:`~sklearn.metrics.accuracy_score`).
    """

    def __init__(
        self,
        labels,
        precision,
        recall,
        f1,
        support,
        confusion,
        n_samples=None,
        n_correct=None,
    ):
        self.labels = np.asarray(labels)
        self.precision = np.asarray(precision, dtype=float)
        self.recall = np.asarray(recall, dtype=float)
        self.f1 = np.asarray(f1, dtype=float)
        self.support = _counts(support)
        self.confusion = np.asarray(confusion)
        self.correct = _counts(np.diag(self.confusion))
        total = self.support.sum()
        present = self.support > 0
        self.macro_precision = (
            float(self.precision[present].mean()) if present.any() else 0.0
        )
        self.macro_recall = float(self.recall[present].mean()) if present.any() else 0.0
        self.macro_f1 = float(self.f1[present].mean()) if present.any() else 0.0
        w = self.support / total if total else np.zeros_like(self.f1)
        self.weighted_precision = float(np.sum(w * self.precision))
        self.weighted_recall = float(np.sum(w * self.recall))
        self.weighted_f1 = float(np.sum(w * self.f1))
        self.n_samples = _count(total if n_samples is None else n_samples)
        self.n_correct = _count(self.correct.sum() if n_correct is None else n_correct)
        self.accuracy = (
            float(self.n_correct / self.n_samples) if self.n_samples else 0.0
        )

    _COLUMNS = ("class", "precision", "recall", "f1", "support", "correct")

    def _per_class(self):
        """``(label, precision, recall, f1, support, correct)`` of each class."""
        return zip(
            self.labels,
            self.precision,
            self.recall,
            self.f1,
            self.support,
            self.correct,
        )

    def rows(self):
        """Table rows: one per class, then macro avg, weighted avg and accuracy."""
        out = [
            [str(c), p, r, f, _count(s), _count(k)]
            for c, p, r, f, s, k in self._per_class()
        ]
        n = _count(self.support.sum())
        out.append(
            ["macro avg", self.macro_precision, self.macro_recall, self.macro_f1, n, ""]
        )
        out.append(
            [
                "weighted avg",
                self.weighted_precision,
                self.weighted_recall,
                self.weighted_f1,
                n,
                "",
            ]
        )
        out.append(
            ["accuracy", np.nan, np.nan, self.accuracy, self.n_samples, self.n_correct]
        )
        return out

    def to_dict(self):
        """Plain nested dict ``{class: {precision, recall, f1, ...}, ...}``."""
        d = {
            str(c): {
                "precision": float(p),
                "recall": float(r),
                "f1": float(f),
                "support": _count(s),
                "correct": _count(k),
            }
            for c, p, r, f, s, k in self._per_class()
        }
        d["macro avg"] = {
            "precision": self.macro_precision,
            "recall": self.macro_recall,
            "f1": self.macro_f1,
        }
        d["weighted avg"] = {
            "precision": self.weighted_precision,
            "recall": self.weighted_recall,
            "f1": self.weighted_f1,
        }
        d["accuracy"] = self.accuracy
        return d

    def to_frame(self):
        """A pandas DataFrame indexed by class (pandas must be installed)."""
        import pandas as pd

        rows = self.rows()
        df = pd.DataFrame(
            [r[1:] for r in rows],
            index=[r[0] for r in rows],
            columns=list(self._COLUMNS[1:]),
        )
        df.index.name = "class"
        return df

    def to_string(self, fmt="text"):
        """The report as ``"text"``, ``"markdown"`` or ``"csv"``."""
        return format_table(self.rows(), self._COLUMNS, fmt=fmt)

    def __str__(self):
        return self.to_string("text")

    def __repr__(self):
        return (
            f"ClassificationReport(n_classes={len(self.labels)}, "
            f"macro_f1={self.macro_f1:.3f}, weighted_f1={self.weighted_f1:.3f})"
        )

    def save(self, path):
        """Write to ``path``: ``.csv``, ``.md`` or anything else as text."""
        path = str(path)
        fmt = (
            "csv"
            if path.endswith(".csv")
            else "markdown"
            if path.endswith(".md")
            else "text"
        )
        with open(path, "w", encoding="utf-8", errors="surrogateescape") as fh:
            fh.write(self.to_string(fmt))


def classification_report(y_true, y_pred, *, labels=None, sample_weight=None):
    """Per-class precision, recall, F1, support and correct counts.

    Unlike :func:`sklearn.metrics.classification_report` it returns an object
    that renders as text, markdown or CSV, converts to a dict or a DataFrame,
    and keeps the confusion matrix and correctly-recognised counts.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_samples,)
    labels : array-like, default=None
        Classes to report, in order; default: all labels present.
    sample_weight : array-like, default=None

    Returns
    -------
    ClassificationReport

    Examples
    --------
    >>> from sklearn_mls.metrics import classification_report
    >>> rep = classification_report(["car", "tree", "tree"], ["car", "tree", "car"])
    >>> round(rep.macro_f1, 3), rep.correct.tolist()
    (0.667, [1, 1])
    """
    y_true = np.asarray(y_true)
    y_pred = np.asarray(y_pred)
    if labels is None:
        labels = unique_labels(y_true, y_pred)
    labels = np.asarray(labels)
    p, r, f, s = precision_recall_fscore_support(
        y_true, y_pred, labels=labels, sample_weight=sample_weight, zero_division=0
    )
    cm = confusion_matrix(y_true, y_pred, labels=labels, sample_weight=sample_weight)
    w = np.ones(len(y_true)) if sample_weight is None else np.asarray(sample_weight)
    right = np.asarray(y_true == y_pred, dtype=bool)
    if right.shape != (len(y_true),):  # kinds numpy does not compare
        right = np.array([a == b for a, b in zip(y_true, y_pred)], dtype=bool)
    return ClassificationReport(
        labels, p, r, f, s, cm, n_samples=w.sum(), n_correct=w[right].sum()
    )


def confusion_matrix_report(y_true, y_pred, *, labels=None, normalize=None, fmt="text"):
    """The confusion matrix as a table (rows true, columns predicted).

    ``normalize`` as in :func:`sklearn.metrics.confusion_matrix`.
    """
    y_true = np.asarray(y_true)
    y_pred = np.asarray(y_pred)
    if labels is None:
        labels = unique_labels(y_true, y_pred)
    cm = confusion_matrix(y_true, y_pred, labels=labels, normalize=normalize)
    rows = [[str(lab), *row] for lab, row in zip(labels, cm)]
    return format_table(
        rows,
        ["true \\ pred", *map(str, labels)],
        fmt=fmt,
        floatfmt=".2f" if normalize else ".0f",
    )
