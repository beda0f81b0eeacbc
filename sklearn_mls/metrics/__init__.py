"""Reporting as the field reports it: per-class precision/recall/F1, macro and
weighted F1, confusion matrices, fold-wise cross-validation, and plots
(matplotlib, the ``plot`` extra)."""

from . import _plot
from ._cv import CrossValReport, cross_val_report

# the plotting functions; matplotlib itself loads when a plot is drawn
from ._plot import *  # noqa: F403
from ._report import (
    ClassificationReport,
    classification_report,
    confusion_matrix_report,
    format_table,
)

__all__ = [
    "ClassificationReport",
    "CrossValReport",
    "classification_report",
    "confusion_matrix_report",
    "cross_val_report",
    "format_table",
    *_plot.__all__,
]
