"""Ragged containers of point segments.

A *segment* is one object's points, a float array ``(n_points, d)`` with the
columns ``x, y, z`` first. :class:`SegmentArray` stores a collection of them as
one flat ``(N, d)`` array plus ``offsets`` (length ``n_segments + 1``), so that
hot loops run on flat arrays, pickling is one buffer, and scikit-learn's
splitters index it like any other sample container.

:class:`RaggedArray` is the same machinery without the point contract; it holds
per-segment sets of local descriptors (the output of
:class:`~sklearn_mls.PFHExtractor`).
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["RaggedArray", "SegmentArray", "check_segments", "segment_geometry"]


def _as_offsets(offsets, n_rows):
    offsets = np.asarray(offsets)
    if offsets.ndim != 1 or offsets.size == 0:
        raise ValueError("offsets must be a non-empty 1-D array of length n + 1.")
    if not np.issubdtype(offsets.dtype, np.integer):
        raise TypeError(f"offsets must have an integer dtype, got {offsets.dtype}.")
    offsets = offsets.astype(np.int64, copy=False)
    if offsets[0] != 0 or offsets[-1] != n_rows:
        raise ValueError(
            f"offsets must start at 0 and end at the number of rows ({n_rows}), "
            f"got {offsets[0]} ... {offsets[-1]}."
        )
    if offsets.size > 1 and np.any(np.diff(offsets) < 0):
        raise ValueError("offsets must be non-decreasing.")
    return offsets


def sample_key(key, owner):
    """The one index of ``owner[key]``: ``key``, or ``key[0]`` of ``(key,)``
    and ``(key, ...)`` (scikit-learn's ``_safe_indexing`` calls
    ``array[key, ...]``).

    Parameters
    ----------
    key : object
        The index given to ``owner.__getitem__``.
    owner : object
        The sample container, named in the error.

    Returns
    -------
    key : object
        An integer, a slice, a boolean mask or integer indices.

    Raises
    ------
    IndexError
        For any other tuple: the containers take one index, along the samples.
    """
    if isinstance(key, tuple):
        if len(key) == 2 and key[1] is Ellipsis or len(key) == 1:
            return key[0]
        raise IndexError(
            f"{type(owner).__name__} takes one index (samples); got {key!r}."
        )
    return key


def integer_index(key, n, noun):
    """``key`` as a sample number in ``[0, n)`` when it is one integer, else None.

    Parameters
    ----------
    key : object
        The index; a negative integer counts from the end, a bool is no
        integer here.
    n : int
        Number of samples of the container.
    noun : str
        What the samples are called in the error (``"segments"``).

    Returns
    -------
    i : int or None

    Raises
    ------
    IndexError
        For an integer out of bounds.
    """
    if isinstance(key, np.ndarray) and key.ndim == 0 and key.dtype.kind in "iu":
        key = key.item()  # a 0-d integer array indexes like its integer
    if not isinstance(key, numbers.Integral) or isinstance(key, bool):
        return None
    i = int(key)
    if i < -n or i >= n:
        raise IndexError(f"index {i} is out of bounds for {n} {noun}.")
    return i + n if i < 0 else i


def array_indices(key, n, noun, owner):
    """The sample indices, in ``[0, n)``, of a boolean mask or integer indices.

    Parameters
    ----------
    key : array-like of bool of shape (n,), or array-like of int
        The index; negative integers count from the end.
    n : int
        Number of samples of the container.
    noun : str
        What the samples are called in the errors (``"segments"``).
    owner : object
        The sample container, named in the errors.

    Returns
    -------
    indices : ndarray of int64

    Raises
    ------
    IndexError
        For a mask of another length, non-integer indices or an index out of
        bounds.
    """
    key = np.asarray(key)
    if key.dtype == bool:
        if key.shape != (n,):
            raise IndexError(
                f"boolean index of shape {key.shape} does not match {n} {noun}."
            )
        return np.flatnonzero(key)
    if key.size == 0 and key.dtype == np.float64 and key.ndim == 1:
        return np.empty(0, dtype=np.int64)  # ``[]``, as NumPy takes it
    if not np.issubdtype(key.dtype, np.integer):
        raise IndexError(
            f"{type(owner).__name__} indices must be integers, slices or boolean "
            f"masks, got dtype {key.dtype}."
        )
    if key.ndim != 1:
        raise IndexError(
            f"{type(owner).__name__} indices must be 1-D, got shape {key.shape}."
        )
    if key.size == 0:
        return np.empty(0, dtype=np.int64)
    key = key.astype(np.int64, copy=False)
    if key.min() < -n or key.max() >= n:
        raise IndexError(f"an index is out of bounds for {n} {noun}.")
    return np.where(key < 0, key + n, key)


class RaggedArray:
    """A collection of variable-length 2-D blocks with a common column count.

    Parameters
    ----------
    data : array-like of shape (n_rows, n_columns)
        All blocks concatenated along the first axis.
    offsets : array-like of int, shape (n_blocks + 1,)
        Block ``i`` is ``data[offsets[i]:offsets[i + 1]]``.
    columns : sequence of str, default=None
        Column names; ``None`` gives ``("c0", "c1", ...)``.

    Notes
    -----
    Indexing follows NumPy: an integer gives one block (a view of ``data``);
    a slice, an integer array or a boolean mask gives a new container of the
    same type. ``len``, ``shape == (n_blocks,)`` and ``ndim == 1`` make it
    a sample container for scikit-learn's ``_safe_indexing``.
    """

    __slots__ = ("_data", "_offsets", "_columns")

    def __init__(self, data, offsets, columns=None):
        data = np.asarray(data)
        if data.ndim != 2:
            raise ValueError(f"data must be 2-D, got an array of shape {data.shape}.")
        self._data = data
        self._offsets = _frozen(_as_offsets(offsets, data.shape[0]))
        self._columns = self._resolve_columns(columns, data.shape[1])

    # ------------------------------------------------------------------ basics
    @classmethod
    def _default_columns(cls, n_columns):
        return tuple(f"c{i}" for i in range(n_columns))

    @classmethod
    def _resolve_columns(cls, columns, n_columns):
        if columns is None:
            return cls._default_columns(n_columns)
        if isinstance(columns, str):
            raise TypeError(
                f"columns must be a sequence of names, got the string {columns!r}."
            )
        columns = tuple(str(c) for c in columns)
        if len(columns) != n_columns:
            raise ValueError(
                f"columns has {len(columns)} names for {n_columns} data columns."
            )
        return columns

    @property
    def data(self):
        """The flat ``(n_rows, n_columns)`` array of all blocks."""
        return self._data

    @property
    def offsets(self):
        """Start of each block in :attr:`data`, plus the end; length ``n + 1``."""
        return self._offsets

    @property
    def columns(self):
        """Column names, a tuple of str."""
        return self._columns

    @property
    def lengths(self):
        """Number of rows of each block, an int64 array of shape ``(n,)``."""
        return np.diff(self._offsets)

    @property
    def shape(self):
        return (len(self._offsets) - 1,)

    @property
    def ndim(self):
        return 1

    @property
    def dtype(self):
        return self._data.dtype

    @property
    def n_columns(self):
        return self._data.shape[1]

    @property
    def n_rows(self):
        return self._data.shape[0]

    def __len__(self):
        return len(self._offsets) - 1

    def __iter__(self):
        data, off = self._data, self._offsets
        for i in range(len(off) - 1):
            yield data[off[i] : off[i + 1]]

    def __repr__(self):
        name = type(self).__name__
        n = len(self)
        return (
            f"{name}(n={n}, rows={self.n_rows}, columns={list(self._columns)}, "
            f"dtype={self.dtype})"
        )

    def row_ids(self):
        """Index of the block each row belongs to, shape ``(n_rows,)``."""
        return np.repeat(np.arange(len(self), dtype=np.int64), self.lengths)

    # ---------------------------------------------------------------- indexing
    def __getitem__(self, key):
        key = sample_key(key, self)
        n = len(self)
        i = integer_index(key, n, "segments")
        if i is not None:
            return self._data[self._offsets[i] : self._offsets[i + 1]]
        if isinstance(key, slice):
            start, stop, step = key.indices(n)
            if step == 1:
                stop = max(stop, start)
                lo, hi = self._offsets[start], self._offsets[stop]
                return self._new(
                    self._data[lo:hi], self._offsets[start : stop + 1] - lo
                )
            return self._take(np.arange(start, stop, step, dtype=np.int64))
        return self._take(array_indices(key, n, "segments", self))

    def _new(self, data, offsets):
        obj = object.__new__(type(self))
        obj._data = data
        obj._offsets = _frozen(np.ascontiguousarray(offsets, dtype=np.int64))
        obj._columns = self._columns
        return obj

    def _take(self, idx):
        starts = self._offsets[idx]
        lens = self._offsets[idx + 1] - starts
        new_off = np.zeros(idx.size + 1, dtype=np.int64)
        np.cumsum(lens, out=new_off[1:])
        total = int(new_off[-1])
        # gather row indices without a per-segment Python loop
        rows = np.arange(total, dtype=np.int64)
        rows += np.repeat(starts - new_off[:-1], lens)
        return self._new(self._data[rows], new_off)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_list(cls, blocks, columns=None, dtype=None):
        """Build from a sequence of 2-D arrays with a common column count.

        Parameters
        ----------
        blocks : sequence of array-like of shape (n_i, d)
        columns : sequence of str, default=None
        dtype : dtype, default=None
            Result dtype; ``None`` keeps the common NumPy result type.

        Returns
        -------
        RaggedArray or SegmentArray
        """
        arrays = []
        for i, b in enumerate(blocks):
            a = np.asarray(b) if dtype is None else np.asarray(b, dtype=dtype)
            if a.ndim == 1 and a.size == 0:
                a = a.reshape(0, arrays[0].shape[1] if arrays else 0)
            if a.ndim != 2:
                raise ValueError(
                    f"segment {i} must be a 2-D array (n_points, d), got shape "
                    f"{a.shape}."
                )
            arrays.append(a)
        if not arrays:
            d = len(columns) if columns is not None else cls._min_columns()
            return cls(np.empty((0, d), dtype=dtype or np.float64), [0], columns)
        widths = {a.shape[1] for a in arrays if a.shape[0]} or {arrays[0].shape[1]}
        if len(widths) > 1:
            ref = next(i for i, a in enumerate(arrays) if a.shape[0])
            first = arrays[ref].shape[1]
            bad = next(
                i for i, a in enumerate(arrays) if a.shape[0] and a.shape[1] != first
            )
            raise ValueError(
                f"segment {bad} has {arrays[bad].shape[1]} columns, segment {ref} "
                f"has {first}: all segments must have the same columns."
            )
        d = widths.pop()
        arrays = [a if a.shape[0] else a.reshape(0, d) for a in arrays]
        lens = np.fromiter(
            (a.shape[0] for a in arrays), dtype=np.int64, count=len(arrays)
        )
        offsets = np.zeros(len(arrays) + 1, dtype=np.int64)
        np.cumsum(lens, out=offsets[1:])
        data = np.concatenate(arrays, axis=0)
        return cls(data, offsets, columns)

    @classmethod
    def _min_columns(cls):
        return 0

    def to_list(self):
        """Blocks as a list of arrays (views of :attr:`data`)."""
        return list(self)

    @classmethod
    def concatenate(cls, parts):
        """Concatenate containers (same columns) into one, in order."""
        parts = list(parts)
        if not parts:
            raise ValueError("need at least one container to concatenate.")
        # a part without rows (an empty start of an accumulation) decides
        # neither the columns nor the type
        full = [p for p in parts if p.n_rows] or parts[:1]
        ref = parts.index(full[0])
        cols = full[0].columns
        for k, p in enumerate(parts):
            if p.columns != cols and p.n_rows:
                raise ValueError(
                    f"part {k} has columns {p.columns}, part {ref} has {cols}."
                )
        data = np.concatenate([p.data for p in full], axis=0)
        offs = [parts[0].offsets]
        base = parts[0].offsets[-1]
        for p in parts[1:]:
            offs.append(p.offsets[1:] + base)
            base += p.offsets[-1]
        return type(full[0])(data, np.concatenate(offs), cols)

    def with_data(self, data, columns=None):
        """A container with the same offsets and new row data.

        ``data`` must have :attr:`n_rows` rows (it is not copied).
        """
        data = np.asarray(data)
        if data.ndim != 2 or data.shape[0] != self.n_rows:
            raise ValueError(
                f"data must have shape ({self.n_rows}, d), got {data.shape}."
            )
        cols = (
            columns
            if columns is not None
            else (self._columns if data.shape[1] == self.n_columns else None)
        )
        return type(self)(data, self._offsets, cols)

    def copy(self):
        """A deep copy."""
        return self._new(self._data.copy(), self._offsets.copy())

    def astype(self, dtype, copy=True):
        """A container with the data cast to ``dtype``."""
        return self._new(self._data.astype(dtype, copy=copy), self._offsets)

    # ----------------------------------------------------------------- pickling
    def __reduce__(self):
        return (_rebuild, (type(self), self._data, self._offsets, self._columns))

    def __array__(self, dtype=None, copy=None):
        if dtype is not None and np.dtype(dtype) != np.dtype(object):
            raise TypeError(
                f"a {type(self).__name__} is ragged; it converts only to a 1-D "
                "object array of its blocks."
            )
        out = np.empty(len(self), dtype=object)
        for i, b in enumerate(self):
            out[i] = b
        return out

    def __eq__(self, other):
        return NotImplemented

    __hash__ = None
    # NumPy does not broadcast a comparison into the blocks (``seg == arr``
    # is False, as for any two unrelated objects)
    __array_ufunc__ = None

    def equals(self, other):
        """True when ``other`` has the same type, offsets, columns and data."""
        return (
            type(other) is type(self)
            and self._columns == other._columns
            and np.array_equal(self._offsets, other._offsets)
            and np.array_equal(
                self._data, other._data, equal_nan=self._data.dtype.kind in "fc"
            )
        )


def _frozen(offsets):
    """A read-only view of ``offsets``: containers share them (slices,
    casts), so no one may write through one of them."""
    view = offsets.view()
    view.flags.writeable = False
    return view


def _rebuild(cls, data, offsets, columns):
    obj = object.__new__(cls)
    obj._data = data
    obj._offsets = _frozen(np.asarray(offsets, dtype=np.int64))
    obj._columns = columns
    return obj


class SegmentArray(RaggedArray):
    """A collection of point segments: one flat ``(N, d)`` array plus offsets.

    Segment ``i`` is ``points[offsets[i]:offsets[i + 1]]``; its first three
    columns are ``x, y, z`` (metres, z up), optional attributes follow.

    Parameters
    ----------
    points : array-like of float, shape (n_points, d), d >= 3
        All segments' points, concatenated.
    offsets : array-like of int, shape (n_segments + 1,)
        Start of each segment in ``points``, then the total.
    columns : sequence of str, default=None
        Column names; default ``("x", "y", "z", "attr3", ...)``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import SegmentArray
    >>> seg = SegmentArray.from_list([np.zeros((4, 3)), np.ones((2, 3))])
    >>> len(seg), seg.shape, seg.lengths.tolist()
    (2, (2,), [4, 2])
    >>> seg[1].shape
    (2, 3)
    >>> seg[[1, 1, 0]].lengths.tolist()
    [2, 2, 4]
    """

    __slots__ = ()

    def __init__(self, points, offsets, columns=None):
        points = np.asarray(points)
        if points.ndim != 2:
            raise ValueError(
                f"points must be 2-D (n_points, d), got shape {points.shape}."
            )
        if not np.issubdtype(points.dtype, np.floating):
            points = points.astype(np.float64)
        super().__init__(points, offsets, columns)

    @classmethod
    def _default_columns(cls, n_columns):
        base = ("x", "y", "z")[:n_columns]
        return base + tuple(f"attr{i}" for i in range(len(base), n_columns))

    @classmethod
    def _min_columns(cls):
        return 3

    @property
    def points(self):
        """The flat ``(n_points, d)`` array of all segments' points."""
        return self._data

    @property
    def n_points(self):
        """Total number of points."""
        return self._data.shape[0]

    def segment_ids(self):
        """Index of the segment each point belongs to, shape ``(n_points,)``."""
        return self.row_ids()

    def xyz(self):
        """The ``(n_points, 3)`` coordinate view."""
        return self._data[:, :3]

    def astype(self, dtype, copy=True):
        """A container with the points cast to the floating ``dtype``."""
        if not np.issubdtype(np.dtype(dtype), np.floating):
            raise TypeError(f"points are floating point; got dtype {dtype!r}.")
        return super().astype(dtype, copy=copy)


def _numeric_block(block, i, input_name, dtype=float):
    """``block`` (segment ``i`` of ``input_name``) as a numeric array
    (``dtype=None``: a float32 array stays float32, anything else becomes
    float64)."""
    if dtype is None:
        is32 = getattr(block, "dtype", None) == np.float32
        dtype = np.float32 if is32 else np.float64
    try:
        return np.asarray(block, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{input_name}: segment {i} is not a numeric array ({exc})."
        ) from None


def _from_blocks(cls, items, input_name, check, dtype=float):
    """``cls`` from a collection of per-segment arrays.

    Each item becomes a numeric array of ``dtype`` and is passed to
    ``check(a, i)`` (which raises for a bad segment ``i``); the
    ``ValueError`` of ``cls.from_list`` is prefixed with ``input_name``.
    """
    blocks = []
    for i, item in enumerate(items):
        a = _numeric_block(item, i, input_name, dtype)
        check(a, i)
        blocks.append(a)
    try:
        return cls.from_list(blocks)
    except ValueError as exc:
        raise ValueError(f"{input_name}: {exc}") from None


def _first_bad_row(ragged, ok):
    """Segment and in-segment row of the first ``False`` of ``ok`` (one flag
    per row of ``ragged``): ``(i, row)``, or ``None`` when all are ``True``."""
    if ok.all():
        return None
    row = int(np.flatnonzero(~ok)[0])
    i = int(np.searchsorted(ragged.offsets, row, side="right") - 1)
    return i, row - int(ragged.offsets[i])


def _bad_segment_error(input_name, i, problem, estimator):
    where = f" for {type(estimator).__name__}" if estimator is not None else ""
    return ValueError(f"{input_name}: segment {i} {problem}{where}.")


def check_finite_columns(seg, columns, what, *, estimator=None, input_name="X"):
    """Refuse NaN or infinity in further columns of validated segments.

    :func:`check_segments` checks ``x, y, z``; a stage that reads further
    columns (given normals, sensor positions) checks them with this.

    Parameters
    ----------
    seg : SegmentArray
    columns : sequence of int
        Column indices of ``seg`` to check.
    what : str
        What the columns hold, for the message (``"normals"``).
    estimator : estimator, default=None
        Named in the message.
    input_name : str, default="X"

    Raises
    ------
    ValueError
        Naming the input, the first bad segment and its point, and the
        columns.
    """
    cols = np.asarray(columns, dtype=np.int64)
    if cols.size == 0 or not len(seg):
        return
    vals = seg.points[:, cols]
    if np.isfinite(vals).all():
        return
    i, row = _first_bad_row(seg, np.isfinite(vals).all(axis=1))
    names = [seg.columns[c] for c in cols]
    raise _bad_segment_error(
        input_name, i, f"has non-finite {what} {names} (point {row})", estimator
    )


def check_segments(
    X,
    *,
    min_points=1,
    dtype=None,
    copy=False,
    estimator=None,
    input_name="X",
    allow_empty_collection=False,
):
    """Validate and convert segment input once, at an estimator's entry.

    Parameters
    ----------
    X : SegmentArray, list/tuple of arrays, or 1-D object array of arrays
        The segments; each of shape ``(n_points, d)``, ``d >= 3``.
    min_points : int, default=1
        The stage's minimum number of points per segment.
    dtype : dtype, default=None
        Cast the points to this floating dtype (``None`` keeps float32/64).
    copy : bool, default=False
        Force a copy of the points (the input is never modified either way).
    estimator : estimator instance, default=None
        Named in error messages.
    input_name : str, default="X"
        The argument's name, used in error messages.
    allow_empty_collection : bool, default=False
        Accept a collection of zero segments.

    Returns
    -------
    SegmentArray

    Raises
    ------
    ValueError
        Naming the segment index and the problem: empty, non-finite
        coordinates, fewer than 3 columns, fewer than ``min_points`` points.
    TypeError
        For input that is not a collection of arrays (e.g. one 2-D array).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import check_segments
    >>> check_segments([np.zeros((5, 3))]).lengths.tolist()
    [5]
    >>> check_segments([np.zeros((0, 3))])
    Traceback (most recent call last):
        ...
    ValueError: X: segment 0 is empty (0 points).
    """
    if dtype is not None and not np.issubdtype(np.dtype(dtype), np.floating):
        raise TypeError(f"dtype must be a floating dtype, got {dtype!r}.")
    if isinstance(X, SegmentArray):
        seg = X
    elif isinstance(X, RaggedArray):
        seg = SegmentArray(X.data, X.offsets)
    elif (isinstance(X, np.ndarray) and X.dtype != object) or (
        hasattr(X, "iloc") and getattr(X, "ndim", 1) == 2
    ):
        raise TypeError(
            f"{input_name} must be a collection of segments (SegmentArray, list of "
            f"(n_points, d) arrays or 1-D object array), got a "
            f"{'DataFrame' if hasattr(X, 'iloc') else 'numeric array'} of "
            f"shape {X.shape}. Wrap a single point cloud as [points]."
        )
    elif isinstance(X, (str, bytes, dict)):
        raise TypeError(
            f"{input_name} must be a SegmentArray or a list of (n_points, d) arrays, "
            f"got {type(X).__name__}."
        )
    elif isinstance(X, (Sequence, np.ndarray)) or (
        isinstance(X, Iterable) and not isinstance(X, (str, bytes, dict))
    ):

        def check_points(a, i):
            if a.ndim != 2:
                if a.size == 0:
                    raise _bad_segment_error(
                        input_name, i, "is empty (0 points)", estimator
                    )
                raise _bad_segment_error(
                    input_name,
                    i,
                    f"must be 2-D (n_points, d), got shape {a.shape}",
                    estimator,
                )
            if a.shape[1] < 3:
                raise _bad_segment_error(
                    input_name,
                    i,
                    f"has {a.shape[1]} columns; at least 3 (x, y, z) are needed",
                    estimator,
                )

        seg = _from_blocks(SegmentArray, X, input_name, check_points, dtype)
    else:
        raise TypeError(
            f"{input_name} must be a SegmentArray or a list of (n_points, d) arrays, "
            f"got {type(X).__name__}."
        )

    # cast first: the checks below see the values the caller gets (1e39 is
    # finite in float64, not in float32)
    if dtype is not None and seg.dtype != np.dtype(dtype):
        seg = seg.astype(dtype)
    elif dtype is None and seg.dtype not in (np.float32, np.float64):
        seg = seg.astype(np.float64)  # float16: as a list of blocks becomes
    elif copy and isinstance(X, RaggedArray):
        seg = seg.copy()
    n = len(seg)
    if n == 0 and not allow_empty_collection:
        raise ValueError(f"{input_name}: found 0 segments; at least 1 is required.")
    if seg.n_columns < 3:
        raise ValueError(
            f"{input_name}: segment 0 has {seg.n_columns} columns; at least 3 "
            "(x, y, z) are needed."
        )
    lens = seg.lengths
    if n:
        empty = np.flatnonzero(lens == 0)
        if empty.size:
            raise _bad_segment_error(
                input_name, int(empty[0]), "is empty (0 points)", estimator
            )
        few = np.flatnonzero(lens < min_points)
        if few.size:
            i = int(few[0])
            raise _bad_segment_error(
                input_name,
                i,
                f"has {lens[i]} points; this stage needs at least {min_points}",
                estimator,
            )
        xyz = seg.points[:, :3]
        if not np.isfinite(xyz).all():  # fast global test; locate only on failure
            i, row = _first_bad_row(seg, np.isfinite(xyz).all(axis=1))
            raise _bad_segment_error(
                input_name, i, f"has non-finite coordinates (point {row})", estimator
            )
    return seg


def segment_geometry(segments):
    """Centroid and bounding-box size (x, y, z) of every segment.

    Parameters
    ----------
    segments : SegmentArray or list of (n_points, >=3) arrays
        An empty :class:`SegmentArray` gives empty arrays.

    Returns
    -------
    centroid : ndarray of shape (n_segments, 3)
    size : ndarray of shape (n_segments, 3)
        Extent along x, y and z.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import SegmentArray, segment_geometry
    >>> seg = SegmentArray.from_list([np.array([[0.0, 0, 0], [2, 4, 6]])])
    >>> centroid, size = segment_geometry(seg)
    >>> centroid.tolist(), size.tolist()
    ([[1.0, 2.0, 3.0]], [[2.0, 4.0, 6.0]])
    """
    if not isinstance(segments, SegmentArray):
        segments = check_segments(segments, input_name="segments")
    xyz = np.asarray(segments.points[:, :3], dtype=np.float64)
    off = np.asarray(segments.offsets)
    n = np.diff(off)
    if not len(n):
        return np.zeros((0, 3)), np.zeros((0, 3))
    empty = np.flatnonzero(n == 0)
    if empty.size:  # a SegmentArray may hold one: it has no centroid
        raise _bad_segment_error("segments", int(empty[0]), "is empty (0 points)", None)
    ids = np.repeat(np.arange(len(n)), n)
    centroid = np.stack(
        [np.bincount(ids, xyz[:, d], minlength=len(n)) / n for d in range(3)], axis=1
    )
    lo = np.minimum.reduceat(xyz, off[:-1], axis=0)
    hi = np.maximum.reduceat(xyz, off[:-1], axis=0)
    return centroid, hi - lo
