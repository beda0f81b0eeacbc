"""Loaders for collections of per-object point files.

Every loader follows scikit-learn's dataset convention: it returns a
:class:`~sklearn.utils.Bunch` with

- ``data``: a :class:`~sklearn_mls.SegmentArray` (one segment per object,
  ``x, y, z`` first, metres, z up where the loader knows the units),
- ``target``: ndarray of str, one class label per object,
- ``target_names``: the sorted distinct labels,
- ``filenames``: ndarray of str, the file of each object,
- ``DESCR``: a short description,

plus loader-specific fields; with ``return_X_y=True`` it returns
``(data, target)`` instead. Files that cannot be read raise
:class:`~sklearn_mls.datasets.PointCloudFileError` naming the file (or, with
``on_error="warn"``, are skipped with one warning that lists them).
"""

from __future__ import annotations

import csv
import os
import re
import warnings
from pathlib import Path

import numpy as np
from sklearn.utils import Bunch

from .._segments import SegmentArray
from ..utils._progress import progress
from ._io import PointCloudFileError, las_header, read_las, read_xyz
from ._las_layout import linear_unit
from ._sydney_format import read_sydney_bin

__all__ = [
    "LIDARNET_COLUMNS",
    "detect_object_frame",
    "get_data_home",
    "load_dales_objects",
    "load_lidarnet",
    "load_object_folder",
    "read_object_file",
]

DATA_HOME_ENV = "SKLEARN_MLS_DATA"
_TEXT_SUFFIXES = {".csv", ".txt", ".xyz", ".pts", ".asc"}
_SUFFIXES = _TEXT_SUFFIXES | {".npy", ".las", ".laz", ".bin"}
_DEFAULT_LABEL_RE = r"^(?P<label>.+?)(?:[._\-]?\d+)*$"


def get_data_home(data_home=None):
    """Folder where sklearn_mls keeps downloaded data sets.

    Parameters
    ----------
    data_home : str or path-like, default=None
        Explicit folder. ``None`` uses the ``SKLEARN_MLS_DATA`` environment
        variable, else ``~/sklearn_mls_data``.

    Returns
    -------
    path : str
        The folder (created if missing).

    Examples
    --------
    >>> import tempfile
    >>> from sklearn_mls.datasets import get_data_home
    >>> home = get_data_home(tempfile.mkdtemp())
    """
    if data_home is None:
        data_home = os.environ.get(DATA_HOME_ENV, os.path.join("~", "sklearn_mls_data"))
    data_home = os.path.expanduser(os.fspath(data_home))
    os.makedirs(data_home, exist_ok=True)
    return data_home


# ------------------------------------------------------------------ reading
def _natural_key(s):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", s)]


def _files_under(root, pattern="*"):
    """The files under ``root`` whose path matches ``pattern``, hidden files
    and folders left out, as ``root / relative`` paths.

    Linked folders are followed (``Path.rglob`` skips them before Python
    3.13, which would drop a class kept elsewhere without a word); a link
    back to a folder being walked (a cycle) is not. Broken links are
    yielded, so that the caller can name them.
    """
    root = Path(root)

    def walk(folder, ancestors):
        with os.scandir(folder) as entries:
            entries = sorted(entries, key=lambda e: e.name)
        for entry in entries:
            if entry.name.startswith("."):
                continue
            path = folder / entry.name
            if entry.is_dir():
                real = os.path.realpath(path)
                if real not in ancestors:
                    yield from walk(path, ancestors | {real})
            elif (entry.is_file() or entry.is_symlink()) and path.relative_to(
                root
            ).match(pattern):
                yield path  # a broken link too: the caller says it is broken

    yield from walk(root, frozenset({os.path.realpath(root)}))


def _npy(path):
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic != b"\x93NUMPY":
        # np.load would take it for a pickle and advise allow_pickle
        raise PointCloudFileError(path, "not a .npy array (no NumPy header)")
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any failure names the file
        if isinstance(exc, (MemoryError, FileNotFoundError, PermissionError)):
            raise
        raise PointCloudFileError(path, f"not a readable .npy array ({exc})") from exc
    if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "iuf":
        raise PointCloudFileError(
            path, f"needs a numeric (n_points, >=3) array, got {arr.dtype} {arr.shape}"
        )
    arr = arr.astype(np.float64, copy=False)
    names = ["x", "y", "z"] + [f"c{i}" for i in range(3, arr.shape[1])]
    return Bunch(
        points=np.ascontiguousarray(arr[:, :3]),
        attributes={n: arr[:, i] for i, n in enumerate(names) if i >= 3},
        filename=path,
    )


def _default_reader(path):
    suffix = Path(path).suffix.lower()
    if suffix in (".las", ".laz"):
        return read_las(path, attributes="all")
    if suffix == ".npy":
        return _npy(path)
    if suffix == ".bin":
        return read_sydney_bin(path)
    return read_xyz(path)


def read_object_file(path, attributes=(), reader=None):
    """Read one object file into an ``(n_points, 3 + len(attributes))`` array.

    Parameters
    ----------
    path : str or path-like
        CSV/TXT/XYZ/PTS text, NPY, LAS/LAZ or Sydney ``.bin`` file (by suffix).
    attributes : sequence of str, default=()
        Attribute columns to append after ``x, y, z`` (text header names,
        LAS dimensions, ``c3, c4, ...`` for unnamed columns).
    reader : callable, default=None
        ``reader(path)`` returning an ``(n, >=3)`` array or a Bunch with
        ``points`` and ``attributes``; overrides the suffix dispatch.

    Returns
    -------
    points : ndarray of float64, shape (n_points, 3 + len(attributes))

    Raises
    ------
    PointCloudFileError
        The file is unreadable, empty, has non-finite coordinates or lacks a
        requested attribute.
    """
    path = os.fspath(path)
    attributes = [str(a) for a in attributes]
    try:
        out = (reader or _default_reader)(path)
    except (PointCloudFileError, FileNotFoundError, MemoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - a user reader's failure names the file
        raise PointCloudFileError(
            path, f"reader failed ({type(exc).__name__}: {exc})"
        ) from exc
    if isinstance(out, dict) and "points" in out:
        pts = np.asarray(out["points"], dtype=np.float64)
        attrs = out.get("attributes", {}) or {}
    else:
        arr = np.asarray(out)
        if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "iuf":
            raise PointCloudFileError(
                path, f"reader returned {arr.dtype} {arr.shape}, not (n_points, >=3)"
            )
        arr = arr.astype(np.float64, copy=False)
        pts = arr[:, :3]
        attrs = {f"c{i}": arr[:, i] for i in range(3, arr.shape[1])}
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PointCloudFileError(path, f"points must be (n, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        raise PointCloudFileError(path, "contains no points")
    if not np.all(np.isfinite(pts)):
        raise PointCloudFileError(path, "has non-finite coordinates")
    missing = [a for a in attributes if a not in attrs]
    if missing:
        raise PointCloudFileError(
            path, f"has no attribute {missing}; available: {sorted(attrs)}"
        )
    if not attributes:
        return np.ascontiguousarray(pts)
    cols = [pts] + [
        np.asarray(attrs[a], dtype=np.float64).reshape(-1, 1) for a in attributes
    ]
    return np.hstack(cols)


def _read_all(paths, attributes, reader, on_error, verbose, desc, transform=None):
    if on_error not in ("raise", "warn"):
        raise ValueError(f"on_error must be 'raise' or 'warn', got {on_error!r}.")
    arrays, keep, failed = [], [], []
    for i, p in enumerate(progress(paths, verbose=verbose, desc=desc, unit="file")):
        try:
            a = read_object_file(p, attributes, reader)
            if transform is not None:
                a = transform(a, p)
        except (PointCloudFileError, FileNotFoundError) as exc:
            if on_error == "raise":
                raise
            failed.append(f"{p}: {exc}")
            continue
        arrays.append(a)
        keep.append(i)
    if failed:
        warnings.warn(
            f"skipped {len(failed)} unreadable file(s):\n  " + "\n  ".join(failed),
            UserWarning,
            stacklevel=3,
        )
    return arrays, np.asarray(keep, dtype=np.int64)


def _result(arrays, labels, filenames, attributes, descr, return_X_y, **extra):
    columns = ("x", "y", "z", *attributes)
    data = SegmentArray.from_list(arrays, columns=columns, dtype=np.float64)
    target = np.asarray(labels, dtype=str)
    if return_X_y:
        return data, target
    return Bunch(
        data=data,
        target=target,
        target_names=np.unique(target),
        filenames=np.asarray(filenames, dtype=str),
        columns=columns,
        DESCR=descr,
        **extra,
    )


# ----------------------------------------------------------- label sources
def _read_mapping(mapping_file):
    mapping_file = os.fspath(mapping_file)
    try:
        with open(mapping_file, newline="", encoding="utf-8-sig") as fh:
            sample = fh.read(4096)
            fh.seek(0)
            try:
                dialect = csv.Sniffer().sniff(sample, delimiters=",;\t")
            except csv.Error:
                dialect = csv.excel
            rows = [
                r for r in csv.reader(fh, dialect) if r and any(c.strip() for c in r)
            ]
    except UnicodeDecodeError as exc:
        raise PointCloudFileError(mapping_file, "mapping file is not text") from exc
    if not rows:
        raise PointCloudFileError(mapping_file, "mapping file is empty")
    head = [c.strip().lower() for c in rows[0]]
    fi, li, start = 0, 1, 1
    file_keys = ("file", "filename", "path", "name", "object")
    label_keys = ("label", "class", "category", "target")
    if any(k in head for k in file_keys) and any(k in head for k in label_keys):
        fi = next(head.index(k) for k in file_keys if k in head)
        li = next(head.index(k) for k in label_keys if k in head)
        rows, start = rows[1:], 2
    mapping, row_of = {}, {}
    for n, r in enumerate(rows, start=start):
        if len(r) <= max(fi, li):
            raise PointCloudFileError(
                mapping_file, f"row {n} has {len(r)} fields, expected file,label"
            )
        key = r[fi].strip().replace("\\", "/")
        while key.startswith("./"):
            key = key[2:]
        label = r[li].strip()
        if not key or not label:
            what = "file" if not key else "label"
            raise PointCloudFileError(mapping_file, f"row {n} has an empty {what}")
        if key in mapping and mapping[key] != label:
            raise PointCloudFileError(
                mapping_file,
                f"row {n} labels {key!r} {label!r}, row {row_of[key]} "
                f"{mapping[key]!r}: one label per file",
            )
        mapping[key] = label
        row_of.setdefault(key, n)
    return mapping


def _label_fn(label_from, root, label_pattern):
    if callable(label_from):
        return label_from, None
    if isinstance(label_from, str) and label_from == "parent":
        return (lambda p: p.parent.name), None
    if isinstance(label_from, str) and label_from == "filename":
        rx = re.compile(label_pattern or _DEFAULT_LABEL_RE)

        def from_name(p):
            stem = p.name[: -len(p.suffix)] if p.suffix else p.name
            m = rx.search(stem)
            if m is None:
                raise PointCloudFileError(
                    p, f"file name does not match label_pattern {rx.pattern!r}"
                )
            if "label" in rx.groupindex:
                return m.group("label")
            return m.group(1) if rx.groups else m.group(0)

        return from_name, None
    if isinstance(label_from, dict):
        mapping = {str(k).replace("\\", "/"): str(v) for k, v in label_from.items()}
        source = None
    else:
        path = Path(label_from)
        if not path.is_absolute() and not path.exists():
            path = Path(root) / path
        if not path.is_file():
            raise ValueError(
                f"label_from must be 'parent', 'filename', a callable, a dict or "
                f"a mapping file (file,label); {os.fspath(label_from)!r} is none."
            )
        mapping = _read_mapping(path)
        source = path
    return mapping, source


def _mapped_files(mapping, candidates, rel, root, mapping_file):
    """The files a ``file -> label`` mapping lists, in natural order, with
    their labels (each key a path relative to ``root`` or a bare name)."""
    paths, labels = [], []
    by_rel = {rel[p]: p for p in candidates}
    listed = {}
    by_name = {}
    for p in candidates:
        by_name.setdefault(p.name, []).append(p)
    for key, lab in mapping.items():
        if key in by_rel:
            p = by_rel[key]
        elif key in by_name and len(by_name[key]) == 1:
            p = by_name[key][0]
        elif key in by_name:
            raise ValueError(
                f"mapping entry {key!r} matches several files: "
                f"{[rel[q] for q in by_name[key]]}; give its path relative "
                "to root."
            )
        else:
            where = f" (listed in {mapping_file})" if mapping_file else ""
            raise FileNotFoundError(
                f"No such object file {os.fspath(root / key)!r}{where}."
            )
        if p in listed:
            raise ValueError(
                f"mapping entries {listed[p]!r} and {key!r} are the same file "
                f"{rel[p]!r}; list each file once."
            )
        listed[p] = key
        paths.append(p)
        labels.append(lab)
    order = sorted(range(len(paths)), key=lambda i: _natural_key(rel[paths[i]]))
    return [paths[i] for i in order], [labels[i] for i in order]


def _labelled_files(label_fn, label_from, candidates, rel, root):
    """Every candidate file (but those directly in ``root`` when labels come
    from folder names), in natural order, with ``label_fn(path)``."""
    paths, labels = [], []
    for p in sorted(candidates, key=lambda q: _natural_key(rel[q])):
        if label_from == "parent" and p.parent == root:
            continue
        label = label_fn(p)
        if label is None:  # "" is allowed: an unlabelled folder's marker
            raise ValueError(
                f"label_from gave no label ({label!r}) for "
                f"{rel[p]!r}; return a class name for every file."
            )
        paths.append(p)
        labels.append(str(label))
    return paths, labels


def _check_found(root, pattern, paths, top, not_objects):
    """Name what a folder walk leaves out: broken links among the files to
    read (an error), object files lying directly in a folder whose labels
    come from sub-folder names and files without an object-file suffix (a
    warning, or the error when nothing is left to read)."""
    for p in paths:
        if not p.exists():
            raise FileNotFoundError(
                f"{os.fspath(p)!r} is a broken link (to {os.readlink(p)!r})."
            )
    where = os.fspath(root)
    if not paths and top:
        raise ValueError(
            f"the {len(top)} object files under {where!r} lie directly in it, "
            "but their labels come from the names of sub-folders (one per "
            "class): move them into class folders, or give the labels "
            "(label_from= a file,label mapping or 'filename'; on the command "
            "line --labels MAP.csv)."
        )
    if not paths:
        k = len(not_objects)
        suffix = f" ({k} other file{'s' if k != 1 else ''} there)" if k else ""
        raise ValueError(
            f"no object files matching {pattern!r} found under {where!r}{suffix}; "
            f"object files end in {' '.join(sorted(_SUFFIXES))}."
        )
    parts = []
    if top:
        parts.append(
            f"{len(top)} directly in it, where no sub-folder names their class "
            f"(e.g. {top[0].name!r})"
        )
    if not_objects:
        eg = ", ".join(repr(p.relative_to(root).as_posix()) for p in not_objects[:3])
        parts.append(
            f"{len(not_objects)} without an object-file suffix "
            f"({' '.join(sorted(_SUFFIXES))}; e.g. {eg})"
        )
    if parts:
        n = len(top) + len(not_objects)
        warnings.warn(
            f"{n} file{'s' if n > 1 else ''} under {where!r} not read: "
            + "; ".join(parts),
            UserWarning,
            stacklevel=3,
        )


def load_object_folder(
    root,
    pattern="*",
    *,
    label_from="parent",
    label_pattern=None,
    attributes=(),
    reader=None,
    on_error="raise",
    up_axis="z",
    scale=1.0,
    return_X_y=False,
    verbose=0,
):
    """Load a folder of per-object point files, one object per file.

    Parameters
    ----------
    root : str or path-like
        Folder searched recursively for files matching ``pattern`` with a
        known suffix (``.csv .txt .xyz .pts .asc .npy .las .laz .bin``; any
        suffix when ``reader`` is given). Hidden files are skipped; linked
        folders are followed (a link back up the tree is not).
    pattern : str, default="*"
        Glob pattern of file names (e.g. ``"*.xyz"``).
    label_from : "parent", "filename", dict, path or callable, default="parent"
        Where the class label comes from: the name of the folder that holds
        the file (``car/2019/a.xyz`` is class ``2019``; files directly in
        ``root`` are skipped, with a warning); the file name, through
        ``label_pattern``; a dict or a CSV mapping file of ``file,label`` rows
        (header optional; ``file`` relative to ``root`` or a bare file name;
        only the files it lists are loaded, and a listed file that is
        missing raises ``FileNotFoundError``); or ``callable(path) -> label``.
    label_pattern : str, default=None
        Regular expression applied to the file name without its suffix with
        ``label_from="filename"``; the group ``label`` (or the first group)
        is the label. The default takes the name up to trailing numbers:
        ``bush10`` -> ``bush``, ``4wd.0.2299`` -> ``4wd``.
    attributes : sequence of str, default=()
        Attribute columns appended after ``x, y, z`` (see
        :func:`read_object_file`).
    reader : callable, default=None
        Custom file reader (see :func:`read_object_file`).
    on_error : {"raise", "warn"}, default="raise"
        An unreadable file raises :class:`PointCloudFileError` naming it, or
        is skipped with one warning listing every skipped file.
    up_axis : {"z", "y", "x", "-z", "-y", "-x"}, default="z"
        The files' vertical axis; points are rotated (a proper rotation) so
        that it becomes +z (as :func:`load_lidarnet`).
        :func:`detect_object_frame` tells it for known layouts.
    scale : float, default=1.0
        Metres per file unit; coordinates are multiplied by it.
    return_X_y : bool, default=False
        Return ``(data, target)`` instead of the Bunch.
    verbose : int, default=0
        Progress bar over the files.

    Returns
    -------
    dataset : Bunch
        ``data`` (SegmentArray), ``target``, ``target_names``, ``filenames``,
        ``columns``, ``DESCR`` (see the module docstring).
    (data, target) : tuple, if ``return_X_y``

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import load_object_folder
    >>> root = tempfile.mkdtemp()
    >>> for label, n in [("car", 5), ("tree", 7)]:
    ...     os.makedirs(os.path.join(root, label))
    ...     np.save(os.path.join(root, label, "obj0.npy"), np.zeros((n, 3)))
    >>> X, y = load_object_folder(root, return_X_y=True)
    >>> X.lengths.tolist(), y.tolist()
    ([5, 7], ['car', 'tree'])
    """
    root_p = Path(os.fspath(root))
    if not root_p.is_dir():
        raise FileNotFoundError(f"No such folder: {os.fspath(root)!r}")
    rot = _frame_rotation(up_axis, scale)
    attributes = tuple(str(a) for a in attributes)
    label_fn, mapping_file = _label_fn(label_from, root_p, label_pattern)
    suffixes = None if reader is not None else _SUFFIXES
    found = [
        p
        for p in _files_under(root_p, pattern)
        if mapping_file is None or p.resolve() != Path(mapping_file).resolve()
    ]
    candidates, not_objects = [], []  # one pass: no list look-up per file
    for p in found:
        known = suffixes is None or p.suffix.lower() in suffixes
        (candidates if known else not_objects).append(p)
    rel = {p: p.relative_to(root_p).as_posix() for p in candidates}
    if isinstance(label_fn, dict):
        paths, labels = _mapped_files(label_fn, candidates, rel, root_p, mapping_file)
    else:
        paths, labels = _labelled_files(label_fn, label_from, candidates, rel, root_p)
    top = [p for p in candidates if label_from == "parent" and p.parent == root_p]
    _check_found(root_p, pattern, paths, top, not_objects)
    arrays, keep = _read_all(
        [os.fspath(p) for p in paths],
        attributes,
        reader,
        on_error,
        verbose,
        "reading objects",
        transform=None if rot is None else lambda a, p: _apply_rotation(a, rot),
    )
    return _result(
        arrays,
        [labels[i] for i in keep],
        [os.fspath(paths[i]) for i in keep],
        attributes,
        f"Object collection loaded from {os.fspath(root_p)} ({len(arrays)} objects).",
        return_X_y,
    )


# ------------------------------------------------------------------ LiDARNet
# Proper rotations taking the named axis to +z (x kept where possible).
_UP_AXIS = {
    "z": np.eye(3),
    "-z": np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=float),
    "y": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float),
    "-y": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float),
    "x": np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], dtype=float),
    "-x": np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], dtype=float),
}

_LIDARNET_DESCR = """LiDARNet v1 objects (W. Song et al., NCUT): obstacles segmented
from a Velodyne HDL-32E on a ground robot, one CSV per object under <class>/.
Converted to z up and metres with the loader's up_axis and scale (the
published files are y up in units of about 0.2 m; undocumented by the
authors). Cite the authors when using the data."""


def _frame_rotation(up_axis, scale):
    """``(3, 3)`` matrix taking file coordinates to metres, z up (None: identity)."""
    if up_axis not in _UP_AXIS:
        raise ValueError(f"up_axis must be one of {sorted(_UP_AXIS)}, got {up_axis!r}.")
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise ValueError(f"scale must be a positive number, got {scale!r}.") from None
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a positive number, got {scale}.")
    if up_axis == "z" and scale == 1.0:
        return None
    return _UP_AXIS[up_axis].T * scale


def _apply_rotation(a, rot):
    out = a.copy()
    out[:, :3] = a[:, :3] @ rot
    return out


#: Header of a LiDARNet v1 object file (y up, about 0.2 m per unit).
LIDARNET_COLUMNS = (
    "origin_x",
    "origin_y",
    "origin_z",
    "relative_x",
    "relative_y",
    "relative_z",
    "object",
    "complexity",
)
LIDARNET_UP_AXIS = "y"
LIDARNET_SCALE = 0.2


def _first_line(path):
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip():
                    return line.strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return ""


def _is_lidarnet_file(path):
    cols = [c.strip().lower() for c in re.split(r"[,;\t ]+", _first_line(path))]
    return tuple(cols) == LIDARNET_COLUMNS


def detect_object_frame(path, *, max_files=None, label_from=None):
    """Guess the vertical axis and unit of object files from their layout.

    Known layouts: the LiDARNet v1 CSV (header :data:`LIDARNET_COLUMNS`,
    ``origin_x, ..., object, complexity``), which is y up in units of about
    0.2 m (the values :func:`load_lidarnet` uses); LAS/LAZ files whose
    CRS has another linear unit than the metre (US survey feet, say), which
    are z up in that unit (layout ``"las-crs"``). Anything else is taken as
    z up in metres.

    Parameters
    ----------
    path : str or path-like
        An object file, or a folder searched recursively for object files
        (as :func:`load_object_folder`; hidden files skipped).
    max_files : int, default=None
        Object files of a folder that are looked at (in natural order; the
        first line of each text file is read); ``None`` looks at all. The
        folder is LiDARNet when all those files are LiDARNet CSVs.
    label_from : str, dict, path-like or callable, default=None
        As for :func:`load_object_folder`: only the files it would read are
        looked at (a mapping's files, not the mapping file itself nor the
        files it does not list; with ``"parent"`` not the files lying
        directly in the folder). ``None`` looks at every object file.

    Returns
    -------
    frame : Bunch
        ``layout`` (``"lidarnet"``, ``"las-crs"`` or ``"generic"``),
        ``up_axis`` (``"y"`` or ``"z"``) and ``scale`` (metres per unit: 0.2
        for LiDARNet, the CRS's unit for ``"las-crs"``, else 1.0), ready for
        ``load_object_folder(..., up_axis=frame.up_axis, scale=frame.scale)``.

    Raises
    ------
    ValueError
        When the folder mixes files of different frames (LiDARNet CSVs and
        others, LAS files in feet and in metres): no one frame fits them all
        (the message names one file of each).

    Examples
    --------
    >>> import os, tempfile
    >>> from sklearn_mls.datasets import detect_object_frame
    >>> root = tempfile.mkdtemp()
    >>> os.makedirs(os.path.join(root, "car"))
    >>> with open(os.path.join(root, "car", "car1.csv"), "w") as fh:
    ...     _ = fh.write("origin_x,origin_y,origin_z,relative_x,relative_y,"
    ...                  "relative_z,object,complexity\\n1,2,3,0,0,0,car,1\\n")
    >>> frame = detect_object_frame(root)
    >>> frame.layout, frame.up_axis, frame.scale
    ('lidarnet', 'y', 0.2)
    >>> detect_object_frame(os.path.join(root, "car")).layout
    'lidarnet'
    """
    p = Path(os.fspath(path))
    if p.is_dir():
        files = sorted(
            (
                q
                for q in _files_under(p)
                if q.suffix.lower() in _SUFFIXES and q.exists()
            ),
            key=lambda q: _natural_key(q.relative_to(p).as_posix()),
        )
        if label_from is not None:
            files = _files_to_read(p, files, label_from)
        if max_files is not None:
            files = files[: max(1, int(max_files))]
    elif p.is_file():
        files = [p]
    else:
        raise FileNotFoundError(f"No such file or folder: {os.fspath(path)!r}")
    frames = [_frame_of(q) for q in files]
    if not frames:
        return Bunch(layout="generic", up_axis="z", scale=1.0)
    for q, f in zip(files, frames):
        if f != frames[0]:
            raise ValueError(
                f"{os.fspath(p)!r} mixes object-file frames: "
                f"{os.fspath(files[0])!r} is {_frame_text(frames[0])} and "
                f"{os.fspath(q)!r} is {_frame_text(f)}; no one frame fits both. "
                "Keep one frame per folder, or give it (up_axis= and scale=; "
                "on the command line --up-axis and --unit)."
            )
    layout, up_axis, scale = frames[0]
    return Bunch(layout=layout, up_axis=up_axis, scale=scale)


def _files_to_read(root, files, label_from):
    """The ``files`` under ``root`` that ``load_object_folder(root,
    label_from=label_from)`` reads, in their order (all of them when the
    labels are not usable: the loader names the problem)."""
    try:
        label_fn, mapping_file = _label_fn(label_from, root, None)
    except (ValueError, OSError):
        return files
    if mapping_file is not None:
        files = [q for q in files if q.resolve() != Path(mapping_file).resolve()]
    if isinstance(label_fn, dict):
        rel = {q: q.relative_to(root).as_posix() for q in files}
        try:
            listed = set(_mapped_files(label_fn, files, rel, root, mapping_file)[0])
        except (ValueError, OSError):
            return files
        return [q for q in files if q in listed]
    if isinstance(label_from, str) and label_from == "parent":
        return [q for q in files if q.parent != root]
    return files


def _frame_of(path):
    """``(layout, up_axis, metres per unit)`` of one object file."""
    suffix = path.suffix.lower()
    if suffix in _TEXT_SUFFIXES and _is_lidarnet_file(path):
        return ("lidarnet", LIDARNET_UP_AXIS, LIDARNET_SCALE)
    if suffix in (".las", ".laz"):
        try:
            header = las_header(path)
            unit = header.get("unit") or linear_unit(header.get("crs"))
        except (ValueError, OSError, ImportError):
            unit = 1.0  # a damaged file: the loader names it
        if unit != 1.0:
            return ("las-crs", "z", unit)
    return ("generic", "z", 1.0)


def _frame_text(frame):
    layout, up_axis, scale = frame
    what = {
        "lidarnet": "a LiDARNet CSV",
        "las-crs": "a LAS/LAZ file whose CRS is not in metres",
        "generic": "an ordinary object file",
    }[layout]
    return f"{what} ({up_axis} up, {scale:g} m per unit)"


def _resolve_root(root, name):
    if root is None:
        root = os.path.join(get_data_home(), name)
    root = os.fspath(root)
    if not os.path.isdir(root):
        raise FileNotFoundError(
            f"No {name} folder at {root!r}: pass root= (the folder holding the "
            f"data set) or place it under the data home ({DATA_HOME_ENV})."
        )
    return root


def load_lidarnet(
    root=None,
    *,
    up_axis=LIDARNET_UP_AXIS,
    scale=LIDARNET_SCALE,
    coordinates="relative",
    classes=None,
    on_error="raise",
    return_X_y=False,
    verbose=0,
):
    """Load the LiDARNet v1 objects (mobile Velodyne, one CSV per object).

    Parameters
    ----------
    root : str or path-like, default=None
        The ``lidarnet-v1`` folder (``<class>/<class><n>.csv``). ``None``
        looks for ``lidarnet-v1`` in :func:`get_data_home`.
    up_axis : {"y", "z", "x", "-y", "-z", "-x"}, default="y"
        The files' vertical axis; points are rotated (a proper rotation) so
        that it becomes +z. ``"y"`` maps ``(x, y, z)`` to ``(x, -z, y)``.
    scale : float, default=0.2
        Metres per file unit (the README's estimate).
    coordinates : {"relative", "origin"}, default="relative"
        The object-centred ``relative_*`` columns or the sensor-frame
        ``origin_*`` columns.
    classes : sequence of str, default=None
        Load only these class folders.
    on_error, return_X_y, verbose
        As in :func:`load_object_folder` (defaults ``"raise"``, ``False``, 0).

    Returns
    -------
    dataset : Bunch
        ``data``, ``target``, ``target_names``, ``filenames``, ``columns``,
        ``DESCR`` and ``complexity`` (the authors' per-object integer).
    """
    if coordinates not in ("relative", "origin"):
        raise ValueError(
            f"coordinates must be 'relative' or 'origin', got {coordinates!r}."
        )
    rot = _frame_rotation(up_axis, scale)
    if rot is None:
        rot = np.eye(3)
    root = _resolve_root(root, "lidarnet-v1")
    dirs = sorted(
        d
        for d in os.listdir(root)
        if os.path.isdir(os.path.join(root, d)) and not d.startswith(".")
    )
    if classes is not None:
        classes = [str(c) for c in classes]
        missing = [c for c in classes if c not in dirs]
        if missing:
            raise ValueError(f"no class folder {missing} in {root!r}; found {dirs}.")
        dirs = [d for d in dirs if d in classes]
    paths, labels = [], []
    for d in dirs:
        files = sorted(
            (
                f
                for f in os.listdir(os.path.join(root, d))
                if f.lower().endswith(".csv") and not f.startswith(".")
            ),
            key=_natural_key,
        )
        paths += [os.path.join(root, d, f) for f in files]
        labels += [d] * len(files)
    if not paths:
        raise ValueError(f"no LiDARNet CSV files under {root!r}.")
    cols = tuple(f"{coordinates}_{a}" for a in "xyz")
    complexity = []

    def reader(p):
        cloud = read_xyz(p, delimiter=",", header=True, xyz=cols)
        c = cloud.attributes.get("complexity")
        complexity.append(int(c[0]) if c is not None and len(c) else -1)
        return Bunch(points=cloud.points @ rot, attributes={})

    arrays, keep = _read_all(paths, (), reader, on_error, verbose, "reading LiDARNet")
    return _result(
        arrays,
        [labels[i] for i in keep],
        [paths[i] for i in keep],
        (),
        _LIDARNET_DESCR,
        return_X_y,
        complexity=np.asarray(complexity, dtype=np.int64),
    )


_DALES_DESCR = """DALES objects: crops of buildings, cars, fences, poles and trees
from the DALES aerial lidar benchmark (Dayton, USA), one whitespace-separated x y z
file (metres, z up) per object, labels in labels.csv. DALES terms apply."""


def load_dales_objects(root=None, *, on_error="raise", return_X_y=False, verbose=0):
    """Load the DALES object crops (airborne lidar, ``NNN.xyz`` + ``labels.csv``).

    Parameters
    ----------
    root : str or path-like, default=None
        The ``dales-objects`` folder; ``None`` looks in :func:`get_data_home`.
    on_error, return_X_y, verbose
        As in :func:`load_object_folder` (defaults ``"raise"``, ``False``, 0).

    Returns
    -------
    dataset : Bunch
        As :func:`load_object_folder`; coordinates are metres, z up.
    """
    root = _resolve_root(root, "dales-objects")
    labels = os.path.join(root, "labels.csv")
    if not os.path.isfile(labels):
        raise FileNotFoundError(f"No labels.csv in the DALES folder {root!r}.")
    out = load_object_folder(
        root,
        "*.xyz",
        label_from=labels,
        on_error=on_error,
        return_X_y=return_X_y,
        verbose=verbose,
    )
    if not return_X_y:
        out.DESCR = _DALES_DESCR
    return out
