"""VoxNet: training throughput vs bare PyTorch, inference time, CV baselines.

1. CPU training throughput (samples/s, batch 32, 32^3 grids) of
   ``VoxNetFeaturizer`` vs a bare PyTorch loop over the same module, the same
   optimiser and the same torch threads, interleaved in one run.
2. Inference on 1,000 segments: voxelise + forward.
3. Baselines: 5-fold stratified CV macro / weighted F1 of VoxNet on the real
   LiDARNet objects and on simulated HDL-64E objects with the 14 Sydney
   classes (counts of the Sydney fold files), without / with rotation
   augmentation, and with test-time voting.

CPU-sized configuration (the default; minutes on 2 cores): 16^3 grids at
0.4 m (the thesis' 6.4 m cube), at most 30 epochs (12 with --quick) with
early stopping, augmentation ``"random"`` over 18
rotations (one random rotated copy per sample per epoch, so an epoch costs
the same as without augmentation). Thesis-sized configuration on a GPU
(8 epochs x ~5,000 batches of 32 on 32^3 grids at 0.2 m, every one of the 18
rotations each epoch)::

    python benchmarks/bench_voxnet.py --thesis --device cuda

    python benchmarks/bench_voxnet.py [--quick] [--threads N] [--skip-cv]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import DATA, print_machine, save_results  # noqa: E402

# The Sydney Urban Objects class names -> the simulator's labels
SYDNEY_TO_SIM = {
    "4wd": "4wd",
    "building": "building",
    "bus": "bus",
    "car": "car",
    "pedestrian": "pedestrian",
    "pillar": "pillar",
    "pole": "pole",
    "traffic_lights": "traffic_light",
    "traffic_sign": "traffic_sign",
    "tree": "tree",
    "truck": "truck",
    "trunk": "trunk",
    "ute": "ute",
    "van": "van",
}
# objects per class in the four Sydney fold files (588 in all), used when the
# metadata folder is absent
SYDNEY_COUNTS = {
    "4wd": 21, "building": 20, "bus": 16, "car": 88, "pedestrian": 152,
    "pillar": 20, "pole": 21, "traffic_lights": 47, "traffic_sign": 51,
    "tree": 34, "truck": 12, "trunk": 55, "ute": 16, "van": 35,
}  # fmt: skip


def sydney_counts():
    folds = DATA / "sydney-urban-objects-meta" / "folds"
    if not folds.is_dir():
        return dict(SYDNEY_COUNTS), "built-in copy"
    counts = {}
    for f in sorted(folds.glob("fold*.txt")):
        for line in f.read_text().split():
            name = line.strip().split(".")[0]
            if name:
                counts[name] = counts.get(name, 0) + 1
    return counts, str(folds)


# ----------------------------------------------------------------- helpers
def _objects_for_speed(n, seed=0):
    """Voxelised box / pole / blob objects: realistic sparse 32^3 grids."""
    from sklearn_mls import SegmentArray

    rng = np.random.default_rng(seed)
    segs, y = [], []
    for i in range(n):
        k = i % 4
        m = int(rng.integers(300, 3000))
        size = [(4, 1.8, 1.5), (0.2, 0.2, 5), (1.5, 1.5, 2.5), (0.6, 0.5, 1.8)][k]
        p = rng.uniform(0, 1, (m, 3)) * size
        segs.append(p)
        y.append(k)
    return SegmentArray.from_list(segs), np.array(y)


def bare_torch_epoch(X, y, batch_size, seed, lr, n_classes):
    """Reference: a plain PyTorch training loop (same module, optimiser)."""
    import torch

    from sklearn_mls.deep import VoxNetModule

    torch.manual_seed(seed)
    module = VoxNetModule(n_classes, grid_size=X.shape[-1])
    opt = torch.optim.Adam(module.parameters(), lr=lr)
    crit = torch.nn.CrossEntropyLoss()
    Xt = torch.from_numpy(X)
    yt = torch.from_numpy(y.astype(np.int64))
    gen = torch.Generator().manual_seed(seed)
    module.train()
    t0 = time.perf_counter()
    c0 = time.process_time()
    perm = torch.randperm(len(Xt), generator=gen)
    for s in range(0, len(Xt), batch_size):
        idx = perm[s : s + batch_size]
        opt.zero_grad()
        loss = crit(module(Xt[idx]), yt[idx])
        loss.backward()
        opt.step()
        loss.item()
    return time.perf_counter() - t0, time.process_time() - c0


def skorch_epoch(X, y, batch_size, seed, lr, **kw):
    from sklearn_mls.deep import VoxNetFeaturizer

    net = VoxNetFeaturizer(
        max_epochs=1,
        batch_size=batch_size,
        lr=lr,
        train_split=None,
        early_stopping=False,
        random_state=seed,
        **kw,
    )
    t0 = time.perf_counter()
    c0 = time.process_time()
    net.fit(X, y)
    # whole fit incl. set-up (wall, CPU), the epoch as skorch's EpochTimer saw it
    return (
        (time.perf_counter() - t0, time.process_time() - c0),
        net.history[-1, "dur"],
        net,
    )


def throughput(quick, threads):
    import torch

    from sklearn_mls import VoxelGridTransformer

    n = 192 if quick else 512
    rounds = 2 if quick else 3
    segs, y = _objects_for_speed(n)
    vt = VoxelGridTransformer(32, 0.2)
    X = vt.fit_transform(segs)
    lazy = VoxelGridTransformer(32, 0.2, n_rotations=18).fit_transform(segs)
    torch.set_num_threads(threads)
    # warm-up (first-call allocations, numba compilation of the loader path)
    bare_torch_epoch(X[:64], y[:64], 32, 0, 8e-4, 4)
    skorch_epoch(X[:64], y[:64], 32, 0, 8e-4)
    skorch_epoch(lazy[:64], y[:64], 32, 0, 8e-4, augment="random")
    keys = ("bare", "net_fit", "net_epoch", "lazy_fit", "lazy_epoch")
    t = {k: [] for k in keys}
    cpu = {k: [] for k in ("bare", "net_fit", "lazy_fit")}
    net = None
    for r in range(rounds):  # interleaved, so load changes hit all alike
        wall, c = bare_torch_epoch(X, y, 32, r, 8e-4, 4)
        t["bare"].append(wall)
        cpu["bare"].append(c)
        (wall, c), ep_s, net = skorch_epoch(X, y, 32, r, 8e-4)
        t["net_fit"].append(wall)
        cpu["net_fit"].append(c)
        t["net_epoch"].append(ep_s)
        (wall, c), ep_s, _ = skorch_epoch(lazy, y, 32, r, 8e-4, augment="random")
        t["lazy_fit"].append(wall)
        cpu["lazy_fit"].append(c)
        t["lazy_epoch"].append(ep_s)
    names = {
        "bare": "bare PyTorch loop (peer)",
        "net_epoch": "VoxNetFeaturizer, dense grids (epoch)",
        "net_fit": "VoxNetFeaturizer, dense grids (whole fit() incl. set-up)",
        "lazy_epoch": "VoxNetFeaturizer, lazy + on-the-fly rotation (epoch)",
        "lazy_fit": "VoxNetFeaturizer, lazy + on-the-fly rotation (whole fit())",
    }
    sps = {names[k]: n / min(v) for k, v in t.items()}
    cpu_sps = {names[k]: n / min(v) for k, v in cpu.items()}
    bare = sps[names["bare"]]
    ratios = {k: n / min(t[k]) / bare for k in names if k != "bare"}
    cpu_ratios = {k: min(cpu["bare"]) / min(cpu[k]) for k in cpu if k != "bare"}
    print(f"training throughput, {n} samples, batch 32, 32^3, {threads} thread(s):")
    for k, v in sps.items():
        c = cpu_sps.get(k)
        extra = "" if c is None else f"; per CPU-second {c:6.1f} samples/s"
        print(f"  {k:60s} {v:7.1f} samples/s  ratio {v / bare:.3f}{extra}")
    print(f"  CPU-time ratios (bare CPU s / net CPU s): {cpu_ratios}")
    return {
        "n_samples": n,
        "threads": threads,
        "rounds": rounds,
        "seconds": t,
        "cpu_seconds": cpu,
        "samples_per_s": sps,
        "samples_per_cpu_s": cpu_sps,
        "ratio": ratios["net_epoch"],
        "ratios": ratios,
        "cpu_ratios": cpu_ratios,
    }, net


def inference(net, n_segments=1000):
    from sklearn_mls import VoxelGridTransformer

    segs, _ = _objects_for_speed(n_segments, seed=1)
    vt = VoxelGridTransformer(32, 0.2).fit(segs)
    vt.transform(segs[:2])
    t0 = time.perf_counter()
    grids = vt.transform(segs)
    t1 = time.perf_counter()
    net.predict_proba(grids)
    t2 = time.perf_counter()
    feats = net.transform(grids)
    t3 = time.perf_counter()
    res = {
        "n_segments": n_segments,
        "n_points": int(segs.n_points),
        "voxelise_s": t1 - t0,
        "forward_s": t2 - t1,
        "total_s": t2 - t0,
        "transform_features_s": t3 - t2,
        "feature_shape": list(feats.shape),
    }
    print(
        f"inference on {n_segments} segments ({segs.n_points / 1e6:.2f} M points): "
        f"voxelise {res['voxelise_s']:.2f} s + forward {res['forward_s']:.2f} s = "
        f"{res['total_s']:.2f} s ({n_segments / res['total_s']:.0f} segments/s); "
        f"transform (128-d) {res['transform_features_s']:.2f} s"
    )
    return res


# --------------------------------------------------------------- baselines
def load_datasets(quick):
    from sklearn_mls.datasets import load_lidarnet, make_street_objects

    out = {}
    root = DATA / "lidarnet-v1"
    if root.is_dir():
        X, y = load_lidarnet(root, return_X_y=True)
        out["LiDARNet (real, 4 classes)"] = (X, np.asarray(y))
    counts, src = sydney_counts()
    sim_counts = {SYDNEY_TO_SIM[k]: v for k, v in counts.items()}
    X, y = make_street_objects(
        n_samples_per_class=sim_counts, sensor="hdl64e", random_state=0
    )
    out[f"simulated HDL-64E, 14 Sydney classes ({sum(sim_counts.values())})"] = (
        X,
        np.asarray(y),
    )
    return out, src


def cv_baselines(quick, threads, thesis=False, device="cpu"):
    from sklearn.metrics import f1_score
    from sklearn.model_selection import StratifiedKFold

    from sklearn_mls import VoxelGridTransformer
    from sklearn_mls.deep import VoxNetFeaturizer

    if thesis:
        grid, res, epochs, augment = 32, 0.2, 8, "all"
    else:
        grid, res, epochs, augment = 16, 0.4, (12 if quick else 30), "random"
    n_rot = 18
    datasets, counts_src = load_datasets(quick)
    rows = []
    for name, (X, y) in datasets.items():
        skf = StratifiedKFold(5, shuffle=True, random_state=0)
        pred = {k: np.empty(len(y), dtype=object) for k in ("none", "aug", "aug+vote")}
        t0 = time.perf_counter()
        for fold, (tr, te) in enumerate(skf.split(np.zeros(len(y)), y)):
            base = dict(
                max_epochs=epochs,
                random_state=fold,
                n_threads=threads,
                device=device,
                class_weight="balanced",
                train_split=0.15,
                patience=6,
            )
            vt = VoxelGridTransformer(grid, res).fit(X)
            net = VoxNetFeaturizer(**base).fit(vt.transform(X[tr]), y[tr])
            pred["none"][te] = net.predict(vt.transform(X[te]))
            vr = VoxelGridTransformer(grid, res, n_rotations=n_rot).fit(X)
            net = VoxNetFeaturizer(**base, augment=augment).fit(
                vr.transform(X[tr]), y[tr]
            )
            lz = vr.transform(X[te])
            pred["aug"][te] = net.predict(lz)
            pred["aug+vote"][te] = net.predict(lz, vote=True)
            print(
                f"  {name}: fold {fold + 1}/5 done ({time.perf_counter() - t0:.0f} s)"
            )
        for k, p in pred.items():
            p = p.astype(y.dtype)
            rows.append(
                {
                    "dataset": name,
                    "config": {
                        "none": "no augmentation",
                        "aug": f"rotation augmentation ({n_rot}, {augment})",
                        "aug+vote": f"augmentation + voting over {n_rot}",
                    }[k],
                    "macro_f1": f1_score(y, p, average="macro"),
                    "weighted_f1": f1_score(y, p, average="weighted"),
                    "accuracy": float(np.mean(p == y)),
                    "n": len(y),
                    "seconds": time.perf_counter() - t0,
                }
            )
            r = rows[-1]
            print(
                f"  {name:52s} {r['config']:40s} macro F1 {r['macro_f1']:.3f} "
                f"weighted F1 {r['weighted_f1']:.3f}"
            )
    cfg = {
        "grid": grid,
        "resolution": res,
        "max_epochs": epochs,
        "augment": augment,
        "n_rotations": n_rot,
        "class_weight": "balanced",
        "early_stopping": "valid_loss, patience 6, 15% validation",
        "sydney_counts_from": counts_src,
        "sydney_to_simulator": SYDNEY_TO_SIM,
    }
    return rows, cfg


def main(quick: bool = False, threads: int = 1, skip_cv: bool = False,
         thesis: bool = False, device: str = "cpu") -> dict:  # fmt: skip
    import torch

    info = print_machine()
    import os

    info["loadavg_start"] = os.getloadavg()
    print(f"load average at start: {info['loadavg_start']}")
    t_all = time.perf_counter()
    old = torch.get_num_threads()
    try:
        tp, net = throughput(quick, threads)
        inf = inference(net, 1000)
    finally:
        torch.set_num_threads(old)
    rows, cfg = ([], {}) if skip_cv else cv_baselines(quick, threads, thesis, device)
    results = {
        "machine": info,
        "quick": quick,
        "throughput": tp,
        "inference": inf,
        "cv": rows,
        "cv_config": cfg,
        "total_seconds": time.perf_counter() - t_all,
    }
    cmd = "python benchmarks/bench_voxnet.py" + (" --quick" if quick else "")
    sps = tp["samples_per_s"]
    md = [
        "# VoxNet (VoxNetFeaturizer)",
        "",
        f"`{cmd}`; machine: {info['cpu_count']} CPUs, torch {info['torch']}, "
        f"skorch {info['skorch']}; {threads} torch thread(s) for every row; load "
        f"average at start {tuple(round(v, 1) for v in info['loadavg_start'])}.",
        "",
        "## Training throughput (batch 32, 32^3 grids, best of "
        f"{tp['rounds']} interleaved rounds, {tp['n_samples']} samples)",
        "",
        "| loop | samples/s | ratio to bare torch |",
        "|---|---:|---:|",
        *[
            f"| {k} | {v:.1f} | {v / sps['bare PyTorch loop (peer)']:.3f} |"
            for k, v in sps.items()
        ],
        "",
        "Per CPU-second (process time; robust to the load of a shared machine): "
        + ", ".join(
            f"{k} {v:.1f} samples/CPU-s" for k, v in tp["samples_per_cpu_s"].items()
        )
        + "; CPU-time ratios to the bare loop: "
        + ", ".join(f"{k} {v:.3f}" for k, v in tp["cpu_ratios"].items())
        + ".",
        "",
        '"epoch" = skorch\'s EpochTimer (the training loop itself); "whole fit" '
        "adds the one-off set-up (module build, input validation).",
        "",
        f"## Inference on {inf['n_segments']} segments ({inf['n_points'] / 1e6:.2f} M "
        "points)",
        "",
        f"voxelise {inf['voxelise_s']:.2f} s + forward {inf['forward_s']:.2f} s = "
        f"**{inf['total_s']:.2f} s** ({inf['n_segments'] / inf['total_s']:.0f} "
        f"segments/s); 128-d features (`transform`) {inf['transform_features_s']:.2f} s.",
        "",
    ]
    if rows:
        md += [
            "## 5-fold stratified CV (macro / weighted F1)",
            "",
            f"Config: {cfg['grid']}^3 at {cfg['resolution']} m, max {cfg['max_epochs']} "
            f"epochs, class_weight balanced, early stopping ({cfg['early_stopping']}); "
            f"augmentation `{cfg['augment']}` over {cfg['n_rotations']} rotations. "
            f"Sydney class counts from {cfg['sydney_counts_from']}.",
            "",
            "| data | config | macro F1 | weighted F1 | accuracy |",
            "|---|---|---:|---:|---:|",
            *[
                f"| {r['dataset']} | {r['config']} | {r['macro_f1']:.3f} | "
                f"{r['weighted_f1']:.3f} | {r['accuracy']:.3f} |"
                for r in rows
            ],
            "",
            "Thesis-sized run (GPU): `python benchmarks/bench_voxnet.py --thesis "
            "--device cuda` (32^3 at 0.2 m, 8 epochs, all 18 rotations per epoch).",
            "",
        ]
    md.append(f"Total benchmark time: {results['total_seconds']:.0f} s.")
    save_results("voxnet_quick" if quick else "voxnet", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skip-cv", action="store_true")
    ap.add_argument("--thesis", action="store_true", help="thesis-sized CV config")
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    main(a.quick, a.threads, a.skip_cv, a.thesis, a.device)
