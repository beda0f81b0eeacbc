"""Chapter 5 experiments: end-to-end deep transfer with CDAN (issue 8).

The four rows of the thesis' Table 5-4 on the same target splits:

1. without adaptation   - VoxNet + classifier trained on the labelled source only;
2. CDAN unsupervised    - source labelled + target training part unlabelled;
3. CDAN supervised      - source labelled + target training part labelled;
4. supervised target-only - the target training part alone;

plus MultiClassTrAdaBoost (issue 9) on the 128-d VoxNet features of row 1's
network (source + labelled target training part), side by side.

Scenarios:

- ``sim5``:  simulated Lynx-like (profile scanners on a car) -> Velodyne-like
  (HDL-64E) on the 5 classes both share;
- ``sim14``: the same source (5 classes) -> all 14 Sydney-like target classes
  (the label-set mismatch of the thesis' 5.4.3): target-only classes are
  declared in ``classes`` so the output layer has them, and their per-class
  precision / recall are reported;
- ``dales``: real DALES (airborne) -> LiDARNet (mobile Velodyne) objects on
  the shared classes car, pole and tree ~ bush (skipped when
  ``../shared/data`` is absent).

Accuracy on the held-out target half, macro F1 and per-class precision /
recall are printed and written to ``benchmarks/results/chapter5[_quick].{json,md}``.
Speed is reported as a ratio: time per training sample of the CDAN net over
that of the same network without the adversary, in the same run.

CPU-sized default (``--quick``): 16^3 grids at 0.4 m (the thesis' 6.4 m cube
at a coarser voxel), 12 epochs, tens of objects per class, one torch thread
(this 2-core machine is shared; one thread was faster than two here).
Thesis-sized configuration for a GPU (not run here)::

    python benchmarks/bench_chapter5.py --grid 32 --resolution 0.2 \\
        --epochs 40 --per-class 400 --device cuda --threads 8

(The thesis trains 8 epochs x 5,000 batches of 32 with 18 rotated copies per
object; rotation augmentation is not part of this benchmark.)
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data"
RESULTS = ROOT / "benchmarks" / "results"

SHARED5 = ["car", "pedestrian", "pole", "traffic_sign", "tree"]
SYDNEY14 = [
    "4wd",
    "building",
    "bus",
    "car",
    "pedestrian",
    "pillar",
    "pole",
    "traffic_light",
    "traffic_sign",
    "tree",
    "truck",
    "trunk",
    "ute",
    "van",
]
ROWS = [
    "without adaptation",
    "CDAN unsupervised",
    "CDAN supervised",
    "supervised target-only",
    "MultiClassTrAdaBoost (VoxNet features)",
]


def _versions():
    import sklearn
    import skorch
    import torch

    return {
        "python": platform.python_version(),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpu_count": __import__("os").cpu_count(),
        "numpy": np.__version__,
        "sklearn": sklearn.__version__,
        "torch": torch.__version__,
        "skorch": skorch.__version__,
        "cuda": torch.cuda.is_available(),
    }


def _voxelize(segments, cfg):
    from sklearn_mls import VoxelGridTransformer

    vt = VoxelGridTransformer(
        grid_size=cfg["grid"], resolution=cfg["resolution"], out_of_grid="clip"
    )
    return np.asarray(vt.fit_transform(segments), dtype=np.float32)


def _net(cfg, seed, **kw):
    from sklearn_mls import CDANClassifier

    params = dict(
        max_epochs=cfg["epochs"],
        batch_size=32,
        lr=0.01,
        random_state=seed,
        device=cfg["device"],
    )
    params.update(kw)
    return CDANClassifier(**params)


def _scores(y_true, y_pred, labels):
    from sklearn.metrics import f1_score, precision_recall_fscore_support

    p, r, _, s = precision_recall_fscore_support(
        y_true, y_pred, labels=labels, zero_division=0
    )
    return {
        "accuracy": float(np.mean(np.asarray(y_true) == np.asarray(y_pred))),
        "macro_f1": float(
            f1_score(y_true, y_pred, labels=labels, average="macro", zero_division=0)
        ),
        "precision": {c: float(v) for c, v in zip(labels, p)},
        "recall": {c: float(v) for c, v in zip(labels, r)},
        "support": {c: int(v) for c, v in zip(labels, s)},
    }


def run_scenario(name, Xs, ys, Xt, yt, cfg, seed=0, declare_classes=False):
    """The four Table 5-4 rows (+ TrAdaBoost) on one source -> target pair."""
    from sklearn.model_selection import train_test_split

    from sklearn_mls import UNLABELED_STR

    ys = np.asarray(ys, dtype=object)
    yt = np.asarray(yt, dtype=object)
    it_tr, it_te = train_test_split(
        np.arange(len(yt)), test_size=0.5, stratify=yt, random_state=seed
    )
    Xt_tr, Xt_te, yt_tr, yt_te = Xt[it_tr], Xt[it_te], yt[it_tr], yt[it_te]
    labels = sorted(set(yt))
    all_classes = sorted(set(labels) | set(ys)) if declare_classes else None
    sd = np.r_[np.ones(len(Xs), int), -np.ones(len(Xt_tr), int)]
    X_mix = np.concatenate([Xs, Xt_tr])
    out = {
        "n_source": len(Xs),
        "n_target_train": len(it_tr),
        "n_target_test": len(it_te),
    }
    out["source_classes"] = sorted(set(ys))
    out["target_classes"] = labels
    rows, times, nets = {}, {}, {}

    def fit(row, net, X, y, sample_domain=None):
        t0 = time.perf_counter()
        net.fit(X, y, sample_domain=sample_domain)
        dt = time.perf_counter() - t0
        n_seen = sum(b["train_batch_size"] for e in net.history for b in e["batches"])
        times[row] = {"fit_s": dt, "s_per_sample": dt / max(n_seen, 1)}
        nets[row] = net
        rows[row] = _scores(yt_te, net.predict(Xt_te), labels)
        h = net.history[-1]
        if "train_domain_acc" in h:
            rows[row]["final_domain_acc"] = float(h["train_domain_acc"])
            rows[row]["final_disc_loss"] = float(h["train_disc_loss"])
        print(
            f"  [{name}] {row:<24s} acc={rows[row]['accuracy']:.3f} ({dt:.0f} s)",
            flush=True,
        )

    kw = {"classes": all_classes} if declare_classes else {}
    fit(
        ROWS[0], _net(cfg, seed, adaptation="none", **kw), Xs, ys, np.ones(len(Xs), int)
    )
    y_unsup = np.r_[ys, np.full(len(yt_tr), UNLABELED_STR, dtype=object)].astype(object)
    fit(ROWS[1], _net(cfg, seed, **kw), X_mix, y_unsup, sd)
    fit(ROWS[2], _net(cfg, seed, **kw), X_mix, np.r_[ys, yt_tr].astype(object), sd)
    fit(ROWS[3], _net(cfg, seed, adaptation="none", **kw), Xt_tr, yt_tr)

    try:
        from sklearn_mls import MultiClassTrAdaBoostClassifier
    except (ImportError, AttributeError):  # pragma: no cover
        MultiClassTrAdaBoostClassifier = None
    if MultiClassTrAdaBoostClassifier is not None:
        feats = nets[ROWS[0]]
        Fs, Ft_tr, Ft_te = (
            feats.transform(Xs),
            feats.transform(Xt_tr),
            feats.transform(Xt_te),
        )
        t0 = time.perf_counter()
        tr = MultiClassTrAdaBoostClassifier(random_state=seed)
        tr.fit(np.r_[Fs, Ft_tr], np.r_[ys, yt_tr].astype(object), sample_domain=sd)
        times[ROWS[4]] = {"fit_s": time.perf_counter() - t0}
        rows[ROWS[4]] = _scores(yt_te, tr.predict(Ft_te), labels)
        print(f"  [{name}] TrAdaBoost              acc={rows[ROWS[4]]['accuracy']:.3f}")
    out["rows"] = rows
    out["times"] = times
    base = times[ROWS[0]]["s_per_sample"]
    out["cdan_time_per_sample_ratio"] = times[ROWS[1]]["s_per_sample"] / base
    if declare_classes:
        out["target_only_classes"] = sorted(set(labels) - set(ys))
    return out


def _sim(per_class, cfg, seed):
    from sklearn_mls.datasets import make_street_objects

    src, ys = make_street_objects(
        per_class, classes=SHARED5, sensor="lynx", random_state=seed
    )
    t5, yt5 = make_street_objects(
        per_class, classes=SHARED5, sensor="hdl64e", random_state=seed + 1
    )
    extra = [c for c in SYDNEY14 if c not in SHARED5]
    n14 = max(per_class // 2, 6)
    t14, yt14 = make_street_objects(
        n14, classes=extra, sensor="hdl64e", random_state=seed + 2
    )
    Xs, Xt5, Xt14 = (_voxelize(s, cfg) for s in (src, t5, t14))
    # 14-class target: the extra classes plus n14 objects of each shared class
    keep = np.concatenate([np.flatnonzero(np.asarray(yt5) == c)[:n14] for c in SHARED5])
    Xt_all = np.concatenate([Xt5[keep], Xt14])
    yt_all = np.r_[np.asarray(yt5, dtype=object)[keep], np.asarray(yt14, dtype=object)]
    return (
        Xs,
        np.asarray(ys, dtype=object),
        Xt5,
        np.asarray(yt5, dtype=object),
        Xt_all,
        yt_all,
    )


def _dales_lidarnet(per_class, cfg, seed):
    from sklearn_mls.datasets import load_dales_objects, load_lidarnet

    dales = load_dales_objects(DATA / "dales-objects")
    lidar = load_lidarnet(DATA / "lidarnet-v1")
    rng = np.random.default_rng(seed)

    def pick(target, mapping, n):
        target = np.asarray(target)
        idx = []
        for raw, _ in mapping.items():
            cand = np.flatnonzero(target == raw)
            idx.append(rng.permutation(cand)[:n])
        idx = np.concatenate(idx)
        return idx, np.asarray([mapping[t] for t in target[idx]], dtype=object)

    i_s, ys = pick(
        dales.target, {"car": "car", "pole": "pole", "tree": "tree"}, per_class
    )
    i_t, yt = pick(
        lidar.target, {"car": "car", "pole": "pole", "bush": "tree"}, per_class
    )
    Xs = _voxelize(dales.data[i_s], cfg)
    Xt = _voxelize(lidar.data[i_t], cfg)
    return Xs, ys, Xt, yt


def _markdown(res):
    lines = ["# Chapter 5: CDAN (Table 5-4 rows) and MultiClassTrAdaBoost", ""]
    v = res["versions"]
    lines.append(
        f"Machine: {v['machine']}, {v['cpu_count']} cores, torch {v['torch']}, "
        f"skorch {v['skorch']}, sklearn {v['sklearn']}; config `{res['config']}`; "
        f"total {res['total_s']:.0f} s."
    )
    for name, sc in res["scenarios"].items():
        if "skipped" in sc:
            lines += ["", f"## {name}", "", f"skipped: {sc['skipped']}"]
            continue
        labels = sc["target_classes"]
        lines += [
            "",
            f"## {name}: {sc['description']}",
            "",
            f"source {sc['n_source']} objects ({', '.join(sc['source_classes'])}); "
            f"target train {sc['n_target_train']} / test {sc['n_target_test']}; "
            f"CDAN time per training sample / source-only's: "
            f"{sc['cdan_time_per_sample_ratio']:.2f}x",
            "",
            "| method | accuracy | macro F1 | "
            + " | ".join(f"{c} P/R" for c in labels)
            + " |",
            "|---|---|---|" + "---|" * len(labels),
        ]
        for row, m in sc["rows"].items():
            pr = " | ".join(
                f"{m['precision'][c]:.2f}/{m['recall'][c]:.2f}" for c in labels
            )
            lines.append(
                f"| {row} | {m['accuracy']:.3f} | {m['macro_f1']:.3f} | {pr} |"
            )
        if sc.get("target_only_classes"):
            lines += [
                "",
                "Target-only classes (no source samples): "
                + ", ".join(sc["target_only_classes"]),
            ]
    return "\n".join(lines) + "\n"


def main(quick: bool = True, **overrides) -> dict:
    import torch

    cfg = dict(
        grid=16,
        resolution=0.4,
        epochs=12,
        per_class=40,
        per_class_real=60,
        device="cpu",
        threads=1,
        seed=0,
    )
    if not quick:
        cfg.update(
            grid=24,
            resolution=0.27,
            epochs=25,
            per_class=80,
            per_class_real=80,
            threads=1,
        )
    cfg.update({k: v for k, v in overrides.items() if v is not None})
    torch.set_num_threads(int(cfg["threads"]))
    t_start = time.perf_counter()
    res = {"versions": _versions(), "config": cfg, "scenarios": {}}
    print(json.dumps(res["versions"]))
    print("config", cfg, flush=True)
    seed = int(cfg["seed"])
    # warm-up (lazy torch imports, first-call allocations) outside the timings
    wx = np.zeros((8, 1, cfg["grid"], cfg["grid"], cfg["grid"]), np.float32)
    _net(cfg, 0, max_epochs=1).fit(
        wx, np.tile(["a", "b"], 4), sample_domain=np.repeat([1, -1], 4)
    )

    Xs, ys, Xt5, yt5, Xt14, yt14 = _sim(int(cfg["per_class"]), cfg, seed)
    sc = run_scenario("sim5", Xs, ys, Xt5, yt5, cfg, seed)
    sc["description"] = (
        "simulated Lynx-like -> Velodyne-like (HDL-64E), 5 shared classes"
    )
    res["scenarios"]["sim5"] = sc
    sc = run_scenario("sim14", Xs, ys, Xt14, yt14, cfg, seed, declare_classes=True)
    sc["description"] = (
        "simulated Lynx-like (5 classes) -> Velodyne-like, all 14 "
        "Sydney classes (label-set mismatch)"
    )
    res["scenarios"]["sim14"] = sc
    if (DATA / "dales-objects").is_dir() and (DATA / "lidarnet-v1").is_dir():
        Xs, ys, Xt, yt = _dales_lidarnet(int(cfg["per_class_real"]), cfg, seed)
        sc = run_scenario("dales", Xs, ys, Xt, yt, cfg, seed)
        sc["description"] = (
            "real DALES (airborne) -> LiDARNet (mobile Velodyne): car, pole, tree~bush"
        )
        res["scenarios"]["dales"] = sc
    else:
        res["scenarios"]["dales"] = {"skipped": f"{DATA} not found"}
    res["total_s"] = time.perf_counter() - t_start
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = "chapter5_quick" if quick else "chapter5"
    if seed != 0:
        stem += f"_seed{seed}"
    (RESULTS / f"{stem}.json").write_text(json.dumps(res, indent=1))
    md = _markdown(res)
    (RESULTS / f"{stem}.md").write_text(md)
    print(md)
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="CPU-sized run (minutes)")
    ap.add_argument("--grid", type=int)
    ap.add_argument("--resolution", type=float)
    ap.add_argument("--epochs", type=int)
    ap.add_argument("--per-class", dest="per_class", type=int)
    ap.add_argument("--per-class-real", dest="per_class_real", type=int)
    ap.add_argument("--device")
    ap.add_argument("--threads", type=int)
    ap.add_argument("--seed", type=int)
    a = vars(ap.parse_args())
    main(a.pop("quick"), **a)
