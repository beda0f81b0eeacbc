"""The layout of a LAS/LAZ file written "like" an input file.

:class:`~sklearn_mls.datasets.LasWriter` and
:func:`~sklearn_mls.datasets.write_las` take ``like=`` (an input's path, or
the ``header`` dict :func:`read_las`, :func:`las_header` and
:func:`iter_las_chunks` return). The output then keeps the input's point
format, LAS version, scales, offsets, GPS-time encoding and VLRs (CRS
records included); new per-point data (``segment_id``, ...) go to extra
bytes, which every point format holds. Only class codes above 31 force a
change: formats 0-5 store codes 0..31, so the file is written in the LAS 1.4
format holding the same fields (0, 1 -> 6; 2, 3 -> 7; 4 -> 9; 5 -> 10) and a
:class:`~sklearn_mls.exceptions.LasFormatWarning` says so.

Attributes are matched to the output format's fields by name; the scan angle
is converted between ``scan_angle_rank`` (formats 0-5, whole degrees) and
``scan_angle`` (formats 6-10, 0.006 degree steps), so it is never stored
twice.
"""

from __future__ import annotations

import os
import re
import warnings
from functools import lru_cache

import numpy as np

from ..exceptions import LasFormatWarning
from ..utils._atomic import final_name
from ._errors import PointCloudFileError

__all__ = [
    "carried_dimensions",
    "check_las_records",
    "check_las_size",
    "check_laz_backend",
    "crs_wkt",
    "LasLayout",
    "linear_unit",
]

# a WKT 1 or 2 coordinate system opens with its keyword and a bracket
_WKT_START = re.compile(r"^[A-Za-z][A-Za-z0-9_]*\s*\[")  # keywords: any case

# formats 0-5 -> the LAS 1.4 format holding the same fields
LAS14_FORMAT = {0: 6, 1: 6, 2: 7, 3: 7, 4: 9, 5: 10}
# records laspy rebuilds itself (compression, extra-bytes description)
_REBUILT_VLRS = ("LasZipVlr", "ExtraBytesVlr")
_CRS_RECORDS = {34735, 34736, 34737, 2111, 2112}
_SCAN_ANGLE_STEP = 0.006  # degrees per unit of the 1.4 ``scan_angle`` field
_NOT_CARRIED = {"X", "Y", "Z", "x", "y", "z", "classification", "segment_id"}


@lru_cache(maxsize=1)
def _standard_dimensions():
    import laspy

    return frozenset(d for i in range(11) for d in laspy.PointFormat(i).dimension_names)


def carried_dimensions(header):
    """The per-point dimensions of an input that an output ``like=`` it keeps.

    Every dimension of ``header`` (a dict from :func:`read_las`,
    :func:`las_header` or :func:`iter_las_chunks`), extra dimensions included,
    except the coordinates and those a writer sets itself
    (``classification``, ``segment_id``). A scaled extra dimension travels
    as its real value (float64), so a 64-bit one keeps its stored integers
    up to 2**53 only.

    Examples
    --------
    >>> carried_dimensions({"dimensions": ["X", "Y", "Z", "intensity",
    ...                                    "classification", "gps_time"]})
    ['intensity', 'gps_time']
    """
    return [d for d in header.get("dimensions", ()) if d not in _NOT_CARRIED]


def template_header(like):
    """The laspy header of ``like`` (a path, a header dict or a laspy header);
    ``None`` for the header dict of a scan that is not LAS/LAZ (``path``
    ``None``, from :func:`~sklearn_mls.datasets.read_scan`): the writer's
    defaults."""
    if like is None:
        return None
    import laspy

    if isinstance(like, laspy.LasHeader):
        return like
    if isinstance(like, dict):
        if "path" not in like:
            raise ValueError(
                "like= must be a LAS/LAZ path or the header dict of read_las, "
                "las_header or iter_las_chunks (it has no 'path')."
            )
        like = like["path"]
        if like is None:
            return None
    if not isinstance(like, (str, os.PathLike)):
        raise TypeError(f"like= must be a path or a header dict, got {type(like)}.")
    check_las_records(like)
    with laspy.open(os.fspath(like)) as reader:
        return reader.header


class LasLayout:
    """Point format, version and header of an output, fixed at its first chunk.

    Parameters
    ----------
    template : laspy.LasHeader or None
        The input to write like (see :func:`template_header`).
    point_format : int or None
        Explicit point format (wins over the template's).
    max_code : int
        Largest class code the file will hold.
    has_rgb : bool
        Colours are written (the default format without a template is 7, else 6).
    path : str
        Named in the warning.
    """

    def __init__(self, template, point_format, max_code, has_rgb, path):
        self.template = template
        if point_format is not None:
            pf, version = int(point_format), None
        elif template is not None:
            pf, version = int(template.point_format.id), str(template.version)
            if max_code > 31 and pf in LAS14_FORMAT:
                new = LAS14_FORMAT[pf]
                warnings.warn(
                    f"{final_name(path)}: class codes up to {max_code} need LAS "
                    "point format >= 6 (formats 0-5 store 0..31); writing point "
                    f"format {new} (LAS 1.4) instead of the input's {pf} "
                    f"(LAS {version}), with the same fields (scan_angle_rank "
                    "becomes scan_angle).",
                    LasFormatWarning,
                    stacklevel=5,  # the caller of LasWriter.write
                )
                pf, version = new, "1.4"
        else:
            pf, version = (7 if has_rgb else 6), None
        if version is None:
            version = "1.4" if pf >= 6 else "1.2"
        self.point_format = pf
        self.version = version

    def header(self, laspy, fields, extra, scale, offset):
        """A laspy header: the template's records and encoding, this layout's
        format, the template's extra dimensions named in ``fields`` and the
        new ``extra`` dimensions ``[(name, dtype, description)]``."""
        fmt = laspy.PointFormat(self.point_format)
        tmpl = self.template
        new = {name for name, _, _ in extra}
        if tmpl is not None:
            for dim in tmpl.point_format.extra_dimensions:
                if dim.name in fields and dim.name not in new:
                    fmt.dimensions.append(dim)
        header = laspy.LasHeader(point_format=fmt, version=self.version)
        header.scales, header.offsets = scale, offset
        header.generating_software = "sklearn_mls"
        for name, dt, desc in extra:
            header.add_extra_dim(
                laspy.ExtraBytesParams(name=name, type=dt, description=desc)
            )
        if tmpl is not None:
            header.global_encoding.gps_time_type = tmpl.global_encoding.gps_time_type
            header.file_source_id = tmpl.file_source_id
            header.system_identifier = tmpl.system_identifier
            for vlr in tmpl.vlrs:
                if type(vlr).__name__ not in _REBUILT_VLRS:
                    header.vlrs.append(vlr)
            _carry_no_data(tmpl, header)
            if tmpl.evlrs and header.version.minor >= 4:
                from laspy.vlrs.vlrlist import VLRList

                # extended records (a CRS, waveform or vendor data) after the
                # points; LAS before 1.4 has none
                header.evlrs = VLRList(tmpl.evlrs)
        return header

    @staticmethod
    def has_crs(header):
        return any(
            v.user_id == "LASF_Projection" and int(v.record_id) in _CRS_RECORDS
            for v in header.vlrs
        )

    @staticmethod
    def has_wkt(header):
        records = [*header.vlrs, *(header.evlrs or [])]
        return any(type(v).__name__ == "WktCoordinateSystemVlr" for v in records)

    def template_wkt(self):
        """The template's CRS as WKT when it has GeoTIFF keys only (pyproj)."""
        try:
            crs = self.template.parse_crs()
        except Exception:  # noqa: BLE001 - pyproj missing or keys unparsable
            return None
        return crs.to_wkt() if crs is not None else None

    @staticmethod
    def drop_crs(header):
        """Remove the CRS records of ``header`` (VLRs and EVLRs)."""
        for records in (header.vlrs, header.evlrs):
            if not records:
                continue
            keep = [
                v
                for v in records
                if not (
                    v.user_id == "LASF_Projection" and int(v.record_id) in _CRS_RECORDS
                )
            ]
            records.clear()
            records.extend(keep)

    @staticmethod
    def drop_records(header, user_id, record_id):
        keep = [
            v
            for v in header.vlrs
            if not (v.user_id == user_id and int(v.record_id) == record_id)
        ]
        header.vlrs.clear()
        header.vlrs.extend(keep)

    def split_attributes(self, attributes):
        """``(fields, extra)``: attributes stored in the format's own fields
        (scan angle converted to the format's variant), and new extra ones.

        A standard LAS dimension the format lacks (colours in format 6, ...)
        raises ``ValueError``: it would otherwise become a second, non-standard
        copy of a standard field.
        """
        import laspy

        own = set(laspy.PointFormat(self.point_format).dimension_names)
        if self.template is not None:
            own |= set(self.template.point_format.extra_dimension_names)
        fields, extra = {}, {}
        angle = _scan_angle(attributes, own)
        for k, v in attributes.items():
            if k in ("scan_angle", "scan_angle_rank"):
                continue
            if k in own:
                fields[k] = v
            elif k in _standard_dimensions():
                raise ValueError(
                    f"attributes[{k!r}]: LAS point format {self.point_format} has "
                    f"no {k!r} field; choose a point format that has it."
                )
            else:
                extra[k] = v
        fields.update(angle)
        return fields, extra


def _scan_angle(attributes, own):
    """The scan angle in the field the format has (one copy, never two)."""
    target = "scan_angle" if "scan_angle" in own else "scan_angle_rank"
    if target in attributes:
        return {target: attributes[target]}
    other = "scan_angle_rank" if target == "scan_angle" else "scan_angle"
    if other not in attributes:
        return {}
    v = np.asarray(attributes[other], dtype=np.float64)
    if target == "scan_angle":  # whole degrees -> 0.006 degree steps
        return {target: np.round(v / _SCAN_ANGLE_STEP).astype(np.int16)}
    deg = np.clip(np.round(v * _SCAN_ANGLE_STEP), -90, 90)
    return {target: deg.astype(np.int8)}


_UNIT_RE = re.compile(r'UNIT\["([^"]*)",\s*([0-9.eE+-]+)')


#: EPSG linear units of GeoTIFF's ProjLinearUnitsGeoKey -> metres
_GEOKEY_UNITS = {9001: 1.0, 9002: 0.3048, 9003: 1200 / 3937}


def geokey_unit(header):
    """Metres per unit from the GeoTIFF keys (``ProjLinearUnitsGeoKey``,
    3076) of a LAS file that has no WKT: read directly, so a CRS in feet
    is not taken for metres when pyproj cannot parse the keys. 1.0 when
    the keys say nothing."""
    for vlr in header.vlrs:
        for key in getattr(vlr, "geo_keys", None) or ():
            if key.id == 3076 and key.tiff_tag_location == 0:
                return _GEOKEY_UNITS.get(int(key.value_offset), 1.0)
    return 1.0


def linear_unit(crs_wkt):
    """Metres per unit of a projected CRS given as WKT (1.0 when unknown).

    The linear unit is the last ``UNIT`` of a ``PROJCS`` (the inner ones
    are angular); geographic-only or missing CRSs give 1.0.

    Examples
    --------
    >>> wkt = 'PROJCS["x",GEOGCS["g",UNIT["degree",0.0174]],UNIT["foot",0.3048]]'
    >>> linear_unit(wkt)
    0.3048
    >>> linear_unit(None)
    1.0
    """
    if not crs_wkt or "PROJCS" not in crs_wkt and "PROJCRS" not in crs_wkt:
        return 1.0
    units = _UNIT_RE.findall(crs_wkt) or re.findall(
        r'LENGTHUNIT\["([^"]*)",\s*([0-9.eE+-]+)', crs_wkt
    )
    if not units:
        return 1.0
    name, value = units[-1]
    try:
        value = float(value)
    except ValueError:
        return 1.0
    if "degree" in name.lower() or not 0 < value < 1e4:
        return 1.0
    return value


def extra_structs(header):
    """The extra-bytes descriptors of a laspy header, in order."""
    vlrs = header.vlrs.get("ExtraBytesVlr")
    return vlrs[0].extra_bytes_structs if vlrs else []


def _carry_no_data(template, header):
    """Give ``header``'s extra dimensions carried from ``template`` the
    template's ``no_data`` values (laspy rebuilds the ExtraBytes VLR from
    the point format, which does not keep them)."""
    old = {s.format_name(): s for s in extra_structs(template)}
    for struct in extra_structs(header):
        name = struct.format_name()
        source = old.get(name)
        if source is None or source.no_data is None or not struct.data_type:
            continue
        if source.data_type == struct.data_type:
            struct.no_data = source.no_data


def crs_wkt(crs):
    """OGC WKT of ``crs``: WKT text, anything pyproj reads, or a pyproj CRS.

    A file's CRS record must hold WKT: a bare code such as ``"EPSG:2994"``
    stored as text reads back as no CRS (and metres), so it is converted
    with pyproj, or refused when pyproj is not installed.

    Parameters
    ----------
    crs : str or pyproj.CRS

    Returns
    -------
    wkt : str

    Raises
    ------
    ValueError
        For text that is not WKT when pyproj is missing or cannot read it.

    Examples
    --------
    >>> crs_wkt('LOCAL_CS["test"]')
    'LOCAL_CS["test"]'
    """
    if not isinstance(crs, str):
        return crs.to_wkt()
    text = crs.strip()
    if _WKT_START.match(text):  # a keyword and its bracket, as WKT 1 and 2 open
        return text
    try:
        import pyproj
    except ImportError:
        raise ValueError(
            f"crs={crs!r} is not OGC WKT; pass the WKT text or a pyproj.CRS "
            "(install pyproj to give an authority code such as 'EPSG:2994')."
        ) from None
    try:
        return pyproj.CRS.from_user_input(text).to_wkt()
    except pyproj.exceptions.CRSError as exc:
        raise ValueError(f"crs={crs!r} is not a coordinate system: {exc}") from None


def check_laz_backend(path, *, write=False):
    """Refuse a ``.laz`` path when no LAZ codec is installed, before the work.

    Writing needs lazrs (the streamed writer calls it directly); reading,
    any codec laspy knows. Other paths pass.

    Parameters
    ----------
    path : str or path-like
    write : bool, default=False

    Raises
    ------
    ImportError
        Naming the path and the ``laz`` extra to install.
    """
    if os.fspath(path).lower().endswith(".laz"):
        import importlib.util

        if importlib.util.find_spec("lazrs") is not None:
            return
        if write:
            raise ImportError(
                f"writing LAZ ({os.fspath(path)}) needs lazrs: pip install "
                "'sklearn-mls[laz]' (or write .las)"
            )
        import laspy

        if not laspy.LazBackend.detect_available():
            raise ImportError(
                f"reading LAZ ({os.fspath(path)}) needs a LAZ codec: pip install "
                "'sklearn-mls[laz]'"
            )


# sizes of the record headers a LAS file lists (their payloads come on top)
_VLR_HEADER_BYTES = 54
_EVLR_HEADER_BYTES = 60


def check_las_records(path):
    """Refuse a LAS/LAZ file whose header lists more records than it holds.

    laspy trusts the header's count of variable-length records and reads
    empty records past the end of the file for as long as the count says
    (4 billion for a damaged count: memory grows until the process is
    killed). The count and the offsets are checked against the file's size
    before laspy opens it; a file that is not LAS at all is left to laspy's
    own message.

    Parameters
    ----------
    path : str or path-like

    Raises
    ------
    PointCloudFileError
        Naming the file and the count that cannot fit.
    """
    import struct

    path = os.fspath(path)
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(375)
    if len(head) < 104 or head[:4] != b"LASF":
        return
    header_size, to_points, n_vlrs = struct.unpack_from("<HII", head, 94)
    if to_points > size or header_size + _VLR_HEADER_BYTES * n_vlrs > to_points:
        raise PointCloudFileError(
            path,
            f"damaged header: {n_vlrs} variable-length records do not fit "
            f"between the header ({header_size} bytes) and the points (at byte "
            f"{to_points} of {size})",
        )
    if head[25] >= 4 and len(head) >= 247:  # LAS 1.4: extended records
        start, n_evlrs = struct.unpack_from("<QI", head, 235)
        if n_evlrs and start + _EVLR_HEADER_BYTES * n_evlrs > size:
            raise PointCloudFileError(
                path,
                f"damaged header: {n_evlrs} extended records from byte {start} "
                f"do not fit in the file ({size} bytes)",
            )


def check_las_size(path, header):
    """Reject an uncompressed LAS whose point block is shorter than declared."""
    if header.are_points_compressed:
        return
    need = header.offset_to_point_data + header.point_count * header.point_format.size
    have = os.path.getsize(path)
    if have < need:
        n_have = max(0, have - header.offset_to_point_data) // header.point_format.size
        raise PointCloudFileError(
            path,
            f"truncated: the header declares {header.point_count} points "
            f"({need} bytes) but the file has {have} bytes (about {n_have} points)",
        )
