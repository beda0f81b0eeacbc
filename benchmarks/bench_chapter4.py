"""The thesis' Chapter 4 transfer experiments (Tables 4-2 to 4-4 style).

Methods, all boosting depth-2 trees on the same features:

- ``target-only``: scikit-learn AdaBoost (SAMME) on the labelled target samples;
- ``pooled``: AdaBoost on source + labelled target samples as one set;
- ``TrAdaBoost 2(1-e)``, ``TrAdaBoost K(1-e)``, ``TrAdaBoost no corr.``:
  :class:`~sklearn_mls.MultiClassTrAdaBoostClassifier` with
  ``correction="binary"``, ``"multiclass"`` and ``None``.

Experiments:

- ``real``: DALES objects (airborne, source) -> LiDARNet (mobile, target) on the
  shared classes car, pole, tree ~ bush; ``k`` labelled target objects per class
  (k = 5, 10, 20), the other target objects are the test set; repeated over
  seeds (mean +- std over seeds).
- ``simulated``: Lynx-like source (``make_street_objects(sensor="lynx")``, 5
  classes shared with the target) -> Velodyne-HDL-64E-like target of the 14
  Sydney Urban Objects classes with Sydney's per-fold class counts; 4-fold CV
  over the target with :class:`~sklearn_mls.model_selection.PredefinedTargetSplit`
  (every source object in every training set; mean +- std over folds).

Features (``--features``): ``voxnet`` = VoxelGridTransformer + VoxNetFeaturizer
trained on source + labelled target of each split (the thesis' framework),
``pfh`` = PFHExtractor + BagOfFeaturesEncoder fit on source + labelled target,
``shape`` = GlobalShapeFeatures (fast baseline). ``auto`` takes voxnet when it
imports. The output says which was used.

Run ``python benchmarks/bench_chapter4.py [--quick] [--features KIND]
[--experiments real simulated]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import sklearn
from sklearn.ensemble import AdaBoostClassifier
from sklearn.metrics import f1_score
from sklearn.tree import DecisionTreeClassifier

import sklearn_mls
from sklearn_mls import MultiClassTrAdaBoostClassifier, SegmentArray
from sklearn_mls.model_selection import PredefinedTargetSplit

RESULTS = Path(__file__).parent / "results"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SHARED = {"car": "car", "pole": "pole", "tree": "tree", "bush": "tree"}
SIM_SOURCE_CLASSES = ["car", "pedestrian", "pole", "traffic_sign", "tree"]
SYDNEY_TO_SIM = {"traffic_lights": "traffic_light"}
METHODS = [
    "target-only",
    "pooled",
    "TrAdaBoost 2(1-e)",
    "TrAdaBoost K(1-e)",
    "TrAdaBoost no corr.",
]


# ---------------------------------------------------------------- features
def _resolve_features(kind):
    if kind != "auto":
        return kind
    try:
        from sklearn_mls import VoxelGridTransformer, VoxNetFeaturizer  # noqa: F401

        return "voxnet"
    except Exception:  # noqa: BLE001 - any import failure means "not landed"
        pass
    try:
        from sklearn_mls import BagOfFeaturesEncoder, PFHExtractor  # noqa: F401

        return "pfh"
    except Exception:  # noqa: BLE001
        return "shape"


def featurize(kind, X_fit, y_fit, X_all, seed, quick):
    """Fit the feature extractor on (X_fit, y_fit); return features of X_all."""
    if kind == "shape":
        from sklearn_mls import GlobalShapeFeatures

        return GlobalShapeFeatures().fit(X_fit).transform(X_all)
    if kind == "pfh":
        from sklearn.pipeline import make_pipeline

        from sklearn_mls import BagOfFeaturesEncoder, PFHExtractor

        pipe = make_pipeline(
            PFHExtractor(k=10),
            BagOfFeaturesEncoder(n_words=30 if quick else 50, random_state=seed),
        )
        pipe.fit(X_fit)
        return pipe.transform(X_all)
    if kind == "voxnet":
        from sklearn_mls import VoxelGridTransformer, VoxNetFeaturizer

        vox = VoxelGridTransformer(grid_size=24, resolution="fit")
        net = VoxNetFeaturizer(max_epochs=3 if quick else 6, random_state=seed)
        net.fit(vox.fit_transform(X_fit), y_fit)
        return net.transform(vox.transform(X_all))
    raise ValueError(f"unknown features {kind!r}")


# ---------------------------------------------------------------- methods
def run_methods(F_src, y_src, F_tl, y_tl, F_te, y_te, n_estimators, seed):
    """Fit every method; return {method: (macro F1, weighted F1)} (NaN = failed)."""
    base = DecisionTreeClassifier(max_depth=2)
    X_pool, y_pool = np.r_[F_src, F_tl], np.r_[y_src, y_tl]
    sd = np.r_[np.ones(len(y_src), int), -np.ones(len(y_tl), int)]
    out, diag = {}, {}
    for name in METHODS:
        try:
            if name == "target-only":
                clf = AdaBoostClassifier(
                    base, n_estimators=n_estimators, random_state=seed
                )
                clf.fit(F_tl, y_tl)
            elif name == "pooled":
                clf = AdaBoostClassifier(
                    base, n_estimators=n_estimators, random_state=seed
                )
                clf.fit(X_pool, y_pool)
            else:
                corr = {"2(1-e)": "binary", "K(1-e)": "multiclass", "no corr.": None}[
                    name.split(" ", 1)[1]
                ]
                clf = MultiClassTrAdaBoostClassifier(
                    base, n_estimators=n_estimators, correction=corr, random_state=seed
                )
                clf.fit(X_pool, y_pool, sample_domain=sd)
                n_run = len(clf.estimators_)
                diag[name] = {
                    "rounds": n_run,
                    "source_share_first": float(clf.source_weight_share_[0]),
                    "source_share_last": float(clf.source_weight_share_[n_run - 1]),
                }
            pred = clf.predict(F_te)
            out[name] = (
                f1_score(y_te, pred, average="macro"),
                f1_score(y_te, pred, average="weighted"),
            )
        except ValueError as e:  # e.g. first learner worse than chance
            warnings.warn(f"{name} failed: {e}", stacklevel=2)
            out[name] = (np.nan, np.nan)
    return out, diag


def _summary(scores):
    """scores: list of {method: (macro, weighted)} -> rows of mean/std."""
    rows = []
    for m in METHODS:
        a = np.array([s[m] for s in scores], dtype=float)
        ok = ~np.isnan(a[:, 0])
        rows.append(
            {
                "method": m,
                "macro_f1_mean": float(np.nanmean(a[:, 0])) if ok.any() else None,
                "macro_f1_std": float(np.nanstd(a[:, 0])) if ok.any() else None,
                "weighted_f1_mean": float(np.nanmean(a[:, 1])) if ok.any() else None,
                "weighted_f1_std": float(np.nanstd(a[:, 1])) if ok.any() else None,
                "runs": int(len(a)),
                "failed_runs": int((~ok).sum()),
            }
        )
    return rows


def _verdict(rows):
    """Does the default TrAdaBoost beat target-only / lose to pooled?"""
    by = {r["method"]: r for r in rows}
    tr, to, po = by["TrAdaBoost 2(1-e)"], by["target-only"], by["pooled"]
    if tr["macro_f1_mean"] is None:
        return "TrAdaBoost 2(1-e) failed in every run"
    spread = max(tr["macro_f1_std"], to["macro_f1_std"], po["macro_f1_std"])
    d_to = tr["macro_f1_mean"] - to["macro_f1_mean"]
    d_po = tr["macro_f1_mean"] - po["macro_f1_mean"]
    parts = [
        f"vs target-only {d_to:+.3f} ("
        + ("beats" if d_to > 0 else "does NOT beat")
        + ")",
        f"vs pooled {d_po:+.3f} ("
        + ("within/above" if d_po >= -spread else "LOSES beyond")
        + f" the spread {spread:.3f})",
    ]
    return "; ".join(parts)


def _table(title, rows):
    lines = [
        f"### {title}",
        "",
        "| method | macro F1 | weighted F1 | failed runs |",
        "|---|---|---|---|",
    ]
    for r in rows:
        if r["macro_f1_mean"] is None:
            lines.append(
                f"| {r['method']} | failed | failed | {r['failed_runs']}/{r['runs']} |"
            )
            continue
        lines.append(
            f"| {r['method']} | {r['macro_f1_mean']:.3f} +- {r['macro_f1_std']:.3f} | "
            f"{r['weighted_f1_mean']:.3f} +- {r['weighted_f1_std']:.3f} | "
            f"{r['failed_runs']}/{r['runs']} |"
        )
    lines += ["", f"Default TrAdaBoost (2(1-e)) macro-F1: {_verdict(rows)}", ""]
    return lines


# ---------------------------------------------------------------- data
def load_real():
    from sklearn_mls.datasets import load_dales_objects, load_lidarnet

    D = load_dales_objects(DATA / "dales-objects")
    L = load_lidarnet(DATA / "lidarnet-v1")
    ds = np.flatnonzero(np.isin(D.target, list(SHARED)))
    lt = np.flatnonzero(np.isin(L.target, list(SHARED)))
    ys = np.array([SHARED[c] for c in D.target[ds]])
    yt = np.array([SHARED[c] for c in L.target[lt]])
    return D.data[ds], ys, L.data[lt], yt


def _counts(y):
    c, n = np.unique(y, return_counts=True)
    return {str(a): int(b) for a, b in zip(c, n)}


def experiment_real(features, quick, log):
    Xs, ys, Xt, yt = load_real()
    # VoxNet trains one network per (k, seed) on CPU: fewer seeds
    seeds = range(2) if quick else range(3 if features == "voxnet" else 5)
    ks = (5, 10) if quick else (5, 10, 20)
    n_est = 50 if quick else 200
    log(
        f"real: source DALES {len(ys)} objects {_counts(ys)}, "
        f"target LiDARNet {len(yt)} objects {_counts(yt)}"
    )
    out = {}
    for k in ks:
        scores, diags = [], []
        for seed in seeds:
            rng = np.random.RandomState(seed)
            tl = np.concatenate(
                [
                    rng.choice(np.flatnonzero(yt == c), k, replace=False)
                    for c in np.unique(yt)
                ]
            )
            te = np.setdiff1d(np.arange(len(yt)), tl)
            X_fit = SegmentArray.concatenate([Xs, Xt[tl]])
            y_fit = np.r_[ys, yt[tl]]
            t0 = time.perf_counter()
            F = featurize(
                features, X_fit, y_fit, SegmentArray.concatenate([Xs, Xt]), seed, quick
            )
            F_src, F_t = F[: len(ys)], F[len(ys) :]
            s, d = run_methods(F_src, ys, F_t[tl], yt[tl], F_t[te], yt[te], n_est, seed)
            scores.append(s)
            diags.append(d)
            log(
                f"  k={k} seed={seed} ({time.perf_counter() - t0:.0f}s): "
                + ", ".join(f"{m}={v[0]:.3f}" for m, v in s.items())
            )
        out[f"k={k}"] = {
            "rows": _summary(scores),
            "diagnostics": diags,
            "n_test": int(len(yt) - 3 * k),
        }
    return {"n_estimators": n_est, "seeds": list(seeds), "results": out}


def sydney_folds():
    folds = {}
    for f in range(4):
        names = (
            (DATA / "sydney-urban-objects-meta" / "folds" / f"fold{f}.txt")
            .read_text()
            .split()
        )
        for n in names:
            c = n.split(".")[0]
            c = SYDNEY_TO_SIM.get(c, c)
            folds.setdefault(c, []).append(f)
    return {c: np.array(v) for c, v in sorted(folds.items())}


def experiment_simulated(features, quick, log):
    from sklearn_mls.datasets import make_street_objects

    folds = sydney_folds()
    n_src = 20 if quick else 80
    n_est = 50 if quick else 200
    sims = range(1) if quick or features == "voxnet" else range(2)
    out_scores, diags = [], []
    for sim in sims:
        counts = {c: len(v) for c, v in folds.items()}
        if quick:  # a quarter of the objects, same classes and fold structure
            counts = {c: max(4, n // 4) for c, n in counts.items()}
        Xt, yt = make_street_objects(counts, sensor="hdl64e", random_state=100 + sim)
        Xs, ys = make_street_objects(
            n_src, classes=SIM_SOURCE_CLASSES, sensor="lynx", random_state=200 + sim
        )
        rng = np.random.RandomState(sim)
        fold_id = np.empty(len(yt), int)
        for c in counts:
            idx = np.flatnonzero(yt == c)
            ids = folds[c] if not quick else np.arange(len(idx)) % 4
            fold_id[idx] = rng.permutation(ids)[: len(idx)]
        log(
            f"simulated #{sim}: source lynx {len(ys)} objects ({len(SIM_SOURCE_CLASSES)} "
            f"classes), target hdl64e {len(yt)} objects ({len(counts)} classes), "
            f"fold sizes {np.bincount(fold_id).tolist()}"
        )
        X_all = SegmentArray.concatenate([Xs, Xt])
        y_all = np.r_[ys, yt]
        sd = np.r_[np.ones(len(ys), int), -np.ones(len(yt), int)]
        cv = PredefinedTargetSplit(np.r_[np.full(len(ys), -1), fold_id])
        for f, (train, test) in enumerate(cv.split(X_all, y_all, sample_domain=sd)):
            t0 = time.perf_counter()
            F = featurize(
                features, X_all[train], y_all[train], X_all, 10 * sim + f, quick
            )
            tl = train[sd[train] < 0]
            s, d = run_methods(
                F[: len(ys)],
                ys,
                F[tl],
                y_all[tl],
                F[test],
                y_all[test],
                n_est,
                10 * sim + f,
            )
            out_scores.append(s)
            diags.append(d)
            log(
                f"  sim={sim} fold={f} ({time.perf_counter() - t0:.0f}s): "
                + ", ".join(f"{m}={v[0]:.3f}" for m, v in s.items())
            )
    return {
        "n_estimators": n_est,
        "n_source_per_class": n_src,
        "results": {"4-fold": {"rows": _summary(out_scores), "diagnostics": diags}},
    }


# ---------------------------------------------------------------- main
def main(
    quick: bool = False, features: str = "auto", experiments=("real", "simulated")
) -> dict:
    features = _resolve_features(features)
    info = {
        "machine": f"{platform.machine()} ({platform.system()})",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "sklearn": sklearn.__version__,
        "sklearn_mls": sklearn_mls.__version__,
        "features": features,
        "quick": quick,
    }
    print(" ".join(f"{k}={v}" for k, v in info.items()), flush=True)
    result = {"info": info}
    md = [
        "# Chapter 4 transfer experiments",
        "",
        "`" + " ".join(f"{k}={v}" for k, v in info.items()) + "`",
        "",
    ]
    logs = []

    def log(msg):
        print(msg, flush=True)
        logs.append(msg)

    if "real" in experiments:
        if not (DATA / "dales-objects").exists() or not (DATA / "lidarnet-v1").exists():
            log(f"real: skipped, no data under {DATA}")
        else:
            r = experiment_real(features, quick, log)
            result["real"] = r
            md += [
                f"## Real: DALES -> LiDARNet (car, pole, tree~bush), features={features}, "
                f"{r['n_estimators']} rounds, seeds {r['seeds']}",
                "",
            ]
            for key, v in r["results"].items():
                md += _table(
                    f"{key} labelled target objects per class "
                    f"(test: {v['n_test']} target objects)",
                    v["rows"],
                )
    if "simulated" in experiments:
        r = experiment_simulated(features, quick, log)
        result["simulated"] = r
        md += [
            f"## Simulated: Lynx (5 classes) -> HDL-64E (14 Sydney classes), "
            f"features={features}, {r['n_estimators']} rounds, 4-fold Sydney CV",
            "",
        ]
        md += _table(
            "4-fold CV over the target (mean +- std over folds)",
            r["results"]["4-fold"]["rows"],
        )
    md += ["## Log", "", "```", *logs, "```", ""]
    text = "\n".join(md)
    print(text)
    suffix = ("_quick" if quick else "") + (
        "" if features == "voxnet" else f"_{features}"
    )
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"chapter4{suffix}.json").write_text(
        json.dumps(result, indent=2, default=str)
    )
    (RESULTS / f"chapter4{suffix}.md").write_text(text)
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--quick", action="store_true", help="fewer seeds, k, rounds, objects"
    )
    p.add_argument(
        "--features", default="auto", choices=["auto", "voxnet", "pfh", "shape"]
    )
    p.add_argument(
        "--experiments",
        nargs="+",
        default=["real", "simulated"],
        choices=["real", "simulated"],
    )
    a = p.parse_args()
    main(a.quick, a.features, tuple(a.experiments))
