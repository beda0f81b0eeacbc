"""Out-of-core scene classification: a LAS/LAZ scan in, classes per point out.

:func:`predict_las` gives the outputs of the in-memory ``sklearn-mls
predict`` (ground filter, segments, a model's class per segment, written back
point by point) while its memory stays bounded whatever the scan's size:

1. the ground flag and segment of every point come from
   :func:`~sklearn_mls._scene_stream.label_scan` (spill to buckets, ground,
   components, rules), held in files of the work folder;
2. the segments' points are gathered from the spill buckets (the scan is not
   decoded again) into a segment-ordered file, with their scan indices: a
   first pass counts each bucket's points per segment, a second writes
   them at their slots;
3. the segments are classified in batches (at most ``batch_size`` segments
   and about ``batch_points`` points at a time), read back from that file
   and put in file order within each segment, as in memory;
   only the per-segment results (class, probability, rule, centroid, size)
   stay in memory;
4. the output is written in pieces of about ``chunk_size`` points (for a
   LAZ output, whole LAZ chunks of 50 000 points): each reads its part of
   the scan again (a LAZ scan from its raw records, kept in the work folder
   by the first reading: it is decoded once) and encodes it with each
   point's class and ``segment_id``; a LAS piece is written into the output
   at its place, a LAZ piece compressed and appended in order, and the
   header (counts, bounds, chunk table) is finished last
   (:mod:`sklearn_mls.datasets._las_pieces`), with the bytes one writer
   would give.

Every independent piece of work (the ground filter's buckets or tiles, the
buckets' components, the gathering of the segments' points bucket by
bucket, the batches of segments, the pieces of the output)
goes through a *mapper* (:mod:`sklearn_mls.utils._dask`): in this process,
or on the workers of a ``dask.distributed`` cluster (``scheduler=`` or
``client=``). The workers must see the work folder, the output's folder (a
LAS piece is written there; the output is a temporary beside it until it
is complete) and an uncompressed scan at the same paths. Results are
assembled in order, so both give the same bytes; an error anywhere leaves
no output.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from sklearn.base import clone

from ._open_set import classify_segments
from ._scene_stream import (
    DiskVector,
    label_scan,
    piece_chunks,
    segment_counts,
    segment_slots,
    slots_of,
    write_pieces,
)
from ._segments import SegmentArray, segment_geometry
from .utils._atomic import OutputGroup, check_outputs
from .utils._dask import make_mapper
from .utils._progress import progress

__all__ = ["predict_las"]


def _batches(offsets, batch_size, batch_points):
    """``(first, stop)`` segment ranges of at most ``batch_size`` segments
    and, unless one segment is larger, ``batch_points`` points."""
    n = len(offsets) - 1
    out, a = [], 0
    while a < n:
        b = min(a + batch_size, n)
        limit = offsets[a] + batch_points
        b = max(a + 1, min(b, int(np.searchsorted(offsets, limit, side="right")) - 1))
        out.append((a, b))
        a = b
    return out


def _classify_batch(bounds, model, points, index, offsets, unit, min_probability):
    """Class, probability, rule, centroid and size of the segments
    ``bounds[0] .. bounds[1] - 1``, their points read from ``points`` and
    put in file order (``index``) within each segment."""
    a, b = bounds
    off = offsets[a : b + 1]
    rows = slice(off[0], off[-1])
    order = np.lexsort((index[rows], np.repeat(np.arange(b - a), np.diff(off))))
    segments = SegmentArray(points[rows][order] * unit, off - off[0])
    labels, probs, rules = classify_segments(
        model, segments, batch_size=b - a, min_probability=min_probability
    )
    centroid, size = segment_geometry(segments)
    return labels, probs, rules, centroid, size


def _bucket_counts(key, labelled):
    """The segments of a spill bucket's points (sorted) and their counts."""
    _, idx = labelled.buckets.read(key)
    return segment_counts(labelled.segments_at(idx))


def _gather_bucket(item, labelled, points, index):
    """Write a bucket's segment points and scan indices into ``points`` and
    ``index`` at their slots (``item``: key, segments, first slots)."""
    key, present, first = item
    xyz, idx = labelled.buckets.read(key)
    pos = slots_of(labelled.segments_at(idx), present, first.copy())
    m = pos >= 0
    if m.any():
        points.put(pos[m], xyz[m])
        index.put(pos[m], idx[m])


def _gather_segments(labelled, work, mapper, verbose):
    """The segments' offsets, and their points (x, y, z) segment by segment
    and scan indices, in two files of ``work``: read from the spill
    buckets through ``mapper`` (a first pass counts each bucket's points
    per segment, a second writes them at their slots), so within a
    segment the points are in bucket order (:func:`_classify_batch` sorts
    them)."""
    keys = sorted(labelled.buckets.counts)
    done = mapper(_bucket_counts, keys, labelled)
    counts = list(progress(done, verbose=verbose, desc="count", total=len(keys)))
    offsets, first = segment_slots(counts, labelled.n_segments)
    n_kept = int(offsets[-1])
    points = DiskVector(Path(work) / "segment_points.npy", (n_kept, 3), "f8")
    index = DiskVector(Path(work) / "segment_index.npy", n_kept, np.int64)
    items = [(k, c[0], f) for k, c, f in zip(keys, counts, first)]
    done = mapper(_gather_bucket, items, labelled, points, index)
    for _ in progress(done, verbose=verbose, desc="gather", total=len(items)):
        pass
    return offsets, (points, index)


def _classify(
    model, gathered, offsets, unit, min_probability, batches, mapper, verbose
):
    """Per-segment results of every batch, concatenated in segment order."""
    points, index = gathered
    done = mapper(
        _classify_batch, batches, model, points, index, offsets, unit,
        min_probability,
    )  # fmt: skip
    parts = list(progress(done, verbose=verbose, desc="classify", total=len(batches)))
    if not parts:
        empty = np.zeros(0, dtype=str)
        return empty, np.zeros(0), empty, np.zeros((0, 3)), np.zeros((0, 3))
    return tuple(np.concatenate(p) for p in zip(*parts))


def _classified(chunk, labelled, labels, names):
    """``(points, class index, segment, attributes)`` of a chunk of the scan,
    as :class:`~sklearn_mls.datasets.LasWriter` takes them."""
    from .datasets import point_class_indices

    index = labelled.segments_of(chunk.start, chunk.stop)
    ground = labelled.ground[chunk.start : chunk.stop]
    _, per_point = point_class_indices(ground, index, labels, names)
    return chunk.points, per_point, index, chunk.attributes


def _write_piece(bounds, plan, spill, labelled, labels, names, keep):
    """The output's points ``bounds[0] .. bounds[1] - 1``, from the scan read
    again: encoded (a LAS piece written at its place in the output)."""
    from .datasets._las_pieces import encode_piece

    chunks = (
        _classified(chunk, labelled, labels, names)
        for chunk in piece_chunks(bounds, spill, plan.chunk_size, keep)
    )
    return encode_piece(plan, *bounds, chunks)


def _write_classes(
    spill, out_scan, labelled, labels, n_kept, chunk_size, mapper, verbose
):
    """The scan (read again from ``spill``) with each point's class and
    segment, written in pieces through ``mapper`` (the bytes of one
    :class:`~sklearn_mls.datasets.LasWriter` writing ``chunk_size`` points
    at a time); returns the class names and the ground and segment point
    counts."""
    from .datasets._io import LasWriter, carried_dimensions
    from .datasets._las_pieces import piece_ranges

    n, header = labelled.n, labelled.header
    n_ground = labelled.ground.count_nonzero(chunk_size)
    present = set(labels.tolist())
    if n_ground:
        present.add("ground")
    if n - n_ground - n_kept:
        present.add("unclassified")
    names = sorted(present)
    keep = carried_dimensions(header)
    writer = LasWriter(out_scan, class_names=names, like=header)
    if n:  # the layout (the input's scales and offsets): from the first point
        (first,) = spill.chunks(1, attributes=keep, start=0, stop=1)
        writer.encode(*_classified(first, labelled, labels, names))
    pieces = piece_ranges(n, chunk_size, writer.compressed)
    write_pieces(
        writer, pieces, mapper, _write_piece, spill, labelled, labels, names, keep,
        chunk_size=chunk_size, verbose=verbose,
    )  # fmt: skip
    return names, n_ground, n_kept


def predict_las(
    path,
    out_scan,
    model,
    ground_filter,
    segmenter,
    *,
    unit=1.0,
    min_probability=None,
    chunk_size=2_000_000,
    bucket_size=50.0,
    batch_size=2048,
    batch_points=2_000_000,
    work_dir=None,
    scheduler=None,
    client=None,
    verbose=0,
):
    """Segment and classify a LAS/LAZ scan out of core, in bounded memory.

    Parameters
    ----------
    path : str or path-like
        Input ``.las`` / ``.laz``.
    out_scan : str or path-like
        Output copy of the scan: each point's class (its segment's label, 2
        ground, 1 unclassified outside segments; the ``code -> name``
        mapping in the file), the extra dimension ``segment_id`` (-1 outside
        segments) and every input dimension, in the input's point format.
    model : fitted classifier or Pipeline
        Takes segments in metres (e.g. a model from ``sklearn-mls train``),
        applied with :func:`~sklearn_mls.classify_segments`.
    ground_filter : GroundFilter or "passthrough"
        In the scan's coordinate units (its ``unit``), as for
        :func:`~sklearn_mls._scene_stream.segment_las`.
    segmenter : ConnectedComponentSegmenter
        In the scan's coordinate units (its ``unit``).
    unit : float, default=1.0
        Metres per coordinate unit: the segments are scaled by it for the
        model.
    min_probability : float in [0, 1], default=None
        As for :func:`~sklearn_mls.classify_segments`.
    chunk_size : int, default=2_000_000
        Points read at a time; the output is written in pieces of about as
        many points.
    bucket_size : float, default=50.0
        Edge of the spill buckets, in metres.
    batch_size : int, default=2048
        Segments classified at a time.
    batch_points : int, default=2_000_000
        Points classified at a time (a batch holds fewer segments when they
        are larger; a single larger segment is a batch of its own).
    work_dir : path-like, default=None
        Folder in which the work folder is made (the folder of ``out_scan``
        by default); removed at the end. It holds the spill files and, for a
        LAZ scan, its raw point records (the scan's uncompressed size). A
        dask cluster's workers must see it at the same path.
    scheduler : str, default=None
        Address of a ``dask.distributed`` scheduler: the ground filter's
        buckets or tiles, the buckets' components, the gathering of the
        segments' points, the batches of segments and the pieces of the
        output run on its workers (same outputs); they
        must see the work folder, the folder of ``out_scan`` and a LAS
        ``path`` at the same paths.
    client : dask.distributed.Client, default=None
        An open client, instead of ``scheduler``.
    verbose : int, default=0
        Progress bars.

    Returns
    -------
    result : dict
        ``points``, ``ground_points``, ``segment_points``, ``class_names``
        (of the output) and, one entry per segment: ``labels``,
        ``probability``, ``rule``, ``centroid`` and ``size`` (metres),
        ``n_points``.

    Raises
    ------
    sklearn_mls.utils._atomic.SameFileError
        (a ``ValueError``) before anything is read, when ``out_scan`` is
        the input.
    """
    if not (isinstance(batch_size, int) and batch_size >= 1):
        raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}.")
    if not (isinstance(batch_points, int) and batch_points >= 1):
        raise ValueError(f"batch_points must be an int >= 1, got {batch_points!r}.")
    check_outputs({"out_scan": out_scan}, {"path": path})
    with OutputGroup({"path": path}) as group:
        tmp_scan = group.path(out_scan, kind="out_scan")
        work = group.scratch(work_dir or Path(out_scan).resolve().parent)
        return predict_into(
            path, tmp_scan, model, ground_filter, segmenter, work, unit=unit,
            min_probability=min_probability, chunk_size=chunk_size,
            bucket_size=bucket_size, batch_size=batch_size,
            batch_points=batch_points, scheduler=scheduler, client=client,
            verbose=verbose,
        )  # fmt: skip


def predict_into(
    path, out_scan, model, ground_filter, segmenter, work, *, unit=1.0,
    min_probability=None, chunk_size=2_000_000, bucket_size=50.0,
    batch_size=2048, batch_points=2_000_000, scheduler=None, client=None,
    verbose=0,
):  # fmt: skip
    """:func:`predict_las` writing ``out_scan`` in place (the caller's
    temporary) with its spill files in the folder ``work``. ``model`` may
    also be a function of no argument that returns it, called once the
    segments are found (e.g. a model being loaded meanwhile)."""
    from .datasets._las_spill import LasSpill

    mapper, close = make_mapper(scheduler, client)
    work = Path(work).resolve()  # the same path on every worker
    # the scan's path too: the workers read it again (a LAZ scan: its records
    # kept in the work folder, decoded once)
    spill = LasSpill(os.path.abspath(path), work / "records.bin")
    try:
        labelled = label_scan(
            path, ground_filter, clone(segmenter), work,
            chunk_size=chunk_size, bucket_size=bucket_size, mapper=mapper,
            verbose=verbose, spill=spill,
        )  # fmt: skip
        offsets, gathered = _gather_segments(labelled, work, mapper, verbose)
        sizes = np.diff(offsets)
        batches = _batches(offsets, batch_size, batch_points)
        if callable(model) and not hasattr(model, "get_params"):
            model = model()
        labels, probs, rules, centroid, size = _classify(
            model, gathered, offsets, float(unit), min_probability, batches,
            mapper, verbose,
        )  # fmt: skip
        names, n_ground, n_kept = _write_classes(
            spill, out_scan, labelled, labels, int(offsets[-1]), chunk_size,
            mapper, verbose,
        )  # fmt: skip
    finally:
        close()
    return {
        "points": labelled.n,
        "ground_points": n_ground,
        "segment_points": n_kept,
        "class_names": names,
        "labels": labels,
        "probability": probs,
        "rule": rules,
        "centroid": centroid,
        "size": size,
        "n_points": sizes,
    }
