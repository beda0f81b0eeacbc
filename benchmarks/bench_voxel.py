"""Voxelisation speed: VoxelGridTransformer's numba kernel vs NumPy peers.

Peers, measured in the same run on the same segments (hit grids, bottom
centring, 32^3 at 0.2 m): a per-object NumPy loop and one vectorised NumPy
pass over all points. Also times the other modes (density, fit-to-extent,
free-space rays, sparse output, rotated copies).

    python benchmarks/bench_voxel.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import print_machine, save_results  # noqa: E402

from sklearn_mls import SegmentArray, VoxelGridTransformer  # noqa: E402
from sklearn_mls._voxel_kernels import (  # noqa: E402
    voxelize_numpy_loop,
    voxelize_numpy_vectorized,
)


def make_segments(n_segments, mean_points, seed=0):
    """Street-object-like segments: 0.5-6 m objects, lognormal point counts,
    sensor position columns after x, y, z (for the free-space mode)."""
    rng = np.random.default_rng(seed)
    lens = np.maximum(
        20, rng.lognormal(np.log(mean_points), 0.6, n_segments).astype(np.int64)
    )
    parts = []
    for m in lens:
        size = rng.uniform([0.3, 0.3, 0.5], [4.5, 2.0, 6.0])
        p = rng.uniform(0, 1, size=(m, 3)) * size + rng.uniform(-100, 100, 3)
        sensor = np.broadcast_to(p.mean(0) + [15.0, 0.0, 1.5], (m, 3))
        parts.append(np.hstack([p, sensor]))
    return SegmentArray.from_list(parts)


def best_times(func, repeat):
    """Best wall time and best CPU (process) time over ``repeat`` runs."""
    import time

    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        func()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


_MEMORY_CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
import numpy as np
from _common import peak_rss_gib
from sklearn_mls import SegmentArray, VoxelGridTransformer
n, m = {n!r}, 30
rng = np.random.default_rng(0)
pts = rng.uniform(0, 2, (n * m, 3)) + np.repeat(rng.uniform(-50, 50, (n, 3)), m, 0)
seg = SegmentArray(pts, np.arange(n + 1) * m)
before = peak_rss_gib()
t0 = time.perf_counter()
grids = VoxelGridTransformer(32, 0.2, dtype={dtype!r}).fit_transform(seg)
print(json.dumps(dict(seconds=time.perf_counter() - t0, nbytes=grids.nbytes,
                      dtype=str(grids.dtype), peak_rss_gib=peak_rss_gib(),
                      rss_before_gib=before)))
"""


def grid_memory(n, dtype):
    """Dense 32^3 grids of ``n`` small segments in a child process: the
    output's bytes and the child's peak resident memory (``VmHWM``)."""
    import json
    import subprocess

    here = Path(__file__).resolve().parent
    code = _MEMORY_CHILD.format(
        bench=str(here), root=str(here.parent), n=n, dtype=dtype
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    row = json.loads(res.stdout.strip().splitlines()[-1])
    row.update(n_grids=n)
    return row


def main(quick: bool = False) -> dict:
    info = print_machine()
    import os

    info["loadavg_start"] = os.getloadavg()
    print(f"load average at start: {info['loadavg_start']}")
    n_seg, mean_pts = (300, 3000) if quick else (1500, 6000)
    seg = make_segments(n_seg, mean_pts)
    n_pts = seg.n_points
    print(f"{n_seg} segments, {n_pts / 1e6:.2f} M points, grid 32^3 at 0.2 m")
    repeat = 3 if quick else 5
    xyz = SegmentArray(seg.points[:, :3].copy(), seg.offsets)

    # n_jobs=-1: all threads (the default, None, is one thread)
    vt = VoxelGridTransformer(32, 0.2, n_jobs=-1).fit(xyz)
    vt.transform(xyz[:2])  # compile outside the timing
    ours = vt.transform(xyz)
    loop = voxelize_numpy_loop(xyz.points, xyz.offsets, 32, 0.2)
    vec = voxelize_numpy_vectorized(xyz.points, xyz.offsets, 32, 0.2)
    assert np.array_equal(ours, loop) and np.array_equal(ours, vec)
    del ours, loop, vec

    rows = []

    def add(name, func, n_points=n_pts):
        t, c = best_times(func, repeat)
        rows.append(
            {
                "method": name,
                "seconds": t,
                "cpu_seconds": c,
                "Mpts_per_s": n_points / t / 1e6,
                "Mpts_per_cpu_s": n_points / c / 1e6,
            }
        )
        print(
            f"  {name:48s} {t * 1e3:9.1f} ms  {n_points / t / 1e6:8.1f} M points/s"
            f"  ({n_points / c / 1e6:7.1f} M points per CPU-s)"
        )

    add(
        "numpy per-object loop (peer)",
        lambda: voxelize_numpy_loop(xyz.points, xyz.offsets, 32, 0.2),
    )
    add(
        "numpy vectorised (peer)",
        lambda: voxelize_numpy_vectorized(xyz.points, xyz.offsets, 32, 0.2),
    )
    add(
        "sklearn_mls numba, 1 thread",
        lambda: VoxelGridTransformer(32, 0.2, n_jobs=1).fit(xyz[:1]).transform(xyz),
    )
    add("sklearn_mls numba, all threads (hit)", lambda: vt.transform(xyz))
    v32 = VoxelGridTransformer(32, 0.2, dtype="float32").fit(xyz[:2])
    v32.transform(xyz[:2])
    add("sklearn_mls numba, hit, dtype='float32'", lambda: v32.transform(xyz))
    add(
        "  of which: kernel alone (no input validation)",
        lambda: vt.spec_.voxelize(xyz),
    )
    modes = [
        ("density", dict(occupancy="density", dtype="float32")),
        ("resolution='fit', centroid", dict(resolution="fit", centering="centroid")),
        ("output='sparse'", dict(output="sparse")),
    ]
    for label, kw in modes:
        v = VoxelGridTransformer(32, **{"resolution": 0.2, "n_jobs": -1, **kw})
        v.fit(xyz[:2])
        v.transform(xyz[:2])
        add(f"sklearn_mls numba, {label}", lambda v=v: v.transform(xyz))
    lazy = VoxelGridTransformer(32, 0.2, n_rotations=18, n_jobs=-1).fit_transform(xyz)
    idx = np.arange(len(xyz))
    lazy.batch(idx[:2], 1)
    add("sklearn_mls numba, rotated copy (k=5 of 18)", lambda: lazy.batch(idx, 5))
    fs = VoxelGridTransformer(
        32,
        0.2,
        occupancy="free_space",
        sensor_position_columns=[3, 4, 5],
        n_jobs=-1,
        dtype="float32",
    ).fit(seg[:2])
    fs.transform(seg[:2])
    add("sklearn_mls numba, free_space (ray casting)", lambda: fs.transform(seg))

    # memory of dense default (uint8) grids: 100,000 of them, and 10,000 in
    # both dtypes (100,000 float32 grids would need 13 GB)
    memory = [
        grid_memory(100_000, "uint8"),
        grid_memory(10_000, "uint8"),
        grid_memory(10_000, "float32"),
    ]
    for r in memory:
        print(r)

    by = {r["method"]: r["seconds"] for r in rows}
    main_t = by["sklearn_mls numba, all threads (hit)"]
    ratios = {
        "vs_numpy_loop": by["numpy per-object loop (peer)"] / main_t,
        "vs_numpy_vectorised": by["numpy vectorised (peer)"] / main_t,
    }
    mpts = n_pts / main_t / 1e6
    print(
        f"numba hit kernel: {mpts:.1f} M points/s; {ratios['vs_numpy_loop']:.1f}x "
        f"the per-object loop, {ratios['vs_numpy_vectorised']:.1f}x vectorised NumPy"
    )
    results = {
        "machine": info,
        "quick": quick,
        "n_segments": n_seg,
        "n_points": int(n_pts),
        "grid": "32^3 at 0.2 m, hit, bottom centring",
        "rows": rows,
        "ratios": ratios,
        "numba_hit_Mpts_per_s": mpts,
        "target_Mpts_per_s": 50.0,
        "grid_memory": memory,
    }
    md = [
        "# Voxelisation speed (VoxelGridTransformer)",
        "",
        f"`python benchmarks/bench_voxel.py{' --quick' if quick else ''}`; "
        f"{n_seg} segments, {n_pts / 1e6:.2f} M points, 32^3 grid at 0.2 m; "
        f"machine: {info['processor']}, {info['cpu_count']} CPUs, numba "
        f"{info['numba']}, numpy {info['numpy']}. Best of {repeat}. Load average "
        f"at start {tuple(round(v, 1) for v in info['loadavg_start'])}.",
        "",
        "| method | wall time (ms) | M points/s (wall) | M points per CPU-second |",
        "|---|---:|---:|---:|",
        *[
            f"| {r['method']} | {r['seconds'] * 1e3:.1f} | {r['Mpts_per_s']:.1f} | "
            f"{r['Mpts_per_cpu_s']:.1f} |"
            for r in rows
        ],
        "",
        "CPU-seconds are process time (all threads): on a shared, loaded machine "
        "they show the cost independent of how much of the CPU the run was given. "
        "`transform` = input validation (`check_segments`, single-threaded NumPy) "
        "+ the kernel; the kernel alone is the second row below it.",
        "",
        f"Numba hit kernel: **{mpts:.1f} M points/s** (target >= 50); "
        f"{ratios['vs_numpy_loop']:.1f}x the per-object NumPy loop, "
        f"{ratios['vs_numpy_vectorised']:.1f}x the vectorised NumPy peer "
        "(outputs checked identical).",
        "",
    ]
    md += [
        "## Memory of dense grids (32^3, one child process each)",
        "",
        "| grids | dtype | output GB | peak RSS GiB | seconds |",
        "|---:|---|---:|---:|---:|",
        *[
            f"| {r['n_grids']:,} | {r['dtype']} | {r['nbytes'] / 1e9:.2f} | "
            f"{r['peak_rss_gib']:.2f} | {r['seconds']:.1f} |"
            for r in memory
        ],
        "",
        "Peak RSS includes the interpreter, the libraries and the 30-point "
        "segments (72 MB per 100,000).",
        "",
    ]
    save_results("voxel_quick" if quick else "voxel", results, "\n".join(md))
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
