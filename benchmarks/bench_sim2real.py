"""Simulated -> real transfer: train on simulated HDL-64E objects, score real scans.

Every real frame under ``../shared/data/street`` is segmented exactly as
``sklearn-mls segment`` / ``predict`` do it (the CLI's own
``build_scene_segmenter`` with its default arguments), each segment is
classified by a model trained only on simulated objects, and the per-point
*vehicle* F1 and IoU are scored against the frame's own labels:

- SemanticKITTI 08/000000 (HDL-64E, every point labelled);
- the three KITTI object scans (HDL-64E; only points inside the camera image
  count, as KITTI labels objects only there);
- the Argoverse 2 sweep with flow labels (2 x VLP-32C).

Training sets differ only in the simulator's settings: with and without the
``other`` background clutter, with and without the realism effects (scan-edge
truncation, mixed edge pixels, ground contact points; the pre-existing
occlusion is in every variant). ``oracle`` labels each segment by the true
majority class of its points: the ceiling set by segmentation alone.

A second table measures how far simulated objects are from real ones: the
simulated-trained models scored on LiDARNet's shared classes (car,
pedestrian, pole, bush ~ tree) beside the same model trained on real LiDARNet
(5-fold cross-validation).

The feature/classifier is built in one place, :func:`make_model`; swap it
there to compare feature transformers.

Run: ``python -m benchmarks.bench_sim2real [--quick]``.
"""

from __future__ import annotations

import argparse
import glob
import time

import numpy as np

from benchmarks._common import DATA, print_machine, save_results

VEHICLE_CLASSES = ("car", "van", "ute", "4wd", "truck", "bus")
# simulated class -> LiDARNet class (the shared ones)
LIDARNET_MAP = {
    **dict.fromkeys(VEHICLE_CLASSES, "car"),
    "pedestrian": "pedestrian",
    "pole": "pole",
    "lamp_post": "pole",
    "street_light": "pole",
    "traffic_sign": "pole",
    "traffic_light": "pole",
    "tree": "bush",
}


def make_model(random_state=0):
    """The feature transformer + classifier under test (swap it here)."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.pipeline import make_pipeline

    from sklearn_mls import GlobalShapeFeatures

    return make_pipeline(
        GlobalShapeFeatures(),
        RandomForestClassifier(n_estimators=200, random_state=random_state, n_jobs=2),
    )


# ------------------------------------------------------------------ real data
def real_frames():
    """(name, points, is_vehicle, evaluated-mask) of every real street frame."""
    from sklearn_mls.datasets import (
        load_av2_sweep,
        load_kitti_object_scan,
        load_semantickitti_frame,
    )

    street = DATA / "street"
    frames = []
    sk = street / "semantickitti" / "000000.bin"
    if sk.is_file():
        f = load_semantickitti_frame(sk)
        keep = ~np.isin(f.labels, ["unlabeled", "outlier"])
        frames.append(("semantickitti-000000", f.points, f.is_vehicle, keep))
    ko = street / "kitti-object"
    for path in sorted(glob.glob(str(ko / "velodyne" / "*.bin"))):
        stem = path.rsplit("/", 1)[-1][:-4]
        s = load_kitti_object_scan(
            path, ko / "label_2" / f"{stem}.txt", ko / "calib" / f"{stem}.txt"
        )
        frames.append((f"kitti-object-{stem}", s.points, s.is_vehicle, s.in_image))
    av2 = street / "av2-7fab2350"
    sweeps = sorted(glob.glob(str(av2 / "sensors" / "lidar" / "*.feather")))
    if sweeps:
        s = load_av2_sweep(sweeps[0], av2 / "flow_labels.feather")
        frames.append(
            ("av2-7fab2350", s.points, s.is_vehicle, np.ones(len(s.points), bool))
        )
    return frames


def cli_segmenter_args():
    """The default arguments of the CLI's scene segmentation."""
    from sklearn_mls._cli._common import add_segmentation_args

    p = argparse.ArgumentParser()
    add_segmentation_args(p)
    return p.parse_args([])


def segment_frames(frames):
    from sklearn_mls._cli._common import build_scene_segmenter

    args = cli_segmenter_args()
    out = []
    for name, xyz, is_veh, keep in frames:
        scene, preset = build_scene_segmenter(args, xyz)
        segments, index = scene.segment(xyz)
        out.append((name, xyz, is_veh, keep, segments, index, preset))
    return out


def f1_iou(pred, truth):
    tp = int(np.sum(pred & truth))
    fp = int(np.sum(pred & ~truth))
    fn = int(np.sum(~pred & truth))
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")
    iou = tp / (tp + fp + fn) if tp + fp + fn else float("nan")
    return f1, iou, tp, fp, fn


def score_frame(seg_vehicle, index, is_veh, keep):
    """Per-point vehicle F1/IoU from a per-segment vehicle decision."""
    pred = np.zeros(len(index), dtype=bool)
    has = index >= 0
    pred[has] = seg_vehicle[index[has]]
    return f1_iou(pred[keep], is_veh[keep])


def oracle_vehicle(index, is_veh, n_seg):
    has = index >= 0
    frac = np.bincount(index[has], weights=is_veh[has], minlength=n_seg)
    return frac / np.maximum(np.bincount(index[has], minlength=n_seg), 1) > 0.5


# ----------------------------------------------------------------- training
def simulate(n_per_class, clutter, realism, seed):
    from sklearn_mls.datasets import CLASSES, make_street_objects

    kw = (
        {}
        if realism
        else dict(
            truncation=0.0,
            mixed_pixels=0.0,
            ground_contact=0.0,
            neighbours=0.0,
            distance_law="log-uniform",
        )
    )
    counts = dict.fromkeys(CLASSES, n_per_class)
    if clutter:
        counts["other"] = int(n_per_class * clutter)
    return make_street_objects(
        counts, sensor="hdl64e", random_state=seed, clutter=bool(clutter), **kw
    )


def lidarnet():
    from sklearn_mls.datasets import load_lidarnet

    path = DATA / "lidarnet-v1"
    if not path.is_dir():
        return None
    X, y = load_lidarnet(path, return_X_y=True)
    return X, y


def lidarnet_scores(model, data):
    from sklearn.metrics import accuracy_score, f1_score

    X, y = data
    pred = model.predict(X)
    mapped = np.array([LIDARNET_MAP.get(p, "-") for p in pred], dtype=object)
    return accuracy_score(y, mapped), f1_score(y, mapped, average="macro")


def lidarnet_cv(data, seed):
    from sklearn.metrics import accuracy_score, f1_score
    from sklearn.model_selection import StratifiedKFold, cross_val_predict

    X, y = data
    cv = StratifiedKFold(5, shuffle=True, random_state=seed)
    pred = cross_val_predict(make_model(seed), X, y, cv=cv)
    return accuracy_score(y, pred), f1_score(y, pred, average="macro")


# --------------------------------------------------------------------- main
VARIANTS = {
    "plain": dict(clutter=0, realism=False),
    "realism": dict(clutter=0, realism=True),
    "clutter": dict(clutter=3, realism=False),
    "clutter+realism": dict(clutter=3, realism=True),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer simulated objects")
    ap.add_argument("--n-per-class", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args(argv)
    n = args.n_per_class or (40 if args.quick else 100)
    info = print_machine()
    t0 = time.perf_counter()
    frames = real_frames()
    if not frames:
        print(f"no real street data under {DATA / 'street'}; nothing to score")
        return
    segged = segment_frames(frames)
    t_seg = time.perf_counter() - t0
    names = [s[0] for s in segged]
    rows = {}
    t_sim = {}
    ln = lidarnet()
    ln_rows = {}
    for var in args.variants.split(","):
        t1 = time.perf_counter()
        X, y = simulate(n, seed=args.seed, **VARIANTS[var])
        t_sim[var] = time.perf_counter() - t1
        model = make_model(args.seed).fit(X, y)
        rows[var] = {}
        for name, _xyz, is_veh, keep, segments, index, _p in segged:
            pred = model.predict(segments) if len(segments) else np.zeros(0)
            seg_veh = np.isin(pred, VEHICLE_CLASSES)
            rows[var][name] = score_frame(seg_veh, index, is_veh, keep)
        if ln is not None:
            ln_rows[var] = lidarnet_scores(model, ln)
    rows["oracle"] = {}
    for name, _xyz, is_veh, keep, segments, index, _p in segged:
        seg_veh = oracle_vehicle(index, is_veh, len(segments))
        rows["oracle"][name] = score_frame(seg_veh, index, is_veh, keep)
    if ln is not None:
        ln_rows["real LiDARNet (5-fold)"] = lidarnet_cv(ln, args.seed)

    lines = [
        "# Simulated -> real transfer (per-point vehicle F1 / IoU)",
        "",
        f"Training: {n} simulated HDL-64E objects per class (`other`: 3 x that "
        "when clutter is on), model = `make_model()` (GlobalShapeFeatures + "
        "RandomForest(200)). Segmentation: the CLI's default "
        f"(`build_scene_segmenter`, preset {segged[0][6]!r}).",
        "",
        "| training | " + " | ".join(names) + " | mean F1 |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    for var, r in rows.items():
        cells = [f"{r[nm][0]:.2f} / {r[nm][1]:.2f}" for nm in names]
        f1s = [r[nm][0] for nm in names if np.isfinite(r[nm][0])]
        lines.append(f"| {var} | " + " | ".join(cells) + f" | {np.mean(f1s):.3f} |")
    lines += [
        "",
        "Vehicle points TP / FP / FN per frame:",
        "",
        "| training | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for var, r in rows.items():
        cells = [f"{r[nm][2]} / {r[nm][3]} / {r[nm][4]}" for nm in names]
        lines.append(f"| {var} | " + " | ".join(cells) + " |")
    if ln_rows:
        lines += [
            "",
            "## Distance to real objects: LiDARNet shared classes",
            "",
            "Simulated classes mapped to LiDARNet's (vehicles -> car, pole-like "
            "-> pole, tree -> bush; anything else counts as wrong).",
            "",
            "| model | accuracy | macro F1 |",
            "|---|---|---|",
        ]
        for var, (acc, f1) in ln_rows.items():
            lines.append(f"| {var} | {acc:.3f} | {f1:.3f} |")
    total = time.perf_counter() - t0
    lines += [
        "",
        f"Segmentation of the real frames: {t_seg:.1f} s; simulation: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in t_sim.items())
        + f"; total {total:.0f} s ({info['cpu_count']} CPUs).",
        "",
    ]
    results = {
        "machine": info,
        "n_per_class": n,
        "frames": names,
        "vehicle": {
            v: {
                nm: dict(zip(("f1", "iou", "tp", "fp", "fn"), s)) for nm, s in r.items()
            }
            for v, r in rows.items()
        },
        "lidarnet": {
            k: {"accuracy": a, "macro_f1": f} for k, (a, f) in ln_rows.items()
        },
    }
    save_results(
        "sim2real" + ("_quick" if args.quick else ""), results, "\n".join(lines)
    )


if __name__ == "__main__":
    main()
