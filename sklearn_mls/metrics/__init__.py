"""Reporting as the field reports it: per-class precision/recall/F1, macro and
weighted F1, confusion matrices, fold-wise cross-validation, and plots
(matplotlib, the ``plot`` extra)."""

from importlib import import_module

from ._cv import CrossValReport, cross_val_report
from ._report import (
    ClassificationReport,
    classification_report,
    confusion_matrix_report,
    format_table,
)

# plotting functions (matplotlib) load on first access
_LAZY = {
    name: "._plot"
    for name in (
        "plot_accuracy_vs_vocabulary",
        "plot_confusion_matrix",
        "plot_learning_curves",
        "plot_per_class_bars",
        "plot_segments",
        "plot_weight_drift",
    )
}

__all__ = [
    "ClassificationReport",
    "CrossValReport",
    "classification_report",
    "confusion_matrix_report",
    "cross_val_report",
    "format_table",
    *sorted(_LAZY),
]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
