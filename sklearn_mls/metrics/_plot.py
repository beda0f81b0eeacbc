"""Plots of the thesis' figure types (matplotlib, the ``plot`` extra).

Every function draws on ``ax`` (a new figure when ``None``) and returns the
axes; ``savefig`` of the figure writes a PNG.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "plot_accuracy_vs_vocabulary",
    "plot_confusion_matrix",
    "plot_learning_curves",
    "plot_per_class_bars",
    "plot_segments",
    "plot_weight_drift",
]


def _plt():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - optional extra
        raise ImportError(
            "plotting needs matplotlib: pip install 'sklearn-mls[plot]'"
        ) from exc
    return plt


def _axes(ax, figsize=(6, 4), projection=None):
    if ax is not None:
        return ax
    plt = _plt()
    fig = plt.figure(figsize=figsize)
    return fig.add_subplot(111, projection=projection)


def _finish_line_plot(ax, xlabel, ylabel):
    """Labels, grid and legend of a score-per-setting line plot; ``ax``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.figure.tight_layout()
    return ax


def plot_confusion_matrix(
    y_true, y_pred, *, labels=None, normalize="true", ax=None, cmap="Blues"
):
    """Confusion matrix heat map, rows true classes, columns predicted.

    Examples
    --------
    >>> from sklearn_mls.metrics import plot_confusion_matrix
    >>> ax = plot_confusion_matrix(["a", "b", "b"], ["a", "b", "a"])
    >>> ax.get_xlabel()
    'predicted'
    """
    from sklearn.metrics import confusion_matrix
    from sklearn.utils.multiclass import unique_labels

    labels = unique_labels(y_true, y_pred) if labels is None else np.asarray(labels)
    cm = confusion_matrix(y_true, y_pred, labels=labels, normalize=normalize)
    ax = _axes(ax, figsize=(1.2 + 0.6 * len(labels), 1 + 0.6 * len(labels)))
    im = ax.imshow(cm, cmap=cmap, vmin=0, vmax=1 if normalize else None)
    ax.set_xticks(
        range(len(labels)), [str(lab) for lab in labels], rotation=45, ha="right"
    )
    ax.set_yticks(range(len(labels)), [str(lab) for lab in labels])
    fmt = ".2f" if normalize else "d"
    thresh = (cm.max() if cm.size else 0) / 2
    for i in range(cm.shape[0]):
        for j in range(cm.shape[1]):
            ax.text(
                j,
                i,
                format(cm[i, j], fmt),
                ha="center",
                va="center",
                color="white" if cm[i, j] > thresh else "black",
                fontsize=8,
            )
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.figure.colorbar(im, ax=ax, fraction=0.046)
    ax.figure.tight_layout()
    return ax


def plot_per_class_bars(reports, *, metric="recall", ax=None):
    """Grouped bars of per-class recall or precision for several classifiers.

    Parameters
    ----------
    reports : dict of name -> ClassificationReport
        Bars are matched by class name; a class a report lacks has a bar of
        0 for it.
    metric : {"recall", "precision", "f1"}
    """
    if metric not in ("recall", "precision", "f1"):
        raise ValueError(f"metric must be recall, precision or f1, got {metric!r}")
    names = list(reports)
    if not names:
        raise ValueError("reports is empty: give at least one {name: report}.")
    # the classes of every report, in the first one's order then the others'
    # (an open-set model's 'unknown'); each bar is matched by its class name
    labels = []
    for name in names:
        labels += [str(lab) for lab in reports[name].labels if str(lab) not in labels]
    ax = _axes(ax, figsize=(1.5 + 0.9 * len(labels), 4))
    width = 0.8 / len(names)
    x = np.arange(len(labels))
    for k, name in enumerate(names):
        rep = reports[name]
        by_label = dict(zip(map(str, rep.labels), getattr(rep, metric)))
        values = [by_label.get(lab, 0.0) for lab in labels]
        ax.bar(x + (k - (len(names) - 1) / 2) * width, values, width, label=name)
    ax.set_xticks(x, labels, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(metric)
    ax.legend(fontsize=8)
    ax.figure.tight_layout()
    return ax


def plot_accuracy_vs_vocabulary(
    vocabulary_sizes, scores, *, ylabel="accuracy", ax=None
):
    """Accuracy (or any score) against bag-of-features vocabulary size.

    ``scores``: dict of classifier name -> sequence aligned with
    ``vocabulary_sizes``.
    """
    ax = _axes(ax)
    for name, values in scores.items():
        ax.plot(vocabulary_sizes, values, marker="o", label=name)
    return _finish_line_plot(ax, "vocabulary size (n_words)", ylabel)


def plot_learning_curves(n_labelled, scores, *, ylabel="macro F1", ax=None):
    """Score against labelled target samples per class, for several methods.

    ``scores``: dict of method -> array ``(len(n_labelled),)`` or
    ``(len(n_labelled), n_repeats)`` (mean and a band of one std are drawn).
    """
    ax = _axes(ax)
    for name, values in scores.items():
        v = np.asarray(values, dtype=float)
        mean = v.mean(axis=1) if v.ndim == 2 else v
        ax.plot(n_labelled, mean, marker="o", label=name)
        if v.ndim == 2 and v.shape[1] > 1:
            std = v.std(axis=1)
            ax.fill_between(n_labelled, mean - std, mean + std, alpha=0.2)
    return _finish_line_plot(ax, "labelled target samples per class", ylabel)


def plot_weight_drift(estimator, *, ax=None):
    """Source and target weight shares per boosting round (TrAdaBoost)."""
    ax = _axes(ax)
    src = np.asarray(estimator.source_weight_share_)
    rounds = np.arange(1, len(src) + 1)
    ax.plot(rounds, src, label="source share")
    ax.plot(rounds, 1 - src, label="target share")
    ax.set_xlabel("boosting round")
    ax.set_ylabel("share of total weight")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8)
    ax.figure.tight_layout()
    return ax


def plot_segments(
    segments,
    labels=None,
    *,
    max_segments=12,
    n_cols=4,
    max_points=3000,
    random_state=0,
    title=None,
):
    """Snapshots of segments (3-D scatter), coloured by (predicted) class.

    Returns the figure; ``fig.savefig("segments.png")`` writes a PNG.
    """
    from .._segments import check_segments

    plt = _plt()
    seg = check_segments(segments)
    n = min(len(seg), max_segments)
    labels = None if labels is None else np.asarray(labels)
    classes = [] if labels is None else sorted(set(map(str, labels[:n])))
    cmap = plt.get_cmap("tab20")
    color_of = {c: cmap(i % 20) for i, c in enumerate(classes)}
    n_rows = int(np.ceil(n / n_cols))
    fig = plt.figure(figsize=(3 * n_cols, 3 * n_rows))
    rng = np.random.default_rng(random_state)
    for i in range(n):
        p = seg[i][:, :3]
        if len(p) > max_points:
            p = p[rng.choice(len(p), max_points, replace=False)]
        ax = fig.add_subplot(n_rows, n_cols, i + 1, projection="3d")
        color = color_of.get(str(labels[i])) if labels is not None else "tab:blue"
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, color=color)
        span = (p.max(0) - p.min(0)).max() / 2 or 1.0
        mid = (p.max(0) + p.min(0)) / 2
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_zlim(mid[2] - span, mid[2] + span)
        ax.set_axis_off()
        ax.set_title(f"{i}: {labels[i]}" if labels is not None else str(i), fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
