"""The LAS/LAZ writer's output bytes are pinned: the records, header and VLRs
of a set of layouts (LAS and LAZ, with and without ``like=`` an input, str
labels, class names, integer codes, extra dimensions, chunks) hash to the
digests the writer produced before its speed-ups."""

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
    "asprs1.las": "98df48f3ad0d299f43e5c4033e8cb06b8636cf36c3cd226d0d023bb20812a80c",
    "asprs1.laz": "61052aa7c8edbe166b037e3fc80dc35e544496ba683f86ab5100a5720e1a3272",
    "chunks.las": "3d866237d72bf31290885aa3e923c816a08e90890c2ebc5bf4deead239b57934",
    "chunks.laz": "53e0096d17acb51a06842f7657f5f7c210e59ba6bc2e2ddc938f3434a76312cd",
    "codes.las": "0eaf1fbcb44129acecbf761a25713ed8c41480d5e69919f74ad28c7a46234dc7",
    "codes.laz": "ccf9c732fa86d3821308d072f59b478502a938fdbbc415bc8482355974028ef1",
    "like1.las": "fbfbba950c1d97683c4dedf7069859e047c850fe6e2d46161a52de7a3469e4a3",
    "like1.laz": "76af5e427ff7fb46d3541a0a3557db2b0546b94b465db2fdbf0551792188f60b",
    "like3.las": "51632849186b5e108d4908121ea72aa55d10e87a688a7f75639107556f45387b",
    "like3.laz": "7ce6aeb40d98f47e25bde4c2639f0a8f5fcef4353e57855cfda420fbe051ebcc",
    "like7.las": "005886b82fa93c510f2e38f98d29efe49f3c6b283e8c5744c8acfdee284b47ff",
    "like7.laz": "d3fb4a176d03376846188b4f7e196303f16e482a34d38165d8a8a0b0625ab2ac",
    "names.las": "7243006448b0efc1af869fe4065273005471dae40ee3d72f20425c4b407f5f81",
    "names.laz": "595a4b289d5d7952315e6775c48573aef0fbf82a1392d74f1927989158f6ea40",
    "plain.las": "b38dbda110b18809a97fbe18ba2bad16e32a78b12736a3f038639d0fc3fdc9c4",
    "plain.laz": "137c05ececc05bb98d54f567f35592e79ac936eb6d11595d59beeaa17736f406",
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
