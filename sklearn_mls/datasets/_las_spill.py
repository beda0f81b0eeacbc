"""A LAS/LAZ scan read twice, chunk by chunk, but decoded once.

The out-of-core commands read a scan once to label its points and once more
to write them out with their labels. For a compressed (LAZ) scan the second
reading would decode it again; :class:`LasSpill` instead appends the raw
point records of the first reading to a file (the scan's uncompressed size)
and yields the second reading's chunks from that file, the same arrays that
:func:`~sklearn_mls.datasets.iter_las_chunks` gives. An uncompressed scan is
simply read again.
"""

from __future__ import annotations

import os
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ._errors import PointCloudFileError
from ._io import (
    _chunk_of,
    _laspy,
    _record_chunks,
    _resolve_attributes,
)

__all__ = ["LasSpill"]


class LasSpill:
    """Read a LAS/LAZ scan chunk by chunk, then read it again without decoding.

    Parameters
    ----------
    path : str or path-like
        The scan.
    file : str or path-like
        Where the raw point records of a compressed scan are kept (the
        caller removes it, e.g. with its work folder).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import write_las
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "scan.laz")
    >>> write_las(path, np.random.default_rng(0).uniform(0, 10, (2500, 3)))
    >>> spill = LasSpill(path, os.path.join(folder, "records.bin"))
    >>> first = [c.points for c in spill.first_pass(1000, attributes=None)]
    >>> again = [c.points for c in spill.chunks(1000, attributes="all")]
    >>> all(np.array_equal(a, b) for a, b in zip(first, again)), spill.spilled
    (True, True)
    """

    def __init__(self, path, file):
        self.path = os.fspath(path)
        self.file = Path(file)
        self._kept = None  # (laspy header, header dict, points) once spilled

    @property
    def spilled(self):
        """Whether :meth:`chunks` reads the kept records (not the scan)."""
        return self._kept is not None

    def first_pass(self, chunk_size, attributes="default"):
        """:func:`~sklearn_mls.datasets.iter_las_chunks` of the scan; the
        raw records of a compressed scan are appended to ``file`` meanwhile
        (complete once the iteration ends)."""
        self._kept = None
        fh, n, header, info = None, 0, None, None
        with ExitStack() as stack:
            for header, info, names, start, pts in _record_chunks(
                self.path, chunk_size, attributes
            ):
                if fh is None and header.are_points_compressed:
                    fh = stack.enter_context(open(self.file, "wb"))
                if fh is not None:
                    pts.array.tofile(fh)
                n = start + len(pts)
                yield _chunk_of(pts, header, info, names, start, self.path)
        if fh is not None:
            self._kept = (header, info, n)

    def chunks(self, chunk_size, attributes="default", start=0, stop=None):
        """The chunks of :func:`~sklearn_mls.datasets.iter_las_chunks` again,
        from the point ``start`` to ``stop - 1`` (``None``: the last): from
        ``file`` when the first pass kept the records, else read from the
        scan."""
        if self._kept is None:
            for header, info, names, first, pts in _record_chunks(
                self.path, chunk_size, attributes, start, stop
            ):
                yield _chunk_of(pts, header, info, names, first, self.path)
            return
        laspy = _laspy()
        header, info, n = self._kept
        names = _resolve_attributes(attributes, info["dimensions"], self.path)
        dtype = header.point_format.dtype()
        chunk_size = int(chunk_size)
        stop = n if stop is None else min(n, int(stop))
        with open(self.file, "rb") as fh:
            fh.seek(start * dtype.itemsize)
            for first in range(start, stop, chunk_size):
                count = min(chunk_size, stop - first)
                arr = np.fromfile(fh, dtype=dtype, count=count)
                if len(arr) != count:
                    raise PointCloudFileError(
                        str(self.file), f"cut short: {first + len(arr)} of {n} points"
                    )
                pts = laspy.ScaleAwarePointRecord(
                    arr, header.point_format, header.scales, header.offsets
                )
                yield _chunk_of(pts, header, info, names, first, self.path)
