"""Connected-component segmentation: quality, speed against Open3D, memory.

Run: ``python benchmarks/bench_segmentation.py [--quick]``.

1. Quality on simulated street scenes (``make_street_scene``, Lynx sensor;
   the private surface-sampled street when the simulator is absent): the share
   of *isolated* objects (no other non-ground point within 0.5 m, at least
   ``min_points`` points) that come out as one segment holding >= 80 % of
   their points, plus over-segmentation (objects spread over >= 2 segments
   holding >= 10 % of them each) and under-segmentation (segments holding
   >= 20 % of each of >= 2 objects) counts.
2. Speed: the segmenter against Open3D's ``cluster_dbscan(eps, min_points=1)``
   (exact Euclidean clustering) on the same 1,000,000 non-ground points, in
   the same run, with a check that both give the same partition.
3. Scale: a 10,000,000-point scene segmented in a subprocess; peak resident
   memory (``VmHWM``) reported; tiled equals untiled there too.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import best_time, print_machine, save_results  # noqa: E402

from sklearn_mls import ConnectedComponentSegmenter, SceneSegmenter  # noqa: E402
from sklearn_mls._components import canonical_labels, radius_components  # noqa: E402


def load_scene(length, seed):
    """Simulated street: points, ground mask, instance ids, labels, source."""
    try:
        from sklearn_mls.datasets import make_street_scene

        b = make_street_scene(length, sensor="lynx", random_state=seed)
        labels = np.asarray(b.labels).astype(str)
        return (
            b.points,
            np.asarray(b.ground, bool),
            np.asarray(b.instance),
            labels,
            "make_street_scene",
        )
    except (ImportError, AttributeError, NotImplementedError):
        from tests._street_fixture import synthetic_street

        b = synthetic_street(length, density=300.0, random_state=seed)
        labels = np.where(
            b.instance >= 0, b.kinds[np.maximum(b.instance, 0)], "ground"
        ).astype(str)
        return b.points, b.ground, b.instance, labels, "synthetic_street"


def isolated_objects(points, ground, instance, gap=0.5):
    """Instance ids with no other non-ground point within ``gap`` metres."""
    from scipy.spatial import cKDTree

    ng = ~ground
    out = []
    for obj in np.unique(instance[instance >= 0]):
        m = instance == obj
        others = points[ng & ~m]
        if len(others) == 0:
            out.append(obj)
            continue
        d, _ = cKDTree(others).query(
            points[m & ng], k=1, distance_upper_bound=gap, workers=-1
        )
        if np.isinf(d).all():
            out.append(obj)
    return np.array(out, dtype=np.int64)


def evaluate(index, instance, isolated, min_points):
    """Quality counts of a per-point segment index against instance ids."""
    objs = np.unique(instance[instance >= 0])
    one_segment = []
    over = 0
    share = {}  # (segment, object) -> points
    for obj in objs:
        m = instance == obj
        n = int(m.sum())
        seg = index[m]
        lab, cnt = np.unique(seg[seg >= 0], return_counts=True)
        if obj in isolated and n >= min_points:
            one_segment.append(bool(lab.size and cnt.max() >= 0.8 * n))
        if (cnt >= 0.1 * n).sum() >= 2:
            over += 1
        for s_, c in zip(lab, cnt):
            if c >= 0.2 * n:
                share.setdefault(int(s_), []).append(int(obj))
    under = sum(1 for v in share.values() if len(v) >= 2)
    return {
        "isolated_objects": len(one_segment),
        "isolated_one_segment": int(sum(one_segment)),
        "isolated_one_segment_rate": float(np.mean(one_segment))
        if one_segment
        else float("nan"),
        "objects": len(objs),
        "over_segmented": over,
        "under_segmented_segments": under,
    }


def quality(quick):
    rows = []
    seeds = (0,) if quick else (0, 1, 2)
    length = 60.0 if quick else 100.0
    configs = [
        ("defaults (0.2 m, 500 pts)", {}),
        ("0.2 m, 100 pts", {"min_points": 100}),
        (
            "0.3 m, 100 pts, refine 0.2 m",
            {"max_distance": 0.3, "min_points": 100, "refine_distance": 0.2},
        ),
    ]
    totals = {
        name: {"good": 0, "iso": 0, "over": 0, "under": 0, "objects": 0}
        for name, _ in configs
    }
    source = None
    for seed in seeds:
        points, ground, instance, _, source = load_scene(length, seed)
        iso = isolated_objects(points, ground, instance)
        for name, params in configs:
            seg = ConnectedComponentSegmenter(**params)
            t0 = time.perf_counter()
            scene = SceneSegmenter(segmenter=seg).fit(points)
            dt = time.perf_counter() - t0
            q = evaluate(scene.labels_, instance, iso, seg.min_points)
            q.update(
                config=name,
                seed=seed,
                points=len(points),
                segments=scene.n_segments_,
                seconds=dt,
            )
            rows.append(q)
            t = totals[name]
            t["good"] += q["isolated_one_segment"]
            t["iso"] += q["isolated_objects"]
            t["over"] += q["over_segmented"]
            t["under"] += q["under_segmented_segments"]
            t["objects"] += q["objects"]
    summary = [
        {"config": name, **t, "rate": t["good"] / max(t["iso"], 1)}
        for name, t in totals.items()
    ]
    return {
        "source": source,
        "length": length,
        "seeds": list(seeds),
        "rows": rows,
        "summary": summary,
    }


def million_points(n_target, seed=0):
    """``n_target`` non-ground points of simulated streets (placed end to end)."""
    parts, total, k = [], 0, 0
    source = None
    while total < n_target:
        points, ground, _, _, source = load_scene(100.0, seed + k)
        p = points[~ground] + [105.0 * k, 0, 0]
        parts.append(p)
        total += len(p)
        k += 1
    return np.concatenate(parts)[:n_target], source


def speed(quick):
    n = 300_000 if quick else 1_000_000
    xyz, source = million_points(n)
    radius = 0.2
    out = {
        "n_points": len(xyz),
        "radius": radius,
        "source": source + " non-ground points",
    }
    radius_components(xyz[:1000], radius)  # compile
    t_ccl = best_time(lambda: radius_components(xyz, radius), repeat=3)
    seg1 = ConnectedComponentSegmenter(min_points=1, refine=False, max_extent=None)
    t_est = best_time(lambda: seg1.fit(xyz), repeat=3)
    seg2 = ConnectedComponentSegmenter(
        min_points=1, refine=False, max_extent=None, tile_size=25.0, n_jobs=2
    )
    t_tiled = best_time(lambda: seg2.fit(xyz), repeat=3)
    labels = seg1.fit(xyz).labels_
    assert np.array_equal(labels, seg2.fit(xyz).labels_), "tiled != untiled"
    out.update(
        seconds_kernel=t_ccl,
        seconds_estimator=t_est,
        seconds_tiled_2jobs=t_tiled,
        mpts_per_s_estimator=len(xyz) / t_est / 1e6,
        mpts_per_s_tiled_2jobs=len(xyz) / t_tiled / 1e6,
        n_components=int(labels.max()) + 1,
    )
    try:
        import open3d as o3d
    except Exception as exc:  # noqa: BLE001 - benchmark-only peer
        out["open3d"] = f"not available: {exc}"
        return out
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    t_o3d = best_time(
        lambda: pcd.cluster_dbscan(eps=radius, min_points=1),
        repeat=1 if not quick else 2,
    )
    o3d_labels = np.asarray(pcd.cluster_dbscan(eps=radius, min_points=1))
    same = bool(np.array_equal(canonical_labels(o3d_labels), labels))
    out.update(
        open3d=o3d.__version__,
        seconds_open3d=t_o3d,
        mpts_per_s_open3d=len(xyz) / t_o3d / 1e6,
        ratio_estimator_vs_open3d=t_o3d / t_est,
        ratio_tiled_2jobs_vs_open3d=t_o3d / t_tiled,
        same_partition_as_open3d=same,
    )
    return out


_MEMORY_CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from _common import peak_rss_gib
from sklearn_mls import ConnectedComponentSegmenter
from tests._street_fixture import synthetic_street
n = {n}
b = synthetic_street(100.0, density=400.0, random_state=0)
block = b.points[~b.ground]
reps = -(-n // len(block))
xyz = np.empty((reps * len(block), 3))
for k in range(reps):
    xyz[k * len(block):(k + 1) * len(block)] = block + [105.0 * k, 0, 0]
xyz = xyz[:n]
del b, block
rss_data = peak_rss_gib()
t0 = time.perf_counter()
seg = ConnectedComponentSegmenter(tile_size={tile}).fit(xyz)
dt = time.perf_counter() - t0
rss = peak_rss_gib()
print(json.dumps(dict(n_points=len(xyz), seconds=dt, segments=seg.n_segments_,
                      peak_rss_gib=rss, rss_after_data_gib=rss_data,
                      data_gib=xyz.nbytes / 2**30, tile_size={tile})))
"""


def memory(quick):
    n = 2_000_000 if quick else 10_000_000
    root = str(Path(__file__).resolve().parents[1])
    res = []
    for tile in (None, 100.0):
        code = _MEMORY_CHILD.format(
            root=root, bench=str(Path(__file__).resolve().parent), n=n, tile=tile
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        res.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return res


def main(quick: bool = False) -> dict:
    info = print_machine()
    results = {"machine": info, "quick": quick}
    results["speed"] = speed(quick)
    print(json.dumps(results["speed"], indent=1))
    results["memory"] = memory(quick)
    print(json.dumps(results["memory"], indent=1))
    results["quality"] = quality(quick)
    s = results["speed"]
    md = [f"# Segmentation benchmark{' (quick)' if quick else ''}", ""]
    md.append(
        f"Machine: {info.get('processor')}, {info.get('cpu_count')} cores; numba {info.get('numba')}, open3d {info.get('open3d')}"
    )
    md.append("")
    md.append(
        f"## Speed: {s['n_points']:,} points ({s['source']}), radius {s['radius']} m"
    )
    md.append("")
    md.append("| method | seconds | M points/s | ratio vs Open3D |")
    md.append("|---|---|---|---|")
    o3d_t = s.get("seconds_open3d")

    def ratio(t):
        return f"{o3d_t / t:.2f}x" if o3d_t else "n/a"

    md.append(
        f"| grid union-find kernel (1 thread) | {s['seconds_kernel']:.3f} | {s['n_points'] / s['seconds_kernel'] / 1e6:.2f} | {ratio(s['seconds_kernel'])} |"
    )
    md.append(
        f"| ConnectedComponentSegmenter (1 job) | {s['seconds_estimator']:.3f} | {s['mpts_per_s_estimator']:.2f} | {ratio(s['seconds_estimator'])} |"
    )
    md.append(
        f"| ConnectedComponentSegmenter (tile 25 m, 2 jobs) | {s['seconds_tiled_2jobs']:.3f} | {s['mpts_per_s_tiled_2jobs']:.2f} | {ratio(s['seconds_tiled_2jobs'])} |"
    )
    if o3d_t:
        md.append(
            f"| Open3D cluster_dbscan(min_points=1) | {o3d_t:.3f} | {s['mpts_per_s_open3d']:.2f} | 1.00x |"
        )
        md.append("")
        md.append(
            f"Same partition as Open3D: {s['same_partition_as_open3d']}; components: {s['n_components']}"
        )
    md.append("")
    md.append("## Memory (subprocess, peak resident set)")
    md.append("")
    md.append(
        "| points | tile_size | seconds | segments | data GiB | RSS after data GiB | peak RSS GiB |"
    )
    md.append("|---|---|---|---|---|---|---|")
    for m in results["memory"]:
        md.append(
            f"| {m['n_points']:,} | {m['tile_size']} | {m['seconds']:.1f} | {m['segments']} | {m['data_gib']:.2f} | {m['rss_after_data_gib']:.2f} | {m['peak_rss_gib']:.2f} |"
        )
    q = results["quality"]
    md.append("")
    md.append(
        f"## Quality on {q['source']} ({q['length']:.0f} m, Lynx, seeds {q['seeds']}), after GroundFilter()"
    )
    md.append("")
    md.append(
        "| segmenter | isolated objects one segment >= 80 % | rate | over-segmented objects | under-segmented segments | objects |"
    )
    md.append("|---|---|---|---|---|---|")
    for r in q["summary"]:
        md.append(
            f"| {r['config']} | {r['good']} / {r['iso']} | {r['rate']:.1%} | {r['over']} | {r['under']} | {r['objects']} |"
        )
    md.append("")
    save_results(
        "segmentation_quick" if quick else "segmentation", results, "\n".join(md) + "\n"
    )
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
