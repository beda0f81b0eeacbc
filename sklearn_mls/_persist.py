"""Model files: a checked header, the estimator as skops, network weights as tensors.

A model file is ``MAGIC``, an 8-byte little-endian header length (at most
:data:`MAX_HEADER_BYTES`), a JSON header (format version, package and
dependency versions, pipeline steps, classes, free metadata and the sizes of
the two payload parts), then

* the estimator, written with :mod:`skops.io` (a zip of JSON and ``.npy``
  arrays, no pickle), and
* the weights of the torch networks inside it (skorch nets such as
  :class:`~sklearn_mls.deep.VoxNetFeaturizer` and
  :class:`~sklearn_mls.deep.CDANClassifier`), written with :func:`torch.save`
  and read with ``torch.load(weights_only=True)``, which restores tensors only.

Loading a model file runs no code stored in it. :func:`load_model` checks the
header's structure and versions before it reads the payload, then lists the
types the skops part names and builds the estimator only when every one is
allowed: the types skops builds itself (builtin containers, NumPy arrays,
dtypes and random generators, SciPy sparse matrices, scikit-learn
estimators), classes defined in sklearn_mls and scikit-learn, and classes of
NumPy, SciPy, torch and skorch named as parameters (a net's optimizer) but
never built from stored attributes; never a function, nor a stored
constructor call other than scikit-learn's tree structure. Anything else is
refused with a :class:`ModelFileError` naming the type. A network is rebuilt
from its parameters and its tensors are loaded into it.

Files of the first format (a joblib pickle after the header) are refused:
unpickling runs code stored in the file. ``sklearn-mls convert OLD -o NEW
--trust-pickle`` rewrites one in this format when its source is trusted; it
is the only place that unpickles.
"""

from __future__ import annotations

import copy
import importlib
import io
import json
import os
import platform
import struct
import sys
import time
import types
import zipfile
from importlib import metadata
from pathlib import Path

from ._version import __version__
from .utils._atomic import OutputGroup, temporary_for

__all__ = [
    "ModelFileError",
    "load_model",
    "model_file_problem",
    "read_model_header",
    "save_model",
]

MAGIC = b"SKLEARN-MLS-MODEL\n"
#: the format :func:`save_model` writes; 1 was a joblib pickle (refused)
FORMAT_VERSION = 2
PICKLE_FORMAT_VERSION = 1
#: the largest JSON header a model file may declare
MAX_HEADER_BYTES = 1 << 20
_FORMAT_NAME = "sklearn_mls-model"
# name in the header -> distribution name (read without importing anything)
_TRACKED = {
    "sklearn": "scikit-learn",
    "numpy": "numpy",
    "scipy": "scipy",
    "torch": "torch",
    "skorch": "skorch",
    "skops": "skops",
    "joblib": "joblib",
}

# Types a model file may hold beyond those skops trusts by default (NumPy
# arrays, dtypes and random generators, SciPy sparse matrices, builtin
# containers, scikit-learn estimators). A class defined under these packages
# may be built from its stored attributes (``cls.__new__``, then the
# attributes; skops' "ObjectNode"). NumPy and SciPy are not among them: a
# class such as numpy's DataSource deletes a folder named by its attributes
# when it is garbage-collected.
_TRUSTED_PREFIXES = ("sklearn_mls.", "sklearn.")
# Classes that may only be *named* (a class given as a parameter, such as a
# skorch net's optimizer: skops' "TypeNode"), never built by the skops part.
_CLASS_REFERENCE_PREFIXES = (
    "numpy.",
    "scipy.",
    "torch.nn.modules.",
    "torch.optim.",
    "torch.utils.data.dataloader.",
    "torch.utils.data.dataset.",
    "skorch.dataset.",
)
# (skops loader, type) pairs that call a constructor with stored arguments;
# only these exact ones are allowed.
_TRUSTED_CALLS = frozenset({("TreeNode", "sklearn.tree._tree.Tree")})
_CLASS_LOADERS = frozenset({"ObjectNode", "TypeNode"})


class ModelFileError(ValueError):
    """Not a model file, damaged, unsafe, or made with incompatible versions."""


# ----------------------------------------------------------------- header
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


def _is_str_list(value):
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _is_size(value):
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


# field -> (check, description); the fields every known format has
_FIELDS = {
    "format": (lambda v: v == _FORMAT_NAME, f"the string {_FORMAT_NAME!r}"),
    "created": (lambda v: isinstance(v, str), "a string"),
    "versions": (
        lambda v: (
            isinstance(v, dict)
            and all(isinstance(x, str) or x is None for x in v.values())
        ),
        "an object of version strings (or null)",
    ),
    "estimator": (lambda v: isinstance(v, str), "a string"),
    "steps": (_is_str_list, "a list of strings"),
    "classes": (lambda v: v is None or _is_str_list(v), "a list of strings or null"),
    "metadata": (lambda v: isinstance(v, dict), "an object"),
}
_PAYLOAD_PARTS = ("skops", "torch")
_FIELDS_V2 = {
    **_FIELDS,
    "payload": (
        lambda v: (
            isinstance(v, dict)
            and set(v) == set(_PAYLOAD_PARTS)
            and all(_is_size(x) for x in v.values())
        ),
        "an object of byte counts " + " and ".join(map(repr, _PAYLOAD_PARTS)),
    ),
}


def _check_header(header, path, start, size):
    """Raise :class:`ModelFileError` unless ``header`` is a well-formed header.

    ``start`` is where the payload begins and ``size`` the file's size.
    Headers of a newer format are only checked for their format version.
    """
    if not isinstance(header, dict):
        raise ModelFileError(
            f"{path} has a damaged header: a JSON {type(header).__name__} where "
            "an object was expected."
        )
    version = header.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ModelFileError(
            f"{path} has a damaged header: format_version must be a positive "
            f"integer, got {version!r}."
        )
    if version > FORMAT_VERSION:
        return
    fields = _FIELDS_V2 if version == FORMAT_VERSION else _FIELDS
    for name, (check, what) in fields.items():
        if name not in header:
            raise ModelFileError(f"{path} has a damaged header: no {name!r} field.")
        if not check(header[name]):
            raise ModelFileError(
                f"{path} has a damaged header: {name!r} must be {what}, got "
                f"{_short(header[name])}."
            )
    if version == FORMAT_VERSION:
        declared = sum(header["payload"].values())
        if start + declared != size:
            state = "is truncated" if start + declared > size else "is damaged"
            raise ModelFileError(
                f"{path} {state}: its header declares {declared} payload bytes, "
                f"the file holds {size - start}."
            )


def _json_value(value):
    """What JSON cannot store as is: NumPy numbers and arrays become numbers
    and lists, paths strings; anything else is refused (it would be read
    back as a different thing)."""
    if hasattr(value, "dtype") and hasattr(value, "tolist"):  # NumPy's
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(
        f"metadata holds a {type(value).__name__} ({_short(repr(value))}), which "
        "a model file cannot store: give numbers, strings, lists and dicts."
    )


def plain_text(text, n=None):
    r"""``text`` as one line of plain text: every character that does not
    print as itself (control characters such as ESC or a newline, lone
    surrogates) escaped as in Python's ``ascii`` (a string from a file must
    not forge lines or reach the terminal as escapes); cut to ``n``
    characters when given.

    Examples
    --------
    >>> plain_text("car\x1b[2J\nloadable: yes")
    'car\\x1b[2J\\nloadable: yes'
    """
    text = str(text)
    if not text.isprintable():
        text = "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)
    return text if n is None or len(text) <= n else text[: n - 3] + "..."


def _short(value, n=60):
    text = json.dumps(value, default=str)
    return text if len(text) <= n else text[: n - 3] + "..."


def _read_header(fh, path):
    """The checked header of an open model file, which is left at the payload."""
    size = os.fstat(fh.fileno()).st_size
    magic = fh.read(len(MAGIC))
    if magic != MAGIC:
        raise ModelFileError(f"{path} is not an sklearn_mls model file (bad magic).")
    raw = fh.read(8)
    if len(raw) != 8:
        raise ModelFileError(f"{path} is truncated (no header length).")
    (n,) = struct.unpack("<Q", raw)
    if n > MAX_HEADER_BYTES:
        raise ModelFileError(
            f"{path} is damaged: it declares a header of {n} bytes (at most "
            f"{MAX_HEADER_BYTES} are allowed)."
        )
    blob = fh.read(n)
    if len(blob) != n:
        raise ModelFileError(f"{path} is truncated (header of {n} bytes cut short).")
    try:
        header = json.loads(blob.decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # JSON or UTF-8 errors
        raise ModelFileError(f"{path} has a damaged header ({exc}).") from None
    _check_header(header, path, len(MAGIC) + 8 + n, size)
    return header


def read_model_header(path):
    """The JSON header of a model file, checked; the payload is not read.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict

    Raises
    ------
    ModelFileError
        Not a model file, or its header is damaged or cut short.
    """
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
    # skops reads what its own and older versions wrote
    if saved.get("skops") and _release(saved["skops"]) > _release(now.get("skops")):
        problems.append(f"skops {saved['skops']} (installed: {now.get('skops')})")
    return problems


def _release(v):
    """``(major, minor)`` of a version string; (0, 0) when unknown."""
    parts = (_minor(v) or "0.0").split(".") + ["0"]
    return tuple(int(p) if p.isdigit() else 0 for p in parts[:2])


def model_file_problem(header, *, path="MODEL", check_versions=True):
    """Why a model file with this (checked) header cannot be loaded, or None.

    :func:`load_model` refuses a file for exactly these reasons before it
    reads the payload, and ``sklearn-mls info`` reports them.

    Parameters
    ----------
    header : dict
        From :func:`read_model_header`.
    path : str or Path, default="MODEL"
        The file's name, used in the advice.
    check_versions : bool, default=True
        Whether versions of sklearn_mls, scikit-learn and NumPy other than
        the installed minor versions are a problem.

    Returns
    -------
    str or None
    """
    version = header["format_version"]
    if version == PICKLE_FORMAT_VERSION:
        return (
            "this model file uses the old pickle format, which runs code stored "
            "in it when loaded; re-train it, or convert it with `sklearn-mls "
            f"convert {path} -o NEW --trust-pickle` if you trust its source"
        )
    if version > FORMAT_VERSION:
        return (
            f"this model file uses model format {version}; this sklearn_mls "
            f"{__version__} reads format {FORMAT_VERSION}: upgrade sklearn_mls "
            "to load it"
        )
    if check_versions:
        problems = _incompatibilities(header["versions"])
        if problems:
            return (
                "saved with " + ", ".join(problems) + ": install those versions "
                "to load it, or retrain the model"
            )
    return None


# ------------------------------------------------------------ trust policy
def _schema_nodes(zf):
    """``{type name: set of skops loaders}`` of every node of a skops file."""
    found = {}

    def visit(node):  # every JSON object of the schema, nested ones included
        loader = node.get("__loader__")
        if isinstance(loader, str):
            name = f"{node.get('__module__')}.{node.get('__class__')}"
            found.setdefault(name, set()).add(loader)
        return node

    # the decoder hands each object to the hook as it is parsed: no second
    # walk over the tree in Python
    json.loads(zf.read("schema.json"), object_hook=visit)
    return found


def _is_class(name, prefixes):
    """Whether ``name`` (``module.Class``) names a class defined under ``prefixes``.

    The class must be *defined* there, not merely imported into a module
    there (a module of an allowed package may import anything).
    """
    if not name.startswith(prefixes):
        return False
    module, _, attr = name.rpartition(".")
    parts = module.split(".")
    # an ``__main__`` module runs a program when imported
    if not all(p.isidentifier() and p != "__main__" for p in parts):
        return False
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError):
        return False
    home = f"{getattr(obj, '__module__', '')}."
    return isinstance(obj, type) and home.startswith(prefixes)


def _allowed(name, loaders):
    for loader in loaders:
        if (loader, name) in _TRUSTED_CALLS:
            continue
        if loader not in _CLASS_LOADERS:
            return False
        prefixes = _TRUSTED_PREFIXES
        if loader == "TypeNode":
            prefixes += _CLASS_REFERENCE_PREFIXES
        if not _is_class(name, prefixes):
            return False
    return bool(loaders)


# Importing skops lists scikit-learn's estimators, walking and importing every
# subpackage of scikit-learn, among them its array-API wrappers for torch and
# dask, which import those libraries when installed (seconds, and not needed
# to load a model). The walk leaves sklearn.externals out of the list, so
# skops trusts the same types when the wrappers are not importable meanwhile.
_NOT_WALKED = tuple(
    f"sklearn.externals.array_api_compat.{name}" for name in ("torch", "dask", "cupy")
)


def _skops_io():
    """:mod:`skops.io`, imported without torch and dask.

    While skops is first imported, the array-API wrappers of
    ``_NOT_WALKED`` that are not imported yet read as missing
    (``sys.modules[name] = None``); they are importable again afterwards.
    """
    if "skops.io" in sys.modules:
        return sys.modules["skops.io"]
    hidden = [name for name in _NOT_WALKED if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None
    try:
        import skops.io as sio
    finally:
        for name in hidden:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]
    return sio


# What an allowed class may be told by its stored attributes. Stock
# estimators call a method named by an attribute (StackingClassifier's
# ``stack_method_``, a threshold classifier's ``response_method``), open the
# files an attribute names (a text vectorizer's ``input="filename"``), write
# a cache where ``memory`` says (Pipeline) or call a class given as a
# parameter (FunctionTransformer's ``func``): a crafted file of allowed types
# would read and write files the user never named.
_METHOD_KEYS = ("stack_method_", "stack_method", "response_method", "_response_method")
_SAFE_METHODS = frozenset(
    {"auto", "predict", "predict_proba", "predict_log_proba", "decision_function"}
)


def _scalar_type(value):
    import numpy as np

    return issubclass(value, (np.generic, bool, int, float, complex, str))


def _attribute_problem(key, value):
    """Why an allowed object's attribute ``key = value`` is refused, or None."""
    if key.endswith("memory") and value is not None:
        return "a cache location"
    if key == "input" and value not in (None, "content"):
        return "files to read"
    if key == "importance_getter" and value != "auto":
        return "an attribute path"
    if key in _METHOD_KEYS:
        names = [value] if isinstance(value, str) else value
        if not isinstance(names, (list, tuple)) or not all(
            isinstance(v, str) and v in _SAFE_METHODS for v in names
        ):
            return "a method to call"
    if isinstance(value, type) and not ("dtype" in key and _scalar_type(value)):
        return "a class to call"
    return None


def _check_attributes(model, path):
    """Refuse a model whose objects' stored attributes direct it to files, to
    methods or to classes (:func:`_attribute_problem`); skorch nets are
    checked by :func:`_check_net_params`."""
    net = _skorch_net_class()
    seen, stack = set(), [("model", model)]
    while stack:
        where, obj = stack.pop()
        if id(obj) in seen or (net is not None and isinstance(obj, net)):
            continue
        seen.add(id(obj))
        if isinstance(obj, _Net):
            continue
        if isinstance(obj, dict):
            items = [(k, v, f"{where}[{k!r}]") for k, v in obj.items()]
        elif isinstance(obj, (list, tuple)):
            items = [(None, v, f"{where}[{i}]") for i, v in enumerate(obj)]
        elif type(obj).__module__.startswith(_TRUSTED_PREFIXES) and hasattr(
            obj, "__dict__"
        ):
            items = [(k, v, f"{where}.{k}") for k, v in vars(obj).items()]
        else:
            continue
        for key, value, name in items:
            # a list item or a dict entry under a non-str key has no name
            problem = _attribute_problem(key if isinstance(key, str) else "", value)
            if problem is not None:
                raise ModelFileError(
                    f"{path}: {name} = {_short(value)} names {problem}; a "
                    "model file may not (it was not made by save_model or was "
                    "tampered with)."
                )
            stack.append((name, value))


def _audit(blob):
    """The types of a skops blob beyond skops' defaults: (allowed, refused)."""
    sio = _skops_io()

    untrusted = sio.get_untrusted_types(data=blob)
    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        nodes = _schema_nodes(zf)
    allowed, refused = [], []
    for name in untrusted:
        (allowed if _allowed(name, nodes.get(name, ())) else refused).append(name)
    return allowed, refused


# ---------------------------------------------------------- torch networks
class _Net:
    """A skorch net's stand-in in the skops part of a model file.

    It holds the net's class, parameters, fitted attributes and history; the
    tensors of its modules, criteria and optimizers are entry ``index`` of
    the torch part.
    """

    def __init__(self, net_class, params, attributes, history, index):
        self.net_class = net_class
        self.params = params
        self.attributes = attributes
        self.history = history
        self.index = index


# skorch's own bookkeeping, rebuilt by ``initialize``
_SKORCH_OWN = frozenset(
    {
        "_criteria",
        "_modules",
        "_optimizers",
        "_params_to_validate",
        "callbacks_",
        "cuda_dependent_attributes_",
        "history_",
        "init_context_",
        "initialized_",
        "prefixes_",
        "virtual_params_",
    }
)


def _skorch_net_class():
    skorch = sys.modules.get("skorch")  # no net can exist before skorch loads
    return None if skorch is None else skorch.NeuralNet


def _components(net):
    return [*net._modules, *net._criteria, *net._optimizers]


def _check_net_params(params, where, what="parameter"):
    """Refuse callables among a net's parameters other than torch classes."""
    import torch

    bases = (
        torch.nn.Module,
        torch.optim.Optimizer,
        torch.utils.data.DataLoader,
        torch.utils.data.Dataset,
    )
    stack = list(params.items())
    while stack:
        key, value = stack.pop()
        if isinstance(value, dict):
            stack.extend((f"{key}[{k!r}]", v) for k, v in value.items())
        elif isinstance(value, (list, tuple)):
            stack.extend((f"{key}[{i}]", v) for i, v in enumerate(value))
        elif callable(value) and not (
            isinstance(value, type) and issubclass(value, bases)
        ):
            raise ModelFileError(
                f"{where}: network {what} {key}={value!r} is not a torch "
                "module, optimizer, data loader or dataset class; model files "
                "store no other callables."
            )


def _net_record(net, weights):
    net_class = type(net)
    params = net.get_params(deep=False)
    _check_net_params(params, f"cannot save {net_class.__name__}")
    initialized = getattr(net, "initialized_", False)
    names = _components(net) if initialized else []
    skip = _SKORCH_OWN | set(params) | {n + "_" for n in names}
    attributes = {k: v for k, v in vars(net).items() if k not in skip}
    history = list(net.history_) if initialized else None
    weights.append({n: getattr(net, n + "_").state_dict() for n in names})
    return _Net(net_class, params, attributes, history, len(weights) - 1)


def _rebuild_net(record, weights, path):
    import torch
    from skorch import NeuralNet
    from skorch.history import History

    cls = record.net_class
    if not (isinstance(cls, type) and issubclass(cls, NeuralNet)):
        raise ModelFileError(f"{path}: {cls!r} is not a skorch network class.")
    if not (
        isinstance(record.params, dict)
        and isinstance(record.attributes, dict)
        and isinstance(record.history, (list, type(None)))
    ):
        raise ModelFileError(f"{path}: the record of a {cls.__name__} is damaged.")
    _check_net_params(record.params, str(path))
    if not isinstance(record.index, int) or not 0 <= record.index < len(weights):
        raise ModelFileError(f"{path}: the weights of a {cls.__name__} are missing.")
    _check_net_params(record.attributes, str(path), "attribute")
    tensors = weights[record.index]
    try:
        net = cls(**record.params)
        vars(net).update(record.attributes)
        if record.history is None:
            return net
        with torch.random.fork_rng(devices=[]):  # initialising draws weights
            net.initialize()
    except Exception as exc:  # noqa: BLE001 - damaged parameters can raise anything
        raise ModelFileError(
            f"{path}: the {cls.__name__} cannot be rebuilt from its parameters ({exc})."
        ) from None
    vars(net).update(record.attributes)
    names = _components(net)
    if not isinstance(tensors, dict) or set(tensors) != set(names):
        raise ModelFileError(
            f"{path}: the weights of a {cls.__name__} do not match its parts "
            f"({', '.join(names)})."
        )
    try:
        for name in names:
            getattr(net, name + "_").load_state_dict(tensors[name])
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        raise ModelFileError(
            f"{path}: the weights of a {cls.__name__} are damaged ({exc})."
        ) from None
    net.history_ = History(record.history)
    return net


def _replace(obj, fn, memo):
    """``obj`` with every part ``p`` for which ``fn(p)`` is not None replaced.

    Lists, tuples, dicts and objects on the way to a replaced part are
    copied (shallowly); nothing the caller holds is changed.
    """
    key = id(obj)
    if key in memo:
        return memo[key]
    new = fn(obj)
    if new is not None:
        memo[key] = new
        return new
    memo[key] = obj  # a cycle leads back to the original
    kind = type(obj)
    if kind in (list, tuple):
        items = [_replace(v, fn, memo) for v in obj]
        if any(a is not b for a, b in zip(items, obj)):
            new = kind(items)
    elif kind is dict:
        items = {k: _replace(v, fn, memo) for k, v in obj.items()}
        if any(items[k] is not v for k, v in obj.items()):
            new = items
    elif hasattr(obj, "__dict__") and not isinstance(
        obj, (type, types.ModuleType, types.FunctionType, types.MethodType)
    ):
        attrs = {k: _replace(v, fn, memo) for k, v in vars(obj).items()}
        changed = {k: v for k, v in attrs.items() if v is not vars(obj)[k]}
        if changed:
            new = copy.copy(obj)
            vars(new).update(changed)
    if new is None:
        return obj
    memo[key] = new
    return new


# ------------------------------------------------------------------ saving
def save_model(model, path, *, metadata=None, compress=3):
    """Save a fitted model with a versioned header; the file holds no code.

    The estimator is written with :mod:`skops.io`; the torch networks inside
    it as tensors. The file is written beside ``path`` and moved there when
    complete.

    Parameters
    ----------
    model : estimator
        A fitted estimator or pipeline of sklearn_mls and scikit-learn
        classes holding NumPy and SciPy data (skorch nets of sklearn_mls
        included).
    path : str or Path
    metadata : dict, default=None
        JSON-serialisable extra information (training data, parameters,
        ...); NumPy numbers and arrays are stored as numbers and lists, paths
        as strings, and any other type raises ``TypeError``.
    compress : int, default=3
        zip (deflate) compression level of the estimator, 0 to 9.

    Returns
    -------
    Path

    Raises
    ------
    ModelFileError
        The model holds a type a model file does not load (named).
    ValueError
        ``path`` is a pipe, device or socket (it is not replaced).

    Examples
    --------
    >>> import os, tempfile
    >>> from sklearn.tree import DecisionTreeClassifier
    >>> tree = DecisionTreeClassifier().fit([[0], [1]], ["a", "b"])
    >>> path = save_model(tree, os.path.join(tempfile.mkdtemp(), "m.mls"))
    >>> model, header = load_model(path)
    >>> model.predict([[1]]), header["classes"]
    (array(['b'], dtype='<U1'), ['a', 'b'])
    """
    sio = _skops_io()

    if isinstance(compress, bool) or compress not in range(10):
        raise ValueError(f"compress must be an integer in [0, 9], got {compress!r}.")
    path = Path(path)
    weights = []
    net_class = _skorch_net_class()
    stripped = model
    if net_class is not None:
        stripped = _replace(
            model,
            lambda o: _net_record(o, weights) if isinstance(o, net_class) else None,
            {},
        )
    _check_attributes(stripped, f"cannot save {type(model).__name__}")
    try:
        blob = sio.dumps(
            stripped,
            compression=zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED,
            compresslevel=compress or None,
        )
    except (TypeError, ValueError, NotImplementedError) as exc:
        raise ModelFileError(f"cannot save {type(model).__name__}: {exc}") from exc
    _, refused = _audit(blob)
    if refused:
        raise ModelFileError(
            f"cannot save {type(model).__name__}: it holds "
            f"{', '.join(refused)}, which model files do not load (only classes "
            "defined in sklearn_mls and scikit-learn, and the NumPy and SciPy "
            "types skops stores)."
        )
    tensors = b""
    if weights:
        import torch

        buf = io.BytesIO()
        torch.save(weights, buf)
        tensors = buf.getvalue()
    header = {
        "format": _FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "versions": _versions(),
        "estimator": type(model).__name__,
        "steps": [str(name) for name, *_ in getattr(model, "steps", [])],
        "classes": _classes_of(model),
        "metadata": metadata or {},
        "payload": {"skops": len(blob), "torch": len(tensors)},
    }
    text = json.dumps(header, default=_json_value).encode("utf-8")
    if len(text) > MAX_HEADER_BYTES:
        raise ModelFileError(
            f"cannot save: the header ({len(text)} bytes, mostly metadata) is "
            f"larger than {MAX_HEADER_BYTES} bytes."
        )

    def write(fh):
        fh.write(MAGIC)
        fh.write(struct.pack("<Q", len(text)))
        fh.write(text)
        fh.write(blob)
        fh.write(tensors)

    if temporary_for(path) == Path(path):  # a caller's temporary already
        with open(path, "wb") as fh:
            write(fh)
        return path
    with OutputGroup() as out, open(out.path(path, kind="model file"), "wb") as fh:
        write(fh)
    return path


# ----------------------------------------------------------------- loading
def _read_exact(fh, n, path, what):
    data = fh.read(n)
    if len(data) != n:
        raise ModelFileError(f"{path} is truncated ({what} cut short).")
    return data


def _load_estimator(blob, path):
    """The estimator of a skops blob, built only when the policy allows
    every type it names.

    skops is given the types of the schema that the policy allows as
    trusted (beyond its defaults) and refuses any other, before it builds
    anything; only then (a refused file) are the types sorted into allowed
    and refused for the message, which needs a second pass over the blob.
    """
    sio = _skops_io()
    from skops.io.exceptions import UntrustedTypesFoundException

    try:
        with zipfile.ZipFile(io.BytesIO(blob)) as zf:
            _check_unpacked_size(zf, len(blob), path)
            nodes = _schema_nodes(zf)
        trusted = [name for name, loaders in nodes.items() if _allowed(name, loaders)]
        return sio.loads(blob, trusted=trusted)
    except ModelFileError:
        raise
    except UntrustedTypesFoundException as exc:
        refused = _audit(blob)[1]
        if not refused:  # pragma: no cover - skops refused a type it listed
            raise ModelFileError(
                f"{path}: the model payload is damaged ({exc})."
            ) from None
        raise ModelFileError(
            f"{path} holds types that a model file may not load: "
            f"{', '.join(plain_text(n, 160) for n in refused)}. Only classes "
            "defined in sklearn_mls and scikit-learn and the NumPy and SciPy "
            "types skops stores are built; "
            "the file was not made by save_model or was tampered with."
        ) from None
    except Exception as exc:  # noqa: BLE001 - a damaged payload can raise anything
        raise ModelFileError(f"{path}: the model payload is damaged ({exc}).") from None


#: the most bytes the estimator's archive may unpack to: this many times its
#: packed size, or MAX_UNPACKED_BYTES when that is more (tree arrays pack
#: some 3-50 times; a crafted archive, thousands of times)
UNPACK_RATIO = 1000
MAX_UNPACKED_BYTES = 256 << 20


def _check_unpacked_size(zf, packed, path):
    """Refuse an archive that unpacks to far more than it holds (a small
    file that would fill the memory when read)."""
    total = sum(info.file_size for info in zf.infolist())
    if total > max(MAX_UNPACKED_BYTES, UNPACK_RATIO * packed):
        raise ModelFileError(
            f"{path}: the model payload unpacks to {total:,} bytes from "
            f"{packed:,}; a model file does not (it was tampered with)."
        )


def _load_weights(raw, path):
    import torch

    try:
        weights = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - refused or damaged tensors
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise ModelFileError(
            f"{path}: the network weights are damaged or not plain tensors "
            f"({plain_text(first, 160)})."
        ) from None
    if not isinstance(weights, list):
        raise ModelFileError(f"{path}: the network weights are damaged.")
    return weights


def load_model(path, *, check_versions=True):
    """Load a model saved by :func:`save_model`; no code stored in it runs.

    The header is checked first (structure, format, versions); the estimator
    is built only when every type it names is allowed (classes defined in
    sklearn_mls and scikit-learn, the NumPy and SciPy types skops stores);
    network weights are read as tensors only.

    Parameters
    ----------
    path : str or Path
    check_versions : bool, default=True
        Refuse files made with another minor version of sklearn_mls,
        scikit-learn or NumPy (fitted estimators do not survive those
        reliably).

    Returns
    -------
    model, header : estimator, dict

    Raises
    ------
    ModelFileError
        Not a model file, damaged, of the old pickle format or a newer one,
        saved with incompatible versions, or naming a type that is not
        allowed (the message says which and what to do).
    """
    path = Path(path)
    with open(path, "rb") as fh:
        header = _read_header(fh, path)
        problem = model_file_problem(header, path=path, check_versions=check_versions)
        if problem:
            raise ModelFileError(f"{path}: {problem}.")
        sizes = header["payload"]
        blob = _read_exact(fh, sizes["skops"], path, "estimator")
        raw = _read_exact(fh, sizes["torch"], path, "network weights")
    model = _load_estimator(blob, path)
    _check_attributes(model, path)
    weights = _load_weights(raw, path) if raw else []
    model = _replace(
        model,
        lambda o: _rebuild_net(o, weights, path) if isinstance(o, _Net) else None,
        {},
    )
    return model, header


def _load_pickle_model(path):
    """Unpickle a model file of the old format (runs code stored in it).

    Only ``sklearn-mls convert --trust-pickle`` calls this, for a file whose
    source the user trusts.
    """
    import joblib

    path = Path(path)
    with open(path, "rb") as fh:
        header = _read_header(fh, path)
        if header["format_version"] != PICKLE_FORMAT_VERSION:
            raise ModelFileError(
                f"{path} uses model format {header['format_version']}, not the "
                f"old pickle format {PICKLE_FORMAT_VERSION}."
            )
        problems = _incompatibilities(header["versions"])
        if problems:
            raise ModelFileError(
                f"{path} was saved with {', '.join(problems)}: install those "
                "versions to convert it, or retrain the model."
            )
        try:
            model = joblib.load(fh)
        except Exception as exc:  # noqa: BLE001 - a damaged pickle can raise anything
            raise ModelFileError(
                f"{path}: the model payload is damaged ({exc})."
            ) from exc
    return model, header
