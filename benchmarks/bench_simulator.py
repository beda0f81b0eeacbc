"""Benchmark of the simulated scanner: speed, realism against LiDARNet, shift.

Run ``python benchmarks/bench_simulator.py [--quick]``. Writes
``benchmarks/results/simulator.json`` and ``simulator.md``.

* Speed: 1,000 objects from ``make_street_objects`` (default sensor, and the
  Lynx) and a 100 m ``make_street_scene``, wall and process-CPU time; the ray
  caster's throughput against a vectorised NumPy slab-test peer on the same
  rays and boxes (same run, ratio).
* Realism: points per object and bounding-box extents per class for both
  simulated sensors, side by side with the real LiDARNet objects (car,
  pedestrian, pole, bush ~ tree).
* Shift: a random forest on global shape features, in-domain 5-fold CV vs
  trained on one sensor and tested on the other, on the five thesis classes
  (vehicle = car/van/ute/4wd/truck/bus, tree, lamp_post, traffic_sign,
  street_light).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sklearn_mls.datasets import CLASSES, make_street_objects, make_street_scene  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "lidarnet-v1"
RESULTS = ROOT / "benchmarks" / "results"
VEHICLES = ("car", "van", "ute", "4wd", "truck", "bus")
THESIS5 = ("vehicle", "tree", "lamp_post", "traffic_sign", "street_light")


def _machine():
    import numba
    import sklearn

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "sklearn": sklearn.__version__,
        "numba_threads": numba.get_num_threads(),
        "load_avg_at_start": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
    }


def _timed(fn, *a, **k):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*a, **k)
    return out, time.perf_counter() - w, time.process_time() - c


# ------------------------------------------------------------------- peers
def _numpy_box_peer(origins, dirs, lo, hi):
    """First-hit distances of rays on axis-aligned boxes, NumPy broadcasting."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t1 = (lo[None, :, :] - origins[:, None, :]) * inv[:, None, :]
        t2 = (hi[None, :, :] - origins[:, None, :]) * inv[:, None, :]
    tn = np.nanmax(np.minimum(t1, t2), axis=2)
    tf = np.nanmin(np.maximum(t1, t2), axis=2)
    hit = (tn <= tf) & (tf > 1e-3)
    t = np.where(hit, np.where(tn > 1e-3, tn, tf), np.inf)
    return t.min(axis=1)


def bench_raycast_peer(quick):
    from sklearn_mls.datasets._sim_raycast import box_rows, cast

    rng = np.random.default_rng(0)
    n_box = 200
    c = rng.uniform(-10, 10, (n_box, 3)) + np.array([30.0, 0, 5])
    h = rng.uniform(0.2, 1.5, (n_box, 3))
    prims = box_rows(c, h, np.tile(np.eye(3).ravel(), (n_box, 1)))
    n_ray = 20_000 if quick else 100_000
    d = rng.normal(size=(n_ray, 3)) * np.array([0.1, 0.35, 0.25]) + np.array(
        [1.0, 0, 0]
    )
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.zeros((1, 3))
    cast(o, d[:10], prims)  # compile
    (t_ours, _, _), w_ours, _ = _timed(cast, o, d, prims)
    peer_t, w_peer = [], 0.0
    for s in range(0, n_ray, 5000):
        r, w, _ = _timed(
            _numpy_box_peer,
            np.zeros((min(5000, n_ray - s), 3)),
            d[s : s + 5000],
            c - h,
            c + h,
        )
        peer_t.append(r)
        w_peer += w
    peer_t = np.concatenate(peer_t)
    both = np.isfinite(peer_t) | np.isfinite(t_ours)
    agree = float(np.mean(np.isclose(t_ours[both], peer_t[both], atol=1e-9)))
    return {
        "n_rays": n_ray,
        "n_boxes": n_box,
        "ours_s": w_ours,
        "numpy_peer_s": w_peer,
        "speedup_vs_numpy": w_peer / w_ours,
        "hit_fraction": float(np.isfinite(t_ours).mean()),
        "agreement": agree,
    }


def bench_speed(quick):
    out = {}
    make_street_objects(1, classes=["car"], random_state=0)  # compile / warm caches
    make_street_objects(1, classes=["car"], sensor="lynx", random_state=0)
    n_total = 1000
    counts = {
        c: n_total // len(CLASSES) + (1 if i < n_total % len(CLASSES) else 0)
        for i, c in enumerate(CLASSES)
    }
    sensors = ["hdl64e"] if quick else ["hdl64e", "lynx"]
    for s in sensors:
        (X, y), w, c = _timed(make_street_objects, counts, sensor=s, random_state=1)
        out[f"objects_1000_{s}"] = {
            "n": len(X),
            "n_points": int(X.n_points),
            "wall_s": w,
            "cpu_s": c,
        }
    length = 30.0 if quick else 100.0
    make_street_scene(5.0, random_state=0)  # compile
    sc, w, c = _timed(make_street_scene, length, sensor="lynx", random_state=1)
    out[f"scene_{int(length)}m_lynx"] = {
        "n_points": int(len(sc.points)),
        "n_objects": int(len(sc.objects)),
        "wall_s": w,
        "cpu_s": c,
    }
    out["raycast_peer"] = bench_raycast_peer(quick)
    return out


# ---------------------------------------------------------------- realism
def _read_lidarnet():
    try:
        from sklearn_mls.datasets import load_lidarnet

        X, y = load_lidarnet(DATA, return_X_y=True)
        return (
            [np.asarray(x)[:, :3] for x in X],
            np.asarray(y, dtype=object),
            "load_lidarnet",
        )
    except Exception:  # fall back to a small local reader
        import csv

        segs, labels = [], []
        for cdir in sorted(DATA.iterdir()):
            if not cdir.is_dir():
                continue
            for f in sorted(cdir.glob("*.csv")):
                with open(f) as fh:
                    rows = list(csv.DictReader(fh))
                p = np.array(
                    [
                        [
                            float(r["relative_x"]),
                            float(r["relative_z"]),
                            float(r["relative_y"]),
                        ]
                        for r in rows
                    ]
                )
                segs.append(p * 0.2)
                labels.append(cdir.name)
        return segs, np.asarray(labels, dtype=object), "local csv reader"


def _extents(p):
    """Height and the horizontal extents along the principal axes (m)."""
    xy = p[:, :2] - p[:, :2].mean(0)
    if len(xy) > 2:
        _, vec = np.linalg.eigh(np.cov(xy.T))
        q = xy @ vec
    else:
        q = xy
    e = np.ptp(q, axis=0)
    return float(e.max()), float(e.min()), float(np.ptp(p[:, 2]))


def _table(segs, labels):
    out = {}
    for c in sorted(set(labels)):
        idx = [i for i, lb in enumerate(labels) if lb == c]
        n = np.array([len(segs[i]) for i in idx])
        ext = np.array([_extents(segs[i]) for i in idx])
        out[c] = {
            "n": len(idx),
            "points_median": float(np.median(n)),
            "points_q10": float(np.percentile(n, 10)),
            "points_q90": float(np.percentile(n, 90)),
            "major_m": float(np.median(ext[:, 0])),
            "minor_m": float(np.median(ext[:, 1])),
            "height_m": float(np.median(ext[:, 2])),
        }
    return out


def bench_realism(quick, sims):
    res = {"sim": {s: _table(list(X), list(y)) for s, (X, y) in sims.items()}}
    if DATA.exists():
        segs, labels, res["lidarnet_reader"] = _read_lidarnet()
        labels = np.array(
            ["tree" if lb == "bush" else lb for lb in labels], dtype=object
        )
        res["lidarnet"] = _table(segs, list(labels))
        ratios = {}
        for c in ("car", "pedestrian", "pole", "tree"):
            real = res["lidarnet"][c]["points_median"]
            sim = res["sim"]["hdl64e"][c]["points_median"]
            ratios[c] = sim / real
        res["hdl64e_over_lidarnet_points"] = ratios
        res["within_factor_3"] = bool(all(1 / 3 <= r <= 3 for r in ratios.values()))
    else:
        res["lidarnet"] = None
    return res


# ------------------------------------------------------------------ shift
def _features(X):
    try:
        from sklearn_mls import GlobalShapeFeatures

        return GlobalShapeFeatures().fit_transform(X), "GlobalShapeFeatures"
    except Exception:
        F = []
        for p in X:
            ma, mi, h = _extents(p)
            c = np.cov((p - p.mean(0)).T) + 1e-9 * np.eye(3)
            ev = np.sort(np.linalg.eigvalsh(c))[::-1]
            F.append(
                [
                    ma,
                    mi,
                    h,
                    np.log(len(p)),
                    *(ev / ev[0]),
                    p[:, 2].std(),
                    p[:, 2].mean() / max(h, 1e-3),
                ]
            )
        return np.asarray(F), "local"


def _merge(y):
    return np.array(["vehicle" if v in VEHICLES else v for v in y], dtype=object)


def bench_shift(quick, sims5):
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import f1_score
    from sklearn.model_selection import StratifiedKFold, cross_val_predict

    feats = {}
    for s, (X, y) in sims5.items():
        F, kind = _features(X)
        feats[s] = (F, _merge(y))
    res = {"features": kind, "classes": list(THESIS5)}
    rf = RandomForestClassifier(n_estimators=200, random_state=0, n_jobs=-1)
    cv = StratifiedKFold(5, shuffle=True, random_state=0)
    for s, (F, y) in feats.items():
        pred = cross_val_predict(rf, F, y, cv=cv)
        res[f"in_domain_cv_{s}"] = float(f1_score(y, pred, average="macro"))
    for a, b in (("hdl64e", "lynx"), ("lynx", "hdl64e")):
        Fa, ya = feats[a]
        Fb, yb = feats[b]
        pred = rf.fit(Fa, ya).predict(Fb)
        f = float(f1_score(yb, pred, average="macro"))
        res[f"cross_{a}_to_{b}"] = f
        res[f"drop_{a}_to_{b}"] = res[f"in_domain_cv_{b}"] - f
    res["meets_drop_0.10"] = bool(
        min(res["drop_hdl64e_to_lynx"], res["drop_lynx_to_hdl64e"]) >= 0.10
    )
    res["meets_in_domain_below_0.97"] = bool(
        max(res["in_domain_cv_hdl64e"], res["in_domain_cv_lynx"]) < 0.97
    )
    return res


def _markdown(res):
    L = [
        "# Simulated scanner benchmark",
        "",
        "Machine: " + json.dumps(res["machine"]),
        "",
    ]
    sp = res["speed"]
    L += [
        "## Speed",
        "",
        "| task | n | points | wall s | CPU s |",
        "|---|---|---|---|---|",
    ]
    for k, v in sp.items():
        if k == "raycast_peer":
            continue
        L.append(
            f"| {k} | {v.get('n', v.get('n_objects', ''))} | {v['n_points']} | {v['wall_s']:.2f} | {v['cpu_s']:.2f} |"
        )
    p = sp["raycast_peer"]
    L += [
        "",
        f"Ray caster vs NumPy slab-test peer ({p['n_rays']} rays, {p['n_boxes']} boxes, same run): "
        f"ours {p['ours_s']:.3f} s, NumPy {p['numpy_peer_s']:.3f} s, speed-up x{p['speedup_vs_numpy']:.1f}, "
        f"agreement {p['agreement']:.4f}",
        "",
    ]
    re = res["realism"]
    L += [
        "## Realism: median points per object and extents (m)",
        "",
        "| class | source | n | points median (q10-q90) | major | minor | height |",
        "|---|---|---|---|---|---|---|",
    ]
    classes = sorted(set(re["sim"]["hdl64e"]) | set(re["lidarnet"] or {}))
    for c in classes:
        for src, tab in (
            ("LiDARNet (real)", re["lidarnet"]),
            ("sim hdl64e", re["sim"]["hdl64e"]),
            ("sim lynx", re["sim"]["lynx"]),
        ):
            if tab and c in tab:
                t = tab[c]
                L.append(
                    f"| {c} | {src} | {t['n']} | {t['points_median']:.0f} ({t['points_q10']:.0f}-{t['points_q90']:.0f}) | "
                    f"{t['major_m']:.2f} | {t['minor_m']:.2f} | {t['height_m']:.2f} |"
                )
    if re.get("lidarnet_reader"):
        L += [
            "",
            f"LiDARNet read with: {re['lidarnet_reader']} (y-up, 0.2 m per unit).",
        ]
    if re.get("hdl64e_over_lidarnet_points"):
        L += [
            "",
            "Simulated HDL-64E / real LiDARNet median points: "
            + ", ".join(
                f"{k} {v:.2f}" for k, v in re["hdl64e_over_lidarnet_points"].items()
            )
            + f" (within factor 3: {re['within_factor_3']})",
        ]
    sh = res["shift"]
    L += [
        "",
        f"## Domain shift (random forest on {sh['features']}, macro-F1, five thesis "
        f"classes, seeds {sh['seeds']}: mean +- std, per seed)",
        "",
        "| setting | macro-F1 | per seed |",
        "|---|---|---|",
    ]
    for k in (
        "in_domain_cv_hdl64e",
        "in_domain_cv_lynx",
        "cross_hdl64e_to_lynx",
        "cross_lynx_to_hdl64e",
        "drop_hdl64e_to_lynx",
        "drop_lynx_to_hdl64e",
    ):
        per = ", ".join(f"{v:.3f}" for v in sh[k + "_per_seed"])
        L.append(f"| {k} | {sh[k]:.3f} +- {sh[k + '_std']:.3f} | {per} |")
    L += [
        "",
        f"Worst drop {sh['worst_drop']:.3f} (>= 0.10: {sh['meets_drop_0.10']}); "
        f"worst in-domain {sh['worst_in_domain']:.3f} (< 0.97: "
        f"{sh['meets_in_domain_below_0.97']})",
        "",
    ]
    return "\n".join(L)


def _shift_over_seeds(quick, n):
    seeds = (12,) if quick else (12, 21, 33)
    runs = []
    for seed in seeds:
        sims5 = {}
        for s in ("hdl64e", "lynx"):
            counts = {c: max(1, (2 * n) // 6) for c in VEHICLES}
            counts.update({c: 2 * n for c in THESIS5[1:]})
            sims5[s] = make_street_objects(counts, sensor=s, random_state=seed)
        r = bench_shift(quick, sims5)
        r["seed"] = seed
        runs.append(r)
    keys = [k for k in runs[0] if k.startswith(("in_domain", "cross_", "drop_"))]
    out = {
        "features": runs[0]["features"],
        "classes": runs[0]["classes"],
        "seeds": list(seeds),
    }
    for k in keys:
        v = np.array([r[k] for r in runs])
        out[k] = float(v.mean())
        out[k + "_std"] = float(v.std())
        out[k + "_per_seed"] = v.tolist()
    worst_drop = min(
        min(r["drop_hdl64e_to_lynx"], r["drop_lynx_to_hdl64e"]) for r in runs
    )
    worst_in = max(max(r["in_domain_cv_hdl64e"], r["in_domain_cv_lynx"]) for r in runs)
    out["worst_drop"] = worst_drop
    out["worst_in_domain"] = worst_in
    out["meets_drop_0.10"] = bool(worst_drop >= 0.10)
    out["meets_in_domain_below_0.97"] = bool(worst_in < 0.97)
    return out


def main(quick: bool = False) -> dict:
    res = {"machine": _machine(), "quick": quick}
    print(json.dumps(res["machine"]))
    res["speed"] = bench_speed(quick)
    print(json.dumps(res["speed"], indent=1))
    n = 25 if quick else 80
    sims = {
        s: make_street_objects(n, sensor=s, random_state=11) for s in ("hdl64e", "lynx")
    }
    res["realism"] = bench_realism(quick, sims)
    res["shift"] = _shift_over_seeds(quick, n)
    RESULTS.mkdir(parents=True, exist_ok=True)
    name = "simulator_quick" if quick else "simulator"
    (RESULTS / f"{name}.json").write_text(json.dumps(res, indent=1))
    md = _markdown(res)
    (RESULTS / f"{name}.md").write_text(md)
    print(md)
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
