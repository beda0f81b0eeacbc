"""``sklearn-mls train DATA -o MODEL``: fit a segment classifier, save it.

DATA is a folder of labelled object files (one sub-folder per class, or
``--labels MAP.csv`` with ``file,label`` rows) or a LAS/LAZ scan whose points
carry classes: the scan is segmented (ground filter + connected components)
and each segment takes the majority class of its points; segments that are
mostly ground or unclassified are skipped.
"""

from __future__ import annotations

import shlex
import sys

from . import CLIError
from ._common import (
    EXIT_CODES,
    HelpFormatter,
    Progress,
    add_common_args,
    add_model_args,
    add_segmentation_args,
    add_unit_arg,
    build_model,
    check_classes,
    load_labelled,
    output_files,
)


def add_parser(sub):
    p = sub.add_parser(
        "train",
        help="train a classifier on labelled objects or a classified scan",
        description=(
            "Train a segment classifier and save it as a model file. DATA is a "
            "folder of labelled object files (.csv .txt .xyz .pts .npy .las "
            ".laz .bin; labels from the sub-folder names, or --labels MAP.csv) "
            "or a LAS/LAZ scan whose points carry classes: the scan is cut into "
            "segments, each labelled by the majority class of its points "
            "(ground, road and unclassified segments are skipped)."
        ),
        epilog=EXIT_CODES,
        formatter_class=HelpFormatter,
    )
    p.add_argument("data", help="folder of object files, or a classified LAS/LAZ")
    p.add_argument(
        "-o", "--output", required=True, help="model file to write (not an input)"
    )
    p.add_argument(
        "--labels",
        default=None,
        metavar="MAP.csv",
        help="CSV of file,label rows (file relative to DATA); folder input only",
    )
    p.add_argument(
        "--min-purity",
        type=float,
        default=0.5,
        help="scan input: least share of a segment's points in its class (0.5)",
    )
    add_unit_arg(p, objects=True)
    add_model_args(p)
    add_segmentation_args(p)
    add_common_args(p)
    p.set_defaults(func=run)
    return p


def run(args):
    if not 0 <= args.min_purity <= 1:
        raise CLIError(f"--min-purity must be in [0, 1], got {args.min_purity}")
    inputs = {"DATA": args.data, "--labels": args.labels}
    with output_files({"-o": args.output}, inputs) as tmp:
        X, classes, elapsed = _train(args, tmp["-o"])
    print(
        f"trained {args.features} + {args.classifier} on {len(X)} segments of "
        f"{len(classes)} classes ({', '.join(classes)}) in {elapsed:.1f} s "
        f"-> {args.output}"
    )
    return 0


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
        + ", ".join(f"{c} {n}" for c, n in zip(classes, counts))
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
        command_line=shlex.join(["sklearn-mls", *sys.argv[1:]])
        if sys.argv and sys.argv[0].endswith(("sklearn-mls", "__main__.py"))
        else "sklearn-mls train " + shlex.join(_argv_of(args)),
    )
    save_model(model, tmp_output, metadata=metadata)
    prog.done()
    return X, classes, prog.elapsed


def _argv_of(args):
    """A reconstruction of the arguments (when called as a function)."""
    out = [str(args.data), "-o", str(args.output)]
    for key in (
        "features",
        "classifier",
        "random_state",
        "n_jobs",
        "labels",
        "unit",
        "up_axis",
    ):
        value = getattr(args, key, None)
        if value is not None:
            out += [f"--{key.replace('_', '-')}", str(value)]
    return out
