"""Out-of-core ``sklearn-mls segment --stream``: peak memory and time against
the in-memory run of the same command on the same scan (same run).

Run: ``python benchmarks/bench_stream.py [--quick]``.

``--dask N [--reference DIR]``: only ``segment --stream on`` on LAS and LAZ
scans of about N points, in one process and with ``--scheduler`` on a
``LocalCluster`` of two single-threaded worker processes (and, with
``--reference``, in one process from the package of that checkout, e.g. the
main branch), the scans' bytes and ``segments.npz``'s arrays compared;
into ``results/stream_dask.*``.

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

from _common import peak_rss_gib, print_machine, save_results  # noqa: E402

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
from _common import peak_rss_gib
from sklearn_mls._cli import main
t0 = time.perf_counter()
rc = main({argv!r})
r = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps(dict(rc=rc, seconds=time.perf_counter() - t0,
                      cpu_s=r.ru_utime + r.ru_stime, peak_rss_gib=peak_rss_gib())))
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


def run_mode(scan, out, mode, extra=(), root=None):
    """``segment --stream mode`` (and ``extra`` arguments) in a child process,
    from the package of the checkout ``root`` (this one by default)."""
    here = Path(__file__).resolve().parent
    argv = [
        "segment", str(scan), "-o", str(out), "-q", "--stream", mode, *extra,
    ]  # fmt: skip
    code = _CHILD.format(bench=str(here), root=str(root or here.parent), argv=argv)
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


def _same_bytes_and_arrays(a, b, name):
    with np.load(a / "segments.npz") as fa, np.load(b / "segments.npz") as fb:
        arrays = fa.files == fb.files and all(
            np.array_equal(fa[k], fb[k]) for k in fa.files
        )
    return (a / name).read_bytes() == (b / name).read_bytes(), bool(arrays)


def dask_only(n, reference=None):
    """``segment --stream on`` on LAS and LAZ scans of about ``n`` points:
    in one process, on a 2-worker LocalCluster and, with ``reference``
    (``{"root", "label"}`` of a checkout), in one process from it."""
    import laspy
    from dask.distributed import Client, LocalCluster

    info = print_machine()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scans = {".las": tmp / "streets.las"}
        n = make_scan(scans[".las"], n)
        scans[".laz"] = tmp / "streets.laz"
        laspy.read(scans[".las"]).write(scans[".laz"])
        with (
            LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True,
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):  # fmt: skip
            for suffix, scan in scans.items():
                name = f"streets_segmented{suffix}"
                runs = {"this": run_mode(scan, tmp / f"one{suffix}", "on")}
                if reference:
                    runs[reference["label"]] = run_mode(
                        scan, tmp / f"ref{suffix}", "on", root=reference["root"]
                    )
                extra = ["--scheduler", cluster.scheduler_address]
                runs["this, 2 workers"] = run_mode(
                    scan, tmp / f"dask{suffix}", "on", extra
                )
                peaks = client.run(peak_rss_gib)
                runs["this, 2 workers"]["worker_peak_rss_gib"] = max(peaks.values())
                outs = {"this": "one", "this, 2 workers": "dask"}
                if reference:
                    outs[reference["label"]] = "ref"
                for label, r in runs.items():
                    same = _same_bytes_and_arrays(
                        tmp / f"{outs[label]}{suffix}", tmp / f"one{suffix}", name
                    )
                    r.update(scan=suffix[1:].upper(), run=label, points=n)
                    r.update(same_scan_bytes=same[0], same_npz_arrays=same[1])
                    r.pop("summary")
                    rows.append(r)
                    print(r, flush=True)
    md = ["# `segment --stream on`: one process and a 2-worker dask cluster", ""]
    md.append(
        f"{n:,} points (simulated streets end to end), LAS and LAZ scans; the "
        "cluster is a `LocalCluster` of 2 single-threaded worker processes on this "
        "machine (`--scheduler`); CPU s is the command's own process (the client). "
        "Outputs compared with this checkout's single-process run."
    )
    md.append("")
    md.append(
        "| scan | run | seconds | CPU s | peak RSS GiB | worker peak RSS GiB "
        "| same scan bytes | same segments.npz arrays |"
    )
    md.append("|---|---|---|---|---|---|---|---|")
    for r in rows:
        worker = r.get("worker_peak_rss_gib")
        md.append(
            f"| {r['scan']} | {r['run']} | {r['seconds']:.1f} | {r['cpu_s']:.1f} | "
            f"{r['peak_rss_gib']:.2f} | {'' if worker is None else f'{worker:.2f}'} | "
            f"{r['same_scan_bytes']} | {r['same_npz_arrays']} |"
        )
    md.append("")
    results = {"machine": info, "points": n, "reference": reference, "rows": rows}
    save_results("stream_dask", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--dask", type=int, default=None, metavar="N")
    ap.add_argument("--reference", metavar="DIR", default=None)
    args = ap.parse_args()
    if args.dask:
        ref = args.reference
        dask_only(args.dask, ref and {"root": ref, "label": Path(ref).name})
    else:
        main(args.quick)
