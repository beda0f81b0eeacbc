"""LasSpill: a scan read twice, chunk by chunk, the second time from its raw
records when it is compressed, with the arrays iter_las_chunks gives."""

import numpy as np
import pytest

from sklearn_mls.datasets import PointCloudFileError, iter_las_chunks
from sklearn_mls.datasets._las_spill import LasSpill

pytest.importorskip("lazrs")


def _scan(path):
    """A LAS 1.4 scan with bit fields, a plain and a scaled extra dimension."""
    import laspy

    rng = np.random.default_rng(3)
    n = 2500
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.scales, h.offsets = np.array([0.01, 0.01, 0.001]), np.array([10.0, 20.0, 0.0])
    h.add_extra_dim(laspy.ExtraBytesParams(name="refl", type=np.float32))
    h.add_extra_dim(
        laspy.ExtraBytesParams(name="amp", type=np.int16, scales=[0.5], offsets=[1.0])
    )
    las = laspy.LasData(h)
    xyz = rng.uniform([10, 20, 0], [60, 70, 9], (n, 3))
    las.x, las.y, las.z = xyz.T
    las.intensity = rng.integers(0, 60000, n).astype(np.uint16)
    las.return_number = rng.integers(1, 4, n).astype(np.uint8)
    las.number_of_returns = np.full(n, 3, np.uint8)
    las.synthetic = rng.integers(0, 2, n).astype(np.uint8)
    las.gps_time = rng.uniform(0, 1e5, n)
    las.refl = rng.normal(size=n).astype(np.float32)
    las.amp = rng.uniform(-100, 100, n)
    las.write(path)
    return path


def _same(a, b):
    assert [(c.start, c.stop) for c in a] == [(c.start, c.stop) for c in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.points, y.points)
        assert x.filename == y.filename and list(x.header) == list(y.header)
        assert x.header["point_count"] == y.header["point_count"]
        assert list(x.attributes) == list(y.attributes)
        for k in x.attributes:
            assert x.attributes[k].dtype == y.attributes[k].dtype, k
            np.testing.assert_array_equal(x.attributes[k], y.attributes[k])


@pytest.mark.parametrize("suffix", [".laz", ".las"])
def test_both_passes_give_the_chunks_of_iter_las_chunks(tmp_path, suffix):
    path = _scan(tmp_path / f"scan{suffix}")
    records = tmp_path / "records.bin"
    spill = LasSpill(path, records)
    first = list(spill.first_pass(1000, attributes=["intensity"]))
    _same(first, list(iter_las_chunks(path, 1000, attributes=["intensity"])))
    expected = list(iter_las_chunks(path, 700, attributes="all"))
    assert {"synthetic", "refl", "amp"} <= set(expected[0].attributes)
    # a compressed scan is read again from its records, even once it is gone
    assert spill.spilled == (suffix == ".laz") == records.exists()
    if spill.spilled:
        path.rename(tmp_path / "moved.laz")
    _same(list(spill.chunks(700, attributes="all")), expected)


def test_records_cut_short_raise(tmp_path):
    path = _scan(tmp_path / "scan.laz")
    records = tmp_path / "records.bin"
    spill = LasSpill(path, records)
    for _ in spill.first_pass(1000, attributes=None):
        pass
    records.write_bytes(records.read_bytes()[:-10])
    with pytest.raises(PointCloudFileError, match="cut short: 2499 of 2500"):
        list(spill.chunks(1000, attributes=None))


def test_an_unfinished_first_pass_keeps_nothing(tmp_path):
    path = _scan(tmp_path / "scan.laz")
    spill = LasSpill(path, tmp_path / "records.bin")
    chunks = spill.first_pass(1000, attributes=None)
    next(chunks)
    chunks.close()
    assert not spill.spilled
    _same(list(spill.chunks(1000, None)), list(iter_las_chunks(path, 1000, None)))


@pytest.mark.parametrize("suffix", [".laz", ".las"])
def test_chunks_of_a_range_are_those_of_the_whole_scan(tmp_path, suffix):
    """``chunks(start=, stop=)`` (a worker's piece of the scan) gives the
    points and attributes of the whole scan's chunks at those places."""
    path = _scan(tmp_path / f"scan{suffix}")
    spill = LasSpill(path, tmp_path / "records.bin")
    whole = list(spill.first_pass(2500, attributes="all"))[0]
    for start, stop in [(0, 1), (700, 1950), (2400, None), (1000, 9999)]:
        got = list(spill.chunks(500, attributes="all", start=start, stop=stop))
        end = 2500 if stop is None else min(stop, 2500)
        bounds = [(a, min(a + 500, end)) for a in range(start, end, 500)]
        assert [(c.start, c.stop) for c in got] == bounds
        for c in got:
            np.testing.assert_array_equal(c.points, whole.points[c.start : c.stop])
            for k, v in whole.attributes.items():
                np.testing.assert_array_equal(c.attributes[k], v[c.start : c.stop])
