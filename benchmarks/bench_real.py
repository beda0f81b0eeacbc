"""Feature sets x classifiers on real and simulated street objects.

Chooses the defaults of :func:`sklearn_mls.pipeline.make_segment_classifier`
(what ``sklearn-mls train`` fits) by measurement. Feature sets:

- ``pfh_k6``: the thesis' PFH (k = 6) + bag of features (50 words, hard);
- ``fpfh_bof``: FPFH at radii 0.25 and 0.5 m + soft bag of features (20
  words per radius);
- ``shape``: :class:`~sklearn_mls.GlobalShapeFeatures`;
- ``seg_shape``: :class:`~sklearn_mls.SegmentFeatures` shape part alone
  (``surface_k=0``; without the point count), the former default;
- ``seg``: :class:`~sklearn_mls.SegmentFeatures` defaults (the shape part
  and the surface part: normals and surface variation of 20-point
  neighbourhoods);
- ``seg_height``: ``seg`` + height quantiles + vertical profile (8 bins);
- ``seg_all``: ``seg_height`` + width profile of 4 slices + occupancy;
- ``seg_fpfh``: ``seg`` + FPFH bag of features (``local="fpfh"``; not in
  ``--quick``).

Classifiers: ``rf`` (random forest, 300 trees), ``et`` (extra trees, 300),
``hgb`` (histogram gradient boosting), ``svm`` (standardised RBF SVM, C=10).

Experiments (macro-F1 and accuracy, pooled over folds):

- ``lidarnet``: LiDARNet 5-fold stratified CV (real mobile lidar, 4 classes);
  objects that appear twice in the folder (identical points) stay in one
  fold (:func:`sklearn_mls.model_selection.duplicate_groups`);
- ``dales``: DALES objects 5-fold (real airborne lidar, 5 classes), grouped
  the same way;
- ``dales->lidarnet``: trained on DALES, tested on LiDARNet (car, pole,
  tree ~ bush);
- ``sim_lynx``, ``sim_hdl64e``: simulated objects, 5-fold;
- ``sim_hdl64e->lidarnet``: trained on simulated HDL-64E objects (car,
  pedestrian, pole, tree), tested on LiDARNet (bush as tree).

Local descriptors are label-free, so they are computed once per data set
(their time is reported per object); every learnt step (vocabularies,
classifiers) is fitted on the training fold only. ``fit`` time per object is
the feature fitting plus the classifier fit, divided by the training objects;
``predict`` time per object the feature extraction plus prediction.

A calibration table compares the default classifier's probabilities with and
without :class:`~sklearn.calibration.CalibratedClassifierCV` (log-loss, Brier
score) on the real rows.

Bounded for a shared 2-core machine: 8 simulated objects per class (16
classes), vocabularies fitted on 20,000 descriptors with one k-means start,
50 boosting rounds, radius FPFH only on the real sets. ``--quick``: 5
simulated objects per class, no radius FPFH at all. Run ``python benchmarks/bench_real.py [--quick]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import (
    ExtraTreesClassifier,
    HistGradientBoostingClassifier,
    RandomForestClassifier,
)
from sklearn.metrics import accuracy_score, f1_score, log_loss
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

try:
    from . import _common
except ImportError:  # run as a script
    import _common

from sklearn_mls import (
    BagOfFeaturesEncoder,
    GlobalShapeFeatures,
    PFHExtractor,
    SegmentArray,
    SegmentFeatures,
)
from sklearn_mls.datasets import load_dales_objects, load_lidarnet, make_street_objects
from sklearn_mls.model_selection import duplicate_groups

DALES_SHARED, SIM_SHARED = _common.DALES_SHARED, _common.SIM_SHARED
DATA, RESULTS = _common.DATA, _common.RESULTS
machine_info, print_machine = _common.machine_info, _common.print_machine
save_results = _common.save_results

SEED = 0
FEATURES = ("pfh_k6", "fpfh_bof", "shape", "seg_shape", "seg", "seg_height", "seg_all")
LOCAL_FEATURES = ("seg_fpfh",)
CLASSIFIERS = {
    "rf": lambda: RandomForestClassifier(300, random_state=SEED, n_jobs=1),
    "et": lambda: ExtraTreesClassifier(300, random_state=SEED, n_jobs=1),
    "hgb": lambda: HistGradientBoostingClassifier(random_state=SEED),
    "svm": lambda: make_pipeline(StandardScaler(), SVC(C=10.0)),
}
RADII = (0.25, 0.5)
# vocabulary fitting budget (quick mode lowers it)
BOF = {"max_descriptors": 50_000, "n_init": 3}


# -------------------------------------------------------------- features
class Featurizer:
    """Label-free descriptors once per data set; learnt steps per fold."""

    def __init__(self, name, X):
        self.name = name
        t0 = time.perf_counter()
        self.global_ = None
        self.local = []  # (RaggedArray, n_words, assignment)
        if name == "pfh_k6":
            d = PFHExtractor(k=6, n_bins=5).fit(X).transform(X)
            self.local = [(d, 50, "hard")]
        elif name in ("fpfh_bof", "seg_fpfh"):
            for r in RADII:
                d = PFHExtractor(radius=r, feature="fpfh").fit(X).transform(X)
                self.local.append((d, 20, "soft"))
        if name == "shape":
            self.global_ = GlobalShapeFeatures().fit_transform(X)
        elif name == "seg_shape":
            self.global_ = SegmentFeatures(surface_k=0).fit_transform(X)
        elif name in ("seg", "seg_fpfh"):
            self.global_ = SegmentFeatures().fit_transform(X)
        elif name == "seg_height":
            self.global_ = SegmentFeatures(
                height_quantiles=True, height_bins=8
            ).fit_transform(X)
        elif name == "seg_all":
            self.global_ = SegmentFeatures(
                height_quantiles=True, height_bins=8, n_slices=4, occupancy=True
            ).fit_transform(X)
        self.time_per_object = (time.perf_counter() - t0) / len(X)

    def split(self, train, test):
        """Features of the train and test objects; vocabulary fit seconds."""
        parts_tr, parts_te = [], []
        if self.global_ is not None:
            parts_tr.append(self.global_[train])
            parts_te.append(self.global_[test])
        t0 = time.perf_counter()
        for d, n_words, assignment in self.local:
            enc = BagOfFeaturesEncoder(
                n_words, assignment=assignment, random_state=SEED, **BOF
            ).fit(d[train])
            parts_tr.append(enc.transform(d[train]))
            parts_te.append(enc.transform(d[test]))
        return np.hstack(parts_tr), np.hstack(parts_te), time.perf_counter() - t0


def featurize(X, names):
    out = {}
    for name in names:
        out[name] = Featurizer(name, X)
        print(f"  {name}: {out[name].time_per_object * 1e3:.2f} ms/object", flush=True)
    return out


# ------------------------------------------------------------ evaluation
def _run(clf_name, Ftr, ytr, Fte):
    clf = CLASSIFIERS[clf_name]()
    t0 = time.perf_counter()
    clf.fit(Ftr, ytr)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = clf.predict(Fte)
    return pred, t_fit, time.perf_counter() - t0


def evaluate(feats, splits, y_train_all, y_test_all, n_objects):
    """Rows of one experiment over ``splits`` (list of train, test index)."""
    rows = []
    for fname, fz in feats.items():
        acc = {c: ([], [], 0.0, 0.0) for c in CLASSIFIERS}
        n_tr = n_te = 0
        for train, test in splits:
            # vocabularies fitted once per fold, shared by the classifiers
            Ftr, Fte, t_voc = fz.split(train, test)
            n_tr += len(train)
            n_te += len(test)
            for cname in CLASSIFIERS:
                yt, yp, tf, tp = acc[cname]
                pred, t_fit, t_pred = _run(cname, Ftr, y_train_all[train], Fte)
                yt.append(y_test_all[test])
                yp.append(pred)
                acc[cname] = (yt, yp, tf + t_fit + t_voc, tp + t_pred)
        for cname, (yt, yp, t_fit, t_pred) in acc.items():
            yt, yp = np.concatenate(yt), np.concatenate(yp)
            rows.append(
                {
                    "features": fname,
                    "classifier": cname,
                    "accuracy": float(accuracy_score(yt, yp)),
                    "macro_f1": float(
                        f1_score(yt, yp, average="macro", labels=np.unique(yt))
                    ),
                    "fit_ms_per_object": 1e3 * (t_fit / n_tr + fz.time_per_object),
                    "predict_ms_per_object": 1e3 * (t_pred / n_te + fz.time_per_object),
                    "n_objects": int(n_objects),
                }
            )
            print(
                f"    {fname:15s} {cname:4s} acc {rows[-1]['accuracy']:.3f} "
                f"F1 {rows[-1]['macro_f1']:.3f}",
                flush=True,
            )
    return rows


def cv_splits(y, n_splits=5, groups=None):
    """Stratified folds; identical objects (``groups``) in the same fold."""
    if groups is None:
        cv = StratifiedKFold(n_splits, shuffle=True, random_state=SEED)
    else:
        cv = StratifiedGroupKFold(n_splits, shuffle=True, random_state=SEED)
    return list(cv.split(np.zeros(len(y)), y, groups))


def transfer(Xs, ys, Xt, yt, names):
    """Train on (Xs, ys), test on (Xt, yt): one split over the stacked sets."""
    X = SegmentArray.concatenate(
        [
            SegmentArray(Xs.points[:, :3], Xs.offsets),
            SegmentArray(Xt.points[:, :3], Xt.offsets),
        ]
    )
    y = np.concatenate([ys, yt])
    train = np.arange(len(ys))
    test = np.arange(len(ys), len(y))
    return featurize(X, names), [(train, test)], y, y


def _map(X, y, mapping):
    keep = np.flatnonzero(np.isin(y, list(mapping)))
    return X[keep], np.asarray([mapping[c] for c in y[keep]])


# ----------------------------------------------------------- calibration
def calibration(feats, splits, y, name):
    """Log-loss and Brier score of RF (raw and calibrated) and ET."""
    rows = []
    fz = feats["seg"]
    classes = np.unique(y[np.concatenate([s[0] for s in splits])])
    models = {
        "rf": lambda: RandomForestClassifier(300, random_state=SEED, n_jobs=1),
        "et": lambda: ExtraTreesClassifier(300, random_state=SEED, n_jobs=1),
        "rf+sigmoid": lambda: CalibratedClassifierCV(
            RandomForestClassifier(300, random_state=SEED, n_jobs=1),
            method="sigmoid",
            cv=3,
        ),
        "rf+isotonic": lambda: CalibratedClassifierCV(
            RandomForestClassifier(300, random_state=SEED, n_jobs=1),
            method="isotonic",
            cv=3,
        ),
    }
    for mname, make in models.items():
        P, Y, pred = [], [], []
        for train, test in splits:
            Ftr, Fte, _ = fz.split(train, test)
            m = make().fit(Ftr, y[train])
            p = m.predict_proba(Fte)
            P.append(p)
            Y.append(y[test])
            pred.append(m.classes_[p.argmax(1)])
        P, Y, pred = np.vstack(P), np.concatenate(Y), np.concatenate(pred)
        onehot = (Y[:, None] == classes[None, :]).astype(float)
        rows.append(
            {
                "experiment": name,
                "model": mname,
                "log_loss": float(log_loss(Y, P, labels=classes)),
                "brier": float(np.mean(np.sum((P - onehot) ** 2, axis=1))),
                "macro_f1": float(f1_score(Y, pred, average="macro")),
                "mean_confidence": float(P.max(1).mean()),
                "accuracy": float(np.mean(pred == Y)),
            }
        )
        print(f"    {mname:12s} " + str(rows[-1]), flush=True)
    return rows


# ------------------------------------------------------------------ main
def main(quick: bool = False) -> dict:
    info = print_machine(machine_info())
    t_start = time.perf_counter()
    names = FEATURES[:1] + FEATURES[2:] if quick else FEATURES + LOCAL_FEATURES
    n_sim = 5 if quick else 8
    # bounded for a shared 2-core machine (about 10-15 min in full mode)
    BOF.update(max_descriptors=20_000, n_init=1)
    CLASSIFIERS["hgb"] = lambda: HistGradientBoostingClassifier(
        max_iter=50, random_state=SEED
    )
    results = {"machine": info, "quick": quick, "rows": {}, "calibration": []}

    Xl, yl = load_lidarnet(DATA / "lidarnet-v1", return_X_y=True)
    Xd, yd = load_dales_objects(DATA / "dales-objects", return_X_y=True)
    # warm the numba kernels outside the timings
    PFHExtractor(k=6).fit(Xl[:3]).transform(Xl[:3])
    PFHExtractor(radius=0.25, feature="fpfh").fit(Xl[:3]).transform(Xl[:3])

    def record(name, feats, splits, ytr, yte, n):
        print(f"== {name}", flush=True)
        results["rows"][name] = evaluate(feats, splits, ytr, yte, n)

    print("== features lidarnet", flush=True)
    fl = featurize(Xl, names)
    gl = duplicate_groups(Xl)
    results["distinct_objects"] = {"lidarnet": [int(gl.max()) + 1, len(yl)]}
    sl = cv_splits(yl, groups=gl)
    record("lidarnet", fl, sl, yl, yl, len(yl))
    results["calibration"] += calibration(fl, sl, yl, "lidarnet")

    print("== features dales", flush=True)
    fd = featurize(Xd, names)
    gd = duplicate_groups(Xd)
    results["distinct_objects"]["dales"] = [int(gd.max()) + 1, len(yd)]
    record("dales", fd, cv_splits(yd, groups=gd), yd, yd, len(yd))

    Xs, ys = _map(Xd, yd, DALES_SHARED)
    Xt, yt = _map(Xl, yl, DALES_SHARED)
    f, s, ytr, yte = transfer(Xs, ys, Xt, yt, names)
    record("dales->lidarnet", f, s, ytr, yte, len(yt))

    # radius descriptors on the dense simulated objects are slow: only the
    # kNN-based thesis path among the local ones runs there
    sim_names = [n for n in names if n not in ("fpfh_bof", "seg_fpfh")]
    for sensor in ("lynx", "hdl64e"):
        Xsim, ysim = make_street_objects(n_sim, sensor=sensor, random_state=SEED)
        print(f"== features sim_{sensor}", flush=True)
        fs = featurize(Xsim, sim_names)
        record(f"sim_{sensor}", fs, cv_splits(ysim), ysim, ysim, len(ysim))

    sim_classes = ["car", "pedestrian", "pole", "tree"]
    Xsim, ysim = make_street_objects(
        {c: 3 * n_sim for c in sim_classes}, sensor="hdl64e", random_state=SEED + 1
    )
    Xt, yt = _map(Xl, yl, SIM_SHARED)
    f, s, ytr, yte = transfer(Xsim, ysim, Xt, yt, sim_names)
    record("sim_hdl64e->lidarnet", f, s, ytr, yte, len(yt))
    splits_sr = s
    results["calibration"] += calibration(f, splits_sr, ytr, "sim_hdl64e->lidarnet")

    results["total_s"] = time.perf_counter() - t_start
    topic = "real_quick" if quick else "real"
    save_results(topic, results, markdown(results))
    plot(results, topic)
    return results


def markdown(results):
    lines = [
        "# Feature sets x classifiers on real and simulated street objects",
        "",
        f"Machine: {results['machine']['processor']}, "
        f"{results['machine']['cpu_count']} cores (shared); "
        f"{'quick' if results['quick'] else 'full'} mode; "
        f"total {results['total_s']:.0f} s. Produced by `benchmarks/bench_real.py`.",
        "",
    ]
    for name, (distinct, n) in results.get("distinct_objects", {}).items():
        lines.append(
            f"- {name}: {distinct} distinct objects among {n} files; identical "
            "ones stay in one fold."
        )
    lines.append("")
    lines += [
        "## The default (`seg` + `rf`, what `sklearn-mls train` fits) vs the best",
        "",
        "| experiment | default macro-F1 | best | best macro-F1 | best predict "
        "ms/object |",
        "|---|---|---|---|---|",
    ]
    for exp, rows in results["rows"].items():
        d = next(r for r in rows if r["features"] == "seg" and r["classifier"] == "rf")
        b = max(rows, key=lambda r: r["macro_f1"])
        lines.append(
            f"| {exp} | {d['macro_f1']:.3f} | {b['features']} + {b['classifier']} "
            f"| {b['macro_f1']:.3f} | {b['predict_ms_per_object']:.2f} |"
        )
    lines.append("")
    for exp, rows in results["rows"].items():
        lines += [
            f"## {exp} ({rows[0]['n_objects']} test objects)",
            "",
            "| features | classifier | accuracy | macro-F1 | fit ms/object | "
            "predict ms/object |",
            "|---|---|---|---|---|---|",
        ]
        best = max(r["macro_f1"] for r in rows)
        for r in rows:
            mark = " **best**" if r["macro_f1"] == best else ""
            lines.append(
                f"| {r['features']} | {r['classifier']} | {r['accuracy']:.3f} | "
                f"{r['macro_f1']:.3f}{mark} | {r['fit_ms_per_object']:.2f} | "
                f"{r['predict_ms_per_object']:.2f} |"
            )
        lines.append("")
    lines += [
        "## Probability calibration (SegmentFeatures defaults)",
        "",
        "| experiment | model | log-loss | Brier | mean confidence | accuracy | "
        "macro-F1 |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results["calibration"]:
        lines.append(
            f"| {r['experiment']} | {r['model']} | {r['log_loss']:.3f} | "
            f"{r['brier']:.3f} | {r['mean_confidence']:.3f} | {r['accuracy']:.3f} "
            f"| {r['macro_f1']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def plot(results, topic):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return

    exps = list(results["rows"])
    feats = list(dict.fromkeys(r["features"] for e in exps for r in results["rows"][e]))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / len(feats)
    for i, f in enumerate(feats):
        vals = [
            max(
                (r["macro_f1"] for r in results["rows"][e] if r["features"] == f),
                default=np.nan,  # feature set not run on this experiment
            )
            for e in exps
        ]
        ax.bar(np.arange(len(exps)) + i * width, vals, width, label=f)
    ax.set_xticks(np.arange(len(exps)) + 0.4 - width / 2)
    ax.set_xticklabels(exps, rotation=15)
    ax.set_ylabel("macro-F1 (best classifier)")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title("Feature sets on real and simulated street objects")
    fig.tight_layout()
    fig.savefig(RESULTS / f"{topic}.png", dpi=100)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true")
    main(p.parse_args().quick)
