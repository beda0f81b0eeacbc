"""``sklearn-mls simulate``: write simulated scans and labelled objects as files.

``simulate scene -o street.laz`` writes a classified street scan (per-point
class and ``segment_id`` = object instance), ``simulate objects -o objects/``
a folder of labelled object files (one sub-folder per class, including the
background-clutter class ``other`` unless ``--no-clutter``), so the whole
command-line workflow (train, segment, predict, evaluate) can be tried
without data of one's own.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import CLIError
from ._common import Progress, add_common_args, add_file_command
from ._files import check_output_args, output_files, replaceable_folder


def add_parser(sub):
    p = add_file_command(
        sub,
        "simulate",
        help="write a simulated street scan (LAS/LAZ) or labelled object files",
        description=(
            "Simulate a mobile-lidar street scan or labelled street objects with "
            "the built-in ray-casting scanner and write them as files: 'scene' "
            "writes a LAS/LAZ scan with a class per point and the object "
            "instance as the segment_id dimension; 'objects' writes one file per "
            "object into a sub-folder per class (the layout 'train' reads)."
        ),
    )
    p.add_argument("what", choices=("scene", "objects"), help="what to simulate")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="scene: a .las/.laz file; objects: a folder (replaced whole)",
    )
    p.add_argument(
        "--sensor",
        default=None,
        help="sensor profile: lynx (mobile mapper) or hdl64e (spinning); default "
        "lynx for a scene, hdl64e for objects",
    )
    p.add_argument("--length", type=float, default=100.0, help="scene length in metres")
    p.add_argument(
        "--n-per-class",
        type=int,
        default=120,
        help="objects per class (default 120: a default model trained on "
        "simulated HDL-64E objects scored a per-point vehicle F1 of 0.80 on a "
        "real SemanticKITTI frame with 20 per class and 0.92 with 120, mean "
        "of 5 seeds; 200 and 300 did no better)",
    )
    p.add_argument(
        "--classes",
        default=None,
        help="comma-separated object classes (default: all; see sklearn_mls.datasets"
        ".CLASSES)",
    )
    p.add_argument(
        "--no-clutter",
        dest="clutter",
        action="store_false",
        help="no background clutter: without it 'objects' writes no 'other' class "
        "folder (fences, walls, hedges, bins, benches, bikes, shelters, cut-off "
        "pieces) and 'scene' has no points labelled 'other'",
    )
    p.add_argument(
        "--n-other",
        type=int,
        default=None,
        metavar="N",
        help="objects of the clutter class 'other' (default: 5 x --n-per-class: "
        "real scans are mostly things of no trained class, and a model trained "
        "with more clutter called fewer of them vehicles on a real HDL-64E "
        "frame); only when --classes is not given or names 'other'",
    )
    p.add_argument(
        "--format",
        dest="file_format",
        choices=("xyz", "csv", "npy", "las"),
        default="xyz",
        help="object file format",
    )
    add_common_args(p, n_jobs=False)
    p.set_defaults(func=run)
    p.set_defaults(
        mode_defaults={d: p.get_default(d) for m in _MODE_ONLY.values() for d in m}
    )
    return p


#: the options one mode uses and the other would ignore (``dest -> option``)
_MODE_ONLY = {
    "scene": {"length": "--length"},
    "objects": {
        "n_per_class": "--n-per-class",
        "classes": "--classes",
        "n_other": "--n-other",
        "file_format": "--format",
    },
}


def _refuse_other_mode(args):
    other = "objects" if args.what == "scene" else "scene"
    defaults = getattr(args, "mode_defaults", {})
    given = [
        opt
        for d, opt in _MODE_ONLY[other].items()
        if d in defaults and getattr(args, d) != defaults[d]
    ]
    if given:
        raise CLIError(f"{' '.join(given)}: for 'simulate {other}' only")


def _simulate(make, args, *params, **kwargs):
    """``make(*params, **kwargs)`` with the ``--random-state`` and ``--clutter``
    of ``args``; a parameter the simulator refuses is a :class:`CLIError`."""
    try:
        return make(
            *params, random_state=args.random_state, clutter=args.clutter, **kwargs
        )
    except (ValueError, TypeError) as exc:
        raise CLIError(str(exc)) from None


def _scene(args, progress):
    from ..datasets import make_street_scene, write_las

    out = Path(args.output)
    if out.suffix.lower() not in (".las", ".laz"):
        raise CLIError(f"a scene is written as .las or .laz, got {out.name!r}")
    check_output_args({"-o": out})
    progress.step(f"simulating a {args.length:g} m street ({args.sensor or 'lynx'})")
    scene = _simulate(
        make_street_scene, args, length=args.length, sensor=args.sensor or "lynx"
    )
    n_objects = len(scene.objects["label"])  # a DataFrame, or a dict of columns
    progress.done(f": {len(scene.points):,} points, {n_objects} objects")
    progress.step(f"writing {out}")
    with output_files({"-o": out}) as tmp:
        labels = np.asarray(scene.labels, dtype=str)
        pulses = {
            "intensity": np.rint(scene.intensity).astype(np.uint16),
            "gps_time": scene.time,  # seconds of the drive
        }
        write_las(tmp["-o"], scene.points, labels, scene.instance, attributes=pulses)
    progress.done()
    print(f"{out}: {len(scene.points):,} points, {n_objects} objects")


def _objects(args, progress):
    from ..datasets import CLASSES, OTHER, make_street_objects, write_las, write_xyz

    out = Path(args.output)
    classes = (
        None if args.classes is None else [c.strip() for c in args.classes.split(",")]
    )
    sensor = args.sensor or "hdl64e"
    if classes is not None and OTHER in classes and not args.clutter:
        raise CLIError(
            f"--classes {OTHER}: the background clutter is drawn only without "
            "--no-clutter"
        )
    if classes is None:
        classes = list(CLASSES) + ([OTHER] if args.clutter else [])
    counts = {c: args.n_per_class for c in classes}
    if OTHER in counts:
        counts[OTHER] = 5 * args.n_per_class if args.n_other is None else args.n_other
    elif args.n_other is not None:
        raise CLIError(
            f"--n-other: the classes ({', '.join(classes)}) have no {OTHER!r}"
            + ("" if args.clutter else " (--no-clutter leaves it out)")
        )
    check_output_args({"-o": out}, folders=("-o",))
    replaceable_folder(out, "-o", _is_object_folder)
    progress.step(f"simulating {args.n_per_class} objects per class ({sensor})")
    X, y = _simulate(make_street_objects, args, counts, sensor=sensor)
    progress.done(f": {len(X)} objects, {X.n_points:,} points")
    progress.step(f"writing {args.file_format} files under {out}/")
    counts = {}
    with output_files({"-o": out}, folders=("-o",)) as tmp:
        replaceable_folder(out, "-o", _is_object_folder)
        for points, label in zip(X, y):
            k = counts.get(label, 0)
            counts[label] = k + 1
            folder = tmp["-o"] / str(label)
            folder.mkdir(exist_ok=True)
            path = folder / f"{label}_{k:04d}.{args.file_format}"
            if args.file_format == "npy":
                np.save(path, points)
            elif args.file_format == "las":
                write_las(path, points)
            else:
                sep = "," if args.file_format == "csv" else " "
                write_xyz(path, points, delimiter=sep)
    progress.done()
    print(f"{out}/: {len(X)} objects in {len(counts)} class folders")


def _is_object_folder(entry):
    """Whether ``entry`` is a class folder of an earlier ``simulate objects``."""
    name = re.compile(rf"^{re.escape(entry.name)}_\d{{4}}\.(xyz|csv|npy|las)$")
    return entry.is_dir() and all(name.match(e.name) for e in entry.iterdir())


def run(args):
    _refuse_other_mode(args)
    progress = Progress(2, quiet=args.quiet)
    if args.n_per_class < 1:
        raise CLIError("--n-per-class must be at least 1")
    if args.n_other is not None and args.n_other < 0:
        raise CLIError("--n-other must be at least 0")
    if args.what == "scene":
        _scene(args, progress)
    else:
        _objects(args, progress)
    return 0
