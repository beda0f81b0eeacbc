"""Readers for labelled real street scans: KITTI, SemanticKITTI, Argoverse 2.

Whole scans as a vehicle-mounted spinning lidar sees a street, in the formats
the data sets publish them in, with per-point ground truth for scoring the
scan -> segments -> classes path:

* :func:`read_kitti_bin`: a KITTI / SemanticKITTI velodyne ``.bin`` file
  (float32 ``x, y, z, reflectance`` per point, metres, sensor frame, z up).
* :func:`load_semantickitti_frame`: a scan plus its ``.label`` file (uint32
  per point: the class id in the lower 16 bits, the instance id in the upper).
* :func:`load_kitti_object_scan`: a KITTI object-benchmark scan with its
  ``label_2`` 3-D boxes and ``calib`` file; points inside a box get its type.
* :func:`load_av2_sweep`: an Argoverse 2 lidar sweep (``.feather``) and,
  optionally, its scene-flow ``flow_labels.feather`` (needs ``pyarrow``).
* :func:`read_scan`: any scan the command line classifies (LAS/LAZ, a KITTI
  ``.bin``, an Argoverse 2 ``.feather`` sweep, XYZ/CSV text) in the form
  :func:`~sklearn_mls.datasets.read_las` returns.

Every loader returns a :class:`~sklearn.utils.Bunch` with ``points`` (n, 3)
float64, ``labels`` (n,) object class names (``"unlabeled"`` where the data
set gives none) and ``is_vehicle`` (n,) bool, plus format-specific fields.

Examples
--------
>>> import numpy as np, tempfile, os
>>> from sklearn_mls.datasets import read_kitti_bin
>>> path = os.path.join(tempfile.mkdtemp(), "000000.bin")
>>> np.arange(8, dtype=np.float32).tofile(path)
>>> read_kitti_bin(path)
array([[0., 1., 2., 3.],
       [4., 5., 6., 7.]], dtype=float32)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from sklearn.utils import Bunch

from ._errors import PointCloudFileError
from ._io import read_las
from ._textio import read_xyz

__all__ = [
    "AV2_CATEGORIES",
    "AV2_VEHICLES",
    "KITTI_VEHICLES",
    "SEMANTICKITTI_CLASSES",
    "SEMANTICKITTI_VEHICLES",
    "load_av2_sweep",
    "load_kitti_object_scan",
    "load_semantickitti_frame",
    "read_kitti_bin",
    "read_kitti_calib",
    "read_kitti_labels",
]

#: SemanticKITTI class ids and names (``semantic-kitti.yaml``).
SEMANTICKITTI_CLASSES = {
    0: "unlabeled",
    1: "outlier",
    10: "car",
    11: "bicycle",
    13: "bus",
    15: "motorcycle",
    16: "on-rails",
    18: "truck",
    20: "other-vehicle",
    30: "person",
    31: "bicyclist",
    32: "motorcyclist",
    40: "road",
    44: "parking",
    48: "sidewalk",
    49: "other-ground",
    50: "building",
    51: "fence",
    52: "other-structure",
    60: "lane-marking",
    70: "vegetation",
    71: "trunk",
    72: "terrain",
    80: "pole",
    81: "traffic-sign",
    99: "other-object",
    252: "moving-car",
    253: "moving-bicyclist",
    254: "moving-person",
    255: "moving-motorcyclist",
    256: "moving-on-rails",
    257: "moving-bus",
    258: "moving-truck",
    259: "moving-other-vehicle",
}
#: SemanticKITTI ids of motor vehicles (cars, buses, trucks, trams, others).
SEMANTICKITTI_VEHICLES = (10, 13, 16, 18, 20, 252, 256, 257, 258, 259)

#: KITTI object-benchmark types that are motor vehicles.
KITTI_VEHICLES = ("Car", "Van", "Truck", "Tram")

#: Argoverse 2 annotation categories; a flow-label class id ``k > 0`` is
#: ``AV2_CATEGORIES[k - 1]``, 0 is ``"NONE"`` (no object).
AV2_CATEGORIES = (
    "ANIMAL",
    "ARTICULATED_BUS",
    "BICYCLE",
    "BICYCLIST",
    "BOLLARD",
    "BOX_TRUCK",
    "BUS",
    "CONSTRUCTION_BARREL",
    "CONSTRUCTION_CONE",
    "DOG",
    "LARGE_VEHICLE",
    "MESSAGE_BOARD_TRAILER",
    "MOBILE_PEDESTRIAN_CROSSING_SIGN",
    "MOTORCYCLE",
    "MOTORCYCLIST",
    "OFFICIAL_SIGNALER",
    "PEDESTRIAN",
    "RAILED_VEHICLE",
    "REGULAR_VEHICLE",
    "SCHOOL_BUS",
    "SIGN",
    "STOP_SIGN",
    "STROLLER",
    "TRAFFIC_LIGHT_TRAILER",
    "TRUCK",
    "TRUCK_CAB",
    "VEHICULAR_TRAILER",
    "WHEELCHAIR",
    "WHEELED_DEVICE",
    "WHEELED_RIDER",
)
#: Argoverse 2 categories that are motor vehicles (trailers included).
AV2_VEHICLES = (
    "ARTICULATED_BUS",
    "BOX_TRUCK",
    "BUS",
    "LARGE_VEHICLE",
    "MESSAGE_BOARD_TRAILER",
    "RAILED_VEHICLE",
    "REGULAR_VEHICLE",
    "SCHOOL_BUS",
    "TRAFFIC_LIGHT_TRAILER",
    "TRUCK",
    "TRUCK_CAB",
    "VEHICULAR_TRAILER",
)


def _existing(path, what):
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such {what}: {path}")
    return path


# --------------------------------------------------------------------- KITTI
def read_kitti_bin(path):
    """Read a KITTI velodyne scan: float32 ``x, y, z, reflectance`` per point.

    Parameters
    ----------
    path : str or path-like
        The ``.bin`` file.

    Returns
    -------
    points : ndarray of shape (n_points, 4), dtype=float32
        Sensor-frame coordinates (metres, x forward, z up) and reflectance.

    Raises
    ------
    PointCloudFileError
        When the file size is not a multiple of 16 bytes, or a record holds
        a NaN or infinite coordinate.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_kitti_bin
    >>> path = os.path.join(tempfile.mkdtemp(), "scan.bin")
    >>> np.ones((3, 4), dtype=np.float32).tofile(path)
    >>> read_kitti_bin(path).shape
    (3, 4)
    """
    path = _existing(path, "KITTI scan")
    size = os.path.getsize(path)
    if size % 16:
        raise PointCloudFileError(
            path,
            f"{size} bytes is not a whole number of 16-byte "
            "(x, y, z, reflectance) float32 records",
        )
    raw = np.fromfile(path, dtype="<f4")
    pts = raw.reshape(-1, 4)
    bad = np.flatnonzero(~np.isfinite(pts[:, :3]).all(axis=1))
    if bad.size:  # as the text readers: a corrupt record is named
        raise PointCloudFileError(path, f"non-finite coordinates in record {bad[0]}")
    return pts


def load_semantickitti_frame(bin_path, label_path=None):
    """Read one SemanticKITTI frame: points and per-point classes.

    Parameters
    ----------
    bin_path : str or path-like
        The velodyne ``.bin`` scan.
    label_path : str or path-like, default=None
        Its ``.label`` file (uint32 per point); ``None`` looks for the file of
        the same name with the ``.label`` suffix beside the scan, and reads
        the scan alone when there is none.

    Returns
    -------
    frame : sklearn.utils.Bunch
        ``points`` (n, 3) float64, ``remission`` (n,) float32,
        ``class_id`` (n,) uint16 (0 without labels), ``instance`` (n,)
        uint16, ``labels`` (n,) object class names (see
        :data:`SEMANTICKITTI_CLASSES`; unknown ids read ``"unknown-<id>"``),
        ``is_vehicle`` (n,) bool (:data:`SEMANTICKITTI_VEHICLES`),
        ``has_labels`` bool.

    Raises
    ------
    PointCloudFileError
        When the label file does not have one record per point.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import load_semantickitti_frame
    >>> d = tempfile.mkdtemp()
    >>> np.zeros((2, 4), dtype=np.float32).tofile(os.path.join(d, "0.bin"))
    >>> np.array([10 | (3 << 16), 40], dtype=np.uint32).tofile(
    ...     os.path.join(d, "0.label"))
    >>> f = load_semantickitti_frame(os.path.join(d, "0.bin"))
    >>> list(f.labels), f.is_vehicle.tolist(), f.instance.tolist()
    (['car', 'road'], [True, False], [3, 0])
    """
    scan = read_kitti_bin(bin_path)
    n = scan.shape[0]
    if label_path is None:
        cand = Path(bin_path).with_suffix(".label")
        label_path = cand if cand.is_file() else None
    if label_path is None:
        raw = np.zeros(n, dtype=np.uint32)
    else:
        label_path = _existing(label_path, "SemanticKITTI label file")
        size = os.path.getsize(label_path)
        if size % 4:
            raise PointCloudFileError(
                label_path, f"{size} bytes is not a whole number of 4-byte labels"
            )
        raw = np.fromfile(label_path, dtype="<u4")
        if raw.size != n:
            raise PointCloudFileError(
                label_path, f"{raw.size} labels for a scan of {n} points"
            )
    class_id = (raw & 0xFFFF).astype(np.uint16)
    ids, inv = np.unique(class_id, return_inverse=True)
    names = np.array(
        [SEMANTICKITTI_CLASSES.get(int(i), f"unknown-{int(i)}") for i in ids],
        dtype=object,
    )
    return Bunch(
        points=scan[:, :3].astype(np.float64),
        remission=scan[:, 3].copy(),
        class_id=class_id,
        instance=(raw >> 16).astype(np.uint16),
        labels=names[inv.reshape(-1)],
        is_vehicle=np.isin(class_id, SEMANTICKITTI_VEHICLES),
        has_labels=label_path is not None,
    )


def read_kitti_calib(path):
    """Read a KITTI ``calib`` file into ``{name: matrix}``.

    ``P0``-``P3`` are (3, 4), ``R0_rect`` (3, 3), ``Tr_velo_to_cam`` and
    ``Tr_imu_to_velo`` (3, 4); other keys keep their flat values.

    Examples
    --------
    >>> import tempfile, os
    >>> from sklearn_mls.datasets import read_kitti_calib
    >>> path = os.path.join(tempfile.mkdtemp(), "calib.txt")
    >>> _ = open(path, "w").write("R0_rect: 1 0 0 0 1 0 0 0 1\\n")
    >>> read_kitti_calib(path)["R0_rect"].shape
    (3, 3)
    """
    path = _existing(path, "KITTI calibration file")
    out = {}
    for k, line in enumerate(path.read_text().splitlines(), 1):
        if ":" not in line:
            continue
        name, _, values = line.partition(":")
        if name.strip() == "calib_time":
            continue  # raw KITTI: the date of the calibration, no matrix
        try:
            v = np.array([float(t) for t in values.split()])
        except ValueError:
            raise PointCloudFileError(path, f"line {k}: non-numeric value") from None
        if v.size == 12:
            v = v.reshape(3, 4)
        elif v.size == 9:
            v = v.reshape(3, 3)
        out[name.strip()] = v
    return out


_LABEL_FIELDS = (
    "type",
    "truncated",
    "occluded",
    "alpha",
    "left",
    "top",
    "right",
    "bottom",
    "h",
    "w",
    "l",
    "x",
    "y",
    "z",
    "rotation_y",
)


def read_kitti_labels(path):
    """Read a KITTI ``label_2`` file: one dict per object.

    Keys: ``type``, ``truncated``, ``occluded``, ``alpha``, the 2-D box
    ``left, top, right, bottom`` (pixels), the size ``h, w, l`` (m), the
    bottom centre ``x, y, z`` in rectified camera coordinates and
    ``rotation_y`` (radians, about the camera's y axis).

    Examples
    --------
    >>> import tempfile, os
    >>> from sklearn_mls.datasets import read_kitti_labels
    >>> path = os.path.join(tempfile.mkdtemp(), "000000.txt")
    >>> _ = open(path, "w").write(
    ...     "Car 0 0 0 0 0 10 10 1.5 1.6 4.0 0.0 1.7 10.0 0.0\\n")
    >>> read_kitti_labels(path)[0]["type"], read_kitti_labels(path)[0]["l"]
    ('Car', 4.0)
    """
    path = _existing(path, "KITTI label file")
    objects = []
    for k, line in enumerate(path.read_text().splitlines(), 1):
        tok = line.split()
        if not tok:
            continue
        if len(tok) < len(_LABEL_FIELDS):
            raise PointCloudFileError(
                path, f"line {k}: {len(tok)} fields, expected {len(_LABEL_FIELDS)}"
            )
        try:
            vals = [float(t) for t in tok[1 : len(_LABEL_FIELDS)]]
        except ValueError:
            raise PointCloudFileError(path, f"line {k}: non-numeric field") from None
        objects.append(dict(zip(_LABEL_FIELDS, [tok[0], *vals])))
    return objects


def _velo_to_rect(xyz, calib):
    tr = np.asarray(calib["Tr_velo_to_cam"], dtype=np.float64).reshape(3, 4)
    r0 = np.asarray(calib["R0_rect"], dtype=np.float64).reshape(3, 3)
    return (xyz @ tr[:, :3].T + tr[:, 3]) @ r0.T


def load_kitti_object_scan(velodyne, label_2, calib, *, image_size=(1242, 375)):
    """Read a KITTI object-benchmark scan with per-point labels from its boxes.

    A point gets the ``type`` of the 3-D box it lies in (``DontCare`` boxes
    have no 3-D extent and label nothing); the others are ``"unlabeled"``.
    KITTI labels objects only inside the left colour camera's view, so
    ``in_image`` marks the points that project into it: score there.

    Parameters
    ----------
    velodyne : str or path-like
        The scan's ``.bin`` file.
    label_2 : str or path-like
        Its label file.
    calib : str, path-like or dict
        Its calibration file, or a dict from :func:`read_kitti_calib`.
    image_size : (int, int), default=(1242, 375)
        Width and height of the camera image (pixels), for ``in_image``.

    Returns
    -------
    scan : sklearn.utils.Bunch
        ``points`` (n, 3) float64, ``reflectance`` (n,) float32, ``labels``
        (n,) object, ``object_index`` (n,) int64 (row of ``objects``, -1
        outside every box), ``is_vehicle`` (n,) bool (:data:`KITTI_VEHICLES`),
        ``in_image`` (n,) bool (in front of the camera and inside the
        image; all True without ``P2``), ``objects`` (list of dicts from
        :func:`read_kitti_labels`).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import load_kitti_object_scan
    >>> d = tempfile.mkdtemp()
    >>> np.array([[10, 0, -1, 0], [10, 5, -1, 0]], np.float32).tofile(
    ...     os.path.join(d, "s.bin"))
    >>> _ = open(os.path.join(d, "l.txt"), "w").write(
    ...     "Car 0 0 0 0 0 1 1 1.5 1.6 4.0 0.0 1.7 10.0 0.0\\n")
    >>> cal = {"R0_rect": np.eye(3),
    ...        "Tr_velo_to_cam": np.array([[0, -1, 0, 0], [0, 0, -1, 0],
    ...                                    [1, 0, 0, 0.]])}
    >>> s = load_kitti_object_scan(os.path.join(d, "s.bin"),
    ...     os.path.join(d, "l.txt"), cal)
    >>> list(s.labels), s.is_vehicle.tolist()
    (['Car', 'unlabeled'], [True, False])
    """
    scan = read_kitti_bin(velodyne)
    objects = read_kitti_labels(label_2)
    cal = calib if isinstance(calib, dict) else read_kitti_calib(calib)
    for need in ("R0_rect", "Tr_velo_to_cam"):
        if need not in cal:
            raise ValueError(f"calib has no {need!r} entry (needed to place boxes)")
    xyz = scan[:, :3].astype(np.float64)
    rect = _velo_to_rect(xyz, cal)
    n = xyz.shape[0]
    obj_idx = np.full(n, -1, dtype=np.int64)
    for k, ob in enumerate(objects):
        if ob["type"] == "DontCare" or min(ob["h"], ob["w"], ob["l"]) <= 0:
            continue
        c, s = np.cos(ob["rotation_y"]), np.sin(ob["rotation_y"])
        d = rect - np.array([ob["x"], ob["y"], ob["z"]])
        # into the box frame: rotate by -rotation_y about the camera y axis
        u = c * d[:, 0] - s * d[:, 2]
        w = s * d[:, 0] + c * d[:, 2]
        inside = (
            (np.abs(u) <= ob["l"] / 2)
            & (np.abs(w) <= ob["w"] / 2)
            & (d[:, 1] <= 0)
            & (d[:, 1] >= -ob["h"])
            & (obj_idx < 0)
        )
        obj_idx[inside] = k
    types = np.array([ob["type"] for ob in objects] + ["unlabeled"], dtype=object)
    labels = types[obj_idx]  # -1 picks the trailing "unlabeled"
    if "P2" in cal:
        p2 = np.asarray(cal["P2"], dtype=np.float64).reshape(3, 4)
        uvw = rect @ p2[:, :3].T + p2[:, 3]
        front = uvw[:, 2] > 0.1
        with np.errstate(divide="ignore", invalid="ignore"):
            px = uvw[:, 0] / uvw[:, 2]
            py = uvw[:, 1] / uvw[:, 2]
        in_image = (
            front & (px >= 0) & (px < image_size[0]) & (py >= 0) & (py < image_size[1])
        )
    else:
        in_image = np.ones(n, dtype=bool)
    return Bunch(
        points=xyz,
        reflectance=scan[:, 3].copy(),
        labels=labels,
        object_index=obj_idx,
        is_vehicle=np.isin(labels, KITTI_VEHICLES),
        in_image=in_image,
        objects=objects,
    )


# ---------------------------------------------------------------- Argoverse 2
def _read_feather(path):
    try:
        import pyarrow.feather as feather
    except ImportError:  # pragma: no cover - pyarrow is an optional extra
        raise ImportError(
            "reading Argoverse 2 .feather files needs pyarrow: "
            "pip install 'sklearn-mls[street]' (or pip install pyarrow)"
        ) from None
    path = _existing(path, "feather file")
    try:
        return feather.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types
        raise PointCloudFileError(
            path, f"not a readable feather file ({exc})"
        ) from None


def load_av2_sweep(path, flow_labels=None):
    """Read an Argoverse 2 lidar sweep and, optionally, its flow labels.

    Parameters
    ----------
    path : str or path-like
        ``sensors/lidar/<timestamp_ns>.feather`` (columns ``x, y, z``
        (metres, ego-vehicle frame, z up), ``intensity``, ``laser_number``,
        ``offset_ns``).
    flow_labels : str or path-like, default=None
        The log's ``flow_labels.feather`` (one row per point of the sweep it
        belongs to: ``classes`` (uint8), ``dynamic``, ``is_ground_0``).

    Returns
    -------
    sweep : sklearn.utils.Bunch
        ``points`` (n, 3) float64, ``intensity`` (n,) uint8,
        ``laser_number`` (n,) uint8, ``offset_ns`` (n,) int64; with flow
        labels also ``class_id`` (n,) uint8, ``labels`` (n,) object
        (:data:`AV2_CATEGORIES` names, ``"NONE"`` for 0), ``is_vehicle`` (n,)
        bool (:data:`AV2_VEHICLES`), ``is_ground`` and ``dynamic`` (n,) bool.
        Without them ``labels`` is all ``"unlabeled"`` and ``is_vehicle``
        all False.

    Raises
    ------
    ValueError
        When the flow labels have another number of rows than the sweep.

    Examples
    --------
    >>> import tempfile, os
    >>> import pyarrow as pa, pyarrow.feather as feather
    >>> from sklearn_mls.datasets import load_av2_sweep
    >>> d = tempfile.mkdtemp()
    >>> feather.write_feather(pa.table({"x": [1.0], "y": [2.0], "z": [0.5],
    ...     "intensity": pa.array([7], pa.uint8())}), os.path.join(d, "s.feather"))
    >>> feather.write_feather(pa.table({"classes": pa.array([19], pa.uint8()),
    ...     "dynamic": [False], "is_ground_0": [False]}),
    ...     os.path.join(d, "flow.feather"))
    >>> s = load_av2_sweep(os.path.join(d, "s.feather"),
    ...     os.path.join(d, "flow.feather"))
    >>> list(s.labels), s.is_vehicle.tolist()
    (['REGULAR_VEHICLE'], [True])
    """
    table = _read_feather(path)
    cols = set(table.column_names)
    missing = {"x", "y", "z"} - cols
    if missing:
        raise PointCloudFileError(path, f"no column(s) {sorted(missing)}")

    def col(name, dtype, default=0):
        if name not in cols:
            return np.full(table.num_rows, default, dtype=dtype)
        return table.column(name).to_numpy().astype(dtype)

    xyz = np.column_stack([col(a, np.float64) for a in "xyz"])
    n = xyz.shape[0]
    out = Bunch(
        points=xyz,
        intensity=col("intensity", np.uint8),
        laser_number=col("laser_number", np.uint8),
        offset_ns=col("offset_ns", np.int64),
    )
    if flow_labels is None:
        out.labels = np.full(n, "unlabeled", dtype=object)
        out.is_vehicle = np.zeros(n, dtype=bool)
        return out
    flow = _read_feather(flow_labels)
    if flow.num_rows != n:
        raise ValueError(
            f"flow_labels={str(flow_labels)!r} has {flow.num_rows} rows but the "
            f"sweep {str(path)!r} has {n} points: the labels belong to another "
            "sweep of the log"
        )
    if "classes" not in flow.column_names:
        raise PointCloudFileError(flow_labels, "no 'classes' column")
    cid = flow.column("classes").to_numpy().astype(np.uint8)
    names = np.array(("NONE", *AV2_CATEGORIES), dtype=object)
    bad = cid >= len(names)
    if bad.any():
        raise PointCloudFileError(
            flow_labels, f"class id {int(cid[bad][0])} is not an Argoverse 2 category"
        )
    out.class_id = cid
    out.labels = names[cid]
    out.is_vehicle = np.isin(out.labels, AV2_VEHICLES)
    fcols = set(flow.column_names)
    for key, name in (("is_ground", "is_ground_0"), ("dynamic", "dynamic")):
        out[key] = (
            flow.column(name).to_numpy().astype(bool)
            if name in fcols
            else np.zeros(n, dtype=bool)
        )
    return out


# ------------------------------------------------------------ any scan format
#: the scan formats :func:`read_scan` reads, by file suffix (lower case)
SCAN_FORMATS = {
    ".las": "LAS",
    ".laz": "LAZ",
    ".bin": "KITTI velodyne",
    ".feather": "Argoverse 2 sweep",
    ".xyz": "text",
    ".txt": "text",
    ".csv": "text",
    ".pts": "text",
}


def _intensity(values, full_scale):
    """LAS intensity (uint16) from ``values`` whose full scale is ``full_scale``."""
    v = np.nan_to_num(np.asarray(values, dtype=np.float64) * (65535.0 / full_scale))
    return np.clip(np.rint(v), 0, 65535).astype(np.uint16)


def read_scan(path):
    """Read a scan in any format the command line classifies.

    LAS/LAZ files are read by :func:`~sklearn_mls.datasets.read_las` with
    every dimension. The other formats come back in the same form, with
    ``intensity`` as their one carried dimension, so that a classified copy
    is written as LAS/LAZ:

    * ``.bin``: a KITTI / SemanticKITTI velodyne scan (metres); its
      reflectance in [0, 1] becomes ``intensity`` scaled to 0-65535;
    * ``.feather``: an Argoverse 2 lidar sweep (metres, needs ``pyarrow``);
      its uint8 intensity is scaled to 0-65535;
    * ``.xyz``, ``.txt``, ``.csv``, ``.pts``: text read by
      :func:`~sklearn_mls.datasets.read_xyz`; a column named ``intensity``
      is kept (clipped to 0-65535), other columns are not carried.

    Parameters
    ----------
    path : str or path-like
        The scan; its suffix (any case) picks the format (:data:`SCAN_FORMATS`).

    Returns
    -------
    scan : sklearn.utils.Bunch
        ``points`` (n, 3) float64, ``attributes`` (dict name -> array),
        ``header`` (dict; for LAS/LAZ the one :func:`read_las` returns, else
        ``format``, ``path`` (None: no LAS layout to write like),
        ``point_count``, ``mins``, ``maxs``, ``crs`` (None: the formats carry
        no CRS, their coordinates are metres) and ``dimensions``),
        ``class_names``, ``order`` (None) and ``filename``.

    Raises
    ------
    ValueError
        For a suffix not in :data:`SCAN_FORMATS`, naming the file and the
        formats read.
    FileNotFoundError, PointCloudFileError
        For a missing or unreadable file.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from sklearn_mls.datasets import read_scan
    >>> path = os.path.join(tempfile.mkdtemp(), "000000.bin")
    >>> np.array([[1, 2, 3, 0.5]], dtype=np.float32).tofile(path)
    >>> scan = read_scan(path)
    >>> scan.points.tolist(), scan.attributes["intensity"].tolist()
    ([[1.0, 2.0, 3.0]], [32768])
    >>> scan.header["format"], scan.header["crs"]
    ('KITTI velodyne', None)
    """
    suffix = Path(path).suffix.lower()
    if suffix not in SCAN_FORMATS:
        raise ValueError(
            f"{str(path)!r}: not a scan format this package reads (suffix "
            f"{suffix or 'none'!r}; expected one of {', '.join(SCAN_FORMATS)})"
        )
    if suffix in (".las", ".laz"):
        return read_las(path, attributes="all")
    if suffix == ".bin":
        raw = read_kitti_bin(path)
        points = raw[:, :3].astype(np.float64)
        intensity = _intensity(raw[:, 3], 1.0)
    elif suffix == ".feather":
        sweep = load_av2_sweep(path)
        points, intensity = sweep.points, _intensity(sweep.intensity, 255.0)
    else:
        cloud = read_xyz(path)
        points = cloud.points
        names = {k.lower(): k for k in cloud.attributes}
        intensity = (
            _intensity(cloud.attributes[names["intensity"]], 65535.0)
            if "intensity" in names
            else None
        )
    attributes = {} if intensity is None else {"intensity": intensity}
    empty = len(points) == 0
    header = dict(
        format=SCAN_FORMATS[suffix],
        path=None,  # no LAS layout: ``write_las(like=header)`` uses its defaults
        point_count=len(points),
        mins=np.zeros(3) if empty else points.min(axis=0),
        maxs=np.zeros(3) if empty else points.max(axis=0),
        crs=None,
        dimensions=list(attributes),
    )
    return Bunch(
        points=points,
        attributes=attributes,
        header=header,
        class_names={},
        order=None,
        filename=str(path),
    )
