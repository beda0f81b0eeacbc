"""Shared pieces of the ``train``, ``predict`` and ``evaluate`` subcommands.

Argument groups (``--n-jobs``, ``--random-state``, segmentation, features),
progress lines, safe output files (checked against the inputs, written to
temporaries, moved into place together), scan reading with the coordinate
unit, labelled training data from a folder of object files or from a
classified LAS/LAZ scan, and the model pipelines the command line builds.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

from ..pipeline import CLASSIFIERS, FEATURES
from . import CLIError
from ._files import laz_codec, regular_input

__all__ = [
    "EXIT_CODES",
    "HelpFormatter",
    "FEATURES",
    "CLASSIFIERS",
    "Progress",
    "add_common_args",
    "add_file_command",
    "add_model_args",
    "add_segmentation_args",
    "build_model",
    "build_transfer_model",
    "build_scene_segmenter",
    "load_labelled",
    "read_scan",
]

#: The ``--help`` epilog of every subcommand that reads or writes files.
EXIT_CODES = """exit codes:
  0    success
  1    the command ran but found nothing to do or report (e.g. no segment
       in the scan, a model file that cannot be loaded here)
  2    a user error: bad arguments, a missing, unreadable or damaged input
       file, a model file saved with incompatible versions, of the old
       pickle format or naming a type that is not allowed, an output that
       is an input, an output that cannot be written (full disk, no
       permission); the message says which file and what to do
  130  interrupted (Ctrl-C)

Outputs never replace inputs: an output path that is an input file (same
file or same path), lies inside an input folder, or repeats another output
is refused (exit 2) before any work. Each output is written to a hidden
temporary beside it (.NAME.mls-partial-...) and moved into place only when
all the command's outputs are complete, so a failed, full-disk or killed run
leaves earlier outputs as they were; the next run removes the temporaries a
killed run left. Missing output folders are created first.

Model files hold no code: loading one builds only sklearn_mls and
scikit-learn classes and NumPy/SciPy arrays, and reads network weights as
plain tensors. Old pickle model files are refused; 'sklearn-mls convert OLD
-o NEW --trust-pickle' rewrites one whose source you trust."""


class HelpFormatter(argparse.HelpFormatter):
    """Wrap the description, keep the exit-code epilog as written."""

    def _fill_text(self, text, width, indent):
        if text.startswith("exit codes:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def add_file_command(sub, name, *, help, description):
    """The parser of a subcommand that reads or writes files.

    Every such subcommand ends its ``--help`` with :data:`EXIT_CODES`, kept as
    written by :class:`HelpFormatter`.
    """
    return sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=EXIT_CODES,
        formatter_class=HelpFormatter,
    )


#: LAS classes never used as object labels (ASPRS codes and names).


# --------------------------------------------------------------- arguments
def add_common_args(p, *, n_jobs=True, random_state=True):
    """``--n-jobs``, ``--random-state`` and ``-q/--quiet``."""
    if n_jobs:
        p.add_argument(
            "--n-jobs",
            type=n_jobs_arg,
            default=None,
            metavar="N",
            help="parallel jobs or threads (-1 = all cores); default: each stage's "
            "own (predict: the feature steps on every core)",
        )
    if random_state:
        p.add_argument(
            "--random-state",
            type=int,
            default=0,
            metavar="SEED",
            help="seed of every random step (default 0): equal seeds, equal results",
        )
    p.add_argument(
        "-q", "--quiet", action="store_true", help="no progress output on stderr"
    )


def add_unit_arg(p, *, objects=False):
    """``--unit`` (and with ``objects``, ``--up-axis`` of object folders)."""
    p.add_argument(
        "--unit",
        default="auto",
        metavar="{auto,NUMBER}",
        help=(
            "metres per coordinate unit of the input (0.3048 for feet); 'auto' "
            "reads it from a LAS file's CRS (1 when it has none)"
            + (
                ", and for an object folder recognises the LiDARNet CSV layout "
                "(0.2 m per unit), else 1"
                if objects
                else ""
            )
            + ". Features and segmentation work in metres."
        ),
    )
    if objects:
        p.add_argument(
            "--up-axis",
            choices=("auto", "x", "y", "z"),
            default="auto",
            help=(
                "vertical axis of the object files (rotated to z); 'auto': y for "
                "the LiDARNet CSV layout, else z. LAS/LAZ scans are z up"
            ),
        )


#: the ``dest`` of the options of :func:`add_segmentation_args` (scan input
#: only; each option is ``--`` + its dest with ``-`` for ``_``)
SEGMENTATION_OPTIONS = (
    "preset",
    "max_distance",
    "min_points",
    "max_extent",
    "cell_size",
    "max_window",
    "ground_threshold",
    "no_ground",
)


def scan_options_given(args):
    """The scan-only options of ``args`` changed from their defaults (the
    parser's ``scan_only`` default: ``{dest: default}``), as typed."""
    options = getattr(args, "scan_only", {})
    return [
        "--" + d.replace("_", "-")
        for d, default in options.items()
        if getattr(args, d, default) != default
    ]


def refuse_scan_options_for_folders(args, inputs):
    """Refuse the scan-only options when every input (``{name: path}``,
    ``None`` entries skipped) is a folder of object files: none would use
    them."""
    given = scan_options_given(args)
    paths = [Path(v) for v in inputs.values() if v is not None]
    if given and paths and all(p.is_dir() for p in paths):
        raise CLIError(
            f"{' '.join(given)}: for scan input only; every input here is a "
            "folder of object files, already cut into objects"
        )


def add_segmentation_args(p):
    """Scene segmentation options (metres), as in ``sklearn-mls segment``."""
    from .._scene_presets import AIRBORNE_DENSITY

    g = p.add_argument_group(
        "scene segmentation (metres; LAS/LAZ input)",
        "ground filter then connected components; 'auto' picks the 'mobile' "
        "preset for dense scans and 'airborne' below "
        f"{AIRBORNE_DENSITY:g} points per square metre",
    )
    g.add_argument("--preset", choices=("auto", "mobile", "airborne"), default="auto")
    g.add_argument("--max-distance", type=float, default=None, help="link distance")
    g.add_argument("--min-points", type=int, default=None, help="smallest segment")
    g.add_argument(
        "--max-extent",
        type=float,
        default=None,
        help="widest segment kept, metres (default: the preset's, 30 mobile, 60 "
        "airborne; 0: all)",
    )
    g.add_argument("--cell-size", type=float, default=0.5, help="ground raster cell")
    g.add_argument(
        "--max-window", type=float, default=16.0, help="largest ground opening radius"
    )
    g.add_argument(
        "--ground-threshold", type=float, default=0.2, help="ground height tolerance"
    )
    g.add_argument(
        "--no-ground", action="store_true", help="the scan has no ground points"
    )


STREAM_ABOVE = 30_000_000  # --stream auto: out of core above this many points
# predict in memory peaks at about 0.55 GiB + 0.14 GiB per million points
# (1.9 GiB at 10 M, 4.6 GiB at 30 M); out of core under 1 GiB at any size
# (benchmarks/bench_predict.py)
PREDICT_STREAM_ABOVE = 5_000_000


def _bucket_size(text):
    """``--bucket-size``: a finite number of metres, not too fine."""
    from .._scene_stream import MIN_BUCKET_SIZE

    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value >= MIN_BUCKET_SIZE):
        raise argparse.ArgumentTypeError(
            f"must be a finite number >= {MIN_BUCKET_SIZE} (metres), got {text!r}"
        )
    return value


def n_jobs_arg(text):
    """``--n-jobs``: a number of jobs >= 1, or -1 (and below) for all cores
    (joblib's rule; 0 means nothing)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value == 0:
        raise argparse.ArgumentTypeError(
            f"must be an integer >= 1, or -1 for all cores, got {text!r}"
        )
    return value


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def add_stream_args(p, above=STREAM_ABOVE):
    """``--stream``, ``--chunk-size`` and ``--bucket-size`` (out-of-core
    scans); ``--stream auto`` streams scans of more than ``above`` points."""
    p.add_argument(
        "--stream",
        choices=("auto", "on", "off"),
        default="auto",
        help=(
            "process the scan out of core, a few tiles in memory at a time, with "
            f"the same results as in memory; auto: above {above:,} points"
        ),
    )
    p.set_defaults(stream_above=above)
    p.add_argument(
        "--chunk-size", type=int, default=2_000_000, help="points read at a time"
    )
    p.add_argument(
        "--bucket-size",
        type=_bucket_size,
        default=50.0,
        help="edge of the on-disk buckets (metres) when streaming",
    )


def _address(text):
    """``--scheduler``: an address (an empty one would run in one process)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("needs an address, e.g. tcp://host:8786")
    return text


def add_scheduler_arg(p):
    """``--scheduler ADDRESS``: the out-of-core path on a dask cluster."""
    p.add_argument(
        "--scheduler",
        type=_address,
        default=None,
        metavar="ADDRESS",
        help=(
            "run the out-of-core path (implies --stream on) on the dask.distributed "
            "cluster at ADDRESS (e.g. tcp://host:8786); its workers must see the "
            "scan, the output folder and this package; the same outputs as one "
            "process"
        ),
    )


def out_of_core_error(exc, scheduler, prefix=""):
    """The :class:`CLIError` of a failed out-of-core run: ``exc`` (an
    ``ImportError`` for ``--scheduler`` without dask.distributed, a
    ``ValueError`` or ``OSError`` otherwise), with what a cluster's workers
    must see when an ``OSError`` came from one."""
    hint = ""
    if scheduler and isinstance(exc, OSError):
        hint = (
            f" (the workers of {scheduler} must reach it and see the scan and "
            "the output folder at the same paths)"
        )
    return CLIError(f"{'' if isinstance(exc, ImportError) else prefix}{exc}{hint}")


def scan_header(path):
    """The header of a LAS/LAZ scan; user errors become :class:`CLIError`."""
    from ..datasets._io import las_header

    path = regular_input(path)
    if path.suffix.lower() not in (".las", ".laz"):
        raise CLIError(f"{path}: expected a .las or .laz file")
    if not path.exists():
        raise CLIError(f"no such scan: {path}")
    laz_codec(path)
    try:
        return las_header(path)
    except FileNotFoundError:
        raise CLIError(f"no such scan: {path}") from None
    except (ValueError, OSError) as exc:
        raise CLIError(str(exc)) from None


def read_model_file(reader, path):
    """``reader(path)`` (``load_model``, ``read_model_header``), a missing or
    unreadable file, or one that is no loadable model file, raised as
    :class:`CLIError`."""
    from .._persist import ModelFileError

    if regular_input(path).is_dir():
        raise CLIError(f"{path} is a folder; name a model file (e.g. model.mls)")
    try:
        return reader(path)
    except FileNotFoundError:
        raise CLIError(f"no such model file: {path}") from None
    except (ModelFileError, OSError) as exc:
        raise CLIError(str(exc)) from None


def use_stream(args):
    """Whether ``--stream`` (``auto``: by the header's point count, on with
    ``--scheduler``) is on."""
    las = Path(args.scan).suffix.lower() in (".las", ".laz")
    scheduler = getattr(args, "scheduler", None)
    if not las and (scheduler or args.stream == "on"):
        raise CLIError(
            f"{args.scan}: the out-of-core path (--stream on, --scheduler) "
            "reads LAS/LAZ only; use --stream off or convert the scan"
        )
    if scheduler:
        if args.stream == "off":
            raise CLIError("--scheduler runs the out-of-core path: drop --stream off")
        return True
    if args.stream != "auto":
        return args.stream == "on"
    if not las:  # the other formats are single frames: in memory
        return False
    above = getattr(args, "stream_above", STREAM_ABOVE)
    return scan_header(args.scan)["point_count"] > above


def add_model_args(p):
    g = p.add_argument_group("model")
    g.add_argument(
        "--no-open-set",
        dest="open_set",
        action="store_false",
        help=(
            "force every object into a trained class (default: objects far "
            "from every training object in feature space, or whose top class "
            "probability is below 0.25, get 'unknown')"
        ),
    )
    g.add_argument(
        "--features",
        choices=FEATURES,
        default="auto",
        help=(
            "auto (default): SegmentFeatures, its global shape and surface "
            "parts (within 0.01 of the best set on real mobile lidar, and the "
            "best from simulated objects to real street frames); "
            "pfh: the thesis' Chapter 3 path, PFH k=6 + bag of features; shape: "
            "global shape features only; voxnet: occupancy grids + VoxNet "
            "features (torch)"
        ),
    )
    g.add_argument(
        "--classifier",
        choices=CLASSIFIERS,
        default="auto",
        help=(
            "auto (default): random forest of 300 trees (the measured best); "
            "rf: random forest of 200 trees; et: extra trees; svm: RBF SVM; "
            "two-step: the two-step hierarchical classifier"
        ),
    )
    g.add_argument(
        "--n-words", type=int, default=50, help="bag-of-features vocabulary (pfh)"
    )
    g.add_argument(
        "--groups",
        default=None,
        metavar="NAME=A,B[;NAME2=C,D]",
        help="class groups of the two-step classifier; default: learnt",
    )
    g.add_argument(
        "--epochs", type=_positive_int, default=8, help="VoxNet epochs (voxnet)"
    )
    g.add_argument(
        "--device",
        default="cpu",
        help="torch device of VoxNet (voxnet): cpu (default) or cuda",
    )


def add_training_args(p):
    """Options of the commands that fit a model on labelled objects (``train``,
    ``evaluate``): the labels of an object folder, the purity of a classified
    scan's segments, unit and up axis, model, segmentation, common."""
    p.add_argument(
        "--labels",
        default=None,
        metavar="MAP.csv",
        help="CSV of file,label rows (file relative to DATA); folder input only",
    )
    p.add_argument(
        "--min-purity",
        type=float,
        default=0.5,
        help="scan input: least share of a segment's points in its class (0.5)",
    )
    add_unit_arg(p, objects=True)
    add_model_args(p)
    add_segmentation_args(p)
    add_common_args(p)
    # what only a scan input uses: refused when every input is a folder
    dests = [*SEGMENTATION_OPTIONS, "min_purity"]
    p.set_defaults(scan_only={d: p.get_default(d) for d in dests})
    p.set_defaults(option_defaults={d: p.get_default(d) for d in _OPTION_FLAGS})


#: dest -> the option as typed, for the options some modes do not use
_OPTION_FLAGS = {
    "classifier": "--classifier",
    "groups": "--groups",
    "open_set": "--no-open-set",
}


def options_given(args, dests):
    """The options among ``dests`` given with another value than their
    default (as typed: ``--no-open-set``)."""
    defaults = getattr(args, "option_defaults", {})
    return [
        _OPTION_FLAGS[d]
        for d in dests
        if d in defaults and getattr(args, d, defaults[d]) != defaults[d]
    ]


def refuse_unused_options(args, transfer):
    """Refuse the model options that a run does not use: ``--groups`` without
    the two-step classifier; ``--classifier``, ``--groups`` and
    ``--no-open-set`` in a transfer run (its classifier is the transfer
    model's own: an open-set random forest under the chosen method)."""
    if transfer:
        given = options_given(args, ("classifier", "groups", "open_set"))
        if given:
            raise CLIError(
                f"{' '.join(given)}: not used in a transfer run (the transfer "
                "model has its own classifier: an open-set random forest)"
            )
    elif getattr(args, "classifier", None) != "two-step" and options_given(
        args, ("groups",)
    ):
        raise CLIError("--groups: for --classifier two-step only")


# ---------------------------------------------------------------- progress
class Progress:
    """``[k/n] step ...`` lines on stderr, with the time of each step."""

    def __init__(self, n_steps, quiet=False):
        self.n = n_steps
        self.k = 0
        self.quiet = quiet
        self.t0 = self.t = time.perf_counter()

    def step(self, text):
        self.k += 1
        self.t = time.perf_counter()
        self.say(f"[{self.k}/{self.n}] {text} ...")

    def done(self, extra=""):
        self.say(f"      done in {time.perf_counter() - self.t:.1f} s{extra}")

    def say(self, text):
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    @property
    def verbose(self):
        return 0 if self.quiet else 1

    @property
    def elapsed(self):
        return time.perf_counter() - self.t0


# ------------------------------------------------------------------- scans
def resolve_unit(unit, header=None):
    if unit in (None, "auto"):
        from ..datasets import linear_unit

        header = header or {}
        # a LAS header knows its unit (a WKT's, or its GeoTIFF keys')
        return header.get("unit") or linear_unit(header.get("crs"))
    try:
        value = float(unit)
    except ValueError:
        raise CLIError(f"--unit must be a number or 'auto', got {unit!r}.") from None
    if not (value > 0 and np.isfinite(value)):
        raise CLIError(f"--unit must be a finite number > 0, got {unit!r}.")
    return value


def read_scan(path):
    """Read a scan (:func:`~sklearn_mls.datasets.read_scan`: LAS/LAZ, KITTI
    ``.bin``, Argoverse 2 ``.feather``, XYZ text); user errors become
    :class:`CLIError`."""
    from ..datasets import read_scan as read_any

    path = regular_input(path)
    if not path.exists():
        raise CLIError(f"no such scan: {path}")
    laz_codec(path)
    try:
        scan = read_any(path)
    except ImportError as exc:  # a .feather sweep without pyarrow
        raise CLIError(f"{path}: {exc}") from None
    except (ValueError, OSError) as exc:
        raise CLIError(str(exc)) from None
    if len(scan.points) == 0:
        raise CLIError(f"{path}: the scan has no points")
    return scan


def header_density(header, unit):
    """Points per square metre of a LAS/LAZ scan over the bounding box of
    its header (coordinates in ``unit`` metres)."""
    span = (header["maxs"][:2] - header["mins"][:2]) * unit
    return header["point_count"] / max(float(span[0]) * float(span[1]), 1.0)


def build_scene_segmenter(args, xyz_m, n_jobs=None, verbose=0, density=None):
    """:func:`~sklearn_mls.make_scene_segmenter` from the segmentation
    arguments; ``density`` (points per square metre) replaces the one
    measured on ``xyz_m``. Returns the segmenter and the preset used."""
    from .._scene import make_scene_segmenter

    return make_scene_segmenter(
        getattr(args, "preset", "auto"),
        points=xyz_m,
        density=density,
        max_distance=getattr(args, "max_distance", None),
        min_points=getattr(args, "min_points", None),
        max_extent=getattr(args, "max_extent", None),
        cell_size=args.cell_size,
        max_window=args.max_window,
        ground_threshold=args.ground_threshold,
        ground=not getattr(args, "no_ground", False),
        n_jobs=n_jobs,
        verbose=verbose,
    )


def segment_scan(args, xyz_m, progress, n_jobs=None):
    """Segment a scan (metres); returns segments, per-point index, ground mask."""
    from .._scene import scan_density

    density = scan_density(xyz_m)  # measured once: for the preset and the message
    scene, preset = build_scene_segmenter(args, xyz_m, n_jobs=n_jobs, density=density)
    why = ""
    if getattr(args, "preset", "auto") == "auto":
        why = f" (picked for {density:.3g} points per square metre)"
    progress.say(
        f"      preset {preset!r}{why}: link distance "
        f"{scene.segmenter.max_distance:g} m, min {scene.segmenter.min_points} points"
    )
    try:
        segments, index = scene.segment(xyz_m)
    except ValueError as exc:
        raise CLIError(f"segmentation failed: {_with_option(exc, args)}") from None
    return segments, index, scene.ground_, scene, preset


def _with_option(exc, args):
    """An estimator's parameter error prefixed with the option that set the
    parameter (``--min-points: The 'min_points' parameter of ...``)."""
    m = re.search(r"'(\w+)' parameter of", str(exc))
    if m and hasattr(args, m.group(1)):
        return f"--{m.group(1).replace('_', '-')}: {exc}"
    return str(exc)


# -------------------------------------------------------- labelled data
def _read_labels_csv(path):
    path = regular_input(path)
    if not path.is_file():
        raise CLIError(f"no such label map: {path}")
    return path


def read_object_folder(path, args, progress, label_from="parent"):
    """Segments (metres, z up) of a folder of object files.

    ``--up-axis`` and ``--unit`` of ``args`` (``auto``:
    :func:`~sklearn_mls.datasets.detect_object_frame`) set the frame.
    Returns ``X, y, filenames, info`` (``info`` JSON-able, for a model
    file's metadata).
    """
    from ..datasets import detect_object_frame, load_object_folder

    path = Path(path)
    up_axis = getattr(args, "up_axis", "auto")
    unit = getattr(args, "unit", "auto")
    unit = None if unit in (None, "auto") else resolve_unit(unit)
    layout = "generic"
    if up_axis in (None, "auto") or unit is None:
        try:
            frame = detect_object_frame(path, label_from=label_from)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        layout = frame.layout
        up_axis = frame.up_axis if up_axis in (None, "auto") else up_axis
        unit = frame.scale if unit is None else unit
    try:
        data = load_object_folder(
            path,
            label_from=label_from,
            up_axis=up_axis,
            scale=unit,
            verbose=progress.verbose,
        )
    except (ValueError, OSError) as exc:
        raise CLIError(f"{path}: {exc}") from None
    if layout != "generic":
        progress.say(f"      {layout} layout: {up_axis} up, {unit:g} m per unit")
    info = {
        "data": str(path),
        "data_kind": "object folder",
        "layout": layout,
        "unit": unit,
        "up_axis": up_axis,
    }
    return data.data, data.target, data.filenames, info


def load_labelled(path, args, progress, n_jobs=None):
    """Labelled segments (metres) from a folder of object files or a LAS/LAZ.

    Returns ``X, y, info`` where ``info`` is a JSON-able dict for the model
    file's metadata.
    """
    from .._segments import SegmentArray

    path = regular_input(path)
    if not path.exists():
        raise CLIError(f"no such file or folder: {path}")
    if not path.is_dir() and getattr(args, "labels", None):
        raise CLIError(
            f"--labels: for an object folder only ({path} is a scan: its "
            "points' classes label it)"
        )
    if path.is_dir():
        label_from = "parent"
        if getattr(args, "labels", None):
            label_from = _read_labels_csv(args.labels)
        X, y, _, info = read_object_folder(path, args, progress, label_from)
        if len(X) == 0:
            raise CLIError(
                f"{path}: no labelled object files found (expected one sub-folder "
                "per class, or --labels MAP.csv with file,label rows)"
            )
        return X, np.asarray(y).astype(str), info
    if getattr(args, "up_axis", "auto") not in (None, "auto", "z"):
        raise CLIError(
            f"--up-axis {args.up_axis}: applies to object folders only; LAS/LAZ "
            "scans are z up"
        )
    scan = read_scan(path)
    if "classification" not in scan.attributes:
        raise CLIError(f"{path}: the scan has no classification to learn from")
    unit = resolve_unit(getattr(args, "unit", "auto"), scan.header)
    xyz = scan.points * unit
    from ..datasets import ASPRS_CLASSES
    from ..datasets._las_classes import NON_OBJECT_CLASSES, segment_labels

    codes = np.asarray(scan.attributes["classification"]).astype(np.int64)
    names = {**ASPRS_CLASSES, **{int(k): str(v) for k, v in scan.class_names.items()}}
    present = np.unique(codes).tolist()
    if all(names.get(c, "").lower() in NON_OBJECT_CLASSES for c in present):
        raise CLIError(
            f"{path}: no object classes in the scan (only ground / unclassified "
            f"points: codes {present})"
        )
    segments, index, _, _, preset = segment_scan(args, xyz, progress, n_jobs)
    keep, y = segment_labels(
        codes, index, len(segments), names, getattr(args, "min_purity", 0.5)
    )
    if not len(keep):
        raise CLIError(
            f"{path}: none of the {len(segments)} segments is mostly one object "
            "class; check the scan's classes or the segmentation options"
        )
    X = segments[np.asarray(keep)]
    X = SegmentArray(X.points, X.offsets)
    info = {
        "data": str(path),
        "data_kind": "classified scan",
        "unit": unit,
        "segmentation_preset": preset,
        "n_segments_found": int(len(segments)),
    }
    return X, np.asarray(y).astype(str), info


def load_unlabelled(path, args, progress, n_jobs=None):
    """Unlabelled segments (metres): an object folder's files, or a scan's
    segments (ground filter + connected components, as ``predict`` cuts it)."""
    path = regular_input(path)
    if not path.exists():
        raise CLIError(f"no such file or folder: {path}")
    if path.is_dir():
        X, _, _, _ = read_object_folder(path, args, progress, lambda p: "")
        if len(X) == 0:
            raise CLIError(f"{path}: no object files found")
        return X
    scan = read_scan(path)
    unit = resolve_unit(getattr(args, "unit", "auto"), scan.header)
    segments, *_ = segment_scan(args, scan.points * unit, progress, n_jobs)
    if len(segments) == 0:
        raise CLIError(f"{path}: no segment found in the scan")
    return segments


# ------------------------------------------------------------------ models
def _parse_groups(text, classes):
    if not text:
        return None
    groups = {}
    for part in text.split(";"):
        if not part.strip():
            continue
        if "=" not in part:
            raise CLIError(f"--groups: expected NAME=A,B; got {part!r}")
        name, members = part.split("=", 1)
        members = [m.strip() for m in members.split(",") if m.strip()]
        unknown = sorted(set(members) - set(classes))
        if unknown:
            raise CLIError(
                f"--groups: {unknown} are not classes of the data ({sorted(classes)})"
            )
        name = name.strip()
        if not name or not members:
            raise CLIError(f"--groups: {part.strip()!r} needs a name and members")
        if name in groups:
            raise CLIError(f"--groups: the group {name!r} is given twice")
        groups[name] = members
    return groups


def build_transfer_model(args):
    """The model of :func:`sklearn_mls.pipeline.make_transfer_classifier`,
    from ``--method``, ``--features`` and the other model arguments."""
    from ..pipeline import make_transfer_classifier

    try:
        return make_transfer_classifier(
            args.method,
            args.features,
            random_state=args.random_state,
            n_jobs=args.n_jobs,
            n_words=getattr(args, "n_words", 50),
            epochs=getattr(args, "epochs", 8),
            device=getattr(args, "device", "cpu"),
        )
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def build_model(args, classes, *, final=None):
    """The model of :func:`sklearn_mls.pipeline.make_segment_classifier`.

    Built from the ``--features``, ``--classifier``, ``--n-words``,
    ``--groups``, ``--epochs``, ``--device`` and ``--random-state``
    arguments; ``final`` replaces the classifier.
    """
    from ..pipeline import make_segment_classifier

    classifier = getattr(args, "classifier", "auto")
    groups = None
    if classifier == "two-step":
        groups = _parse_groups(getattr(args, "groups", None), classes)
    try:
        return make_segment_classifier(
            args.features,
            classifier,
            random_state=args.random_state,
            n_jobs=args.n_jobs,
            n_words=getattr(args, "n_words", 50),
            groups=groups,
            epochs=getattr(args, "epochs", 8),
            device=getattr(args, "device", "cpu"),
            final_estimator=final,
            open_set=getattr(args, "open_set", True),
        )
    except ImportError as exc:  # pragma: no cover - torch is a requirement
        raise CLIError(f"--features {args.features} needs torch: {exc}") from None
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def class_counts_text(classes, counts):
    """``"car 12, tree 30"``: each class with its number of segments."""
    return ", ".join(f"{c} {n}" for c, n in zip(classes, counts))


def check_classes(y, min_per_class=1, what="training data"):
    classes, counts = np.unique(y, return_counts=True)
    if len(classes) < 2:
        raise CLIError(
            f"the {what} has {len(classes)} class ({', '.join(classes)}); at "
            "least 2 are needed"
        )
    few = [f"{c} ({n})" for c, n in zip(classes, counts) if n < min_per_class]
    if few:
        raise CLIError(
            f"the {what} has classes with fewer than {min_per_class} samples: "
            + ", ".join(few)
        )
    return classes, counts
