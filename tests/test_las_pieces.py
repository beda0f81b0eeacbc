"""LasPieces: a LAS/LAZ file made of pieces encoded apart (pickled plan, as
on dask workers) has the bytes of one LasWriter writing the same chunks."""

import pickle

import numpy as np
import pytest

from sklearn_mls.datasets import LasWriter
from sklearn_mls.datasets._las_pieces import (
    LasPieces,
    encode_piece,
    piece_ranges,
    piece_reads,
)

pytest.importorskip("lazrs")

N = 160_000
# ASPRS codes below 32: point format 1 stays format 1
NAMES = ["building", "ground", "low_vegetation", "unclassified"]


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    pts = rng.uniform([500, 200, 0], [600, 300, 20], (N, 3))
    attrs = {
        "intensity": rng.integers(0, 60000, N).astype(np.uint16),
        "return_number": rng.integers(1, 4, N).astype(np.uint8),
        "number_of_returns": np.full(N, 3, np.uint8),
        "gps_time": np.sort(rng.uniform(0, 1e4, N)),
        "refl": rng.normal(size=N).astype(np.float32),
    }
    cls = rng.integers(-1, len(NAMES), N)
    seg = rng.integers(-1, 40, N)
    return pts, cls, seg, attrs


def _template(path, point_format):
    """A small input to write like: its format, scales, offsets and an extra
    dimension ``refl``."""
    import laspy

    h = laspy.LasHeader(point_format=point_format)
    h.scales, h.offsets = [0.001, 0.001, 0.01], [500.0, 200.0, 0.0]
    h.add_extra_dim(laspy.ExtraBytesParams(name="refl", type=np.float32))
    las = laspy.LasData(h, points=laspy.ScaleAwarePointRecord.zeros(1, header=h))
    las.x, las.y, las.z = np.array([510.0]), np.array([210.0]), np.array([1.0])
    if point_format >= 6:  # LAS 1.4: extended records, which outputs keep
        from laspy.vlrs.vlrlist import VLRList

        las.header.evlrs = VLRList([laspy.VLR("MyCo", 7, "calibration", b"E" * 50)])
    las.write(path)
    return str(path)


def _chunk(data, a, b):
    pts, cls, seg, attrs = data
    return pts[a:b], cls[a:b], seg[a:b], {k: v[a:b] for k, v in attrs.items()}


def _piece_chunks(data, a, b, size):
    """The chunks a worker reads for the piece ``a .. b - 1``."""
    for lo, hi in piece_reads(a, b, size):
        hi = min(hi, N)
        for c in range(lo, hi, size):
            yield _chunk(data, c, min(c + size, hi))


def _one_writer(path, like, data, size):
    with LasWriter(path, class_names=NAMES, like=like) as w:
        for a in range(0, N, size):
            w.write(*_chunk(data, a, min(a + size, N)))
    return path.read_bytes()


@pytest.mark.parametrize(
    "suffix, size, point_format",
    [
        (".laz", 12_345, 6),
        (".laz", 30_000, 1),
        (".las", 12_345, 1),
        (".las", 30_000, 6),
    ],
)
def test_pieces_give_the_bytes_of_one_writer(
    tmp_path, data, suffix, size, point_format
):
    """Pieces whose chunks of ``size`` points cross pieces (12 345) or not
    (30 000), encoded from a pickled plan: the header statistics (bounds,
    counts per return, extra dimensions' ranges), the records and, for LAZ,
    the chunk table of one writer."""
    like = _template(tmp_path / f"like{suffix}", point_format)
    expected = _one_writer(tmp_path / f"one{suffix}", like, data, size)
    out = tmp_path / f"pieces{suffix}"
    writer = LasWriter(out, class_names=NAMES, like=like)
    writer.encode(*_chunk(data, 0, 1))  # the layout, from the first point
    pieces = piece_ranges(N, size, writer.compressed)
    assert len(pieces) >= 2
    with LasPieces(writer, size) as group:
        plan = pickle.loads(pickle.dumps(group.plan))  # as a worker gets it
        for a, b in pieces:
            group.add(encode_piece(plan, a, b, _piece_chunks(data, a, b, size)))
    assert group.n_points_ == N
    assert out.read_bytes() == expected
    if point_format >= 6:
        import laspy

        (evlr,) = laspy.read(out).header.evlrs
        assert (evlr.user_id, evlr.record_id, evlr.record_data) == (
            "MyCo",
            7,
            b"E" * 50,
        )


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_no_piece_gives_the_file_of_no_point(tmp_path, suffix):
    one = tmp_path / f"one{suffix}"
    with LasWriter(one, class_names=NAMES):
        pass
    out = tmp_path / f"pieces{suffix}"
    with LasPieces(LasWriter(out, class_names=NAMES), 1000):
        pass
    assert out.read_bytes() == one.read_bytes()


def test_an_encoding_writer_opens_no_file(tmp_path, data):
    out = tmp_path / "never.laz"
    writer = LasWriter(out, class_names=NAMES)
    rec = writer.encode(*_chunk(data, 0, 10))
    assert len(rec) == 10 and writer.header_ is not None
    twin = pickle.loads(pickle.dumps(writer))
    np.testing.assert_array_equal(twin.encode(*_chunk(data, 0, 10)).array, rec.array)
    assert not out.exists()
    with pytest.raises(ValueError, match="segment_id"):
        writer.encode(*_chunk(data, 0, 10)[:2])  # the layout is fixed


def test_misplaced_pieces_raise_and_leave_no_file(tmp_path, data):
    out = tmp_path / "out.laz"

    def group():
        writer = LasWriter(out, class_names=NAMES)
        writer.encode(*_chunk(data, 0, 1))
        return LasPieces(writer, 30_000)

    pieces = piece_ranges(N, 30_000, compressed=True)
    with pytest.raises(ValueError, match="in order"), group() as g:
        (a, b) = pieces[1]
        g.add(encode_piece(g.plan, a, b, _piece_chunks(data, a, b, 30_000)))
    assert not out.exists()
    with pytest.raises(ValueError, match="crosses a multiple"), group() as g:
        encode_piece(g.plan, 0, 60_000, [_chunk(data, 0, 60_000)])
    assert not out.exists()
    # chunks that stop at the piece's end: the statistics of the chunk of
    # 30 000 points it starts are those of its first part only
    with pytest.raises(ValueError, match="statistics"), group() as g:
        for a, b in [(0, 50_000), (50_000, 100_000), (100_000, N)]:
            cuts = sorted({a, b, *range(-(-a // 30_000) * 30_000, b, 30_000)})
            chunks = [_chunk(data, lo, hi) for lo, hi in zip(cuts, cuts[1:])]
            g.add(encode_piece(g.plan, a, b, chunks))
    assert not out.exists()
    with pytest.raises(RuntimeError, match="stop"), group():
        raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


def test_piece_ranges_cover_the_file_in_whole_laz_chunks():
    for n, size in [(1, 1), (N, 12_345), (250_001, 100_000), (10, 3)]:
        for compressed in (False, True):
            pieces = piece_ranges(n, size, compressed)
            assert pieces[0][0] == 0 and pieces[-1][1] == n
            assert all(b == c for (_, b), (c, _) in zip(pieces, pieces[1:]))
            if compressed:
                assert all(b % 50_000 == 0 for _, b in pieces[:-1])
            for a, b in pieces:
                reads = piece_reads(a, b, size)
                assert reads[0][0] == a and reads[-1][1] >= b
                assert reads[-1][1] % size == 0
    with pytest.raises(ValueError, match="chunk_size"):
        piece_ranges(10, 0, False)
