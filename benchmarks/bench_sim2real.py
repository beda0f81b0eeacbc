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

Training sets differ only in the simulator's settings (``VARIANTS``):
``plain`` is the simulator as it was (no clutter, no effects, log-uniform
distances); ``realism`` adds the realism effects (area-law distances,
scan-edge truncation, mixed edge pixels, ground contact; the pre-existing
occlusion is in every variant); ``clutter`` adds the ``other`` background
clutter; ``clutter+realism`` is the simulator's defaults; the ``street-mix``
rows also draw the classes in street proportions (more cars than vans,
trucks and buses) and test the opt-in ``neighbours`` effect. ``oracle``
labels each segment by the true majority class of its points: the ceiling
set by segmentation alone.

A second table measures how far simulated objects are from real ones: the
simulated-trained models scored on LiDARNet's shared classes (car,
pedestrian, pole, bush ~ tree) beside the same model trained on real LiDARNet
(5-fold cross-validation).

The feature/classifier is built in one place, :func:`make_model`; swap it
there to compare feature transformers.

``--counts 20,60,120`` adds the training-size curve: the CLI-default
variant's default model trained on each number of objects per class.

Run: ``python -m benchmarks.bench_sim2real [--quick] [--counts N,...]``.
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
    """The model under test: the package's default segment classifier (what
    ``sklearn-mls train`` fits), swap it here."""
    from sklearn_mls.pipeline import make_segment_classifier

    return make_segment_classifier(random_state=random_state, n_jobs=2)


def make_shape_only_model(random_state=0):
    """The former default: the same model with the shape part alone (no
    surface part), the peer of the default in the same run."""
    model = make_model(random_state)
    model.set_params(segmentfeatures__surface_k=0)
    return model


def make_no_probability_rule_model(random_state=0):
    """The default without its open-set probability rule
    (``min_probability=0``), the peer that shows what the rule does."""
    model = make_model(random_state)
    model.set_params(opensetclassifier__min_probability=0.0)
    return model


def cli_n_per_class():
    """Objects per class ``sklearn-mls simulate objects`` writes by default."""
    from sklearn_mls._cli import build_parser

    return build_parser().parse_args(["simulate", "objects", "-o", "o"]).n_per_class


def make_profiles_model(random_state=0):
    """The default with the height quantiles and vertical profile
    (``bench_real``'s ``seg_height``)."""
    model = make_model(random_state)
    model.set_params(
        segmentfeatures__height_quantiles=True, segmentfeatures__height_bins=8
    )
    return model


def make_all_options_model(random_state=0):
    """The default with every option of ``SegmentFeatures`` but the local
    descriptors (``bench_real``'s ``seg_all``: the best within one data set)."""
    model = make_profiles_model(random_state)
    model.set_params(segmentfeatures__n_slices=4, segmentfeatures__occupancy=True)
    return model


# extra models scored on the CLI-default training set of every seed
PEER_MODELS = {
    "former default (shape part only)": make_shape_only_model,
    "default without the probability rule": make_no_probability_rule_model,
    "default + height profiles (seg_height)": make_profiles_model,
    "default + every option (seg_all)": make_all_options_model,
}
PEER_VARIANT = "cli-default (other x5)"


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


def segment_frames(frames, max_distance=None):
    """The frames segmented as the CLI does (``max_distance``: its
    ``--max-distance``, the link distance; ``None``: the preset's)."""
    from sklearn_mls._cli._common import build_scene_segmenter

    args = cli_segmenter_args()
    args.max_distance = max_distance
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
# the simulator as it was before clutter and the realism effects existed
LEGACY = dict(
    clutter=False,
    truncation=0.0,
    mixed_pixels=0.0,
    ground_contact=0.0,
    neighbours=0.0,
    distance_law="log-uniform",
)
REALISM = dict(
    truncation=0.1, mixed_pixels=0.3, ground_contact=0.5, distance_law="auto"
)
# relative class frequencies of a street (mostly cars among vehicles)
STREET_MIX = {"car": 2.0, "van": 0.5, "truck": 0.5, "bus": 0.5, "other": 3.0}

VARIANTS = {
    "plain": dict(sim=LEGACY, mix={}),
    "realism": dict(sim={**LEGACY, **REALISM}, mix={}),
    "clutter": dict(sim={**LEGACY, "clutter": True}, mix={"other": 3.0}),
    "clutter+realism": dict(sim={}, mix={"other": 3.0}),
    "street-mix (defaults)": dict(sim={}, mix=STREET_MIX),
    "street-mix+neighbours": dict(sim={"neighbours": 0.3}, mix=STREET_MIX),
    # what `sklearn-mls simulate objects` writes: five clutter objects per
    # object of each class
    "cli-default (other x5)": dict(sim={}, mix={"other": 5.0}),
    "other x10": dict(sim={}, mix={"other": 10.0}),
}


def simulate(n_per_class, variant, seed):
    """Simulated HDL-64E training objects of one variant."""
    from sklearn_mls.datasets import CLASSES, OTHER, make_street_objects

    sim, mix = variant["sim"], variant["mix"]
    classes = list(CLASSES) + ([OTHER] if sim.get("clutter", True) else [])
    counts = {c: max(1, int(round(n_per_class * mix.get(c, 1.0)))) for c in classes}
    return make_street_objects(counts, sensor="hdl64e", random_state=seed, **sim)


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
    from sklearn.model_selection import StratifiedGroupKFold, cross_val_predict

    from sklearn_mls.model_selection import duplicate_groups

    X, y = data
    cv = StratifiedGroupKFold(5, shuffle=True, random_state=seed)
    groups = duplicate_groups(X)  # objects saved twice stay in one fold
    pred = cross_val_predict(make_model(seed), X, y, cv=cv, groups=groups)
    return accuracy_score(y, pred), f1_score(y, pred, average="macro")


# --------------------------------------------------------------------- main
def _score_model(model, segged):
    """Per-frame vehicle scores of a fitted model."""
    r = {}
    for name, _xyz, is_veh, keep, segments, index, _p in segged:
        pred = model.predict(segments) if len(segments) else np.zeros(0)
        seg_veh = np.isin(pred, VEHICLE_CLASSES)
        r[name] = score_frame(seg_veh, index, is_veh, keep)
    return r


def vehicle_json(rows):
    """``{row: [{frame: {f1, iou, tp, fp, fn}} per seed]}`` of the scores."""
    keys = ("f1", "iou", "tp", "fp", "fn")
    return {
        row: [{nm: dict(zip(keys, sc)) for nm, sc in r.items()} for r in per_seed]
        for row, per_seed in rows.items()
    }


def _pooled(scores):
    tp = sum(v[2] for v in scores)
    fp = sum(v[3] for v in scores)
    fn = sum(v[4] for v in scores)
    return 2 * tp / max(2 * tp + fp + fn, 1), tp / max(tp + fp + fn, 1)


def _f1_table(first, rows, names):
    """Markdown rows: pooled F1 (per seed), pooled IoU and each frame's F1
    per seed, one row per entry of ``rows``."""
    lines = [
        f"| {first} | pooled F1 (per seed) | pooled IoU | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for var, per_seed in rows.items():
        pooled = [_pooled(list(r.values())) for r in per_seed]
        f1 = np.mean([p[0] for p in pooled])
        seeds_txt = ", ".join(f"{p[0]:.2f}" for p in pooled)
        cells = [" / ".join(f"{r[nm][0]:.2f}" for r in per_seed) for nm in names]
        lines.append(
            f"| {var} | {f1:.3f} ({seeds_txt}) | "
            f"{np.mean([p[1] for p in pooled]):.3f} | " + " | ".join(cells) + " |"
        )
    return lines


def _report(n, seeds, preset, names, rows, ln_rows, times):
    lines = [
        "# Simulated -> real transfer (per-point vehicle F1 / IoU)",
        "",
        f"Training: simulated HDL-64E objects, {n} per class times the variant's "
        "mix (`other` 3 x, 5 x in the cli-default rows; street mix: car 2 x, "
        "van/truck/bus 0.5 x), model = "
        "`make_model()` (the default `make_segment_classifier()`); seeds "
        f"{seeds}. Segmentation of the real frames: the CLI's default "
        f"(`build_scene_segmenter`, it picks preset {preset!r}); points outside "
        "every segment count as not vehicle. Pooled = F1 over the points of "
        "all frames together. KITTI object scans: points in the camera image "
        "only; 000000 has no vehicle (its F1 is undefined, `nan`, or 0 when "
        "anything is called vehicle).",
        "",
    ]
    lines += _f1_table("training", rows, names)
    lines += [
        "",
        "Vehicle points TP / FP / FN per frame (first seed):",
        "",
        "| training | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for var, per_seed in rows.items():
        r = per_seed[0]
        cells = [f"{r[nm][2]} / {r[nm][3]} / {r[nm][4]}" for nm in names]
        lines.append(f"| {var} | " + " | ".join(cells) + " |")
    if ln_rows:
        lines += [
            "",
            "## Distance to real objects: LiDARNet shared classes",
            "",
            "LiDARNet v1 (HDL-32E, 533 objects: bush, car, pedestrian, pole). "
            "Simulated classes mapped to LiDARNet's (vehicles -> car, pole-like "
            "-> pole, tree -> bush; anything else, `other` included, counts as "
            "wrong), first seed; beside it the same model trained on real "
            "LiDARNet (5-fold stratified CV, objects saved twice in one fold).",
            "",
            "| model | accuracy | macro F1 |",
            "|---|---|---|",
        ]
        for var, (acc, f1) in ln_rows.items():
            lines.append(f"| {var} | {acc:.3f} | {f1:.3f} |")
    lines += ["", "Times: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items()), ""]
    return "\n".join(lines)


def link_distance_sweep(frames, distances, seeds):
    """Vehicle F1 of the CLI-default model of each seed, and of the oracle, on
    the frames segmented at each link distance (``--max-distance``)."""
    models = []
    for seed in seeds:
        X, y = simulate(cli_n_per_class(), VARIANTS[PEER_VARIANT], seed)
        models.append(make_model(seed).fit(X, y))
    rows = {}
    for d in distances:
        segged = segment_frames(frames, max_distance=d)
        r = {}
        for name, _xyz, is_veh, keep, segments, index, _p in segged:
            seg_veh = oracle_vehicle(index, is_veh, len(segments))
            r[name] = score_frame(seg_veh, index, is_veh, keep)
        rows[f"{d:g} m, oracle"] = [r]
        rows[f"{d:g} m, cli-default"] = [_score_model(m, segged) for m in models]
    return rows, segged[0][6]


def _link_report(seeds, preset, names, rows, seconds):
    lines = [
        "# Simulated -> real: the link distance of the real frames' segmentation",
        "",
        "Per-point vehicle F1 per frame: the CLI-default model (simulated "
        f"HDL-64E objects, {cli_n_per_class()} per class, `other` 5 x; seeds "
        f"{seeds}) on the real frames segmented as the CLI does (preset "
        f"{preset!r}) with each `--max-distance`; beside it the oracle (each "
        "segment labelled by its true majority class).",
        "",
    ]
    lines += _f1_table("link distance", rows, names)
    lines += ["", f"Time: {seconds:.0f} s", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer objects, one seed")
    ap.add_argument("--n-per-class", type=int, default=None)
    ap.add_argument("--seeds", default=None, help="comma-separated seeds")
    ap.add_argument("--variants", default=None, help="comma-separated variant names")
    ap.add_argument(
        "--counts",
        default=None,
        help="comma-separated objects per class: the CLI-default variant's "
        "default model at each count, on the same seeds (the training-size curve)",
    )
    ap.add_argument(
        "--link-distances",
        default=None,
        help="comma-separated link distances (m): only the sweep of the real "
        "frames' segmentation, to results/sim2real_link",
    )
    args = ap.parse_args(argv)
    n = args.n_per_class or (40 if args.quick else cli_n_per_class())
    seeds = [int(v) for v in (args.seeds or ("0" if args.quick else "0,1")).split(",")]
    variants = args.variants.split(",") if args.variants else list(VARIANTS)
    info = print_machine()
    t0 = time.perf_counter()
    frames = real_frames()
    if not frames:
        print(f"no real street data under {DATA / 'street'}; nothing to score")
        return
    if args.link_distances:
        dists = [float(v) for v in args.link_distances.split(",")]
        rows, preset = link_distance_sweep(frames, dists, seeds)
        names = [f[0] for f in frames]
        md = _link_report(seeds, preset, names, rows, time.perf_counter() - t0)
        results = {"machine": info, "seeds": seeds, "distances": dists}
        results["vehicle"] = vehicle_json(rows)
        save_results("sim2real_link", results, md)
        return
    segged = segment_frames(frames)
    times = {"segmentation": time.perf_counter() - t0}
    names = [s[0] for s in segged]
    ln = lidarnet()
    rows, ln_rows = {}, {}
    for var in variants:
        t1 = time.perf_counter()
        rows[var] = []
        for seed in seeds:
            X, y = simulate(n, VARIANTS[var], seed)
            model = make_model(seed).fit(X, y)
            rows[var].append(_score_model(model, segged))
            if var == PEER_VARIANT:
                for peer, make in PEER_MODELS.items():
                    rows.setdefault(peer, [])
                    rows[peer].append(_score_model(make(seed).fit(X, y), segged))
            if ln is not None and seed == seeds[0]:
                ln_rows[var] = lidarnet_scores(model, ln)
        times[var] = time.perf_counter() - t1
    for count in [int(v) for v in args.counts.split(",")] if args.counts else []:
        t1 = time.perf_counter()
        row = f"{PEER_VARIANT}, {count} per class"
        rows[row] = []
        for seed in seeds:
            X, y = simulate(count, VARIANTS[PEER_VARIANT], seed)
            rows[row].append(_score_model(make_model(seed).fit(X, y), segged))
        times[f"{count} per class"] = time.perf_counter() - t1
    r = {}
    for name, _xyz, is_veh, keep, segments, index, _p in segged:
        seg_veh = oracle_vehicle(index, is_veh, len(segments))
        r[name] = score_frame(seg_veh, index, is_veh, keep)
    rows["oracle (true majority class)"] = [r]
    if ln is not None:
        ln_rows["real LiDARNet (5-fold)"] = lidarnet_cv(ln, seeds[0])
    times["total"] = time.perf_counter() - t0
    md = _report(n, seeds, segged[0][6], names, rows, ln_rows, times)
    results = {
        "machine": info,
        "n_per_class": n,
        "seeds": seeds,
        "frames": names,
        "vehicle": vehicle_json(rows),
        "lidarnet": {
            k: {"accuracy": a, "macro_f1": f} for k, (a, f) in ln_rows.items()
        },
        "times_s": times,
    }
    save_results("sim2real" + ("_quick" if args.quick else ""), results, md)


if __name__ == "__main__":
    main()
