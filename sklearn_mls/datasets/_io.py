"""Scene IO: LAS/LAZ (laspy, LAZ through lazrs) and XYZ/CSV text.

Readers return a :class:`sklearn.utils.Bunch` with

- ``points``: float64 coordinates ``(n_points, 3)``, scaled and offset (the
  real-world ``x, y, z``, in the file's unit);
- ``attributes``: a dict of per-point arrays (intensity, return number, GPS
  time, classification, extra dimensions, further text columns, ...);
- ``header``: a dict of file-level information (format, counts, scales,
  offsets, bounds, CRS as WKT when the file has one, ...);
- ``filename``.

A file that cannot be read - corrupt, truncated, not the format it claims -
raises :class:`PointCloudFileError` (a ``ValueError``) whose message starts
with the file name; a missing file raises the usual ``FileNotFoundError``.
No reader returns a silently shortened point set: LAS files are checked
against their header's point count before and after reading.

Class codes written by :func:`write_las`
----------------------------------------
Per-point classes go to the LAS ``classification`` field as ASPRS codes where
the ASPRS LAS 1.4 specification has one (:data:`ASPRS_CLASSES`); object
classes without one get stable codes in the user-definable range 64-255
(:data:`USER_CLASS_CODES`), and labels unknown to both get codes from 100 up,
in sorted label order. The full ``code -> label`` mapping of the file is
stored as JSON in a variable-length record (user id ``"sklearn_mls"``,
record id 1) and comes back as ``class_names`` from :func:`read_las`. Label
look-up ignores case and treats spaces and hyphens as underscores.

=====================  ====  =======================  ====
label                  code  label                    code
=====================  ====  =======================  ====
unclassified           1     car                      64
ground                 2     pedestrian               65
low_vegetation         3     pole                     66
bush, medium_veg.      4     lamp_post                67
tree, high_vegetation  5     street_light             68
building               6     traffic_sign             69
noise                  7     traffic_light            70
water                  9     fence                    71
rail                   10    bicycle ... (see table)  72+
road, road_surface     11    other labels             100+
=====================  ====  =======================  ====
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from functools import partial
from pathlib import Path

import numpy as np
from sklearn.utils import Bunch

from ..utils._atomic import temporary_for
from ..utils._spatial import morton_order
from ._errors import PointCloudFileError
from ._las_classes import (
    _CLASS_VLR_RECORD_ID,
    _CLASS_VLR_USER_ID,
    ASPRS_CLASSES,
    USER_CLASS_CODES,
    _factorize_labels,
    class_codes,
)
from ._las_layout import (
    LasLayout,
    carried_dimensions,
    check_las_records,
    check_las_size,
    crs_wkt,
    geokey_unit,
    linear_unit,
    template_header,
)
from ._las_records import KERNEL_POINTS as _KERNEL_POINTS
from ._las_records import dimension_arrays
from ._las_records import fill_record as _fill_record
from ._las_records import grow_header as _grow_header
from ._textio import read_xyz, write_xyz

__all__ = [
    "ASPRS_CLASSES",
    "LasWriter",
    "USER_CLASS_CODES",
    "PointCloudFileError",
    "carried_dimensions",
    "class_codes",
    "iter_las_chunks",
    "read_las",
    "read_xyz",
    "write_las",
    "write_xyz",
]


DEFAULT_LAS_ATTRIBUTES = (
    "intensity",
    "return_number",
    "number_of_returns",
    "gps_time",
    "classification",
)


# --------------------------------------------------------------------- LAS
_class_codes_fn = class_codes  # write_las's ``class_codes`` argument shadows it


def _laspy():
    try:
        import laspy
    except ImportError as exc:  # pragma: no cover - laspy is a requirement
        raise ImportError("reading LAS/LAZ needs laspy (pip install laspy).") from exc
    return laspy


_PASS_THROUGH = (MemoryError, FileNotFoundError, PermissionError, IsADirectoryError)


def _wrap(path, exc, what="not a readable LAS/LAZ file"):
    if isinstance(exc, (*_PASS_THROUGH, PointCloudFileError)):
        return exc
    return PointCloudFileError(path, f"{what} ({type(exc).__name__}: {exc})")


def _header_info(header, path):
    crs = None
    for vlr in list(header.vlrs) + list(getattr(header, "evlrs", None) or []):
        if type(vlr).__name__ == "WktCoordinateSystemVlr" and getattr(
            vlr, "string", ""
        ):
            crs = vlr.string
            break
    if crs is None:
        try:  # GeoTIFF keys need pyproj; optional
            parsed = header.parse_crs()
            crs = parsed.to_wkt() if parsed is not None else None
        except Exception:  # noqa: BLE001 - pyproj missing or keys unparsable
            crs = None
    unit = linear_unit(crs) if crs else geokey_unit(header)
    class_map = {}
    for vlr in header.vlrs:
        if (
            getattr(vlr, "user_id", "") == _CLASS_VLR_USER_ID
            and getattr(vlr, "record_id", None) == _CLASS_VLR_RECORD_ID
        ):
            try:
                payload = json.loads(bytes(vlr.record_data).decode("utf-8"))
                class_map = {int(k): str(v) for k, v in payload["classes"].items()}
            except (ValueError, KeyError, TypeError, AttributeError) as exc:
                raise PointCloudFileError(
                    path, f"its sklearn_mls class-code record is corrupt ({exc})"
                ) from exc
    pf = header.point_format
    date = header.creation_date
    return {
        "path": os.fspath(path),
        "version": str(header.version),
        "point_format": int(pf.id),
        "point_count": int(header.point_count),
        "point_record_size": int(pf.size),
        "dimensions": list(pf.dimension_names),
        "extra_dimensions": list(pf.extra_dimension_names),
        "scales": np.asarray(header.scales, dtype=np.float64).copy(),
        "offsets": np.asarray(header.offsets, dtype=np.float64).copy(),
        "mins": np.asarray(header.mins, dtype=np.float64).copy(),
        "maxs": np.asarray(header.maxs, dtype=np.float64).copy(),
        "crs": crs,
        "unit": unit,
        "system_identifier": str(header.system_identifier),
        "generating_software": str(header.generating_software),
        "creation_date": date.isoformat() if date is not None else None,
        "vlrs": [(v.user_id, int(v.record_id), v.description) for v in header.vlrs],
        "class_codes": class_map,
        "compressed": bool(header.are_points_compressed),
    }


def _resolve_attributes(attributes, dims, path):
    xyz = {"X", "Y", "Z", "x", "y", "z"}
    if attributes is None:
        return []
    if isinstance(attributes, str):
        if attributes == "default":
            return [a for a in DEFAULT_LAS_ATTRIBUTES if a in dims]
        if attributes == "all":
            return [d for d in dims if d not in xyz]
        attributes = [attributes]
    attributes = list(attributes)
    missing = [a for a in attributes if a not in dims]
    if missing:
        raise ValueError(
            f"{path}: no dimension {missing} in this file; available: "
            f"{[d for d in dims if d not in xyz]}."
        )
    return [a for a in attributes if a not in xyz]


def _points_of(pts, header):
    """Scaled ``(n, 3)`` float64 coordinates, filled column by column (no
    per-axis float temporaries, no stacking copy); one compiled pass for
    large records."""
    if len(pts) >= _KERNEL_POINTS:
        from ._las_kernels import scaled_points

        arr = pts.array
        scales = np.asarray(header.scales, dtype=np.float64)
        offsets = np.asarray(header.offsets, dtype=np.float64)
        return scaled_points(arr["X"], arr["Y"], arr["Z"], scales, offsets)
    out = np.empty((len(pts), 3))
    for axis, dim in enumerate("XYZ"):
        col = out[:, axis]
        np.multiply(pts.array[dim], header.scales[axis], out=col)
        col += header.offsets[axis]
    return out


def _class_names(info, attrs):
    names = {}
    if "classification" in attrs:
        cls = attrs["classification"]
        if cls.dtype == np.uint8:  # the codes present, without a sort
            present = np.flatnonzero(np.bincount(cls, minlength=256))
        else:
            present = np.unique(cls)
        for c in present.tolist():
            if int(c) in ASPRS_CLASSES:
                names[int(c)] = ASPRS_CLASSES[int(c)]
    names.update(info["class_codes"])
    return names


@contextmanager
def _open_checked(path, attributes):
    """Open a LAS/LAZ file and check its header and the requested attributes.

    Yields the open laspy reader, the header as :func:`las_header` reports
    it and the attribute names to read; the reader is closed on exit.
    Failures raise :class:`PointCloudFileError` naming the file.
    """
    laspy = _laspy()
    if not os.path.exists(path):
        raise FileNotFoundError(f"No such LAS/LAZ file: {path!r}")
    check_las_records(path)
    try:
        reader = laspy.open(path)
    except Exception as exc:  # noqa: BLE001 - every parser failure is reported
        raise _wrap(path, exc) from exc
    with reader:
        try:
            info = _header_info(reader.header, path)
            check_las_size(path, reader.header)
        except Exception as exc:  # noqa: BLE001
            raise _wrap(path, exc) from exc
        names = _resolve_attributes(attributes, info["dimensions"], path)
        yield reader, info, names


def read_las(path, attributes="default", *, sort=None, sort_cell=None):
    """Read a LAS or LAZ file into coordinates and per-point attributes.

    Parameters
    ----------
    path : str or path-like
        A ``.las`` or ``.laz`` file (LAZ needs the ``lazrs`` package).
    attributes : "default", "all", None or sequence of str, default="default"
        Dimensions to return besides the coordinates: ``"default"`` those of
        ``intensity, return_number, number_of_returns, gps_time,
        classification`` the file has; ``"all"`` every dimension, extra
        dimensions included; ``None`` none; or a list of names (an unknown
        name raises ``ValueError`` listing the available ones).
    sort : {None, "morton"}, default=None
        ``"morton"`` returns the points (and attributes) in Morton order,
        which speeds up later per-point stages (points near in space are
        near in memory); ``order`` in the result maps back to the file order.
    sort_cell : float, default=None
        Grid cell of the Morton sort (file units); ``None`` is the finest.

    Returns
    -------
    scan : Bunch
        ``points`` (float64, ``(n, 3)``, scaled real-world coordinates),
        ``attributes`` (dict name -> array of the file's dtype), ``header``
        (dict: version, point_format, point_count, scales, offsets, mins,
        maxs, crs (WKT or None), extra_dimensions, vlrs, ...),
        ``class_names`` (dict code -> label: ASPRS names of the codes present,
        overridden by the mapping :func:`write_las` stores), ``order``
        (``None``, or the file index of each returned point when sorted) and
        ``filename``.

    Raises
    ------
    PointCloudFileError
        The file is corrupt, truncated or not LAS/LAZ (message names it).
    FileNotFoundError
        The file does not exist.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_las, write_las
    >>> path = os.path.join(tempfile.mkdtemp(), "scan.las")
    >>> pts = np.array([[0.0, 0, 0], [1, 2, 3]])
    >>> write_las(path, pts, classification=["ground", "car"])
    >>> scan = read_las(path)
    >>> scan.points.tolist(), scan.attributes["classification"].tolist()
    ([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], [2, 64])
    >>> scan.class_names[64]
    'car'
    """
    if sort not in (None, "morton"):
        raise ValueError(f"sort must be None or 'morton', got {sort!r}.")
    path = os.fspath(path)
    with _open_checked(path, attributes) as (reader, info, names):
        header = reader.header
        try:
            pts = reader.read_points(header.point_count)
        except Exception as exc:  # noqa: BLE001
            raise _wrap(path, exc) from exc
    if len(pts) != header.point_count:
        raise PointCloudFileError(
            path,
            f"truncated: read {len(pts)} points, the header declares "
            f"{header.point_count}",
        )
    points = _points_of(pts, header)
    attrs = dimension_arrays(pts, names)
    order = None
    if sort == "morton" and len(points):
        order = morton_order(points, cell=sort_cell)
        points = points[order]
        attrs = {k: v[order] for k, v in attrs.items()}
    return Bunch(
        points=points,
        attributes=attrs,
        header=info,
        class_names=_class_names(info, attrs),
        order=order,
        filename=path,
    )


def las_header(path):
    """The header of a LAS/LAZ file as :func:`read_las` reports it (a dict:
    ``point_count``, ``mins``, ``maxs``, ``scales``, ``offsets``, ``crs``,
    ``dimensions``, ...), without reading any point."""
    laspy = _laspy()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"No such LAS/LAZ file: {path!r}")
    try:
        check_las_records(path)
        with laspy.open(path) as reader:
            return _header_info(reader.header, path)
    except PointCloudFileError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise _wrap(path, exc) from exc


def iter_las_chunks(path, chunk_size=1_000_000, attributes="default"):
    """Stream a LAS/LAZ file chunk by chunk (for files larger than memory).

    Parameters
    ----------
    path : str or path-like
        A ``.las`` or ``.laz`` file.
    chunk_size : int, default=1_000_000
        Points per chunk (the last one may be shorter).
    attributes : "default", "all", None or sequence of str, default="default"
        As in :func:`read_las`.

    Yields
    ------
    chunk : Bunch
        ``points`` (float64 ``(n, 3)``), ``attributes`` (dict), ``start`` and
        ``stop`` (the chunk's point range in the file), ``header`` (dict, as
        in :func:`read_las`) and ``filename``.

    Raises
    ------
    PointCloudFileError
        Corrupt or truncated file. An uncompressed LAS whose point block is
        shorter than its header declares is rejected before the first chunk;
        a truncated LAZ raises when the damaged chunk is reached.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import iter_las_chunks, write_las
    >>> path = os.path.join(tempfile.mkdtemp(), "scan.laz")
    >>> write_las(path, np.random.default_rng(0).uniform(0, 10, (2500, 3)))
    >>> [len(c.points) for c in iter_las_chunks(path, chunk_size=1000)]
    [1000, 1000, 500]
    """
    for header, info, names, start, pts in _record_chunks(path, chunk_size, attributes):
        yield _chunk_of(pts, header, info, names, start, os.fspath(path))


def _record_chunks(path, chunk_size, attributes, start=0, stop=None):
    """``(laspy header, header dict, names, first point, laspy record)``s of
    the points ``start .. stop - 1`` (``None``: to the end)."""
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}.")
    path = os.fspath(path)
    with _open_checked(path, attributes) as (reader, info, names):
        header = reader.header
        total = int(header.point_count)
        total = total if stop is None else min(total, int(stop))
        if start:
            reader.seek(start)
        while start < total:
            n = min(chunk_size, total - start)
            try:
                pts = reader.read_points(n)
            except Exception as exc:  # noqa: BLE001
                raise _wrap(
                    path, exc, f"corrupt or truncated near point {start}"
                ) from exc
            if len(pts) != n:
                raise PointCloudFileError(
                    path,
                    f"truncated: {start + len(pts)} points readable, the header "
                    f"declares {total}",
                )
            yield header, info, names, start, pts
            start += n


def _chunk_of(pts, header, info, names, start, path):
    """A chunk of :func:`iter_las_chunks` from a laspy record of its points."""
    points, attrs = _points_of(pts, header), dimension_arrays(pts, names)
    chunk = Bunch(points=points, attributes=attrs, start=start, stop=start + len(pts))
    chunk.update(header=info, filename=path)
    return chunk


_RGB = ("red", "green", "blue")
_RESERVED = ("x", "y", "z", "X", "Y", "Z", "classification", "segment_id")


class LasWriter:
    """Write a LAS/LAZ file chunk by chunk (scans larger than memory).

    The file layout (point format, extra dimensions, class-code table) is
    fixed by the first :meth:`write`; later chunks must carry the same
    attributes. With ``like=`` an input file, the output keeps its point
    format, version, scales, offsets, GPS-time encoding and VLRs (CRS
    included); see :func:`carried_dimensions` for the attributes to copy.
    The points go to a temporary file beside ``path`` (``.<name>.mls-partial-
    ...``), moved to ``path`` by :meth:`close`: a file already at ``path``
    stays as it was until the new one is complete. Use it as a context
    manager: leaving the block closes the file, and an exception inside the
    block deletes the temporary, so a half-written scan never looks complete
    and never replaces one.

    Parameters
    ----------
    path : str or path-like
        Output file; ``.laz`` writes compressed LAZ, anything else LAS.
    labels : sequence of str, default=None
        Every str class label the chunks may contain (their codes and the
        stored code table are fixed up front). ``None`` takes the labels of
        the first chunk; a later chunk with a new label then raises.
    class_names : sequence of str, default=None
        Names for integer class indices (``-1`` = unclassified).
    class_codes : dict of {str: int}, default=None
        Explicit label -> code overrides (see :func:`class_codes`).
    scale : float or sequence of 3 floats, default=None
        Coordinate resolution; default ``like``'s scales, else 0.001.
    offset : sequence of 3 floats, default=None
        Coordinate offset; default ``like``'s offsets, else the floor of the
        first chunk's minimum.
    point_format : int, default=None
        LAS point format; default ``like``'s (changed, with a
        :class:`~sklearn_mls.exceptions.LasFormatWarning`, only when class
        codes above 31 need a format >= 6), else 6, or 7 when colours are
        written.
    crs : str or pyproj.CRS, default=None
        Coordinate reference system (stored as OGC WKT; replaces ``like``'s
        CRS records).
    like : str, path-like or dict, default=None
        An input LAS/LAZ file (its path, or the ``header`` dict of
        :func:`read_las`, :func:`las_header` or :func:`iter_las_chunks`) whose
        layout the output keeps.

    Attributes
    ----------
    n_points_ : int
        Points written so far.
    class_table_ : dict of {int: str}
        The code -> label table stored in the file.
    header_ : laspy.LasHeader or None
        The file's layout, once the first chunk (:meth:`write` or
        :meth:`encode`) fixed it.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import LasWriter, read_las
    >>> path = os.path.join(tempfile.mkdtemp(), "big.laz")
    >>> with LasWriter(path, labels=["ground", "car"]) as w:
    ...     for k in range(3):
    ...         w.write(np.full((4, 3), k, dtype=float), ["ground"] * 3 + ["car"],
    ...                 segment_id=[-1, -1, -1, k])
    >>> scan = read_las(path, attributes=["classification", "segment_id"])
    >>> len(scan.points), scan.attributes["segment_id"].tolist()[-4:]
    (12, [-1, -1, -1, 2])
    """

    def __init__(
        self,
        path,
        *,
        labels=None,
        class_names=None,
        class_codes=None,
        scale=None,
        offset=None,
        point_format=None,
        crs=None,
        like=None,
    ):
        self.path = os.fspath(path)
        self.labels = labels
        self.class_names = class_names
        self.class_codes = class_codes
        self.scale = scale
        self.offset = offset
        self.point_format = point_format
        self.crs = crs
        self.like = like
        self._template = None
        self._layout = None
        self._writer = None
        self._header = None
        self._schema = None
        self._map = None
        self._lut = None
        self.n_points_ = 0
        self.class_table_ = {}

    # -------------------------------------------------------------- helpers
    def _setup_classes(self, first_cls):
        if self.class_names is not None:
            names = [str(c) for c in self.class_names]
            mapping = class_codes(names, self.class_codes)
            self._lut = np.array([mapping[n] for n in names] + [1], dtype=np.uint8)
        elif self.labels is not None:
            mapping = class_codes([str(c) for c in self.labels], self.class_codes)
        elif first_cls is not None and np.asarray(first_cls).dtype.kind in "OUS":
            mapping = class_codes(
                np.unique(np.asarray(first_cls).astype(str)), self.class_codes
            )
        else:
            mapping = {str(k): int(v) for k, v in (self.class_codes or {}).items()}
        self._map = mapping
        table = {}
        for lab, code in mapping.items():
            table[code] = f"{table[code]}|{lab}" if code in table else lab
        self.class_table_ = dict(sorted(table.items()))

    def _codes(self, classification, n):
        if classification is None:
            return np.ones(n, dtype=np.uint8)
        cls = np.asarray(classification)
        if cls.shape != (n,):
            raise ValueError(f"classification must have shape ({n},), got {cls.shape}.")
        if self._lut is not None:
            if not np.issubdtype(cls.dtype, np.integer):
                raise ValueError(
                    "with class_names, classification must hold integer indices "
                    "into class_names."
                )
            bad = (cls < -1) | (cls >= len(self._lut) - 1)
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"classification[{i}] = {cls[i]} is not an index into "
                    f"class_names (length {len(self._lut) - 1}; -1 means "
                    "unclassified)."
                )
            return self._lut[cls]
        if cls.dtype.kind in "OUS":
            labels, inverse = _factorize_labels(cls)
            unknown = [lab for lab in labels.tolist() if lab not in self._map]
            if unknown:
                raise ValueError(
                    f"class labels {unknown} were not declared: pass every label "
                    "with labels= (the code table is written with the header)."
                )
            lut = np.array([self._map[lab] for lab in labels.tolist()], dtype=np.uint8)
            return lut[inverse.reshape(-1)]
        if cls.dtype.kind == "b" or not np.issubdtype(cls.dtype, np.integer):
            raise ValueError(
                "classification must be integer codes or str labels, got dtype "
                f"{cls.dtype}."
            )
        if cls.size and (cls.min() < 0 or cls.max() > 255):
            raise ValueError("integer classification codes must lie in 0..255.")
        return cls.astype(np.uint8)

    def _scale_offset(self, bounds):
        """Resolved scale and offset: given, else ``like``'s, else defaults
        (``bounds``: the first chunk's per-axis ``(min, max)``, or ``None``)."""
        tmpl = self._template
        scale = self.scale
        if scale is None:
            scale = tmpl.scales if tmpl is not None else 0.001
        scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)).copy()
        if not np.all(scale > 0):
            raise ValueError(f"scale must be positive, got {scale}.")
        offset = self.offset
        if offset is None and tmpl is not None:
            offset = tmpl.offsets
        if offset is None:
            offset = np.floor(bounds[0]) if bounds is not None else np.zeros(3)
        offset = np.broadcast_to(np.asarray(offset, dtype=np.float64), (3,)).copy()
        return scale, offset

    def _start(self, pts, codes, attributes):
        """Fix the layout from the first chunk (before any byte is written)."""
        if self.like is not None and self._template is None:
            try:
                self._template = template_header(self.like)
            except (OSError, ValueError) as exc:
                msg = f"like={self.like!r}: cannot read it ({exc})."
                raise ValueError(msg) from exc
        max_code = max([int(codes.max()) if codes.size else 0, *self.class_table_])
        pf = self.point_format
        if pf is not None and int(pf) < 6 and max_code > 31:
            raise ValueError(
                f"point format {int(pf)} stores class codes 0..31 only; codes up "
                f"to {max_code} need point format >= 6."
            )
        has_rgb = any(k in attributes for k in _RGB)
        self._layout = LasLayout(self._template, pf, max_code, has_rgb, self.path)

    def _new_header(self, bounds, has_seg, fields, new):
        laspy = _laspy()
        scale, offset = self._scale_offset(bounds)
        extra = []
        if has_seg:
            extra.append(("segment_id", np.dtype(np.int32), "segment index (-1: none)"))
        for k, v in new.items():
            v = np.asarray(v)
            dt = v.dtype
            if dt.kind not in "iuf":
                raise ValueError(f"attributes[{k!r}] must be numeric, got {dt}.")
            if v.ndim == 2:  # an array dimension: laspy's "3f4" form
                dt = f"{v.shape[1]}{dt.kind}{dt.itemsize}"
            extra.append((k, dt, k[:31]))
        layout = self._layout
        header = layout.header(laspy, fields, extra, scale, offset)
        payload = {
            "format": "sklearn_mls class codes",
            "version": 1,
            "classes": {str(k): v for k, v in self.class_table_.items()},
        }
        layout.drop_records(header, _CLASS_VLR_USER_ID, _CLASS_VLR_RECORD_ID)
        header.vlrs.append(
            laspy.VLR(
                user_id=_CLASS_VLR_USER_ID,
                record_id=_CLASS_VLR_RECORD_ID,
                description="class code -> label (JSON)",
                record_data=json.dumps(payload).encode("utf-8"),
            )
        )
        wkt = None
        if self.crs is not None:
            layout.drop_crs(header)
            wkt = crs_wkt(self.crs)
        elif self._template is not None and not layout.has_wkt(header):
            wkt = layout.template_wkt() if layout.point_format >= 6 else None
        if wkt is not None:
            from laspy.vlrs.known import WktCoordinateSystemVlr

            header.vlrs.append(WktCoordinateSystemVlr(wkt))
        if layout.point_format >= 6 and layout.has_wkt(header):
            header.global_encoding.wkt = True
        return header

    @property
    def compressed(self):
        """Whether the file is LAZ (its name ends in ``.laz``)."""
        return Path(self.path).suffix.lower() == ".laz"

    @property
    def header_(self):
        return self._header

    def _open(self):
        if self._writer is None:
            self._partial = os.fspath(temporary_for(self.path))
            try:
                self._writer = _laspy().open(
                    self._partial,
                    mode="w",
                    header=self._header,
                    do_compress=self.compressed,
                )
            except OSError as exc:  # name the user's file, not the temporary
                raise type(exc)(exc.errno, exc.strerror, self.path) from None
            # the writer's statistics, grown as laspy grows them, faster
            header = self._writer.header
            header.grow = partial(_grow_header, header)

    # ------------------------------------------------------------------ API
    def write(self, points, classification=None, segment_id=None, attributes=None):
        """Append a chunk of points (arguments as for :meth:`encode`)."""
        rec = self._encode(points, classification, segment_id, attributes)
        self._open()
        if rec is not None:
            self._writer.write_points(rec)
            self.n_points_ += len(rec)

    def encode(self, points, classification=None, segment_id=None, attributes=None):
        """The laspy point record of a chunk, checked as :meth:`write`
        checks it but not written (``None`` for no point).

        The first chunk fixes the layout (``header_``); a writer that only
        encodes never opens its file and can be sent to other processes.

        Parameters
        ----------
        points : array-like of shape (n, >=3)
            Real-world ``x, y, z``.
        classification : array-like of shape (n,), default=None
            str labels, indices into ``class_names``, or LAS codes (as in
            :func:`write_las`); ``None`` writes 1 (unclassified).
        segment_id : array-like of int, shape (n,), default=None
            Per-point segment index (-1 = none); all chunks or none.
        attributes : dict of {str: array-like}, default=None
            Further dimensions; the same names in every chunk.
        """
        return self._encode(points, classification, segment_id, attributes)

    def _encode(self, points, classification, segment_id, attributes):
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] < 3:
            raise ValueError(
                f"points must have shape (n_points, >=3), got {pts.shape}."
            )
        pts = pts[:, :3]
        n = pts.shape[0]
        # one min/max pass serves the finiteness, range and offset checks
        # (NaN and inf reach the extremes)
        bounds = None
        if n:  # per column: several times faster than reducing over axis 0
            cols = [pts[:, i] for i in range(3)]
            bounds = (
                np.array([c.min() for c in cols]),
                np.array([c.max() for c in cols]),
            )
        if n and not (np.isfinite(bounds[0]).all() and np.isfinite(bounds[1]).all()):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            raise ValueError(f"points has non-finite coordinates (first at row {bad}).")
        attributes = dict(attributes or {})
        for k in _RESERVED:
            if k in attributes:
                raise ValueError(f"attributes may not contain {k!r}; use the argument.")
        for k, v in attributes.items():
            shape = np.shape(v)
            # (n,), or (n, 2) / (n, 3) for an array dimension (LAS 1.4)
            if shape[:1] != (n,) or not (len(shape) == 1 or shape[1:] in ((2,), (3,))):
                raise ValueError(
                    f"attributes[{k!r}] must have shape ({n},) (or ({n}, 2), "
                    f"({n}, 3) for an array dimension), got {shape}."
                )
        seg = None
        if segment_id is not None:
            seg = np.asarray(segment_id)
            if seg.shape != (n,) or not (
                np.issubdtype(seg.dtype, np.integer) or seg.size == 0
            ):
                raise ValueError(
                    f"segment_id must be an integer array of shape ({n},), got "
                    f"{seg.dtype} {seg.shape}."
                )
        if self._header is None:
            if self._map is None:
                self._setup_classes(classification)
            codes = self._codes(classification, n)
            self._start(pts, codes, attributes)
            fields, extra = self._layout.split_attributes(attributes)
            self._check_range(bounds)
            self._header = self._new_header(bounds, seg is not None, fields, extra)
            self._schema = (seg is not None, tuple(sorted(attributes)))
        else:
            if (seg is not None, tuple(sorted(attributes))) != self._schema:
                raise ValueError(
                    "every chunk must carry the same segment_id/attributes as the "
                    f"first (segment_id, attributes) = {self._schema}."
                )
            codes = self._codes(classification, n)
            if self._header.point_format.id < 6 and codes.size and codes.max() > 31:
                raise ValueError("codes above 31 need point format >= 6.")
            fields, extra = self._layout.split_attributes(attributes)
            self._check_range(bounds)
        if n == 0:
            return None
        rec = _laspy().ScaleAwarePointRecord.zeros(n, header=self._header)
        # a point with no return information is the one return of its pulse
        # (LAS requires return numbers 1..15: 0 is out of the standard)
        single = {
            name: np.ones(n, np.uint8)
            for name in ("return_number", "number_of_returns")
            if name not in fields
        }
        values = {"classification": codes, "segment_id": seg, **single, **fields}
        _fill_record(rec, pts, {**values, **extra})
        return rec

    def _check_range(self, bounds):
        """``bounds``: the per-axis ``(min, max)`` of the chunk, or ``None``."""
        if bounds is None:
            return
        if self._header is not None:
            scale, offset = self._header.scales, self._header.offsets
        else:
            scale, offset = self._scale_offset(bounds)
        # the stored integers, by the writer's arithmetic: int32 holds
        # -2**31 .. 2**31 - 1 (a file's own extremes fit, both ends)
        lo = np.round((np.asarray(bounds[0]) - offset) / scale)
        hi = np.round((np.asarray(bounds[1]) - offset) / scale)
        if lo.min() < -(2**31) or hi.max() > 2**31 - 1:
            raise ValueError(
                f"coordinates span too far for scale {np.asarray(scale).tolist()} "
                f"and offset {np.asarray(offset).tolist()}: use a coarser scale "
                "(or set offset)."
            )

    def close(self):
        """Finish the file (header counts and bounds are written)."""
        if self._header is None:
            self._encode(np.zeros((0, 3)), None, None, None)
        self._open()
        if not getattr(self, "_closed", False):
            try:
                evlrs = self._writer.header.evlrs
                if evlrs:  # the template's extended records, after the points
                    self._writer.write_evlrs(evlrs)
                self._writer.close()
                if self._partial != self.path:
                    os.replace(self._partial, self.path)
            except BaseException:
                self._discard()
                raise
            self._closed = True

    def _discard(self):
        """Close and delete the temporary (the file at ``path`` is kept)."""
        try:
            if self._writer is not None and not getattr(self, "_closed", False):
                self._closed = True
                self._writer.close()
        finally:
            partial = getattr(self, "_partial", None)
            if partial is not None and os.path.exists(partial):
                os.remove(partial)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self._discard()
        return False


def write_las(
    path,
    points,
    classification=None,
    segment_id=None,
    *,
    class_names=None,
    class_codes=None,
    attributes=None,
    scale=None,
    offset=None,
    point_format=None,
    crs=None,
    like=None,
):
    """Write points, per-point classes and segment ids to a LAS or LAZ file.

    Parameters
    ----------
    path : str or path-like
        Output file; a ``.laz`` suffix writes compressed LAZ (needs
        ``lazrs``), anything else uncompressed LAS (version 1.4, or
        ``like``'s).
    points : array-like of shape (n_points, >=3)
        Real-world ``x, y, z`` (further columns are ignored).
    classification : array-like of shape (n_points,), default=None
        Per-point class: str labels (mapped to codes as documented in this
        module: ASPRS where a code exists, ``tree`` -> 5, ``building`` -> 6,
        ``ground`` -> 2, street objects to stable user codes 64+), integer
        indices into ``class_names`` (-1 = unclassified), or integer LAS codes
        0..255 written as given. ``None`` writes 1 (unclassified) everywhere.
    segment_id : array-like of int, shape (n_points,), default=None
        Segment index of each point (-1 = none), stored as the ``segment_id``
        extra dimension (int32).
    class_names : sequence of str, default=None
        Names for integer ``classification`` indices.
    class_codes : dict of {str: int}, default=None
        Explicit label -> code overrides.
    attributes : dict of {str: array-like}, default=None
        Further per-point dimensions: standard LAS ones (intensity,
        return_number, gps_time, red/green/blue, ...) are written into their
        field; other names become extra dimensions of the array's dtype
        (shape ``(n, 2)`` or ``(n, 3)``: an array dimension). Without
        ``return_number`` and ``number_of_returns`` each point is the single
        return of its pulse (1 of 1), as LAS requires.
    scale : float or sequence of 3 floats, default=None
        Coordinate resolution in file units (points are stored quantised);
        default ``like``'s scales, else 0.001.
    offset : sequence of 3 floats, default=None
        Coordinate offset; default ``like``'s offsets, else the floor of the
        per-axis minimum.
    point_format : int, default=None
        LAS point format; default ``like``'s, else 6 (7 with colours).
        Formats below 6 hold only codes 0..31: an explicit one raises for
        higher codes, ``like``'s is changed to the LAS 1.4 format with the
        same fields, with a :class:`~sklearn_mls.exceptions.LasFormatWarning`.
    crs : str or pyproj.CRS, default=None
        Coordinate reference system, stored as an OGC WKT record (replaces
        ``like``'s CRS records).
    like : str, path-like or dict, default=None
        Write like this input LAS/LAZ file (its path, or the ``header`` dict
        of :func:`read_las` / :func:`las_header` / :func:`iter_las_chunks`):
        its point format, version, scales, offsets, GPS-time encoding and
        VLRs (CRS included) are kept. Pass its dimensions as ``attributes``
        (:func:`carried_dimensions` lists them) to keep them too.

    See Also
    --------
    LasWriter : the same, chunk by chunk, for scans larger than memory.

    Notes
    -----
    The ``code -> label`` mapping of the classes is stored as JSON in a VLR
    (user id ``"sklearn_mls"``, record id 1); :func:`read_las` returns it as
    ``class_names``. Labels sharing a code are stored joined by ``|``.

    Attributes are stored in the point format's own fields by name; the scan
    angle is converted between ``scan_angle_rank`` (formats 0-5) and
    ``scan_angle`` (6-10) rather than stored twice, and a standard LAS field
    the format lacks (colours in format 6, ...) raises ``ValueError``.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_las, write_las
    >>> path = os.path.join(tempfile.mkdtemp(), "labelled.laz")
    >>> pts = np.array([[0.0, 0, 0], [0, 0, 5], [3, 0, 1]])
    >>> write_las(path, pts, ["ground", "tree", "pole"], segment_id=[-1, 0, 1])
    >>> scan = read_las(path, attributes=["classification", "segment_id"])
    >>> scan.attributes["classification"].tolist()
    [2, 5, 66]
    >>> scan.attributes["segment_id"].tolist()
    [-1, 0, 1]
    """
    labels = None
    if classification is not None and class_names is None:
        cls = np.asarray(classification)
        if cls.dtype.kind in "OUS":
            # encode once here (one sort of the labels), write integer codes
            uniq, inverse = _factorize_labels(cls)
            labels = uniq.tolist()
            mapping = _class_codes_fn(labels, class_codes)
            lut = np.array([mapping[lab] for lab in labels], dtype=np.uint8)
            classification = lut[inverse.reshape(-1)]
    with LasWriter(
        path,
        labels=labels,
        class_names=class_names,
        class_codes=class_codes,
        scale=scale,
        offset=offset,
        point_format=point_format,
        crs=crs,
        like=like,
    ) as writer:
        writer.write(points, classification, segment_id, attributes)
