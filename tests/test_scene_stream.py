"""Out-of-core segmentation of a LAS/LAZ scan (``sklearn_mls._scene_stream``)."""

import numpy as np
import pytest
from _street_fixture import synthetic_street

from sklearn_mls import ConnectedComponentSegmenter, GroundFilter, SceneSegmenter
from sklearn_mls._scene_stream import segment_las

laspy = pytest.importorskip("laspy")
ATTRS = ("intensity", "return_number", "number_of_returns", "gps_time")


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """A 40 m street with objects (113k points) as LAS, and its points as read."""
    from sklearn_mls.datasets import read_las

    b = synthetic_street(40.0, density=150.0, random_state=0)
    path = tmp_path_factory.mktemp("scan") / "street.las"
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [0.0001] * 3
    header.offsets = np.floor(b.points.min(axis=0))
    las = laspy.LasData(header)
    las.x, las.y, las.z = b.points.T
    las.intensity = np.arange(len(b.points)) % 1000
    las.write(path)
    X = read_las(path, attributes="default")
    extra = [X.attributes[k] for k in ATTRS]  # as `sklearn-mls segment` stacks them
    return path, np.column_stack([X.points, *extra])


def _run(path, tmp_path, gf, seg, **kw):
    out_scan, out_npz = tmp_path / "out.las", tmp_path / "segments.npz"
    summary = segment_las(path, out_scan, out_npz, gf, seg, **kw)
    las = laspy.read(out_scan)
    with np.load(out_npz) as f:
        arrays = {k: f[k] for k in f.files}
    return summary, las, arrays


@pytest.mark.parametrize(
    "params",
    [
        {},  # refinement on, extent rule on
        {"refine": False, "max_extent": None},
        {"refine_extent": 2.0, "max_extent": 6.0, "max_points": 5000},
    ],
)
def test_streamed_equals_in_memory(scan, tmp_path, params):
    path, X = scan
    gf = GroundFilter(tile_size=8.0)
    seg = ConnectedComponentSegmenter(min_points=80, **params)
    segments, labels = SceneSegmenter(gf, seg).segment(X)
    ground = SceneSegmenter(gf, seg).fit(X).ground_
    # small chunks and 6 m buckets: many chunks, buckets and border strips
    summary, las, f = _run(path, tmp_path, gf, seg, chunk_size=17_000, bucket_size=6.0)
    assert summary["segments"] == len(segments) > 5
    np.testing.assert_array_equal(np.asarray(las.classification) == 2, ground)
    np.testing.assert_array_equal(np.asarray(las.segment_id), labels)
    np.testing.assert_array_equal(f["offsets"], segments.offsets)
    np.testing.assert_allclose(f["points"], segments.points, atol=1e-9)
    assert f["columns"].tolist() == ["x", "y", "z", *ATTRS]
    kept = np.flatnonzero(labels >= 0)
    np.testing.assert_array_equal(
        f["point_index"], kept[np.argsort(labels[kept], kind="stable")]
    )
    # the work folder is gone
    assert not list(tmp_path.glob(".sklearn_mls_*"))


def test_streamed_without_ground_filter(scan, tmp_path):
    path, X = scan
    seg = ConnectedComponentSegmenter(max_distance=0.5, min_points=200)
    _, labels = SceneSegmenter("passthrough", seg).segment(X)
    summary, las, _ = _run(path, tmp_path, "passthrough", seg, bucket_size=9.0)
    assert summary["ground_points"] == 0
    np.testing.assert_array_equal(np.asarray(las.segment_id), labels)


def test_streamed_auto_ground_is_the_in_memory_layout(scan, tmp_path):
    """``tile_size="auto"``: one raster here, built from the height rasters
    accumulated bucket by bucket; the labels are ``fit_predict``'s."""
    path, X = scan
    gf = GroundFilter()
    ground = gf.fit_predict(X) == 1
    summary, las, _ = _run(
        path, tmp_path, gf, ConnectedComponentSegmenter(), chunk_size=50_000
    )
    np.testing.assert_array_equal(np.asarray(las.classification) == 2, ground)
    assert summary["ground_points"] == ground.sum()


def test_streamed_scan_without_objects(tmp_path):
    from sklearn_mls.datasets import write_las

    rng = np.random.default_rng(0)
    flat = np.column_stack(
        [rng.uniform(0, 30, (20_000, 2)), rng.normal(0, 0.01, 20_000)]
    )
    path = tmp_path / "flat.laz"
    write_las(path, flat)
    summary, las, f = _run(
        path, tmp_path, GroundFilter(), ConnectedComponentSegmenter(), bucket_size=7.0
    )
    assert summary["segments"] == 0 and summary["ground_points"] > 19_900
    assert (np.asarray(las.segment_id) == -1).all()
    assert len(f["points"]) == 0 and f["offsets"].tolist() == [0]
    with pytest.raises(ValueError, match="bucket_size"):
        _run(
            path, tmp_path, GroundFilter(), ConnectedComponentSegmenter(), bucket_size=0
        )


def test_cli_stream_on_equals_off(scan, tmp_path):
    from sklearn_mls._cli import main

    path, _ = scan
    common = ["-q", "--min-points", "80", "--ground-tile-size", "8"]
    common += ["--chunk-size", "17000"]  # many chunks when streamed
    out = {}
    for mode in ("on", "off"):
        o = tmp_path / mode
        assert (
            main(["segment", str(path), "-o", str(o), "--stream", mode, *common]) == 0
        )
        las = laspy.read(o / "street_segmented.las")
        with np.load(o / "segments.npz") as f:
            out[mode] = (
                np.asarray(las.classification),
                np.asarray(las.segment_id),
                f["points"],
                f["offsets"],
            )
    for a, b in zip(out["on"], out["off"]):
        np.testing.assert_array_equal(a, b)
    # the same file, header statistics included (the extra dimensions'
    # ranges were laspy's per-chunk first points, so they differed)
    on, off = (
        (tmp_path / m / "street_segmented.las").read_bytes() for m in ("on", "off")
    )
    assert on == off
    import json

    summary = json.loads((tmp_path / "on" / "summary.json").read_text())
    assert summary["mode"] == "stream" and summary["segments"] == len(out["on"][3]) - 1


def test_cli_stream_errors(scan, tmp_path, capsys):
    from sklearn_mls._cli import main

    path, _ = scan
    code = main(
        [
            "segment",
            str(path),
            "-o",
            str(tmp_path),
            "--stream",
            "on",
            "--per-segment",
            "xyz",
        ]
    )
    assert code == 2
    assert "--per-segment is not available with --stream" in capsys.readouterr().err
    bad = tmp_path / "bad.las"
    bad.write_bytes(b"not a las file")
    assert main(["segment", str(bad), "-o", str(tmp_path / "o"), "--stream", "on"]) == 2
    assert not list(tmp_path.rglob(".sklearn_mls_*"))


@pytest.mark.parametrize("seed", [0, 1])
def test_streamed_equals_in_memory_at_utm_coordinates_on_bucket_borders(tmp_path, seed):
    """Clusters far from the origin (UTM-like), links exactly on bucket borders
    and buckets barely wider than the link distance: still the same segments."""
    from sklearn_mls.datasets import read_las, write_las

    rng = np.random.default_rng(seed)
    base = np.array([512_000.0, 5_400_000.0, 100.0])
    blobs = [rng.normal(c, 0.3, (400, 3)) for c in rng.uniform(0, 12, (25, 3))]
    # a chain of points 0.2 m apart along x, crossing bucket borders at 1 m steps
    chain = np.column_stack(
        [np.arange(0, 6.01, 0.2), np.full(31, 3.0), np.full(31, 1.0)]
    )
    pts = base + np.vstack(blobs + [chain])
    path = tmp_path / "utm.laz"
    write_las(path, pts, scale=0.001, offset=base)
    X = read_las(path, attributes=None).points
    seg = ConnectedComponentSegmenter(
        max_distance=0.2, min_points=20, refine_extent=1.0, refine_min_points=10
    )
    _, labels = SceneSegmenter("passthrough", seg).segment(X)
    summary, las, _ = _run(
        path, tmp_path, "passthrough", seg, chunk_size=3_000, bucket_size=0.5
    )
    np.testing.assert_array_equal(np.asarray(las.segment_id), labels)
    assert summary["segments"] == labels.max() + 1 > 5


def test_streamed_never_writes_over_its_input_and_writes_whole_files(
    scan, tmp_path, monkeypatch
):
    import errno
    import os

    from sklearn_mls.datasets import _las_pieces
    from sklearn_mls.utils._atomic import SameFileError

    path, _ = scan
    data = path.read_bytes()
    gf, seg = "passthrough", ConnectedComponentSegmenter(min_points=80)
    with pytest.raises(SameFileError, match="out_scan .* is the input path"):
        segment_las(path, path, tmp_path / "s.npz", gf, seg)
    same = tmp_path / "o.npz"
    with pytest.raises(SameFileError, match="out_scan and out_segments are the same"):
        segment_las(path, same, same, gf, seg)
    assert path.read_bytes() == data and not list(tmp_path.iterdir())
    # a write that fails half way leaves the earlier outputs as they were
    _run(path, tmp_path, gf, seg, chunk_size=30_000)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(before) == ["out.las", "segments.npz"]
    encode = _las_pieces.encode_piece

    def failing(plan, start, stop, chunks):  # the second piece of the scan
        if start:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return encode(plan, start, stop, chunks)

    monkeypatch.setattr(_las_pieces, "encode_piece", failing)
    with pytest.raises(OSError, match="No space left"):
        _run(path, tmp_path, gf, ConnectedComponentSegmenter(), chunk_size=30_000)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


@pytest.mark.parametrize(
    "shape, dtype, fill", [((1000,), np.int64, -1), ((777, 3), "f8", 0)]
)
def test_disk_vector_reads_and_writes_like_an_array(tmp_path, shape, dtype, fill):
    """Scattered and sliced reads and writes, through windows of a few rows
    (``block_bytes=256``), give what an in-memory array holds."""
    from sklearn_mls._scene_stream import DiskVector

    rng = np.random.default_rng(0)
    v = DiskVector(tmp_path / "v.npy", shape, dtype, fill=fill, block_bytes=256)
    ref = np.full(shape, fill, dtype=dtype)
    for _ in range(20):
        rows = rng.choice(shape[0], 50, replace=False)
        values = rng.integers(0, 100, (50, *shape[1:])).astype(dtype)
        v[rows], ref[rows] = values, values
        a, b = sorted(rng.integers(0, shape[0], 2))
        v[a:b], ref[a:b] = 7, 7
        np.testing.assert_array_equal(v[rows[::-1]], ref[rows[::-1]])
    np.testing.assert_array_equal(v[:], ref)
    np.testing.assert_array_equal(v[5:300], ref[5:300])
    np.testing.assert_array_equal(np.load(tmp_path / "v.npy"), ref)
    assert v.count_nonzero(64) == np.count_nonzero(ref)
    assert len(DiskVector(tmp_path / "e.npy", 0, bool)[:]) == 0
    none = np.zeros(0, dtype=np.int64)
    assert v[none].shape == (0, *shape[1:])
    v[none] = 3  # writes nothing
    np.testing.assert_array_equal(v[:], ref)
    # put: the same rows with file writes (runs of consecutive rows and
    # single rows, in any order)
    rows = np.concatenate([np.arange(40, 90), rng.choice(shape[0], 30, replace=False)])
    rows = np.unique(rows)[rng.permutation(np.unique(rows).size)]
    values = rng.integers(0, 100, (rows.size, *shape[1:])).astype(dtype)
    v.put(rows, values)
    ref[rows] = values
    v.put(none, values[:0])
    np.testing.assert_array_equal(v[:], ref)
    np.testing.assert_array_equal(np.load(tmp_path / "v.npy"), ref)


@pytest.fixture(scope="module")
def scans(scan, tmp_path_factory):
    """The street scan as LAS and as LAZ."""
    path, _ = scan
    laz = tmp_path_factory.mktemp("laz") / "street.laz"
    laspy.read(path).write(laz)
    return {".las": path, ".laz": laz}


def _one_pass(scan_path, out, ref, chunk_size):
    """``out`` as one LasWriter writes it chunk after chunk, and the
    ``segments.npz`` arrays of that pass, from the scan and the classes and
    segments ``out`` holds."""
    from sklearn_mls.datasets import (
        LasWriter,
        carried_dimensions,
        iter_las_chunks,
        read_las,
    )

    done = read_las(out, attributes=["classification", "segment_id"]).attributes
    cls, seg = done["classification"], done["segment_id"]
    with LasWriter(ref, like=scan_path) as w:
        for c in iter_las_chunks(scan_path, chunk_size, attributes="all"):
            keep = {k: c.attributes[k] for k in carried_dimensions(c.header)}
            w.write(c.points, cls[c.start : c.stop], seg[c.start : c.stop], keep)
    X = read_las(scan_path, attributes="default")
    rows = np.column_stack([X.points, *[X.attributes[k] for k in ATTRS]])
    kept = np.flatnonzero(seg >= 0)
    index = kept[np.argsort(seg[kept], kind="stable")]  # file order in a segment
    offsets = np.concatenate([[0], np.cumsum(np.bincount(seg[kept]))])
    arrays = {"points": rows[index], "offsets": offsets, "point_index": index}
    return ref.read_bytes(), arrays


def _segment(path, out, **kw):
    """The output scan's bytes and ``segments.npz``'s arrays of a run."""
    gf = GroundFilter(tile_size=kw.pop("tile_size", "auto"))
    segment_las(
        path, out, out.with_suffix(".npz"), gf, ConnectedComponentSegmenter(), **kw
    )
    with np.load(out.with_suffix(".npz")) as f:
        return out.read_bytes(), {k: f[k] for k in f.files}


@pytest.mark.parametrize("source, suffix", [(".laz", ".las"), (".las", ".laz")])
def test_pieces_give_the_bytes_of_one_pass(scans, tmp_path, source, suffix):
    """The output scan, written in pieces (LAZ: whole LAZ chunks, crossed by
    the chunks of 12 345 points), is the file one LasWriter writes chunk after
    chunk, and the segments' points those of one pass over the scan; the
    input is untouched."""
    before = scans[source].read_bytes()
    data, arrays = _segment(scans[source], tmp_path / f"out{suffix}", chunk_size=12_345)
    ref, expected = _one_pass(
        scans[source], tmp_path / f"out{suffix}", tmp_path / f"ref{suffix}", 12_345
    )
    assert data == ref
    assert len(expected["offsets"]) > 3
    for k, v in expected.items():
        assert arrays[k].dtype == v.dtype
        np.testing.assert_array_equal(arrays[k], v)
    assert list(arrays["columns"]) == ["x", "y", "z", *ATTRS]
    assert scans[source].read_bytes() == before


@pytest.mark.parametrize("tile_size, suffix", [("auto", ".laz"), (8, ".las")])
def test_dask_cluster_gives_the_outputs_of_one_process(
    scans, tmp_path, cluster, tile_size, suffix
):
    """Ground buckets or tiles, components and the output's pieces (LAZ:
    three, compressed on the workers; LAS: five, written there in place,
    each storing its segments' points) on two worker processes: the same
    bytes and arrays as in this process."""
    kw = {"chunk_size": 25_000, "tile_size": tile_size}
    data, arrays = _segment(scans[".las"], tmp_path / f"local{suffix}", **kw)
    ddata, darrays = _segment(
        scans[".las"],
        tmp_path / f"dask{suffix}",
        scheduler=cluster.scheduler_address,
        **kw,
    )
    assert ddata == data
    assert darrays.keys() == arrays.keys()
    for k, v in arrays.items():
        np.testing.assert_array_equal(darrays[k], v)
    assert len(arrays["offsets"]) > 3


def test_cli_segment_scheduler_gives_the_outputs_of_stream_on(scans, tmp_path, cluster):
    """``segment --scheduler``: the scan and ``segments.npz`` of
    ``--stream on``; with ``--stream off`` it is refused."""
    from sklearn_mls._cli import main

    out = {}
    for name, extra in {
        "stream": ["--stream", "on"],
        "dask": ["--scheduler", cluster.scheduler_address],
    }.items():
        o = tmp_path / name
        argv = ["segment", str(scans[".laz"]), "-o", str(o), "-q"]
        assert main(argv + ["--chunk-size", "30000", *extra]) == 0
        with np.load(o / "segments.npz") as f:
            out[name] = (o / "street_segmented.laz").read_bytes(), dict(f)
    assert out["dask"][0] == out["stream"][0]
    for k, v in out["stream"][1].items():
        np.testing.assert_array_equal(out["dask"][1][k], v)
    argv = ["segment", str(scans[".laz"]), "-o", str(tmp_path / "x")]
    assert main(argv + ["--scheduler", "tcp://x:1", "--stream", "off"]) == 2


def test_an_error_on_a_worker_leaves_no_output(scans, tmp_path, failing_client):
    """A piece that fails on a worker while others are written there (LAS
    records in place, segment points into the work folder): the error
    reaches the caller and neither output nor the work folder is left."""
    with pytest.raises(RuntimeError, match="worker disk full"):
        _segment(
            scans[".las"],
            tmp_path / "out.las",
            chunk_size=25_000,
            client=failing_client,
        )
    assert list(tmp_path.iterdir()) == []
