"""Readers of real street scans (sklearn_mls.datasets._street)."""

import glob
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls.datasets import (
    AV2_CATEGORIES,
    PointCloudFileError,
    load_av2_sweep,
    load_kitti_object_scan,
    load_semantickitti_frame,
    read_kitti_bin,
    read_kitti_calib,
    read_kitti_labels,
)

STREET = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "street"
needs_data = pytest.mark.skipif(
    not STREET.is_dir(), reason=f"real street data not found at {STREET}"
)

# KITTI's usual velodyne -> camera axes: x_cam = -y_velo, y_cam = -z_velo, z_cam = x
_TR = np.array([[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0.0]])


def _write_bin(path, pts):
    np.asarray(pts, dtype=np.float32).tofile(path)
    return path


def test_read_kitti_bin_round_trip_and_bad_size(tmp_path):
    pts = np.arange(12, dtype=np.float32).reshape(3, 4)
    path = _write_bin(tmp_path / "a.bin", pts)
    out = read_kitti_bin(path)
    assert out.dtype == np.float32 and np.array_equal(out, pts)
    np.arange(5, dtype=np.float32).tofile(tmp_path / "bad.bin")
    with pytest.raises(PointCloudFileError, match="16-byte"):
        read_kitti_bin(tmp_path / "bad.bin")
    with pytest.raises(FileNotFoundError, match="no such KITTI scan"):
        read_kitti_bin(tmp_path / "missing.bin")
    pts[1, 2] = np.nan  # a corrupt record, as the text readers refuse it
    _write_bin(tmp_path / "nan.bin", pts)
    with pytest.raises(PointCloudFileError, match="non-finite coordinates in record 1"):
        read_kitti_bin(tmp_path / "nan.bin")


def test_semantickitti_labels_decode(tmp_path):
    _write_bin(tmp_path / "f.bin", np.zeros((4, 4)))
    raw = np.array([10 | (7 << 16), 252 | (8 << 16), 70, 300], dtype=np.uint32)
    raw.tofile(tmp_path / "f.label")
    f = load_semantickitti_frame(tmp_path / "f.bin")
    assert f.has_labels
    assert list(f.labels) == ["car", "moving-car", "vegetation", "unknown-300"]
    assert f.class_id.tolist() == [10, 252, 70, 300]
    assert f.instance.tolist() == [7, 8, 0, 0]
    assert f.is_vehicle.tolist() == [True, True, False, False]
    assert f.points.shape == (4, 3) and f.points.dtype == np.float64
    # no label file: the scan alone
    _write_bin(tmp_path / "g.bin", np.zeros((2, 4)))
    g = load_semantickitti_frame(tmp_path / "g.bin")
    assert not g.has_labels and list(g.labels) == ["unlabeled", "unlabeled"]
    np.zeros(3, dtype=np.uint32).tofile(tmp_path / "short.label")
    with pytest.raises(PointCloudFileError, match="3 labels for a scan of 4"):
        load_semantickitti_frame(tmp_path / "f.bin", tmp_path / "short.label")


def test_kitti_calib_and_labels(tmp_path):
    cal = tmp_path / "calib.txt"
    cal.write_text(
        "P2: " + " ".join(["1"] * 12) + "\nR0_rect: 1 0 0 0 1 0 0 0 1\n"
        "Tr_velo_to_cam: " + " ".join(str(v) for v in _TR.ravel()) + "\n\n"
    )
    c = read_kitti_calib(cal)
    assert c["P2"].shape == (3, 4) and c["R0_rect"].shape == (3, 3)
    assert np.array_equal(c["Tr_velo_to_cam"], _TR)
    # raw KITTI's calib_cam_to_cam.txt starts with the calibration's date
    raw = tmp_path / "calib_cam_to_cam.txt"
    raw.write_text("calib_time: 15-Mar-2012 11:37:16\nR_rect_00: 1 0 0 0 1 0 0 0 1\n")
    assert sorted(read_kitti_calib(raw)) == ["R_rect_00"]
    lab = tmp_path / "l.txt"
    lab.write_text(
        "Car 0.00 0 1.85 387 181 423 203 1.67 1.87 3.69 -16.53 2.39 58.49 1.57\n"
        "DontCare -1 -1 -10 503 169 590 190 -1 -1 -1 -1000 -1000 -1000 -10\n"
    )
    objs = read_kitti_labels(lab)
    assert [o["type"] for o in objs] == ["Car", "DontCare"]
    assert objs[0]["l"] == pytest.approx(3.69) and objs[0]["z"] == pytest.approx(58.49)
    (tmp_path / "short.txt").write_text("Car 0 0\n")
    with pytest.raises(PointCloudFileError, match="fields"):
        read_kitti_labels(tmp_path / "short.txt")


def test_kitti_object_scan_labels_points_in_rotated_boxes(tmp_path):
    # a 4 m x 2 m car 10 m ahead with rotation_y = pi/2: its length runs along
    # the camera's z axis, the velodyne's x (the usual car driving ahead)
    pts = np.array(
        [
            [11.5, 0.0, -1.0, 0.1],  # inside (1.5 m along its length)
            [10.0, 1.5, -1.0, 0.2],  # outside: 1.5 m across, half width is 1
            [10.0, 0.0, 0.5, 0.3],  # above the box (top at 1.5 m over its base)
            [-10.0, 0.0, -1.0, 0.4],  # behind the camera
        ]
    )
    _write_bin(tmp_path / "s.bin", pts)
    # box bottom centre at velodyne (10, 0, -1.7) -> camera (0, 1.7, 10)
    (tmp_path / "l.txt").write_text(
        "Car 0 0 0 0 0 1 1 1.5 2.0 4.0 0.0 1.7 10.0 1.5707963\n"
        "DontCare -1 -1 -10 0 0 1 1 -1 -1 -1 -1000 -1000 -1000 -10\n"
    )
    cal = {"R0_rect": np.eye(3), "Tr_velo_to_cam": _TR, "P2": np.eye(3, 4)}
    s = load_kitti_object_scan(tmp_path / "s.bin", tmp_path / "l.txt", cal)
    assert list(s.labels) == ["Car", "unlabeled", "unlabeled", "unlabeled"]
    assert s.object_index.tolist() == [0, -1, -1, -1]
    assert s.is_vehicle.tolist() == [True, False, False, False]
    assert s.in_image.tolist()[3] is False
    assert s.reflectance.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValueError, match="Tr_velo_to_cam"):
        load_kitti_object_scan(tmp_path / "s.bin", tmp_path / "l.txt", {"R0_rect": 1})


def test_av2_sweep_and_flow_labels(tmp_path):
    pa = pytest.importorskip("pyarrow")
    feather = pytest.importorskip("pyarrow.feather")
    sweep = pa.table(
        {
            "x": pa.array([1.0, 2.0, 3.0], pa.float16()),
            "y": pa.array([0.0, 0.5, 1.0], pa.float16()),
            "z": pa.array([0.1, 0.2, 0.3], pa.float16()),
            "intensity": pa.array([5, 6, 7], pa.uint8()),
            "laser_number": pa.array([0, 1, 31], pa.uint8()),
            "offset_ns": pa.array([0, 10, 20], pa.int32()),
        }
    )
    feather.write_feather(sweep, tmp_path / "1.feather")
    vehicle = AV2_CATEGORIES.index("REGULAR_VEHICLE") + 1
    person = AV2_CATEGORIES.index("PEDESTRIAN") + 1
    flow = pa.table(
        {
            "classes": pa.array([0, vehicle, person], pa.uint8()),
            "dynamic": [False, True, False],
            "is_ground_0": [True, False, False],
        }
    )
    feather.write_feather(flow, tmp_path / "flow.feather")
    s = load_av2_sweep(tmp_path / "1.feather", tmp_path / "flow.feather")
    assert list(s.labels) == ["NONE", "REGULAR_VEHICLE", "PEDESTRIAN"]
    assert s.is_vehicle.tolist() == [False, True, False]
    assert s.is_ground.tolist() == [True, False, False]
    assert s.dynamic.tolist() == [False, True, False]
    assert s.points.dtype == np.float64 and s.points[2, 0] == pytest.approx(3.0)
    assert s.laser_number.tolist() == [0, 1, 31]
    bare = load_av2_sweep(tmp_path / "1.feather")
    assert not bare.is_vehicle.any() and set(bare.labels) == {"unlabeled"}
    feather.write_feather(flow.slice(0, 2), tmp_path / "short.feather")
    with pytest.raises(ValueError, match="2 rows but the sweep"):
        load_av2_sweep(tmp_path / "1.feather", tmp_path / "short.feather")
    (tmp_path / "junk.feather").write_bytes(b"not feather")
    with pytest.raises(PointCloudFileError, match="feather"):
        load_av2_sweep(tmp_path / "junk.feather")


# --------------------------------------------------------------- real data
@needs_data
def test_real_semantickitti_frame():
    f = load_semantickitti_frame(STREET / "semantickitti" / "000000.bin")
    assert len(f.points) == 123_389
    names, counts = np.unique(f.labels, return_counts=True)
    got = dict(zip(names, counts))
    assert got["car"] == 544 and got["moving-car"] == 990
    assert got["vegetation"] == 24_514 and got["building"] == 2_126
    assert f.is_vehicle.sum() == 544 + 990


@needs_data
def test_real_kitti_object_scans():
    ko = STREET / "kitti-object"
    types = []
    for stem in ("000000", "000001", "000002"):
        s = load_kitti_object_scan(
            ko / "velodyne" / f"{stem}.bin",
            ko / "label_2" / f"{stem}.txt",
            ko / "calib" / f"{stem}.txt",
        )
        assert 115_000 <= len(s.points) <= 127_000
        labelled = set(s.labels) - {"unlabeled"}
        types.append(labelled)
        # every labelled point is in the camera's view
        assert s.in_image[s.object_index >= 0].all()
    assert types[0] == {"Pedestrian"}
    assert types[1] == {"Car", "Truck", "Cyclist"}
    assert types[2] == {"Car", "Misc"}


@needs_data
def test_real_av2_sweep():
    pytest.importorskip("pyarrow")
    log = STREET / "av2-7fab2350"
    first = sorted(glob.glob(str(log / "sensors" / "lidar" / "*.feather")))[0]
    s = load_av2_sweep(first, log / "flow_labels.feather")
    names, counts = np.unique(s.labels, return_counts=True)
    got = dict(zip(names, counts))
    assert got["REGULAR_VEHICLE"] == 8_517 and got["PEDESTRIAN"] == 317
    assert got["BOX_TRUCK"] == 226 and got["NONE"] == 89_832
    assert s.is_vehicle.sum() >= 8_517 + 226
    # the ego frame: ground near z = 0 under the vehicle
    assert abs(np.median(s.points[s.is_ground, 2])) < 1.0


def test_read_scan_reads_every_format_alike(tmp_path):
    from sklearn_mls.datasets import SCAN_FORMATS, read_scan, write_las

    pts = np.array([[1.0, 2.0, 3.0, 0.5], [4.0, 5.0, 6.0, 1.0]], dtype=np.float32)
    kitti = read_scan(_write_bin(tmp_path / "a.BIN", pts))
    assert kitti.points.dtype == np.float64
    assert np.array_equal(kitti.points, pts[:, :3])
    assert kitti.attributes["intensity"].tolist() == [32768, 65535]
    assert kitti.header["format"] == SCAN_FORMATS[".bin"]
    assert kitti.header["crs"] is None and kitti.header["point_count"] == 2
    # no LAS layout to keep: write_las(like=header) uses its defaults
    assert kitti.header["path"] is None
    out = tmp_path / "copy.las"
    write_las(out, kitti.points, attributes=kitti.attributes, like=kitti.header)
    assert read_scan(out).attributes["intensity"].tolist() == [32768, 65535]
    assert np.array_equal(kitti.header["maxs"], [4, 5, 6])
    # text: a column named intensity is carried, the others are not
    (tmp_path / "b.csv").write_text("x,y,z,Intensity,other\n1,2,3,7,9\n4,5,6,70000,9\n")
    text = read_scan(tmp_path / "b.csv")
    assert text.attributes["intensity"].tolist() == [7, 65535]
    assert text.header["dimensions"] == ["intensity"]
    (tmp_path / "c.xyz").write_text("1 2 3\n")
    assert read_scan(tmp_path / "c.xyz").attributes == {}
    # LAS/LAZ: read_las with every dimension
    write_las(
        tmp_path / "d.las",
        pts[:, :3].astype(float),
        attributes={"intensity": np.array([5, 6], dtype=np.uint16)},
    )
    las = read_scan(tmp_path / "d.las")
    assert "point_format" in las.header
    assert las.attributes["intensity"].tolist() == [5, 6]
    with pytest.raises(ValueError, match=r"scan.ply': not a scan format.*\.bin"):
        read_scan(tmp_path / "scan.ply")


def test_read_scan_feather_sweep(tmp_path):
    pa = pytest.importorskip("pyarrow")
    feather = pytest.importorskip("pyarrow.feather")
    from sklearn_mls.datasets import read_scan

    table = pa.table(
        {"x": [1.0, 2.0], "y": [0.0, 1.0], "z": [0.5, 0.2],
         "intensity": pa.array([255, 0], pa.uint8())}
    )  # fmt: skip
    feather.write_feather(table, tmp_path / "s.feather")
    scan = read_scan(tmp_path / "s.feather")
    assert scan.points.tolist() == [[1.0, 0.0, 0.5], [2.0, 1.0, 0.2]]
    assert scan.attributes["intensity"].tolist() == [65535, 0]
    assert scan.header["format"] == "Argoverse 2 sweep"


@needs_data
def test_read_scan_semantickitti_frame_matches_loader():
    from sklearn_mls.datasets import read_scan

    path = STREET / "semantickitti" / "000000.bin"
    scan = read_scan(path)
    frame = load_semantickitti_frame(path)
    assert np.array_equal(scan.points, frame.points)
    assert len(scan.attributes["intensity"]) == len(frame.points)
