"""``sklearn-mls train DATA -o MODEL``: fit a segment classifier, save it.

DATA is a folder of labelled object files (one sub-folder per class, or
``--labels MAP.csv`` with ``file,label`` rows) or a LAS/LAZ scan whose points
carry classes: the scan is segmented (ground filter + connected components)
and each segment takes the majority class of its points; segments that are
mostly ground or unclassified are skipped.

``train SOURCE --target TARGET [--unlabelled SCAN_OR_FOLDER] [--method M]``
fits :func:`~sklearn_mls.pipeline.make_transfer_classifier` on labelled
source and target segments (and unlabelled target segments); the model file
records the method chosen and every candidate's cross-validated score, which
``sklearn-mls info`` shows.
"""

from __future__ import annotations

import argparse
import shlex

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
    load_unlabelled,
    refuse_scan_options_for_folders,
    refuse_unused_options,
)
from ._files import output_files


def add_parser(sub):
    p = add_file_command(
        sub,
        "train",
        help="train a classifier on labelled objects or a classified scan",
        description=(
            "Train a segment classifier and save it as a model file. DATA is a "
            "folder of labelled object files (.csv .txt .xyz .pts .asc .npy "
            ".las .laz .bin; each labelled by the name of the folder holding it, "
            "or by --labels MAP.csv) "
            "or a LAS/LAZ scan whose points carry classes: the scan is cut into "
            "segments, each labelled by the majority class of its points "
            "(ground, road and unclassified segments are skipped)."
        ),
    )
    p.add_argument("data", help="folder of object files, or a classified LAS/LAZ")
    p.add_argument(
        "-o", "--output", required=True, help="model file to write (not an input)"
    )
    g = p.add_argument_group(
        "transfer learning",
        "with --target, DATA is the labelled source (another sensor, city or the "
        "simulator) and TARGET a few labelled objects of the scans to classify; "
        "the model predicts the classes of both",
    )
    g.add_argument(
        "--target",
        default=None,
        metavar="TARGET",
        help="labelled target data: object folder or classified LAS/LAZ",
    )
    g.add_argument(
        "--unlabelled",
        default=None,
        metavar="SCAN_OR_FOLDER",
        help="unlabelled target data (a LAS/LAZ scan, segmented, or an object "
        "folder) used by self-training",
    )
    g.add_argument(
        "--method",
        choices=TRANSFER_METHODS,
        default="auto",
        help="auto (default): choose by cross-validation on TARGET among "
        "target-only, pooled (tuned source weight), feature alignment, CORAL, "
        "TrAdaBoost and self-training, keeping one that ignores the source "
        "unless another is clearly better; or one method",
    )
    add_training_args(p)
    p.set_defaults(func=run)
    return p


def run(args):
    if not 0 <= args.min_purity <= 1:
        raise CLIError(f"--min-purity must be in [0, 1], got {args.min_purity}")
    refuse_scan_options_for_folders(
        args,
        {"DATA": args.data, "--target": args.target, "--unlabelled": args.unlabelled},
    )
    refuse_unused_options(args, transfer=args.target is not None)
    if args.method == "self-training" and args.unlabelled is None:
        raise CLIError(
            "--method self-training learns from unlabelled target data: give "
            "--unlabelled SCAN_OR_FOLDER"
        )
    inputs = {"DATA": args.data, "--labels": args.labels}
    if args.target is None:
        if args.unlabelled is not None or args.method != "auto":
            raise CLIError("--unlabelled and --method need --target")
        with output_files({"-o": args.output}, inputs, models=("-o",)) as tmp:
            X, classes, elapsed = _train(args, tmp["-o"])
        what = f"{args.features} + {args.classifier}"
    else:
        inputs.update({"--target": args.target, "--unlabelled": args.unlabelled})
        with output_files({"-o": args.output}, inputs, models=("-o",)) as tmp:
            X, classes, elapsed, method = _train_transfer(args, tmp["-o"])
        what = f"{args.features} + transfer ({method})"
    print(
        f"trained {what} on {len(X)} segments of {len(classes)} classes "
        f"({', '.join(classes)}) in {elapsed:.1f} s -> {args.output}"
    )
    return 0


def _train_transfer(args, tmp_output):
    """``train SOURCE --target TARGET``: fit a transfer model, save it."""
    import sklearn

    from .._domain import UNLABELED_STR
    from .._persist import save_model
    from .._segments import SegmentArray

    prog = Progress(5, args.quiet)
    parts, domains, labels = [], [], []
    # --labels maps the files of DATA (the source) only
    target_args = argparse.Namespace(**{**vars(args), "labels": None})
    for name, path, domain, a in (
        ("source", args.data, 1, args),
        ("target", args.target, -1, target_args),
    ):
        prog.step(f"reading labelled {name} segments from {path}")
        X, y, info = load_labelled(path, a, prog, n_jobs=args.n_jobs)
        classes, counts = check_classes(y, 1, f"{name} data")
        prog.done(f": {len(X)} segments; {class_counts_text(classes, counts)}")
        parts.append(X)
        labels.append(y)
        domains.append(np.full(len(X), domain))
        if domain == 1:
            source_info = info
    prog.step(f"reading unlabelled target segments from {args.unlabelled}")
    if args.unlabelled is not None:
        Xu = load_unlabelled(args.unlabelled, target_args, prog, args.n_jobs)
        parts.append(Xu)
        labels.append(np.full(len(Xu), UNLABELED_STR))
        domains.append(np.full(len(Xu), -1))
        prog.done(f": {len(Xu)} segments")
    else:
        prog.done(": none given")
    X = SegmentArray.concatenate([SegmentArray(p.points, p.offsets) for p in parts])
    y = np.concatenate(labels).astype(object)
    sample_domain = np.concatenate(domains).astype(int)
    labelled = y != UNLABELED_STR
    classes, counts = np.unique(y[labelled].astype(str), return_counts=True)
    model = build_transfer_model(args)
    prog.step("fitting " + " -> ".join(name for name, _ in model.steps))
    try:
        with sklearn.config_context(enable_metadata_routing=True):
            model.fit(X, y, sample_domain=sample_domain)
    except ValueError as exc:
        raise CLIError(f"training failed: {exc}") from None
    prog.done()
    transfer = transfer_summary(model[-1], args.method)
    prog.say(f"      method: {transfer['transfer_method']}")
    prog.step(f"writing {args.output}")
    metadata = dict(
        source_info,
        target=str(args.target),
        unlabelled=None if args.unlabelled is None else str(args.unlabelled),
        n_segments=int(len(X)),
        n_points=int(X.n_points),
        class_counts={str(c): int(n) for c, n in zip(classes, counts)},
        features=args.features,
        random_state=args.random_state,
        command_line=_command_line(args),
        **transfer,
    )
    save_model(model, tmp_output, metadata=metadata)
    prog.done()
    return X, classes, prog.elapsed, transfer["transfer_method"]


def transfer_summary(final, method):
    """The chosen method and every candidate's score, for the model file."""
    out = {"transfer_method": method}
    results = getattr(final, "cv_results_", None)
    if results is None:
        return out
    out["transfer_method"] = f"{final.best_method_} {final.best_params_ or ''}".strip()
    n = len(results["method"])
    ref = results.get("is_reference", np.zeros(n, bool))
    ok = results.get("eligible", np.ones(n, bool))
    out["transfer_candidates"] = [
        f"{m} {p or ''}: {s:.3f}".replace(" :", ":")
        + (" (reference)" if r else "" if e else " (not eligible)")
        for m, p, s, r, e in zip(
            results["method"], results["params"], results["mean_test_score"], ref, ok
        )
    ]
    return out


def _command_line(args):
    """The command line that ran, ``sklearn-mls`` and the words ``main`` parsed."""
    return shlex.join(["sklearn-mls", *getattr(args, "argv", [])])


def _train(args, tmp_output):
    """Fit the model and save it to ``tmp_output``; returns the data and classes."""
    from .._persist import save_model

    prog = Progress(3, args.quiet)
    prog.step(f"reading labelled segments from {args.data}")
    X, y, info = load_labelled(args.data, args, prog, n_jobs=args.n_jobs)
    classes, counts = check_classes(
        y, {"two-step": 2, "svm": 3}.get(args.classifier, 1)
    )
    prog.done(
        f": {len(X)} segments, {X.n_points:,} points; "
        + class_counts_text(classes, counts)
    )
    model = build_model(args, classes)
    names = " -> ".join(name for name, _ in model.steps)
    prog.step(f"fitting {names}")
    try:
        model.fit(X, y)
    except ValueError as exc:
        raise CLIError(f"training failed: {exc}") from None
    prog.done()
    prog.step(f"writing {args.output}")
    metadata = dict(
        info,
        n_segments=int(len(X)),
        n_points=int(X.n_points),
        class_counts={str(c): int(n) for c, n in zip(classes, counts)},
        features=args.features,
        classifier=args.classifier,
        random_state=args.random_state,
        command_line=_command_line(args),
    )
    save_model(model, tmp_output, metadata=metadata)
    prog.done()
    return X, classes, prog.elapsed
