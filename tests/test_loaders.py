"""Object-collection loaders: generic folder, LiDARNet, DALES, Sydney Urban Objects."""

import hashlib
import io
import os
import struct
import tarfile
import warnings
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls import SegmentArray
from sklearn_mls.datasets import (
    PointCloudFileError,
    _sydney,
    fetch_sydney_urban_objects,
    get_data_home,
    load_dales_objects,
    load_lidarnet,
    load_object_folder,
    load_sydney_urban_objects,
    read_sydney_bin,
    read_sydney_csv,
    write_las,
    write_xyz,
)
from sklearn_mls.datasets._sydney import SYDNEY_BIN_DTYPE, _read_folds

DATA = Path(__file__).parents[1].parent / "shared" / "data"


def _skip_absent(path):
    return pytest.mark.skipif(not path.exists(), reason=f"real data absent ({path})")


# ------------------------------------------------------------ generic folder
@pytest.fixture
def folder(tmp_path):
    rng = np.random.default_rng(0)
    root = tmp_path / "objs"
    made = {}
    specs = [
        ("car", "car1.csv", 5),
        ("car", "car2.xyz", 6),
        ("car", "car10.npy", 7),
        ("tree", "tree1.txt", 8),
        ("tree", "sub/tree3.las", 9),
    ]
    for label, rel, n in specs:
        p = root / label / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        pts = rng.uniform(0, 10, (n, 3)).round(3)
        inten = rng.integers(0, 100, n)
        if p.suffix == ".npy":
            np.save(p, np.column_stack([pts, inten]))
        elif p.suffix == ".las":
            write_las(p, pts, attributes={"intensity": inten.astype(np.uint16)})
        elif p.suffix == ".csv":
            write_xyz(p, pts, {"intensity": inten})
        else:
            write_xyz(p, pts)
        made[rel] = (label, pts)
    (root / "README.md").write_text("not an object")
    (root / "loose.xyz").write_text("0 0 0\n")  # no parent folder label: skipped
    return root, made


def test_load_object_folder_parent(folder):
    root, made = folder
    # what is not read is said: a file with no class folder, a README
    with pytest.warns(UserWarning, match="2 files under .* not read") as rec:
        ds = load_object_folder(root)
    msg = str(rec[0].message)
    assert "'loose.xyz'" in msg and "'README.md'" in msg
    assert isinstance(ds.data, SegmentArray) and ds.data.columns == ("x", "y", "z")
    names = [Path(f).relative_to(root).as_posix() for f in ds.filenames]
    # natural order: car1, car2, car10
    assert names == [
        "car/car1.csv",
        "car/car2.xyz",
        "car/car10.npy",
        "tree/sub/tree3.las",
        "tree/tree1.txt",
    ]
    assert ds.target.tolist() == ["car", "car", "car", "sub", "tree"]
    assert ds.target.dtype.kind == "U" and ds.target_names.tolist() == [
        "car",
        "sub",
        "tree",
    ]
    for i, name in enumerate(names):
        rel = name.split("/", 1)[1]
        np.testing.assert_allclose(ds.data[i], made[rel][1], atol=1e-3)
    X, y = load_object_folder(root, "car*", return_X_y=True)
    assert len(X) == 3 and set(y) == {"car"}


def test_load_object_folder_follows_linked_class_folders(folder, tmp_path):
    # class folders kept elsewhere and linked in are read like real ones;
    # a link back up the tree (a cycle) is not followed
    root, _ = folder
    split = tmp_path / "split"
    split.mkdir()
    (split / "car").symlink_to(root / "car", target_is_directory=True)
    (split / "tree").mkdir()
    (split / "tree" / "t.txt").symlink_to(root / "tree" / "tree1.txt")
    (split / "tree" / "up").symlink_to(split, target_is_directory=True)
    (split / ".hidden").symlink_to(root / "tree", target_is_directory=True)
    ds = load_object_folder(split)
    names = [Path(f).relative_to(split).as_posix() for f in ds.filenames]
    assert names == ["car/car1.csv", "car/car2.xyz", "car/car10.npy", "tree/t.txt"]
    assert ds.target.tolist() == ["car", "car", "car", "tree"]
    np.testing.assert_array_equal(
        ds.data[3], load_object_folder(root, "tree1.txt").data[0]
    )


def test_load_object_folder_names_what_it_cannot_read(tmp_path):
    flat = tmp_path / "flat"
    flat.mkdir()
    for i in range(3):
        np.savetxt(flat / f"{i:03d}.xyz", np.zeros((3, 3)))
    # object files with no class folder: the message says how to label them
    with pytest.raises(ValueError, match="3 object files .* lie directly in it"):
        load_object_folder(flat)
    (flat / "car").mkdir()
    (flat / "car" / "gone.xyz").symlink_to(tmp_path / "missing.xyz")
    with pytest.raises(FileNotFoundError, match="gone.xyz' is a broken link"):
        load_object_folder(flat)
    other = tmp_path / "other"
    (other / "car").mkdir(parents=True)
    (other / "car" / "a.ply").write_text("ply\n")
    with pytest.raises(ValueError, match=r"no object files .*\(1 other file there\)"):
        load_object_folder(other)


def test_load_object_folder_filename_and_mapping(folder, tmp_path):
    root, _ = folder
    ds = load_object_folder(root, label_from="filename")
    assert ds.target.tolist() == ["car", "car", "car", "loose", "tree", "tree"]
    ds = load_object_folder(
        root, "*.csv", label_from="filename", label_pattern=r"^(ca)"
    )
    assert ds.target.tolist() == ["ca"]
    with pytest.raises(PointCloudFileError, match="label_pattern"):
        load_object_folder(root, label_from="filename", label_pattern=r"^zzz")
    mapping = tmp_path / "labels.csv"
    mapping.write_text("file,label\ncar/car2.xyz,vehicle\ntree1.txt,plant\n")
    ds = load_object_folder(root, label_from=mapping)
    assert [Path(f).name for f in ds.filenames] == ["car2.xyz", "tree1.txt"]
    assert ds.target.tolist() == ["vehicle", "plant"]
    mapping.write_text("car/car2.xyz;vehicle\n")  # no header, semicolons
    assert load_object_folder(root, label_from=mapping).target.tolist() == ["vehicle"]
    # a byte-order mark (a spreadsheet's CSV export) is not part of the file name
    mapping.write_bytes(b"\xef\xbb\xbfcar/car2.xyz,vehicle\n")
    assert load_object_folder(root, label_from=mapping).target.tolist() == ["vehicle"]
    ds = load_object_folder(root, label_from={"car10.npy": "x"})
    assert ds.target.tolist() == ["x"]
    ds = load_object_folder(root, label_from=lambda p: p.suffix)
    assert sorted(set(ds.target)) == [".csv", ".las", ".npy", ".txt", ".xyz"]
    with pytest.raises(ValueError, match="gave no label"):
        load_object_folder(root, label_from=lambda p: None)
    mapping.write_text("file,label\ncar/missing.xyz,vehicle\n")
    with pytest.raises(FileNotFoundError, match="missing.xyz"):
        load_object_folder(root, label_from=mapping)
    with pytest.raises(ValueError, match="label_from"):
        load_object_folder(root, label_from="nonsense")


def test_load_object_folder_mapping_mistakes(folder, tmp_path):
    # a map's mistakes are named, never resolved silently: a file given two
    # labels, a file listed by path and by name, an empty label
    root, _ = folder
    mapping = tmp_path / "labels.csv"
    mapping.write_text("file,label\n./car/car2.xyz,vehicle\n.\\tree1.txt,plant\n")
    ds = load_object_folder(root, label_from=mapping)  # ./ prefixes are fine
    assert ds.target.tolist() == ["vehicle", "plant"]
    mapping.write_text("file,label\ncar2.xyz,vehicle\ncar2.xyz,vehicle\n")
    assert load_object_folder(root, label_from=mapping).target.tolist() == ["vehicle"]
    for text, match in [
        ("file,label\ncar2.xyz,vehicle\ncar2.xyz,tree\n", "row 3 labels 'car2.xyz'"),
        ("file,label\ncar/car2.xyz,vehicle\ncar2.xyz,vehicle\n", "same file"),
        ("file,label\ncar2.xyz,\n", "row 2 has an empty label"),
        ("file,label\n,car\n", "row 2 has an empty file"),
    ]:
        mapping.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_object_folder(root, label_from=mapping)


def test_load_object_folder_attributes_and_reader(folder):
    root, _ = folder
    ds = load_object_folder(root, "car1.csv", attributes=["intensity"])
    assert ds.data.columns == ("x", "y", "z", "intensity") and ds.data[0].shape == (
        5,
        4,
    )
    ds = load_object_folder(root, "*.las", attributes=["intensity"])
    assert ds.data[0].shape == (9, 4)
    with pytest.raises(PointCloudFileError, match=r"car2\.xyz.*intensity"):
        load_object_folder(root, "car*", attributes=["intensity"])
    ds = load_object_folder(root, "*.npy", attributes=["c3"])
    assert ds.data[0].shape == (7, 4)
    ds = load_object_folder(
        root, "*.md", reader=lambda p: np.ones((2, 3)), label_from="filename"
    )
    assert ds.data.lengths.tolist() == [2]

    def broken(p):
        raise RuntimeError("boom")

    with pytest.raises(PointCloudFileError, match=r"README\.md.*boom"):
        load_object_folder(root, "*.md", reader=broken, label_from="filename")
    with pytest.raises(ValueError, match="no object files"):
        load_object_folder(root, "*.nothing")
    with pytest.raises(FileNotFoundError):
        load_object_folder(root / "absent")


def test_load_object_folder_unreadable(folder):
    root, _ = folder
    bad = root / "car" / "car3.xyz"
    bad.write_text("1 2 3\n4 5\n")
    empty = root / "tree" / "tree9.npy"
    np.save(empty, np.zeros((0, 3)))
    with pytest.raises(PointCloudFileError) as ei:
        load_object_folder(root)
    assert str(bad) in str(ei.value)
    with pytest.warns(UserWarning, match="skipped 2 unreadable") as rec:
        ds = load_object_folder(root, on_error="warn")
    msg = next(str(w.message) for w in rec if "unreadable" in str(w.message))
    assert str(bad) in msg and str(empty) in msg
    assert len(ds.data) == 5
    with pytest.raises(ValueError, match="on_error"):
        load_object_folder(root, on_error="ignore")
    # text saved as .npy: named as not an array, without pickle advice
    bad.unlink()
    (root / "car" / "text.npy").write_text("1 2 3\n")
    with pytest.raises(PointCloudFileError, match="no NumPy header") as ei:
        load_object_folder(root, "text.npy")
    assert "pickle" not in str(ei.value)


# ------------------------------------------------------------------ LiDARNet
def _fake_lidarnet(root):
    header = ",".join([f"origin_{a}" for a in "xyz"] + [f"relative_{a}" for a in "xyz"])
    header += ",object,complexity\n"
    for cls, k, rows in [
        ("pedestrian", 1, [(10, -9, 20, 1, 2, 3), (10, -1, 20, 1, 10, 3)]),
        ("pedestrian", 2, [(0, 0, 0, 0, 0, 0)]),
        ("pole", 10, [(5, 5, 5, 0, 1, 0)]),
    ]:
        d = root / cls
        d.mkdir(parents=True, exist_ok=True)
        body = "".join(",".join(map(str, r)) + f",{cls},{k % 3}\n" for r in rows)
        (d / f"{cls}{k}.csv").write_text(header + body)


def test_load_lidarnet_layout(tmp_path):
    _fake_lidarnet(tmp_path)
    ds = load_lidarnet(tmp_path)
    assert ds.target.tolist() == ["pedestrian", "pedestrian", "pole"]
    assert ds.complexity.tolist() == [1, 2, 1]
    # y up, 0.2 m per unit: (x, y, z) -> 0.2 * (x, -z, y)
    np.testing.assert_allclose(ds.data[0], [[0.2, -0.6, 0.4], [0.2, -0.6, 2.0]])
    o = load_lidarnet(tmp_path, coordinates="origin", classes=["pedestrian"])
    np.testing.assert_allclose(o.data[0], [[2, -4, -1.8], [2, -4, -0.2]])
    z = load_lidarnet(tmp_path, up_axis="z", scale=1.0)
    np.testing.assert_allclose(z.data[0], [[1, 2, 3], [1, 10, 3]])
    for axis in ("x", "-x", "-y", "-z"):
        r = load_lidarnet(tmp_path, up_axis=axis, scale=1.0)
        # proper rotation: distances preserved, the named axis becomes +z
        np.testing.assert_allclose(
            np.linalg.norm(r.data[0], axis=1), np.linalg.norm(z.data[0], axis=1)
        )
        src = {"x": 1, "-x": -1, "-y": -2, "-z": -3}[axis]
        assert r.data[0][0, 2] == pytest.approx(src)
    X, y = load_lidarnet(tmp_path, return_X_y=True)
    assert len(X) == 3
    with pytest.raises(ValueError, match="up_axis"):
        load_lidarnet(tmp_path, up_axis="w")
    with pytest.raises(ValueError, match="coordinates"):
        load_lidarnet(tmp_path, coordinates="abs")
    with pytest.raises(ValueError, match="class folder"):
        load_lidarnet(tmp_path, classes=["car"])
    with pytest.raises(ValueError, match="scale"):
        load_lidarnet(tmp_path, scale=0)
    with pytest.raises(FileNotFoundError, match="root="):
        load_lidarnet(tmp_path / "nowhere")


def test_load_dales_layout(tmp_path):
    write_xyz(tmp_path / "000.xyz", np.zeros((4, 3)))
    write_xyz(tmp_path / "002.xyz", np.ones((2, 3)))
    write_xyz(tmp_path / "005.xyz", np.ones((2, 3)))  # unlisted: ignored
    (tmp_path / "labels.csv").write_text("file,label\n000.xyz,tree\n002.xyz,car\n")
    ds = load_dales_objects(tmp_path)
    assert ds.target.tolist() == ["tree", "car"] and ds.data.lengths.tolist() == [4, 2]
    assert "DALES" in ds.DESCR
    (tmp_path / "labels.csv").unlink()
    with pytest.raises(FileNotFoundError, match="labels.csv"):
        load_dales_objects(tmp_path)


# -------------------------------------------------------------------- Sydney
def _records(n, seed):
    """Bytes of ``n`` records packed by hand (not via numpy's dtype)."""
    rng = np.random.default_rng(seed)
    rows, buf = [], io.BytesIO()
    for i in range(n):
        r = (
            1320370833971539 + i,
            int(rng.integers(0, 256)),
            int(rng.integers(0, 64)),
            *rng.normal(size=3).astype(np.float32).tolist(),
            float(np.float32(rng.uniform(-3, 3))),
            float(np.float32(rng.uniform(1, 50))),
            int(rng.integers(0, 2**31 - 1)),
        )
        buf.write(struct.pack("<qBBfffffi", *r))
        rows.append(r)
    return buf.getvalue(), rows


def test_read_sydney_bin_and_csv(tmp_path):
    assert SYDNEY_BIN_DTYPE.itemsize == 34 == struct.calcsize("<qBBfffffi")
    raw, rows = _records(7, 0)
    p = tmp_path / "car.0.1.bin"
    p.write_bytes(raw)
    c = read_sydney_bin(p)
    assert c.points.dtype == np.float64 and c.points.shape == (7, 3)
    np.testing.assert_array_equal(c.points, [r[3:6] for r in rows])
    assert c.attributes["t"].tolist() == [r[0] for r in rows]
    assert c.attributes["t"].dtype == np.int64
    assert c.attributes["intensity"].tolist() == [r[1] for r in rows]
    assert c.attributes["id"].tolist() == [r[2] for r in rows]
    assert c.attributes["pid"].tolist() == [r[8] for r in rows]
    np.testing.assert_array_equal(
        c.attributes["range"], np.float32([r[7] for r in rows])
    )
    # the csv layout: the same nine fields, ascii
    q = tmp_path / "car.0.1.csv"
    q.write_text("".join(",".join(repr(v) for v in r) + "\n" for r in rows))
    d = read_sydney_csv(q)
    np.testing.assert_allclose(d.points, c.points, rtol=1e-6)
    for k in c.attributes:
        np.testing.assert_array_equal(d.attributes[k], c.attributes[k])
        assert d.attributes[k].dtype == c.attributes[k].dtype
    # corrupt: truncated record, empty file, non-finite, wrong csv width
    cut = tmp_path / "cut.bin"
    cut.write_bytes(raw[:-5])
    with pytest.raises(PointCloudFileError, match=r"cut\.bin.*34-byte"):
        read_sydney_bin(cut)
    (tmp_path / "empty.bin").write_bytes(b"")
    with pytest.raises(PointCloudFileError, match="empty.bin"):
        read_sydney_bin(tmp_path / "empty.bin")
    nan = tmp_path / "nan.bin"
    nan.write_bytes(struct.pack("<qBBfffffi", 0, 0, 0, float("nan"), 0, 0, 0, 0, 0))
    with pytest.raises(PointCloudFileError, match="non-finite"):
        read_sydney_bin(nan)
    garbage = tmp_path / "garbage.bin"
    rnd = np.random.default_rng(5).integers(0, 256, 34 * 200, dtype=np.uint8)
    garbage.write_bytes(rnd.tobytes())  # a valid size, random content
    with pytest.raises(PointCloudFileError, match=r"garbage\.bin"):
        read_sydney_bin(garbage)
    bad_id = tmp_path / "bad_id.bin"
    bad_id.write_bytes(struct.pack("<qBBfffffi", 0, 0, 99, 1, 2, 3, 0.5, 10, 0))
    with pytest.raises(PointCloudFileError, match="laser id"):
        read_sydney_bin(bad_id)
    assert read_sydney_bin(bad_id, validate=False).attributes["id"].tolist() == [99]
    w = tmp_path / "w.csv"
    w.write_text("1,2,3,4\n")
    with pytest.raises(PointCloudFileError, match=r"w\.csv"):
        read_sydney_csv(w)


def _fake_sydney(base, with_points=True):
    root = base / "sydney-urban-objects-dataset"
    (root / "folds").mkdir(parents=True)
    folds = {
        0: ["car.0.100.bin", "pedestrian.3.100.bin"],
        1: ["4wd.1.2299.bin"],
        2: ["traffic_sign.2.50.bin"],
        3: ["tree.7.9.bin", "car.5.12.bin"],
    }
    for k, names in folds.items():
        (root / "folds" / f"fold{k}.txt").write_text("\n".join(names) + "\n")
    if with_points:
        (root / "objects").mkdir()
        names = [n for v in folds.values() for n in v] + ["bench.0.1.bin"]
        for i, n in enumerate(names):
            raw, rows = _records(3 + i, i)
            (root / "objects" / n).write_bytes(raw)
            (root / "objects" / n.replace(".bin", ".csv")).write_text(
                "".join(",".join(repr(v) for v in r) + "\n" for r in rows)
            )
    return root


def test_load_sydney_urban_objects(tmp_path):
    root = _fake_sydney(tmp_path)
    ds = load_sydney_urban_objects(root)
    assert len(ds.data) == 6
    assert ds.fold.tolist() == [0, 0, 1, 2, 3, 3]
    assert ds.target.tolist() == [
        "car",
        "pedestrian",
        "4wd",
        "traffic_sign",
        "car",
        "tree",
    ]
    assert ds.instance.tolist() == [0, 3, 1, 2, 5, 7]
    assert ds.scan.tolist() == [100, 100, 2299, 50, 12, 9]
    # parent folder works too, and the csv layout gives the same points
    csv = load_sydney_urban_objects(
        tmp_path, file_format="csv", attributes=["intensity"]
    )
    assert csv.data.columns == ("x", "y", "z", "intensity")
    np.testing.assert_allclose(csv.data.points[:, :3], ds.data.points, rtol=1e-6)
    sub = load_sydney_urban_objects(root, folds=[3, 1])
    assert sub.fold.tolist() == [1, 3, 3]
    everything = load_sydney_urban_objects(root, folds=None)
    assert len(everything.data) == 7
    assert everything.fold[everything.target == "bench"].tolist() == [-1]
    X, y = load_sydney_urban_objects(root, return_X_y=True)
    assert len(X) == len(y) == 6
    cars = load_sydney_urban_objects(root, classes=["car", "4wd"])
    assert cars.target.tolist() == ["car", "4wd", "car"] and cars.fold.tolist() == [
        0,
        1,
        3,
    ]
    with pytest.raises(ValueError, match="chosen classes"):
        load_sydney_urban_objects(root, classes=["boat"])
    with pytest.raises(ValueError, match="attributes"):
        load_sydney_urban_objects(root, attributes=["x"])
    with pytest.raises(ValueError, match="file_format"):
        load_sydney_urban_objects(root, file_format="ply")
    (root / "objects" / "car.5.12.bin").unlink()
    with pytest.raises(FileNotFoundError):
        load_sydney_urban_objects(root)
    meta = _fake_sydney(tmp_path / "meta", with_points=False)
    with pytest.raises(FileNotFoundError, match="objects/"):
        load_sydney_urban_objects(meta)


def _tarball(tmp_path):
    src = _fake_sydney(tmp_path / "src")
    archive = tmp_path / "archive.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(src, arcname="sydney-urban-objects-dataset")
    return archive, hashlib.sha256(archive.read_bytes()).hexdigest()


def test_fetch_sydney_urban_objects(tmp_path, monkeypatch):
    archive, digest = _tarball(tmp_path)
    calls = []

    def fake_fetch(url, dest):
        calls.append(url)
        Path(dest).write_bytes(archive.read_bytes())

    monkeypatch.setattr(_sydney, "_fetch_url", fake_fetch)
    meta = _sydney.SYDNEY_URBAN_OBJECTS_ARCHIVE
    monkeypatch.setattr(
        _sydney, "SYDNEY_URBAN_OBJECTS_ARCHIVE", meta._replace(sha256=digest)
    )
    home = tmp_path / "home"
    with pytest.raises(OSError, match="download_if_missing"):
        fetch_sydney_urban_objects(home, download_if_missing=False)
    ds = fetch_sydney_urban_objects(home)
    assert calls == [meta.url] and len(ds.data) == 6
    assert (home / "sydney-urban-objects-dataset" / "objects").is_dir()
    assert not (home / meta.filename).exists()  # archive removed after extraction
    X, y = fetch_sydney_urban_objects(home, return_X_y=True, folds=[0])
    assert calls == [meta.url] and y.tolist() == ["car", "pedestrian"]  # no re-download
    # loading from the data home without a root
    assert len(load_sydney_urban_objects(data_home=home).data) == 6


def test_fetch_sydney_checksum(tmp_path, monkeypatch):
    archive, digest = _tarball(tmp_path)
    monkeypatch.setattr(
        _sydney,
        "_fetch_url",
        lambda url, dest: Path(dest).write_bytes(archive.read_bytes()),
    )
    meta = _sydney.SYDNEY_URBAN_OBJECTS_ARCHIVE
    monkeypatch.setattr(
        _sydney, "SYDNEY_URBAN_OBJECTS_ARCHIVE", meta._replace(sha256="0" * 64)
    )
    home = tmp_path / "home"
    with pytest.raises(OSError, match="checksum mismatch"):
        fetch_sydney_urban_objects(home)
    assert sorted(os.listdir(home)) == []  # bad archive deleted, nothing extracted
    # explicit digest wins over the module constant
    assert len(fetch_sydney_urban_objects(home, sha256=digest).data) == 6
    # no pinned digest: warn, record it, verify later downloads against it
    home2 = tmp_path / "home2"
    monkeypatch.setattr(
        _sydney, "SYDNEY_URBAN_OBJECTS_ARCHIVE", meta._replace(sha256=None)
    )
    with pytest.warns(UserWarning, match="no pinned SHA-256"):
        fetch_sydney_urban_objects(home2)
    record = home2 / (meta.filename + ".sha256")
    assert record.read_text().split()[0] == digest
    record.write_text("f" * 64 + "\n")
    import shutil

    shutil.rmtree(home2 / "sydney-urban-objects-dataset")
    with pytest.raises(OSError, match="checksum mismatch"):
        fetch_sydney_urban_objects(home2)


def test_fetch_sydney_bad_archives(tmp_path, monkeypatch):
    evil = tmp_path / "evil.tar.gz"
    with tarfile.open(evil, "w:gz") as tar:
        info = tarfile.TarInfo("../escape.txt")
        info.size = 2
        tar.addfile(info, io.BytesIO(b"hi"))
    junk = tmp_path / "junk.tar.gz"
    junk.write_bytes(b"not a tarball at all")

    def fail(url, dest):
        raise ConnectionError("offline")

    meta = _sydney.SYDNEY_URBAN_OBJECTS_ARCHIVE
    for src, match in [(evil, "unsafe member"), (junk, "tar archive")]:
        data = src.read_bytes()
        monkeypatch.setattr(
            _sydney, "_fetch_url", lambda u, d, data=data: Path(d).write_bytes(data)
        )
        monkeypatch.setattr(
            _sydney,
            "SYDNEY_URBAN_OBJECTS_ARCHIVE",
            meta._replace(sha256=hashlib.sha256(data).hexdigest()),
        )
        with pytest.raises(OSError, match=match):
            fetch_sydney_urban_objects(tmp_path / f"home_{src.stem}")
        assert not (tmp_path / "escape.txt").exists()
    monkeypatch.setattr(_sydney, "_fetch_url", fail)
    with pytest.raises(OSError, match="could not download"):
        fetch_sydney_urban_objects(tmp_path / "home_offline")
    assert os.listdir(tmp_path / "home_offline") == []


def test_get_data_home(tmp_path, monkeypatch):
    monkeypatch.setenv("SKLEARN_MLS_DATA", str(tmp_path / "envhome"))
    assert get_data_home() == str(tmp_path / "envhome")
    assert os.path.isdir(tmp_path / "envhome")
    assert get_data_home(tmp_path / "explicit") == str(tmp_path / "explicit")
    monkeypatch.delenv("SKLEARN_MLS_DATA")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert get_data_home() == str(tmp_path / "sklearn_mls_data")


# ----------------------------------------------------------------- real data
LIDARNET = DATA / "lidarnet-v1"
DALES = DATA / "dales-objects"
SYDNEY_META = DATA / "sydney-urban-objects-meta"


@pytest.mark.data
@_skip_absent(LIDARNET)
def test_real_lidarnet():
    ds = load_lidarnet(LIDARNET)
    assert len(ds.data) == 533
    assert ds.target_names.tolist() == ["bush", "car", "pedestrian", "pole"]
    counts = dict(zip(*np.unique(ds.target, return_counts=True)))
    assert counts == {"bush": 182, "car": 64, "pedestrian": 80, "pole": 207}
    heights = np.array([np.ptp(s[:, 2]) for s in ds.data])
    widths = np.array([np.ptp(s[:, :2], axis=0).max() for s in ds.data])
    ped = ds.target == "pedestrian"
    assert 1.4 < np.median(heights[ped]) < 2.0  # ~1.7 m people after scaling
    assert np.median(heights[ped]) > 2 * np.median(widths[ped])  # z is up
    car = ds.target == "car"
    assert 1.0 < np.median(heights[car]) < 2.0 and np.median(widths[car]) > 2.5
    # sensor frame: the ground lies below the sensor, at a common height
    o = load_lidarnet(LIDARNET, coordinates="origin", classes=["pedestrian"])
    floor = np.array([s[:, 2].min() for s in o.data])
    assert -2.5 < np.median(floor) < -1.0


@pytest.mark.data
@_skip_absent(DALES)
def test_real_dales():
    ds = load_dales_objects(DALES)
    assert len(ds.data) == 376
    counts = dict(zip(*np.unique(ds.target, return_counts=True)))
    assert counts == {"building": 73, "car": 74, "fence": 76, "pole": 73, "tree": 80}
    h = {
        c: np.median([np.ptp(ds.data[i][:, 2]) for i in np.flatnonzero(ds.target == c)])
        for c in counts
    }
    assert 0.8 < h["car"] < 2.5 and h["tree"] > 4 and h["pole"] > 4
    assert np.all(ds.data.lengths > 0)


@pytest.mark.data
@_skip_absent(SYDNEY_META)
def test_real_sydney_metadata():
    fold_of = _read_folds(SYDNEY_META / "folds", range(4))
    assert len(fold_of) == 588
    labels = {n.split(".")[0] for n in fold_of}
    assert len(labels) == 14 and {"car", "pedestrian", "tree", "traffic_sign"} <= labels
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(FileNotFoundError, match="objects/"):
            load_sydney_urban_objects(SYDNEY_META)


# ------------------------------------------------------- detect_object_frame
def _lidarnet_csv(path, rows):
    head = (
        "origin_x,origin_y,origin_z,relative_x,relative_y,relative_z,object,complexity"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(head + "\n" + "".join(f"{r},car,1\n" for r in rows))


def test_detect_object_frame_lidarnet_and_generic(tmp_path):
    from sklearn_mls.datasets import detect_object_frame, load_object_folder

    root = tmp_path / "ln"
    # a 10-unit tall column along file y: 2 m tall once converted
    rows = [f"0,{v},0,0,{v},0" for v in range(11)]
    _lidarnet_csv(root / "pole" / "pole1.csv", rows)
    _lidarnet_csv(root / "pole" / "pole2.csv", rows)
    frame = detect_object_frame(root)
    assert (frame.layout, frame.up_axis, frame.scale) == ("lidarnet", "y", 0.2)
    X, _ = load_object_folder(
        root, up_axis=frame.up_axis, scale=frame.scale, return_X_y=True
    )
    np.testing.assert_allclose(np.ptp(X[0][:, 2]), 2.0)
    np.testing.assert_allclose(np.ptp(X[0][:, :2], axis=0), 0.0)
    other = tmp_path / "plain"
    (other / "car").mkdir(parents=True)
    np.savetxt(other / "car" / "car1.xyz", np.zeros((3, 3)))
    frame = detect_object_frame(other)
    assert (frame.layout, frame.up_axis, frame.scale) == ("generic", "z", 1.0)
    # one file of another layout among LiDARNet files, wherever it sorts:
    # no one frame fits, and the message names a file of each layout
    np.savetxt(root / "pole" / "pole9.xyz", np.zeros((3, 3)))
    with pytest.raises(
        ValueError, match=r"mixes object-file frames.*pole1\.csv.*pole9\.xyz"
    ):
        detect_object_frame(root)
    (root / "pole" / "pole9.xyz").unlink()
    np.save(root / "pole" / "pole7.npy", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="pole7.npy"):
        detect_object_frame(root)
    assert detect_object_frame(root, max_files=2).layout == "lidarnet"
    assert detect_object_frame(root / "pole" / "pole7.npy").layout == "generic"
    with pytest.raises(FileNotFoundError):
        detect_object_frame(tmp_path / "missing")


def test_detect_object_frame_reads_the_unit_of_las_objects(tmp_path):
    from sklearn_mls.datasets import detect_object_frame

    feet = (
        'PROJCS["NAD83 / Oregon GIC Lambert (ft)",GEOGCS["NAD83",'
        'UNIT["degree",0.0174532925199433]],UNIT["foot",0.3048]]'
    )
    pts = np.random.default_rng(0).uniform(0, 10, (20, 3))
    (tmp_path / "ft" / "car").mkdir(parents=True)
    for i in range(2):
        write_las(tmp_path / "ft" / "car" / f"c{i}.las", pts, crs=feet)
    frame = detect_object_frame(tmp_path / "ft")
    assert (frame.layout, frame.up_axis) == ("las-crs", "z")
    assert frame.scale == pytest.approx(0.3048)
    write_las(tmp_path / "ft" / "car" / "m.las", pts)  # no CRS: metres
    with pytest.raises(ValueError, match=r"c0\.las.*CRS is not in metres.*m\.las"):
        detect_object_frame(tmp_path / "ft")


def test_load_object_folder_rejects_bad_frame(tmp_path):
    from sklearn_mls.datasets import load_object_folder

    (tmp_path / "a").mkdir()
    np.savetxt(tmp_path / "a" / "a1.xyz", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="up_axis"):
        load_object_folder(tmp_path, up_axis="w")
    with pytest.raises(ValueError, match="scale"):
        load_object_folder(tmp_path, scale=0)


def test_load_lidarnet_skips_hidden_files(tmp_path):
    """macOS '._name.csv' files and hidden folders are not objects (they
    made the whole load fail as binary content)."""
    from sklearn_mls.datasets import load_lidarnet

    head = (
        "origin_x,origin_y,origin_z,relative_x,relative_y,relative_z,object,complexity"
    )
    (tmp_path / "car").mkdir()
    rows = "\n".join(f"{i},0,0,{i},0,0,car,1" for i in range(5))
    (tmp_path / "car" / "car1.csv").write_text(head + "\n" + rows + "\n")
    (tmp_path / "car" / "._car1.csv").write_bytes(b"\x00\x05\x16\x07binary")
    (tmp_path / ".hidden").mkdir()
    (tmp_path / ".hidden" / "x.csv").write_text(head + "\n" + rows + "\n")
    data = load_lidarnet(tmp_path)
    assert data.target.tolist() == ["car"]
