"""Model files: a versioned header, then the pickled model.

A model file is ``MAGIC``, an 8-byte header length, a JSON header (package
and dependency versions, classes, free metadata) and a joblib pickle of the
model. :func:`load_model` reads and checks the header *before* unpickling and
refuses, with a message naming the versions, to load a model made with an
incompatible scikit-learn, NumPy or sklearn_mls.

.. warning::
   Model files are pickles: loading one runs code stored in it. Load only
   files from a source you trust. Network weights saved on their own (skorch
   ``save_params``) load with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import json
import platform
import struct
import time
from importlib import metadata
from pathlib import Path

import joblib

from ._version import __version__

__all__ = [
    "ModelFileError",
    "load_model",
    "read_model_header",
    "save_model",
]

MAGIC = b"SKLEARN-MLS-MODEL\n"
FORMAT_VERSION = 1
# name in the header -> distribution name (read without importing anything)
_TRACKED = {
    "sklearn": "scikit-learn",
    "numpy": "numpy",
    "scipy": "scipy",
    "torch": "torch",
    "skorch": "skorch",
    "joblib": "joblib",
}


class ModelFileError(ValueError):
    """A model file is not one, is damaged, or was made with incompatible versions."""


def _versions():
    out = {"python": platform.python_version(), "sklearn_mls": __version__}
    for name, dist in _TRACKED.items():
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _minor(v):
    if not v:
        return None
    parts = str(v).split("+")[0].split(".")
    return ".".join(parts[:2])


def _classes_of(model):
    classes = getattr(model, "classes_", None)
    if classes is None and hasattr(model, "steps"):
        classes = getattr(model.steps[-1][1], "classes_", None)
    return None if classes is None else [str(c) for c in classes]


def save_model(model, path, *, metadata=None, compress=3):
    """Save a fitted model with a versioned header.

    Parameters
    ----------
    model : estimator
        Any fitted (picklable) estimator or pipeline.
    path : str or Path
    metadata : dict, default=None
        JSON-serialisable extra information (training data, parameters, ...).
    compress : int, default=3
        joblib compression level.

    Returns
    -------
    Path
    """
    path = Path(path)
    header = {
        "format": "sklearn_mls-model",
        "format_version": FORMAT_VERSION,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "versions": _versions(),
        "estimator": type(model).__name__,
        "steps": [name for name, _ in getattr(model, "steps", [])],
        "classes": _classes_of(model),
        "metadata": metadata or {},
    }
    blob = json.dumps(header, default=str).encode("utf-8")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(MAGIC)
        fh.write(struct.pack("<Q", len(blob)))
        fh.write(blob)
        joblib.dump(model, fh, compress=compress)
    return path


def _read_header(fh, path):
    magic = fh.read(len(MAGIC))
    if magic != MAGIC:
        raise ModelFileError(f"{path} is not an sklearn_mls model file (bad magic).")
    raw = fh.read(8)
    if len(raw) != 8:
        raise ModelFileError(f"{path} is truncated (no header length).")
    (n,) = struct.unpack("<Q", raw)
    blob = fh.read(n)
    if len(blob) != n:
        raise ModelFileError(f"{path} is truncated (header of {n} bytes cut short).")
    try:
        return json.loads(blob)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{path} has a damaged header ({exc}).") from None


def read_model_header(path):
    """The JSON header of a model file, read without unpickling anything."""
    path = Path(path)
    with open(path, "rb") as fh:
        return _read_header(fh, path)


def _incompatibilities(saved):
    now = _versions()
    problems = []
    for name in ("sklearn_mls", "sklearn", "numpy"):
        if saved.get(name) and _minor(saved[name]) != _minor(now.get(name)):
            problems.append(f"{name} {saved[name]} (installed: {now.get(name)})")
    if saved.get("torch") and now.get("torch") is None:
        problems.append(f"torch {saved['torch']} (installed: none)")
    return problems


def load_model(path, *, check_versions=True):
    """Load a model saved by :func:`save_model`.

    Only load files from a trusted source: the model is a pickle.

    Parameters
    ----------
    path : str or Path
    check_versions : bool, default=True
        Refuse files made with another minor version of sklearn_mls,
        scikit-learn or NumPy (pickles do not survive those reliably).

    Returns
    -------
    model, header : estimator, dict

    Raises
    ------
    ModelFileError
        Not a model file, damaged, or incompatible versions (the message
        names them and the versions that would load it).
    """
    path = Path(path)
    with open(path, "rb") as fh:
        header = _read_header(fh, path)
        if header.get("format_version", 0) > FORMAT_VERSION:
            raise ModelFileError(
                f"{path} uses model format {header.get('format_version')}; this "
                f"sklearn_mls reads format {FORMAT_VERSION} or older: upgrade it."
            )
        if check_versions:
            problems = _incompatibilities(header.get("versions", {}))
            if problems:
                raise ModelFileError(
                    f"{path} was saved with " + ", ".join(problems) + ": install "
                    "those versions to load it, or retrain the model."
                )
        try:
            model = joblib.load(fh)
        except Exception as exc:  # noqa: BLE001 - a damaged pickle can raise anything
            raise ModelFileError(
                f"{path}: the model payload is damaged ({exc})."
            ) from exc
    return model, header
