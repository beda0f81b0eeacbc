"""LAS class codes of labels (the table in :mod:`sklearn_mls.datasets._io`)."""

from __future__ import annotations

import re

import numpy as np

__all__ = [
    "ASPRS_CLASSES",
    "NON_OBJECT_CLASSES",
    "USER_CLASS_CODES",
    "class_codes",
    "point_class_indices",
    "segment_labels",
]


# ASPRS LAS 1.4 R15 standard point classes (table 17).
ASPRS_CLASSES = {
    0: "never_classified",
    1: "unclassified",
    2: "ground",
    3: "low_vegetation",
    4: "medium_vegetation",
    5: "high_vegetation",
    6: "building",
    7: "low_noise",
    8: "model_key_point",
    9: "water",
    10: "rail",
    11: "road_surface",
    12: "overlap",
    13: "wire_guard",
    14: "wire_conductor",
    15: "transmission_tower",
    16: "wire_connector",
    17: "bridge_deck",
    18: "high_noise",
}

# label -> ASPRS code for labels that have one.
_ASPRS_LABELS = {
    "never_classified": 0,
    "unclassified": 1,
    "__unlabeled__": 1,
    "unlabeled": 1,
    "ground": 2,
    "low_vegetation": 3,
    "grass": 3,
    "bush": 4,
    "shrub": 4,
    "medium_vegetation": 4,
    "tree": 5,
    "high_vegetation": 5,
    "vegetation": 5,
    "building": 6,
    "noise": 7,
    "low_noise": 7,
    "water": 9,
    "rail": 10,
    "road": 11,
    "road_surface": 11,
    "wire": 14,
    "wire_conductor": 14,
    "transmission_tower": 15,
    "bridge": 17,
    "bridge_deck": 17,
    "high_noise": 18,
}

# Stable user-range codes (64-255) for street objects without an ASPRS code.
USER_CLASS_CODES = {
    "car": 64,
    "pedestrian": 65,
    "pole": 66,
    "lamp_post": 67,
    "street_light": 68,
    "traffic_sign": 69,
    "traffic_light": 70,
    "fence": 71,
    "bicycle": 72,
    "cyclist": 73,
    "bus": 74,
    "truck": 75,
    "van": 76,
    "motorcycle": 77,
    "bench": 78,
    "trash_can": 79,
    "post": 80,
    "pillar": 81,
    "trunk": 82,
    "bollard": 83,
    "hydrant": 84,
    "ticket_machine": 85,
    "umbrella": 86,
    "wall": 87,
    "curb": 88,
}
_FIRST_FREE_CODE = 100
_CLASS_VLR_USER_ID = "sklearn_mls"
_CLASS_VLR_RECORD_ID = 1


def _next_unset(inv, start):
    """First index >= ``start`` with ``inv < 0`` (growing windows: the next
    new label is usually near), or ``None``."""
    step = 1 << 16
    while start < inv.size:
        window = inv[start : start + step] < 0
        if window.any():
            return start + int(window.argmax())
        start += step
        step *= 2
    return None


def _factorize_labels(labels, max_distinct=32):
    """``(sorted distinct labels, inverse)`` of a str array, exact.

    A scan has few classes: one vectorised comparison per distinct label
    (up to ``max_distinct``) is several times faster than ``np.unique``'s
    string sort on millions of points; more labels fall back to it. An
    object array of str is compared as it is (no conversion of every
    element to a fixed-width string); any other element falls back to
    ``str()`` of every element.
    """
    arr = np.asarray(labels).reshape(-1)
    if arr.dtype.kind not in "UO":
        arr = arr.astype(str)
    inv = np.full(arr.size, -1, dtype=np.intp)
    found, nxt = [], 0 if arr.size else None
    while nxt is not None:
        lab = arr[nxt]
        if len(found) >= max_distinct or not isinstance(lab, str):
            if arr.dtype.kind == "O":
                return _factorize_labels(arr.astype(str), max_distinct)
            uniq, inverse = np.unique(arr, return_inverse=True)
            return uniq, inverse.reshape(-1)
        inv[arr == lab] = len(found)
        found.append(str(lab))
        nxt = _next_unset(inv, nxt)
    found = np.asarray(found, dtype=str)
    order = np.argsort(found)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return found[order], rank[inv]


def point_class_indices(ground, index, labels, names=None):
    """Per-point classes of a segmented scan as ``(names, indices)``.

    The class of a point is its segment's label (``index >= 0``), else
    ``"ground"`` where ``ground`` is set, else ``"unclassified"``. Instead of
    one str object per point, this returns the sorted distinct classes
    present and an integer index into them per point: pass both to
    :func:`~sklearn_mls.datasets.write_las` as ``classification=indices,
    class_names=names`` and the file holds the same bytes as when written
    from the per-point labels, without their cost on millions of points.

    Parameters
    ----------
    ground : array-like of bool, shape (n_points,)
        Ground flag of each point.
    index : array-like of int, shape (n_points,)
        Segment of each point (-1: none).
    labels : array-like of str, shape (n_segments,)
        Class label of each segment.
    names : sequence of str, default=None
        The classes to index into, e.g. every class of a scan written chunk
        by chunk (:class:`~sklearn_mls.datasets.LasWriter` with
        ``class_names=names``); ``None``: the sorted classes present. A class
        present but not in ``names`` raises ``ValueError``.

    Returns
    -------
    names : list of str
        The classes present, sorted (or the ``names`` given).
    indices : ndarray of int16, shape (n_points,)
        Index into ``names`` of each point's class.

    Examples
    --------
    >>> from sklearn_mls.datasets import point_class_indices
    >>> names, idx = point_class_indices([True, False, False], [-1, 0, -1], ["car"])
    >>> names, idx.tolist()
    (['car', 'ground', 'unclassified'], [1, 0, 2])
    """
    ground = np.asarray(ground, dtype=bool).reshape(-1)
    index = np.asarray(index).reshape(-1)
    labels = np.asarray(labels, dtype=object).reshape(-1)
    if ground.shape != index.shape:
        raise ValueError(
            f"ground and index must have the same length, got {ground.shape[0]} "
            f"and {index.shape[0]}."
        )
    if index.size and int(index.max()) >= len(labels):
        raise ValueError(
            f"index holds segment {int(index.max())}, but there are only "
            f"{len(labels)} labels."
        )
    inside = index >= 0
    seg = index[inside]
    used = np.bincount(seg, minlength=len(labels)) > 0
    present = {str(lab) for lab in labels[used].tolist()}
    outside = ~inside
    if np.any(ground & outside):
        present.add("ground")
    if np.any(outside & ~ground):
        present.add("unclassified")
    if names is None:
        names = sorted(present)
    names = [str(name) for name in names]
    missing = sorted(present.difference(names))
    if missing:
        raise ValueError(f"names lacks the classes {missing} of these points.")
    pos = {name: i for i, name in enumerate(names)}
    seg_index = np.array([pos.get(str(lab), 0) for lab in labels.tolist()])
    indices = np.where(ground, pos.get("ground", 0), pos.get("unclassified", 0)).astype(
        np.int16
    )
    indices[inside] = seg_index[seg] if len(labels) else 0
    return names, indices


def _norm_label(label):
    return re.sub(r"[\s\-]+", "_", str(label).strip().lower())


def class_codes(labels, class_codes=None):
    """LAS class code of each label (the mapping :func:`write_las` uses).

    Parameters
    ----------
    labels : iterable of str
        Class labels.
    class_codes : dict of {str: int}, default=None
        Explicit codes that take precedence over the defaults.

    Returns
    -------
    mapping : dict of {str: int}
        Code of each distinct label: ASPRS code where one exists, else the
        stable user code of :data:`USER_CLASS_CODES`, else a free code from
        100 up (sorted label order).

    Examples
    --------
    >>> from sklearn_mls.datasets._io import class_codes
    >>> class_codes(["tree", "ground", "car", "kiosk"])
    {'car': 64, 'ground': 2, 'kiosk': 100, 'tree': 5}
    """
    explicit = {}
    for k, v in (class_codes or {}).items():
        v = int(v)
        if not 0 <= v <= 255:
            raise ValueError(f"class_codes[{k!r}] = {v} is outside 0..255.")
        explicit[str(k)] = v
    out, pending = {}, []
    for lab in sorted({str(lab) for lab in labels}):
        key = _norm_label(lab)
        if lab in explicit:
            out[lab] = explicit[lab]
        elif key in _ASPRS_LABELS:
            out[lab] = _ASPRS_LABELS[key]
        elif key in USER_CLASS_CODES:
            out[lab] = USER_CLASS_CODES[key]
        else:
            pending.append(lab)
    used = set(out.values()) | set(explicit.values())
    code = _FIRST_FREE_CODE
    for lab in pending:
        while code in used:
            code += 1
        if code > 255:
            raise ValueError(
                f"too many distinct class labels: no free LAS class code for {lab!r}."
            )
        out[lab] = code
        used.add(code)
    return dict(sorted(out.items()))


#: Class names that are never object labels: ground, noise, road surfaces
#: and "no class" (ASPRS codes 0, 1, 2, 7, 11 and 18 carry such names).
NON_OBJECT_CLASSES = frozenset(
    {
        "never_classified",
        "unclassified",
        "ground",
        "low_noise",
        "high_noise",
        "noise",
        "road",
        "road_surface",
        "curb",
        "sidewalk",
        "terrain",
        "__unlabeled__",
    }
)


def segment_labels(codes, index, n_segments, class_names=None, min_purity=0.5):
    """Label segments of a classified scan by the majority class of their points.

    A segment is kept when its most frequent class is an object class (not
    in :data:`NON_OBJECT_CLASSES`, by name, nor one of the ASPRS codes with
    such a name) and holds at least ``min_purity`` of its points.

    Parameters
    ----------
    codes : array-like of int, shape (n_points,)
        Class code of each point.
    index : array-like of int, shape (n_points,)
        Segment of each point (-1: none).
    n_segments : int
    class_names : dict of {int: str}, default=None
        Code -> name (e.g. a scan's ``class_names``); codes missing from it
        are named by :data:`ASPRS_CLASSES`, else ``"class_<code>"``.
    min_purity : float in [0, 1], default=0.5

    Returns
    -------
    keep : ndarray of int
        The labelled segments.
    labels : ndarray of str
        Their labels.

    Examples
    --------
    >>> import numpy as np
    >>> codes = np.array([2, 2, 5, 5, 5, 6])
    >>> index = np.array([0, 0, 1, 1, 1, 1])
    >>> keep, labels = segment_labels(codes, index, 2)
    >>> keep.tolist(), labels.tolist()
    ([1], ['high_vegetation'])
    """
    codes = np.asarray(codes).astype(np.int64)
    index = np.asarray(index).astype(np.int64)
    if not 0 <= min_purity <= 1:
        raise ValueError(f"min_purity must be in [0, 1], got {min_purity}.")
    n_segments = int(n_segments)
    if codes.ndim != 1 or index.shape != codes.shape:
        raise ValueError(
            f"codes and index must be 1-D of one length, got {codes.shape} and "
            f"{index.shape}."
        )
    bad = np.flatnonzero((index < -1) | (index >= n_segments))
    if bad.size:
        raise ValueError(
            f"index[{bad[0]}] = {index[bad[0]]} is not a segment: index holds -1 "
            f"(none) or 0 to n_segments - 1 = {n_segments - 1}."
        )
    if codes.size and codes.min() < 0:
        i = int(np.argmin(codes))
        raise ValueError(f"codes[{i}] = {codes[i]}: class codes are >= 0.")
    names = {
        **ASPRS_CLASSES,
        **{int(k): str(v) for k, v in (class_names or {}).items()},
    }
    order = np.argsort(index, kind="stable")
    bounds = np.searchsorted(index[order], np.arange(n_segments + 1))
    keep, labels = [], []
    for i in range(n_segments):
        c = codes[order[bounds[i] : bounds[i + 1]]]
        if len(c) == 0:
            continue
        vals, counts = np.unique(c, return_counts=True)
        j = int(np.argmax(counts))
        name = names.get(int(vals[j]), f"class_{int(vals[j])}")
        if name.lower() in NON_OBJECT_CLASSES or counts[j] < min_purity * len(c):
            continue
        keep.append(i)
        labels.append(name)
    return np.asarray(keep, dtype=np.int64), np.asarray(labels, dtype=str)
