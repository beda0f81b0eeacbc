"""Out-of-core scene segmentation: a LAS/LAZ scan larger than memory, files out.

:func:`segment_las` gives the same ground labels and segments as
``SceneSegmenter(GroundFilter(...), ConnectedComponentSegmenter(...))`` on the
whole scan in memory, while holding only a few tiles of points at a time:

1. *spill*: the scan is read chunk by chunk (:func:`iter_las_chunks`) and its
   points are appended to square bucket files on disk (x, y, z and the
   point's index in the file);
2. *ground*: the ground filter's own layout for the whole scan — one raster,
   whose lowest / highest-point rasters are accumulated bucket by bucket, or
   tiles (beyond 4 million cells with ``tile_size="auto"``), each filtered
   with its context from the buckets around it, with the cells and context
   of :meth:`GroundFilter.fit` — then every point labelled
   (:func:`~sklearn_mls._ground.fit_predict_buckets`);
3. *components*: each bucket's non-ground points are cut into radius-graph
   components; the points within the link distance of a bucket border (a
   thin strip) are kept in memory and, linked exactly, say which bucket
   components join (as
   :func:`~sklearn_mls._components.tiled_radius_components` does). With the
   refinement on, the same is done at ``refine_distance``: a component at
   the tighter distance never crosses one at ``max_distance``, so the parts
   an oversized component splits into are those components, restricted to it;
4. *rules*: sizes, extents and first appearances of the components, merged
   from per-bucket statistics, go through the segmenter's rules
   (:func:`~sklearn_mls._components.segment_rules`, as in its ``fit``),
   numbering segments by first appearance in the file;
5. *write*: the scan is read again in file order (a LAZ scan from the raw
   records kept in the work folder while it was spilled: it is decoded
   once), in pieces of about ``chunk_size`` points (:func:`write_pieces`,
   :mod:`sklearn_mls.datasets._las_pieces`): each piece is encoded for the
   output LAS/LAZ with ground class and ``segment_id`` and scatters its
   segment points into a disk-backed segment-ordered array, at slots that
   a first pass counted per piece, saved as ``segments.npz`` at the end.
   The output scan has the bytes of one writer, the arrays those of one
   pass over the scan.

Every independent piece of work (the ground filter's buckets or tiles, the
buckets' components, the counts and pieces of the output) goes through a
*mapper* (:mod:`sklearn_mls.utils._dask`): in this process, or on the
workers of a ``dask.distributed`` cluster (``scheduler=`` or ``client=``),
which must see the work folder, the output scan's folder and an
uncompressed scan at the same paths.

Per-point state (ground flag, component ids) lives in memory-mapped files in
a work folder, removed at the end. The outputs are written to temporaries and
moved into place together when complete; an output that is the input is
refused before the scan is read.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from sklearn.base import clone

from ._components import (
    component_stats,
    join_components,
    radius_components,
    segment_rules,
)
from ._ground import fit_predict_buckets
from ._jit import njit
from .utils._atomic import OutputGroup, check_outputs
from .utils._dask import local_map, make_mapper
from .utils._progress import progress
from .utils._unique import unique_sorted

__all__ = [
    "segment_las",
    "label_scan",
    "ScanLabels",
    "DiskVector",
    "piece_chunks",
    "write_pieces",
    "segment_slots",
    "slots_of",
]

_RECORD = np.dtype([("x", "f8"), ("y", "f8"), ("z", "f8"), ("i", "i8")])


class _Buckets:
    """Points spilled to disk in square ``size`` x ``size`` buckets (x-y)."""

    def __init__(self, folder, size):
        self.folder = Path(folder)
        self.size = float(size)
        self.origin = None
        self.counts = {}

    def _path(self, key):
        return self.folder / f"bucket_{key[0]}_{key[1]}.bin"

    def add(self, xyz, index):
        if self.origin is None:
            self.origin = np.floor(xyz[:, :2].min(axis=0))
        keys = np.floor((xyz[:, :2] - self.origin) / self.size).astype(np.int64)
        code = (keys[:, 0] << 32) + keys[:, 1]
        order = np.argsort(code, kind="stable")
        # where the sorted codes change (np.unique would sort them again)
        ranked = code[order]
        starts = np.flatnonzero(np.concatenate(([True], ranked[1:] != ranked[:-1])))
        stops = np.append(starts[1:], order.size)
        # every record in bucket order at once: rows of x, y, z and the index
        rec = np.empty(order.size, dtype=_RECORD)
        rec.view(np.float64).reshape(-1, 4)[:, :3] = xyz[order, :3]
        rec["i"] = index[order]
        for a, b in zip(starts, stops):
            key = (int(keys[order[a], 0]), int(keys[order[a], 1]))
            with open(self._path(key), "ab") as f:
                rec[a:b].tofile(f)
            self.counts[key] = self.counts.get(key, 0) + int(b - a)

    def read(self, key):
        """Points (n, 3) and file indices of one bucket, in file order."""
        rec = np.fromfile(self._path(key), dtype=_RECORD)
        # the records as rows of four 8-byte words: x, y, z, then the index
        xyz = np.ascontiguousarray(rec.view(np.float64).reshape(-1, 4)[:, :3])
        return xyz, rec["i"].copy()

    def bounds(self, key):
        lo = self.origin + np.asarray(key, dtype=np.float64) * self.size
        return lo, lo + self.size

    def load(self, lo, hi):
        """Points with ``lo <= (x, y) <= hi`` (file order within each bucket)."""
        k0 = np.floor((np.asarray(lo) - self.origin) / self.size).astype(int)
        k1 = np.floor((np.asarray(hi) - self.origin) / self.size).astype(int)
        parts, index = [], []
        for kx in range(k0[0], k1[0] + 1):
            for ky in range(k0[1], k1[1] + 1):
                if (kx, ky) not in self.counts:
                    continue
                xyz, idx = self.read((kx, ky))
                m = np.all((xyz[:, :2] >= lo) & (xyz[:, :2] <= hi), axis=1)
                parts.append(xyz[m])
                index.append(idx[m])
        if not parts:
            return np.empty((0, 3)), np.empty(0, dtype=np.int64)
        return np.concatenate(parts), np.concatenate(index)


@njit(cache=True, nogil=True)
def _positions(seg, offsets):
    """Slot of each point of a chunk in the segment-ordered output (file order
    within a segment); ``offsets`` advances as slots are taken."""
    out = np.full(seg.shape[0], -1, dtype=np.int64)
    for i in range(seg.shape[0]):
        s = seg[i]
        if s >= 0:
            out[i] = offsets[s]
            offsets[s] += 1
    return out


class DiskVector:
    """A per-point array in a ``.npy`` file, of which only the rows being
    read or written are mapped, a window of at most ``block_bytes`` at a
    time: the file, not the process, holds the scan's per-point state, so
    the memory used does not grow with the scan. ``v[a:b]`` and
    ``v[rows]`` (an integer array) read a copy; ``v[a:b] = x`` and
    ``v[rows] = x`` write (:meth:`put` writes rows without a map).
    Picklable: a worker sharing the file system opens the same file."""

    def __init__(self, path, shape, dtype, fill=0, block_bytes=8 << 20):
        self.path, self.dtype = str(path), np.dtype(dtype)
        self.shape = tuple(int(v) for v in np.atleast_1d(shape))
        self._row = self.dtype.itemsize * int(np.prod(self.shape[1:]))
        self._block = max(1, int(block_bytes) // max(self._row, 1))
        self.offset = 0
        if 0 in self.shape:
            return
        m = np.lib.format.open_memmap(
            self.path, mode="w+", dtype=self.dtype, shape=self.shape
        )
        self.offset = m.offset
        del m  # a new file reads as zeros; other fills are written in blocks
        if fill:
            block = np.full((self._block, *self.shape[1:]), fill, dtype=self.dtype)
            with open(self.path, "r+b") as f:
                f.seek(self.offset)
                for a in range(0, self.shape[0], self._block):
                    block[: min(self._block, self.shape[0] - a)].tofile(f)

    def __len__(self):
        return self.shape[0]

    def _window(self, a, b, mode):
        return np.memmap(
            self.path,
            dtype=self.dtype,
            mode=mode,
            offset=self.offset + a * self._row,
            shape=(b - a, *self.shape[1:]),
        )

    def _runs(self, rows):
        """Order of ``rows`` and its runs falling in one block each."""
        order = np.argsort(rows, kind="stable")
        if not rows.size:
            return order, np.zeros(1, dtype=np.int64)
        blocks = rows[order] // self._block
        cuts = np.flatnonzero(np.diff(blocks)) + 1
        return order, np.concatenate([[0], cuts, [rows.size]])

    def _rows(self, key):
        if isinstance(key, slice):
            a, b, step = key.indices(self.shape[0])
            if step == 1:
                return a, max(a, b)
        rows = np.asarray(key)
        if rows.dtype == bool:
            rows = np.flatnonzero(rows)
        return rows.astype(np.int64, copy=False).reshape(-1)

    def __getitem__(self, key):
        rows = self._rows(key)
        if isinstance(rows, tuple):
            a, b = rows
            out = np.empty((b - a, *self.shape[1:]), dtype=self.dtype)
            for s in range(a, b, self._block):
                t = min(s + self._block, b)
                out[s - a : t - a] = self._window(s, t, "r")
            return out
        out = np.empty((rows.size, *self.shape[1:]), dtype=self.dtype)
        order, runs = self._runs(rows)
        for i, j in zip(runs[:-1], runs[1:]):
            sel = order[i:j]
            lo, hi = int(rows[sel].min()), int(rows[sel].max()) + 1
            out[sel] = self._window(lo, hi, "r")[rows[sel] - lo]
        return out

    def __setitem__(self, key, value):
        rows = self._rows(key)
        if isinstance(rows, tuple):
            rows = np.arange(*rows)
        value = np.asarray(value, dtype=self.dtype)
        per_row = value.ndim > 0 and value.shape[0] == rows.size
        order, runs = self._runs(rows)
        for i, j in zip(runs[:-1], runs[1:]):
            sel = order[i:j]
            lo, hi = int(rows[sel].min()), int(rows[sel].max()) + 1
            m = self._window(lo, hi, "r+")
            m[rows[sel] - lo] = value[sel] if per_row else value
            m.flush()
            del m

    def put(self, rows, values):
        """``v[rows] = values`` (one value per row) with file writes, one
        per run of consecutive rows, rather than a memory map: processes on
        several machines may then fill disjoint rows of one file on a
        network file system (which writes a mapped page back whole)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        values = np.ascontiguousarray(values, dtype=self.dtype)
        if not rows.size:
            return
        order = np.argsort(rows, kind="stable")
        rows, values = rows[order], values[order]
        cuts = np.flatnonzero(np.diff(rows) != 1) + 1
        with open(self.path, "r+b") as f:
            for i, j in zip([0, *cuts], [*cuts, rows.size]):
                f.seek(self.offset + int(rows[i]) * self._row)
                f.write(values[i:j].tobytes())

    def array(self):
        """The whole array, memory-mapped read-only (in memory when empty)."""
        if 0 in self.shape:
            return np.zeros(self.shape, dtype=self.dtype)
        return np.load(self.path, mmap_mode="r")

    def count_nonzero(self, block=1 << 22):
        """Non-zero entries, read in blocks of rows."""
        return int(
            sum(
                np.count_nonzero(self[a : a + block])
                for a in range(0, self.shape[0], block)
            )
        )


def _bucket_components(key, buckets, ground, radii):
    """One bucket's non-ground points and their radius-graph components at
    each link distance: ``(index, [(labels, k, stats, strip), ...])``, with
    ``strip`` the points within the link distance of the bucket's border."""
    xyz, idx = buckets.read(key)
    rest = ~ground[idx]
    if not rest.any():
        return idx[:0], []
    xyz, idx = xyz[rest], idx[rest]
    lo, hi = buckets.bounds(key)
    parts = []
    for radius in radii:
        labels, k = radius_components(xyz, radius)
        eps = radius + 1e-9 * max(float(np.max(hi - lo)), 1.0) + 1e-12
        near = np.any((xyz[:, :2] - lo <= eps) | (hi - xyz[:, :2] <= eps), axis=1)
        stats = component_stats(labels, xyz, k, idx)
        parts.append((labels, k, stats, (xyz[near], labels[near])))
    return idx, parts


class _Components:
    """Radius-graph components over all buckets, at one link distance."""

    def __init__(self, radius, n_points, folder, name):
        self.radius = float(radius)
        self.comp = DiskVector(
            Path(folder) / f"{name}.npy", n_points, np.int64, fill=-1
        )
        self.n = 0
        self.stats = []
        self.strip_xyz, self.strip_comp = [], []

    def add(self, index, labels, k, stats, strip):
        """One bucket's components (from :func:`_bucket_components`)."""
        self.comp[index] = labels + self.n
        self.stats.append(stats)
        self.strip_xyz.append(strip[0])
        self.strip_comp.append(strip[1] + self.n)
        self.n += k

    def finish(self):
        """Join across bucket borders; per-root count, width, first index."""
        if self.n == 0:
            self.root = np.empty(0, dtype=np.int64)
            return
        xyz = np.concatenate(self.strip_xyz)
        comp = np.concatenate(self.strip_comp)
        labels, _ = radius_components(xyz, self.radius)
        self.root = join_components(comp, labels, self.n)
        count = np.concatenate([s[0] for s in self.stats])
        lo = np.concatenate([s[1] for s in self.stats])
        hi = np.concatenate([s[2] for s in self.stats])
        first = np.concatenate([s[3] for s in self.stats])
        self.count = np.bincount(self.root, weights=count, minlength=self.n)
        self.lo = np.full((self.n, 2), np.inf)
        self.hi = np.full((self.n, 2), -np.inf)
        np.minimum.at(self.lo, self.root, lo)
        np.maximum.at(self.hi, self.root, hi)
        self.first = np.full(self.n, np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(self.first, self.root, first)
        self.width = (self.hi - self.lo).max(axis=1)
        self.strip_xyz = self.strip_comp = self.stats = None

    def drop_statistics(self):
        """Free the per-component statistics once the rules have used them:
        labelling points needs only ``comp`` and ``root`` (and so does each
        worker a :class:`ScanLabels` is sent to)."""
        self.count = self.lo = self.hi = self.first = self.width = None

    def roots(self, key):
        """Root component of the points ``key`` (a slice or scan indices)."""
        c = self.comp[key]
        if self.n == 0:
            return c
        return np.where(c >= 0, self.root[np.maximum(c, 0)], -1)


def segment_las(
    path,
    out_scan,
    out_segments,
    ground_filter,
    segmenter,
    *,
    attributes=("intensity", "return_number", "number_of_returns", "gps_time"),
    chunk_size=2_000_000,
    bucket_size=50.0,
    work_dir=None,
    scheduler=None,
    client=None,
    verbose=0,
):
    """Ground filter and segment a LAS/LAZ scan out of core.

    Parameters
    ----------
    path : str or path-like
        Input ``.las`` / ``.laz``.
    out_scan : str or path-like
        Output copy of the scan: classification 2 (ground) / 1 (other) and
        the extra dimension ``segment_id`` (-1 for ground and discarded);
        every other input dimension, the point format and the VLRs are kept.
    out_segments : str or path-like
        Output ``.npz``: ``points`` (segments' points concatenated, x, y, z
        and the ``attributes`` the file has), ``offsets``, ``columns``,
        ``point_index`` (each row's point in the file) — the layout of
        ``sklearn-mls segment``.
    ground_filter : GroundFilter or "passthrough"
        Run with the layout its ``fit`` would choose for the whole scan: one
        raster (built from height rasters accumulated bucket by bucket) or
        tiles (``tile_size``; ``"auto"`` above 4 million raster cells), so the
        labels are those of ``fit_predict`` on the scan in memory.
    segmenter : ConnectedComponentSegmenter
    attributes : sequence of str
        Attributes carried into the segments.
    chunk_size : int, default=2_000_000
        Points read at a time.
    bucket_size : float, default=50.0
        Edge of the spill buckets, in metres (the segmenter's tiles).
    work_dir : path-like, default=None
        Folder in which the work folder of the spill files is made (the
        folder of ``out_segments`` by default); the work folder is removed at
        the end. A dask cluster's workers must see it at the same path.
    scheduler : str, default=None
        Address of a ``dask.distributed`` scheduler: the ground filter's
        buckets or tiles, the buckets' components and the pieces of the
        output scan (each also writing its segments' points into the work
        folder) run on its workers (same outputs); they must see the work
        folder, the folder of ``out_scan`` and a LAS ``path`` at the same
        paths.
    client : dask.distributed.Client, default=None
        An open client, instead of ``scheduler``.
    verbose : int, default=0
        Progress bars.

    Returns
    -------
    summary : dict
        ``points``, ``ground_points``, ``segments``, ``segment_points``,
        ``columns``.

    Raises
    ------
    sklearn_mls.utils._atomic.SameFileError
        (a ``ValueError``) before anything is read, when an output is the
        input ``path`` or both outputs are one path.

    Notes
    -----
    Both outputs are written to temporaries beside them and moved into place
    together when complete (:class:`~sklearn_mls.utils._atomic.OutputGroup`):
    an error or a killed run leaves earlier files at those paths as they
    were. An ``out_segments`` without the ``.npz`` suffix gets it, as with
    :func:`numpy.savez`.
    """
    _check_bucket_size(bucket_size)
    seg = clone(segmenter)
    seg._validate_params()
    out_segments = Path(out_segments)
    if out_segments.suffix != ".npz":  # as numpy.savez names it
        out_segments = out_segments.with_name(out_segments.name + ".npz")
    # refused before anything is read: the input is never written over
    check_outputs({"out_scan": out_scan, "out_segments": out_segments}, {"path": path})
    with OutputGroup({"path": path}) as group:
        tmp_scan = group.path(out_scan, kind="out_scan")
        tmp_segments = group.path(out_segments, kind="out_segments")
        work = group.scratch(work_dir or out_segments.resolve().parent)
        return _segment(
            path, tmp_scan, tmp_segments, ground_filter, seg, attributes,
            chunk_size, bucket_size, work, (scheduler, client), verbose,
        )  # fmt: skip


def _segment(
    path, out_scan, out_segments, ground_filter, seg, attributes,
    chunk_size, bucket_size, work, cluster, verbose,
):  # fmt: skip
    """:func:`segment_las` with its outputs' temporaries and work folder,
    on the cluster ``(scheduler, client)`` (neither: in this process)."""
    from .datasets._las_spill import LasSpill

    mapper, close = make_mapper(*cluster)
    work = Path(work).resolve()  # the same path on every worker
    # a LAZ scan decoded once: its records kept in the work folder
    spill = LasSpill(os.path.abspath(path), work / "records.bin")
    try:
        labelled = label_scan(
            path, ground_filter, seg, work, chunk_size=chunk_size,
            bucket_size=bucket_size, mapper=mapper, verbose=verbose, spill=spill,
        )  # fmt: skip
        return _write(
            spill, out_scan, out_segments, attributes, chunk_size, labelled, work,
            mapper, verbose,
        )  # fmt: skip
    finally:
        close()


class ScanLabels:
    """Ground flag and segment of every point of a streamed scan, on disk.

    Made by :func:`label_scan`. ``n`` points, ``header`` (of the scan),
    ``n_segments``, ``buckets`` (the spilled points: ``counts`` and
    ``read(key)``, as :func:`label_scan` left them); ``ground[a:b]``,
    :meth:`segments_of` and :meth:`segments_at` read the labels of a block
    of points or of given points.
    """

    def __init__(self, header, ground, comps, rank, over, n_seg, buckets=None):
        self.header, self.ground, self.buckets = header, ground, buckets
        self.comps, self.rank, self.over = comps, rank, over
        self.n, self.n_segments = len(ground), int(n_seg)

    def segments_of(self, start, stop):
        """Segment of the points ``start .. stop - 1`` (-1: none)."""
        return self.segments_at(slice(start, stop))

    def segments_at(self, key):
        """Segment of the points ``key``: a slice or scan indices (-1: none)."""
        c1 = self.comps[0].roots(key)
        if self.n_segments == 0:
            return np.full(c1.shape[0], -1, dtype=np.int64)
        out = np.where(c1 >= 0, self.rank[np.maximum(c1, 0)], -1)
        if len(self.comps) > 1:
            # points of oversized components take their refined part
            c2 = self.comps[1].roots(key)
            split = (c1 >= 0) & self.over[np.maximum(c1, 0)]
            out = np.where(split, self.rank[self.comps[0].n + np.maximum(c2, 0)], out)
        return out


#: smallest bucket edge (metres): finer ones make millions of spill files
MIN_BUCKET_SIZE = 0.1


def _check_bucket_size(bucket_size):
    try:
        value = float(bucket_size)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value >= MIN_BUCKET_SIZE):
        raise ValueError(
            f"bucket_size must be a finite number >= {MIN_BUCKET_SIZE} metres, "
            f"got {bucket_size!r}."
        )


def label_scan(
    path, ground_filter, segmenter, work, *,
    chunk_size=2_000_000, bucket_size=50.0, mapper=None, verbose=0, spill=None,
):  # fmt: skip
    """Ground flag and segment of every point of a LAS/LAZ scan, out of core.

    Stages 1-4 of :func:`segment_las` (spill, ground, components, rules)
    with the spill files and per-point state in the folder ``work`` (which
    the caller removes). ``segmenter`` is validated, not cloned;
    ``mapper`` (see :mod:`sklearn_mls.utils._dask`) runs the ground filter's
    buckets or tiles and the buckets' components, e.g. on a dask cluster
    sharing ``work``'s file system. ``spill`` (a
    :class:`~sklearn_mls.datasets._las_spill.LasSpill` of ``path``) reads
    the scan, keeping its records for a second reading. Returns a
    :class:`ScanLabels`.
    """
    from .datasets._io import iter_las_chunks

    _check_bucket_size(bucket_size)
    mapper = mapper or local_map
    seg = segmenter
    seg._validate_params()
    unit = float(seg.unit)
    work = Path(work)
    # ------------------------------------------------------------ spill
    buckets = _Buckets(work, float(bucket_size) / unit)
    lo, hi, n, header = np.full(3, np.inf), np.full(3, -np.inf), 0, None
    if spill is None:
        chunks = iter_las_chunks(path, chunk_size, attributes=None)
    else:
        chunks = spill.first_pass(chunk_size, attributes=None)
    for chunk in progress(chunks, verbose=verbose, desc="spill"):
        xyz = chunk.points
        buckets.add(xyz, np.arange(chunk.start, chunk.stop, dtype=np.int64))
        # column by column: several times faster than reducing over axis 0
        lo = np.minimum(lo, [xyz[:, j].min() for j in range(3)])
        hi = np.maximum(hi, [xyz[:, j].max() for j in range(3)])
        n, header = chunk.stop, chunk.header
    if n == 0:
        raise ValueError(f"{path}: the scan has no points")
    ground = DiskVector(work / "ground.npy", n, bool)
    if not isinstance(ground_filter, str):
        fit_predict_buckets(
            clone(ground_filter), buckets, lo, hi, ground, mapper=mapper,
            verbose=verbose,
        )  # fmt: skip
    # ------------------------------------------------------- components
    comps = [_Components(float(seg.max_distance) / unit, n, work, "comp")]
    if seg.refine:
        comps.append(_Components(float(seg.refine_distance) / unit, n, work, "refined"))
    keys = sorted(buckets.counts)
    radii = [c.radius for c in comps]
    done = mapper(_bucket_components, keys, buckets, ground, radii)
    for idx, parts in progress(done, verbose=verbose, desc="segment", total=len(keys)):
        for c, part in zip(comps, parts):
            c.add(idx, *part)
    for c in comps:
        c.finish()
    rank, over, n_seg = _rules(seg, comps)
    for c in comps:
        c.drop_statistics()
    return ScanLabels(header, ground, comps, rank, over, n_seg, buckets)


def _rules(seg, comps):
    """Final segment of each component id, numbered by first appearance.

    Returns ``rank`` (for the coarse components, ids ``0 .. n1 - 1``, and
    the refined ones, ``n1 + id``: the segment number or -1), ``over`` (the
    coarse components whose points take their refined part) and the number
    of segments; the rules are :func:`segment_rules`, applied to the
    components' roots (the ids left after joining across buckets).
    """
    coarse = comps[0]
    n1 = coarse.n
    final = np.full(n1 + (comps[1].n if len(comps) > 1 else 0), -1, dtype=np.int64)
    over = np.zeros(n1, dtype=bool)
    if n1 == 0:
        return final, over, 0
    roots = unique_sorted(coarse.root)
    stats = (coarse.count[roots], coarse.width[roots], coarse.first[roots])
    fine = froots = None
    if seg.refine:
        part = comps[1]
        froots = unique_sorted(part.root) if part.n else np.empty(0, dtype=np.int64)
        # a refined part lies inside one coarse component (a link at the
        # refined distance is a link at max_distance)
        parent = np.searchsorted(roots, _coarse_of_first(coarse, part, froots))
        fine = (part.count[froots], part.width[froots], part.first[froots], parent)
    rank, fine_rank, refined, n_seg = segment_rules(seg, stats, fine)
    final[roots] = rank
    over[roots] = refined
    if froots is not None:
        final[n1 + froots] = fine_rank
    return final, over, n_seg


def _coarse_of_first(coarse, fine, parts):
    """Coarse component root of each refined part, read at its first point."""
    idx = fine.first[parts]
    order = np.argsort(idx)
    out = np.empty(parts.size, dtype=np.int64)
    c = coarse.comp[idx[order]]
    out[order] = coarse.root[c]
    return out


def piece_chunks(bounds, spill, chunk_size, attributes):
    """The chunks of the scan that the output's piece ``bounds`` encodes
    (:func:`~sklearn_mls.datasets._las_pieces.piece_reads`), read again from
    ``spill`` ``chunk_size`` points at a time."""
    from .datasets._las_pieces import piece_reads

    for lo, hi in piece_reads(*bounds, chunk_size):
        yield from spill.chunks(chunk_size, attributes=attributes, start=lo, stop=hi)


def write_pieces(writer, items, mapper, func, *shared, chunk_size, verbose=0):
    """Write ``writer``'s file from pieces: ``func(item, plan, *shared)``
    encodes the piece of each item through ``mapper``
    (:func:`~sklearn_mls.datasets._las_pieces.encode_piece`), and the pieces
    are assembled in order into the bytes of one writer writing
    ``chunk_size`` points at a time. The caller fixes the writer's layout
    first (:meth:`~sklearn_mls.datasets.LasWriter.encode` of a first
    chunk)."""
    from .datasets._las_pieces import LasPieces

    with LasPieces(writer, chunk_size) as out:
        done = mapper(func, items, out.plan, *shared)
        for piece in progress(done, verbose=verbose, desc="write", total=len(items)):
            out.add(piece)


def _ground_classes(chunk, labelled, carried):
    """``(points, class, segment, attributes)`` of a chunk as the output
    scan of :func:`segment_las` holds it: class 2 ground, 1 other."""
    a, b = chunk.start, chunk.stop
    classes = np.where(labelled.ground[a:b], 2, 1).astype(np.uint8)
    attrs = {k: chunk.attributes[k] for k in carried}
    return chunk.points, classes, labelled.segments_of(a, b), attrs


def segment_counts(seg):
    """The segments present in ``seg`` (sorted; -1, no segment, left out)
    and their point counts: an item's entry for :func:`segment_slots`."""
    present, counts = np.unique(seg[seg >= 0], return_counts=True)
    return present, counts.astype(np.int64)


def _piece_counts(bounds, labelled):
    """The segments of the points ``bounds[0] .. bounds[1] - 1`` (sorted),
    their point counts there, and the ground points there."""
    a, b = bounds
    ground = int(np.count_nonzero(labelled.ground[a:b]))
    return (*segment_counts(labelled.segments_of(a, b)), ground)


def segment_slots(counts, n_segments):
    """Where the items of a pass over the scan put their segment points.

    ``counts`` holds, for each item in order (a piece of the scan, a spill
    bucket), its segments ``present`` (sorted) and their point counts in it.
    Returns the segments' ``offsets`` in the segment-ordered output and, for
    each item, the slot of the first point there of each segment
    ``present``: the slots one pass over the items in order gives
    (:func:`slots_of` places the points from them).
    """
    sizes = np.zeros(n_segments, dtype=np.int64)
    for present, c in counts:
        sizes[present] += c
    offsets = np.zeros(sizes.size + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    cursor, first = offsets[:-1].copy(), []
    for present, c in counts:
        first.append(cursor[present])
        cursor[present] += c
    return offsets, first


def slots_of(seg, present, cursor):
    """Slot of each point (segment ``seg``, -1: none) of an item, from the
    first slots ``cursor`` of its segments ``present``
    (:func:`segment_slots`), which advance; -1 outside segments."""
    return _positions(np.where(seg >= 0, np.searchsorted(present, seg), -1), cursor)


def _segment_slots(pieces, labelled, mapper, verbose):
    """Segment offsets, ground points, and each piece as ``(bounds,
    present, first)``: its segments and their first slots there
    (:func:`segment_slots`)."""
    done = mapper(_piece_counts, pieces, labelled)
    counts = list(progress(done, verbose=verbose, desc="count", total=len(pieces)))
    offsets, first = segment_slots([c[:2] for c in counts], labelled.n_segments)
    items = [(b, c[0], f) for b, c, f in zip(pieces, counts, first)]
    return offsets, sum(c[2] for c in counts), items


def _store_segment_points(chunk, seg, stop, present, cursor, store):
    """Write the segment points of a chunk, up to the point ``stop - 1``,
    into ``store`` (points, scan indices, columns) at their slots;
    ``cursor``, the next slot of each segment ``present``, advances."""
    points, index, columns = store
    n = max(0, min(chunk.stop, stop) - chunk.start)
    pos = slots_of(seg[:n], present, cursor)
    m = pos >= 0
    if m.any():
        attrs = [
            np.asarray(chunk.attributes[k][:n], np.float64)[m] for k in columns[3:]
        ]
        points.put(pos[m], np.column_stack([chunk.points[:n][m], *attrs]))
        index.put(pos[m], np.arange(chunk.start, chunk.start + n, dtype=np.int64)[m])


def _segment_piece(item, plan, spill, labelled, store, carried):
    """The output scan's piece ``item[0]`` encoded
    (:func:`~sklearn_mls.datasets._las_pieces.encode_piece`), its segment
    points written into ``store`` at their slots (``item[1:]``, from
    :func:`_segment_slots`)."""
    from .datasets._las_pieces import encode_piece

    (a, b), present, first = item
    cursor = first.copy()

    def chunks():
        for chunk in piece_chunks((a, b), spill, plan.chunk_size, "all"):
            out = _ground_classes(chunk, labelled, carried)
            _store_segment_points(chunk, out[2], b, present, cursor, store)
            yield out

    return encode_piece(plan, a, b, chunks())


def _write(
    spill, out_scan, out_segments, attributes, chunk_size, labelled, work, mapper,
    verbose,
):  # fmt: skip
    """Stage 5 of :func:`segment_las`: the output scan in pieces through
    ``mapper``, each also writing its segment points into files of ``work``
    (the bytes and arrays of one pass over the scan), then ``segments.npz``."""
    from .datasets._io import LasWriter, carried_dimensions
    from .datasets._las_pieces import piece_ranges

    n, n_seg, header = labelled.n, labelled.n_segments, labelled.header
    # the output scan keeps every input dimension, in the input's point format
    writer = LasWriter(out_scan, like=header)
    carried = carried_dimensions(header)
    (first,) = spill.chunks(1, attributes="all", start=0, stop=1)
    writer.encode(*_ground_classes(first, labelled, carried))  # the layout
    columns = ["x", "y", "z", *(k for k in attributes if k in first.attributes)]
    pieces = piece_ranges(n, chunk_size, writer.compressed)
    offsets, n_ground, items = _segment_slots(pieces, labelled, mapper, verbose)
    n_kept = int(offsets[-1])
    store = (
        DiskVector(Path(work) / "points.npy", (n_kept, len(columns)), np.float64),
        DiskVector(Path(work) / "index.npy", n_kept, np.int64),
        columns,
    )
    write_pieces(
        writer, items, mapper, _segment_piece, spill, labelled, store, carried,
        chunk_size=chunk_size, verbose=verbose,
    )  # fmt: skip
    np.savez_compressed(
        out_segments,
        points=store[0].array(),
        offsets=offsets,
        columns=np.array(columns),
        point_index=store[1].array(),
    )
    return {
        "points": int(n),
        "ground_points": int(n_ground),
        "segments": int(n_seg),
        "segment_points": n_kept,
        "columns": columns,
    }
