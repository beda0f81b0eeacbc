"""Scene IO: LAS/LAZ and XYZ/CSV read/write, corrupt-file errors, Morton order."""

import pickle
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls.datasets import (
    ASPRS_CLASSES,
    LasWriter,
    PointCloudFileError,
    carried_dimensions,
    iter_las_chunks,
    read_las,
    read_xyz,
    write_las,
    write_xyz,
)
from sklearn_mls.datasets._io import _factorize_labels, class_codes, las_header
from sklearn_mls.exceptions import LasFormatWarning
from sklearn_mls.utils._spatial import morton_codes, morton_order

DATA = Path(__file__).parents[1].parent / "shared" / "data"
SIMPLE = DATA / "las" / "simple.las"
AUTZEN = DATA / "las" / "autzen_trim.laz"
needs_las = pytest.mark.skipif(
    not SIMPLE.is_file(), reason=f"real LAS samples absent ({SIMPLE.parent})"
)


@pytest.fixture
def cloud():
    rng = np.random.default_rng(0)
    pts = rng.uniform([1000, 2000, 10], [1100, 2100, 40], size=(3000, 3))
    labels = rng.choice(
        ["ground", "tree", "building", "car", "pole", "kiosk", "Traffic Sign"], 3000
    )
    seg = rng.integers(-1, 50, 3000)
    return pts, labels, seg


# ----------------------------------------------------------------- real LAS
@pytest.mark.data
@needs_las
def test_read_simple_las():
    scan = read_las(SIMPLE)
    assert scan.points.shape == (1065, 3) and scan.points.dtype == np.float64
    assert set(scan.attributes) == {
        "intensity",
        "return_number",
        "number_of_returns",
        "gps_time",
        "classification",
    }
    assert set(np.unique(scan.attributes["classification"])) == {1, 2}
    assert scan.class_names == {1: "unclassified", 2: "ground"}
    h = scan.header
    assert h["point_count"] == 1065 and h["point_format"] == 3
    assert np.all(scan.points.min(0) >= h["mins"] - 1e-6)
    assert np.all(scan.points.max(0) <= h["maxs"] + 1e-6)


@pytest.mark.data
@needs_las
def test_read_autzen_laz_and_chunks():
    scan = read_las(AUTZEN, attributes=["classification"])
    assert scan.points.shape == (110000, 3)
    assert int((scan.attributes["classification"] == 2).sum()) == 26107
    assert scan.header["crs"] is not None and "PROJCS" in scan.header["crs"]
    chunks = list(
        iter_las_chunks(AUTZEN, chunk_size=40000, attributes=["classification"])
    )
    assert [len(c.points) for c in chunks] == [40000, 40000, 30000]
    assert [c.start for c in chunks] == [0, 40000, 80000]
    np.testing.assert_array_equal(np.vstack([c.points for c in chunks]), scan.points)
    np.testing.assert_array_equal(
        np.concatenate([c.attributes["classification"] for c in chunks]),
        scan.attributes["classification"],
    )


# ------------------------------------------------------------- round trips
@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_write_read_round_trip(tmp_path, cloud, suffix):
    pts, labels, seg = cloud
    rng = np.random.default_rng(1)
    attrs = {
        "intensity": rng.integers(0, 65535, len(pts)).astype(np.uint16),
        "gps_time": rng.uniform(0, 1e5, len(pts)),
        "return_number": rng.integers(1, 4, len(pts)).astype(np.uint8),
        "curvature": rng.normal(size=len(pts)).astype(np.float32),
    }
    wkt = 'LOCAL_CS["test"]'
    path = tmp_path / f"scan{suffix}"
    write_las(path, pts, labels, seg, attributes=attrs, crs=wkt)
    scan = read_las(path, attributes="all")
    assert scan.header["compressed"] is (suffix == ".laz")
    np.testing.assert_allclose(scan.points, pts, atol=0.0005 + 1e-9)
    expected = {
        "ground": 2,
        "tree": 5,
        "building": 6,
        "car": 64,
        "pole": 66,
        "Traffic Sign": 69,
        "kiosk": 100,
    }
    codes = scan.attributes["classification"]
    for lab, code in expected.items():
        assert np.all(codes[labels == lab] == code), lab
        assert scan.class_names[code] == lab
    assert scan.header["class_codes"] == {v: k for k, v in expected.items()}
    assert scan.attributes["segment_id"].dtype == np.int32
    np.testing.assert_array_equal(scan.attributes["segment_id"], seg)
    np.testing.assert_array_equal(scan.attributes["intensity"], attrs["intensity"])
    np.testing.assert_array_equal(
        scan.attributes["return_number"], attrs["return_number"]
    )
    np.testing.assert_allclose(scan.attributes["gps_time"], attrs["gps_time"])
    np.testing.assert_array_equal(scan.attributes["curvature"], attrs["curvature"])
    assert "segment_id" in scan.header["extra_dimensions"]
    assert scan.header["crs"] == wkt


def test_write_las_class_names_and_codes(tmp_path):
    pts = np.arange(12, dtype=float).reshape(4, 3)
    path = tmp_path / "a.las"
    write_las(path, pts, [0, 1, -1, 2], class_names=["tree", "lamp_post", "widget"])
    scan = read_las(path)
    assert scan.attributes["classification"].tolist() == [5, 67, 1, 100]
    assert scan.class_names[67] == "lamp_post" and scan.class_names[100] == "widget"
    # integer codes pass through; explicit codes override
    write_las(path, pts, np.array([2, 6, 70, 2]))
    assert read_las(path).attributes["classification"].tolist() == [2, 6, 70, 2]
    write_las(path, pts, ["car", "car", "x", "ground"], class_codes={"car": 200})
    scan = read_las(path)
    assert scan.attributes["classification"].tolist() == [200, 200, 100, 2]
    # no classification: unclassified
    write_las(path, pts)
    assert read_las(path).attributes["classification"].tolist() == [1] * 4
    assert ASPRS_CLASSES[2] == "ground" and ASPRS_CLASSES[6] == "building"


def test_class_codes_mapping_is_stable():
    a = class_codes(["zeta", "alpha", "tree", "car"])
    assert a == {"alpha": 100, "car": 64, "tree": 5, "zeta": 101}
    assert class_codes(["bush", "Lamp Post", "street-light"]) == {
        "Lamp Post": 67,
        "bush": 4,
        "street-light": 68,
    }
    with pytest.raises(ValueError, match="0..255"):
        class_codes(["a"], {"a": 300})


@pytest.mark.parametrize("k", [1, 5, 40])
def test_factorize_labels_matches_unique(k):
    rng = np.random.default_rng(k)
    lab = np.array([f"c{i}" for i in range(k)])[rng.integers(0, k, 5000)]
    for arr in (lab, lab.astype(object), lab[:0]):
        u, inv = _factorize_labels(arr)
        u0, inv0 = np.unique(arr.astype(str), return_inverse=True)
        np.testing.assert_array_equal(u, u0)
        np.testing.assert_array_equal(inv, inv0.reshape(-1))


def test_write_las_errors(tmp_path):
    pts = np.zeros((3, 3))
    with pytest.raises(ValueError, match="point format 3"):
        write_las(tmp_path / "a.las", pts, ["car"] * 3, point_format=3)
    with pytest.raises(ValueError, match="shape"):
        write_las(tmp_path / "a.las", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="classification"):
        write_las(tmp_path / "a.las", pts, [1, 2])
    with pytest.raises(ValueError, match="segment_id"):
        write_las(tmp_path / "a.las", pts, segment_id=[0.5, 1, 2])
    with pytest.raises(ValueError, match="non-finite"):
        write_las(tmp_path / "a.las", [[0, 0, np.nan]])
    with pytest.raises(ValueError, match="coarser scale"):
        write_las(tmp_path / "a.las", [[0, 0, 0], [1e7, 0, 0]])
    with pytest.raises(ValueError, match="index into class_names"):
        write_las(tmp_path / "a.las", pts, [0, 1, 5], class_names=["a", "b"])
    # values their field cannot hold are refused, never wrapped
    for kw, match in [
        (dict(segment_id=np.array([0, 2**31, 5])), r"segment_id .*int32"),
        (dict(attributes={"intensity": [1, 70000, -3]}), r"intensity .*0 to 65535"),
        (dict(attributes={"user_data": np.array([1, 256, 3])}), r"user_data .*uint8"),
        (dict(attributes={"intensity": [1.0, np.nan, 2.0]}), "non-finite"),
    ]:
        with pytest.raises(ValueError, match=match):
            write_las(tmp_path / "a.las", pts, **kw)
    assert not (tmp_path / "a.las").exists()


def test_read_las_attribute_selection_and_sort(tmp_path, cloud):
    pts, labels, seg = cloud
    path = tmp_path / "s.laz"
    write_las(path, pts, labels, seg)
    assert read_las(path, attributes=None).attributes == {}
    assert set(read_las(path, attributes=["segment_id"]).attributes) == {"segment_id"}
    with pytest.raises(ValueError, match="no dimension"):
        read_las(path, attributes=["nope"])
    plain = read_las(path, attributes=["segment_id"])
    assert plain.order is None
    s = read_las(path, attributes=["segment_id"], sort="morton")
    assert sorted(s.order.tolist()) == list(range(len(pts)))
    np.testing.assert_array_equal(s.points, plain.points[s.order])
    np.testing.assert_array_equal(
        s.attributes["segment_id"], plain.attributes["segment_id"][s.order]
    )
    codes = morton_codes(s.points)
    assert np.all(np.diff(codes.astype(np.float64)) >= 0)
    with pytest.raises(ValueError, match="sort"):
        read_las(path, sort="hilbert")


def test_iter_las_chunks_matches_read(tmp_path, cloud):
    pts, labels, seg = cloud
    path = tmp_path / "c.las"
    write_las(path, pts, labels, seg)
    full = read_las(path, attributes=["segment_id"])
    chunks = list(iter_las_chunks(path, chunk_size=1000, attributes=["segment_id"]))
    assert [(c.start, c.stop) for c in chunks] == [
        (0, 1000),
        (1000, 2000),
        (2000, 3000),
    ]
    np.testing.assert_array_equal(np.vstack([c.points for c in chunks]), full.points)
    with pytest.raises(ValueError, match="chunk_size"):
        next(iter_las_chunks(path, chunk_size=0))


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_writer_chunks_equal_single_write(tmp_path, cloud, suffix):
    pts, labels, seg = cloud
    inten = np.arange(len(pts), dtype=np.uint16)
    one = tmp_path / f"one{suffix}"
    write_las(one, pts, labels, seg, attributes={"intensity": inten})
    many = tmp_path / f"many{suffix}"
    offset = np.floor(pts.min(axis=0))
    with LasWriter(many, labels=np.unique(labels), offset=offset) as w:
        for a in range(0, len(pts), 700):
            b = a + 700
            w.write(pts[a:b], labels[a:b], seg[a:b], {"intensity": inten[a:b]})
    assert w.n_points_ == len(pts)
    r1, r2 = read_las(one, attributes="all"), read_las(many, attributes="all")
    np.testing.assert_array_equal(r1.points, r2.points)
    for k in r1.attributes:
        np.testing.assert_array_equal(r1.attributes[k], r2.attributes[k], err_msg=k)
    assert r1.class_names == r2.class_names
    np.testing.assert_allclose(r2.header["mins"], pts.min(0), atol=1e-3)
    np.testing.assert_allclose(r2.header["maxs"], pts.max(0), atol=1e-3)


def test_las_writer_errors(tmp_path):
    p = tmp_path / "w.las"
    with LasWriter(p) as w:
        w.write(np.zeros((2, 3)), ["car", "car"])
        with pytest.raises(ValueError, match="not declared"):
            w.write(np.zeros((1, 3)), ["tree"])
        with pytest.raises(ValueError, match="same segment_id"):
            w.write(np.zeros((1, 3)), ["car"], segment_id=[0])
    assert read_las(p).attributes["classification"].tolist() == [64, 64]
    with pytest.raises(RuntimeError, match="stop"), LasWriter(p) as w:
        w.write(np.zeros((2, 3)))
        raise RuntimeError("stop")
    # no half-written file left behind: the complete one before stays
    assert read_las(p).attributes["classification"].tolist() == [64, 64]
    assert sorted(q.name for q in tmp_path.iterdir()) == ["w.las"]
    with LasWriter(tmp_path / "empty.laz"):
        pass
    assert read_las(tmp_path / "empty.laz").points.shape == (0, 3)
    with LasWriter(p, class_names=["pole", "tree"]) as w:
        w.write(np.ones((3, 3)), [1, -1, 0])
    scan = read_las(p)
    assert scan.attributes["classification"].tolist() == [5, 1, 66]


# ------------------------------------------------------ writing like an input
def _assert_kept(out, src, names):
    """Every named dimension and the coordinates of ``src`` are in ``out``."""
    np.testing.assert_allclose(out.points, src.points, atol=1e-9)
    for k in names:
        np.testing.assert_array_equal(out.attributes[k], src.attributes[k], err_msg=k)
    dims = out.header["dimensions"]
    assert len(dims) == len(set(dims)), dims
    assert not {"scan_angle", "scan_angle_rank"} <= set(dims)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_write_like_keeps_format_version_and_records(
    tmp_path, las12_format3, las_records, suffix
):
    rng = np.random.default_rng(0)
    made = las12_format3(tmp_path / "in.las", rng.uniform(0, 50, (400, 3)))
    src = read_las(tmp_path / "in.las", attributes="all")
    keep = carried_dimensions(src.header)
    assert set(made) <= set(keep) and "classification" not in keep
    attrs = {k: src.attributes[k] for k in keep}
    seg = rng.integers(-1, 5, 400)
    for like in (src.header, tmp_path / "in.las"):
        out_path = tmp_path / f"out{suffix}"
        with warnings.catch_warnings():
            warnings.simplefilter("error", LasFormatWarning)
            write_las(
                out_path, src.points, [2, 1] * 200, seg, attributes=attrs, like=like
            )
        out = read_las(out_path, attributes="all")
        assert (out.header["version"], out.header["point_format"]) == ("1.2", 3)
        np.testing.assert_array_equal(out.header["scales"], src.header["scales"])
        np.testing.assert_array_equal(out.header["offsets"], src.header["offsets"])
        _assert_kept(out, src, keep)
        np.testing.assert_array_equal(out.attributes["segment_id"], seg)
        assert out.header["crs"] == src.header["crs"] and "UTM" in out.header["crs"]
        h_in, rec_in = las_records(tmp_path / "in.las")
        h_out, rec_out = las_records(out_path)
        assert set(rec_in) <= set(rec_out)
        assert h_out.global_encoding.gps_time_type == h_in.global_encoding.gps_time_type


def test_write_like_changes_format_only_for_high_codes_and_says_so(
    tmp_path, las12_format3, las_records
):
    rng = np.random.default_rng(1)
    las12_format3(tmp_path / "in.las", rng.uniform(0, 50, (300, 3)))
    src = read_las(tmp_path / "in.las", attributes="all")
    attrs = {k: src.attributes[k] for k in carried_dimensions(src.header)}
    labels = np.array(["car", "ground", "tree"])[rng.integers(0, 3, 300)]
    writer = LasWriter(
        tmp_path / "out.laz", labels=["car", "ground", "tree"], like=src.header
    )
    with pytest.warns(LasFormatWarning) as record, writer as w:
        for a in range(0, 300, 100):
            part = {k: v[a : a + 100] for k, v in attrs.items()}
            w.write(src.points[a : a + 100], labels[a : a + 100], attributes=part)
    assert len(record) == 1
    assert "point format 7 (LAS 1.4) instead of the input's 3 (LAS 1.2)" in str(
        record[0].message
    )
    out = read_las(tmp_path / "out.laz", attributes="all")
    assert (out.header["version"], out.header["point_format"]) == ("1.4", 7)
    kept = [k for k in attrs if k != "scan_angle_rank"]
    _assert_kept(out, src, kept)
    assert "scan_angle_rank" not in out.header["dimensions"]
    # whole degrees in 0.006 degree steps: within half a step
    np.testing.assert_allclose(
        out.attributes["scan_angle"] * 0.006,
        src.attributes["scan_angle_rank"],
        atol=0.003,
    )
    h_in, rec_in = las_records(tmp_path / "in.las")
    h_out, rec_out = las_records(tmp_path / "out.laz")
    assert set(rec_in) <= set(rec_out) and h_out.global_encoding.wkt
    assert out.class_names[64] == "car"


def test_scan_angle_is_stored_once_without_like(tmp_path):
    pts = np.random.default_rng(2).uniform(0, 10, (50, 3))
    rank = np.arange(-25, 25, dtype=np.int8)
    write_las(tmp_path / "a.las", pts, attributes={"scan_angle_rank": rank})
    out = read_las(tmp_path / "a.las", attributes="all")
    assert out.header["point_format"] == 6
    assert "scan_angle_rank" not in out.header["dimensions"]
    np.testing.assert_allclose(out.attributes["scan_angle"] * 0.006, rank, atol=0.003)
    # a standard field the chosen format lacks is refused, not made an extra
    with pytest.raises(ValueError, match="point format 6 has no 'red' field"):
        write_las(tmp_path / "b.las", pts, point_format=6, attributes={"red": rank * 0})
    with pytest.raises(ValueError, match="has no 'path'"):
        write_las(tmp_path / "c.las", pts, like={"point_format": 3})
    with pytest.raises(TypeError, match="like="):
        write_las(tmp_path / "c.las", pts, like=3)


@pytest.mark.data
@pytest.mark.skipif(not AUTZEN.is_file(), reason=f"{AUTZEN} absent")
def test_write_like_real_autzen(tmp_path, las_records):
    src = read_las(AUTZEN, attributes="all")
    keep = carried_dimensions(src.header)
    attrs = {k: src.attributes[k] for k in keep}
    cls = src.attributes["classification"]
    write_las(tmp_path / "a.laz", src.points, cls, attributes=attrs, like=src.header)
    out = read_las(tmp_path / "a.laz", attributes="all")
    assert (out.header["version"], out.header["point_format"]) == ("1.2", 3)
    _assert_kept(out, src, [*keep, "classification"])
    assert set(las_records(AUTZEN)[1]) <= set(las_records(tmp_path / "a.laz")[1])


# ---------------------------------------------------------- corrupt files
def _truncated_copies(src, tmp_path, record_size=None):
    data = src.read_bytes()
    cuts = {"half": len(data) // 2, "tail": len(data) - 7, "header": 150}
    if record_size:
        cuts["boundary"] = len(data) - 10 * record_size  # laspy alone reads this
    out = {}
    for name, n in cuts.items():
        p = tmp_path / f"{src.stem}_{name}{src.suffix}"
        p.write_bytes(data[:n])
        out[name] = p
    return out


def _assert_clear(exc_info, path):
    assert str(path) in str(exc_info.value)
    assert exc_info.value.filename == str(path)


@pytest.mark.data
@needs_las
def test_truncated_real_las(tmp_path):
    src = tmp_path / "simple.las"
    shutil.copy(SIMPLE, src)
    for p in _truncated_copies(src, tmp_path, record_size=34).values():
        with pytest.raises(PointCloudFileError) as ei:
            read_las(p)
        _assert_clear(ei, p)
        with pytest.raises(PointCloudFileError) as ei:
            list(iter_las_chunks(p, chunk_size=100))
        _assert_clear(ei, p)


def test_truncated_and_garbage_files(tmp_path, cloud):
    pts, labels, seg = cloud
    for suffix in (".las", ".laz"):
        src = tmp_path / f"mine{suffix}"
        write_las(src, pts, labels, seg)
        rs = None if suffix == ".laz" else read_las(src).header["point_record_size"]
        for p in _truncated_copies(src, tmp_path, record_size=rs).values():
            with pytest.raises(PointCloudFileError) as ei:
                read_las(p)
            _assert_clear(ei, p)
            with pytest.raises(PointCloudFileError) as ei:
                list(iter_las_chunks(p, chunk_size=500))
            _assert_clear(ei, p)
        # a valid header followed by garbage bytes
        good = src.read_bytes()
        bad = tmp_path / f"garbled{suffix}"
        rng = np.random.default_rng(3)
        bad.write_bytes(
            good[:1500] + rng.integers(0, 256, 20000, dtype=np.uint8).tobytes()
        )
        with pytest.raises(PointCloudFileError) as ei:
            read_las(bad)
        _assert_clear(ei, bad)
    noise = tmp_path / "noise.las"
    noise.write_bytes(
        np.random.default_rng(4).integers(0, 256, 5000, dtype=np.uint8).tobytes()
    )
    with pytest.raises(PointCloudFileError, match="noise.las"):
        read_las(noise)
    empty = tmp_path / "empty.laz"
    empty.write_bytes(b"")
    with pytest.raises(PointCloudFileError, match="empty.laz"):
        read_las(empty)
    with pytest.raises(FileNotFoundError):
        read_las(tmp_path / "missing.las")
    err = PointCloudFileError("f.las", "broken")
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == "f.las: broken" and again.filename == "f.las"
    assert isinstance(err, ValueError)


# -------------------------------------------------------------------- text
def test_read_xyz_formats(tmp_path):
    cases = {
        "a.csv": "x,y,z,intensity\n0,0,0,10\n1,2,3,20\n",
        "b.xyz": "0 0 0\n1 2 3\n",
        "c.txt": "# comment\nX;Y;Z\n0;0;0\n1;2;3\n",
        "d.txt": "0\t0\t0\t5\n1\t2\t3\t6\n",
        "e.csv": "0, 0, 0\n1, 2, 3\n",
        "f.pts": "0 0  0 7\n1   2 3 8\n",
        "g.pts": "2\n0 0 0 7 1 2 3\n1 2 3 8 4 5 6\n",
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        c = read_xyz(p)
        np.testing.assert_array_equal(c.points, [[0, 0, 0], [1, 2, 3]], err_msg=name)
    assert read_xyz(tmp_path / "a.csv").attributes["intensity"].tolist() == [10, 20]
    assert read_xyz(tmp_path / "d.txt").attributes["c3"].tolist() == [5, 6]
    assert read_xyz(tmp_path / "c.txt").header["has_header"]
    p = tmp_path / "g.csv"
    p.write_text("label,a,b,c,d\ncar,1,2,3,4\ncar,5,6,7,8\n")
    c = read_xyz(p, xyz=("b", "c", "d"))
    assert c.points.tolist() == [[2, 3, 4], [6, 7, 8]]
    assert c.header["skipped_columns"] == ["label"] and list(c.attributes) == ["a"]
    c = read_xyz(tmp_path / "b.xyz", columns=["u", "v", "w"])
    assert c.header["columns"] == ["u", "v", "w"]
    with pytest.raises(ValueError, match="xyz"):
        read_xyz(p, xyz=("a", "b", "nope"))


def test_read_xyz_bad_files(tmp_path):
    bad = {
        "ragged.xyz": "0 0 0\n1 2 3\n4 5\n",
        "cut.csv": "x,y,z\n0,0,0\n1,2,3\n4,5",
        "word.xyz": "0 0 0\n1 two 3\n",
        "empty.xyz": "",
        "comments.xyz": "# only\n# comments\n",
        "header_only.csv": "x,y,z\n",
        "nan.xyz": "0 0 0\nnan 1 1\n",
        "two_cols.xyz": "0 0\n1 1\n",
        "short.pts": "3\n0 0 0 7\n1 2 3 8\n",
    }
    for name, text in bad.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(PointCloudFileError) as ei:
            read_xyz(p)
        _assert_clear(ei, p)
    garbage = tmp_path / "garbage.xyz"
    garbage.write_bytes(
        np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes()
    )
    with pytest.raises(PointCloudFileError, match="garbage.xyz"):
        read_xyz(garbage)
    with pytest.raises(FileNotFoundError):
        read_xyz(tmp_path / "missing.xyz")


@pytest.mark.parametrize("name", ["o.csv", "o.xyz", "o.txt"])
def test_write_xyz_round_trip(tmp_path, name):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(50, 3)) * 100
    lab = rng.integers(0, 9, 50)
    inten = rng.uniform(size=50)
    p = tmp_path / name
    write_xyz(p, pts, {"label": lab, "intensity": inten}, precision=8)
    c = (
        read_xyz(p)
        if name.endswith(".csv")
        else read_xyz(p, columns=["x", "y", "z", "label", "intensity"])
    )
    np.testing.assert_allclose(c.points, pts, atol=1e-8)
    np.testing.assert_array_equal(c.attributes["label"], lab)
    np.testing.assert_allclose(c.attributes["intensity"], inten, atol=1e-8)
    assert p.read_text().startswith("x,y,z,label") == name.endswith(".csv")
    with pytest.raises(ValueError, match="shape"):
        write_xyz(p, pts, {"bad": lab[:3]})


# -------------------------------------------------------------- morton order
def test_morton_codes_and_order():
    grid = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1]], float)
    assert morton_codes(grid, cell=1).tolist() == [0, 1, 2, 3, 4]
    assert morton_codes(np.array([[2.0, 0, 0]]), cell=1, origin=[0, 0, 0]).tolist() == [
        8
    ]
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 100, size=(20000, 4))
    order = morton_order(pts)
    assert order.dtype == np.int64 and np.array_equal(np.sort(order), np.arange(20000))
    # locality: consecutive sorted points are far closer than random pairs
    s = pts[order, :3]
    step = np.linalg.norm(np.diff(s, axis=0), axis=1)
    rand = np.linalg.norm(np.diff(pts[:, :3], axis=0), axis=1)
    assert np.median(step) < 0.1 * np.median(rand)
    # coarse cell: codes along the order are non-decreasing, deterministic
    o = morton_order(pts, cell=50.0)
    assert np.all(np.diff(morton_codes(pts, cell=50.0)[o].astype(float)) >= 0)
    np.testing.assert_array_equal(o, morton_order(pts, cell=50.0))
    # compiled and NumPy keys agree
    from sklearn_mls.utils import _spatial

    lo = pts[:, :3].min(axis=0)
    cell = np.ptp(pts[:, :3], axis=0).max() / _spatial._MAX_CELL
    ref = _spatial._codes_numpy(pts[:, :3], lo, cell)
    np.testing.assert_array_equal(morton_codes(pts), ref)
    kernel = _spatial._numba_kernel()
    if kernel is not None:
        out = np.empty(len(pts), dtype=np.uint64)
        kernel(np.ascontiguousarray(pts[:, :3]), lo, cell, out)
        np.testing.assert_array_equal(out, ref)
    assert morton_order(np.zeros((0, 3))).shape == (0,)
    assert sorted(morton_order(np.zeros((5, 3))).tolist()) == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="non-finite"):
        morton_order([[0, 0, np.inf]])
    with pytest.raises(ValueError, match="3 columns"):
        morton_order(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="cell"):
        morton_order(pts, cell=-1)


def test_segment_labels_majority_purity_and_non_object_classes():
    from sklearn_mls.datasets import segment_labels

    codes = np.array([2, 2, 2, 64, 64, 64, 6, 65, 65, 66, 1, 1])
    index = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 2, -1, 3])
    names = {64: "car", 65: "tree", 66: "pole"}
    keep, labels = segment_labels(codes, index, 4, names)
    # segment 0 is ground, 3 unclassified: never object labels
    assert keep.tolist() == [1, 2] and labels.tolist() == ["car", "tree"]
    keep, _ = segment_labels(codes, index, 4, names, min_purity=0.7)
    assert keep.tolist() == [1]  # car 3/4 of its points, tree 2/3
    with pytest.raises(ValueError, match="min_purity"):
        segment_labels(codes, index, 4, names, min_purity=2)
    # an index past the segments, a length mismatch, a negative code: named
    with pytest.raises(ValueError, match=r"index\[11\] = 3 is not a segment"):
        segment_labels(codes, index, 3, names)
    with pytest.raises(ValueError, match="one length"):
        segment_labels(codes[:-1], index, 4, names)
    with pytest.raises(ValueError, match=r"codes\[0\] = -2"):
        segment_labels(np.r_[-2, codes[1:]], index, 4, names)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_compiled_coordinate_passes_equal_the_array_arithmetic(tmp_path, suffix):
    import laspy

    from sklearn_mls.datasets import _io

    rng = np.random.default_rng(7)
    n = _io._KERNEL_POINTS + 11  # past the size that takes the kernels
    scale, offset = np.array([0.001, 0.01, 0.002]), np.array([500.0, -20.0, 3.0])
    ints = rng.integers(-(10**6), 10**6, size=(n, 3))
    pts = ints * scale + offset
    pts[:20] += 0.5 * scale  # half-way values: rounded half to even
    pts[20:40] = -pts[20:40]
    path = tmp_path / f"p{suffix}"
    write_las(path, pts, scale=scale, offset=offset)
    raw = laspy.read(path)
    stored = np.column_stack([np.asarray(raw.points.array[d]) for d in "XYZ"])
    np.testing.assert_array_equal(stored, np.round((pts - offset) / scale))
    got = read_las(path, attributes=None).points
    expected = stored * raw.header.scales + raw.header.offsets
    assert got.tobytes() == expected.tobytes()
    # a small record takes the numpy path: the same values
    small = read_las(path, attributes=None).points[:100]
    write_las(tmp_path / f"s{suffix}", small, scale=scale, offset=offset)
    again = read_las(tmp_path / f"s{suffix}", attributes=None).points
    assert again.tobytes() == small.tobytes()


@pytest.mark.parametrize("n", [1000, 70_000])
def test_grow_header_is_laspys_grow(n):
    # the writer's header statistics: the same as laspy's own grow
    import laspy

    from sklearn_mls.datasets._las_records import grow_header

    rng = np.random.default_rng(0)
    for fmt in (1, 6):
        header = laspy.LasHeader(point_format=fmt, version="1.4")
        header.scales = [0.01, 0.01, 0.001]
        header.offsets = [100.0, -5.0, 2.0]
        rec = laspy.ScaleAwarePointRecord.zeros(n, header=header)
        rec.X = rng.integers(-(2**30), 2**30, n)
        rec.Y = rng.integers(-1000, 1000, n)
        rec.Z = rng.integers(0, 5, n)
        rec.gps_time = rng.uniform(0, 1e5, n)
        top = 7 if fmt == 1 else 15
        rec.return_number = rng.integers(0, top + 1, n)
        a, b = header.copy(), header.copy()
        for _ in range(2):  # twice: the statistics accumulate
            a.grow(rec)
            grow_header(b, rec)
        assert a.point_count == b.point_count == 2 * n
        np.testing.assert_array_equal(a.mins, b.mins)
        np.testing.assert_array_equal(a.maxs, b.maxs)
        assert (a.min_gps_time, a.max_gps_time) == (b.min_gps_time, b.max_gps_time)
        np.testing.assert_array_equal(
            a.number_of_points_by_return, b.number_of_points_by_return
        )
        assert a.number_of_points_by_return.dtype == b.number_of_points_by_return.dtype


@pytest.mark.skipif(not AUTZEN.is_file(), reason=f"{AUTZEN} absent")
def test_unit_from_geotiff_keys_without_wkt(tmp_path):
    # the same feet CRS given only as GeoTIFF keys (no WKT, no pyproj to
    # parse them): the unit is read from ProjLinearUnitsGeoKey, not 1 m
    import laspy

    las = laspy.read(AUTZEN)
    assert las_header(AUTZEN)["unit"] == pytest.approx(0.3048)
    las.header.vlrs = [
        v for v in las.header.vlrs if type(v).__name__ != "WktCoordinateSystemVlr"
    ]
    path = tmp_path / "geokeys.laz"
    las.write(path)
    header = las_header(path)
    assert "PROJCS" not in (header["crs"] or "")
    assert header["unit"] == pytest.approx(0.3048)
    pts = np.c_[np.zeros((3, 2)), np.arange(3.0)]
    write_las(tmp_path / "plain.las", pts)
    assert las_header(tmp_path / "plain.las")["unit"] == 1.0


def test_a_failed_write_keeps_the_file_already_there(tmp_path):
    """write_las and LasWriter never delete or truncate a file at their path
    when they fail: the points go to a temporary moved in when complete (a
    rejected input deleted the user's file before any byte was written)."""
    from sklearn_mls.datasets import LasWriter, write_las

    path = tmp_path / "survey.las"
    write_las(path, np.zeros((3, 3)))
    before = path.read_bytes()
    with pytest.raises(ValueError, match="non-finite"):
        write_las(path, np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(ValueError):
        write_las(path, np.zeros((2, 3)), classification=[300, 1])
    with pytest.raises(RuntimeError, match="stop"), LasWriter(path) as w:
        w.write(np.ones((5, 3)))
        raise RuntimeError("stop")  # after a chunk was written
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["survey.las"]  # no temporary
    write_las(path, np.ones((4, 3)))  # a complete write replaces it
    assert path.read_bytes() != before and len(list(tmp_path.iterdir())) == 1
    with pytest.raises(FileNotFoundError, match="no_such_folder"):
        write_las(tmp_path / "no_such_folder" / "a.las", np.zeros((2, 3)))


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_extended_records_of_the_input_are_kept(tmp_path, suffix):
    """A LAS 1.4 input's EVLRs (here its WKT CRS, in feet, and a vendor
    record) are in a copy written like it: they were dropped, and the copy
    read as metres. A new ``crs=`` replaces the CRS records, EVLRs too."""
    import laspy
    from laspy.vlrs.known import WktCoordinateSystemVlr
    from laspy.vlrs.vlrlist import VLRList

    from sklearn_mls.datasets import carried_dimensions, read_las, write_las

    wkt = (
        'PROJCS["NAD83 / Oregon GIC Lambert (ft)",GEOGCS["NAD83",DATUM["D",'
        'SPHEROID["GRS 1980",6378137,298.257222101]],PRIMEM["Greenwich",0],'
        'UNIT["degree",0.0174532925199433]],PROJECTION["Lambert_Conformal_Conic_2SP"],'
        'UNIT["foot",0.3048]]'
    )
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.global_encoding.wkt = True
    las = laspy.LasData(h)
    las.x, las.y, las.z = np.random.default_rng(0).uniform(0, 50, (3, 50))
    vendor = laspy.VLR("MyCo", 7, "calib", b"E" * 50)
    las.header.evlrs = VLRList([WktCoordinateSystemVlr(wkt), vendor])
    src = tmp_path / f"in{suffix}"
    las.write(src)
    scan = read_las(src, "all")
    assert scan.header["unit"] == pytest.approx(0.3048)
    out = tmp_path / f"out{suffix}"
    attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}
    write_las(out, scan.points, attributes=attrs, like=scan.header)
    copy = read_las(out)
    assert copy.header["unit"] == pytest.approx(0.3048)
    evlrs = laspy.read(out).header.evlrs
    assert [v.user_id for v in evlrs] == ["LASF_Projection", "MyCo"]
    assert not any(
        type(v).__name__ == "WktCoordinateSystemVlr"
        for v in laspy.read(out).header.vlrs
    )
    np.testing.assert_allclose(copy.points, scan.points)
    # a CRS given anew replaces the input's, wherever it was stored
    metres = 'LOCAL_CS["m",UNIT["metre",1]]'
    write_las(out, scan.points, like=scan.header, crs=metres)
    header = laspy.read(out).header
    assert [v.user_id for v in header.evlrs] == ["MyCo"]
    assert read_las(out).header["unit"] == pytest.approx(1.0)


def test_array_extra_dimensions_round_trip(tmp_path):
    """An array extra dimension (LAS 1.4 '3f4', e.g. normals) is carried by a
    copy written like its input, chunk by chunk, and can be written anew
    (it raised 'must have shape (n,)': segment crashed on such scans)."""
    import laspy

    from sklearn_mls.datasets import (
        LasWriter,
        carried_dimensions,
        iter_las_chunks,
        read_las,
        write_las,
    )

    rng = np.random.default_rng(0)
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.add_extra_dim(laspy.ExtraBytesParams(name="normal", type="3f4"))
    las = laspy.LasData(h)
    las.x, las.y, las.z = rng.uniform(0, 50, (3, 500))
    las.normal = rng.normal(size=(500, 3)).astype("f4")
    src = tmp_path / "normals.las"
    las.write(src)
    scan = read_las(src, "all")
    assert scan.attributes["normal"].shape == (500, 3)
    keep = carried_dimensions(scan.header)
    out = tmp_path / "copy.laz"
    with LasWriter(out, like=scan.header) as w:
        for chunk in iter_las_chunks(src, 120, attributes="all"):
            w.write(chunk.points, None, None, {k: chunk.attributes[k] for k in keep})
    np.testing.assert_array_equal(laspy.read(out).normal, las.normal)
    pair = np.arange(20, dtype=np.int16).reshape(10, 2)
    write_las(tmp_path / "new.las", np.zeros((10, 3)), attributes={"pair": pair})
    np.testing.assert_array_equal(
        read_las(tmp_path / "new.las", "all").attributes["pair"], pair
    )
    with pytest.raises(
        ValueError, match=r"attributes\['bad'\] must have shape \(10,\)"
    ):
        write_las(
            tmp_path / "bad.las",
            np.zeros((10, 3)),
            attributes={"bad": np.zeros((10, 4))},
        )


def test_text_files_with_a_byte_order_mark(tmp_path):
    """A UTF-8 byte-order mark (Excel and Windows exports) is not part of the
    first column's name: 'Y,X,Z' read its axes swapped and a leading
    'intensity' column was dropped."""
    from sklearn_mls.datasets import read_scan, read_xyz

    for bom in (b"", b"\xef\xbb\xbf"):
        p = tmp_path / "pts.csv"
        p.write_bytes(bom + b"Y,X,Z\n4000000.5,500000.25,12.0\n")
        assert read_xyz(p).points.tolist() == [[500000.25, 4000000.5, 12.0]]
        p = tmp_path / "scan.csv"
        p.write_bytes(bom + b"intensity,x,y,z\n900,1,2,3\n")
        assert read_scan(p).attributes["intensity"].tolist() == [900]


def test_header_inference_keeps_data_rows_with_text(tmp_path):
    """A first row whose non-numeric tokens are data (a trailing delimiter,
    an empty field, a class-name column) is read as a point, not taken for
    a header; a file mixing spaces and tabs is whitespace-separated."""
    from sklearn_mls.datasets import read_xyz

    cases = {
        "trailing.csv": "1,2,3,\n4,5,6,\n7,8,9,\n",
        "empty.csv": "1,2,3,,5\n4,5,6,7,8\n7,8,9,1,2\n",
        "label.xyz": "1 2 3 car\n4 5 6 tree\n7 8 9 car\n",
        "mixed.xyz": "1 2 3\n4\t5\t6\n7\t8\t9\n",
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        cloud = read_xyz(tmp_path / name)
        assert cloud.points.tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9]], name
        assert not cloud.header["has_header"], name
    (tmp_path / "named.csv").write_text("x,y,z,label\n1,2,3,car\n4,5,6,tree\n")
    assert read_xyz(tmp_path / "named.csv").header["has_header"]


def test_write_xyz_refuses_a_column_name_twice(tmp_path):
    from sklearn_mls.datasets import write_xyz

    with pytest.raises(ValueError, match="c3"):
        write_xyz(tmp_path / "a.csv", np.zeros((2, 4)), attributes={"c3": [1, 2]})


def test_truncated_kitti_files_are_refused(tmp_path):
    from sklearn_mls.datasets import read_kitti_bin
    from sklearn_mls.datasets._errors import PointCloudFileError

    path = tmp_path / "scan.bin"
    path.write_bytes(np.ones((2, 4), np.float32).tobytes() + b"xyz")  # 35 bytes
    with pytest.raises(PointCloudFileError, match="35 bytes"):
        read_kitti_bin(path)
    np.ones((2, 4), np.float32).tofile(path)
    labels = tmp_path / "scan.label"
    labels.write_bytes(np.zeros(2, "<u4").tobytes() + b"x")  # 9 bytes
    from sklearn_mls.datasets import load_semantickitti_frame

    with pytest.raises(PointCloudFileError, match="9 bytes"):
        load_semantickitti_frame(path, labels)


def test_bad_rows_are_named_by_their_line(tmp_path):
    """A short row, text in a number column and a NaN coordinate are named by
    their line in the file (comments and blank lines counted), one way."""
    from sklearn_mls.datasets import read_xyz
    from sklearn_mls.datasets._errors import PointCloudFileError

    good = "\n".join(f"{i} {i} {i} 5" for i in range(20))
    for bad, message in [
        ("1 2", "line 24 has 2 columns, fewer than 4"),
        ("1 abc 3 5", "line 24, column 2: 'abc' is not a number"),
        ("1 nan 3 5", "non-finite coordinates on line 24"),
    ]:
        path = tmp_path / "cloud.xyz"
        path.write_text("# scan\nx y z i\n\n" + good + "\n" + bad + "\n")
        with pytest.raises(PointCloudFileError, match=message):
            read_xyz(path)


def test_crs_that_is_not_wkt_is_refused_without_pyproj(tmp_path):
    pytest.importorskip("laspy")
    import importlib.util

    pts = np.random.default_rng(0).uniform(0, 10, (50, 3))
    path = tmp_path / "out.las"
    path.write_bytes(b"keep")
    if importlib.util.find_spec("pyproj") is None:
        with pytest.raises(ValueError, match=r"crs='EPSG:2994' is not OGC WKT"):
            write_las(path, pts, crs="EPSG:2994")
        assert path.read_bytes() == b"keep"  # the file already there is kept
    else:
        write_las(path, pts, crs="EPSG:2994")
        assert read_las(path).header["unit"] == pytest.approx(0.3048, rel=1e-3)
    # WKT text (keywords of any case) is stored as given, leading blanks aside
    wkt = 'PROJCS["x",GEOGCS["g",UNIT["degree",0.0174]],UNIT["foot",0.3048]]'
    write_las(path, pts, crs="  " + wkt)
    assert read_las(path).header["crs"] == wkt
    write_las(path, pts, crs='local_cs["x"]')
    assert read_las(path).header["crs"] == 'local_cs["x"]'


@pytest.mark.parametrize("x", [2**31 - 1, -(2**31)])
def test_a_file_at_the_int32_limits_is_written_back_like_itself(tmp_path, x):
    laspy = pytest.importorskip("laspy")
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.scales = np.array([0.25, 0.01, 0.01])
    h.offsets = np.array([0.0, 0.0, 0.0])
    las = laspy.LasData(h)
    las.points = laspy.ScaleAwarePointRecord.zeros(2, header=h)
    las.points.array["X"] = [0, x]
    src, out = tmp_path / "lim.las", tmp_path / "out.las"
    las.write(src)
    scan = read_las(src)
    write_las(out, scan.points, like=scan.header)
    assert laspy.read(out).points.array["X"].tolist() == [0, x]
    # one step beyond is refused
    beyond = scan.points.copy()
    beyond[1, 0] += 0.25 if x > 0 else -0.25
    with pytest.raises(ValueError, match="span too far"):
        write_las(out, beyond, like=scan.header)


def test_a_damaged_record_count_is_refused_before_laspy_reads_it(tmp_path):
    # laspy reads empty records past the end for as long as the count says:
    # memory grew without limit and the reader never returned
    import struct

    from sklearn_mls.datasets import PointCloudFileError
    from sklearn_mls.datasets._io import las_header

    pytest.importorskip("laspy")
    path = tmp_path / "scan.las"
    write_las(path, np.random.default_rng(0).uniform(0, 10, (100, 3)))
    raw = bytearray(path.read_bytes())
    raw[100:104] = struct.pack("<I", 0xFFFFFFFF)
    path.write_bytes(bytes(raw))
    for read in (read_las, las_header):
        with pytest.raises(PointCloudFileError, match="4294967295 variable-length"):
            read(path)
