"""laspy point records to and from per-dimension arrays.

Writing: :class:`~sklearn_mls.datasets.LasWriter` encodes every chunk with
:func:`fill_record`, as laspy's setters would fill the record; records of at
least :data:`KERNEL_POINTS` points go through the compiled kernels of
:mod:`._las_kernels` (imported, with numba, on first use). Reading:
:func:`dimension_arrays` copies the fields out in one pass over the record.
:func:`grow_header` is laspy's ``LasHeader.grow`` (the header statistics a
writer keeps) with one compiled pass for the coordinate extremes, and the
true ranges of the extra dimensions (laspy's own takes the first point of
each chunk as a one-value dimension's minimum and maximum).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KERNEL_POINTS", "dimension_arrays", "fill_record", "grow_header"]

#: records of at least this many points go through the compiled kernels
KERNEL_POINTS = 1 << 16
_BLOCK = 1 << 16  # points per block of the coordinate quantisation
_COPY_ROWS = 1 << 15  # records per block of the read copy


def _check_fits(name, value, dtype):
    """Refuse integer values that the record's field ``dtype`` cannot hold
    (an unchecked cast would wrap them: 70000 stored as 4464)."""
    if dtype.kind not in "iu" or value.size == 0 or value.dtype.kind not in "iuf":
        return
    lo, hi = value.min(), value.max()
    info = np.iinfo(dtype)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError(f"{name} holds non-finite values; its LAS field is {dtype}.")
    if lo < info.min or hi > info.max:
        raise ValueError(
            f"{name} holds values from {lo} to {hi}; its LAS field ({dtype}) "
            f"stores {info.min} to {info.max} only."
        )


def fill_record(rec, pts, values):
    """Fill a zeroed laspy point record in place, as laspy's setters would.

    ``pts`` (real-world, already range-checked) become ``X, Y, Z`` with
    laspy's arithmetic, ``round((x - offset) / scale)``, block by block in
    one reused buffer (laspy's setter re-checks the range and makes three
    full-size temporaries per axis). Whole fields in ``values`` are cast
    straight into the record; unsigned bit fields (return number, flags,
    ...) are OR-ed together per byte, then stored in one pass over the
    record; signed bit fields and scaled extra dimensions go through laspy's
    own setter. ``None`` values are skipped.
    """
    arr = rec.array
    if pts is not None and len(pts) >= KERNEL_POINTS:
        from ._las_kernels import quantise_points

        quantise_points(
            np.asarray(pts, dtype=np.float64),
            np.asarray(rec.offsets, dtype=np.float64),
            np.asarray(rec.scales, dtype=np.float64),
            arr["X"], arr["Y"], arr["Z"],
        )  # fmt: skip
    elif pts is not None:
        buf = np.empty(min(len(pts), _BLOCK))
        for axis, dim in enumerate("XYZ"):
            off, scale, field = rec.offsets[axis], rec.scales[axis], arr[dim]
            for a in range(0, len(pts), _BLOCK):
                b = min(a + _BLOCK, len(pts))
                out = buf[: b - a]
                np.subtract(pts[a:b, axis], off, out=out)
                np.divide(out, scale, out=out)
                np.round(out, out=out)
                field[a:b] = out
    packed = {}  # address of a bit-field byte -> (its view, OR of sub-fields)
    for name, value in values.items():
        if value is None:
            continue
        view = rec[name]
        if type(view) is np.ndarray:
            value = np.asarray(value)
            _check_fits(name, value, view.dtype)
            view[...] = value
            continue
        value = np.asarray(value)
        mask = getattr(view, "bit_mask", None)
        if (
            mask is None
            or value.dtype.kind not in "ub"
            or value.shape != arr.shape
            or (value.size and value.max() > view.max_value_allowed)
        ):
            rec[name] = value  # laspy's setter (and its OverflowError)
            continue
        parent = view.array
        key = parent.__array_interface__["data"][0]
        if key not in packed:
            packed[key] = (parent, np.zeros(parent.shape, parent.dtype))
        acc = packed[key][1]
        acc |= value.astype(parent.dtype) << parent.dtype.type(view.lsb)
    for parent, acc in packed.values():
        np.bitwise_or(parent, acc, out=parent)


def dimension_arrays(pts, names):
    """``{name: array}`` of the dimensions ``names`` of a laspy record, as
    ``np.array(pts[name])`` gives them.

    The record's fields (and the bytes that hold bit fields) are copied out
    block by block, every field of a block while it is in cache: one pass
    over the record, not one strided pass per field. The bit fields sharing
    a byte are unpacked from its one contiguous copy.
    """
    out, fields, bits = {}, {}, []
    for name in names:
        view = pts[name]
        mask = getattr(view, "bit_mask", None)
        if mask is not None:
            key = view.array.__array_interface__["data"][0]  # the byte's field
            fields.setdefault(key, view.array)
            bits.append((name, key, view))
        elif type(view) is np.ndarray and view.ndim == 1:
            fields[name] = view
        else:  # e.g. a scaled extra dimension: laspy's own conversion
            out[name] = np.array(view)
    copies = {key: np.empty(len(v), dtype=v.dtype) for key, v in fields.items()}
    for a in range(0, len(pts), _COPY_ROWS):
        b = a + _COPY_ROWS
        for key, view in fields.items():
            copies[key][a:b] = view[a:b]
    for name, key, view in bits:
        out[name] = (copies[key] & view.bit_mask) >> view.lsb
    return {name: copies[name] if name in copies else out[name] for name in names}


def grow_header(header, points):
    """:meth:`laspy.LasHeader.grow` of ``header`` by the record ``points``,
    the same statistics with the same arithmetic: the extremes of ``X, Y,
    Z`` in one pass (large records; laspy reduces each field on its own)
    and the count of each return number from the counts of the bytes that
    hold it (laspy sorts the unpacked values)."""
    arr = points.array
    fields = [arr[d] for d in "XYZ"]
    if len(points) >= KERNEL_POINTS:
        from ._las_kernels import field_extremes

        lo, hi = field_extremes(*fields)
        typ = fields[0].dtype.type
        lo, hi = [typ(v) for v in lo], [typ(v) for v in hi]
    else:
        lo, hi = [f.min() for f in fields], [f.max() for f in fields]
    header.x_max = max(header.x_max, (hi[0] * header.x_scale) + header.x_offset)
    header.y_max = max(header.y_max, (hi[1] * header.y_scale) + header.y_offset)
    header.z_max = max(header.z_max, (hi[2] * header.z_scale) + header.z_offset)
    header.x_min = min(header.x_min, (lo[0] * header.x_scale) + header.x_offset)
    header.y_min = min(header.y_min, (lo[1] * header.y_scale) + header.y_offset)
    header.z_min = min(header.z_min, (lo[2] * header.z_scale) + header.z_offset)
    try:
        gps_time = points["gps_time"]
        header.max_gps_time = max(header.max_gps_time, gps_time.max())
        header.min_gps_time = min(header.min_gps_time, gps_time.min())
    except ValueError:
        pass
    by_return = header.number_of_points_by_return
    for return_number, count in _value_counts(points.return_number):
        if return_number == 0:
            continue
        if return_number > len(by_return):
            break
        by_return[return_number - 1] += count
    header.point_count += len(points)
    vlrs = header.vlrs.get("ExtraBytesVlr")
    if vlrs:
        for struct in vlrs[0].extra_bytes_structs:
            _grow_extra(struct, points)


def _grow_extra(struct, points):
    """Grow the raw minimum and maximum an extra-bytes descriptor keeps by
    the values of its dimension in ``points`` (element by element, without
    the points equal to its ``no_data`` value), where the descriptor says
    they are kept; the same order-free ranges whatever the chunks."""
    if struct.data_type == 0:
        return  # untyped bytes: no range
    lo, hi = struct._raw_min(), struct._raw_max()  # noqa: SLF001 - laspy's buffers
    if lo is None and hi is None:
        return
    try:
        values = points[struct.format_name()]
    except ValueError:
        return
    values = getattr(values, "array", values)  # scaled: the stored integers
    values = np.asarray(values).reshape(len(points), -1)
    no_data = struct.no_data
    for i in range(values.shape[1]):
        column = values[:, i]
        if no_data is not None:
            column = column[column != no_data[i]]
        if column.dtype.kind == "f":
            column = column[~np.isnan(column)]
        if column.size == 0:
            continue
        if lo is not None:
            lo[i] = min(lo[i], column.min())
        if hi is not None:
            hi[i] = max(hi[i], column.max())


def _value_counts(view):
    """``zip(*np.unique(view, return_counts=True))`` of a laspy bit field
    (values ascending, counts ``intp``), from the counts of its bytes."""
    mask = getattr(view, "bit_mask", None)
    parent = getattr(view, "array", None)
    if mask is None or not isinstance(parent, np.ndarray) or parent.dtype != np.uint8:
        return list(zip(*np.unique(np.asarray(view), return_counts=True)))
    per_byte = np.bincount(parent.reshape(-1), minlength=256)
    values = (np.arange(256) & int(mask)) >> int(view.lsb)
    counts = np.bincount(values, weights=per_byte).astype(np.intp)
    present = np.flatnonzero(counts)
    return list(zip(present.astype(view.array.dtype), counts[present]))
