"""``sklearn-mls demo``: the main job on built-in simulated data."""

from __future__ import annotations

import time

from ._common import n_jobs_arg


def add_parser(sub):
    p = sub.add_parser(
        "demo",
        help="simulate street objects, extract features, classify, report",
        description=(
            "Run the toolkit's main job end to end on built-in simulated data: "
            "simulate labelled street objects, describe each segment, train a "
            "classifier with cross-validation and print the per-class report."
        ),
    )
    p.add_argument("--n-per-class", type=int, help="objects per class (24; >= 2)")
    p.add_argument(
        "--random-state", type=int, default=0, help="seed of everything (default 0)"
    )
    p.add_argument(
        "--n-jobs",
        type=n_jobs_arg,
        default=None,
        help="parallel jobs of the features and the forest (-1 = all cores)",
    )
    p.add_argument(
        "-o", "--output", default=None, help="write the report (.csv/.md) here"
    )
    p.set_defaults(func=run)
    return p


def run(args):
    from ._demo_impl import run_demo

    t0 = time.perf_counter()
    run_demo(
        n_per_class=args.n_per_class,
        random_state=args.random_state,
        n_jobs=args.n_jobs,
        output=args.output,
    )
    print(f"demo finished in {time.perf_counter() - t0:.1f} s")
    return 0
