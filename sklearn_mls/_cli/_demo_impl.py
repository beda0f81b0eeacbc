"""The work behind ``sklearn-mls demo``: the default model end to end.

Simulate labelled Lynx-like street objects (the thesis' five classes), describe
each object with the default features of ``sklearn-mls train``
(:class:`~sklearn_mls.SegmentFeatures`), classify them with the default
classifier (:func:`sklearn_mls.pipeline.make_segment_classifier`) in 5-fold
stratified cross-validation, and print the per-class report with macro and
weighted F1.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from . import CLIError
from ._files import check_output_args, output_files

__all__ = [
    "DEMO_CLASSES",
    "POLE_GROUP",
    "VEHICLE_KINDS",
    "run_demo",
    "simulate_thesis_classes",
]

#: The thesis' classes (its Chapter 3 experiment).
DEMO_CLASSES = ("tree", "lamp_post", "traffic_sign", "vehicle", "street_light")
#: Simulator classes merged into ``vehicle``.
VEHICLE_KINDS = ("car", "van", "ute", "4wd", "truck", "bus")
#: The pole-like group of the two-step classifier.
POLE_GROUP = {"pole-like": ["lamp_post", "traffic_sign", "street_light"]}

_DEFAULT_N = 24


def _say(msg, stream=None):
    print(msg, file=stream or sys.stdout, flush=True)


def simulate_thesis_classes(counts, *, sensor="lynx", random_state=0, verbose=0):
    """Simulated objects of the thesis' classes, vehicles merged.

    Parameters
    ----------
    counts : dict of {str: int}
        Objects per class of :data:`DEMO_CLASSES`; the ``vehicle`` count is
        split as evenly as possible over :data:`VEHICLE_KINDS`.
    sensor, random_state, verbose
        As in :func:`sklearn_mls.datasets.make_street_objects`.

    Returns
    -------
    X : SegmentArray
    y : ndarray of str
    """
    from ..datasets import make_street_objects

    sim = {}
    for label, n in counts.items():
        if label == "vehicle":
            share = np.full(len(VEHICLE_KINDS), n // len(VEHICLE_KINDS))
            share[: n % len(VEHICLE_KINDS)] += 1
            sim.update({k: int(s) for k, s in zip(VEHICLE_KINDS, share) if s})
        else:
            sim[label] = int(n)
    X, y = make_street_objects(
        sim, sensor=sensor, random_state=random_state, verbose=verbose
    )
    y = np.asarray(y, dtype=object)
    y[np.isin(y, VEHICLE_KINDS)] = "vehicle"
    return X, y.astype(str)


def run_demo(
    n_per_class=None, random_state=0, n_jobs=None, output=None, *, stream=None
):
    """Run the demo and return its :class:`~sklearn_mls.metrics.CrossValReport`.

    Parameters
    ----------
    n_per_class : int, default=None
        Objects per class (``None``: 24); at least 2. Fewer than 5 reduce the
        number of folds to ``n_per_class``.
    random_state : int, default=0
        Seeds the simulation, the folds and every estimator.
    n_jobs : int, default=None
        Parallel jobs of the feature extraction and of the random forest.
    output : str or path-like, default=None
        Write the report: ``.csv`` (the per-class table), ``.md`` (markdown
        tables: per class, per fold, confusion matrix), else plain text.
    stream : file-like, default=None
        Where progress lines go (standard output).
    """
    from sklearn.model_selection import StratifiedKFold
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from ..metrics import confusion_matrix_report, cross_val_report
    from ..pipeline import make_classifier, make_feature_steps

    n = _DEFAULT_N if n_per_class is None else int(n_per_class)
    if n < 2:
        raise CLIError(f"--n-per-class must be at least 2, got {n}.")
    if output is not None:
        out_dir = os.path.dirname(os.path.abspath(os.fspath(output)))
        if not os.path.isdir(out_dir):
            raise CLIError(f"cannot write {output}: folder {out_dir} does not exist.")
        check_output_args({"-o": output})  # never a folder or another's scan
    n_splits = min(5, n)
    t_all = time.perf_counter()

    def stage(k, text):
        _say(f"[{k}/4] {text} ...", stream)
        return time.perf_counter()

    def done(t0, extra=""):
        _say(f"      done in {time.perf_counter() - t0:.1f} s{extra}", stream)

    t0 = stage(
        1, f"simulating {n} Lynx-like objects per class ({', '.join(DEMO_CLASSES)})"
    )
    X, y = simulate_thesis_classes(
        dict.fromkeys(DEMO_CLASSES, n), random_state=random_state, verbose=1
    )
    done(t0, f": {len(X)} objects, {X.n_points:,} points")

    # the default features of `sklearn-mls train` (global parts: nothing is
    # learnt from the labels, so the features are computed once for all folds)
    (features,) = make_feature_steps("auto", random_state=random_state, n_jobs=n_jobs)
    what = "SegmentFeatures (global shape)"
    t0 = stage(2, f"describing every object: {what}")
    F = features.fit_transform(X)
    done(t0, f": {F.shape[1]} features per object")

    clf = make_classifier("auto", random_state=random_state, n_jobs=n_jobs)
    name = "random forest (the default classifier)"
    pipe = make_pipeline(StandardScaler(), clf)
    t0 = stage(3, f"{n_splits}-fold cross-validation of {name}")
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=random_state)
    labels = np.asarray(DEMO_CLASSES)
    report = cross_val_report(pipe, F, y, cv=cv, labels=labels, verbose=1)
    pooled = report.report
    y_pred = report.y_pred.astype(str)
    done(t0)

    t0 = stage(4, "report (out-of-fold predictions of all folds pooled)")
    _say("", stream)
    _say(pooled.to_string("text"), stream)
    _say(
        f"macro F1 = {pooled.macro_f1:.3f}   weighted F1 = {pooled.weighted_f1:.3f}   "
        f"accuracy = {pooled.accuracy:.3f}",
        stream,
    )
    _say("", stream)
    _say(report.summary("text"), stream)
    _say(confusion_matrix_report(y, y_pred, labels=labels), stream)
    if output is not None:
        path = os.fspath(output)
        suffix = os.path.splitext(path)[1].lower()
        if suffix == ".csv":
            text = pooled.to_string("csv")
        elif suffix == ".md":
            text = (
                f"# sklearn-mls demo: {n} simulated Lynx-like objects per class, "
                f"{what}, {name}, {n_splits}-fold CV\n\n"
                "## Per class (pooled out-of-fold predictions)\n\n"
                + pooled.to_string("markdown")
                + f"\nmacro F1 = {pooled.macro_f1:.3f}, weighted F1 = "
                f"{pooled.weighted_f1:.3f}, accuracy = {pooled.accuracy:.3f}\n\n"
                "## Per fold\n\n"
                + report.summary("markdown")
                + "\n## Confusion matrix (rows true, columns predicted)\n\n"
                + confusion_matrix_report(y, y_pred, labels=labels, fmt="markdown")
            )
        else:
            text = pooled.to_string("text") + "\n" + report.summary("text")
        # written beside the final file, moved into place when complete
        with (
            output_files({"-o": path}) as tmp,
            open(tmp["-o"], "w", encoding="utf-8") as fh,
        ):
            fh.write(text)
        _say(f"report written to {path}", stream)
    done(t0, f" (total {time.perf_counter() - t_all:.1f} s)")
    return report
