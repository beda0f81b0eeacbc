"""Out-of-core scene classification (``sklearn_mls._scene_predict``), in this
process and on a two-worker dask cluster."""

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.pipeline import make_pipeline

from sklearn_mls import (
    ConnectedComponentSegmenter,
    GlobalShapeFeatures,
    GroundFilter,
    classify_segments,
)
from sklearn_mls._cli import main
from sklearn_mls._persist import save_model
from sklearn_mls._scene_predict import _batches, predict_las
from sklearn_mls.datasets import make_street_objects, make_street_scene, write_las

CLASSES = ["car", "pole", "tree"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("scene_predict")
    X, y = make_street_objects(4, classes=CLASSES, sensor="lynx", random_state=0)
    model = make_pipeline(
        GlobalShapeFeatures(), RandomForestClassifier(20, random_state=0)
    ).fit(X, y)
    scene = make_street_scene(length=20.0, random_state=3)
    scan = root / "scene.laz"
    write_las(scan, scene.points, classification=scene.labels)
    write_las(root / "scene.las", scene.points, classification=scene.labels)
    save_model(model, root / "model.skmls")
    return {"root": root, "scan": scan, "model": model}


def _estimators(tile_size="auto"):
    return GroundFilter(tile_size=tile_size), ConnectedComponentSegmenter()


def _predict(files, out, tile_size="auto", scan=None, **kw):
    gf, seg = _estimators(tile_size)
    res = predict_las(scan or files["scan"], out, files["model"], gf, seg, **kw)
    return res, out.read_bytes()


def _one_writer(scan, out, ref, names, chunk_size):
    """``out`` as one LasWriter writes it, chunk after chunk, from the scan
    and the classes and segments ``out`` holds."""
    from sklearn_mls.datasets import (
        LasWriter,
        carried_dimensions,
        iter_las_chunks,
        read_las,
    )
    from sklearn_mls.datasets._io import class_codes

    done = read_las(out, attributes=["classification", "segment_id"]).attributes
    index = np.zeros(256, dtype=np.int64)
    for i, name in enumerate(names):
        index[class_codes(names)[name]] = i
    classes, segments = index[done["classification"]], done["segment_id"]
    with LasWriter(ref, class_names=names, like=scan) as w:
        for c in iter_las_chunks(scan, chunk_size, attributes="all"):
            keep = {k: c.attributes[k] for k in carried_dimensions(c.header)}
            a, b = c.start, c.stop
            w.write(c.points, classes[a:b], segments[a:b], keep)
    return ref.read_bytes()


def test_batches_bound_segments_and_points():
    offsets = np.array([0, 5, 10, 40, 41, 42, 43])
    assert _batches(offsets, 2, 1000) == [(0, 2), (2, 4), (4, 6)]
    # a segment larger than batch_points is a batch of its own
    assert _batches(offsets, 10, 10) == [(0, 2), (2, 3), (3, 6)]
    assert _batches(np.zeros(1, dtype=np.int64), 5, 5) == []


def test_predict_las_classifies_every_segment_in_small_batches(files, tmp_path):
    """Batches of one segment or a few points give the outputs of one batch,
    and the classes are those of :func:`classify_segments` on the segments."""
    res, data = _predict(files, tmp_path / "a.laz")
    assert len(res["labels"]) >= 3
    assert set(res["rule"]) == {"classifier"}
    small, small_data = _predict(
        files, tmp_path / "b.laz", batch_size=1, batch_points=50
    )
    assert small_data == data
    for k in ("labels", "probability", "centroid", "size", "n_points"):
        np.testing.assert_array_equal(small[k], res[k])
    assert res["points"] == res["ground_points"] + res["segment_points"] + int(
        np.count_nonzero(_unclassified(tmp_path / "a.laz"))
    )
    assert res["n_points"].sum() == res["segment_points"]
    assert not [p for p in tmp_path.iterdir() if ".mls-partial-" in p.name]


@pytest.mark.parametrize("scan, suffix", [("scene.laz", ".las"), ("scene.las", ".laz")])
def test_pieces_give_the_bytes_of_one_writer(files, tmp_path, scan, suffix):
    """The output, written in pieces (LAZ: whole LAZ chunks, crossed by the
    chunks of 12 345 points), is the file one LasWriter writes chunk after
    chunk; the inputs are untouched."""
    scan = files["root"] / scan
    before = scan.read_bytes()
    out = tmp_path / f"out{suffix}"
    res, data = _predict(files, out, scan=scan, chunk_size=12_345)
    ref = _one_writer(scan, out, tmp_path / f"ref{suffix}", res["class_names"], 12_345)
    assert data == ref
    assert scan.read_bytes() == before


def test_an_error_while_writing_leaves_no_output(files, tmp_path, monkeypatch):
    """A piece that fails after others were written: no output, no partial
    file, no work folder."""
    from sklearn_mls.datasets import _las_pieces

    encode = _las_pieces.encode_piece

    def failing(plan, start, stop, chunks):
        if start:
            raise RuntimeError("disk full")
        return encode(plan, start, stop, chunks)

    monkeypatch.setattr(_las_pieces, "encode_piece", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        _predict(files, tmp_path / "out.las", chunk_size=100_000)
    assert list(tmp_path.iterdir()) == []


def _unclassified(path):
    """Points in no segment and not ground (class code 1)."""
    from sklearn_mls.datasets import read_las

    scan = read_las(path, attributes=["classification", "segment_id"])
    return (scan.attributes["segment_id"] < 0) & (
        scan.attributes["classification"] == 1
    )


def test_predict_las_labels_match_classify_segments(files, tmp_path):
    from sklearn_mls import SceneSegmenter
    from sklearn_mls.datasets import read_las

    res, _ = _predict(files, tmp_path / "a.laz")
    points = read_las(files["scan"]).points
    gf, seg = _estimators()
    segments, _ = SceneSegmenter(gf, seg).segment(points)
    labels, probs, _ = classify_segments(files["model"], segments)
    np.testing.assert_array_equal(res["labels"], labels)
    np.testing.assert_array_equal(res["probability"], probs)
    np.testing.assert_array_equal(res["n_points"], segments.lengths)


def test_predict_las_refuses_its_input_as_output(files):
    gf, seg = _estimators()
    with pytest.raises(ValueError, match="out_scan"):
        predict_las(files["scan"], files["scan"], files["model"], gf, seg)
    with pytest.raises(ValueError, match="batch_size"):
        predict_las(files["scan"], "x.laz", files["model"], gf, seg, batch_size=0)


@pytest.mark.parametrize("tile_size, suffix", [("auto", ".laz"), (8, ".las")])
def test_dask_cluster_gives_the_bytes_of_one_process(
    files, tmp_path, cluster, tile_size, suffix
):
    """Ground buckets (``auto``: one raster) or tiles (8 cells), components,
    batches of segments and the output's pieces (six; LAZ compressed on
    the workers, LAS written there in place) on two worker processes: the
    same bytes and per-segment results as in this process."""
    kw = {"batch_size": 2, "chunk_size": 100_000}
    res, data = _predict(files, tmp_path / f"local{suffix}", tile_size, **kw)
    dres, ddata = _predict(
        files,
        tmp_path / f"dask{suffix}",
        tile_size,
        scheduler=cluster.scheduler_address,
        **kw,
    )
    assert ddata == data
    for k in ("labels", "probability", "rule", "centroid", "size", "n_points"):
        np.testing.assert_array_equal(dres[k], res[k])


def test_an_error_on_a_worker_leaves_no_output(files, tmp_path, failing_client):
    """A piece that fails on a worker while others are written there into
    the LAS output: the error reaches the caller and nothing is left."""
    with pytest.raises(RuntimeError, match="worker disk full"):
        _predict(files, tmp_path / "out.las", chunk_size=100_000, client=failing_client)
    assert list(tmp_path.iterdir()) == []


def test_cli_scheduler_gives_the_bytes_of_one_process(files, tmp_path, cluster):
    """``predict --scheduler``: the LAS and CSV of ``--stream on`` and of
    the in-memory run, byte for byte."""
    out = {}
    for name, extra in {
        "memory": ["--stream", "off"],
        "stream": ["--stream", "on"],
        "dask": ["--scheduler", cluster.scheduler_address],
    }.items():
        las = tmp_path / name / "out.las"
        las.parent.mkdir()
        argv = ["predict", str(files["scan"]), "--model"]
        argv += [str(files["root"] / "model.skmls"), "-o", str(las), "-q"]
        assert main(argv + ["--chunk-size", "30000", *extra]) == 0
        out[name] = (las.read_bytes(), (las.parent / "out_objects.csv").read_bytes())
    assert out["dask"] == out["stream"]
    assert len(out["dask"][1].splitlines()) > 3
    # in memory: the same CSV and point records (the LAS headers' extra-bytes
    # statistics are written by a different writer)
    assert out["memory"][1] == out["stream"][1]
    start = int.from_bytes(out["memory"][0][96:100], "little")  # offset to points
    assert out["memory"][0][start:] == out["stream"][0][start:]
    argv = ["predict", str(files["scan"]), "--model", "m", "-o", "x.laz"]
    assert main(argv + ["--scheduler", "tcp://x:1", "--stream", "off"]) == 2


def test_cli_predict_streams_above_its_own_threshold(files):
    """``predict --stream auto`` goes out of core above 5 million points
    (``segment``: 30 million); ``--scheduler`` always does."""
    from sklearn_mls._cli import build_parser
    from sklearn_mls._cli._common import PREDICT_STREAM_ABOVE, use_stream

    base = [str(files["scan"]), "--model", "m", "-o", "x.laz"]
    args = build_parser().parse_args(["predict", *base])
    assert args.stream_above == PREDICT_STREAM_ABOVE == 5_000_000
    assert not use_stream(args)  # the 20 m scene is far below
    args.stream_above = 1000
    assert use_stream(args)
    seg = build_parser().parse_args(["segment", str(files["scan"]), "-o", "out"])
    assert seg.stream_above == 30_000_000
    args = build_parser().parse_args(["predict", *base, "--scheduler", "tcp://h:1"])
    assert use_stream(args)


def test_cli_scheduler_without_dask_distributed(files, tmp_path, monkeypatch, capsys):
    """Without dask.distributed, ``--scheduler`` is a one-line error (exit 2)
    that names the extra to install, and nothing is written."""
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    out = tmp_path / "out.laz"
    argv = [
        "predict",
        str(files["scan"]),
        "--model",
        str(files["root"] / "model.skmls"),
    ]
    assert main(argv + ["-o", str(out), "-q", "--scheduler", "tcp://h:1"]) == 2
    assert "sklearn-mls[dask]" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_gathering_on_a_cluster_places_the_points_of_one_pass(files, tmp_path, cluster):
    """The segments' points gathered from 5 m buckets (segments across
    several), in this process and on two workers: every segment point once,
    at the slot one pass over the buckets in order gives it."""
    distributed = pytest.importorskip("dask.distributed")
    from sklearn_mls._scene_predict import _gather_segments
    from sklearn_mls._scene_stream import label_scan
    from sklearn_mls.datasets import read_las
    from sklearn_mls.utils._dask import dask_map, local_map

    gf, seg = _estimators()
    labelled = label_scan(files["scan"], gf, seg, tmp_path, bucket_size=5.0)
    segments = labelled.segments_of(0, labelled.n)
    xyz = read_las(files["scan"]).points
    # one pass: the buckets in order, file order within each
    keys = sorted(labelled.buckets.counts)
    idx = np.concatenate([labelled.buckets.read(k)[1] for k in keys])
    bucket = np.repeat(np.arange(len(keys)), [labelled.buckets.counts[k] for k in keys])
    kept = segments[idx] >= 0
    idx, bucket = idx[kept], bucket[kept]
    crossing = [
        np.unique(bucket[segments[idx] == s]).size > 1
        for s in range(labelled.n_segments)
    ]
    assert any(crossing)  # segments across bucket borders
    expected = idx[np.argsort(segments[idx], kind="stable")]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(segments[segments >= 0]))])
    assert len(labelled.buckets.counts) > 4 and len(offsets) > 4
    with distributed.Client(cluster) as client:
        for name, mapper in {"local": local_map, "dask": dask_map(client)}.items():
            (tmp_path / name).mkdir()
            off, (points, index) = _gather_segments(
                labelled, tmp_path / name, mapper, 0
            )
            np.testing.assert_array_equal(off, offsets)
            np.testing.assert_array_equal(index[:], expected)
            np.testing.assert_array_equal(points[:], xyz[expected])
