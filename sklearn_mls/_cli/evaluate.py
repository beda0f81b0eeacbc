"""``sklearn-mls evaluate DATA [--source SRC]``: cross-validated per-class report.

Without ``--source``: stratified K-fold cross-validation of the chosen
features and classifier on DATA. With ``--source`` (or ``evaluate SOURCE
--target TARGET``): transfer learning with ``--method`` (default ``auto``,
:class:`~sklearn_mls.DomainAdaptiveClassifier`) — every source sample is in
every training set, only the target is folded, and only target samples are
scored (the thesis' protocol,
:class:`~sklearn_mls.model_selection.StratifiedTargetKFold`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..pipeline import TRANSFER_METHODS
from . import CLIError
from ._common import (
    Progress,
    add_file_command,
    add_training_args,
    build_model,
    build_transfer_model,
    check_classes,
    class_counts_text,
    load_labelled,
    refuse_scan_options_for_folders,
    refuse_unused_options,
)
from ._files import output_files


def add_parser(sub):
    p = add_file_command(
        sub,
        "evaluate",
        help="cross-validated per-class report (optionally with transfer)",
        description=(
            "Cross-validate a model on labelled data (a folder of object files "
            "or a classified LAS/LAZ, as for 'train') and print per-class "
            "precision, recall and F1 with macro and weighted F1, per fold and "
            "pooled, and the confusion matrix. With --source (or DATA as the "
            "source and --target), evaluate transfer learning (--method): the "
            "source data is in training (but for copies of the fold's tested "
            "segments), only the target is folded and scored."
        ),
    )
    p.add_argument("data", help="labelled target data: object folder or LAS/LAZ")
    p.add_argument(
        "--source",
        default=None,
        metavar="SRC_DATA",
        help="labelled source data (object folder or LAS/LAZ) for transfer",
    )
    p.add_argument(
        "--target",
        default=None,
        metavar="TARGET",
        help="labelled target data: then DATA is the source (as in 'train "
        "SOURCE --target TARGET'); the same as DATA=TARGET --source SOURCE",
    )
    p.add_argument(
        "--method",
        choices=TRANSFER_METHODS,
        default="auto",
        help="transfer method (as for train; tradaboost uses --n-estimators)",
    )
    p.add_argument("--n-splits", type=int, default=5, help="folds (default 5)")
    p.add_argument(
        "--n-estimators",
        type=int,
        default=None,
        help="TrAdaBoost boosting rounds (with --method tradaboost; default: "
        "those of the model train fits, 200)",
    )
    p.add_argument(
        "-o",
        "--output",
        default=None,
        help="write the report: .md (markdown), .csv (per-class table), else text",
    )
    add_training_args(p)
    p.set_defaults(func=run)
    return p


def _report_text(rep, y_true, labels, fmt, title):
    from ..metrics import confusion_matrix_report

    pooled = rep.report
    tested = rep.test_mask
    y_pred = np.asarray(list(rep.y_pred[tested])).astype(str)
    cm = confusion_matrix_report(y_true[tested], y_pred, labels=labels, fmt=fmt)
    scores = (
        f"macro F1 = {pooled.macro_f1:.3f}   weighted F1 = {pooled.weighted_f1:.3f}"
        f"   accuracy = {pooled.accuracy:.3f}"
    )
    if fmt == "markdown":
        return (
            f"# {title}\n\n## Per class (out-of-fold predictions pooled)\n\n"
            + pooled.to_string("markdown")
            + f"\n{scores}\n\n## Per fold\n\n"
            + rep.summary("markdown")
            + "\n## Confusion matrix (rows true, columns predicted)\n\n"
            + cm
        )
    return (
        f"{title}\n\n"
        + pooled.to_string("text")
        + f"\n{scores}\n\n"
        + rep.summary("text")
        + "\nconfusion matrix (rows true, columns predicted)\n"
        + cm
    )


def run(args):
    if args.n_splits < 2:
        raise CLIError(f"--n-splits must be at least 2, got {args.n_splits}")
    if args.target is not None:
        if args.source is not None:
            raise CLIError("give --target (DATA is the source) or --source, not both")
        if args.labels is not None:
            raise CLIError("--labels applies to DATA without --target")
        args = argparse.Namespace(
            **{**vars(args), "data": args.target, "source": args.data, "target": None}
        )
    refuse_scan_options_for_folders(args, {"DATA": args.data, "--source": args.source})
    refuse_unused_options(args, transfer=args.source is not None)
    if args.source is None:
        given = [
            opt
            for opt, used in (
                ("--method", args.method != "auto"),
                ("--n-estimators", args.n_estimators is not None),
            )
            if used
        ]
        if given:
            raise CLIError(
                f"{' '.join(given)}: for a transfer evaluation only (--source "
                "SOURCE or --target TARGET)"
            )
    elif args.n_estimators is not None and args.method != "tradaboost":
        raise CLIError("--n-estimators: for --method tradaboost only")
    inputs = {"DATA": args.data, "--source": args.source, "--labels": args.labels}
    with output_files({"-o": args.output}, inputs) as tmp:
        return _evaluate(args, tmp.get("-o"))


def _say_copies(prog, n_copies, rule):
    verb = "segment repeats" if n_copies == 1 else "segments repeat"
    prog.say(
        f"      {n_copies} {verb} another one point for point: identical "
        f"segments {rule}"
    )


def _copies_note(n_copies):
    return f" (identical segments grouped: {n_copies} extra copies)" if n_copies else ""


def _evaluate(args, tmp_output):
    """Cross-validate, print the report and write it to ``tmp_output``."""
    import sklearn
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    from .._segments import SegmentArray
    from ..metrics import cross_val_report
    from ..model_selection import duplicate_groups

    transfer = args.source is not None
    prog = Progress(4 if transfer else 3, args.quiet)
    prog.step(f"reading labelled target data {args.data}")
    Xt, yt, _ = load_labelled(args.data, args, prog, n_jobs=args.n_jobs)
    classes, counts = check_classes(yt, 2, "target data" if transfer else "data")
    n_splits = min(args.n_splits, int(counts.min()))
    prog.done(f": {len(Xt)} segments; {class_counts_text(classes, counts)}")
    if n_splits < args.n_splits:
        prog.say(f"      smallest class has {counts.min()} samples: {n_splits} folds")
    if transfer:
        from ..model_selection import (
            StratifiedGroupTargetKFold,
            StratifiedTargetKFold,
        )

        prog.step(f"reading labelled source data {args.source}")
        # --labels maps the files of DATA only; the source keeps its own
        source_args = argparse.Namespace(**{**vars(args), "labels": None})
        Xs, ys, _ = load_labelled(args.source, source_args, prog, n_jobs=args.n_jobs)
        check_classes(ys, 1, "source data")
        shared = sorted(set(ys) & set(classes))
        if not shared:
            raise CLIError(
                f"source and target share no class (source: {sorted(set(ys))}, "
                f"target: {classes.tolist()})"
            )
        prog.done(f": {len(Xs)} segments; shared classes {', '.join(shared)}")
        X = SegmentArray.concatenate(
            [
                SegmentArray(Xs.points[:, :3], Xs.offsets),
                SegmentArray(Xt.points[:, :3], Xt.offsets),
            ]
        )
        y = np.concatenate([ys, yt])
        sd = np.r_[np.ones(len(ys), np.int64), -np.ones(len(yt), np.int64)]
        model = build_transfer_model(args)
        if args.method == "tradaboost":
            if args.n_estimators is not None:
                model.set_params(
                    **{f"{model.steps[-1][0]}__n_estimators": args.n_estimators}
                )
            rounds = model.steps[-1][1].n_estimators
            what = f"multiclass TrAdaBoost ({rounds} rounds)"
        else:
            what = f"transfer method {args.method}"
        params = {"sample_domain": sd}
        split_params = {"sample_domain": sd}
        groups = duplicate_groups(X)
        # copies that can meet a test fold: groups holding a target segment
        # (copies within the source alone never do)
        ids, counts = np.unique(groups, return_counts=True)
        tested = np.isin(ids, groups[sd < 0])
        n_copies = int((counts[tested] - 1).sum())
        if n_copies:
            # a copy (in the source or the target) of a tested segment is
            # left out of that fold's training set
            cv = StratifiedGroupTargetKFold(
                n_splits, shuffle=True, random_state=args.random_state
            )
            split_params["groups"] = groups
            _say_copies(prog, n_copies, "are never on both sides of a fold")
        else:
            cv = StratifiedTargetKFold(
                n_splits, shuffle=True, random_state=args.random_state
            )
        title = (
            f"sklearn-mls evaluate: transfer {args.source} -> {args.data}, "
            f"{args.features} features, {what}, {n_splits} target folds"
            + _copies_note(n_copies)
        )
    else:
        X, y = Xt, yt
        model = build_model(args, classes)
        params = split_params = None
        groups = duplicate_groups(X)
        n_copies = len(X) - int(groups.max(initial=-1)) - 1
        if n_copies:
            # a copy of a training segment in the test fold inflates the score
            cv = StratifiedGroupKFold(
                n_splits, shuffle=True, random_state=args.random_state
            )
            split_params = {"groups": groups}
            _say_copies(prog, n_copies, "stay in one fold")
        else:
            cv = StratifiedKFold(n_splits, shuffle=True, random_state=args.random_state)
        title = (
            f"sklearn-mls evaluate: {args.data}, {args.features} features, "
            f"{args.classifier} classifier, {n_splits}-fold stratified CV"
            + _copies_note(n_copies)
        )
    names = " -> ".join(name for name, _ in model.steps)
    prog.step(f"{n_splits}-fold cross-validation of {names}")
    try:
        with sklearn.config_context(enable_metadata_routing=transfer or None):
            rep = cross_val_report(
                model,
                X,
                y,
                cv=cv,
                params=params,
                split_params=split_params,
                verbose=0,
            )
    except ValueError as exc:
        raise CLIError(f"evaluation failed: {exc}") from None
    prog.done()
    prog.step("report")
    # the tested classes and whatever was predicted (an 'unknown', a class of
    # the source only): every tested segment is in the confusion matrix
    labels = rep.report.labels
    print(_report_text(rep, y, labels, "text", title))
    if args.output is not None:
        path = Path(args.output)
        if path.suffix.lower() == ".csv":
            text = rep.report.to_string("csv")
        elif path.suffix.lower() == ".md":
            text = _report_text(rep, y, labels, "markdown", title)
        else:
            text = _report_text(rep, y, labels, "text", title)
        Path(tmp_output).write_text(text, encoding="utf-8", errors="surrogateescape")
        prog.say(f"      report written to {path}")
    prog.done(f" (total {prog.elapsed:.1f} s)")
    return 0
