"""``sklearn-mls predict`` on simulated streets: stage by stage, and whole.

Measured in the same run:

- the stages of the in-memory ``predict`` (``_run_memory``) on a simulated
  street of at least 5,000,000 points (LAZ): read (``read_las``, every
  dimension, as the command reads), ground filter, connected components,
  grouping into segments, features, classifier, per-point classes and the
  LAS write (``write_las`` like the input). Each stage in points per second,
  beside laspy's own read (``laspy.read`` + the ``x, y, z`` stack) and
  laspy's own write of the same point format, dimensions, extra dimensions
  and compression (``laspy.LasData`` with the output's header, filled with
  laspy's setters);
- the write two ways: from a per-point array of str labels (what the
  command builds today) and from :func:`~sklearn_mls.datasets.point_class_indices`
  (integer indices + class names; the same output bytes, checked);
- the whole command (``python -m sklearn_mls predict SCAN --model M -o
  OUT.laz``) in a child process per scan, in memory (``--stream off``) and
  out of core (``--stream on``): wall time and peak resident memory
  (``VmHWM``) at 1, 10 and 30 million points (``--quick``: 1 and 5 million),
  beside laspy's own streamed copy of the same scan (``laspy.open`` chunk
  iterator into a laspy writer with the same compression: the I/O floor);
- the out-of-core command on a dask cluster (``--scheduler``; a
  ``LocalCluster`` of 1 and then 2 single-threaded worker processes, made
  by this script) on the 5 (``--quick``) or 10 million point scan: wall
  time, the command's and the workers' peak memory, and whether its LAS and
  CSV are byte for byte those of the single-process ``--stream on`` run.
  The ground filter, the components, the classification and the writing of
  the output run on the workers (each piece of the output encoded, and for
  LAZ compressed, on a worker; the client assembles them in order).
  ``--dask-only N`` runs these rows alone, on a scan of ``N`` points, with
  LAZ and LAS output (``results/predict_dask.*``).

The model is the command line's default, trained on simulated objects:
``python -m sklearn_mls simulate objects`` + ``python -m sklearn_mls train``.
The scans are one simulated street (``simulate scene``) repeated end to end
along x and cut to the point count.

With ``--reference DIR`` (a checkout of the package, e.g. the main
branch), the whole command is also run from that checkout's package on the
same scans and model, just before this one's: both times, their ratios to
the laspy copy of the same row, whether both wrote the same LAS and CSV
bytes, and the start-up of each.

The start-up (importing the command line, loading the model, the heavy
packages imported by then) is measured in a child process beside a peer in
the same rounds: a child that imports ``sklearn.ensemble``.

Run: ``python benchmarks/bench_predict.py [--quick | --full | --points N]
[--reference DIR] [--repeat N]`` (``--full``, the default, takes about half
an hour on two cores; ``--points 2000000``, one scan and no dask rows, a few
minutes), or ``python benchmarks/bench_predict.py --dask-only 2000000`` (only
the dask rows, minutes).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import peak_rss_gib, print_machine, save_results  # noqa: E402

HERE = Path(__file__).resolve().parent
BASE_LENGTH = 100.0  # metres of the simulated street that is repeated

_CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
from _common import peak_rss_gib
from sklearn_mls._cli import main

def cpu_s():  # CPU seconds of this process, every thread
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

t0 = time.perf_counter()
rc = main({argv!r})
print(json.dumps(dict(rc=rc, seconds=time.perf_counter() - t0, cpu_s=cpu_s(),
                      peak_rss_gib=peak_rss_gib())))
"""


_PEER = r"""
import json, sys, time
sys.path.insert(0, {bench!r})
from _common import peak_rss_gib
import laspy

def cpu_s():  # CPU seconds of this process, every thread
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

t0 = time.perf_counter()
with laspy.open({src!r}) as r:
    with laspy.open({dst!r}, mode="w", header=r.header,
                    do_compress={dst!r}.endswith(".laz")) as w:
        for points in r.chunk_iterator({chunk}):
            w.write_points(points)
print(json.dumps(dict(seconds=time.perf_counter() - t0, cpu_s=cpu_s(),
                      peak_rss_gib=peak_rss_gib())))
"""


_STARTUP = r"""
import json, sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
from sklearn_mls._cli import build_parser
build_parser()
t1 = time.perf_counter()
from sklearn_mls._persist import load_model
load_model({model!r})
t2 = time.perf_counter()
heavy = sorted({{m.split(".")[0] for m in sys.modules}} & {{
    "torch", "skorch", "dask", "distributed", "matplotlib", "pytest"}})
print(json.dumps(dict(parser_s=t1 - t0, load_model_s=t2 - t1, heavy=heavy)))
"""

# the peer of the start-up: a process that imports scikit-learn's ensembles
# (what a model of random trees needs at the least)
_STARTUP_PEER = r"""
import json, time
t0 = time.perf_counter()
import sklearn.ensemble
print(json.dumps(dict(import_s=time.perf_counter() - t0)))
"""


def startup(model, root=None):
    """The command's fixed start-up in a child process: importing the
    command line (every subcommand's module) and loading the model, and
    the heavy packages imported by then; ``process_s``: the child's wall
    time from this process (interpreter start included)."""
    root = str(root or HERE.parent)
    t0 = time.perf_counter()
    res = _child(_STARTUP.format(root=root, model=str(model)))
    res["process_s"] = time.perf_counter() - t0
    return res


def startup_peer():
    """The start-up's peer in a child process: ``import sklearn.ensemble``
    (``import_s`` in the child, ``process_s`` its wall time from here)."""
    t0 = time.perf_counter()
    res = _child(_STARTUP_PEER)
    res["process_s"] = time.perf_counter() - t0
    return res


def _child(code):
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def _cli(argv, root=None):
    """Run the command line in a child process (the package of the checkout
    ``root``, this one by default); its time and peak memory."""
    root = str(root or HERE.parent)
    return _child(_CHILD.format(bench=str(HERE), root=root, argv=argv))


def laspy_copy(src, dst, chunk=2_000_000):
    """laspy's streamed copy of a scan in a child process (the I/O floor)."""
    return _child(
        _PEER.format(bench=str(HERE), src=str(src), dst=str(dst), chunk=chunk)
    )


def train_default_model(tmp):
    """The command line's default model on simulated objects."""
    objects, model = tmp / "objects", tmp / "model.skmls"
    t0 = time.perf_counter()
    _cli(["simulate", "objects", "-o", str(objects), "-q"])
    t1 = time.perf_counter()
    _cli(["train", str(objects), "-o", str(model), "-q"])
    t2 = time.perf_counter()
    return model, {"simulate_objects_s": t1 - t0, "train_s": t2 - t1}


def las_copy(path):
    """An uncompressed copy of a LAZ scan beside it (laspy: the same records)."""
    import laspy

    out = path.with_suffix(".las")
    laspy.read(path).write(out)
    return out


def make_scans(tmp, counts):
    """One simulated street repeated along x, cut to each point count."""
    from sklearn_mls.datasets import carried_dimensions, read_las, write_las

    base_path = tmp / "base.laz"
    _cli(["simulate", "scene", "--length", str(BASE_LENGTH), "-o", str(base_path)])
    base = read_las(base_path, attributes="all")
    attrs = {k: base.attributes[k] for k in carried_dimensions(base.header)}
    n0 = len(base.points)
    scans = {}
    for n in counts:
        k = -(-n // n0)
        shift = np.repeat(np.arange(k) * (BASE_LENGTH + 5.0), n0)
        pts = np.tile(base.points, (k, 1))
        pts[:, 0] += shift
        keep = slice(None)
        if len(pts) > n:
            cut = np.partition(pts[:, 0], n)[n]
            keep = np.flatnonzero(pts[:, 0] < cut)
        cls = np.tile(base.attributes["classification"], k)[keep]
        seg = np.tile(base.attributes["segment_id"], k)[keep]
        path = tmp / f"street_{n}.laz"
        write_las(
            path,
            pts[keep],
            cls,
            seg,
            attributes={a: np.tile(v, k)[keep] for a, v in attrs.items()},
            like=base.header,
        )
        scans[n] = (path, len(pts[keep]))
        del pts, cls, seg
    return scans


def _timed(func):
    t0 = time.perf_counter()
    out = func()
    return time.perf_counter() - t0, out


def _peer_write(path, header_of, scan, codes, index, attrs):
    """laspy alone: the output's header (format, extra dims, VLRs), laspy's
    setters, laspy's writer with the same compression."""
    import laspy

    with laspy.open(header_of) as r:
        header = r.header
    header.point_count = 0
    las = laspy.LasData(header)
    las.x, las.y, las.z = scan.points[:, 0], scan.points[:, 1], scan.points[:, 2]
    las.classification = codes
    las.segment_id = index
    for k, v in attrs.items():
        las[k] = v
    las.write(path, do_compress=str(path).endswith(".laz"))


def stage_profile(scan_path, model_path, tmp):
    """Each stage of the in-memory ``predict`` on one scan (seconds)."""
    import laspy
    from sklearn.base import clone

    from sklearn_mls import classify_segments as classify
    from sklearn_mls._cli import build_parser
    from sklearn_mls._cli._common import build_scene_segmenter, resolve_unit
    from sklearn_mls._cli.predict import _feature_threads, _load
    from sklearn_mls._scene import _segments_from_labels
    from sklearn_mls.datasets import (
        carried_dimensions,
        point_class_indices,
        read_las,
        write_las,
    )

    t = {}
    t["laspy.read + xyz stack (peer)"], _ = _timed(
        lambda: (lambda las: np.column_stack([las.x, las.y, las.z]))(
            laspy.read(scan_path)
        )
    )
    t["read_las (all dimensions)"], scan = _timed(
        lambda: read_las(scan_path, attributes="all")
    )
    n = len(scan.points)
    unit = resolve_unit("auto", scan.header)
    xyz = scan.points * unit
    # the command's defaults (its parser's), not restated here
    args = build_parser().parse_args(
        ["predict", str(scan_path), "--model", str(model_path), "-o", "x.laz"]
    )
    scene, preset = build_scene_segmenter(args, xyz, n_jobs=args.n_jobs)
    gf, seg = clone(scene.ground_filter), clone(scene.segmenter)
    t["ground filter"], g = _timed(lambda: np.asarray(gf.fit_predict(xyz)) == 1)
    rest = np.flatnonzero(~g)
    t["connected components"], _ = _timed(lambda: seg.fit(xyz[rest]))
    index = np.full(n, -1, dtype=np.int64)
    index[rest] = seg.labels_

    def group():
        return _segments_from_labels(xyz, index)

    t["grouping into segments"], segments = _timed(group)
    model, _ = _load(model_path)
    if args.n_jobs is None:  # the command's threads for the features
        _feature_threads(model)
    if hasattr(model, "steps") and len(model.steps) > 1:
        t["features"], F = _timed(lambda: model[:-1].transform(segments))
        t["classifier"], _ = _timed(lambda: model[-1].predict_proba(F))
    t["classify_segments (features + classifier)"], (labels, _, _) = _timed(
        lambda: classify(model, segments)
    )
    attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}

    def per_point_objects():  # what the command builds today
        per = np.where(g, "ground", "unclassified").astype(object)
        inside = index >= 0
        if len(labels):
            per[inside] = labels[index[inside]]
        return per

    t["per-point str labels (object array)"], per = _timed(per_point_objects)
    out_a, out_b, out_p = tmp / "a.laz", tmp / "b.laz", tmp / "peer.laz"
    t["write_las from str labels"], _ = _timed(
        lambda: write_las(
            out_a, scan.points, per, index, attributes=attrs, like=scan.header
        )
    )
    per = None  # free the labels before the next write
    t["point_class_indices"], (names, idx) = _timed(
        lambda: point_class_indices(g, index, labels)
    )
    t["write_las from point_class_indices"], _ = _timed(
        lambda: write_las(
            out_b,
            scan.points,
            idx,
            index,
            class_names=names,
            attributes=attrs,
            like=scan.header,
        )
    )
    codes = np.asarray(
        read_las(out_b, attributes=["classification"]).attributes["classification"]
    )
    t["laspy LasData write, same layout (peer)"], _ = _timed(
        lambda: _peer_write(out_p, out_b, scan, codes, index, attrs)
    )
    a, b, p = (laspy.read(f) for f in (out_a, out_b, out_p))
    same = bool(
        np.array_equal(a.points.array, b.points.array)
        and [v.record_data_bytes() for v in a.header.vlrs]
        == [v.record_data_bytes() for v in b.header.vlrs]
    )
    same_peer = bool(np.array_equal(b.points.array, p.points.array))
    return {
        "points": n,
        "segments": len(segments),
        "preset": preset,
        "seconds": t,
        "same_output_both_writes": same,
        "peer_write_same_records": same_peer,
    }


def _outputs(out, keep=False):
    """The LAS and CSV bytes of a ``predict -o out`` run; the files are
    removed unless ``keep``."""
    csv = out.with_name(out.stem + "_objects.csv")
    got = (out.read_bytes(), csv.read_bytes())
    if not keep:
        out.unlink()
        csv.unlink()
    return got


def _fastest(runs):
    """The run of least wall time, with the others' times beside it."""
    best = dict(min(runs, key=lambda r: r["seconds"]))
    best["all_seconds"] = [r["seconds"] for r in runs]
    return best


def whole_command(scans, counts, model, tmp, reference=None, repeat=1, las=()):
    """Rows per scan: ``predict --stream off``, ``--stream on``, laspy copy;
    with ``reference`` (a checkout of the package, e.g. the main branch)
    also its command on the same scan, just before, and whether both give
    the same bytes. Each run ``repeat`` times, interleaved; the fastest of
    each is kept (the others' times beside it). The counts in ``las`` get a
    second row: the scan as uncompressed LAS in, LAS out (no LAZ codec)."""
    rows = []
    jobs = [(n, ".laz") for n in counts] + [(n, ".las") for n in las]
    for n, suffix in jobs:
        path, n_pts = scans[n]
        if suffix == ".las":
            path = las_copy(path)
        runs = {}
        for i in range(repeat):
            for mode in ("off", "on"):
                # (the LAS rows' CSV must not replace the LAZ rows' one)
                out = tmp / f"out_{n}_{mode}{'_las' * (suffix == '.las')}{suffix}"
                argv = ["predict", str(path), "--model", str(model), "-q"]
                argv += ["--stream", mode, "-o"]
                if reference:
                    ref_out = tmp / f"reference{suffix}"
                    ref = _cli(argv + [str(ref_out)], root=reference)
                    ref_bytes = _outputs(ref_out)
                r = _cli(argv + [str(out)])
                runs.setdefault(f"stream_{mode}", []).append(r)
                # the last streamed LAZ output stays for the dask rows
                keep = mode == "on" and i == repeat - 1 and suffix == ".laz"
                got = _outputs(out, keep=keep)
                if reference:
                    ref.update(
                        same_las_bytes=got[0] == ref_bytes[0],
                        same_csv_bytes=got[1] == ref_bytes[1],
                    )
                    runs.setdefault(f"reference_{mode}", []).append(ref)
            peer = tmp / f"peer{suffix}"
            runs.setdefault("laspy_copy", []).append(laspy_copy(path, peer))
            peer.unlink()
        if suffix == ".las":
            path.unlink()
        row = {"points": n_pts, "format": suffix[1:].upper(), "repeat": repeat}
        for key, rs in runs.items():
            row[key] = _fastest(rs)
            if key.startswith("reference"):
                for same in ("same_las_bytes", "same_csv_bytes"):
                    row[key][same] = all(r[same] for r in rs)
        rows.append(row)
        print(row, flush=True)
    return rows


def scans_points(path):
    from sklearn_mls.datasets._io import las_header

    return int(las_header(path)["point_count"])


def dask_rows(scan, model, tmp, refs, workers=(1, 2)):
    """``predict --scheduler`` on LocalClusters of 1 and 2 worker processes,
    one output per suffix of ``refs`` (``{".laz": path}``: the
    single-process ``--stream on`` output of the same scan, compared byte
    for byte with the cluster's output and CSV)."""
    from dask.distributed import Client, LocalCluster

    rows = []
    for w in workers:
        with (
            LocalCluster(
                n_workers=w,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            for suffix, ref in refs.items():
                out = tmp / f"dask_{w}{suffix}"
                argv = ["predict", str(scan), "--model", str(model), "-q", "-o"]
                r = _cli(argv + [str(out), "--scheduler", cluster.scheduler_address])
                worker_peak = client.run(peak_rss_gib)
                got = _outputs(out)
                want = _outputs(ref, keep=True)
                r.update(
                    points=scans_points(scan),
                    workers=w,
                    output=suffix[1:].upper(),
                    worker_peak_rss_gib=max(worker_peak.values()),
                    same_las_bytes=got[0] == want[0],
                    same_csv_bytes=got[1] == want[1],
                )
                rows.append(r)
                print(r, flush=True)
    return rows


def _dask_md(single, drows):
    """The dask section: ``single`` the single-process ``--stream on`` run
    of each output format (``{"LAZ": run}``)."""
    md = [f"## Out of core on a dask cluster ({drows[0]['points']:,} points)", ""]
    md.append(
        "`predict --scheduler ADDRESS` against a `LocalCluster` of "
        "single-threaded worker processes on this machine, a fresh one per "
        "worker count (cold: each worker imports the package and loads the "
        "compiled kernels on its first task); peak GiB of the command (client) "
        "and of the largest worker; bytes compared with the single-process "
        "`--stream on` output of the same scan and format; CPU seconds of the "
        "command's own process (its threads included, not the workers'). The "
        "ground filter, "
        "the components, the classification and the writing run on the "
        "workers: each piece of the output (about `--chunk-size` points) is "
        "read again, encoded and, for LAZ, compressed on a worker (whole LAZ "
        "chunks; the client appends them and writes the header and chunk "
        "table), for LAS written by the worker into the output in place. The "
        "client still spills and gathers the scan."
    )
    md.append("")
    md.append(
        "| run | output | seconds | vs one process | command CPU s "
        "| command peak GiB | worker peak GiB | same LAS bytes | same CSV bytes |"
    )
    md.append("|---|---|---:|---:|---:|---:|---:|---|---|")
    for fmt, one in single.items():
        md.append(
            f"| one process | {fmt} | {one['seconds']:.1f} | 1.00x | "
            f"{one['cpu_s']:.1f} | {one['peak_rss_gib']:.2f} | - | - | - |"
        )
    for r in drows:
        t1 = single[r["output"]]["seconds"]
        md.append(
            f"| dask, {r['workers']} worker{'s' * (r['workers'] > 1)} | "
            f"{r['output']} | {r['seconds']:.1f} | {r['seconds'] / t1:.2f}x | "
            f"{r['cpu_s']:.1f} | {r['peak_rss_gib']:.2f} | "
            f"{r['worker_peak_rss_gib']:.2f} | "
            f"{r['same_las_bytes']} | {r['same_csv_bytes']} |"
        )
    md.append("")
    return md


def dask_only(n, reference=None):
    """The dask rows alone on a scan of ``n`` points, LAZ and LAS output,
    each beside the single-process ``--stream on`` run of the same output;
    with ``reference`` (``{"root", "label"}`` of a checkout, e.g. the main
    branch) also its single-process run, just before, bytes compared."""
    info = print_machine()
    results = {"machine": info, "points": n, "reference": reference}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        model, results["model"] = train_default_model(tmp)
        scan = make_scans(tmp, [n])[n][0]
        single, refs, others = {}, {}, {}
        argv = ["predict", str(scan), "--model", str(model), "-q", "--stream", "on"]
        for suffix in (".laz", ".las"):
            fmt = suffix[1:].upper()
            if reference:
                ref_out = tmp / f"reference{suffix}"
                others[fmt] = _cli(argv + ["-o", str(ref_out)], root=reference["root"])
            refs[suffix] = tmp / f"one_process{suffix}"
            single[fmt] = _cli(argv + ["-o", str(refs[suffix])])
            if reference:
                got, want = _outputs(ref_out), _outputs(refs[suffix], keep=True)
                others[fmt].update(
                    same_las_bytes=got[0] == want[0], same_csv_bytes=got[1] == want[1]
                )
            print(single[fmt], others.get(fmt), flush=True)
        results["one_process"], results["reference_one_process"] = single, others
        results["dask"] = dask_rows(scan, model, tmp, refs)
    md = [f"# `sklearn-mls predict` on a dask cluster ({n:,} points)", ""]
    md.append(
        f"Machine: {info['processor']}, {info['cpu_count']} CPUs. Default "
        "model; the scan is the simulated street of `bench_predict.py` (LAZ "
        "in). `python benchmarks/bench_predict.py --dask-only N "
        "[--reference DIR]`."
    )
    md.append("")
    md += _dask_md(single, results["dask"])
    if reference:
        md.append(
            f"Single process, {reference['label']} (run just before this "
            "package's, same scan and model; bytes compared with this "
            "package's single-process output):"
        )
        md.append("")
        md.append(
            "| package | output | seconds | CPU s | peak GiB | same LAS bytes "
            "| same CSV bytes |"
        )
        md.append("|---|---|---:|---:|---:|---|---|")
        for fmt, r in others.items():
            one = single[fmt]
            md.append(
                f"| this | {fmt} | {one['seconds']:.1f} | {one['cpu_s']:.1f} | "
                f"{one['peak_rss_gib']:.2f} | - | - |"
            )
            md.append(
                f"| {reference['label']} | {fmt} | {r['seconds']:.1f} | "
                f"{r['cpu_s']:.1f} | {r['peak_rss_gib']:.2f} | {r['same_las_bytes']} | "
                f"{r['same_csv_bytes']} |"
            )
        md.append("")
    md = "\n".join(md) + "\n"
    save_results("predict_dask", results, md)
    return results


def _reference_md(rows, boot, reference):
    md = [f"## Against a reference checkout ({reference['label']})", ""]
    md.append(
        "The same command from the package of another checkout (`--reference "
        "DIR`), run just before this one on the same scan and model "
        f"({rows[0]['repeat']} interleaved runs each, the fastest kept): wall "
        "seconds, CPU seconds of the child process (every thread), the wall "
        "time's ratio to laspy's copy of the scan (fastest of as many runs in "
        "the same rounds) and whether both wrote the same bytes in every run."
    )
    md.append("")
    md.append(
        "| points | format | mode | reference s | this s | reference CPU s "
        "| this CPU s | reference / copy | this / copy | same LAS bytes "
        "| same CSV bytes |"
    )
    md.append("|---:|---|---|---:|---:|---:|---:|---:|---:|---|---|")
    for r in rows:
        cp = r["laspy_copy"]["seconds"]
        for mode in ("off", "on"):
            ref, this = r[f"reference_{mode}"], r[f"stream_{mode}"]
            md.append(
                f"| {r['points']:,} | {r['format']} | --stream {mode} "
                f"| {ref['seconds']:.1f} "
                f"| {this['seconds']:.1f} | {ref['cpu_s']:.1f} "
                f"| {this['cpu_s']:.1f} | {ref['seconds'] / cp:.1f}x "
                f"| {this['seconds'] / cp:.1f}x | {ref['same_las_bytes']} "
                f"| {ref['same_csv_bytes']} |"
            )
    md.append("")
    return md


def _startup_md(boot, peer):
    md = ["## Start-up", ""]
    md.append(
        "In a child process (the fastest of as many runs as `--repeat`, "
        "interleaved): importing the command line (every subcommand) and "
        "loading the default model, the heavy packages imported by then, and "
        "the child's wall time seen from the benchmark (interpreter start "
        "included); beside it the peer, a child that runs `import "
        "sklearn.ensemble`, measured in the same rounds."
    )
    md.append("")
    md.append(
        "| run | import + parser s | load_model s | in-process s | process s "
        "| process / peer | heavy packages |"
    )
    md.append("|---|---:|---:|---:|---:|---:|---|")
    for name, b in boot.items():
        md.append(
            f"| {name} | {b['parser_s']:.2f} | {b['load_model_s']:.2f} "
            f"| {b['parser_s'] + b['load_model_s']:.2f} | {b['process_s']:.2f} "
            f"| {b['process_s'] / peer['process_s']:.1f}x "
            f"| {', '.join(b['heavy']) or 'none'} |"
        )
    md.append(
        f"| peer: `import sklearn.ensemble` | - | - | {peer['import_s']:.2f} "
        f"| {peer['process_s']:.2f} | 1.0x | - |"
    )
    md.append("")
    return md


def _markdown(info, train, prof, rows, drows, label, boot, peer, reference=None):
    st = prof["seconds"]
    n = prof["points"]
    md = [f"# `sklearn-mls predict`{f' ({label})' if label else ''}", ""]
    md.append(
        f"Machine: {info['processor']}, {info['cpu_count']} CPUs; numpy "
        f"{info['numpy']}, numba {info['numba']}, scikit-learn {info['scikit-learn']}. "
        f"Default model (`simulate objects` + `train`: "
        f"{train['simulate_objects_s']:.0f} s + {train['train_s']:.0f} s)."
    )
    md.append("")
    md.append(
        f"## Stages on {n:,} points (LAZ, {prof['segments']} segments, preset "
        f"{prof['preset']!r})"
    )
    md.append("")
    md.append("| stage | seconds | M points/s |")
    md.append("|---|---:|---:|")
    for k, v in st.items():
        md.append(f"| {k} | {v:.2f} | {n / v / 1e6:.2f} |")
    md.append("")
    r_read = st["read_las (all dimensions)"] / st["laspy.read + xyz stack (peer)"]
    peer_w = st["laspy LasData write, same layout (peer)"]
    md.append(
        f"read_las / laspy read: **{r_read:.2f}x**; write_las from "
        f"point_class_indices / laspy write: "
        f"**{st['write_las from point_class_indices'] / peer_w:.2f}x**; "
        f"from str labels: {st['write_las from str labels'] / peer_w:.2f}x "
        f"(+ {st['per-point str labels (object array)']:.2f} s to build the labels). "
        f"Both writes give the same records and VLRs: "
        f"{prof['same_output_both_writes']}; the laspy peer writes the same "
        f"records: {prof['peer_write_same_records']}."
    )
    md.append("")
    md.append("## The whole command, one child process per run")
    md.append("")
    md.append(
        "In memory (`--stream off`), out of core (`--stream on`) and laspy's "
        "streamed copy of the scan (read + write in the same format, 2 M-point "
        "chunks; the I/O floor). LAZ: the scan as simulated, LAZ out; LAS: an "
        "uncompressed copy of it in, LAS out. Ratios: seconds / laspy copy's "
        "seconds."
    )
    md.append("")
    md.append(
        "| points | format | in memory s | peak GiB | M points/s | streamed s "
        "| peak GiB | M points/s | laspy copy s | peak GiB | in memory / copy "
        "| streamed / copy |"
    )
    md.append("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        off, on, cp = r["stream_off"], r["stream_on"], r["laspy_copy"]
        md.append(
            f"| {r['points']:,} | {r['format']} | {off['seconds']:.1f} "
            f"| {off['peak_rss_gib']:.2f} | {r['points'] / off['seconds'] / 1e6:.2f} "
            f"| {on['seconds']:.1f} | {on['peak_rss_gib']:.2f} "
            f"| {r['points'] / on['seconds'] / 1e6:.2f} | {cp['seconds']:.1f} "
            f"| {cp['peak_rss_gib']:.2f} | {off['seconds'] / cp['seconds']:.1f}x "
            f"| {on['seconds'] / cp['seconds']:.1f}x |"
        )
    md.append("")
    if reference:
        md += _reference_md(rows, boot, reference)
    md += _startup_md(boot, peer)
    if drows:
        single = next(
            r
            for r in rows
            if r["points"] == drows[0]["points"] and r["format"] == "LAZ"
        )
        md += _dask_md({"LAZ": single["stream_on"]}, drows)
    return "\n".join(md) + "\n"


def main(quick: bool = False, reference=None, repeat=1, points=None) -> dict:
    """``reference``: ``{"root": checkout folder, "label": its name}`` or
    ``None``. ``points``: one scan of that many points only (the stage
    profile on it, LAZ and LAS rows, no dask rows): a bounded run."""
    info = print_machine()
    counts = [1_000_000, 5_000_000] if quick else [1_000_000, 10_000_000, 30_000_000]
    profile_n = 5_000_000
    dask_n = 5_000_000 if quick else 10_000_000
    if points:
        counts, profile_n, dask_n = [points], points, None
    las_n = dask_n or points
    results = {"machine": info, "quick": quick, "points": points}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        model, train = train_default_model(tmp)
        results["model"] = train
        scans = make_scans(tmp, sorted(set(counts) | {profile_n}))
        prof = stage_profile(scans[profile_n][0], model, tmp)
        results["stages"] = prof
        print(json.dumps(prof, indent=1))
        root = reference and reference["root"]
        rows = whole_command(
            scans, counts, model, tmp, reference=root, repeat=repeat, las=[las_n]
        )
        results["predict"] = rows
        boot = {"this": [], reference["label"]: []} if reference else {"this": []}
        peers = []
        for _ in range(repeat):
            for name in boot:
                boot[name].append(startup(model, root if name != "this" else None))
            peers.append(startup_peer())
        boot = {name: min(b, key=lambda r: r["process_s"]) for name, b in boot.items()}
        peer = min(peers, key=lambda r: r["process_s"])
        print({"startup": boot, "peer": peer}, flush=True)
        results["startup"] = boot
        results["startup_peer"] = peer
        results["reference"] = reference
        drows = []
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            print("dask.distributed missing: no dask rows")
        else:
            if dask_n:
                ref = tmp / f"out_{dask_n}_on.laz"  # kept by whole_command
                drows = dask_rows(scans[dask_n][0], model, tmp, {".laz": ref})
        results["dask"] = drows
    label = f"{points // 1_000_000}M" if points else "quick" if quick else None
    md = _markdown(info, train, prof, rows, drows, label, boot, peer, reference)
    save_results(f"predict_{label}" if label else "predict", results, md)
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="1 and 5 M points")
    mode.add_argument(
        "--full", action="store_true", help="1, 10 and 30 M points (the default)"
    )
    ap.add_argument(
        "--reference",
        metavar="DIR",
        default=None,
        help=(
            "a checkout of the package (e.g. the main branch) whose command "
            "is run beside this one, outputs compared byte for byte"
        ),
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="run each whole command N times, interleaved; the fastest is kept",
    )
    mode.add_argument(
        "--points",
        type=int,
        default=None,
        metavar="N",
        help=(
            "a bounded run: one scan of N points (stage profile, LAZ and LAS "
            "rows, start-up), no dask rows; e.g. 2000000 takes a few minutes"
        ),
    )
    mode.add_argument(
        "--dask-only",
        type=int,
        default=None,
        metavar="N",
        help=(
            "only the dask rows (1 and 2 workers, LAZ and LAS output) on a scan "
            "of N points, into results/predict_dask.*"
        ),
    )
    a = ap.parse_args()
    if a.points is not None and a.points < 1_000_000:
        ap.error("--points must be at least 1000000")
    ref = None
    if a.reference:
        root = Path(a.reference).resolve()
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
        ).stdout.strip()
        ref = {"root": str(root), "label": f"{root.name}-{head}" if head else root.name}
    if a.dask_only:
        dask_only(a.dask_only, ref)
    else:
        main(a.quick, ref, a.repeat, a.points)
