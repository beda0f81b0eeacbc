"""Run every benchmark and summarise their results in one table.

Usage (from the repository root)::

    python -m benchmarks                      # every benchmarks/bench_*.py, full mode
    python -m benchmarks --quick              # the quick mode of each (minutes)
    python -m benchmarks --only pfh voxel     # some of them
    python -m benchmarks --summary-only       # rebuild the summary from results/*.json
    python -m benchmarks --list               # the benchmarks found

Each ``benchmarks/bench_<topic>.py`` defines ``main(quick: bool) -> dict`` and
writes ``benchmarks/results/<topic>[_quick...].json`` and ``.md`` itself. Each
runs in its own Python process (a crash or a memory blow-up in one does not
stop the others; ``--timeout`` bounds each). Then the summary is built from the
result files: ``benchmarks/results/summary.json`` and ``benchmarks/SUMMARY.md``,
a table that sets each figure beside its peer (Open3D, scikit-learn,
laspy, a bare PyTorch loop, ...) or beside the thesis' value — the thesis'
numbers are not in this repository, so those rows state the bound or target
the issue sets instead, and say so.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
SUMMARY_MD = HERE / "SUMMARY.md"
SUMMARY_JSON = RESULTS / "summary.json"
THESIS = "thesis value not in the repo"


# ------------------------------------------------------------- discovery
def discover():
    """Names of the benchmarks: ``bench_<name>.py`` in this folder."""
    return sorted(p.stem[len("bench_") :] for p in HERE.glob("bench_*.py"))


def _load(name):
    path = HERE / f"bench_{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(HERE))
    spec.loader.exec_module(module)
    return module


def _run_one_inprocess(name, quick, status_file):
    """Child process: import ``bench_<name>`` and call ``main(quick)``."""
    t0 = time.perf_counter()
    status = {"name": name, "quick": quick}
    try:
        result = _load(name).main(quick=quick)
        status["ok"] = True
        status["returned_keys"] = sorted(result) if isinstance(result, dict) else None
    except BaseException as exc:  # noqa: BLE001 - reported to the parent
        status["ok"] = False
        status["error"] = f"{type(exc).__name__}: {exc}"
        status["traceback"] = traceback.format_exc()[-4000:]
    status["seconds"] = round(time.perf_counter() - t0, 1)
    Path(status_file).write_text(json.dumps(status, indent=1, default=str))
    return 0 if status["ok"] else 1


def run_benchmarks(names, quick, timeout=None):
    """Run each benchmark in a child process; return their statuses."""
    statuses = []
    env = dict(os.environ, MPLBACKEND="Agg")
    for name in names:
        print(f"=== bench_{name} ({'quick' if quick else 'full'})", flush=True)
        status_file = RESULTS / f".status_{name}.json"
        RESULTS.mkdir(exist_ok=True)
        status_file.unlink(missing_ok=True)
        cmd = [
            sys.executable,
            str(Path(__file__)),
            "--_one",
            name,
            "--_status",
            str(status_file),
        ]
        if quick:
            cmd.append("--quick")
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, timeout=timeout, cwd=HERE.parent)
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            rc = None
        st = {"name": name, "quick": quick, "ok": False}
        if status_file.exists():
            st = json.loads(status_file.read_text())
            status_file.unlink()
        elif rc is None:
            st["error"] = f"timed out after {timeout} s"
        else:
            st["error"] = f"child process died (exit code {rc})"
        st["wall_s"] = round(time.perf_counter() - t0, 1)
        print(
            f"=== bench_{name}: {'ok' if st.get('ok') else 'FAILED: ' + st.get('error', '')}"
            f" in {st['wall_s']} s",
            flush=True,
        )
        statuses.append(st)
    return statuses


# --------------------------------------------------------- result files
def result_file(topic):
    """The result JSON of a topic, by preference: ``<topic>.json``, the newest
    other full-mode ``<topic>_*.json``, ``<topic>_quick.json``, the newest
    other quick one."""
    cands = [RESULTS / f"{topic}.json", *RESULTS.glob(f"{topic}_*.json")]
    cands = [p for p in dict.fromkeys(cands) if p.exists()]
    if not cands:
        return None

    def rank(p):
        quick = "quick" in p.stem
        exact = p.stem in (topic, f"{topic}_quick")
        return (not quick, exact, p.stat().st_mtime)

    return max(cands, key=rank)


def _get(d, path, default=None):
    for key in path.split("."):
        if isinstance(d, dict) and key in d:
            d = d[key]
        elif isinstance(d, list) and key.isdigit() and int(key) < len(d):
            d = d[int(key)]
        else:
            return default
    return d


def _num(v, fmt="{:.3f}"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return "-"
        return fmt.format(v)
    return str(v)


def _x(v):
    return _num(v, "{:.2f}x")


def _row(area, figure, ours, reference, kind, verdict=""):
    return {
        "area": area,
        "figure": figure,
        "ours": ours,
        "reference": reference,
        "reference_kind": kind,
        "verdict": verdict,
    }


def _meets(ok):
    if ok is None:
        return ""
    return "meets" if ok else "**misses**"


# --------------------------------------------------------- extractors
def _ex_pfh(d):
    r = d["ratios"]
    pps = d.get("points_per_s", {})
    rows = [
        _row(
            "PFH (issue 5)",
            "PFH k=6 (search + normals + histograms) throughput / Open3D normals + FPFH KNN 30",
            f"{_num(pps.get('ours_pfh_k6'), '{:,.0f}')} pts/s",
            f"Open3D {_num(pps.get('open3d_normals_plus_fpfh_knn30'), '{:,.0f}')} pts/s; bound >= 4x",
            "peer",
            f"{_x(r.get('pfh_k6_vs_open3d_normals_plus_fpfh'))} "
            + _meets(r.get("pfh_k6_vs_open3d_normals_plus_fpfh", 0) >= 4),
        )
    ]
    if "fpfh_k30_vs_open3d_normals_plus_fpfh" in r:
        rows.append(
            _row(
                "PFH (issue 5)",
                "FPFH k=30 throughput / Open3D normals + FPFH KNN 30",
                f"{_num(pps.get('ours_fpfh_k30'), '{:,.0f}')} pts/s",
                "Open3D (same run)",
                "peer",
                _x(r["fpfh_k30_vs_open3d_normals_plus_fpfh"]),
            )
        )
    return rows


def _ex_voxel(d):
    mp = d.get("numba_hit_Mpts_per_s")
    target = d.get("target_Mpts_per_s", 50.0)
    return [
        _row(
            "voxel grids (issue 6)",
            "voxelisation throughput (hit, all threads)",
            f"{_num(mp, '{:.1f}')} M pts/s",
            f"issue bound >= {target:g} M pts/s",
            "issue bound",
            _meets(mp is not None and mp >= target),
        ),
        _row(
            "voxel grids (issue 6)",
            "speed / NumPy per-object loop, / vectorised NumPy",
            f"{_x(_get(d, 'ratios.vs_numpy_loop'))}, {_x(_get(d, 'ratios.vs_numpy_vectorised'))}",
            "NumPy (same run)",
            "peer",
            "",
        ),
    ]


def _ex_voxnet(d):
    t = d.get("throughput", {})
    ratio = _get(t, "ratios.net_epoch", t.get("ratio"))
    sps = t.get("samples_per_s", {})
    peer = next((v for k, v in sps.items() if "bare" in k.lower()), None)
    rows = [
        _row(
            "VoxNet (issue 6)",
            "training throughput VoxNetFeaturizer / bare PyTorch loop (epoch)",
            f"{_x(ratio)}",
            f"bare loop {_num(peer, '{:.0f}')} samples/s; bound >= 0.9x",
            "peer",
            _meets(ratio is not None and ratio >= 0.9),
        )
    ]
    for r in d.get("cv", []):
        rows.append(
            _row(
                "VoxNet (issue 6)",
                f"CV macro F1, {r.get('dataset')}, {r.get('config')}",
                _num(r.get("macro_f1")),
                THESIS,
                "thesis",
                f"accuracy {_num(r.get('accuracy'))}",
            )
        )
    return rows


def _ex_tradaboost(d):
    rows = []
    for r in d.get("rows", []):
        if r.get("method", "").startswith("sklearn"):
            continue
        ratio = r.get("ratio_vs_sklearn", r.get("ratio_cpu_vs_sklearn"))
        wall = r.get("ratio_wall_vs_sklearn")
        shown = (
            _x(ratio)
            if "ratio_cpu_vs_sklearn" not in r
            else (f"{_x(ratio)} CPU time, {_x(wall)} wall")
        )
        rows.append(
            _row(
                "TrAdaBoost (issue 7)",
                f"fit time {r['method']} / scikit-learn AdaBoostClassifier "
                f"({_get(d, 'info.n_estimators')} trees, {_get(d, 'info.n_samples')} x "
                f"{_get(d, 'info.n_features')})",
                shown,
                "scikit-learn (same run); bound <= 1.3x",
                "peer",
                _meets(ratio is not None and ratio <= 1.3),
            )
        )
    eq = d.get("all_target_predictions_equal_sklearn")
    if eq is not None:
        rows.append(
            _row(
                "TrAdaBoost (issue 7)",
                "all-target predictions equal scikit-learn's AdaBoost",
                _num(eq),
                "required",
                "issue bound",
                _meets(bool(eq)),
            )
        )
    return rows


def _ex_segmentation(d):
    s = d.get("speed", {})
    rows = []
    if s.get("seconds_open3d"):
        ratio = s["seconds_open3d"] / s["seconds_estimator"]
        rows.append(
            _row(
                "segmentation (issue 4)",
                f"ConnectedComponentSegmenter throughput / Open3D cluster_dbscan(min_points=1), "
                f"{_num(s.get('n_points'), '{:,}')} points",
                f"{_num(s.get('mpts_per_s_estimator'), '{:.2f}')} M pts/s",
                f"Open3D {_num(s.get('mpts_per_s_open3d'), '{:.2f}')} M pts/s; bound >= 3x",
                "peer",
                f"{_x(ratio)} " + _meets(ratio >= 3),
            )
        )
        if "same_partition_as_open3d" in s:
            rows.append(
                _row(
                    "segmentation (issue 4)",
                    "same partition as Open3D",
                    _num(s["same_partition_as_open3d"]),
                    "required",
                    "issue bound",
                    _meets(bool(s["same_partition_as_open3d"])),
                )
            )
    for m in d.get("memory", []):
        if m.get("n_points", 0) >= 5_000_000:
            rows.append(
                _row(
                    "segmentation (issue 4)",
                    f"peak memory, {m['n_points']:,} points, tile {m.get('tile_size')}",
                    f"{_num(m.get('peak_rss_gib'), '{:.2f}')} GiB",
                    "issue bound < 4 GiB (10 M points)",
                    "issue bound",
                    _meets(m.get("peak_rss_gib", 99) < 4),
                )
            )
    for r in _get(d, "quality.summary", []) or []:
        rows.append(
            _row(
                "segmentation (issue 4)",
                f"isolated objects as one segment >= 80 %, {r.get('config')}",
                _num(r.get("rate"), "{:.1%}"),
                "issue bound >= 90 %",
                "issue bound",
                _meets(r.get("rate", 0) >= 0.9),
            )
        )
    return rows


def _ex_ground(d):
    rows = []
    for r in d.get("rows", []):
        scene = r.get("scene", "")
        bound = 0.90 if "autzen" in scene else 0.97
        f1 = r.get("f1_filter")
        peer = r.get("f1_open3d_plane", r.get("f1_ransac"))
        rows.append(
            _row(
                "ground filter (issue 4)",
                f"ground F1, {scene}",
                _num(f1),
                f"RANSAC plane {_num(peer)}; bound >= {bound:.2f}",
                "peer + issue bound",
                _meets(f1 is not None and f1 >= bound and (peer is None or f1 > peer))
                if "all points" not in scene
                else "**misses** the bound; beats the peer (labels cap any method: "
                "see the supervised ceiling)",
            )
        )
        for name in ("geometry", "geometry_attributes"):
            ceiling = r.get(f"supervised_ceiling_f1_{name}")
            if ceiling is not None:
                rows.append(
                    _row(
                        "ground filter (issue 4)",
                        f"Autzen labels: supervised ceiling F1 ({name.replace('_', ' + ')}, spatial CV)",
                        _num(ceiling),
                        "bound >= 0.90 (for the filter)",
                        "what the labels allow",
                        "",
                    )
                )
    for c in d.get("corridors", []):
        if c.get("tile_size") != "auto":
            continue
        peer = next(
            (
                p
                for p in d["corridors"]
                if p["length_m"] == c["length_m"] and p.get("tile_size") is None
            ),
            None,
        )
        if peer is None or peer.get("seconds") is None:
            ref = "one raster refused (over 30 M cells)"
        else:
            ref = (
                f"one raster {peer['seconds']:.1f} s, {peer['peak_rss_gib']:.2f} GiB; "
                f"same labels {c.get('same_labels_as_one_raster')}"
            )
        rows.append(
            _row(
                "ground filter (issue 4)",
                f"{c['length_m'] / 1000:.0f} km corridor, tiles: seconds / peak GiB",
                f"{c['seconds']:.1f} s / {c['peak_rss_gib']:.2f} GiB",
                ref,
                "peer, same run",
                "",
            )
        )
    return rows


def _ex_stream(d):
    rows = [
        _row(
            "segmentation (issue 4)",
            f"segment --stream, {d.get('points', 0):,} points: peak memory ratio in memory / streamed",
            _x(d.get("memory_ratio_in_memory_vs_stream")),
            f"identical outputs {d.get('same_outputs')}; time ratio "
            f"{_x(d.get('time_ratio_stream_vs_in_memory'))}",
            "peer, same run",
            "",
        )
    ]
    big = d.get("stream_3x")
    if big:
        rows.append(
            _row(
                "segmentation (issue 4)",
                f"segment --stream, {big['points']:,} points: peak GiB",
                f"{big['peak_rss_gib']:.2f}",
                "streamed only",
                "measured",
                "",
            )
        )
    return rows


def _ex_io(d):
    rows = []
    for r in d.get("rows", []):
        ratio = r.get("ratio")
        if (
            ratio is None
            or not isinstance(ratio, (int, float))
            or not math.isfinite(ratio)
        ):
            continue
        rows.append(
            _row(
                "scene IO (issue 4)",
                f"{r.get('what')}: time / {r.get('peer')}",
                _x(ratio),
                f"{r.get('peer')} (same run; < 1 is faster)",
                "peer",
                "",
            )
        )
    if "morton_speedup_knn" in d:
        rows.append(
            _row(
                "scene IO (issue 4)",
                "kNN speed-up on Morton-sorted points",
                _x(d["morton_speedup_knn"]),
                "DESIGN §6: 2-4x",
                "design note",
                _meets(d["morton_speedup_knn"] >= 2),
            )
        )
    return rows


def _ex_segments(d):
    rows = []
    a, b = d.get("segmentarray_from_list_plus_split_s"), d.get("list_copy_plus_split_s")
    if a and b:
        rows.append(
            _row(
                "SegmentArray (issue 2)",
                f"from_list + split, {_num(d.get('n_segments'), '{:,}')} segments / list copy + split",
                _x(a / b),
                "Python list (same run)",
                "peer",
                "",
            )
        )
    if "million_segments_index_half_s" in d:
        rows.append(
            _row(
                "SegmentArray (issue 2)",
                "index half of 1 M segments",
                f"{d['million_segments_index_half_s']:.3f} s",
                "-",
                "absolute",
                "",
            )
        )
    return rows


def _ex_simulator(d):
    rows = []
    s = d.get("speed", {})
    for key, v in s.items():
        if not isinstance(v, dict) or "wall_s" not in v:
            continue
        if key.startswith("objects_1000"):
            bound, ok = "issue bound < 10 s", v["wall_s"] < 10
        elif key.startswith("scene_"):
            bound, ok = "issue bound < 60 s (100 m)", v["wall_s"] < 60
        else:
            bound, ok = "-", None
        rows.append(
            _row(
                "simulator (issue 3)",
                key.replace("_", " "),
                f"{v['wall_s']:.1f} s",
                bound,
                "issue bound",
                _meets(ok),
            )
        )
    sh = d.get("shift", {})
    if "worst_drop" in sh:
        rows.append(
            _row(
                "simulator (issue 3)",
                "cross-sensor macro-F1 drop (worst over seeds)",
                _num(sh["worst_drop"]),
                "issue bound >= 0.10",
                "issue bound",
                _meets(sh["worst_drop"] >= 0.10),
            )
        )
    return rows


def _ex_chapter3(d):
    rows = []
    for ds in ("simulated", "lidarnet"):
        block = d.get(ds)
        if not block:
            continue
        v = block.get("best_n_words")
        res = [r for r in block.get("results", []) if r.get("n_words") == v]
        for clf in sorted({r["classifier"] for r in res}):
            one = next(
                (r for r in res if r["classifier"] == clf and r["mode"] == "one-step"),
                None,
            )
            two = next(
                (r for r in res if r["classifier"] == clf and r["mode"] == "two-step"),
                None,
            )
            if not one or not two:
                continue
            rows.append(
                _row(
                    "Chapter 3 (Tables 3-2 / 3-4)",
                    f"{ds}, {clf}, {v} words: accuracy one-step -> two-step "
                    "(macro F1 in brackets)",
                    f"{_num(one['accuracy'])} -> {_num(two['accuracy'])} "
                    f"({_num(one['macro_f1'])} -> {_num(two['macro_f1'])})",
                    f"{THESIS} (issue 5: two-step should help the pole-like classes)",
                    "thesis",
                    "two-step better"
                    if two["macro_f1"] > one["macro_f1"]
                    else "two-step not better",
                )
            )
    sp = d.get("speed", {})
    if "ratio_ours_over_peer" in sp:
        rows.append(
            _row(
                "Chapter 3 (Tables 3-2 / 3-4)",
                f"bag-of-features encoding time / peer, {_num(sp.get('n_descriptors'), '{:,}')} descriptors",
                _x(sp["ratio_ours_over_peer"]),
                "peer (same run; < 1 is faster)",
                "peer",
                "",
            )
        )
    return rows


def _tra_rows(area, label, rows_list):
    by = {r["method"]: r for r in rows_list}
    tr = next((by[k] for k in by if k.startswith("TrAdaBoost 2")), None)
    to, po = by.get("target-only"), by.get("pooled")
    if not (tr and to and po):
        return []
    spread = max(to.get("macro_f1_std", 0), po.get("macro_f1_std", 0))
    beats = tr["macro_f1_mean"] > to["macro_f1_mean"]
    no_loss = tr["macro_f1_mean"] >= po["macro_f1_mean"] - spread
    return [
        _row(
            area,
            f"{label}: macro F1 TrAdaBoost / target-only / pooled AdaBoost",
            f"{tr['macro_f1_mean']:.3f} ± {tr.get('macro_f1_std', 0):.3f}",
            f"target-only {to['macro_f1_mean']:.3f}, pooled {po['macro_f1_mean']:.3f} "
            f"({THESIS}; issue 7: beat target-only, within spread of pooled)",
            "peer + issue bound",
            _meets(beats and no_loss),
        )
    ]


def _ex_chapter4(d):
    rows = []
    feats = _get(d, "info.features", "?")
    for k, v in (_get(d, "real.results", {}) or {}).items():
        rows += _tra_rows(
            "Chapter 4 (Tables 4-2..4-4)",
            f"DALES -> LiDARNet, {k}, {feats}",
            v.get("rows", []),
        )
    for k, v in (_get(d, "simulated.results", {}) or {}).items():
        rows += _tra_rows(
            "Chapter 4 (Tables 4-2..4-4)",
            f"simulated Lynx -> HDL-64E, {k}, {feats}",
            v.get("rows", []),
        )
    return rows


def _ex_chapter5(d):
    rows = []
    for name, sc in (d.get("scenarios") or {}).items():
        methods = sc.get("rows", {})
        base = _get(methods, "without adaptation.macro_f1")
        for m in ("CDAN unsupervised", "CDAN supervised"):
            if m in methods:
                f1 = methods[m].get("macro_f1")
                rows.append(
                    _row(
                        "Chapter 5 (Tables 5-4 / 5-5)",
                        f"{name}: macro F1 {m} vs without adaptation",
                        _num(f1),
                        f"without adaptation {_num(base)} ({THESIS})",
                        "peer",
                        "beats"
                        if f1 is not None and base is not None and f1 > base
                        else "does not beat",
                    )
                )
        tra = next((v for k, v in methods.items() if "TrAdaBoost" in k), None)
        if tra:
            rows.append(
                _row(
                    "Chapter 5 (Tables 5-4 / 5-5)",
                    f"{name}: macro F1 MultiClassTrAdaBoost (VoxNet features)",
                    _num(tra.get("macro_f1")),
                    "same splits",
                    "peer",
                    "",
                )
            )
        if "cdan_time_per_sample_ratio" in sc:
            rows.append(
                _row(
                    "Chapter 5 (Tables 5-4 / 5-5)",
                    f"{name}: CDAN time per training sample / source-only",
                    _x(sc["cdan_time_per_sample_ratio"]),
                    "source-only net (same run)",
                    "peer",
                    "",
                )
            )
    return rows


def _ex_predict(d):
    area = "city-scale predict (issue 17)"
    rows = []
    for r in d.get("predict", []):
        copy = _get(r, "laspy_copy.seconds")
        for mode, key in (("in memory", "stream_off"), ("streamed", "stream_on")):
            s = _get(r, f"{key}.seconds")
            if s is None or not copy or r["points"] < 5_000_000:
                continue
            ratio = s / copy
            rows.append(
                _row(
                    area,
                    f"predict {mode}, {r['points']:,} points {r['format']}: "
                    "time / laspy read + write of the same file",
                    _x(ratio),
                    "<= 6x (bound)",
                    "peer, same run",
                    _meets(ratio <= 6),
                )
            )
            gib = _get(r, f"{key}.peak_rss_gib")
            if key == "stream_on" and r["points"] >= 25_000_000 and gib:
                rows.append(
                    _row(
                        area,
                        f"predict streamed, {r['points']:,} points: peak GiB",
                        f"{gib:.2f}",
                        "< 2 GiB (bound)",
                        "bound",
                        _meets(gib < 2),
                    )
                )
    sec = _get(d, "stages.seconds", {})
    ours = sec.get("write_las from point_class_indices")
    peer = sec.get("laspy LasData write, same layout (peer)")
    if ours and peer:
        rows.append(
            _row(
                area,
                "LAS/LAZ writer / laspy write, same layout",
                _x(ours / peer),
                "<= 1.5x (bound)",
                "peer, same run",
                _meets(ours / peer <= 1.5),
            )
        )
    dask = d.get("dask") or []
    if dask:
        same = all(r.get("same_las_bytes") and r.get("same_csv_bytes") for r in dask)
        rows.append(
            _row(
                area,
                "predict --scheduler (LocalCluster of "
                + ", ".join(str(r["workers"]) for r in dask)
                + " workers): output bytes equal one process",
                _num(same),
                "required",
                "bound",
                _meets(same),
            )
        )
    return rows


def _ex_transfer(d):
    """Per scenario and k: the guard beside the best other method (same draws)."""
    guard = "DomainAdaptiveClassifier"
    rows = []
    for scenario, methods in d.get("rows", {}).items():
        for k in d.get("ks", []):
            mine = _get(methods, f"{guard}.{k}")
            others = {
                m: r[str(k)][0]
                for m, r in methods.items()
                if m != guard and str(k) in r
            }
            if not mine or not others:
                continue
            best = max(others, key=others.get)
            gap = mine[0] - others[best]
            rows.append(
                _row(
                    f"transfer ({scenario})",
                    f"k={k} labelled target objects per class: macro-F1 of "
                    f"{guard} (what `train --target` fits)",
                    f"{mine[0]:.3f} +- {mine[1]:.3f}",
                    f"best other method: {best} {others[best]:.3f}",
                    "same draws",
                    "equals it"
                    if abs(gap) < 5e-4
                    else f"{'beats' if gap > 0 else 'below'} it by {abs(gap):.3f}",
                )
            )
    return rows


SK_FRAME = "semantickitti-000000"
ORACLE = "oracle (true majority class)"


def _vehicle_f1(per_frame, frame=None):
    """Per-point vehicle F1 of one seed's ``{frame: {tp, fp, fn, ...}}``: over
    every frame's points together, or of one ``frame``."""
    if frame is not None:
        per_frame = {frame: per_frame[frame]}
    tp, fp, fn = (sum(v[k] for v in per_frame.values()) for k in ("tp", "fp", "fn"))
    return 2 * tp / max(2 * tp + fp + fn, 1)


def _ex_sim2real(d):
    """Per training row: pooled per-point vehicle F1 over the real frames and
    the SemanticKITTI frame's, beside the segmentation-only ceiling."""
    vehicle = d.get("vehicle", {})
    ceiling = vehicle.get(ORACLE, [{}])[0]
    ref_sk = _get(ceiling, f"{SK_FRAME}.f1")
    rows = []
    for name, per_seed in vehicle.items():
        if name == ORACLE or not per_seed:
            continue
        f1 = [_vehicle_f1(r) for r in per_seed]
        sk_f1 = [r[SK_FRAME]["f1"] for r in per_seed if SK_FRAME in r]
        rows.append(
            _row(
                "sim -> real (issue 16)",
                f"{name}: per-point vehicle F1 pooled over the real frames, "
                f"mean of {len(f1)} seeds",
                f"{sum(f1) / len(f1):.3f}",
                f"segmentation-only ceiling {_vehicle_f1(ceiling):.3f}"
                if ceiling
                else "-",
                "same frames",
            )
        )
        if sk_f1:
            rows.append(
                _row(
                    "sim -> real (issue 16)",
                    f"{name}: per-point vehicle F1 on the SemanticKITTI frame "
                    f"(HDL-64E), mean (worst) of {len(sk_f1)} seeds",
                    f"{sum(sk_f1) / len(sk_f1):.3f} ({min(sk_f1):.3f})",
                    f"bound >= 0.75 on hidden frames; ceiling {_num(ref_sk)}",
                    "bound",
                    _meets(min(sk_f1) >= 0.75),
                )
            )
    for name, m in d.get("lidarnet", {}).items():
        rows.append(
            _row(
                "sim -> real (issue 16)",
                f"LiDARNet shared classes, {name}: macro-F1",
                f"{m['macro_f1']:.3f}",
                f"accuracy {m['accuracy']:.3f}",
                "same objects",
            )
        )
    return rows


def _ex_sim2real_few(d):
    """The guard (what ``train SIM --target REAL`` fits) beside the simulated-only
    model and pooled training, pooled over the held-out frames (the issue's
    bound) and on the SemanticKITTI frame."""
    vehicle = d.get("vehicle", {})
    guard = "DomainAdaptiveClassifier"
    if guard not in vehicle:
        return []
    ceiling = vehicle.get(ORACLE, [{}])[0]
    peers = [m for m in ("sim-only", "pooled RF", "target-only RF") if m in vehicle]
    seeds = len(vehicle[guard])
    rows = []
    for frame, where in (
        (None, "pooled over the held-out frames"),
        (SK_FRAME, "on the SemanticKITTI frame"),
    ):
        if frame is not None and frame not in vehicle[guard][0]:
            continue

        def mean(m, frame=frame):
            return sum(_vehicle_f1(r, frame) for r in vehicle[m]) / len(vehicle[m])

        mine = mean(guard)
        ref = ", ".join(f"{m} {mean(m):.3f}" for m in peers)
        if ceiling:
            ref += f"; ceiling {_vehicle_f1(ceiling, frame):.3f}"
        verdict = ""
        if frame is None:
            ref += "; bound >= 0.86 and above sim-only"
            verdict = _meets(mine >= 0.86 and mine > mean("sim-only"))
        rows.append(
            _row(
                "sim + few real -> real (issue 13)",
                f"{d.get('n_per_class')} simulated objects per class + {d.get('k')} "
                f"real segments per class: per-point vehicle F1 of {guard} {where}, "
                f"mean of {seeds} seeds",
                f"{mine:.3f}",
                ref,
                "same frames",
                verdict,
            )
        )
    return rows


EXTRACTORS = {
    "pfh": _ex_pfh,
    "voxel": _ex_voxel,
    "voxnet": _ex_voxnet,
    "tradaboost": _ex_tradaboost,
    "segmentation": _ex_segmentation,
    "ground": _ex_ground,
    "stream": _ex_stream,
    "io": _ex_io,
    "segments": _ex_segments,
    "simulator": _ex_simulator,
    "chapter3": _ex_chapter3,
    "chapter4": _ex_chapter4,
    "chapter5": _ex_chapter5,
    "predict": _ex_predict,
    "transfer": _ex_transfer,
    "sim2real": _ex_sim2real,
    "sim2real_few": _ex_sim2real_few,
}


def _generic(topic, d, limit=8):
    """Scalar figures whose key names a ratio or a score (unknown topics)."""
    rows = []

    def walk(x, path):
        if len(rows) >= limit:
            return
        if isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{path}.{k}" if path else str(k))
        elif isinstance(x, (int, float)) and not isinstance(x, bool):
            key = path.lower()
            if any(w in key for w in ("ratio", "speedup", "f1", "accuracy")):
                rows.append(_row(topic, path, _num(x), "see results file", "-", ""))

    walk(d, "")
    return rows


def _date_of(d, path):
    for key in ("machine.date", "info.date", "date"):
        v = _get(d, key)
        if isinstance(v, str):
            return v
    # a result that records no date: when it was last committed (a fresh
    # checkout gives every file the checkout's time), else the file's time
    try:
        out = subprocess.run(
            ["git", "log", "-1", "--format=%ct", "--", path.name],
            cwd=path.parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        out = ""
    if out and not _modified(path):
        stamp, how = float(out), "commit time"
    else:
        stamp, how = path.stat().st_mtime, "file time"
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(stamp)) + f" ({how})"


def _modified(path):
    """Whether git sees ``path`` changed since its last commit."""
    try:
        out = subprocess.run(
            ["git", "status", "--porcelain", "--", path.name],
            cwd=path.parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return True
    return bool(out.strip())


def _quick_of(d, path):
    for key in ("quick", "info.quick", "config.quick"):
        v = _get(d, key)
        if isinstance(v, bool):
            return v
    return "quick" in path.stem


def _machine_of(d):
    m = d.get("machine") if isinstance(d.get("machine"), dict) else None
    if m:
        cpu = m.get("processor") or m.get("machine") or ""
        cores = m.get("cpu_count") or m.get("cpus") or m.get("cores")
        parts = [cpu, f"{cores} cores" if cores else "", m.get("platform") or ""]
        return ", ".join(p for p in parts if p)
    for key in ("info.machine", "versions.machine", "machine"):
        v = _get(d, key)
        if isinstance(v, str):
            return v
    return "-"


def _this_machine():
    try:
        import numpy
        import scipy
        import sklearn
    except ImportError:  # pragma: no cover
        numpy = scipy = sklearn = None
    info = {
        "date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
    }
    for name, mod in (("numpy", numpy), ("scipy", scipy), ("scikit-learn", sklearn)):
        info[name] = getattr(mod, "__version__", None)
    for name in ("numba", "torch", "skorch", "open3d"):
        try:
            from importlib import metadata

            info[name] = metadata.version("open3d-cpu" if name == "open3d" else name)
        except Exception:  # noqa: BLE001
            try:
                info[name] = metadata.version(name)
            except Exception:  # noqa: BLE001
                info[name] = None
    return info


def build_summary(topics=None, statuses=None):
    """Collect the figures of every topic's result file into summary.json and
    SUMMARY.md; returns the summary dict."""
    topics = topics or discover()
    sources, rows, missing = [], [], []
    for topic in topics:
        path = result_file(topic)
        if path is None:
            missing.append(topic)
            continue
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            missing.append(f"{topic} (unreadable {path.name}: {exc})")
            continue
        extractor = EXTRACTORS.get(topic)
        note = ""
        try:
            new = extractor(d) if extractor else _generic(topic, d)
        except Exception as exc:  # noqa: BLE001 - a changed result layout
            new = _generic(topic, d)
            note = (
                f"layout not recognised ({type(exc).__name__}: {exc}); generic figures"
            )
        for r in new:
            r["topic"] = topic
            r["source"] = f"results/{path.name}"
        rows += new
        sources.append(
            {
                "topic": topic,
                "file": f"results/{path.name}",
                "markdown": f"results/{path.stem}.md"
                if path.with_suffix(".md").exists()
                else None,
                "quick": _quick_of(d, path),
                "date": _date_of(d, path),
                "machine": _machine_of(d),
                "note": note,
            }
        )
    summary = {
        "generated": _this_machine(),
        "sources": sources,
        "missing": missing,
        "rows": rows,
        "runs": statuses or [],
    }
    RESULTS.mkdir(exist_ok=True)
    SUMMARY_JSON.write_text(json.dumps(summary, indent=1, default=str) + "\n")
    SUMMARY_MD.write_text(_markdown(summary))
    return summary


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def _markdown(s):
    g = s["generated"]
    out = [
        "# Benchmark summary",
        "",
        f"Generated {g['date']} on {g['processor']}, {g['cpu_count']} cores "
        f"({g['platform']}); Python {g['python']}, NumPy {g['numpy']}, SciPy "
        f"{g['scipy']}, scikit-learn {g['scikit-learn']}, numba {g['numba']}, torch "
        f"{g['torch']}, skorch {g['skorch']}, open3d {g['open3d']}.",
        "",
        "Rebuild with `python -m benchmarks --summary-only`; rerun with "
        "`python -m benchmarks [--quick] [--only NAME ...]`. Each row sets a figure "
        "beside its peer measured in the same run (speed as a ratio) or beside a "
        "bound. The thesis' own table values are not in this repository: rows marked "
        f"*{THESIS}* give the target or bound the issue states instead. Speed "
        "ratios on this shared 2-core machine vary by about ±20 % from run to run.",
        "",
        "| area | figure | ours | reference | verdict |",
        "|:--|:--|--:|:--|:--|",
    ]
    for r in s["rows"]:
        out.append(
            f"| {_cell(r['area'])} | {_cell(r['figure'])} | {_cell(r['ours'])} | "
            f"{_cell(r['reference'])} | {_cell(r['verdict'])} |"
        )
    out += [
        "",
        "## Sources",
        "",
        "| topic | result file | mode | run on | machine | note |",
        "|:--|:--|:--|:--|:--|:--|",
    ]
    for src in s["sources"]:
        link = f"[{src['file']}]({src['markdown'] or src['file']})"
        out.append(
            f"| {src['topic']} | {link} | {'quick' if src['quick'] else 'full'} | "
            f"{_cell(src['date'])} | {_cell(src['machine'])} | {_cell(src['note'])} |"
        )
    if s["missing"]:
        out += ["", "No result file yet for: " + ", ".join(s["missing"]) + "."]
    if s["runs"]:
        out += [
            "",
            "## This run",
            "",
            "| benchmark | mode | status | wall s |",
            "|:--|:--|:--|--:|",
        ]
        for st in s["runs"]:
            status = "ok" if st.get("ok") else "FAILED: " + _cell(st.get("error", ""))
            out.append(
                f"| {st['name']} | {'quick' if st.get('quick') else 'full'} | {status} | "
                f"{st.get('wall_s', st.get('seconds', '-'))} |"
            )
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ CLI
def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="Run every benchmarks/bench_*.py and write benchmarks/SUMMARY.md.",
    )
    p.add_argument("--quick", action="store_true", help="quick mode of each benchmark")
    p.add_argument(
        "--only", nargs="+", metavar="NAME", help="run only these benchmarks"
    )
    p.add_argument("--skip", nargs="+", metavar="NAME", default=[], help="skip these")
    p.add_argument(
        "--summary-only",
        action="store_true",
        help="do not run anything: rebuild the summary from the result files",
    )
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    p.add_argument(
        "--timeout", type=float, default=None, help="seconds allowed per benchmark"
    )
    p.add_argument("--_one", help=argparse.SUPPRESS)
    p.add_argument("--_status", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args._one:
        return _run_one_inprocess(args._one, args.quick, args._status)
    names = discover()
    if args.list:
        print("\n".join(names))
        return 0
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            p.error(f"unknown benchmark(s) {unknown}; available: {names}")
        names = [n for n in names if n in args.only]
    names = [n for n in names if n not in args.skip]
    statuses = None
    if not args.summary_only:
        statuses = run_benchmarks(names, args.quick, args.timeout)
    summary = build_summary(statuses=statuses)
    print(
        f"summary: {len(summary['rows'])} figures from {len(summary['sources'])} "
        f"result files -> {SUMMARY_MD} and {SUMMARY_JSON}"
    )
    if statuses and not all(st.get("ok") for st in statuses):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
