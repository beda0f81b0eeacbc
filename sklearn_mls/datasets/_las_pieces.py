"""A LAS/LAZ file written in pieces encoded apart, assembled in order.

:class:`~sklearn_mls.datasets.LasWriter` writes a file chunk after chunk in
one process. :class:`LasPieces` writes the same bytes from *pieces*
(consecutive ranges of points, :func:`piece_ranges`) encoded independently,
e.g. on the workers of a dask cluster:

- a :class:`LasWriter` whose layout the first chunk fixed (it opens no
  file) goes to the workers in the :attr:`LasPieces.plan`;
  :func:`encode_piece` turns a piece's chunks into point records with it;
- the header's statistics (counts per return, bounds, GPS-time range,
  extra dimensions' ranges) are grown over the very chunks one writer would
  write (``chunk_size`` points from the first point on): each piece grows
  those that start in it, reading on to the end of the last one
  (:func:`piece_reads`), and the client merges them;
- in a LAS file a point's record lies at a known offset, so a worker writes
  its piece there itself (it must see the output's folder);
- a LAZ file is a sequence of chunks of 50 000 points that the compressor
  starts afresh, followed by a table of their sizes: a piece that starts on
  such a boundary is compressed alone, into the very bytes one compressor
  would give, and comes back to the client;
- the client writes the header, the compressed pieces in order, the chunk
  table and the header's final statistics, as laspy does when it closes a
  file.
"""

from __future__ import annotations

import io
import math
import os
from copy import deepcopy

import numpy as np

from ..utils._atomic import commit_or_abort, temporary_for
from ._io import _laspy
from ._las_layout import extra_structs
from ._las_records import grow_header

__all__ = ["LasPieces", "encode_piece", "piece_ranges", "piece_reads"]

#: points per chunk of the LAZ files laspy and lazrs write
LAZ_CHUNK_POINTS = 50_000


def piece_ranges(n, chunk_size, compressed):
    """``(start, stop)`` point ranges of about ``chunk_size`` points that
    cover ``n`` points.

    For a LAZ file (``compressed``) every piece but the last holds whole LAZ
    chunks of :data:`LAZ_CHUNK_POINTS`: as many points as ``chunk_size``
    and :data:`LAZ_CHUNK_POINTS` both divide when that is at most four times
    the larger (no chunk of ``chunk_size`` points crosses two pieces), else
    ``chunk_size`` rounded down to whole LAZ chunks (at least one).

    Examples
    --------
    >>> piece_ranges(160_000, 30_000, compressed=True)
    [(0, 150000), (150000, 160000)]
    >>> piece_ranges(5, 2, compressed=False)
    [(0, 2), (2, 4), (4, 5)]
    """
    size = int(chunk_size)
    if size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}.")
    if compressed:
        size = math.lcm(size, LAZ_CHUNK_POINTS)
        if size > 4 * max(int(chunk_size), LAZ_CHUNK_POINTS):
            size = max(1, int(chunk_size) // LAZ_CHUNK_POINTS) * LAZ_CHUNK_POINTS
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def piece_reads(start, stop, chunk_size):
    """The point ranges to read for the piece ``start .. stop - 1``: its
    points, then the rest of the last chunk of ``chunk_size`` points that
    starts in it (``stop`` rounded up to a multiple of ``chunk_size``: the
    reader stops at the file's end), split at the first multiple of
    ``chunk_size``, so that each range reads in whole chunks.

    Examples
    --------
    >>> piece_reads(50_000, 100_000, 30_000)
    [(50000, 60000), (60000, 120000)]
    >>> piece_reads(0, 4, 2)
    [(0, 4)]
    """
    size = int(chunk_size)
    grid, end = -(-start // size) * size, -(-stop // size) * size
    reads = [(start, grid)] if start < grid else []
    return reads + ([(grid, end)] if grid < end else [])


class _Plan:
    """What a worker needs to encode a piece (sent once to every worker)."""

    def __init__(self, writer, chunk_size, header, path, data_offset, laz_vlr):
        self.writer, self.chunk_size, self.header = writer, chunk_size, header
        self.path, self.data_offset, self.laz_vlr = path, data_offset, laz_vlr


def _statistics(header):
    """The statistics :func:`~._las_records.grow_header` keeps, from a header that
    grew over a piece's records (the extra dimensions' raw ranges through
    laspy's own buffers)."""
    ranges = [
        (s._raw_min(), s._raw_max())  # noqa: SLF001 - laspy keeps no public copy
        for s in extra_structs(header)
    ]
    ranges = [tuple(None if r is None else r.copy() for r in pair) for pair in ranges]
    return {
        "count": int(header.point_count),
        "mins": [float(v) for v in header.mins],
        "maxs": [float(v) for v in header.maxs],
        "gps": (header.min_gps_time, header.max_gps_time),
        "by_return": np.array(header.number_of_points_by_return, dtype=np.uint64),
        "extra": ranges,
    }


def _merge(header, stats):
    """Grow ``header`` by a piece's :func:`_statistics` as
    :func:`~._las_records.grow_header` would have grown it over the piece's
    records."""
    header.mins = np.array([min(a, b) for a, b in zip(header.mins, stats["mins"])])
    header.maxs = np.array([max(a, b) for a, b in zip(header.maxs, stats["maxs"])])
    header.min_gps_time = min(header.min_gps_time, stats["gps"][0])
    header.max_gps_time = max(header.max_gps_time, stats["gps"][1])
    header.number_of_points_by_return += stats["by_return"]
    header.point_count += stats["count"]
    for struct, (lo, hi) in zip(extra_structs(header), stats["extra"]):
        if lo is not None:
            raw = struct._raw_min()  # noqa: SLF001
            raw[:] = np.min([raw, lo], axis=0).astype(raw.dtype)
        if hi is not None:
            raw = struct._raw_max()  # noqa: SLF001
            raw[:] = np.max([raw, hi], axis=0).astype(raw.dtype)


def encode_piece(plan, start, stop, chunks):
    """Encode the points ``start .. stop - 1`` of a file from ``chunks``.

    Parameters
    ----------
    plan : object
        :attr:`LasPieces.plan` of the file.
    start, stop : int
        The piece (from :func:`piece_ranges`).
    chunks : iterable of tuple
        ``(points, classification, segment_id, attributes)``, as for
        :meth:`LasWriter.write`, of the consecutive chunks that
        :func:`piece_reads` names: from ``start``, split at the multiples of
        the plan's ``chunk_size``, on to the end of the last chunk that
        starts before ``stop``.

    Returns
    -------
    piece : dict
        ``start``, ``stop``, the header ``stats`` of the chunks that start
        in the piece, and for a LAZ file the compressed ``body`` and its
        chunks' ``sizes`` in bytes (a LAS piece is written into the file at
        its offset).
    """
    header = plan.header.copy()
    records = _records(plan, start, stop, chunks, header)
    piece = {"start": int(start), "stop": int(stop)}
    if plan.laz_vlr is None:
        with open(plan.path, "r+b") as fh:
            fh.seek(plan.data_offset + start * header.point_format.size)
            for rec in records:
                fh.write(rec.memoryview())
    else:
        piece.update(_compress(plan.laz_vlr, records))
    piece["stats"] = _statistics(header)
    return piece


def _records(plan, start, stop, chunks, header):
    """The point records of ``start .. stop - 1``; ``header`` grows over
    the chunks that start on a multiple of ``chunk_size`` before ``stop``,
    as one writer's header grows over them."""
    size, at = plan.chunk_size, start
    for chunk in chunks:
        rec = plan.writer.encode(*chunk)
        if rec is None:
            continue
        if (at % size and at != start) or at % size + len(rec) > size:
            raise ValueError(
                f"the chunk at point {at} ({len(rec)} points) crosses a multiple "
                f"of chunk_size={size}: read the ranges of piece_reads."
            )
        if at % size == 0 and at < stop:
            grow_header(header, rec)  # the records share the header's scales
        if at < stop:
            yield rec[: stop - at] if at + len(rec) > stop else rec
        at += len(rec)


def _compress(laz_vlr, records):
    """The LAZ chunks of ``records`` (``body``) and their ``sizes``."""
    import lazrs

    vlr = lazrs.LazVlr(laz_vlr)
    with io.BytesIO() as sink:
        compressor = lazrs.ParLasZipCompressor(sink, vlr)
        for rec in records:
            compressor.compress_many(np.frombuffer(rec.array, np.uint8))
        compressor.done()  # the offset of the chunk table, then the table
        data = sink.getvalue()
        sink.seek(0)
        sizes = [int(size) for _, size in lazrs.read_chunk_table(sink, vlr)]
    table_at = int.from_bytes(data[:8], "little", signed=True)
    return {"body": data[8:table_at], "sizes": sizes}


class LasPieces:
    """Write a LAS/LAZ file from pieces, the bytes of one :class:`LasWriter`.

    Parameters
    ----------
    writer : LasWriter
        The file's writer: its path is the output, and its layout is fixed
        by a first chunk given to :meth:`LasWriter.encode` (without one, the
        layout of a file of no point). It is only used to encode.
    chunk_size : int
        The points per chunk of the one writer whose bytes are made (the
        header's statistics depend on where its chunks start).

    Attributes
    ----------
    plan : object
        What :func:`encode_piece` needs (picklable; it holds ``writer``).
    n_points_ : int
        Points added so far.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import LasWriter, read_las
    >>> pts = np.random.default_rng(0).uniform(0, 10, (120_000, 3))
    >>> path = os.path.join(tempfile.mkdtemp(), "scan.laz")
    >>> kw = dict(class_names=["ground"], offset=(0, 0, 0))
    >>> writer = LasWriter(path, **kw)
    >>> _ = writer.encode(pts[:1], [0], segment_id=[0])  # fixes the layout
    >>> def chunks(a, b):  # the chunks of a piece
    ...     for lo, hi in piece_reads(a, b, 40_000):
    ...         for c in range(lo, min(hi, len(pts)), 40_000):
    ...             d = min(c + 40_000, hi, len(pts))
    ...             yield pts[c:d], np.zeros(d - c, int), np.arange(c, d), None
    >>> with LasPieces(writer, 40_000) as out:
    ...     for a, b in piece_ranges(len(pts), 40_000, writer.compressed):
    ...         out.add(encode_piece(out.plan, a, b, chunks(a, b)))
    >>> with LasWriter(path[:-4] + "_one.laz", **kw) as one:
    ...     for c in range(0, len(pts), 40_000):
    ...         d = min(c + 40_000, len(pts))
    ...         one.write(pts[c:d], np.zeros(d - c, int), np.arange(c, d))
    >>> open(path, "rb").read() == open(one.path, "rb").read()
    True
    """

    def __init__(self, writer, chunk_size):
        self.writer, self.chunk_size = writer, int(chunk_size)
        self.plan = None
        self.n_points_ = 0
        self._fh = None

    def __enter__(self):
        _laspy()  # the error that says to install it
        from laspy.point.dims import raise_if_version_not_compatible_with_fmt
        from laspy.vlrs.known import LasZipVlr

        writer = self.writer
        if writer.header_ is None:
            writer.encode(np.zeros((0, 3)))
        # the header as laspy's LasWriter starts it (the layout never holds
        # a LasZipVlr: it is made here)
        header = deepcopy(writer.header_)
        header.partial_reset()
        raise_if_version_not_compatible_with_fmt(
            header.point_format.id, str(header.version)
        )
        header.are_points_compressed = writer.compressed
        laz_vlr = None
        if writer.compressed:
            import lazrs

            pf = header.point_format
            vlr = lazrs.LazVlr.new_for_compression(pf.id, pf.num_extra_bytes)
            if vlr.chunk_size() != LAZ_CHUNK_POINTS:  # pragma: no cover
                raise RuntimeError(f"lazrs makes chunks of {vlr.chunk_size()}")
            laz_vlr = vlr.record_data()
            header.vlrs.append(LasZipVlr(laz_vlr))
        # a temporary beside the output, moved to it when complete: a file
        # already there stays as it was if anything fails
        self._partial = os.fspath(temporary_for(writer.path))
        self._fh = open(self._partial, "wb")
        try:
            header.write_to(self._fh)
            data_offset = self._fh.tell()
            if laz_vlr is not None:
                self._fh.write(bytes(8))  # offset of the chunk table, set last
            self._fh.flush()
        except BaseException:
            self._discard()
            raise
        self._header, self._table = header, []
        path = os.path.abspath(self._partial)  # the same on every worker
        self.plan = _Plan(
            writer, self.chunk_size, header.copy(), path, data_offset, laz_vlr
        )
        return self

    def add(self, piece):
        """Add the next piece (the result of :func:`encode_piece`)."""
        if piece["start"] != self.n_points_:
            raise ValueError(
                f"pieces must come in order: the next starts at point "
                f"{self.n_points_}, got {piece['start']}."
            )
        if self.plan.laz_vlr is not None:
            if self.n_points_ % LAZ_CHUNK_POINTS:
                raise ValueError(
                    "a LAZ piece but the last must hold whole chunks of "
                    f"{LAZ_CHUNK_POINTS} points."
                )
            self._fh.write(piece["body"])
            self._table.extend(piece["sizes"])
        _merge(self._header, piece["stats"])
        self.n_points_ = piece["stop"]

    def _finish(self):
        header, fh = self._header, self._fh
        if header.point_count != self.n_points_:
            raise ValueError(
                f"the pieces hold {self.n_points_} points but their statistics "
                f"{header.point_count}: encode them from piece_reads."
            )
        if self.plan.laz_vlr is not None:
            import lazrs

            table_at = fh.tell()
            vlr = lazrs.LazVlr(self.plan.laz_vlr)
            table = [(LAZ_CHUNK_POINTS, size) for size in self._table]
            lazrs.write_chunk_table(fh, table, vlr)
            fh.seek(self.plan.data_offset)
            fh.write(table_at.to_bytes(8, "little", signed=True))
        if header.evlrs:  # after the points (and the chunk table), as laspy
            fh.seek(0, os.SEEK_END)
            header.number_of_evlrs = len(header.evlrs)
            header.start_of_first_evlr = fh.tell()
            header.evlrs.write_to(fh, as_extended=True)
        if header.point_count == 0:
            header.maxs = [0.0, 0.0, 0.0]
            header.mins = [0.0, 0.0, 0.0]
        fh.seek(0)
        header.write_to(fh, ensure_same_size=True)
        fh.close()
        if self._partial != self.writer.path:
            os.replace(self._partial, self.writer.path)

    def _discard(self):
        try:
            self._fh.close()
        finally:
            if os.path.exists(self._partial):
                os.remove(self._partial)

    def __exit__(self, exc_type, exc, tb):
        return commit_or_abort(exc_type, self._finish, self._discard)
