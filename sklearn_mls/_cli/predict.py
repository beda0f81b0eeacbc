"""``sklearn-mls predict INPUT --model MODEL -o OUT``: classify objects.

INPUT is a scan (LAS/LAZ, or any format :func:`~sklearn_mls.datasets.read_scan`
reads) or a folder of object files. A folder gives a CSV
(``file,class,probability,rule``, one row per file, ``file`` relative to the
folder). A scan is handled as follows.

The scan is segmented (ground filter + connected components), every segment
is classified by the model, and the classes are written back point by point:
``OUT`` is a LAS/LAZ copy of the scan whose ``classification`` holds the
predicted class of each object point (ASPRS codes where one exists, the
package's user codes otherwise; the code -> name mapping is stored in the
file), 2 for ground and 1 (unclassified) for points in no segment, plus the
extra dimension ``segment_id``. A per-object CSV lists id, class,
probability, the rule that decided the class, centroid and size of every
segment.

Segments unlike every trained class get ``unknown`` when the model rejects
them (an :class:`~sklearn_mls.OpenSetClassifier` as its last step: rule
``novelty`` or ``min_probability``) or when ``--min-probability`` is given and
the highest class probability is below it (rule ``min_probability``).

Neither output may be the scan or the model (refused before any work); both
are written to temporaries beside them and moved into place together.

Without ``--n-jobs``, the model's feature steps run their compiled kernels
on every core (the same features on any number of threads); its final
estimator keeps its own ``n_jobs``.
"""

from __future__ import annotations

import csv
import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from .._persist import plain_text
from .._segments import segment_geometry
from . import CLIError
from ._common import (
    PREDICT_STREAM_ABOVE,
    SEGMENTATION_OPTIONS,
    Progress,
    add_common_args,
    add_file_command,
    add_scheduler_arg,
    add_segmentation_args,
    add_stream_args,
    add_unit_arg,
    build_scene_segmenter,
    header_density,
    out_of_core_error,
    read_model_file,
    read_object_folder,
    read_scan,
    resolve_unit,
    scan_header,
    scan_options_given,
    segment_scan,
    use_stream,
)
from ._files import output_files

CSV_COLUMNS = (
    "id",
    "class",
    "probability",
    "rule",
    "centroid_x",
    "centroid_y",
    "centroid_z",
    "size_dx",
    "size_dy",
    "size_dz",
    "n_points",
)


def add_parser(sub):
    p = add_file_command(
        sub,
        "predict",
        help="classify the objects of a LAS/LAZ scan or a folder of object files",
        description=(
            "Segment a LAS/LAZ scan, classify every segment with a model from "
            "'sklearn-mls train' and write a LAS/LAZ copy with a class per "
            "point (ground 2, unclassified 1 outside segments, extra dimension "
            "segment_id) and a per-object CSV (id, class, probability, rule, "
            "centroid x/y/z, size dx/dy/dz, n_points; in the scan's coordinate "
            "units). A folder of object files instead gives one CSV row per "
            "file: file,class,probability,rule. Objects the model rejects, or "
            "below --min-probability, get class 'unknown'."
        ),
    )
    p.add_argument(
        "scan",
        metavar="INPUT",
        help=(
            "input scan (LAS/LAZ; or a KITTI .bin, an Argoverse 2 .feather "
            "sweep, XYZ/CSV/TXT/PTS text), or a folder of object files"
        ),
    )
    p.add_argument("--model", required=True, help="model file from sklearn-mls train")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="output .las or .laz (format by suffix); a .csv for a folder INPUT",
    )
    p.add_argument(
        "--csv",
        default=None,
        help="per-object CSV (default: OUT with suffix _objects.csv)",
    )
    p.add_argument(
        "--min-probability",
        type=float,
        default=None,
        metavar="P",
        help=(
            "objects whose highest class probability is below P get 'unknown', "
            "on top of the model's own rules (its threshold, 0.25 for a model "
            "train builds, and any novelty check): P can raise the threshold, "
            "not lower it"
        ),
    )
    add_unit_arg(p, objects=True)
    add_segmentation_args(p)
    add_stream_args(p, above=PREDICT_STREAM_ABOVE)
    add_scheduler_arg(p)
    add_common_args(p, random_state=False)
    p.set_defaults(func=run)
    # what a folder INPUT cannot use: it is refused there when changed
    p.set_defaults(scan_only={d: p.get_default(d) for d in _SCAN_ONLY})
    return p


#: the options (``dest``) that apply to a scan INPUT only
_SCAN_ONLY = (
    "csv",
    *SEGMENTATION_OPTIONS,
    "stream",
    "chunk_size",
    "bucket_size",
    "scheduler",
)


def _load(path):
    from .._persist import load_model

    return read_model_file(load_model, path)


def _set_n_jobs(model, n_jobs):
    """Use ``--n-jobs`` in every step that has ``n_jobs``."""
    if n_jobs is None:
        return
    params = model.get_params(deep=True)
    new = {k: n_jobs for k in params if k == "n_jobs" or k.endswith("__n_jobs")}
    if new:
        model.set_params(**new)


def _feature_threads(model):
    """Without ``--n-jobs``: the steps before the last (the features) run
    their compiled kernels on every core. Their kernels give the same
    values on any number of threads; the final estimator (a forest's
    probabilities are summed in completion order across joblib jobs) keeps
    its own setting."""
    steps = getattr(model, "steps", None)
    if not steps:
        return
    for _, step in steps[:-1]:
        if hasattr(step, "get_params") and step.get_params().get("n_jobs", 0) is None:
            step.set_params(n_jobs=-1)


def write_objects_csv(path, labels, probs, rules, centroid, size, n_points, unit):
    """One row per segment (``centroid`` and ``size`` in metres, from
    :func:`~sklearn_mls.segment_geometry`; the CSV in scan units)."""
    centroid, size = centroid / unit, size / unit
    with open(path, "w", newline="", encoding="utf-8", errors="surrogateescape") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for i in range(len(labels)):
            p = "" if not np.isfinite(probs[i]) else f"{probs[i]:.4f}"
            w.writerow(
                [i, labels[i], p, rules[i]]
                + [f"{v:.3f}" for v in centroid[i]]
                + [f"{v:.3f}" for v in size[i]]
                + [int(n_points[i])]
            )


def run(args):
    p = args.min_probability
    if p is not None and not 0 <= p <= 1:
        raise CLIError(f"--min-probability must be in [0, 1], got {p}")
    if Path(args.scan).is_dir():
        return _run_folder(args)
    if args.up_axis not in ("auto", "z"):
        raise CLIError(
            f"--up-axis {args.up_axis}: applies to object folders only; LAS/LAZ "
            "scans are z up"
        )
    out = Path(args.output)
    if out.suffix.lower() not in (".las", ".laz"):
        raise CLIError(f"-o {out}: the output must end in .las or .laz")
    csv_path = Path(args.csv) if args.csv else out.with_name(out.stem + "_objects.csv")
    stream = use_stream(args)
    prog = Progress(3 if stream else 4, args.quiet)
    outputs = {"-o": out, "--csv": csv_path}
    with output_files(outputs, {"SCAN": args.scan, "--model": args.model}) as tmp:
        paths = (out, csv_path, tmp["-o"], tmp["--csv"])
        with _BackgroundModel(args, prog) as loading:
            work = _run_streamed if stream else _run_memory
            result = work(args, loading, paths, prog)
        trained_unit = loading.unit
    return _report(args, out, csv_path, prog, *result, trained_unit)


def _describe(header):
    """``: estimator (steps), classes ...`` of a model file's header (as
    plain text: the strings come from the file)."""
    steps = " -> ".join(map(str, header.get("steps") or []))
    classes = ", ".join(map(str, header.get("classes") or []))
    return plain_text(f": {header.get('estimator')} ({steps}), classes {classes}")


def _load_step(args, prog):
    """Load ``--model`` (a progress step); returns it and its training unit."""
    prog.step(f"loading model {args.model}")
    model, header = _load(args.model)
    _set_n_jobs(model, args.n_jobs)
    prog.done(_describe(header))
    return model, (header.get("metadata") or {}).get("unit")


class _BackgroundModel:
    """``--model`` loaded in a thread while the scan is read and segmented.

    The ground filter and the components run compiled code that releases
    the GIL, so the model's loading (imports, building the estimator) takes
    the other core meanwhile. The file's header is checked first, in the
    caller's thread, so that a missing or refused model file stops the
    command before the scan is read. A context manager: leaving the block
    waits for the thread. :meth:`get` returns the model (the thread's
    error, if any, is raised there) and sets :attr:`unit`, the training
    unit of the model file.
    """

    def __init__(self, args, prog):
        self.args, self.prog = args, prog
        self.unit = None
        self._result = self._error = None
        self._thread = None

    def __enter__(self):
        from .._persist import model_file_problem, read_model_header

        path = self.args.model
        prog = self.prog
        prog.step(f"loading model {path} (in the background)")
        header = read_model_file(read_model_header, path)
        problem = model_file_problem(header, path=path)
        if problem:
            raise CLIError(f"{path}: {problem}.")
        return self

    def start(self):
        """Start loading (best when the caller's next stage releases the GIL)."""
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(
            target=self._load, name="sklearn-mls load model", daemon=True
        )
        self._thread.start()

    def _load(self):
        try:
            self._result = _load(self.args.model)
        except BaseException as exc:  # noqa: BLE001 - re-raised by get()
            self._error = exc
        self._t1 = time.perf_counter()

    def get(self):
        """The loaded model (waits for the thread)."""
        t = time.perf_counter()
        if self._thread is None:
            self.start()
        self._thread.join()
        if self._error is not None:
            raise self._error
        model, header = self._result
        _set_n_jobs(model, self.args.n_jobs)
        self.unit = (header.get("metadata") or {}).get("unit")
        waited = max(self._t1 - t, 0.0)
        self.prog.say(
            f"      model loaded in {self._t1 - self._t0:.1f} s ({waited:.1f} s "
            f"waited for){_describe(header)}"
        )
        return model

    def __exit__(self, *exc):
        if self._thread is not None:
            self._thread.join()
        return False


def _run_folder(args):
    """``predict OBJECTS/ -o predictions.csv``: one row per object file."""
    from .._open_set import classify_segments

    out = Path(args.output)
    if out.suffix.lower() != ".csv":
        raise CLIError(
            f"-o {out}: a folder INPUT gives a .csv (file,class,probability,rule)"
        )
    given = scan_options_given(args)
    if given:
        raise CLIError(
            f"{' '.join(given)}: for a scan INPUT only; a folder INPUT is "
            "classified file by file and writes -o only"
        )
    prog = Progress(3, args.quiet)
    root = Path(args.scan)
    with output_files({"-o": out}, {"INPUT": root, "--model": args.model}) as tmp:
        model, _ = _load_step(args, prog)
        prog.step(f"reading the object files in {root}")
        X, _, filenames, _ = read_object_folder(
            root, args, prog, label_from=lambda path: ""
        )
        if len(X) == 0:
            raise CLIError(f"{root}: no object files found")
        prog.done(f": {len(X)} objects, {X.n_points:,} points")
        prog.step(f"classifying {len(X)} objects")
        labels, probs, rules = classify_segments(
            model, X, min_probability=args.min_probability
        )
        # lexical, not resolved: a file in the folder may be a link to
        # a file elsewhere, and its row names it where the user put it
        files = [Path(os.path.relpath(f, root)) for f in filenames]
        with open(
            tmp["-o"], "w", newline="", encoding="utf-8", errors="surrogateescape"
        ) as fh:
            w = csv.writer(fh)
            w.writerow(("file", "class", "probability", "rule"))
            for f, c, pr, r in zip(files, labels, probs, rules):
                w.writerow([f.as_posix(), c, "" if np.isnan(pr) else f"{pr:.4f}", r])
        prog.done()
    classes, counts = np.unique(labels, return_counts=True)
    print(
        f"{root}: {len(X)} objects ("
        + ", ".join(f"{c} {n}" for c, n in zip(classes, counts))
        + f") in {prog.elapsed:.1f} s -> {out}"
    )
    return 0


def _run_memory(args, loading, paths, prog):
    """``predict`` in memory (the model from ``loading``, a
    :class:`_BackgroundModel`); writes the temporaries ``paths[2:]``."""
    from .._segments import SegmentArray
    from ..datasets import carried_dimensions, point_class_indices, write_las

    out, csv_path, tmp_out, tmp_csv = paths
    prog.step(f"reading and segmenting {args.scan}")
    # the reading, the ground filter and the components release the GIL
    # (file reads, large array copies, compiled kernels): the model loads
    # meanwhile, once the modules both threads import are imported here
    from .. import _scene  # noqa: F401

    loading.start()
    scan = read_scan(args.scan)
    unit = resolve_unit(args.unit, scan.header)
    # metres; a scan in metres is used as it is (x * 1.0 is x: no copy)
    xyz_m = scan.points if unit == 1.0 else scan.points * unit
    segments, index, ground, _, preset = segment_scan(args, xyz_m, prog, args.n_jobs)
    prog.done(
        f": {len(scan.points):,} points (unit {unit:g} m), {int(ground.sum()):,} "
        f"ground, {len(segments)} segments"
    )

    model = loading.get()
    if args.n_jobs is None:
        _feature_threads(model)
    # after the model: its loading thread has imported this module already
    from .._open_set import classify_segments

    prog.step(f"classifying {len(segments)} segments")
    labels, probs, rules = classify_segments(
        model,
        SegmentArray(segments.points, segments.offsets),
        min_probability=args.min_probability,
    )
    prog.done()

    prog.step(f"writing {out} and {csv_path}")
    names, per_point = point_class_indices(ground, index, labels)
    # every input dimension, in the input's point format (see write_las like=)
    attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}
    write_las(
        tmp_out,
        scan.points,
        classification=per_point,
        class_names=names,
        segment_id=index,
        attributes=attrs,
        like=scan.header,
    )
    centroid, size = segment_geometry(segments)
    write_objects_csv(
        tmp_csv, labels, probs, rules, centroid, size, segments.lengths, unit
    )
    prog.done()
    return labels, len(scan.points), int(ground.sum()), preset, unit


def _report(
    args, out, csv_path, prog, labels, n_points, n_ground, preset, unit, trained_unit
):
    classes, counts = np.unique(labels, return_counts=True)
    n_segments = len(labels)
    summary = {
        "scan": str(args.scan),
        "model": str(args.model),
        "points": int(n_points),
        "ground_points": int(n_ground),
        "segments": int(n_segments),
        "segmentation_preset": preset,
        "unit": unit,
        "classes": {str(c): int(n) for c, n in zip(classes, counts)},
    }
    if trained_unit is not None:
        summary["model_unit"] = trained_unit
    if not args.quiet:
        prog.say(json.dumps(summary))
    print(
        f"{Path(args.scan).name}: {n_segments} objects ("
        + (", ".join(f"{c} {n}" for c, n in zip(classes, counts)) or "none")
        + f") in {prog.elapsed:.1f} s -> {out}, {csv_path}"
    )
    if not n_segments:
        print(
            "no segment found: every point is ground or unclassified; try "
            "--preset or --max-distance / --min-points",
        )
        return 1
    return 0


def _run_streamed(args, loading, paths, prog):
    """``predict`` out of core (:func:`~sklearn_mls._scene_predict.predict_las`,
    bounded memory, on a dask cluster with ``--scheduler``) into the
    temporaries ``paths[2:]``, the model from ``loading`` (a
    :class:`_BackgroundModel`, loaded while the scan is labelled). The same
    outputs as the in-memory run; nothing is written where the scan is
    read."""
    from .._scene_predict import predict_into
    from ..utils._atomic import OutputGroup

    out, csv_path, tmp_out, tmp_csv = paths
    header = scan_header(args.scan)
    unit = resolve_unit(args.unit, header)
    density = header_density(header, unit)
    scene, preset = build_scene_segmenter(
        args, None, n_jobs=args.n_jobs, verbose=prog.verbose, density=density
    )
    # the estimators were built for metres; here they read the file's units
    ground_filter, segmenter = scene.ground_filter, scene.segmenter
    segmenter.set_params(unit=unit)
    if not isinstance(ground_filter, str):
        ground_filter.set_params(unit=unit)
    where = f" on {args.scheduler}" if args.scheduler else ""
    prog.step(
        f"segmenting and classifying {args.scan} out of core{where} (preset {preset!r})"
    )
    with OutputGroup() as work_group:
        work = work_group.scratch(Path(tmp_out).parent)
        loading.start()
        get_model = loading.get
        if args.n_jobs is None and not args.scheduler:  # here, on every core

            def get_model():
                model = loading.get()
                _feature_threads(model)
                return model

        try:
            res = predict_into(
                args.scan, tmp_out, get_model, ground_filter, segmenter, work,
                unit=unit, min_probability=args.min_probability,
                chunk_size=args.chunk_size, bucket_size=args.bucket_size,
                scheduler=args.scheduler, verbose=prog.verbose,
            )  # fmt: skip
        except (ImportError, ValueError, OSError) as exc:
            failed = out_of_core_error(exc, args.scheduler, "prediction failed: ")
            raise failed from None
    labels = res["labels"]
    prog.done(
        f": {res['points']:,} points (unit {unit:g} m), "
        f"{res['ground_points']:,} ground, {len(labels)} segments"
    )
    prog.step(f"writing {csv_path}")
    write_objects_csv(
        tmp_csv, labels, res["probability"], res["rule"], res["centroid"],
        res["size"], res["n_points"], unit,
    )  # fmt: skip
    prog.done()
    return labels, res["points"], res["ground_points"], preset, unit
