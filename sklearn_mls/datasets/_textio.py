"""XYZ / CSV / TXT point files: delimiter sniffing, header handling, errors.

See :mod:`sklearn_mls.datasets._io` for the common reader conventions.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
from sklearn.utils import Bunch

from ._errors import PointCloudFileError

__all__ = ["read_xyz", "write_xyz"]


# -------------------------------------------------------------------- text
_DELIMS = (",", ";", "\t", "|")
_DEFAULT_NAMES = ("x", "y", "z")


def _is_float(tok):
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _split(line, delim):
    toks = line.split() if delim is None else line.split(delim)
    return [t.strip() for t in toks]


def _sniff(path, lines, delimiter):
    """Delimiter (None = whitespace) splitting every sampled line alike."""
    if delimiter is not None:
        return None if delimiter in (" ", "whitespace") else delimiter
    for d in _DELIMS:
        counts = {len(_split(ln, d)) for ln in lines}
        if len(counts) == 1 and counts.pop() > 1:
            if d == "\t" and {len(_split(ln, None)) for ln in lines} == {
                len(_split(lines[0], d))
            }:
                return None  # tabs that whitespace splits alike (spaces too)
            return d
    counts = {len(_split(ln, None)) for ln in lines}
    if len(counts) == 1:
        return None
    raise PointCloudFileError(
        path, "cannot tell the column delimiter (rows split unevenly); pass delimiter="
    )


def read_xyz(
    path,
    *,
    delimiter=None,
    header="infer",
    columns=None,
    xyz=None,
    comments="#",
):
    """Read an XYZ / CSV / TXT point file.

    Parameters
    ----------
    path : str or path-like
        Text file, one point per row.
    delimiter : str, default=None
        Column separator; ``None`` sniffs it from the first rows (comma,
        semicolon, tab, pipe, else whitespace).
    header : "infer", bool, default="infer"
        Whether the first non-comment row holds column names; ``"infer"``
        says yes when it has a token that is not a number.
    columns : sequence of str, default=None
        Column names for a file without a header (default ``x, y, z``, then
        ``c3, c4, ...``); overrides the header's names when given.
    xyz : sequence of 3 str, default=None
        Names of the coordinate columns; default the columns named ``x, y, z``
        (any case) when present, else the first three numeric columns.
    comments : str, default="#"
        Lines starting with it are skipped.

    Returns
    -------
    cloud : Bunch
        ``points`` (float64 ``(n, 3)``), ``attributes`` (dict of the other
        numeric columns, float64), ``header`` (dict: columns, delimiter,
        skipped_columns (non-numeric ones), has_header) and ``filename``.

    Raises
    ------
    PointCloudFileError
        Unparsable, ragged, empty or binary file, or non-finite coordinates.
        A first line holding just the point count (Leica PTS) is checked
        against the rows read. Other text has no length record, so a file
        cut inside its last row is detected only when the cut leaves that row
        short of columns.

    Examples
    --------
    >>> import tempfile, os
    >>> from sklearn_mls.datasets import read_xyz
    >>> path = os.path.join(tempfile.mkdtemp(), "obj.csv")
    >>> _ = open(path, "w").write("x,y,z,intensity\\n0,0,0,10\\n1,2,3,20\\n")
    >>> cloud = read_xyz(path)
    >>> cloud.points.tolist(), cloud.attributes["intensity"].tolist()
    ([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], [10.0, 20.0])
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"No such point file: {path!r}")
    head, skip = _read_head(path, comments)
    expected = None
    if len(head) > 1 and head[0].isdigit() and len(_split(head[1], delimiter)) >= 3:
        # Leica PTS style: a first line holding the point count
        expected = int(head[0])
        head = head[1:]
        skip += 1
    names, delim, has_header, sample = _columns(path, head, delimiter, header, columns)
    numeric = [i for i, t in enumerate(sample) if _is_float(t)]
    num_names = [names[i] for i in numeric]
    xyz_idx = _xyz_index(path, num_names, xyz)
    try:
        arr = np.loadtxt(
            path,
            delimiter=delim,
            skiprows=skip + int(has_header),
            usecols=numeric,
            comments=comments or None,
            dtype=np.float64,
            ndmin=2,
            encoding="utf-8-sig",
        )
    except (ValueError, UnicodeDecodeError, IndexError) as exc:
        first = skip + int(has_header)
        where = _first_bad_line(path, comments, first, delim, numeric)
        raise PointCloudFileError(
            path, where or f"unparsable point rows ({exc})"
        ) from exc
    if arr.shape[0] == 0:
        raise PointCloudFileError(path, "contains no points")
    if expected is not None and arr.shape[0] != expected:
        raise PointCloudFileError(
            path,
            f"truncated or padded: its first line declares {expected} points, "
            f"the file has {arr.shape[0]} rows",
        )
    pts = np.ascontiguousarray(arr[:, xyz_idx])
    if not np.all(np.isfinite(pts)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
        lines = _data_lines(path, comments, skip + int(has_header))
        line = next(itertools.islice(lines, bad, None))[0]
        raise PointCloudFileError(path, f"non-finite coordinates on line {line}")
    attrs = {
        num_names[j]: np.ascontiguousarray(arr[:, j])
        for j in range(len(num_names))
        if j not in xyz_idx
    }
    return Bunch(
        points=pts,
        attributes=attrs,
        header={
            "columns": names,
            "delimiter": " " if delim is None else delim,
            "has_header": has_header,
            "skipped_columns": [
                names[i] for i in range(len(names)) if i not in numeric
            ],
            "xyz": [num_names[j] for j in xyz_idx],
        },
        filename=path,
    )


def _data_lines(path, comments, first):
    """``(line number, text)`` of the data lines from line ``first`` on (0
    based; blank and comment lines left out, as the reader leaves them);
    read only to name a bad row."""
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        for k, line in enumerate(fh):
            s = line.strip()
            if k >= first and s and not (comments and s.startswith(comments)):
                yield k + 1, s


def _first_bad_line(path, comments, first, delim, numeric):
    """``"line N: ..."`` for the first data line that lacks a column or
    holds text where a number is read, else None."""
    need = max(numeric, default=-1) + 1
    for line, s in _data_lines(path, comments, first):
        toks = _split(s, delim)
        if len(toks) < need:
            return f"line {line} has {len(toks)} columns, fewer than {need}"
        for i in numeric:
            if not _is_float(toks[i]):
                return f"line {line}, column {i + 1}: {toks[i]!r} is not a number"
    return None


def _read_head(path, comments, n_lines=12):
    """The first non-comment lines of a text file and the lines before them."""
    head, skip = [], 0
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                s = line.strip()
                if not head and (not s or (comments and s.startswith(comments))):
                    skip += 1
                    continue
                if s and not (comments and s.startswith(comments)):
                    head.append(s)
                if len(head) >= n_lines:
                    break
    except UnicodeDecodeError as exc:
        raise PointCloudFileError(
            path, "not a text point file (binary content)"
        ) from exc
    if "\x00" in "".join(head):
        raise PointCloudFileError(path, "not a text point file (binary content)")
    if not head:
        raise PointCloudFileError(path, "contains no points")
    return head, skip


def _columns(path, head, delimiter, header, columns):
    """Column names, delimiter, whether a header row exists, a sample row."""
    first = head[0]
    if header == "infer":
        d0 = _sniff(path, head[1:] or head, delimiter)
        row1 = _split(first, d0)
        row2 = _split(head[1], d0) if len(head) > 1 else []
        if len(head) > 1 and len(row1) != len(row2):
            try:  # one delimiter for every line: row 1 is data of that shape
                d0 = _sniff(path, head, delimiter)
                row1, row2 = _split(first, d0), _split(head[1], d0)
            except PointCloudFileError:
                pass
        # a header names the columns where the rows hold numbers; a token
        # that is not a number in every row (a class name, a trailing
        # delimiter's empty field) is data
        text = [t != "" and not _is_float(t) for t in row1]
        if row2 and len(row2) == len(row1):
            has_header = any(t and _is_float(u) for t, u in zip(text, row2))
        else:
            has_header = any(text)
    else:
        has_header = bool(header)
    data_lines = head[1:] if has_header else head
    if not data_lines:
        raise PointCloudFileError(path, "contains no points (header only)")
    delim = _sniff(path, data_lines, delimiter)
    sample = _split(data_lines[0], delim)
    n_cols = len(sample)
    if has_header:
        names = _split(first, delim)
        if len(names) != n_cols:
            raise PointCloudFileError(
                path, f"header has {len(names)} names, rows have {n_cols} columns"
            )
    else:
        names = list(_DEFAULT_NAMES[:n_cols]) + [f"c{i}" for i in range(3, n_cols)]
    if columns is not None:
        columns = [str(c) for c in columns]
        if len(columns) != n_cols:
            raise ValueError(
                f"{path}: columns has {len(columns)} names for {n_cols} columns."
            )
        names = columns
    return names, delim, has_header, sample


def _xyz_index(path, num_names, xyz):
    """Positions (among the numeric columns) of the x, y, z columns."""
    if xyz is None:
        low = [n.lower() for n in num_names]
        if all(a in low for a in "xyz"):
            xyz_idx = [low.index(a) for a in "xyz"]
        else:
            xyz_idx = [0, 1, 2]
    else:
        xyz = [str(c) for c in xyz]
        missing = [c for c in xyz if c not in num_names]
        if len(xyz) != 3 or missing:
            raise ValueError(
                f"{path}: xyz must name 3 numeric columns of {num_names}; "
                f"missing {missing}."
            )
        xyz_idx = [num_names.index(c) for c in xyz]
    if len(num_names) < 3:
        raise PointCloudFileError(
            path, f"needs at least 3 numeric columns, found {len(num_names)}"
        )
    return xyz_idx


def write_xyz(
    path, points, attributes=None, *, delimiter=None, header=None, precision=6
):
    """Write points (and attribute columns) to a text file.

    Parameters
    ----------
    path : str or path-like
        Output file. A ``.csv`` suffix defaults to comma-separated with a
        header row; other suffixes to space-separated without one.
    points : array-like of shape (n_points, >=3)
        ``x, y, z`` first; further columns are written as ``c3, c4, ...``.
    attributes : dict of {str: array-like of shape (n_points,)}, default=None
        Extra columns, written after the points' columns in dict order.
    delimiter : str, default=None
        Column separator (see ``path``).
    header : bool, default=None
        Write a header row of column names (see ``path``).
    precision : int, default=6
        Decimals for floating columns; integer columns are written exactly.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_xyz, write_xyz
    >>> path = os.path.join(tempfile.mkdtemp(), "obj.xyz")
    >>> write_xyz(path, np.array([[0.5, 1, 2]]), {"label": np.array([3])})
    >>> open(path).read()
    '0.500000 1.000000 2.000000 3\\n'
    """
    path = os.fspath(path)
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must have shape (n_points, >=3), got {pts.shape}.")
    csv = Path(path).suffix.lower() == ".csv"
    if delimiter is None:
        delimiter = "," if csv else " "
    if header is None:
        header = csv
    names = list(_DEFAULT_NAMES) + [f"c{i}" for i in range(3, pts.shape[1])]
    cols = [pts[:, i] for i in range(pts.shape[1])]
    for k, v in (attributes or {}).items():
        v = np.asarray(v)
        if v.shape != (pts.shape[0],):
            raise ValueError(
                f"attributes[{k!r}] must have shape ({pts.shape[0]},), got {v.shape}."
            )
        if str(k) in names:
            raise ValueError(
                f"attributes[{k!r}]: a column of that name is written already "
                f"({', '.join(names)}); a file read back would lose one of them."
            )
        names.append(str(k))
        cols.append(v)
    fmts = []
    for c in cols:
        if c.dtype.kind in "iub":
            fmts.append("%d")
        elif c.dtype.kind == "f":
            fmts.append(f"%.{int(precision)}f")
        else:
            raise ValueError(f"columns must be numeric, got dtype {c.dtype}.")
    if all(c.dtype.kind == "f" for c in cols):
        table = np.column_stack(cols) if cols else pts
    else:
        table = np.rec.fromarrays(cols)
    np.savetxt(
        path,
        table,
        fmt=fmts,
        delimiter=delimiter,
        header=delimiter.join(names) if header else "",
        comments="",
        encoding="utf-8",
    )
