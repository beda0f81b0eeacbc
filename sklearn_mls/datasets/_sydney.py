"""Sydney Urban Objects (De Deuge, Quadros, Hung, Douillard 2013).

631 objects scanned with a Velodyne HDL-64E in Sydney's CBD, named
``[class].[instance].[scan]``; 588 of them, in 14 classes, form the four
evaluation folds listed in ``folds/fold0..3.txt``. Each object comes as
binary ``objects/*.bin`` and ASCII ``objects/*.csv`` with the same fields;
their layout and readers are in :mod:`._sydney_format`. This module loads
and downloads the whole data set.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tarfile
import tempfile
import urllib.request
import warnings
from collections import namedtuple
from pathlib import Path

import numpy as np

from ._loaders import _read_all, _result, get_data_home
from ._sydney_format import (
    SYDNEY_BIN_DTYPE,
    SYDNEY_FIELDS,
    read_sydney_bin,
    read_sydney_csv,
)

__all__ = [
    "SYDNEY_BIN_DTYPE",
    "SYDNEY_URBAN_OBJECTS_ARCHIVE",
    "fetch_sydney_urban_objects",
    "load_sydney_urban_objects",
    "read_sydney_bin",
    "read_sydney_csv",
]

RemoteArchive = namedtuple("RemoteArchive", ["filename", "url", "sha256", "folder"])

#: The public archive. ``sha256`` is ``None`` because no digest of it is
#: published and none could be computed where this was written (no internet):
#: :func:`fetch_sydney_urban_objects` then warns and records the digest it
#: computed in ``<data_home>/sydney-urban-objects-dataset.tar.gz.sha256``, and
#: verifies later downloads against that recorded digest. Set it (or pass
#: ``sha256=``) to pin the archive.
SYDNEY_URBAN_OBJECTS_ARCHIVE = RemoteArchive(
    filename="sydney-urban-objects-dataset.tar.gz",
    url="https://www.acfr.usyd.edu.au/papers/data/sydney-urban-objects-dataset.tar.gz",
    sha256=None,
    folder="sydney-urban-objects-dataset",
)

_DESCR = """Sydney Urban Objects (De Deuge, Quadros, Hung, Douillard 2013, ACFR):
objects from a Velodyne HDL-64E in Sydney's CBD, named [class].[instance].[scan];
the four folds (folds/fold0..3.txt) hold 588 objects in 14 classes. Coordinates
are the sensor frame, metres, z up. Licence: Creative Commons
Attribution-NonCommercial-ShareAlike 3.0."""


# ------------------------------------------------------------------ loading
def _read_folds(folds_dir, folds):
    """{object file name: fold} from ``fold<k>.txt`` files."""
    out = {}
    for k in folds:
        f = os.path.join(folds_dir, f"fold{int(k)}.txt")
        if not os.path.isfile(f):
            raise FileNotFoundError(f"No fold file {f!r}.")
        with open(f, encoding="utf-8") as fh:
            for line in fh:
                name = line.strip()
                if name:
                    out[name] = int(k)
    return out


def _find_root(root):
    root = os.fspath(root)
    nested = os.path.join(root, SYDNEY_URBAN_OBJECTS_ARCHIVE.folder)
    if not os.path.isdir(os.path.join(root, "objects")) and os.path.isdir(nested):
        root = nested
    return root


def _parse_name(name):
    parts = name.split(".")
    label = parts[0]
    try:
        instance, scan = int(parts[1]), int(parts[2])
    except (IndexError, ValueError):
        instance = scan = -1
    return label, instance, scan


def load_sydney_urban_objects(
    root=None,
    *,
    folds=(0, 1, 2, 3),
    classes=None,
    file_format="bin",
    attributes=(),
    data_home=None,
    on_error="raise",
    return_X_y=False,
    verbose=0,
):
    """Load Sydney Urban Objects from an extracted copy of the archive.

    Parameters
    ----------
    root : str or path-like, default=None
        The extracted ``sydney-urban-objects-dataset`` folder (holding
        ``objects/`` and ``folds/``) or its parent. ``None`` uses the copy
        :func:`fetch_sydney_urban_objects` put in ``data_home``.
    folds : sequence of int or None, default=(0, 1, 2, 3)
        The evaluation folds to load (the 588 objects of 14 classes for all
        four). ``None`` loads every object in ``objects/``; those in no fold
        get fold ``-1``.
    classes : sequence of str, default=None
        Load only objects of these classes (e.g. the 14 fold classes, or a
        subset shared with another domain).
    file_format : {"bin", "csv"}, default="bin"
        Which of the two per-object layouts to read.
    attributes : sequence of str, default=()
        Fields appended after ``x, y, z``: any of ``t, intensity, id,
        azimuth, range, pid``.
    data_home : str or path-like, default=None
        See :func:`get_data_home` (used when ``root`` is None).
    on_error, return_X_y, verbose
        As in :func:`load_object_folder` (defaults ``"raise"``, ``False``, 0).

    Returns
    -------
    dataset : Bunch
        ``data``, ``target``, ``target_names``, ``filenames``, ``columns``,
        ``DESCR``, plus ``fold`` (int per object: its evaluation fold, usable
        as ``test_fold`` of :class:`sklearn.model_selection.PredefinedSplit`),
        ``instance`` and ``scan`` (ints from the file name).
    """
    if file_format not in ("bin", "csv"):
        raise ValueError(f"file_format must be 'bin' or 'csv', got {file_format!r}.")
    if root is None:
        root = os.path.join(
            get_data_home(data_home), SYDNEY_URBAN_OBJECTS_ARCHIVE.folder
        )
    root = _find_root(root)
    objects = os.path.join(root, "objects")
    if not os.path.isdir(objects):
        raise FileNotFoundError(
            f"No objects/ folder in {root!r}: point files are missing (a metadata-"
            "only copy?). Use fetch_sydney_urban_objects() to download them."
        )
    bad = [a for a in attributes if a not in SYDNEY_FIELDS or a in ("x", "y", "z")]
    if bad:
        raise ValueError(
            f"unknown Sydney attributes {bad}; choose from "
            f"{[f for f in SYDNEY_FIELDS if f not in 'xyz']}."
        )
    suffix = "." + file_format
    if folds is None:
        fold_of = {}
        folds_dir = os.path.join(root, "folds")
        if os.path.isdir(folds_dir):
            ks = sorted(
                int(f[4:-4])
                for f in os.listdir(folds_dir)
                if f.startswith("fold") and f.endswith(".txt") and f[4:-4].isdigit()
            )
            fold_of = _read_folds(folds_dir, ks)
        names = sorted(f for f in os.listdir(objects) if f.endswith(suffix))
        fold_of = {Path(k).with_suffix(suffix).name: v for k, v in fold_of.items()}
    else:
        folds = [int(k) for k in folds]
        raw = _read_folds(os.path.join(root, "folds"), folds)
        fold_of = {Path(k).with_suffix(suffix).name: v for k, v in raw.items()}
        names = sorted(fold_of, key=lambda n: (fold_of[n], n))
    if classes is not None:
        classes = {str(c) for c in classes}
        names = [n for n in names if _parse_name(n)[0] in classes]
    if not names:
        raise ValueError(
            f"no {suffix} object files (of the chosen classes) in {objects!r}."
        )
    paths = [os.path.join(objects, n) for n in names]
    reader = read_sydney_bin if file_format == "bin" else read_sydney_csv
    arrays, keep = _read_all(
        paths, tuple(attributes), reader, on_error, verbose, "reading Sydney objects"
    )
    parsed = [_parse_name(names[i]) for i in keep]
    return _result(
        arrays,
        [p[0] for p in parsed],
        [paths[i] for i in keep],
        tuple(attributes),
        _DESCR,
        return_X_y,
        fold=np.asarray([fold_of.get(names[i], -1) for i in keep], dtype=np.int64),
        instance=np.asarray([p[1] for p in parsed], dtype=np.int64),
        scan=np.asarray([p[2] for p in parsed], dtype=np.int64),
    )


# ----------------------------------------------------------------- fetching
def _fetch_url(url, dest):
    """Download ``url`` to the file ``dest`` (tests replace this function)."""
    with urllib.request.urlopen(url, timeout=60) as resp, open(dest, "wb") as out:
        shutil.copyfileobj(resp, out, length=1 << 20)


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _safe_extract(archive, dest):
    with tarfile.open(archive, "r:*") as tar:
        base = os.path.realpath(dest)
        for m in tar.getmembers():
            target = os.path.realpath(os.path.join(dest, m.name))
            if os.path.commonpath([base, target]) != base or m.issym() or m.islnk():
                raise OSError(
                    f"{archive}: refusing to extract unsafe member {m.name!r}."
                )
        if hasattr(tarfile, "data_filter"):
            tar.extractall(dest, filter="data")
        else:  # pragma: no cover - Python < 3.11.4
            tar.extractall(dest)


def fetch_sydney_urban_objects(
    data_home=None, *, download_if_missing=True, sha256=None, **load_kwargs
):
    """Download (once) and load the Sydney Urban Objects data set.

    The archive (about 80 MB) is downloaded from
    ``SYDNEY_URBAN_OBJECTS_ARCHIVE.url``, its SHA-256 digest verified,
    extracted into ``<data_home>/sydney-urban-objects-dataset`` and removed.
    Later calls load the extracted copy without network access.

    Parameters
    ----------
    data_home : str or path-like, default=None
        See :func:`get_data_home` (``SKLEARN_MLS_DATA`` or
        ``~/sklearn_mls_data``).
    download_if_missing : bool, default=True
        When False, a missing copy raises ``OSError`` instead.
    sha256 : str, default=None
        Expected digest of the archive; default
        ``SYDNEY_URBAN_OBJECTS_ARCHIVE.sha256``, else the digest recorded by
        an earlier download. With none known the digest is computed,
        recorded next to the data and a warning says it was not verified.
    **load_kwargs
        Passed to :func:`load_sydney_urban_objects` (``folds``,
        ``attributes``, ``return_X_y``, ...).

    Returns
    -------
    dataset : Bunch or tuple
        As :func:`load_sydney_urban_objects`.

    Raises
    ------
    OSError
        Data missing with ``download_if_missing=False``, a failed download,
        a checksum mismatch (the bad archive is deleted) or an archive that
        does not have the expected layout.
    """
    home = get_data_home(data_home)
    meta = SYDNEY_URBAN_OBJECTS_ARCHIVE
    target = os.path.join(home, meta.folder)
    if not os.path.isdir(os.path.join(target, "objects")):
        if not download_if_missing:
            raise OSError(
                f"Sydney Urban Objects not found in {home!r} and "
                "download_if_missing is False."
            )
        archive = os.path.join(home, meta.filename)
        record = archive + ".sha256"
        expected = sha256 or meta.sha256
        if expected is None and os.path.isfile(record):
            with open(record, encoding="ascii") as fh:
                expected = fh.read().split()[0]
        part = archive + ".part"
        try:
            _fetch_url(meta.url, part)
        except Exception as exc:
            if os.path.exists(part):
                os.remove(part)
            raise OSError(f"could not download {meta.url}: {exc}") from exc
        digest = _sha256(part)
        if expected is not None and digest != expected.lower():
            os.remove(part)
            raise OSError(
                f"{archive}: SHA-256 checksum mismatch (expected {expected}, got "
                f"{digest}); the file was deleted. Retry, or check the URL."
            )
        if expected is None:
            warnings.warn(
                f"{meta.url}: no pinned SHA-256 to verify the download against; "
                f"its digest {digest} is recorded in {record}.",
                UserWarning,
                stacklevel=2,
            )
            with open(record, "w", encoding="ascii") as fh:
                fh.write(f"{digest}  {meta.filename}\n")
        os.replace(part, archive)
        tmp = tempfile.mkdtemp(prefix=".extract-", dir=home)
        try:
            try:
                _safe_extract(archive, tmp)
            except tarfile.TarError as exc:
                raise OSError(
                    f"{archive}: not a readable tar archive ({exc})."
                ) from exc
            src = os.path.join(tmp, meta.folder)
            if not os.path.isdir(os.path.join(src, "objects")):
                raise OSError(
                    f"{archive}: unexpected layout, no {meta.folder}/objects/ inside."
                )
            if os.path.isdir(target):
                shutil.rmtree(target)
            os.replace(src, target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        os.remove(archive)
    return load_sydney_urban_objects(target, **load_kwargs)
