"""``sklearn-mls segment SCAN -o OUT/``: ground filter + segmentation of a scan.

Writes into ``OUT/``:

- ``segments.npz``: all segments in one file, the flat layout of
  :class:`~sklearn_mls.SegmentArray` — ``points`` (all segments' points
  concatenated: x, y, z, then the scan's attributes), ``offsets`` (segment
  ``i`` is ``points[offsets[i]:offsets[i + 1]]``), ``columns``, and
  ``point_index`` (each point's row in the scan). Reload with
  ``SegmentArray(f["points"], f["offsets"], f["columns"])``. One file rather
  than one per segment: a city scan has tens of thousands of segments;
  ``--per-segment las|xyz`` writes one file per segment as well.
- ``<scan>_segmented.las|laz`` (the input's format; LAZ for a KITTI
  ``.bin``, an Argoverse 2 ``.feather`` or a text scan): a copy of the scan with
  classification 2 (ground) / 1 (other) and the extra dimension
  ``segment_id`` (int32, -1 for ground and discarded points).
- ``summary.json``: counts, parameters, timings.

``--stream on`` (the default above 30 million points) processes the scan out
of core with ``sklearn_mls._scene_stream.segment_las``: the same outputs
as the in-memory run, a few tiles of points in memory at a time
(``--per-segment`` is not available there). ``--scheduler ADDRESS`` runs
that path on a ``dask.distributed`` cluster (the same outputs).

``OUT/`` appears only when complete: everything is written into a temporary
folder beside it, which then takes its place. An earlier ``OUT/`` is replaced
whole, so it may hold only what ``segment`` writes there; the scan may not be
``OUT`` or lie inside it.
"""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from ..utils._progress import progress
from . import CLIError
from ._common import (
    add_file_command,
    add_scheduler_arg,
    add_stream_args,
    add_unit_arg,
    header_density,
    n_jobs_arg,
    out_of_core_error,
    read_scan,
    resolve_unit,
    scan_header,
    use_stream,
)
from ._files import output_files, regular_input, replaceable_folder

_ATTRS = ("intensity", "return_number", "number_of_returns", "gps_time")


def add_parser(sub):
    p = add_file_command(
        sub,
        "segment",
        help="remove the ground of a LAS/LAZ scan and cut it into object segments",
        description=(
            "Label the ground of a LAS/LAZ scan with a morphological filter, cut "
            "the rest into connected components (objects) and write the segments "
            "(one .npz) and a copy of the scan with ground class and segment ids."
        ),
    )
    p.add_argument(
        "scan",
        help=(
            "input scan: LAS/LAZ, or (in memory) a KITTI .bin, an Argoverse 2 "
            ".feather sweep or XYZ/CSV/TXT/PTS text"
        ),
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="output folder: created, or replaced whole once complete",
    )
    add_unit_arg(p)
    g = p.add_argument_group("ground filter (metres)")
    for flag, default, what in (
        ("--cell-size", 0.5, "ground raster cell"),
        ("--max-window", 16.0, "largest ground opening radius"),
        ("--slope", 0.15, "terrain slope tolerated"),
        ("--ground-threshold", 0.2, "ground height tolerance"),
    ):
        g.add_argument(flag, type=float, default=default, help=f"{what} ({default:g})")
    g.add_argument(
        "--ground-tile-size",
        type=float,
        default=None,
        help="ground filter tiles (metres); default: tiles beyond 4 M raster cells",
    )
    g.add_argument("--no-ground", action="store_true", help="the scan has no ground")
    from .._scene_presets import AIRBORNE_DENSITY, SEGMENTATION_PRESETS

    s = p.add_argument_group(
        "segmenter (metres)",
        "'auto' picks the 'mobile' preset (the thesis' 0.2 m, 500 points, "
        "refined at 0.15 m / 100) for dense scans and 'airborne' (1.5 m, 30 "
        f"points) below {AIRBORNE_DENSITY:g} points per square metre; the "
        "options below override it",
    )
    s.add_argument("--preset", choices=("auto", *SEGMENTATION_PRESETS), default="auto")
    s.add_argument("--max-distance", type=float, default=None, help="link distance")
    s.add_argument("--min-points", type=int, default=None, help="smallest segment")
    s.add_argument(
        "--no-refine", action="store_true", help="do not split oversized segments"
    )
    for flag, default, what in (
        ("--refine-distance", 0.15, "link distance that splits oversized segments"),
        ("--refine-min-points", 100, "smallest part the split keeps"),
        ("--refine-extent", 8.0, "segments wider than this are split"),
    ):
        kind = type(default)
        s.add_argument(flag, type=kind, default=default, help=f"{what} ({default:g})")
    s.add_argument(
        "--max-extent",
        type=float,
        default=None,
        help="widest segment kept, metres (default: the preset's, 30 mobile, 60 "
        "airborne; 0: all)",
    )
    s.add_argument(
        "--tile-size",
        type=float,
        default=None,
        help="segment in square tiles of this size, stitched (same segments)",
    )
    s.add_argument(
        "--n-jobs",
        type=n_jobs_arg,
        default=None,
        help="parallel jobs or threads (-1 = all cores)",
    )
    p.add_argument(
        "--per-segment",
        choices=("none", "las", "xyz"),
        default="none",
        help="also write one file per segment into OUT/segments/ (not with "
        "--stream, on by default above 30 million points)",
    )
    add_stream_args(p)
    add_scheduler_arg(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _write(path, points, ground, labels, attrs, header):
    from ..datasets._io import carried_dimensions, write_las

    # every input dimension, in the input's point format and records
    write_las(
        path,
        points,
        classification=np.where(ground, 2, 1).astype(np.uint8),
        segment_id=labels,
        attributes={k: attrs[k] for k in carried_dimensions(header) if k in attrs},
        like=header,
    )


def _estimators(args, quiet, unit, density):
    """The ground filter and the segmenter of the scan, whose coordinates are
    in ``unit`` metres and whose density is ``density`` points per square
    metre: the preset's parameters (:func:`~sklearn_mls.make_scene_segmenter`),
    then this command's own options."""
    from .._scene import make_scene_segmenter

    verbose = 0 if quiet else 1
    scene, preset = make_scene_segmenter(
        args.preset,
        density=density,
        max_distance=args.max_distance,
        min_points=args.min_points,
        max_extent=args.max_extent,
        cell_size=args.cell_size,
        max_window=args.max_window,
        ground_threshold=args.ground_threshold,
        ground=not args.no_ground,
        n_jobs=args.n_jobs,
        verbose=verbose,
    )
    ground_filter, segmenter = scene.ground_filter, scene.segmenter
    if not isinstance(ground_filter, str):
        ground_filter.set_params(
            slope=args.slope, unit=unit, tile_size=args.ground_tile_size or "auto"
        )
    segmenter.set_params(
        refine=segmenter.refine and not args.no_refine,
        refine_distance=args.refine_distance,
        refine_min_points=args.refine_min_points,
        refine_extent=args.refine_extent,
        unit=unit,
        tile_size=args.tile_size,
    )
    return ground_filter, segmenter, preset


def _summary(scan, out, copy, counts, seconds, estimators, mode):
    ground_filter, segmenter, preset = estimators
    return {
        "scan": str(scan),
        **counts,
        "mode": mode,
        "segmentation_preset": preset,
        **seconds,
        "outputs": [str(out / "segments.npz"), str(out / copy)],
        "ground_filter": None
        if isinstance(ground_filter, str)
        else ground_filter.get_params(),
        "segmenter": {
            k: v for k, v in segmenter.get_params().items() if k != "verbose"
        },
    }


def _owned(copy):
    """Whether an entry of an earlier output folder is one ``segment`` writes
    (the folder is replaced whole)."""
    per_segment = re.compile(r"^segment_\d{6}\.(las|xyz)$")

    def owned(entry):
        if entry.name == "segments" and entry.is_dir():
            return all(per_segment.match(e.name) for e in entry.iterdir())
        return entry.name in ("segments.npz", "summary.json", copy)

    return owned


def _run_streamed(args, scan, work, copy, estimators):
    from .._scene_stream import segment_las

    used = estimators()
    ground_filter, segmenter = used[:2]
    t0 = time.perf_counter()
    try:
        counts = segment_las(
            scan,
            work / copy,
            work / "segments.npz",
            ground_filter,
            segmenter,
            attributes=_ATTRS,
            chunk_size=args.chunk_size,
            bucket_size=args.bucket_size,
            scheduler=args.scheduler,
            verbose=0 if args.quiet else 1,
        )
    except (ImportError, ValueError, OSError) as exc:
        raise out_of_core_error(exc, args.scheduler) from None
    counts.pop("columns")
    seconds = {"seconds_total": round(time.perf_counter() - t0, 3)}
    return counts, seconds, "stream", used


def run(args):
    scan = regular_input(args.scan)
    if not scan.exists():
        raise CLIError(f"no such scan: {scan}")
    from ..datasets import SCAN_FORMATS

    suffix = scan.suffix.lower()
    if suffix not in SCAN_FORMATS:
        raise CLIError(
            f"{scan}: not a scan format this package reads (expected one of "
            f"{', '.join(SCAN_FORMATS)})"
        )
    out = Path(args.output)
    # the copy keeps a LAS/LAZ input's format; other formats are copied as LAZ
    copy = f"{scan.stem}_segmented{suffix if suffix in ('.las', '.laz') else '.laz'}"
    stream = use_stream(args)
    if stream and args.per_segment != "none":
        raise CLIError("--per-segment is not available with --stream")
    # LAS/LAZ: unit and density from the header (before reading, as the
    # streamed run needs); other formats: the density of the points read
    header = scan_header(scan) if suffix in (".las", ".laz") else None
    unit = resolve_unit(args.unit, header)
    known = None if header is None else header_density(header, unit)

    def estimators(points=None):
        """(ground filter, segmenter, preset); ``points``: the scan (its
        units), read for its density when the header gave none."""
        from .._scene import scan_density

        d = known if known is not None else scan_density(points) / unit**2
        return _estimators(args, args.quiet, unit, d)

    with output_files({"-o": out}, {"SCAN": scan}, folders=("-o",)) as tmp:
        replaceable_folder(out, "-o", _owned(copy))
        work = _run_streamed if stream else _run_memory
        counts, seconds, mode, used = work(args, scan, tmp["-o"], copy, estimators)
        summary = _summary(scan, out, copy, counts, seconds, used, mode)
        (tmp["-o"] / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(
        f"{scan.name}: {summary['points']} points, {summary['ground_points']} ground, "
        f"{summary['segments']} segments ({summary['segment_points']} points; "
        f"preset {summary['segmentation_preset']!r}, unit {unit:g} m) in "
        f"{summary['seconds_total']:.1f} s -> {out}"
    )
    if not summary["segments"]:
        print(
            "no segment found: every point is ground or in a cluster too small; "
            "try --preset or --max-distance / --min-points"
        )
        return 1
    return 0


def _run_memory(args, scan, work, copy, estimators):
    """Segment in memory; write everything into the folder ``work``;
    ``estimators(points)`` builds the ground filter and segmenter."""
    quiet = args.quiet
    steps = ["read", "ground + segments", "write segments", "write scan"]
    if quiet:  # no bar at all: even a disabled one starts tqdm's monitor thread
        bar = _NoBar()
    else:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(steps), file=sys.stderr, unit="step")
    try:
        return _run_memory_steps(args, scan, work, copy, estimators, bar)
    finally:
        bar.close()


class _NoBar:
    """The step bar of a quiet run: does nothing."""

    def update(self, n=1):
        pass

    def set_description(self, desc=None):
        pass

    def close(self):
        pass


def _run_memory_steps(args, scan, work, copy, estimators, bar):
    from .._scene import SceneSegmenter

    quiet = args.quiet
    t0 = time.perf_counter()
    bar.set_description("read")
    # any format read_scan reads; user errors (and an empty scan) are CLIErrors
    read = read_scan(scan)
    points, attrs, header = read.points, read.attributes, read.header
    bar.update()
    bar.set_description("ground + segments")
    extra = [k for k in _ATTRS if k in attrs]
    X = np.column_stack([points] + [np.asarray(attrs[k], np.float64) for k in extra])
    used = estimators(points)
    scene = SceneSegmenter(*used[:2])
    try:
        segments, labels = scene.segment(X)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    t_seg = time.perf_counter()
    bar.update()
    bar.set_description("write segments")
    kept = np.flatnonzero(labels >= 0)
    point_index = kept[np.argsort(labels[kept], kind="stable")]
    columns = np.array(["x", "y", "z", *extra])
    np.savez_compressed(
        work / "segments.npz",
        points=segments.points,
        offsets=segments.offsets,
        columns=columns,
        point_index=point_index,
    )
    if args.per_segment != "none":
        folder = work / "segments"
        folder.mkdir()
        for i in progress(range(len(segments)), verbose=not quiet, desc="segments"):
            name = folder / f"segment_{i:06d}.{args.per_segment}"
            if args.per_segment == "xyz":
                # coordinates to 0.1 mm, the attributes exactly (GPS time)
                fmt = ["%.4f"] * 3 + ["%.17g"] * len(extra)
                np.savetxt(
                    name, segments[i], fmt=fmt, header=" ".join(columns), comments=""
                )
            else:
                rows = point_index[segments.offsets[i] : segments.offsets[i + 1]]
                _write(
                    name,
                    points[rows],
                    np.zeros(len(rows), bool),
                    np.full(len(rows), i),
                    {k: np.asarray(v)[rows] for k, v in attrs.items()},
                    header,
                )
    bar.update()
    bar.set_description("write scan")
    _write(work / copy, points, scene.ground_, labels, attrs, header)
    bar.update()
    bar.close()
    counts = {
        "points": int(len(points)),
        "ground_points": int(scene.ground_.sum()),
        "segments": int(len(segments)),
        "segment_points": int(len(kept)),
    }
    seconds = {
        "seconds_segmentation": round(t_seg - t0, 3),
        "seconds_total": round(time.perf_counter() - t0, 3),
    }
    return counts, seconds, "memory", used
