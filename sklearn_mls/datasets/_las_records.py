"""laspy point records filled from arrays, as laspy's setters would fill them.

:class:`~sklearn_mls.datasets.LasWriter` encodes every chunk it writes with
:func:`fill_record`; records of at least :data:`KERNEL_POINTS` points go
through the compiled kernels of :mod:`._las_kernels` (imported, with numba,
on first use).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KERNEL_POINTS", "fill_record"]

#: records of at least this many points go through the compiled kernels
KERNEL_POINTS = 1 << 16
_BLOCK = 1 << 16  # points per block of the coordinate quantisation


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
