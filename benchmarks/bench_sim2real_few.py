"""Simulated + a few labelled real segments -> real scans (per-point vehicle F1).

The source is what ``sklearn-mls simulate objects`` writes with its defaults
(HDL-64E, as many objects per class as its ``--n-per-class`` default, 5 x as
many ``other`` clutter objects; a new simulation per seed). The target labels are ``k`` (default 5) real segments
per class, ``car`` (the segment's points are mostly vehicle) and ``other``,
cut from the real street frames under ``../shared/data/street`` by the CLI's
own segmentation (:func:`benchmarks.bench_sim2real.segment_frames`).

Protocol, leave one frame out: for each frame the labelled real segments are
drawn (seed ``s``) from the *other* frames only, and the models are scored on
the held-out frame (per-point vehicle F1, as ``bench_sim2real`` scores it;
points outside every segment count as not vehicle). Only segments whose points
are mostly labelled can be drawn (KITTI object scans are labelled only inside
the camera image). ``pooled`` F1 adds up every held-out frame's points.

Models (features: the default segment-classifier features, computed once per
seed by :func:`benchmarks.bench_transfer.featurize`):

- ``sim-only``: what ``sklearn-mls train SIM`` fits (the default segment
  classifier, open-set wrapper included);
- ``target-only RF`` / ``pooled RF``: the default classifier (300 trees) on
  the ``2k`` real segments / on the simulated objects and them together;
- ``DomainAdaptiveClassifier``: ``train SIM --target REAL --unlabelled FRAME``
  (:func:`~sklearn_mls.pipeline.make_transfer_classifier`), the held-out
  frame's segments being the unlabelled scan to classify;
- ``guard + source_only``: the same guard with its opt-in ``source_only``
  candidate (the simulated objects alone) among the candidates;
- ``self-training``: ``--method self-training``, the same unlabelled segments.

A segment is called a vehicle when its predicted class is a vehicle class of
the simulator (car, van, ute, 4wd, truck, bus). With ``--relabel`` the
simulated classes are first mapped to ``car`` (the vehicles) and ``other``
(everything else), the target's two classes.

Run: ``python -m benchmarks.bench_sim2real_few [--quick] [--seeds 0,1,2]``;
``--novelty knn`` gives the guard's candidates the novelty rule of the model
``train`` builds without a target; results go to
``benchmarks/results/sim2real_few[_relabel][_novelty][_quick].{md,json}``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from benchmarks._common import print_machine, save_results
from benchmarks.bench_sim2real import (
    PEER_VARIANT,
    VARIANTS,
    VEHICLE_CLASSES,
    _pooled,
    cli_n_per_class,
    oracle_vehicle,
    real_frames,
    score_frame,
    segment_frames,
    simulate,
    vehicle_json,
)
from benchmarks.bench_transfer import draw_labelled, featurize
from sklearn_mls import UNLABELED_STR, TransferLearningWarning
from sklearn_mls._domain_adaptive import METHODS as DA_METHODS

METHODS = [
    "sim-only",
    "target-only RF",
    "pooled RF",
    "DomainAdaptiveClassifier",
    "guard + source_only",
    "self-training",
]
#: every candidate family of the guard, the opt-in ``source_only`` included
WITH_SOURCE_ONLY = list(DA_METHODS)


def label_segments(segged):
    """Per frame: each segment's label (``car``/``other``) and whether it may
    be drawn as a labelled segment (most of its points carry a label)."""
    out = []
    for _name, _xyz, is_veh, keep, segments, index, _p in segged:
        has = index >= 0
        n = np.bincount(index[has], minlength=len(segments))
        kept = np.bincount(index[has], weights=keep[has], minlength=len(segments))
        veh = oracle_vehicle(index, is_veh & keep, len(segments))
        labels = np.where(veh, "car", "other")
        out.append((labels, kept > 0.5 * np.maximum(n, 1)))
    return out


def _fit_guard(method, Fs, ys, Fl, yl, Fu, seed, n_jobs, methods=None, novelty=None):
    from sklearn_mls.pipeline import make_transfer_classifier

    X = np.r_[Fs, Fl, Fu]
    y = np.r_[ys, yl, np.full(len(Fu), UNLABELED_STR)].astype(object)
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(yl) + len(Fu), int)]
    model = make_transfer_classifier(method, random_state=seed, n_jobs=n_jobs)[-1]
    if methods is not None:
        model.set_params(methods=methods)
    if novelty is not None:
        model.set_params(estimator__novelty=novelty)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TransferLearningWarning)
        return model.fit(X, y, sample_domain=sd)


def run_frame(Fs, ys, Fl, yl, Fu, seed, n_jobs, novelty=None):
    """Fit the models that use the labelled real segments; {method: model}."""
    from sklearn_mls.pipeline import make_classifier

    def rf():
        return make_classifier(random_state=seed, n_jobs=n_jobs)

    def guard(method, methods=None):
        return _fit_guard(method, Fs, ys, Fl, yl, Fu, seed, n_jobs, methods, novelty)

    return {
        "target-only RF": rf().fit(Fl, yl),
        "pooled RF": rf().fit(np.r_[Fs, Fl], np.r_[ys, yl]),
        "DomainAdaptiveClassifier": guard("auto"),
        "guard + source_only": guard("auto", WITH_SOURCE_ONLY),
        "self-training": guard("self-training"),
    }


def run_seed(segged, labelled, n, k, seed, relabel, n_jobs, log, novelty=None):
    """Every model on every held-out frame for one seed:
    ({method: {frame: (f1, iou, tp, fp, fn)}}, {frame: guard's choice})."""
    from sklearn_mls import SegmentArray
    from sklearn_mls.pipeline import make_segment_classifier

    Xs, ys = simulate(n, VARIANTS[PEER_VARIANT], seed)
    ys = np.asarray(ys, dtype=object)
    if relabel:
        ys = np.where(np.isin(ys, VEHICLE_CLASSES), "car", "other").astype(object)
    real = SegmentArray.concatenate([s[4] for s in segged])
    Fs, Fr, _ = featurize(Xs, real)
    bounds = np.cumsum([0] + [len(s[4]) for s in segged])
    F = [Fr[bounds[i] : bounds[i + 1]] for i in range(len(segged))]
    sim_only = make_segment_classifier(random_state=seed, n_jobs=n_jobs)[-2:]
    sim_only.fit(Fs, ys)
    scores = {m: {} for m in METHODS}
    picks = {}
    for h, (name, _xyz, is_veh, keep, _segs, index, _p) in enumerate(segged):
        t0 = time.perf_counter()
        others = [i for i in range(len(segged)) if i != h]
        pool_F = np.concatenate([F[i][labelled[i][1]] for i in others])
        pool_y = np.concatenate([labelled[i][0][labelled[i][1]] for i in others])
        tl, _ = draw_labelled(pool_y, k, seed)
        models = run_frame(Fs, ys, pool_F[tl], pool_y[tl], F[h], seed, n_jobs, novelty)
        models["sim-only"] = sim_only
        for m, model in models.items():
            seg_veh = np.isin(model.predict(F[h]), VEHICLE_CLASSES)
            scores[m][name] = score_frame(seg_veh, index, is_veh, keep)
        guard = models["DomainAdaptiveClassifier"]
        picks[name] = f"{guard.best_method_} {guard.best_params_ or ''}".strip()
        log(
            f"seed={seed} held-out {name} ({time.perf_counter() - t0:.0f}s): "
            + ", ".join(f"{m}={scores[m][name][0]:.3f}" for m in METHODS)
            + f" | guard: {picks[name]}"
        )
    return scores, picks


def _report(n, k, seeds, relabel, names, rows, picks, times, logs, novelty=None):
    lines = [
        "# Simulated + a few real segments -> real frames (per-point vehicle F1)",
        "",
        f"Source: `simulate objects` defaults (HDL-64E, {n} per class, other x5; "
        f"simulated again per seed). Target: {k} labelled real segments per "
        "class (`car`, `other`) drawn from the other frames (leave one frame "
        "out), scored on the held-out frame; seeds "
        f"{seeds}. Source labels: "
        + ("mapped to car/other." if relabel else "the simulator's classes.")
        + " The held-out frame's segments are the unlabelled target of "
        "DomainAdaptiveClassifier and self-training. Per-frame cells: one F1 "
        "per seed; `nan`: no vehicle point and none predicted."
        + (
            f" The guard's and self-training's candidates carry the novelty rule "
            f"`novelty={novelty!r}` (`make_transfer_classifier()` leaves it off)."
            if novelty
            else ""
        ),
        "",
        "| method | pooled F1 (mean) | per seed | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for m, per_seed in rows.items():
        pooled = [_pooled(list(r.values()))[0] for r in per_seed]
        cells = [" / ".join(f"{r[nm][0]:.2f}" for r in per_seed) for nm in names]
        lines.append(
            f"| {m} | {np.mean(pooled):.3f} | "
            + ", ".join(f"{p:.3f}" for p in pooled)
            + " | "
            + " | ".join(cells)
            + " |"
        )
    lines += ["", "Guard's choice (per seed, per held-out frame):", ""]
    for seed, p in zip(seeds, picks):
        lines.append(f"- seed {seed}: " + "; ".join(f"{f}: {c}" for f, c in p.items()))
    lines += ["", "Times: " + ", ".join(f"{a} {b:.0f} s" for a, b in times.items())]
    lines += ["", "## Log", "", "```", *logs, "```", ""]
    return "\n".join(lines)


def main(
    quick=False, seeds=None, k=5, per_class=None, relabel=False, n_jobs=2, novelty=None
):
    """Run the benchmark; return the results (also written to ``results/``)."""
    n = per_class or (8 if quick else cli_n_per_class())
    seeds = list(seeds or ([0] if quick else [0, 1, 2]))
    info = print_machine()
    logs = []

    def log(msg):
        print(msg, flush=True)
        logs.append(msg)

    t0 = time.perf_counter()
    frames = real_frames()
    if not frames:
        print("no real street data under ../shared/data/street; nothing to score")
        return {"skipped": "no real street data"}
    segged = segment_frames(frames)
    labelled = label_segments(segged)
    times = {"segmentation": time.perf_counter() - t0}
    names = [s[0] for s in segged]
    for (name, *_), (lab, ok) in zip(segged, labelled):
        log(
            f"{name}: {len(lab)} segments, drawable car {np.sum(ok & (lab == 'car'))}"
            f", other {np.sum(ok & (lab == 'other'))}"
        )
    rows = {m: [] for m in METHODS}
    picks = []
    for seed in seeds:
        t1 = time.perf_counter()
        sc, p = run_seed(segged, labelled, n, k, seed, relabel, n_jobs, log, novelty)
        for m in METHODS:
            rows[m].append(sc[m])
        picks.append(p)
        times[f"seed {seed}"] = time.perf_counter() - t1
    oracle = {}
    for name, _xyz, is_veh, keep, segments, index, _p in segged:
        seg_veh = oracle_vehicle(index, is_veh, len(segments))
        oracle[name] = score_frame(seg_veh, index, is_veh, keep)
    rows["oracle (true majority class)"] = [oracle]
    times["total"] = time.perf_counter() - t0
    md = _report(n, k, seeds, relabel, names, rows, picks, times, logs, novelty)
    results = {
        "machine": info,
        "n_per_class": n,
        "k": k,
        "seeds": seeds,
        "relabel": relabel,
        "novelty": novelty,
        "frames": names,
        "vehicle": vehicle_json(rows),
        "guard_choice": picks,
        "times_s": times,
        "log": logs,
    }
    topic = "sim2real_few" + ("_relabel" if relabel else "")
    topic += "_novelty" if novelty else ""
    save_results(topic + ("_quick" if quick else ""), results, md)
    return results


def _cli(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer objects, one seed")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds")
    ap.add_argument("--k", type=int, default=5, help="labelled segments per class")
    ap.add_argument("--n-per-class", type=int, default=None)
    ap.add_argument(
        "--relabel", action="store_true", help="map simulated classes to car/other"
    )
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument(
        "--novelty",
        default=None,
        help="the transfer candidates' novelty rule (e.g. knn; default: none)",
    )
    a = ap.parse_args(argv)
    seeds = None if a.seeds is None else [int(v) for v in a.seeds.split(",")]
    main(a.quick, seeds, a.k, a.n_per_class, a.relabel, a.n_jobs, a.novelty)


if __name__ == "__main__":
    _cli()
