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
geometric rule can reproduce them. Two ceilings are measured: an oracle
surface interpolated from the labelled ground itself, and a *supervised*
gradient-boosting classifier trained on the labels (local height features at
six radii, with and without intensity / return / scan attributes) under
spatial 5-fold cross-validation (200 ft blocks). The benchmark reports the raw
F1 and the F1 on the *decidable* points: labelled ground plus class-1 points
more than 1 ft from the labelled ground surface.

Corridor: a survey corridor kilometres long, run diagonally, fills a sliver
of its bounding box. ``GroundFilter(tile_size="auto")`` builds only the tiles
the scan crosses; the peer is the same filter on one raster
(``tile_size=None``), in a subprocess each, timed with peak resident memory.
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
    ceilings = supervised_ceiling(las, X, truth)
    filt = GroundFilter(unit=0.3048, cell_size=1.0, max_window=20.0)
    thr = 0.2 / 0.3048
    raw, labels = score("autzen_trim.laz (all points)", truth, X, filt, thr)
    raw["oracle_f1"] = oracle
    raw.update(ceilings)
    dec, _ = score(
        "autzen_trim.laz (decidable points)", truth, X, filt, thr, mask=decided
    )
    dec["decidable_points"] = int(decided.sum())
    return [raw, dec]


def supervised_ceiling(las, X, truth):
    """F1 of a classifier *trained on Autzen's own labels*, spatial 5-fold CV.

    No unsupervised filter can be expected to beat a supervised model that
    sees the labels; this bounds what the labels let any method reach.
    """
    from scipy.spatial import cKDTree
    from sklearn.ensemble import HistGradientBoostingClassifier
    from sklearn.model_selection import GroupKFold, cross_val_predict

    xy, z = X[:, :2], X[:, 2]
    tree = cKDTree(xy)
    feats = []
    for r in (1, 2, 3, 5, 8, 15):  # feet
        nb = tree.query_ball_point(xy, r, workers=-1)
        zz = [z[n] for n in nb]
        feats += [
            z - np.array([a.min() for a in zz]),
            z - np.array([a.mean() for a in zz]),
            np.array([a.std() for a in zz]),
            np.array([len(a) for a in zz], dtype=float),
        ]
    geometry = np.column_stack(feats)
    attrs = np.column_stack(
        [
            np.asarray(getattr(las, a), dtype=float)
            for a in (
                "intensity",
                "return_number",
                "number_of_returns",
                "scan_angle_rank",
                "scan_direction_flag",
                "user_data",
            )
        ]
    )
    blocks = np.floor((xy - xy.min(axis=0)) / 200.0).astype(int)
    groups = blocks[:, 0] * 1000 + blocks[:, 1]
    out = {}
    for name, F in (
        ("geometry", geometry),
        ("geometry_attributes", np.c_[geometry, attrs]),
    ):
        pred = cross_val_predict(
            HistGradientBoostingClassifier(max_iter=300, random_state=0),
            F,
            truth.astype(int),
            groups=groups,
            cv=GroupKFold(5),
        )
        out[f"supervised_ceiling_f1_{name}"] = f1_score(truth, pred)
    return out


def corridor(length_m, n_ground, seed=0):
    """A straight diagonal corridor: an 8 m wide graded, cambered road with a
    car-sized box every 100 m; returns points and ground truth."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, length_m, n_ground)
    across = rng.uniform(-4, 4, n_ground)
    d = np.array([1.0, 1.0]) / np.sqrt(2)
    normal = np.array([-d[1], d[0]])
    xy = t[:, None] * d + across[:, None] * normal
    z = 0.02 * t + 0.1 * np.cos(across / 4) + rng.normal(0, 0.01, n_ground)
    parts = [np.column_stack([xy, z])]
    for s in np.arange(50.0, length_m, 100.0):
        local = rng.uniform([-2, -0.9, 0.3], [2, 0.9, 1.6], (400, 3))
        c = s * d + 1.5 * normal
        parts.append(
            np.column_stack(
                [
                    c[0] + local[:, 0] * d[0] + local[:, 1] * normal[0],
                    c[1] + local[:, 0] * d[1] + local[:, 1] * normal[1],
                    0.02 * s + local[:, 2],
                ]
            )
        )
    X = np.vstack(parts)
    truth = np.zeros(len(X), dtype=bool)
    truth[:n_ground] = True
    return X, truth


_CORRIDOR_CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
from bench_ground import corridor
from _common import peak_rss_gib
from sklearn.metrics import f1_score
from sklearn_mls import GroundFilter
X, truth = corridor({length}, {n})
rss0 = peak_rss_gib()
t0 = time.perf_counter()
try:
    gf = GroundFilter(tile_size={tile!r}).fit(X)
    err = None
except ValueError as exc:
    gf, err = None, str(exc)
dt = time.perf_counter() - t0
rss = peak_rss_gib()
if gf is not None:
    np.save({labels!r}, gf.labels_)
print(json.dumps(dict(length_m={length}, points=len(X), tile_size={tile!r},
    seconds=dt if err is None else None, peak_rss_gib=rss, rss_after_data_gib=rss0,
    tiles=None if gf is None or gf.tiles_ is None else len(gf.tiles_),
    f1=None if gf is None else f1_score(truth, gf.labels_), error=err)))
"""


def corridor_rows(quick):
    import json
    import subprocess
    import tempfile

    here = Path(__file__).resolve().parent
    rows = []
    lengths = (2000.0,) if quick else (3000.0, 10000.0)
    with tempfile.TemporaryDirectory() as tmp:
        for length in lengths:
            n = int(length * 200)
            labels = {}
            for tile in ("auto", None):
                path = str(Path(tmp) / f"{length}_{tile}.npy")
                code = _CORRIDOR_CHILD.format(
                    bench=str(here),
                    root=str(here.parent),
                    length=length,
                    n=n,
                    tile=tile,
                    labels=path,
                )
                out = subprocess.run(
                    [sys.executable, "-c", code], capture_output=True, text=True
                )
                if out.returncode != 0:
                    raise RuntimeError(out.stderr[-2000:])
                row = json.loads(out.stdout.strip().splitlines()[-1])
                if Path(path).exists():
                    labels[tile] = np.load(path)
                rows.append(row)
                print(row)
            if len(labels) == 2:
                rows[-2]["same_labels_as_one_raster"] = bool(
                    np.array_equal(labels["auto"], labels[None])
                )
    return rows


def main(quick: bool = False) -> dict:
    info = print_machine()
    rows = []
    from tests._street_fixture import synthetic_street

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
            md.append(
                "A supervised ceiling — gradient boosting trained on Autzen's own labels, spatial 5-fold CV "
                f"(200 ft blocks) — reaches F1 {r['supervised_ceiling_f1_geometry']:.3f} from local height features "
                f"and {r['supervised_ceiling_f1_geometry_attributes']:.3f} with intensity, return and scan attributes: "
                "the labels themselves cap any method near these values, far below 0.90."
            )
    corridors = corridor_rows(quick)
    md.append("")
    md.append(
        '## Long corridors: tiles (`tile_size="auto"`) against one raster (`tile_size=None`)'
    )
    md.append("")
    md.append(
        "Diagonal corridor, 8 m road, 200 points per metre, a car-sized box every 100 m; one subprocess per run."
    )
    md.append("")
    md.append(
        "| corridor | points | tile_size | tiles | seconds | peak RSS GiB | RSS after data GiB | F1 | same labels as one raster |"
    )
    md.append("|---|---|---|---|---|---|---|---|---|")
    for c in corridors:
        sec = (
            "refused (raster too large)"
            if c["seconds"] is None
            else f"{c['seconds']:.1f}"
        )
        f1 = "" if c["f1"] is None else f"{c['f1']:.4f}"
        md.append(
            f"| {c['length_m'] / 1000:.0f} km | {c['points']:,} | {c['tile_size']} | {c['tiles'] or ''} | {sec} | "
            f"{c['peak_rss_gib']:.2f} | {c['rss_after_data_gib']:.2f} | {f1} | {c.get('same_labels_as_one_raster', '')} |"
        )
    md.append("")
    results = {"machine": info, "quick": quick, "rows": rows, "corridors": corridors}
    save_results("ground_quick" if quick else "ground", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
