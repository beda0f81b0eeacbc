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
  OUT.laz``) in a child process per scan: wall time and peak resident memory
  (``VmHWM``) at 1, 10 and 30 million points (``--quick``: 1 and 5 million).

The model is the command line's default, trained on simulated objects:
``python -m sklearn_mls simulate objects`` + ``python -m sklearn_mls train``.
The scans are one simulated street (``simulate scene``) repeated end to end
along x and cut to the point count.

Run: ``python benchmarks/bench_predict.py [--quick]``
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

from _common import print_machine, save_results  # noqa: E402

HERE = Path(__file__).resolve().parent
BASE_LENGTH = 100.0  # metres of the simulated street that is repeated

_CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
from _common import peak_rss_gib
from sklearn_mls._cli import main
t0 = time.perf_counter()
rc = main({argv!r})
print(json.dumps(dict(rc=rc, seconds=time.perf_counter() - t0, peak_rss_gib=peak_rss_gib())))
"""


def _cli(argv):
    """Run the command line in a child process; its time and peak memory."""
    code = _CHILD.format(bench=str(HERE), root=str(HERE.parent), argv=argv)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def train_default_model(tmp):
    """The command line's default model on simulated objects."""
    objects, model = tmp / "objects", tmp / "model.skmls"
    t0 = time.perf_counter()
    _cli(["simulate", "objects", "-o", str(objects), "-q"])
    t1 = time.perf_counter()
    _cli(["train", str(objects), "-o", str(model), "-q"])
    t2 = time.perf_counter()
    return model, {"simulate_objects_s": t1 - t0, "train_s": t2 - t1}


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

    from sklearn_mls._cli import build_parser
    from sklearn_mls._cli._common import build_scene_segmenter, resolve_unit
    from sklearn_mls._cli.predict import _load, classify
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


def main(quick: bool = False) -> dict:
    info = print_machine()
    counts = [1_000_000, 5_000_000] if quick else [1_000_000, 10_000_000, 30_000_000]
    profile_n = 5_000_000
    results = {"machine": info, "quick": quick}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        model, train = train_default_model(tmp)
        results["model"] = train
        scans = make_scans(tmp, sorted(set(counts) | {profile_n}))
        prof = stage_profile(scans[profile_n][0], model, tmp)
        results["stages"] = prof
        print(json.dumps(prof, indent=1))
        rows = []
        for n in counts:
            path, n_pts = scans[n]
            out = tmp / f"out_{n}.laz"
            argv = ["predict", str(path), "--model", str(model), "-o", str(out), "-q"]
            row = _cli(argv)
            row.update(points=n_pts, Mpts_per_s=n_pts / row["seconds"] / 1e6)
            rows.append(row)
            print(row)
            out.unlink()
        results["predict"] = rows
    st = prof["seconds"]
    n = prof["points"]
    md = [f"# `sklearn-mls predict`{' (quick)' if quick else ''}", ""]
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
    md.append("## The whole command, one child process per scan")
    md.append("")
    md.append("| points | seconds | M points/s | peak RSS GiB |")
    md.append("|---:|---:|---:|---:|")
    for r in rows:
        md.append(
            f"| {r['points']:,} | {r['seconds']:.1f} | {r['Mpts_per_s']:.2f} | "
            f"{r['peak_rss_gib']:.2f} |"
        )
    md.append("")
    save_results("predict_quick" if quick else "predict", results, "\n".join(md) + "\n")
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
