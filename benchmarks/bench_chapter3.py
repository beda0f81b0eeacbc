"""The thesis' Chapter 3 experiment: PFH + bag of features, one-step vs two-step.

Data
    1. Simulated Lynx-like street objects with the thesis' classes and counts
       (tree 82, lamp_post 30, traffic_sign 19, vehicle 182 -- car, van, ute,
       4wd, truck and bus merged -- street_light 52).
    2. The real LiDARNet v1 objects in ``../shared/data/lidarnet-v1`` (bush,
       car, pedestrian, pole; y-up, ~0.2 m units, converted to z-up metres).

Method
    Dense PFH descriptors (k=6, 5 bins, 125-bin histograms, PCL's definition)
    are computed ONCE per data set. Inside each of 5 stratified folds the
    bag-of-features vocabulary (15, 30, 50, 100 words) is fitted on the
    training objects' descriptors only; every object is then encoded with it
    (encoding is per object, so the test objects leak nothing into the
    features). Classifiers: Gaussian (RBF) SVM on standardised features
    (``gamma="scale"``, C in {1, 10, 100} by an inner 3-fold grid search),
    random forest (100 trees), decision tree; one-step, and two-step with
    :class:`~sklearn_mls.TwoStepHierarchicalClassifier` (simulated data: the
    thesis' pole-like group lamp_post / traffic_sign / street_light; LiDARNet:
    groups learnt from the cross-validated confusion inside each training
    fold). SVM two-step is the hard cascade (no probabilities), random forest
    and decision tree use the product rule.

Output
    Markdown tables like the thesis' Tables 3-2 (one-step) and 3-4 (two-step):
    per-class recall, precision and correctly recognised counts at the best
    vocabulary size, the accuracy / macro-F1 grid over vocabulary sizes, a PNG
    plot of accuracy against vocabulary size, JSON of everything, and one
    speed ratio measured in the same run (hard BoF encoding against
    scikit-learn's ``MiniBatchKMeans.predict`` on the same descriptors).

Run ``python benchmarks/bench_chapter3.py [--quick]``; ``--quick`` uses about a
quarter of the simulated objects, vocabularies 15 and 50 and 3 folds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, RESULTS, machine_info, print_machine, save_results  # noqa: E402

from sklearn_mls import (  # noqa: E402
    BagOfFeaturesEncoder,
    PFHExtractor,
    TwoStepHierarchicalClassifier,
)
from sklearn_mls._cli._demo_impl import (  # noqa: E402
    POLE_GROUP,
    simulate_thesis_classes,
)
from sklearn_mls.metrics import classification_report  # noqa: E402

THESIS_COUNTS = {
    "tree": 82,
    "lamp_post": 30,
    "traffic_sign": 19,
    "vehicle": 182,
    "street_light": 52,
}
VOCABULARIES = (15, 30, 50, 100)
CLASSIFIERS = {
    # Gaussian SVM: C chosen by an inner 3-fold grid search on the training data
    "SVM": lambda rs: GridSearchCV(
        make_pipeline(StandardScaler(), SVC(kernel="rbf", gamma="scale")),
        {"svc__C": [1.0, 10.0, 100.0]},
        cv=3,
    ),
    "RF": lambda rs: RandomForestClassifier(n_estimators=100, random_state=rs),
    "DT": lambda rs: DecisionTreeClassifier(random_state=rs),
}
CLF_NAMES = {"SVM": "Gaussian SVM", "RF": "random forest", "DT": "decision tree"}


def _log(msg):
    print(msg, flush=True)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


# ----------------------------------------------------------------- experiment
def run_experiment(D, y, *, vocabularies, groups, n_splits, labels, random_state=0):
    """Cross-validate every (vocabulary, classifier, one/two-step) on descriptors D.

    Returns a dict keyed ``(vocab, clf, mode)`` with the pooled out-of-fold
    report, per-fold macro F1 and accuracy, and the groups each fold used.
    """
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=random_state)
    splits = list(cv.split(np.zeros(len(y)), y))
    preds, fold_scores, fold_groups = {}, {}, {}
    t_enc = 0.0
    for f, (train, test) in enumerate(splits):
        for v in vocabularies:
            t0 = time.perf_counter()
            enc = BagOfFeaturesEncoder(n_words=v, random_state=random_state)
            enc.fit(D[train])  # vocabulary from training descriptors only
            H = enc.transform(D)  # per-object encoding: no test information used
            t_enc += time.perf_counter() - t0
            for c, make in CLASSIFIERS.items():
                for mode in ("one-step", "two-step"):
                    base = make(random_state)
                    if mode == "one-step":
                        est = base
                    else:
                        est = TwoStepHierarchicalClassifier(
                            groups=groups,
                            coarse_estimator=base,
                            fine_estimator=clone(base),
                            cv=3,
                            random_state=random_state,
                        )
                    est.fit(H[train], y[train])
                    p = est.predict(H[test])
                    key = (v, c, mode)
                    preds.setdefault(key, np.empty(len(y), dtype=object))[test] = p
                    rep = classification_report(y[test], p, labels=labels)
                    fold_scores.setdefault(key, []).append((rep.macro_f1, rep.accuracy))
                    if mode == "two-step":
                        fold_groups.setdefault(key, []).append(
                            {g: list(map(str, m)) for g, m in est.groups_.items()}
                        )
        _log(
            f"    fold {f + 1}/{n_splits} done ({t_enc:.0f} s in BoF fit+encode so far)"
        )
    out = {}
    for key, p in preds.items():
        rep = classification_report(y, p.astype(str), labels=labels)
        fs = np.asarray(fold_scores[key])
        out[key] = {
            "report": rep,
            "fold_macro_f1": fs[:, 0],
            "fold_accuracy": fs[:, 1],
            "groups": fold_groups.get(key),
        }
    return out, t_enc


# ----------------------------------------------------------------- tables
def _fmt(x, nd=3):
    return f"{x:.{nd}f}"


def grid_table(res, vocabularies, metric):
    head = (
        "| classifier | mode | " + " | ".join(f"{v} words" for v in vocabularies) + " |"
    )
    sep = "|:--|:--|" + "--:|" * len(vocabularies)
    rows = [head, sep]
    for c in CLASSIFIERS:
        for mode in ("one-step", "two-step"):
            cells = []
            for v in vocabularies:
                r = res[(v, c, mode)]
                if metric == "accuracy":
                    cells.append(_fmt(r["report"].accuracy))
                else:
                    fm = r["fold_macro_f1"]
                    cells.append(
                        f"{r['report'].macro_f1:.3f} ({fm.mean():.3f} ± {fm.std():.3f})"
                    )
            rows.append(f"| {CLF_NAMES[c]} | {mode} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def per_class_table(res, v, mode, labels, y):
    """Thesis-style table: per class recall / precision / correct of each classifier."""
    cols = []
    for c in CLASSIFIERS:
        cols += [f"{c} recall", f"{c} precision", f"{c} correct"]
    rows = [
        "| class | n | " + " | ".join(cols) + " |",
        "|:--|--:|" + "--:|" * len(cols),
    ]
    counts = {lab: int(np.sum(y == lab)) for lab in labels}
    for i, lab in enumerate(labels):
        cells = []
        for c in CLASSIFIERS:
            rep = res[(v, c, mode)]["report"]
            cells += [
                _fmt(rep.recall[i]),
                _fmt(rep.precision[i]),
                f"{rep.correct[i]}/{counts[lab]}",
            ]
        rows.append(f"| {lab} | {counts[lab]} | " + " | ".join(cells) + " |")
    tot = []
    for c in CLASSIFIERS:
        rep = res[(v, c, mode)]["report"]
        tot += [
            f"{rep.accuracy:.3f} (acc.)",
            f"{rep.macro_f1:.3f} (macro F1)",
            f"{rep.correct.sum()}/{len(y)}",
        ]
    rows.append(f"| **all** | {len(y)} | " + " | ".join(tot) + " |")
    return "\n".join(rows) + "\n"


def best_vocab(res, vocabularies):
    mean_acc = {
        v: np.mean(
            [
                res[(v, c, m)]["report"].accuracy
                for c in CLASSIFIERS
                for m in ("one-step", "two-step")
            ]
        )
        for v in vocabularies
    }
    return max(vocabularies, key=lambda v: (mean_acc[v], -v)), mean_acc


def plot(res, vocabularies, path, title, metric="accuracy", n_splits=5):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = {"SVM": "C0", "RF": "C1", "DT": "C2"}
    for c in CLASSIFIERS:
        for mode, ls in (("one-step", "-"), ("two-step", "--")):
            vals = [
                res[(v, c, mode)]["report"].accuracy
                if metric == "accuracy"
                else res[(v, c, mode)]["report"].macro_f1
                for v in vocabularies
            ]
            ax.plot(
                vocabularies,
                vals,
                ls,
                marker="o",
                color=colours[c],
                label=f"{CLF_NAMES[c]}, {mode}",
            )
    ax.set_xlabel("vocabulary size (n_words)")
    name = "accuracy" if metric == "accuracy" else "macro F1"
    ax.set_ylabel(f"{name} ({n_splits}-fold CV, pooled)")
    ax.set_xticks(list(vocabularies))
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _json_res(res):
    out = []
    for (v, c, mode), r in sorted(
        res.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])
    ):
        out.append(
            {
                "n_words": v,
                "classifier": CLF_NAMES[c],
                "mode": mode,
                "accuracy": r["report"].accuracy,
                "macro_f1": r["report"].macro_f1,
                "weighted_f1": r["report"].weighted_f1,
                "fold_macro_f1": r["fold_macro_f1"].tolist(),
                "fold_accuracy": r["fold_accuracy"].tolist(),
                "per_class": r["report"].to_dict(),
                "groups_per_fold": r["groups"],
            }
        )
    return out


# ----------------------------------------------------------------- speed
def speed_ratio(D, n_words=50, repeat=3):
    """Hard BoF encoding vs MiniBatchKMeans.predict, same words and descriptors."""
    enc = BagOfFeaturesEncoder(n_words=n_words, random_state=0).fit(D)
    flat = D.data
    best_ours = best_peer = np.inf
    for _ in range(repeat):  # interleaved, best of
        _, t = _timed(lambda: enc.transform(D))
        best_ours = min(best_ours, t)
        _, t = _timed(lambda: enc.kmeans_.predict(flat.astype(np.float64)))
        best_peer = min(best_peer, t)
    return {
        "n_descriptors": int(D.n_rows),
        "n_words": n_words,
        "ours_s": best_ours,
        "peer_s": best_peer,
        "ratio_ours_over_peer": best_ours / best_peer,
        "ours_descriptors_per_s": D.n_rows / best_ours,
    }


# ----------------------------------------------------------------- datasets
def _load_lidarnet():
    root = DATA / "lidarnet-v1"
    if not root.is_dir():
        return None, None, f"{root} not found"
    try:
        from sklearn_mls.datasets import load_lidarnet
    except ImportError:
        load_lidarnet = None
    if load_lidarnet is not None:
        X, y = load_lidarnet(root, return_X_y=True)
        return X, np.asarray(y).astype(str), "sklearn_mls.datasets.load_lidarnet"
    import csv

    from sklearn_mls import SegmentArray

    segs, labels = [], []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        for f in sorted(d.glob("*.csv")):
            with open(f, newline="") as fh:
                rows = list(csv.DictReader(fh))
            p = np.array([[float(r[f"relative_{a}"]) for a in "xyz"] for r in rows])
            segs.append(np.c_[p[:, 0], -p[:, 2], p[:, 1]] * 0.2)  # y up -> z up, metres
            labels.append(d.name)
    return SegmentArray.from_list(segs), np.asarray(labels), "local CSV reader"


def _dataset_section(
    name, X, y, labels, *, groups, groups_text, vocabularies, n_splits, metric
):
    _log(f"  {name}: {len(X)} objects, {X.n_points:,} points")
    pfh = PFHExtractor(k=6, n_bins=5, n_jobs=-1)
    D, t_pfh = _timed(lambda: pfh.fit_transform(X))
    _log(
        f"  PFH (once): {D.n_rows:,} descriptors in {t_pfh:.1f} s ({X.n_points / t_pfh / 1e6:.2f} M points/s)"
    )
    (res, t_enc), t_cv = _timed(
        lambda: run_experiment(
            D,
            y,
            vocabularies=vocabularies,
            groups=groups,
            n_splits=n_splits,
            labels=labels,
        )
    )
    _log(f"  cross-validation: {t_cv:.1f} s (BoF fit + encode {t_enc:.1f} s)")
    v_best, mean_acc = best_vocab(res, vocabularies)
    counts = ", ".join(f"{lab} {int(np.sum(y == lab))}" for lab in labels)
    md = [
        f"## {name}\n",
        f"{len(X)} objects ({counts}); {X.n_points:,} points; {D.n_rows:,} dense PFH "
        f"descriptors (k=6, 125 bins) computed once in {t_pfh:.1f} s; {n_splits}-fold "
        f"stratified CV (seed 0), vocabulary fitted per training fold; two-step groups: "
        f"{groups_text}.\n",
        f"### Accuracy (pooled out-of-fold predictions) against vocabulary size\n\n{grid_table(res, vocabularies, 'accuracy')}",
        f"### Macro F1, pooled (mean ± std over folds)\n\n{grid_table(res, vocabularies, 'macro_f1')}",
        f"Best vocabulary by accuracy averaged over the six models: **{v_best} words** "
        f"(mean accuracies: "
        + ", ".join(f"{v}: {mean_acc[v]:.3f}" for v in vocabularies)
        + ").\n",
        f"### One-step classification, {v_best} words (cf. thesis Table 3-2)\n\n{per_class_table(res, v_best, 'one-step', labels, y)}",
        f"### Two-step classification, {v_best} words (cf. thesis Table 3-4)\n\n{per_class_table(res, v_best, 'two-step', labels, y)}",
    ]
    if groups is None:
        learnt = res[(v_best, "RF", "two-step")]["groups"]
        md.append(
            "Groups learnt in the training folds (random forest, "
            f"{v_best} words): "
            + "; ".join(f"fold {i}: {g or '{}'}" for i, g in enumerate(learnt))
            + ".\n"
        )
    return (
        md,
        {
            "n_objects": len(X),
            "n_points": int(X.n_points),
            "counts": {lab: int(np.sum(y == lab)) for lab in labels},
            "n_descriptors": int(D.n_rows),
            "pfh_seconds": t_pfh,
            "cv_seconds": t_cv,
            "bof_seconds": t_enc,
            "best_n_words": v_best,
            "results": _json_res(res),
        },
        res,
        D,
    )


def main(quick: bool = False) -> dict:
    info = print_machine(machine_info())
    vocabularies = (15, 50) if quick else VOCABULARIES
    n_splits = 3 if quick else 5
    counts = (
        {k: max(6, v // 4) for k, v in THESIS_COUNTS.items()}
        if quick
        else dict(THESIS_COUNTS)
    )
    labels = list(THESIS_COUNTS)
    results = {
        "machine": info,
        "quick": quick,
        "vocabularies": list(vocabularies),
        "n_splits": n_splits,
    }
    md = [
        "# Chapter 3 experiment: PFH + bag of features, one-step vs two-step\n",
        "Command: `python benchmarks/bench_chapter3.py"
        + (" --quick`" if quick else "`")
        + "\n",
        "Machine: " + ", ".join(f"{k}={v}" for k, v in info.items()) + "\n",
    ]

    _log("simulated Lynx-like objects (thesis classes and counts)")
    (X, y), t_sim = _timed(
        lambda: simulate_thesis_classes(counts, sensor="lynx", random_state=0)
    )
    _log(f"  simulated in {t_sim:.1f} s")
    sec, js, res_sim, D_sim = _dataset_section(
        "Simulated Lynx-like objects",
        X,
        y,
        labels,
        groups=POLE_GROUP,
        groups_text="pole-like = lamp_post + traffic_sign + street_light (the thesis')",
        vocabularies=vocabularies,
        n_splits=n_splits,
        metric="accuracy",
    )
    md += sec
    results["simulated"] = js
    png = RESULTS / (
        "chapter3_accuracy_vs_vocabulary" + ("_quick" if quick else "") + ".png"
    )
    RESULTS.mkdir(exist_ok=True)
    plot(
        res_sim,
        vocabularies,
        png,
        "Simulated Lynx-like objects: PFH + BoF, CV accuracy",
        n_splits=n_splits,
    )
    md.append(f"Plot: `benchmarks/results/{png.name}`\n")

    _log("real LiDARNet v1 objects")
    XL, yL, how = _load_lidarnet()
    if XL is None:
        md.append(f"## LiDARNet v1\n\nskipped: {how}\n")
        results["lidarnet"] = {"skipped": how}
    else:
        labels_l = sorted(set(yL.tolist()))
        sec, js, res_l, _ = _dataset_section(
            f"LiDARNet v1 (real, loaded by {how})",
            XL,
            yL,
            labels_l,
            groups=None,
            groups_text="learnt from the 3-fold confusion of the one-step model inside each training fold (confusion_threshold=0.1)",
            vocabularies=vocabularies,
            n_splits=n_splits,
            metric="macro_f1",
        )
        md += sec
        results["lidarnet"] = js
        png_l = RESULTS / (
            "chapter3_lidarnet_vs_vocabulary" + ("_quick" if quick else "") + ".png"
        )
        plot(
            res_l,
            vocabularies,
            png_l,
            "LiDARNet v1: PFH + BoF, CV macro F1",
            metric="macro_f1",
            n_splits=n_splits,
        )
        md.append(f"Plot: `benchmarks/results/{png_l.name}`\n")

    _log("speed: BoF hard encoding vs MiniBatchKMeans.predict")
    sp = speed_ratio(D_sim, n_words=50)
    results["speed"] = sp
    md.append(
        "## Speed (same run, best of 3, interleaved)\n\n"
        f"Hard BoF encoding of {sp['n_descriptors']:,} PFH descriptors on {sp['n_words']} words "
        f"(streamed chunks, per-object histograms included): {sp['ours_s']:.2f} s; "
        f"`MiniBatchKMeans.predict` on the same descriptors (labels only): {sp['peer_s']:.2f} s; "
        f"ratio ours / peer = **{sp['ratio_ours_over_peer']:.2f}**.\n"
    )
    topic = "chapter3" + ("_quick" if quick else "")
    save_results(topic, results, "\n".join(md))
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small, fast run")
    main(quick=ap.parse_args().quick)
