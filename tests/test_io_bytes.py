"""The LAS/LAZ writer's output bytes are pinned: the records, header and VLRs
of a set of layouts (LAS and LAZ, with and without ``like=`` an input, str
labels, class names, integer codes, extra dimensions, chunks) hash to the
digests the writer produced before its speed-ups (the extra dimensions'
ranges in the ExtraBytes VLR since made true: laspy's writer kept the first
point of each chunk instead, see ``test_extra_dimension_ranges_are_true``;
points without return information since written as single returns, 1 of 1,
instead of the out-of-standard 0 of 0)."""

import hashlib
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lazrs")


def _inputs(tmp):
    import laspy

    rng = np.random.default_rng(7)
    n = 500
    xyz = rng.uniform([100, 200, 0], [150, 260, 20], (n, 3))
    made = {}
    for pf, suffix, extra in ((1, ".las", False), (3, ".laz", True), (7, ".las", True)):
        h = laspy.LasHeader(point_format=pf, version="1.2" if pf < 6 else "1.4")
        h.scales = np.array([0.01, 0.01, 0.001])
        h.offsets = np.array([100.0, 200.0, 0.0])
        if extra:
            h.add_extra_dim(laspy.ExtraBytesParams(name="refl", type=np.float32))
            h.add_extra_dim(
                laspy.ExtraBytesParams(
                    name="amp", type=np.int16, scales=[0.5], offsets=[1.0]
                )
            )
        las = laspy.LasData(h)
        las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        las.intensity = rng.integers(0, 60000, n).astype(np.uint16)
        las.return_number = rng.integers(1, 4, n).astype(np.uint8)
        las.number_of_returns = np.full(n, 3, np.uint8)
        las.gps_time = rng.uniform(0, 1e5, n)
        if pf < 6:
            las.scan_angle_rank = rng.integers(-30, 30, n).astype(np.int8)
        else:
            las.scan_angle = rng.integers(-5000, 5000, n).astype(np.int16)
        if pf in (3, 7):
            for c in ("red", "green", "blue"):
                las[c] = rng.integers(0, 65535, n).astype(np.uint16)
        if extra:
            las.refl = rng.normal(size=n).astype(np.float32)
            las.amp = rng.uniform(-100, 100, n)
        p = tmp / f"in{pf}{suffix}"
        las.write(p)
        made[pf] = p
    return xyz, made


def write_layouts(tmp):
    """Write every layout under ``tmp``; returns {name: path}."""
    from sklearn_mls.datasets import LasWriter, carried_dimensions, read_las, write_las

    xyz, made = _inputs(tmp)
    rng = np.random.default_rng(3)
    n = len(xyz)
    names = np.array(
        ["ground", "car", "tree", "pole", "zebra crossing", "Unclassified"]
    )
    lab_obj = names[rng.integers(0, len(names), n)].astype(object)
    lab_u = names[rng.integers(0, 4, n)]
    seg = rng.integers(-1, 40, n)
    idx = rng.integers(-1, 3, n)
    out = {}
    for suffix in (".las", ".laz"):
        p = tmp / f"plain{suffix}"
        write_las(
            p,
            xyz,
            lab_obj,
            seg,
            attributes={
                "intensity": rng.integers(0, 900, n).astype(np.uint16),
                "curv": rng.random(n).astype(np.float32),
                "gps_time": rng.uniform(0, 9, n),
            },
        )
        out[p.name] = p
        p = tmp / f"names{suffix}"
        write_las(
            p,
            xyz,
            idx,
            class_names=["car", "pole", "bush"],
            scale=0.01,
            offset=[0, 0, 0],
        )
        out[p.name] = p
        p = tmp / f"codes{suffix}"
        write_las(
            p,
            xyz,
            rng.integers(0, 256, n),
            seg.astype(np.int16),
            point_format=7,
            attributes={
                "red": rng.integers(0, 65535, n).astype(np.uint16),
                "scan_angle_rank": rng.integers(-20, 20, n),
            },
        )
        out[p.name] = p
        for pf, src in made.items():
            scan = read_las(src, attributes="all")
            attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}
            p = tmp / f"like{pf}{suffix}"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                write_las(
                    p, scan.points, lab_u, seg, attributes=attrs, like=scan.header
                )
            out[p.name] = p
        # ASPRS codes only: the input's format 1 is kept (5-bit class field)
        scan = read_las(made[1], attributes="all")
        attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}
        asprs = np.array(["ground", "building", "tree"])[rng.integers(0, 3, n)]
        p = tmp / f"asprs1{suffix}"
        write_las(p, scan.points, asprs, seg, attributes=attrs, like=scan.header)
        out[p.name] = p
        p = tmp / f"chunks{suffix}"
        scan = read_las(made[7], attributes="all")
        attrs = {k: scan.attributes[k] for k in carried_dimensions(scan.header)}
        with LasWriter(p, labels=sorted(set(lab_obj)), like=made[7]) as w:
            for a, b in ((0, 123), (123, 400), (400, n)):
                w.write(
                    scan.points[a:b],
                    lab_obj[a:b],
                    seg[a:b],
                    {k: v[a:b] for k, v in attrs.items()},
                )
        out[p.name] = p
    return out


def digest(path):
    """sha256 of a LAS file with its creation date zeroed; for LAZ, of the
    header + VLR bytes (date zeroed) and the decompressed point records."""
    import laspy

    raw = bytearray(Path(path).read_bytes())
    raw[90:94] = b"\0\0\0\0"
    if str(path).endswith(".laz"):
        with laspy.open(path) as r:
            start = r.header.offset_to_point_data
        las = laspy.read(path)
        body = bytes(raw[:start]) + las.points.array.tobytes()
        return hashlib.sha256(body).hexdigest()
    return hashlib.sha256(bytes(raw)).hexdigest()


_DIGESTS = {
    "asprs1.las": "ac6cb09da0bd52b92c7fca8a1c4ffc040699f07dd0ee8ddc79dba65f6b353cd5",
    "asprs1.laz": "c982c783c8d0aef17475673efbc38dc9772705db5a696d1af9649f06a7c44998",
    "chunks.las": "dcbba079ecab854da820aec6dd5ccba3020e4faf7330c052bc28160aaadb9027",
    "chunks.laz": "c221a6c5f81a3d5c909ae715b718a8950b4f610e28c8e9a9426f0f3365454172",
    "codes.las": "a1d862dfd4cb3c4b8edf219bb247c3ef56a17309c29a6d0aa24c7cdfcbe939c4",
    "codes.laz": "edb2d55b78bb195382fc4fe213476d62fe5497506ae8f14a8a637b7133edc50f",
    "like1.las": "efe9d5536ed68f4f2ff790375ef07d34dd97f3ff58ba40404f565bee905f1bb6",
    "like1.laz": "b91d264840eb3bd32189e5c3898b893f4214f10b612645b750fccf00b1fd702c",
    "like3.las": "1ead7d91525fe5ce4aaaf0e0c7106f06d6225e53d1ec39e87da5b8dffd6ebf1b",
    "like3.laz": "6e4150e04db5241dbc13c88127cfc5450327f129a066c2772a6033f8666dab51",
    "like7.las": "ee5cd69616e9dc9cabd3b829c1761de89c99ac54c97108313ded52c509dc471f",
    "like7.laz": "c7d3ed9e1fff5a18c991626f3a656ed753f368907f220073ce59a817ef662b76",
    "names.las": "dfc4f2f7d4574af9610ee576691ce05125ebe77fe3a7fdf649998c555b43f52c",
    "names.laz": "506d37395c33d2efe6dde98f544d6142ec455723ed25249ba6b48c8b9b8c192d",
    "plain.las": "5692c7f33b21534445dfb598b2dca6a871037c055d38dc894a4f4b2183fd2b0a",
    "plain.laz": "7119366754112ffa8ea9374a19f71fb55494a73fed55a4580fc12444feb2f990",
}


def test_written_bytes_are_unchanged(tmp_path):
    out = write_layouts(tmp_path)
    assert sorted(out) == sorted(_DIGESTS)
    changed = [k for k, p in sorted(out.items()) if digest(p) != _DIGESTS[k]]
    assert not changed


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_point_class_indices_write_the_same_file(tmp_path, suffix):
    from sklearn_mls.datasets import point_class_indices, write_las

    rng = np.random.default_rng(0)
    n = 2000
    xyz = rng.uniform(0, 50, (n, 3))
    labels = np.array(["pole", "car", "tree", "car"], dtype=object)
    index = rng.integers(-1, len(labels), n)
    ground = rng.random(n) < 0.5
    per_point = np.where(ground, "ground", "unclassified").astype(object)
    per_point[index >= 0] = labels[index[index >= 0]]
    names, idx = point_class_indices(ground, index, labels)
    assert names == ["car", "ground", "pole", "tree", "unclassified"]
    assert np.array_equal(np.asarray(names, dtype=object)[idx], per_point)
    a, b = tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"
    write_las(a, xyz, per_point, index)
    write_las(b, xyz, idx, index, class_names=names)
    assert digest(a) == digest(b)


def test_point_class_indices_edge_cases():
    from sklearn_mls.datasets import point_class_indices

    names, idx = point_class_indices([True, True], [-1, -1], [])
    assert names == ["ground"] and idx.tolist() == [0, 0]
    names, idx = point_class_indices([False, True], [0, 0], ["car", "pole"])
    assert names == ["car"] and idx.tolist() == [0, 0]
    with pytest.raises(ValueError, match="only 1 labels"):
        point_class_indices([False], [3], ["car"])
    with pytest.raises(ValueError, match="same length"):
        point_class_indices([False, True], [0], ["car"])
    names, idx = point_class_indices(
        [True, False], [-1, 0], ["car"], ["x", "car", "ground"]
    )
    assert names == ["x", "car", "ground"] and idx.tolist() == [2, 1]
    with pytest.raises(ValueError, match="lacks the classes \\['ground'\\]"):
        point_class_indices([True, False], [-1, 0], ["car"], ["car"])


def test_point_class_indices_chunks_write_the_same_file(tmp_path):
    from sklearn_mls.datasets import LasWriter, point_class_indices

    rng = np.random.default_rng(1)
    n = 3000
    xyz = rng.uniform(0, 50, (n, 3))
    labels = np.array(["tree", "car", "pole"], dtype=object)
    index = rng.integers(-1, len(labels), n)
    ground = rng.random(n) < 0.5
    per_point = np.where(ground, "ground", "unclassified").astype(object)
    per_point[index >= 0] = labels[index[index >= 0]]
    present = sorted(set(per_point.tolist()))
    a, b = tmp_path / "a.laz", tmp_path / "b.laz"
    parts = [(0, 1000), (1000, 2500), (2500, n)]
    with LasWriter(a, labels=present) as w:
        for i, j in parts:
            w.write(xyz[i:j], per_point[i:j], index[i:j])
    with LasWriter(b, class_names=present) as w:
        for i, j in parts:
            _, idx = point_class_indices(ground[i:j], index[i:j], labels, present)
            w.write(xyz[i:j], idx, index[i:j])
    assert digest(a) == digest(b)


@pytest.mark.parametrize(
    "values",
    [
        np.array(["b", "a", "b", "c"] * 50000, dtype=object),
        np.array([1, "1", None, "a", np.str_("a")], dtype=object),
        np.array(["x", 2.5, "x"], dtype=object),
    ],
)
def test_factorize_object_labels_matches_unique_of_str(values):
    from sklearn_mls.datasets._las_classes import _factorize_labels

    uniq, inv = _factorize_labels(values)
    ref_uniq, ref_inv = np.unique(values.astype(str), return_inverse=True)
    assert uniq.tolist() == ref_uniq.tolist()
    assert np.array_equal(inv, ref_inv.reshape(-1))


@pytest.mark.parametrize("copy_rows", [None, 7])
def test_read_las_dimensions_equal_laspy(tmp_path, monkeypatch, copy_rows):
    import laspy

    from sklearn_mls.datasets import _las_records, iter_las_chunks, read_las

    if copy_rows:  # many blocks of the field copy, the last one short
        monkeypatch.setattr(_las_records, "_COPY_ROWS", copy_rows)
    _, made = _inputs(tmp_path)
    for src in made.values():
        las = laspy.read(src)
        scan = read_las(src, attributes="all")
        assert sorted(scan.attributes) == sorted(
            d for d in las.point_format.dimension_names if d not in "XYZ"
        )
        for name, values in scan.attributes.items():
            ref = np.array(las.points[name])
            assert values.dtype == ref.dtype
            np.testing.assert_array_equal(values, ref, err_msg=name)
        xyz = np.column_stack([las.x, las.y, las.z])
        np.testing.assert_array_equal(scan.points, xyz)
        chunks = list(iter_las_chunks(src, 123, attributes="all"))
        np.testing.assert_array_equal(np.vstack([c.points for c in chunks]), xyz)
        for name, values in scan.attributes.items():
            joined = np.concatenate([c.attributes[name] for c in chunks])
            np.testing.assert_array_equal(joined, values, err_msg=name)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
@pytest.mark.parametrize("chunk", [1000, 300, 7])
def test_extra_dimension_ranges_are_true(tmp_path, suffix, chunk):
    """The ExtraBytes VLR's minimum and maximum of each extra dimension are
    the range of its values, whatever the chunks (laspy's own writer took
    the first point of each chunk: -1 and -1 here in one chunk), without the
    points equal to a dimension's no_data value, which a copy keeps."""
    import laspy

    from sklearn_mls.datasets import LasWriter

    n = 1000
    xyz = np.c_[np.arange(n), np.arange(n), np.arange(n)].astype(float)
    seg = np.r_[np.full(500, -1), np.arange(500) % 26]
    refl = np.linspace(-2.0, 3.0, n).astype(np.float32)[::-1].copy()
    path = tmp_path / f"a{suffix}"
    with LasWriter(path) as w:
        for a in range(0, n, chunk):
            w.write(
                xyz[a : a + chunk],
                None,
                seg[a : a + chunk],
                {"refl": refl[a : a + chunk]},
            )
    ranges = {
        s.format_name(): (s._raw_min()[0], s._raw_max()[0])
        for s in laspy.read(path)
        .header.vlrs.get("ExtraBytesVlr")[0]
        .extra_bytes_structs
    }
    assert ranges["segment_id"] == (-1, 25)
    assert ranges["refl"] == pytest.approx((-2.0, 3.0))
    assert np.array_equal(laspy.read(path).segment_id, seg)

    # a dimension with a no_data value: its range leaves those points out
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.add_extra_dim(laspy.ExtraBytesParams("d", "int16", no_data=[-9]))
    las = laspy.LasData(h)
    las.x = las.y = las.z = np.arange(6.0)
    las.d = np.array([-9, 4, 2, -9, 7, 3], np.int16)
    src = tmp_path / f"nd{suffix}"
    las.write(src)
    out = tmp_path / f"nd_out{suffix}"
    xyz, d = np.c_[las.x, las.y, las.z], np.asarray(las.d)
    with LasWriter(out, like=src) as w:
        for a in range(0, 6, 2):
            w.write(xyz[a : a + 2], None, None, {"d": d[a : a + 2]})
    (s,) = laspy.read(out).header.vlrs.get("ExtraBytesVlr")[0].extra_bytes_structs
    assert s.no_data[0] == -9  # carried from the input's descriptor
    assert (s._raw_min()[0], s._raw_max()[0]) == (2, 7)


@pytest.mark.parametrize("point_format", [1, 6])
def test_points_without_returns_are_single_returns(tmp_path, point_format):
    """LAS requires return numbers 1..15: a point written without return
    information is return 1 of 1 (it was 0 of 0, which validators flag), and
    the header counts them as first returns; given returns are kept."""
    import laspy

    from sklearn_mls.datasets import write_las

    path = tmp_path / "a.las"
    write_las(path, np.zeros((7, 3)), point_format=point_format)
    las = laspy.read(path)
    assert set(las.return_number) == {1} and set(las.number_of_returns) == {1}
    assert las.header.number_of_points_by_return[0] == 7
    returns = {
        "return_number": np.array([1, 2, 1, 2, 3, 1, 1], np.uint8),
        "number_of_returns": np.array([2, 2, 3, 3, 3, 1, 1], np.uint8),
    }
    write_las(path, np.zeros((7, 3)), point_format=point_format, attributes=returns)
    las = laspy.read(path)
    np.testing.assert_array_equal(las.return_number, returns["return_number"])
    np.testing.assert_array_equal(las.number_of_returns, returns["number_of_returns"])
