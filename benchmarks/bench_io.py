"""Scene IO and loaders: throughput against plain laspy / pandas, and Morton order.

Measured in the same run, as ratios (ours / peer time; < 1 is faster):

- ``read_las`` (coordinates + default attributes, with the truncation checks)
  against ``laspy.read`` + stacking the same arrays, on LAS and LAZ;
  ``iter_las_chunks`` against ``read_las``;
- ``write_las`` (str labels -> codes, segment_id extra dimension, class VLR)
  against a hand-written ``laspy.LasData`` write with integer codes;
- ``read_xyz`` against ``pandas.read_csv`` on the DALES object files (when
  ``../shared/data`` is present), and the object loaders' wall time;
- Morton order (DESIGN §6): cKDTree build + 16-NN query (``workers=-1``) on
  the same street-like points in Morton order and in random order, with the
  cost of computing the order itself.

Run: ``python benchmarks/bench_io.py [--quick]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, best_time, print_machine, save_results  # noqa: E402

from sklearn_mls.datasets import (  # noqa: E402
    iter_las_chunks,
    load_dales_objects,
    load_lidarnet,
    read_las,
    read_xyz,
    write_las,
)
from sklearn_mls.utils._spatial import morton_order  # noqa: E402


def _street(n, rng):
    """Street-like points: a cambered road plane, facades, poles, car boxes."""
    k = n // 4
    x = rng.uniform(0, 200, k)
    y = rng.uniform(-10, 10, k)
    ground = np.column_stack([x, y, 0.02 * (10 - np.abs(y)) + rng.normal(0, 0.01, k)])
    fx = rng.uniform(0, 200, k)
    fz = rng.uniform(0, 12, k)
    fy = np.where(rng.random(k) < 0.5, -12.0, 12.0) + rng.normal(0, 0.02, k)
    facade = np.column_stack([fx, fy, fz])
    m = n - 2 * k
    centres = np.column_stack(
        [rng.uniform(0, 200, 300), rng.uniform(-9, 9, 300), np.zeros(300)]
    )
    c = centres[rng.integers(0, 300, m)]
    objs = c + rng.uniform([-2, -1, 0], [2, 1, 1.6], (m, 3))
    return np.vstack([ground, facade, objs])


def _peer_read(path):
    import laspy

    las = laspy.read(path)
    pts = np.column_stack([las.x, las.y, las.z])
    attrs = {
        a: np.asarray(las[a])
        for a in ("intensity", "return_number", "number_of_returns", "gps_time")
        + ("classification",)
        if a in las.point_format.dimension_names
    }
    return pts, attrs


def _peer_write(path, pts, codes, seg):
    import laspy

    h = laspy.LasHeader(point_format=6, version="1.4")
    h.scales = np.full(3, 0.001)
    h.offsets = np.floor(pts.min(axis=0))
    h.add_extra_dim(laspy.ExtraBytesParams(name="segment_id", type=np.int32))
    las = laspy.LasData(h)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.classification = codes
    las.segment_id = seg
    las.write(path)


def main(quick=False):
    info = print_machine()
    rng = np.random.default_rng(0)
    n = 300_000 if quick else 2_000_000
    repeat = 2 if quick else 3
    pts = _street(n, rng)
    names = np.array(["ground", "building", "car", "pole", "tree"])
    labels = names[rng.integers(0, 5, n)]
    code_of = {"ground": 2, "building": 6, "car": 64, "pole": 66, "tree": 5}
    uniq, inv = np.unique(labels, return_inverse=True)
    codes = np.array([code_of[s] for s in uniq], dtype=np.uint8)[inv]
    seg = rng.integers(-1, 1000, n).astype(np.int32)
    rows = []
    results = {"machine": info, "n_points": n, "quick": quick}
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".las", ".laz"):
            ours_p = Path(tmp) / f"ours{suffix}"
            peer_p = Path(tmp) / f"peer{suffix}"
            t_w = best_time(lambda p=ours_p: write_las(p, pts, labels, seg), repeat)
            t_pw = best_time(lambda p=peer_p: _peer_write(p, pts, codes, seg), repeat)
            t_r = best_time(lambda p=ours_p: read_las(p), repeat)
            t_pr = best_time(lambda p=ours_p: _peer_read(p), repeat)
            t_it = best_time(
                lambda p=ours_p: sum(
                    len(c.points) for c in iter_las_chunks(p, 250_000)
                ),
                repeat,
            )
            t_sort = best_time(lambda p=ours_p: read_las(p, sort="morton"), repeat)
            for what, t, peer, peer_name in [
                ("write_las", t_w, t_pw, "laspy LasData.write"),
                ("read_las", t_r, t_pr, "laspy.read + stack"),
                ("iter_las_chunks (250k)", t_it, t_r, "read_las"),
                ('read_las(sort="morton")', t_sort, t_r, "read_las"),
            ]:
                rows.append(
                    (f"{what} {suffix}", n, t, peer_name, peer, t / peer, n / t / 1e6)
                )
        # Morton order vs random order for neighbour search
        from scipy.spatial import cKDTree

        n_knn = 150_000 if quick else 500_000
        shuffled = pts[rng.permutation(n)[:n_knn]]
        t_order = best_time(lambda: morton_order(shuffled), repeat)
        sorted_pts = shuffled[morton_order(shuffled)]

        def knn(p):
            tree = cKDTree(p)
            tree.query(p, k=16, workers=-1)

        t_rand = best_time(lambda: knn(shuffled), repeat)
        t_mort = best_time(lambda: knn(sorted_pts), repeat)
        rows.append(
            (
                "kNN k=16 on Morton order",
                n_knn,
                t_mort,
                "random order",
                t_rand,
                t_mort / t_rand,
                n_knn / t_mort / 1e6,
            )
        )
        rows.append(
            (
                "morton_order itself",
                n_knn,
                t_order,
                "kNN on random order",
                t_rand,
                t_order / t_rand,
                n_knn / t_order / 1e6,
            )
        )
        results["morton_speedup_knn"] = t_rand / t_mort
    # text and object loaders on the real files
    dales = DATA / "dales-objects"
    lidarnet = DATA / "lidarnet-v1"
    if dales.is_dir():
        import pandas as pd

        files = sorted(dales.glob("*.xyz"))
        n_txt = sum(len(read_xyz(f).points) for f in files)
        t_x = best_time(lambda: [read_xyz(f) for f in files], repeat)
        t_px = best_time(
            lambda: [pd.read_csv(f, sep=r"\s+", header=None).to_numpy() for f in files],
            repeat,
        )
        rows.append(
            (
                f"read_xyz DALES ({len(files)} files)",
                n_txt,
                t_x,
                "pandas.read_csv",
                t_px,
                t_x / t_px,
                n_txt / t_x / 1e6,
            )
        )
        t_d = best_time(lambda: load_dales_objects(dales), repeat)
        rows.append(
            (
                "load_dales_objects",
                n_txt,
                t_d,
                "read_xyz loop",
                t_x,
                t_d / t_x,
                n_txt / t_d / 1e6,
            )
        )
    if lidarnet.is_dir():
        ds = load_lidarnet(lidarnet)
        t_l = best_time(lambda: load_lidarnet(lidarnet), repeat)
        rows.append(
            (
                f"load_lidarnet ({len(ds.data)} files)",
                ds.data.n_points,
                t_l,
                "-",
                float("nan"),
                float("nan"),
                ds.data.n_points / t_l / 1e6,
            )
        )
    results["rows"] = [
        dict(
            zip(
                (
                    "what",
                    "points",
                    "seconds",
                    "peer",
                    "peer_seconds",
                    "ratio",
                    "mpoints_per_s",
                ),
                r,
            )
        )
        for r in rows
    ]
    md = [
        f"# Scene IO benchmark ({'quick' if quick else 'full'})",
        "",
        f"Machine: {info['platform']}, {info['cpu_count']} CPUs; numpy "
        f"{info['numpy']}, scipy {info['scipy']}. Best of {repeat} runs.",
        "",
        "| operation | points | time (s) | peer | peer time (s) | ratio ours/peer "
        "| M points/s |",
        "|---|---:|---:|---|---:|---:|---:|",
    ]
    for what, npts, t, peer, tp, ratio, mps in rows:
        md.append(
            f"| {what} | {npts:,} | {t:.3f} | {peer} | {tp:.3f} | {ratio:.2f} "
            f"| {mps:.2f} |"
        )
    md += [
        "",
        f"Morton order speeds kNN (cKDTree build + k=16 query, workers=-1) up "
        f"{results['morton_speedup_knn']:.2f}x over random order.",
        "",
    ]
    save_results("io_quick" if quick else "io", results, "\n".join(md))
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
