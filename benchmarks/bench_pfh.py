"""PFH speed: sklearn_mls.PFHExtractor against Open3D's FPFH, same cloud, same run.

Task: descriptors at every point of a 1,000,000-point street-like cloud
(simulated street objects, one segment per object, points spatially sorted
within each segment). Ours: ``PFHExtractor(k=6)`` end to end (neighbour
search + PCA normals + 125-bin PFH histograms, float32 output). Peer:
Open3D's ``compute_fpfh_feature`` with KNN 30, timed without and with its
``estimate_normals`` (same KNN 30), both on all cores. Each variant runs
``repeats`` times, interleaved; the best time counts. Peak memory is the
increase of the resident set size (sampled every 2 ms) of a fresh process
running only that variant, over its size once the data is loaded.

Run: ``python benchmarks/bench_pfh.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import machine_info, print_machine, save_results  # noqa: E402

from sklearn_mls import PFHExtractor, SegmentArray  # noqa: E402


# ------------------------------------------------------------------ data
def _local_street(n_points, rng):
    """Fallback street-like cloud: poles, car bodies, crowns, facades."""
    segs, n = [], 0
    while n < n_points:
        m = int(rng.integers(300, 6000))
        kind = rng.integers(0, 4)
        if kind == 0:
            t = rng.uniform(0, 2 * np.pi, m)
            p = np.c_[0.12 * np.cos(t), 0.12 * np.sin(t), rng.uniform(0, 6, m)]
        elif kind == 1:
            size = np.array([4.2, 1.8, 1.5])
            p = rng.random((m, 3)) * size
            face = rng.integers(0, 3, m)
            p[np.arange(m), face] = np.where(rng.random(m) < 0.5, 0, size[face])
        elif kind == 2:
            d = rng.normal(size=(m, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            p = d * rng.uniform(0.7, 1.0, (m, 1)) * [2.5, 2.5, 2.0] + [0, 0, 5]
        else:
            p = np.c_[rng.uniform(0, 15, m), np.zeros(m), rng.uniform(0, 9, m)]
        p += rng.normal(scale=0.01, size=p.shape)
        p[:, :2] += rng.uniform(0, 800, 2)
        segs.append(p)
        n += m
    return segs


def street_cloud(n_points, random_state=0):
    """Segments totalling exactly ``n_points``, Morton-sorted within each."""
    rng = np.random.default_rng(random_state)
    source = "sklearn_mls.datasets.make_street_objects(sensor='lynx')"
    try:
        from sklearn_mls.datasets import make_street_objects

        segs, total, seed = [], 0, random_state
        while total < n_points:
            X, _ = make_street_objects(8, sensor="lynx", random_state=seed)
            for s in X:
                segs.append(np.array(s[:, :3], dtype=np.float64))
                total += len(s)
            seed += 1
    except Exception as exc:  # noqa: BLE001 - simulator not available
        source = f"local generator ({type(exc).__name__}: {exc})"
        segs = _local_street(n_points, rng)
    out, total = [], 0
    for s in segs:
        take = min(len(s), n_points - total)
        if take <= 0:
            break
        out.append(s[:take])
        total += take
    from sklearn_mls.utils._spatial import morton_order

    out = [s[morton_order(s)] for s in out]
    return SegmentArray.from_list(out), source


# -------------------------------------------------------------- variants
def _ours(X, feature="pfh", k=6):
    # n_jobs=-1: every core (the default, None, is one thread)
    return PFHExtractor(k=k, feature=feature, n_jobs=-1).fit(X[:1]).transform(X)


def _ours_streamed(X, chunk=200_000):
    est = PFHExtractor(k=6, n_jobs=-1).fit(X[:1])
    total = 0.0
    for _, d in est.iter_transform(X, chunk_size=chunk):
        total += float(d.data[:, 0].sum())  # consume, then drop the chunk
    return total


def _o3d_cloud(xyz):
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))


def _o3d_fpfh(pc):
    import open3d as o3d

    return o3d.pipelines.registration.compute_fpfh_feature(
        pc, o3d.geometry.KDTreeSearchParamKNN(30)
    )


def _o3d_normals(pc):
    import open3d as o3d

    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))


def _o3d_full(xyz):
    pc = _o3d_cloud(xyz)
    _o3d_normals(pc)
    return _o3d_fpfh(pc)


VARIANTS = {
    "ours_pfh_k6": lambda X, xyz: _ours(X),
    "ours_pfh_k6_streamed": lambda X, xyz: _ours_streamed(X),
    "ours_fpfh_k30": lambda X, xyz: _ours(X, "fpfh", 30),
    "open3d_normals_fpfh_knn30": lambda X, xyz: _o3d_full(xyz),
}


def _memory_child(path, variant):
    """Run one variant in this (fresh) process; print peak RSS increase (MiB)."""
    z = np.load(path)
    X = SegmentArray(z["points"], z["offsets"])
    xyz = np.ascontiguousarray(X.points[:, :3])
    if variant.startswith("ours"):
        n_warm = int(np.searchsorted(np.cumsum(X.lengths), 30_000)) + 1
        _ours(X[:n_warm])  # load the compiled kernels before the baseline
    else:
        _o3d_full(xyz[:1000])
    import threading

    page = os.sysconf("SC_PAGE_SIZE")

    def rss():
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * page

    base = rss()
    peak = [base]
    done = threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], rss())
            time.sleep(0.002)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    VARIANTS[variant](X, xyz)
    done.set()
    th.join()
    peak[0] = max(peak[0], rss())
    print(json.dumps({"peak_increase_mib": (peak[0] - base) / 2**20}))


def _peak_memory(X, variant):
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "cloud.npz")
        np.savez(path, points=X.points, offsets=X.offsets)
        res = subprocess.run(
            [sys.executable, __file__, "--memory-child", path, variant],
            capture_output=True,
            text=True,
            check=True,
        )
    return json.loads(res.stdout.strip().splitlines()[-1])["peak_increase_mib"]


# ------------------------------------------------------------------ main
def main(quick: bool = False) -> dict:
    info = print_machine(machine_info())
    n_points = 200_000 if quick else 1_000_000
    repeats = 2 if quick else 3
    t0 = time.perf_counter()
    X, source = street_cloud(n_points)
    print(
        f"cloud: {X.n_points} points, {len(X)} segments from {source} "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    xyz = np.ascontiguousarray(X.points[:, :3])
    # compile / load the numba cache (serial and parallel builds) untimed
    n_warm = int(np.searchsorted(np.cumsum(X.lengths), 30_000)) + 1
    _ours(X[:n_warm])
    _ours(X[:n_warm], "fpfh", 30)
    try:
        import open3d  # noqa: F401

        has_o3d = True
    except Exception as exc:  # noqa: BLE001
        has_o3d = False
        print(f"Open3D unavailable ({exc}); peer rows skipped")
    times = {
        k: []
        for k in (
            "ours_pfh_k6",
            "ours_pfh_k6_streamed",
            "ours_fpfh_k30",
            "open3d_fpfh_knn30",
            "open3d_normals_knn30",
        )
    }
    for r in range(repeats):
        t = time.perf_counter()
        out = _ours(X)
        times["ours_pfh_k6"].append(time.perf_counter() - t)
        shape = out.data.shape
        del out
        if has_o3d:
            pc = _o3d_cloud(xyz)
            t = time.perf_counter()
            _o3d_normals(pc)
            times["open3d_normals_knn30"].append(time.perf_counter() - t)
            t = time.perf_counter()
            f = _o3d_fpfh(pc)
            times["open3d_fpfh_knn30"].append(time.perf_counter() - t)
            del f, pc
        t = time.perf_counter()
        _ours_streamed(X)
        times["ours_pfh_k6_streamed"].append(time.perf_counter() - t)
        if r == 0 or not quick:
            t = time.perf_counter()
            _ours(X, "fpfh", 30)
            times["ours_fpfh_k30"].append(time.perf_counter() - t)
        print(
            f"repeat {r + 1}/{repeats}: "
            + ", ".join(f"{k}={v[-1]:.2f}s" for k, v in times.items() if v)
        )
    best = {k: min(v) for k, v in times.items() if v}
    rate = {k: X.n_points / v for k, v in best.items()}
    if has_o3d:
        rate["open3d_normals_plus_fpfh_knn30"] = X.n_points / (
            best["open3d_normals_knn30"] + best["open3d_fpfh_knn30"]
        )
    mem = {}
    for v in ("ours_pfh_k6", "ours_pfh_k6_streamed") + (
        ("open3d_normals_fpfh_knn30",) if has_o3d else ()
    ):
        mem[v] = _peak_memory(X, v)
    ratios = {}
    if has_o3d:
        ratios["pfh_k6_vs_open3d_fpfh_only"] = (
            best["open3d_fpfh_knn30"] / best["ours_pfh_k6"]
        )
        ratios["pfh_k6_vs_open3d_normals_plus_fpfh"] = (
            best["open3d_fpfh_knn30"] + best["open3d_normals_knn30"]
        ) / best["ours_pfh_k6"]
        ratios["fpfh_k30_vs_open3d_normals_plus_fpfh"] = (
            best["open3d_fpfh_knn30"] + best["open3d_normals_knn30"]
        ) / best["ours_fpfh_k30"]
    load = os.getloadavg()
    results = {
        "machine": info,
        "load_average_at_end": load,
        "cloud": {"n_points": X.n_points, "n_segments": len(X), "source": source},
        "output_shape": shape,
        "repeats": repeats,
        "times_s": times,
        "best_s": best,
        "points_per_s": rate,
        "ratios": ratios,
        "peak_rss_increase_mib": mem,
    }
    rows = [
        ("ours: PFHExtractor(k=6), search + normals + PFH-125, float32", "ours_pfh_k6"),
        (
            "ours: same, streamed with iter_transform(chunk_size=200000)",
            "ours_pfh_k6_streamed",
        ),
        (
            "ours: PFHExtractor(k=30, feature='fpfh'), search + normals + FPFH-33",
            "ours_fpfh_k30",
        ),
        ("Open3D: compute_fpfh_feature KNN 30 (normals given)", "open3d_fpfh_knn30"),
        ("Open3D: estimate_normals KNN 30", "open3d_normals_knn30"),
    ]
    md = [
        "# PFH benchmark",
        "",
        "Machine: "
        + json.dumps(
            {
                k: info[k]
                for k in (
                    "python",
                    "platform",
                    "cpu_count",
                    "numpy",
                    "scipy",
                    "numba",
                    "open3d",
                )
            }
        ),
        f"Load average at end (1, 5, 15 min): {tuple(round(x, 2) for x in load)} "
        "(shared machine: absolute times are noisy, ratios are from the same run)",
        "",
        f"Cloud: {X.n_points} points in {len(X)} segments ({source}), Morton-sorted "
        f"within segments; best of {repeats} interleaved repeats.",
        "",
        "| variant | best s | points/s | peak RSS increase MiB |",
        "|---|---|---|---|",
    ]
    mem_key = {
        "ours_pfh_k6": "ours_pfh_k6",
        "ours_pfh_k6_streamed": "ours_pfh_k6_streamed",
    }
    for label, key in rows:
        if key not in best:
            continue
        m = mem.get(mem_key.get(key, ""))
        md.append(
            f"| {label} | {best[key]:.3f} | {rate[key]:,.0f} | "
            f"{'' if m is None else f'{m:.0f}'} |"
        )
    if has_o3d:
        md.append(
            f"| Open3D: normals + FPFH KNN 30 | "
            f"{best['open3d_normals_knn30'] + best['open3d_fpfh_knn30']:.3f} | "
            f"{rate['open3d_normals_plus_fpfh_knn30']:,.0f} | "
            f"{mem['open3d_normals_fpfh_knn30']:.0f} |"
        )
        md += [
            "",
            "| ratio (throughput, ours / Open3D) | value |",
            "|---|---|",
            f"| PFH k=6 end to end vs Open3D FPFH KNN 30 alone | "
            f"{ratios['pfh_k6_vs_open3d_fpfh_only']:.2f}x |",
            f"| PFH k=6 end to end vs Open3D normals + FPFH KNN 30 | "
            f"{ratios['pfh_k6_vs_open3d_normals_plus_fpfh']:.2f}x |",
            f"| FPFH k=30 end to end vs Open3D normals + FPFH KNN 30 (same task) | "
            f"{ratios['fpfh_k30_vs_open3d_normals_plus_fpfh']:.2f}x |",
        ]
    md.append("")
    md.append(
        f"Output of ours: {shape[0]} x {shape[1]} float32 = "
        f"{shape[0] * shape[1] * 4 / 2**20:.0f} MiB (part of its peak)."
    )
    md.append("")
    save_results("pfh_quick" if quick else "pfh", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--memory-child":
        _memory_child(sys.argv[2], sys.argv[3])
        sys.exit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="200k points, 2 repeats")
    main(parser.parse_args().quick)
