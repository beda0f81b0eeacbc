"""Out-of-core ``sklearn-mls segment --stream``: peak memory and time against
the in-memory run of the same command on the same scan (same run).

Run: ``python benchmarks/bench_stream.py [--quick]``.

The scan: simulated streets with ground (``synthetic_street``, 100 m,
400 points/m², 691,215 points each) placed end to end, whole streets up to
at least 10,000,000 points (2,000,000 with ``--quick``; then three times as
many, streamed only), written as an uncompressed LAS. Each mode runs in its own
subprocess (peak resident memory from ``VmHWM``) with the command's defaults;
their outputs must be identical, which is checked.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import print_machine, save_results  # noqa: E402

_CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
from _common import peak_rss_gib
from sklearn_mls._cli import main
t0 = time.perf_counter()
rc = main({argv!r})
print(json.dumps(dict(rc=rc, seconds=time.perf_counter() - t0, peak_rss_gib=peak_rss_gib())))
"""


def make_scan(path, n_points):
    """Whole streets end to end (at least ``n_points`` points), written chunk
    by chunk; returns the point count."""
    from sklearn_mls.datasets import LasWriter
    from tests._street_fixture import synthetic_street

    street = synthetic_street(100.0, density=400.0, random_state=0).points
    rng = np.random.default_rng(0)
    total = 0
    with LasWriter(path, scale=0.001, offset=[0.0, -50.0, -10.0]) as writer:
        k = 0
        while total < n_points:
            block = street + [105.0 * k, 0, 0]
            writer.write(
                block,
                attributes={"intensity": rng.integers(0, 4000, len(block))},
            )
            total += len(block)
            k += 1
    return total


def run_mode(scan, out, mode):
    here = Path(__file__).resolve().parent
    argv = [
        "segment", str(scan), "-o", str(out), "-q", "--stream", mode,
    ]  # fmt: skip
    code = _CHILD.format(bench=str(here), root=str(here.parent), argv=argv)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    row = json.loads(res.stdout.strip().splitlines()[-1])
    row["mode"] = mode
    row["summary"] = json.loads((out / "summary.json").read_text())
    return row


def same_outputs(a, b, name):
    import laspy

    la, lb = laspy.read(a / name), laspy.read(b / name)
    same = np.array_equal(np.asarray(la.classification), np.asarray(lb.classification))
    same &= np.array_equal(np.asarray(la.segment_id), np.asarray(lb.segment_id))
    with np.load(a / "segments.npz") as fa, np.load(b / "segments.npz") as fb:
        for k in ("points", "offsets", "point_index"):
            same &= np.array_equal(fa[k], fb[k])
    return bool(same)


def main(quick: bool = False) -> dict:
    info = print_machine()
    n = 2_000_000 if quick else 10_000_000
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scan = tmp / "streets.las"
        n = make_scan(scan, n)
        rows = [run_mode(scan, tmp / mode, mode) for mode in ("on", "off")]
        for r in rows:
            print(r)
        same = same_outputs(tmp / "on", tmp / "off", "streets_segmented.las")
        size_gib = scan.stat().st_size / 2**30
        big = None
        if not quick:  # three times the points, streamed only: flat memory?
            scan.unlink()
            for mode in ("on", "off"):
                for f in (tmp / mode).iterdir():
                    f.unlink()
            n_big = make_scan(scan, 3 * n)
            big = run_mode(scan, tmp / "big", "on")
            big.update(points=n_big, scan_gib=scan.stat().st_size / 2**30)
            print(big)
    stream, memory = rows
    results = {
        "machine": info,
        "quick": quick,
        "points": n,
        "scan_gib": size_gib,
        "rows": rows,
        "same_outputs": same,
        "memory_ratio_in_memory_vs_stream": memory["peak_rss_gib"]
        / stream["peak_rss_gib"],
        "time_ratio_stream_vs_in_memory": stream["seconds"] / memory["seconds"],
        "stream_3x": big,
    }
    md = [f"# Out-of-core segmentation (`--stream`){' (quick)' if quick else ''}", ""]
    md.append(
        f"`sklearn-mls segment` on {n:,} points ({size_gib:.2f} GiB LAS: simulated streets "
        "with ground, end to end), the command's defaults; one subprocess per mode."
    )
    md.append("")
    md.append("| mode | seconds | peak RSS GiB | segments | ground points |")
    md.append("|---|---|---|---|---|")
    for r in rows:
        s = r["summary"]
        name = "stream (out of core)" if r["mode"] == "on" else "in memory"
        md.append(
            f"| {name} | {r['seconds']:.1f} | {r['peak_rss_gib']:.2f} | {s['segments']:,} | {s['ground_points']:,} |"
        )
    if big is not None:
        md.append(
            f"| stream, {big['points']:,} points ({big['scan_gib']:.2f} GiB) | {big['seconds']:.1f} | "
            f"{big['peak_rss_gib']:.2f} | {big['summary']['segments']:,} | {big['summary']['ground_points']:,} |"
        )
    md.append("")
    md.append(
        "Peak RSS (`VmHWM`) includes the resident pages of the streamed run's memory-mapped per-point "
        "files (ground flag, component ids: 17 bytes a point), which the kernel can write back and evict."
    )
    md.append("")
    md.append(
        f"Peak memory in memory / streamed: **{results['memory_ratio_in_memory_vs_stream']:.2f}x**; "
        f"time streamed / in memory: {results['time_ratio_stream_vs_in_memory']:.2f}x; "
        f"identical outputs (LAS classes and segment ids, segments.npz): **{same}**."
    )
    md.append("")
    save_results("stream_quick" if quick else "stream", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
