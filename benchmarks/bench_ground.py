"""Ground filter: F1 against ground truth, versus a single RANSAC plane.

Run: ``python benchmarks/bench_ground.py [--quick]``.

Scenes: simulated Lynx street scenes (``make_street_scene``: cambered, graded
road with curbs and sidewalks), the private surface-sampled street (grade
change, camber, curbs), and the real airborne scan
``../shared/data/las/autzen_trim.laz`` (feet; class 2 = ground).

Baselines: a single plane by RANSAC (NumPy, 500 iterations) and Open3D's
``segment_plane`` (when installed), both with the filter's height threshold.

Autzen's labels: class 1 holds about 55,000 points lying within 1 ft of the
labelled ground (class 2 is a scattered subset of the same scan lines), so no
geometric rule can reproduce them (an oracle surface interpolated from the
labelled ground itself scores F1 0.55). The benchmark reports the raw F1 and
the F1 on the *decidable* points: labelled ground plus class-1 points more
than 1 ft from the labelled ground surface.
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
from sklearn.metrics import f1_score  # noqa: E402

from sklearn_mls import GroundFilter  # noqa: E402


def ransac_plane(X, threshold, n_iter=500, seed=0):
    rng = np.random.default_rng(seed)
    xyz = X[:, :3]
    sample = xyz[rng.choice(len(xyz), min(len(xyz), 200_000), replace=False)]
    best, best_n = None, -1
    for _ in range(n_iter):
        p = sample[rng.choice(len(sample), 3, replace=False)]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n /= norm
        cnt = int((np.abs((sample - p[0]) @ n) <= threshold).sum())
        if cnt > best_n:
            best, best_n = (p[0], n), cnt
    p0, n = best
    return (np.abs((xyz - p0) @ n) <= threshold).astype(int)


def open3d_plane(X, threshold):
    try:
        import open3d as o3d
    except Exception:  # noqa: BLE001 - benchmark-only peer
        return None
    pcd = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(np.ascontiguousarray(X[:, :3]))
    )
    o3d.utility.random.seed(0)
    _, inliers = pcd.segment_plane(
        distance_threshold=threshold, ransac_n=3, num_iterations=1000
    )
    out = np.zeros(len(X), dtype=int)
    out[np.asarray(inliers)] = 1
    return out


def score(name, truth, X, filt, threshold, mask=None):
    mask = np.ones(len(truth), bool) if mask is None else mask
    row = {"scene": name, "points": int(len(X))}
    t0 = time.perf_counter()
    g = filt.fit_predict(X)
    row["seconds_filter"] = time.perf_counter() - t0
    row["f1_filter"] = f1_score(truth[mask], g[mask])
    row["recall_filter"] = float(g[truth].mean())
    r = ransac_plane(X, threshold)
    row["f1_ransac"] = f1_score(truth[mask], r[mask])
    o = open3d_plane(X, threshold)
    row["f1_open3d_plane"] = f1_score(truth[mask], o[mask]) if o is not None else None
    return row, g


def autzen_rows():
    path = DATA / "las" / "autzen_trim.laz"
    if not path.exists():
        return []
    import laspy
    from scipy.spatial import cKDTree

    las = laspy.read(path)
    X = np.column_stack([las.x, las.y, las.z])
    truth = np.asarray(las.classification) == 2
    g = X[truth]
    d, i = cKDTree(g[:, :2]).query(X[:, :2], k=6)
    w = np.where(d < 1e-9, 0.0, 1.0 / (d + 0.5))
    dz = X[:, 2] - (g[i, 2] * w).sum(1) / w.sum(1)
    decided = truth | (np.abs(dz) > 1.0)
    # the oracle: labelled-ground surface (self excluded), best threshold
    oracle = max(
        f1_score(truth, np.abs(dz) <= t) for t in (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
    )
    filt = GroundFilter(unit=0.3048, cell_size=1.0, max_window=20.0)
    thr = 0.2 / 0.3048
    raw, labels = score("autzen_trim.laz (all points)", truth, X, filt, thr)
    raw["oracle_f1"] = oracle
    dec, _ = score(
        "autzen_trim.laz (decidable points)", truth, X, filt, thr, mask=decided
    )
    dec["decidable_points"] = int(decided.sum())
    return [raw, dec]


def main(quick: bool = False) -> dict:
    info = print_machine()
    rows = []
    from sklearn_mls._scene_synth import synthetic_street

    b = synthetic_street(60.0 if quick else 100.0, density=300.0, random_state=0)
    rows.append(
        score(
            "synthetic street (graded, cambered, curbs)",
            b.ground,
            b.points,
            GroundFilter(),
            0.2,
        )[0]
    )
    try:
        from sklearn_mls.datasets import make_street_scene

        for seed in (0,) if quick else (0, 1, 2):
            s = make_street_scene(
                60.0 if quick else 100.0, sensor="lynx", random_state=seed
            )
            rows.append(
                score(
                    f"make_street_scene lynx seed {seed}",
                    np.asarray(s.ground, bool),
                    s.points,
                    GroundFilter(),
                    0.2,
                )[0]
            )
    except (ImportError, AttributeError, NotImplementedError) as exc:
        print(f"simulator not available: {exc}")
    rows.extend(autzen_rows())
    md = [f"# Ground filter benchmark{' (quick)' if quick else ''}", ""]
    md.append("GroundFilter (SMRF) against one RANSAC plane (same threshold: 0.2 m).")
    md.append("")
    md.append(
        "| scene | points | F1 GroundFilter | ground recall | F1 RANSAC plane (NumPy) | F1 Open3D segment_plane | filter seconds |"
    )
    md.append("|---|---|---|---|---|---|---|")
    for r in rows:
        o = r["f1_open3d_plane"]
        md.append(
            f"| {r['scene']} | {r['points']:,} | {r['f1_filter']:.4f} | {r['recall_filter']:.4f} | {r['f1_ransac']:.4f} | "
            f"{'n/a' if o is None else f'{o:.4f}'} | {r['seconds_filter']:.2f} |"
        )
    for r in rows:
        if "oracle_f1" in r:
            md.append("")
            md.append(
                f"Autzen: an oracle surface interpolated from the labelled ground itself reaches F1 {r['oracle_f1']:.3f} "
                "on all points (class 1 contains ground-level points): the raw F1 bound is not reachable by any "
                "geometric filter; the decidable-points row scores labelled ground against points > 1 ft off it."
            )
    md.append("")
    results = {"machine": info, "quick": quick, "rows": rows}
    save_results("ground_quick" if quick else "ground", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
