"""Transfer learning curves: macro-F1 on the target vs labelled target objects.

For k = 1, 3, 5, 10, 20 labelled target objects per class (a fresh draw per
repeat; every other target object is the test set) every method is fit on the
same features:

- ``source-only``: random forest on the source alone;
- ``target-only RF``: random forest on the k labelled target objects;
- ``pooled RF`` / ``pooled AdaBoost``: source + labelled target as one set;
- ``TrAdaBoost default``: :class:`~sklearn_mls.MultiClassTrAdaBoostClassifier`
  with its defaults (pooled fallback on a collapse);
- ``TrAdaBoost thesis``: the thesis' Algorithm 1 as written
  (``on_chance="stop"``);
- ``DomainAdaptiveClassifier``: the negative-transfer guard exactly as
  ``train SOURCE --target T`` builds it
  (:func:`~sklearn_mls.pipeline.make_transfer_classifier`), given every test
  object as an unlabelled target sample (the user's unlabelled scan, the data
  to be classified: ``--unlabelled``);
- ``self-training``: ``make_transfer_classifier("self-training")`` with the
  same unlabelled samples.

Scenarios: real DALES (airborne) -> LiDARNet (mobile) on car, pole,
tree ~ bush, and simulated HDL-64E objects (``make_street_objects``) ->
real LiDARNet on car, pedestrian, pole, tree ~ bush (both skipped without
``../shared/data``), and simulated Lynx objects -> simulated HDL-64E objects
on car, pedestrian, pole, traffic_sign, tree (a mobile mapper to a spinning
sensor, no real data needed); ``--scenarios`` picks.

The feature step is :func:`featurize` (one place): by default the package's
default segment-classifier features, taken from
:func:`~sklearn_mls.pipeline.make_segment_classifier` at run time, so a rerun
follows the library's default. Run
``python benchmarks/bench_transfer.py [--quick]``; results go to
``benchmarks/results/transfer[_quick][_SCENARIOS].{md,json}`` and a
learning-curve plot (``_SCENARIOS``, e.g. ``_sim``, when the real scenario is
not among those run).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from sklearn.ensemble import AdaBoostClassifier, RandomForestClassifier
from sklearn.metrics import f1_score
from sklearn.tree import DecisionTreeClassifier

from benchmarks._common import (
    DALES_SHARED,
    DATA,
    RESULTS,
    SIM_SHARED,
    machine_info,
    save_results,
)
from sklearn_mls import (
    UNLABELED_STR,
    MultiClassTrAdaBoostClassifier,
    TransferLearningWarning,
)

METHODS = [
    "source-only",
    "target-only RF",
    "pooled RF",
    "pooled AdaBoost",
    "TrAdaBoost default",
    "TrAdaBoost thesis",
    "DomainAdaptiveClassifier",
    "self-training",
]


def featurize(source, target, kind="default"):
    """The one feature step of the benchmark: source and target segments ->
    2-D features. ``"default"`` is the feature step of the package's default
    segment classifier (:func:`~sklearn_mls.pipeline.make_segment_classifier`
    without its scaler and classifier), fit on both domains together as
    ``train SOURCE --target TARGET`` does, so a rerun follows the default."""
    import sklearn_mls
    from sklearn_mls.pipeline import make_segment_classifier

    if kind == "default":
        step = make_segment_classifier(random_state=0)[:-2]
    elif kind == "segment":
        step = sklearn_mls.SegmentFeatures()
    else:
        step = sklearn_mls.GlobalShapeFeatures()
    both = type(source).concatenate([source, target])
    F = step.fit_transform(both)
    return F[: len(source)], F[len(source) :], str(step)


def _guard(method, seed):
    """The final step of ``train --target --method METHOD`` (CLI defaults)."""
    from sklearn_mls.pipeline import make_transfer_classifier

    return make_transfer_classifier(method, random_state=seed, n_jobs=1)[-1]


def _macro_f1(y_true, y_pred):
    return f1_score(y_true, y_pred, average="macro")


def _rf(seed):
    return RandomForestClassifier(n_estimators=100, random_state=seed)


def run_methods(Fs, ys, Fl, yl, Fu, Fte, seed):
    """Fit every method on one draw; return {method: predictions on Fte}."""
    X, y = np.r_[Fs, Fl], np.r_[ys, yl].astype(object)
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yl), int)]
    Xu = np.r_[X, Fu]
    yu = np.r_[y, np.full(len(Fu), UNLABELED_STR, dtype=object)]
    sdu = np.r_[sd, -np.ones(len(Fu), int)]
    ada = AdaBoostClassifier(
        DecisionTreeClassifier(max_depth=2), n_estimators=200, random_state=seed
    )
    fits = {
        "source-only": lambda: _rf(seed).fit(Fs, ys),
        "target-only RF": lambda: _rf(seed).fit(Fl, yl),
        "pooled RF": lambda: _rf(seed).fit(X, y),
        "pooled AdaBoost": lambda: ada.fit(X, y),
        "TrAdaBoost default": lambda: MultiClassTrAdaBoostClassifier(
            random_state=seed
        ).fit(X, y, sample_domain=sd),
        "TrAdaBoost thesis": lambda: MultiClassTrAdaBoostClassifier(
            on_chance="stop", random_state=seed
        ).fit(X, y, sample_domain=sd),
        "DomainAdaptiveClassifier": lambda: _guard("auto", seed).fit(
            Xu, yu, sample_domain=sdu
        ),
        "self-training": lambda: _guard("self-training", seed).fit(
            Xu, yu, sample_domain=sdu
        ),
    }
    out, notes = {}, {}
    for name, fit in fits.items():
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", TransferLearningWarning)
            try:
                model = fit()
                out[name] = model.predict(Fte)
            except ValueError as e:  # the thesis' algorithm can refuse to fit
                out[name], notes[name] = None, f"failed: {e}"[:80]
                continue
        if name == "DomainAdaptiveClassifier":
            notes[name] = f"{model.best_method_} {model.best_params_}"
        elif name.startswith("TrAdaBoost"):
            notes[name] = f"{model.fit_strategy_}, {len(model.estimators_)} rounds"
        if any(issubclass(x.category, TransferLearningWarning) for x in w):
            notes[name] = notes.get(name, "") + " (warned)"
    return out, notes


def draw_labelled(yt, k, draw):
    """``k`` labelled target objects per class (draw ``draw``) and the rest."""
    rng = np.random.RandomState(draw)
    tl = np.concatenate(
        [rng.choice(np.flatnonzero(yt == c), k, replace=False) for c in np.unique(yt)]
    )
    return tl, np.setdiff1d(np.arange(len(yt)), tl)


def curves(name, Fs, ys, Ft, yt, ks, n_draws, log):
    rows = {m: {} for m in METHODS}
    for k in ks:
        scores = {m: [] for m in METHODS}
        for draw in range(n_draws):
            tl, te = draw_labelled(yt, k, draw)
            unl = te  # the user classifies the whole unlabelled target
            t0 = time.perf_counter()
            pred, notes = run_methods(Fs, ys, Ft[tl], yt[tl], Ft[unl], Ft[te], draw)
            for m in METHODS:
                f = (
                    np.nan
                    if pred[m] is None
                    else f1_score(yt[te], pred[m], average="macro")
                )
                scores[m].append(f)
            log(
                f"{name} k={k} draw={draw} ({time.perf_counter() - t0:.0f}s): "
                + ", ".join(f"{m}={scores[m][-1]:.3f}" for m in METHODS)
                + " | "
                + "; ".join(f"{m}: {v}" for m, v in notes.items())
            )
        for m in METHODS:
            rows[m][k] = (float(np.nanmean(scores[m])), float(np.nanstd(scores[m])))
    return rows


def load_real():
    from sklearn_mls.datasets import load_dales_objects, load_lidarnet

    D = load_dales_objects(DATA / "dales-objects")
    L = load_lidarnet(DATA / "lidarnet-v1")
    ds = np.flatnonzero(np.isin(D.target, list(DALES_SHARED)))
    lt = np.flatnonzero(np.isin(L.target, list(DALES_SHARED)))
    ys = np.array([DALES_SHARED[c] for c in D.target[ds]])
    yt = np.array([DALES_SHARED[c] for c in L.target[lt]])
    return D.data[ds], ys, L.data[lt], yt


def load_simulated(quick):
    """Simulated HDL-64E objects (source) and real LiDARNet objects (target)."""
    from sklearn_mls.datasets import load_lidarnet, make_street_objects

    classes = ["car", "pedestrian", "pole", "tree"]
    Xs, ys = make_street_objects(
        20 if quick else 50, classes, sensor="hdl64e", random_state=0
    )
    L = load_lidarnet(DATA / "lidarnet-v1")
    lt = np.flatnonzero(np.isin(L.target, list(SIM_SHARED)))
    yt = np.array([SIM_SHARED[c] for c in L.target[lt]])
    return Xs, np.asarray(ys), L.data[lt], yt


def load_lynx(quick):
    """Simulated Lynx objects (source) and simulated HDL-64E objects (target)."""
    from sklearn_mls.datasets import make_street_objects

    classes = ["car", "pedestrian", "pole", "traffic_sign", "tree"]
    n = 20 if quick else 50
    Xs, ys = make_street_objects(n, classes, sensor="lynx", random_state=0)
    # the target pool: up to 20 labelled per class, the rest is the test set
    Xt, yt = make_street_objects(n + 10, classes, sensor="hdl64e", random_state=1)
    return Xs, np.asarray(ys), Xt, np.asarray(yt)


def _table(title, rows, ks):
    lines = [f"## {title}", "", "| method | " + " | ".join(f"k={k}" for k in ks) + " |"]
    lines.append("|---|" + "---|" * len(ks))
    for m in METHODS:
        cells = [f"{rows[m][k][0]:.3f} +- {rows[m][k][1]:.3f}" for k in ks]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return lines + [""]


def _plot(all_rows, ks, path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, axes = plt.subplots(1, len(all_rows), figsize=(6 * len(all_rows), 4.5))
    axes = np.atleast_1d(axes)
    for ax, (title, rows) in zip(axes, all_rows.items()):
        for m in METHODS:
            ax.plot(ks, [rows[m][k][0] for k in ks], marker="o", label=m)
        ax.set(
            xscale="log",
            xlabel="labelled target objects per class",
            ylabel="macro-F1 (target test)",
            title=title,
        )
        ax.set_xticks(ks, [str(k) for k in ks])
        ax.grid(alpha=0.3)
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def tradaboost_pfh(k=5, n_draws=5):
    """TrAdaBoost's collapse on PFH + bag-of-features (real data): pooled
    AdaBoost vs TrAdaBoost default vs the thesis' Algorithm 1, same features."""
    from sklearn_mls import BagOfFeaturesEncoder, PFHExtractor, RaggedArray

    Xs, ys, Xt, yt = load_real()
    pfh = PFHExtractor(k=10)
    Ds, Dt = pfh.fit_transform(Xs), pfh.transform(Xt)
    rows = {"pooled AdaBoost": [], "TrAdaBoost default": [], "TrAdaBoost thesis": []}
    notes = []
    for draw in range(n_draws):
        tl, te = draw_labelled(yt, k, draw)
        bof = BagOfFeaturesEncoder(n_words=50, random_state=draw)
        bof.fit(RaggedArray.concatenate([Ds, Dt[tl]]))
        Fs, Ft = bof.transform(Ds), bof.transform(Dt)
        X, y = np.r_[Fs, Ft[tl]], np.r_[ys, yt[tl]]
        sd = np.r_[np.ones(len(ys), int), -np.ones(len(tl), int)]
        ada = AdaBoostClassifier(
            DecisionTreeClassifier(max_depth=2), n_estimators=200, random_state=draw
        ).fit(X, y)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TransferLearningWarning)
            tra = MultiClassTrAdaBoostClassifier(random_state=draw)
            tra.fit(X, y, sample_domain=sd)
        warned = any(issubclass(w.category, TransferLearningWarning) for w in caught)
        rows["pooled AdaBoost"].append(_macro_f1(yt[te], ada.predict(Ft[te])))
        rows["TrAdaBoost default"].append(_macro_f1(yt[te], tra.predict(Ft[te])))
        thesis = MultiClassTrAdaBoostClassifier(on_chance="stop", random_state=draw)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TransferLearningWarning)
                thesis.fit(X, y, sample_domain=sd)
            rows["TrAdaBoost thesis"].append(_macro_f1(yt[te], thesis.predict(Ft[te])))
            how = f"{len(thesis.estimators_)} rounds"
        except ValueError:  # Algorithm 1 refuses a chance-level first round
            rows["TrAdaBoost thesis"].append(np.nan)
            how = "refused to fit (round 1 at chance on the target)"
        share = tra.source_weight_share_[~np.isnan(tra.source_weight_share_)]
        notes.append(
            f"draw {draw}: default {tra.fit_strategy_} ({len(tra.estimators_)} "
            f"rounds, source weight share {share[0]:.2f} -> {share[-1]:.3f}"
            f"{', warned' if warned else ''}); thesis {how}"
        )
    lines = [
        f"## TrAdaBoost on PFH + bag of features (DALES -> LiDARNet, k={k})",
        "",
        "| method | macro-F1 (mean +- std) | per draw |",
        "|---|---|---|",
    ]
    for name, v in rows.items():
        lines.append(
            f"| {name} | {np.nanmean(v):.3f} +- {np.nanstd(v):.3f} | "
            + ", ".join(f"{x:.3f}" for x in v)
            + " |"
        )
    return lines + ["", *[f"- {n}" for n in notes], ""]


#: the guard's candidates, one family (and source weight) at a time
GUARD_CANDIDATES = [
    ("target_only", None),
    ("pooled", 0.3),
    ("pooled", 1.0),
    ("pooled", None),
    ("align", 1.0),
    ("coral", 1.0),
    ("tradaboost", None),
    ("self_training", 0.0),
    ("self_training", 0.3),
]


def guard_candidates(ks=(3, 5), n_draws=3, unlabelled=True):
    """What the guard chose vs every candidate scored on the unseen target
    objects (DALES -> LiDARNet, default features, every test object
    unlabelled, or none with ``unlabelled=False`` as ``train --target``
    without ``--unlabelled``): how much the choice by cross-validation on 3k
    labelled target objects loses against the best candidate."""
    from sklearn_mls.pipeline import make_transfer_classifier

    Xs, ys, Xt, yt = load_real()
    Fs, Ft, _ = featurize(Xs, Xt)
    cands = [c for c in GUARD_CANDIDATES if unlabelled or c[0] != "self_training"]
    names = [f"{m} {'' if w is None else w}".strip() for m, w in cands]
    lines = [
        "## The guard's choice vs each candidate (DALES -> LiDARNet, macro-F1)",
        "",
        "Each candidate alone (its family, one source weight; "
        "`self_training 0.3` picks source weight 0 or 0.3 by its own CV, "
        "`self_training 0.0` uses no source) refit on every sample with the "
        "guard's seed; `guard` is `make_transfer_classifier()`'s choice. "
        f"{n_draws} draws of k labelled LiDARNet objects per class; "
        + (
            "every other LiDARNet object is the test set and an unlabelled "
            "target sample (`--unlabelled`)."
            if unlabelled
            else "every other LiDARNet object is the test set; no unlabelled "
            "target samples (no `--unlabelled`), so no self-training."
        ),
        "",
        "| k | " + " | ".join(["guard", *names]) + " |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    for k in ks:
        scores, picks = {n: [] for n in ["guard", *names]}, []
        for draw in range(n_draws):
            tl, te = draw_labelled(yt, k, draw)
            unl = te if unlabelled else te[:0]
            X = np.r_[Fs, Ft[tl], Ft[unl]]
            y = np.r_[ys, yt[tl], np.full(len(unl), UNLABELED_STR)].astype(object)
            sd = np.r_[np.ones(len(ys), int), -np.ones(len(tl) + len(unl), int)]
            guard = _guard("auto", draw).fit(X, y, sample_domain=sd)
            scores["guard"].append(_macro_f1(yt[te], guard.predict(Ft[te])))
            picks.append(f"{guard.best_method_} {guard.best_params_}")
            for name, (method, w) in zip(names, cands):
                one = make_transfer_classifier(random_state=draw, n_jobs=1)[-1]
                weights = [] if w == 0.0 else [w]  # self-training without source
                one.set_params(methods=[method], source_weights=weights, cv=2)
                one.set_params(n_repeats=1)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", TransferLearningWarning)
                    one.fit(X, y, sample_domain=sd)
                scores[name].append(_macro_f1(yt[te], one.predict(Ft[te])))
            print(
                f"k={k} draw={draw}: guard {scores['guard'][-1]:.3f} ({picks[-1]})",
                flush=True,
            )
        cells = [
            f"{np.mean(v):.3f} ({', '.join(f'{x:.3f}' for x in v)})"
            for v in scores.values()
        ]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
        lines.append(f"| | guard chose: {'; '.join(picks)} |" + " |" * len(names))
    return lines + [""]


def main(
    quick=False,
    features="default",
    pfh=False,
    scenarios=("real", "sim"),
    guard=False,
    guard_ks=(3, 5),
    n_draws=3,
    unlabelled=True,
):
    info = machine_info()
    # single tables: the guard's choice vs each candidate, or the PFH + BoF
    # TrAdaBoost comparison
    for wanted, stem, table in (
        (
            guard,
            "transfer_guard" + ("" if unlabelled else "_nounl"),
            lambda: guard_candidates(guard_ks, n_draws, unlabelled),
        ),
        (pfh, "transfer_pfh", tradaboost_pfh),
    ):
        if wanted:
            t0 = time.perf_counter()
            lines = table()
            lines[1:1] = ["", f"total {time.perf_counter() - t0:.0f} s", ""]
            save_results(stem, {"info": info, "markdown": lines}, "\n".join(lines))
            return
    ks = (1, 3, 5) if quick else (1, 3, 5, 10, 20)
    logs = []

    def log(msg):
        print(msg, flush=True)
        logs.append(msg)

    t0 = time.perf_counter()
    loaders = {
        "real": ("DALES -> LiDARNet (real)", load_real),
        "sim": ("simulated HDL-64E -> LiDARNet (real target)", load_simulated),
        "lynx": ("simulated Lynx -> simulated HDL-64E", load_lynx),
    }
    all_rows, step = {}, ""
    if not ((DATA / "dales-objects").exists() and (DATA / "lidarnet-v1").exists()):
        log("real-data scenarios skipped: ../shared/data is absent")
        scenarios = [s for s in scenarios if s == "lynx"]
    for key in scenarios:
        name, load = loaders[key]
        Xs, ys, Xt, yt = load() if key == "real" else load(quick)
        Fs, Ft, step = featurize(Xs, Xt, features)
        c, n = np.unique(yt, return_counts=True)
        log(f"{name}: source {len(ys)}, target {len(yt)} {dict(zip(c, n.tolist()))}")
        all_rows[name] = curves(name, Fs, ys, Ft, yt, ks, n_draws, log)
    suffix = ("_quick" if quick else "") + (
        "" if "real" in scenarios else "_" + "_".join(scenarios)
    )
    plot = _plot(all_rows, list(ks), RESULTS / f"transfer{suffix}.png")
    md = [
        "# Transfer learning curves (macro-F1 on unseen target objects)",
        "",
        f"features={features} ({step}), draws={n_draws} (mean +- std), "
        f"total {time.perf_counter() - t0:.0f} s; "
        f"python {info['python']}, scikit-learn {info['scikit-learn']}, "
        f"{info['cpu_count']} CPUs. DomainAdaptiveClassifier and self-training "
        "also get every test object as an unlabelled target sample.",
        "",
    ]
    for name, rows in all_rows.items():
        md += _table(name, rows, ks)
    if plot:
        md += [f"![learning curves]({plot.name})", ""]
    md += ["## Log", "", "```", *logs, "```", ""]
    save_results(
        f"transfer{suffix}",
        {
            "info": info,
            "ks": list(ks),
            "rows": {
                n: {m: {str(k): v for k, v in r.items()} for m, r in rows.items()}
                for n, rows in all_rows.items()
            },
            "log": logs,
        },
        "\n".join(md),
    )


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="k = 1, 3, 5; fewer sims")
    p.add_argument(
        "--features", choices=["default", "shape", "segment"], default="default"
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        choices=["real", "sim", "lynx"],
        default=["real", "sim"],
    )
    p.add_argument(
        "--pfh",
        action="store_true",
        help="only TrAdaBoost on PFH + BoF (real), to transfer_pfh.md",
    )
    p.add_argument(
        "--guard",
        action="store_true",
        help="only the guard's choice vs each candidate (real), to transfer_guard.md",
    )
    p.add_argument(
        "--ks",
        nargs="+",
        type=int,
        default=[3, 5],
        help="labelled target objects per class of the --guard table",
    )
    p.add_argument("--draws", type=int, default=3, help="draws per k")
    p.add_argument(
        "--no-unlabelled",
        action="store_true",
        help="--guard without unlabelled target objects (to transfer_guard_nounl.md)",
    )
    a = p.parse_args()
    main(
        a.quick,
        a.features,
        a.pfh,
        a.scenarios,
        a.guard,
        tuple(a.ks),
        a.draws,
        not a.no_unlabelled,
    )
