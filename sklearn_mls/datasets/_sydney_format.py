"""File layout of Sydney Urban Objects object files (binary and ASCII).

Each object comes as binary ``objects/*.bin`` and ASCII ``objects/*.csv``
with the same fields (the archive's README): ``t`` int64 (microseconds since
the epoch), ``intensity`` uint8, ``id`` uint8 (laser), ``x, y, z`` float32,
``azimuth`` float32 (radians), ``range`` float32 (metres), ``pid`` int32.
The binary records are packed, little-endian, 34 bytes each (comma's
``t,ub,ub,f,f,f,f,f,i``). The loader of the whole data set is in
:mod:`._sydney`.
"""

from __future__ import annotations

import os

import numpy as np
from sklearn.utils import Bunch

from ._io import PointCloudFileError, read_xyz

__all__ = ["SYDNEY_BIN_DTYPE", "SYDNEY_FIELDS", "read_sydney_bin", "read_sydney_csv"]

SYDNEY_FIELDS = ("t", "intensity", "id", "x", "y", "z", "azimuth", "range", "pid")
SYDNEY_BIN_DTYPE = np.dtype(
    {
        "names": list(SYDNEY_FIELDS),
        "formats": ["<i8", "u1", "u1", "<f4", "<f4", "<f4", "<f4", "<f4", "<i4"],
    }
)  # packed: itemsize 34
_FIELD_DTYPES = {
    n: SYDNEY_BIN_DTYPE.fields[n][0].newbyteorder("=") for n in SYDNEY_FIELDS
}


def _validate_records(path, pts, attrs):
    """Plausibility of decoded records: catches garbage of a valid size."""
    if not np.all(np.isfinite(pts)):
        raise PointCloudFileError(path, "non-finite coordinates (corrupt records)")
    rng, az = attrs["range"], attrs["azimuth"]
    if not (np.all(np.isfinite(rng)) and np.all(np.isfinite(az))):
        raise PointCloudFileError(path, "non-finite range/azimuth (corrupt records)")
    if np.any(rng < 0) or np.any(np.abs(az) > 4 * np.pi):
        raise PointCloudFileError(
            path, "range < 0 or |azimuth| > 4 pi: not Sydney object records"
        )
    if np.any(attrs["id"] > 63):
        raise PointCloudFileError(
            path, "laser id above 63 (the HDL-64E has 64 lasers): corrupt records"
        )


def read_sydney_bin(path, validate=True):
    """Read one Sydney Urban Objects binary object file (``objects/*.bin``).

    Parameters
    ----------
    path : str or path-like
        A file of packed little-endian 34-byte records
        ``t int64, intensity uint8, id uint8, x y z float32, azimuth float32,
        range float32, pid int32``.
    validate : bool, default=True
        Reject implausible records (non-finite values, negative range,
        ``|azimuth| > 4 pi``, laser id above 63), which is how garbage of a
        valid length shows.

    Returns
    -------
    cloud : Bunch
        ``points`` (float64 ``(n, 3)``), ``attributes`` (dict: ``t``,
        ``intensity``, ``id``, ``azimuth``, ``range``, ``pid`` with their
        file dtypes), ``filename``.

    Raises
    ------
    PointCloudFileError
        Empty file, a size that is not a whole number of records (truncated
        or not this layout), or implausible records (see ``validate``).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_sydney_bin
    >>> from sklearn_mls.datasets._sydney_format import SYDNEY_BIN_DTYPE
    >>> rec = np.zeros(2, dtype=SYDNEY_BIN_DTYPE)
    >>> rec["x"], rec["intensity"] = [1.5, 2.0], [7, 9]
    >>> path = os.path.join(tempfile.mkdtemp(), "car.0.1.bin")
    >>> rec.tofile(path)
    >>> cloud = read_sydney_bin(path)
    >>> cloud.points[:, 0].tolist(), cloud.attributes["intensity"].tolist()
    ([1.5, 2.0], [7, 9])
    """
    path = os.fspath(path)
    size = os.path.getsize(path)  # FileNotFoundError when missing
    rsize = SYDNEY_BIN_DTYPE.itemsize
    if size == 0:
        raise PointCloudFileError(path, "contains no points (empty file)")
    if size % rsize:
        raise PointCloudFileError(
            path,
            f"size {size} bytes is not a whole number of {rsize}-byte Sydney "
            f"records (truncated, or not the objects/*.bin layout)",
        )
    rec = np.fromfile(path, dtype=SYDNEY_BIN_DTYPE)
    if rec.shape[0] != size // rsize:  # pragma: no cover - defensive
        raise PointCloudFileError(path, "short read")
    with np.errstate(invalid="ignore"):  # garbage may hold signalling NaNs
        pts = np.column_stack([rec["x"], rec["y"], rec["z"]]).astype(np.float64)
    attrs = {
        n: rec[n].astype(_FIELD_DTYPES[n])
        for n in SYDNEY_FIELDS
        if n not in ("x", "y", "z")
    }
    if validate:
        _validate_records(path, pts, attrs)
    elif not np.all(np.isfinite(pts)):
        raise PointCloudFileError(path, "non-finite coordinates (corrupt records)")
    return Bunch(points=pts, attributes=attrs, filename=path)


def read_sydney_csv(path, validate=True):
    """Read one Sydney Urban Objects ASCII object file (``objects/*.csv``).

    The same nine comma-separated fields as :func:`read_sydney_bin` (a header
    row, when present, is skipped); returns the same Bunch, with the fields
    cast to their binary dtypes and the same ``validate`` checks.
    """
    path = os.fspath(path)
    try:
        cloud = read_xyz(
            path, delimiter=",", columns=SYDNEY_FIELDS, xyz=("x", "y", "z")
        )
    except PointCloudFileError:
        raise
    except ValueError as exc:
        raise PointCloudFileError(
            path, f"not the 9-field Sydney csv layout {SYDNEY_FIELDS} ({exc})"
        ) from exc
    attrs = cloud.attributes
    for n in list(attrs):
        attrs[n] = attrs[n].astype(_FIELD_DTYPES[n])
    if validate:
        _validate_records(path, cloud.points, attrs)
    return Bunch(points=cloud.points, attributes=attrs, filename=path)
