"""laspy point records to per-dimension arrays (the read side of LAS/LAZ)."""

import numpy as np

__all__ = ["dimension_arrays"]

_COPY_ROWS = 1 << 15  # records per block of the copy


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
