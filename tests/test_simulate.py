"""Tests of the simulated lidar scanner (sklearn_mls.datasets._simulate)."""

import numpy as np
import pytest

from sklearn_mls import SegmentArray
from sklearn_mls.datasets import (
    CLASSES,
    SensorProfile,
    get_sensor,
    make_street_objects,
    make_street_scene,
)
from sklearn_mls.datasets._sim_raycast import (
    box_row,
    cast,
    cone_row,
    ellipsoid_rows,
    rows_extent,
    triangle_rows,
)

EXPECTED = (
    "car",
    "van",
    "ute",
    "4wd",
    "truck",
    "bus",
    "pedestrian",
    "tree",
    "trunk",
    "pole",
    "pillar",
    "lamp_post",
    "street_light",
    "traffic_sign",
    "traffic_light",
    "building",
)


@pytest.fixture(scope="module")
def small_scene():
    return make_street_scene(length=12.0, random_state=3)


def test_classes_constant():
    assert CLASSES == EXPECTED


@pytest.mark.parametrize("sensor", ["hdl64e", "lynx"])
def test_shapes_labels_and_counts(sensor):
    X, y, meta = make_street_objects(
        1, sensor=sensor, random_state=0, return_metadata=True, clutter=False
    )
    assert isinstance(X, SegmentArray)
    assert len(X) == len(y) == len(meta) == 16
    assert list(y) == list(CLASSES)
    assert X.columns == ("x", "y", "z")
    assert X.lengths.min() >= 20
    assert np.isfinite(X.points).all()
    assert (meta["n_points"].to_numpy() == X.lengths).all()
    assert (meta["label"].to_numpy() == y).all()
    # local frame: footprint centred near the origin, base on the ground
    for i in range(len(X)):
        p = X[i]
        assert p[:, 2].min() > -0.2
        assert np.abs(np.median(p[:, :2], axis=0)).max() < 12.0


def test_exact_counts_dict_and_order():
    X, y = make_street_objects({"pole": 3, "car": 2}, random_state=1)
    assert list(y) == ["pole"] * 3 + ["car"] * 2
    X, y = make_street_objects(2, classes=["tree", "pedestrian"], random_state=1)
    assert list(y) == ["tree", "tree", "pedestrian", "pedestrian"]
    X, y = make_street_objects(0, classes=["tree"], random_state=1)
    assert len(X) == 0 and len(y) == 0


def test_determinism():
    a, ya = make_street_objects(2, classes=["tree", "car"], random_state=7)
    b, yb = make_street_objects(2, classes=["tree", "car"], random_state=7)
    c, _ = make_street_objects(2, classes=["tree", "car"], random_state=8)
    assert np.array_equal(a.offsets, b.offsets)
    assert np.array_equal(a.points, b.points)
    assert list(ya) == list(yb)
    assert not (a.points.shape == c.points.shape and np.allclose(a.points, c.points))
    s1 = make_street_scene(length=4.0, random_state=5, margin=2.0)
    s2 = make_street_scene(length=4.0, random_state=5, margin=2.0)
    assert np.array_equal(s1.points, s2.points)
    assert np.array_equal(s1.labels, s2.labels)


def test_attributes_and_metadata():
    X, y, meta = make_street_objects(
        2,
        classes=["car"],
        sensor="lynx",
        random_state=0,
        return_metadata=True,
        attributes=("intensity", "range", "ring", "time"),
    )
    assert X.columns == ("x", "y", "z", "intensity", "range", "ring", "time")
    p = X.points
    assert (p[:, 3] >= 0).all() and (p[:, 3] <= 255).all()
    assert set(np.unique(p[:, 5])) <= {0.0, 1.0}
    # the measured range equals the distance to a pulse origin on the trajectory
    assert (p[:, 4] > 1.0).all()
    for key in (
        "distance",
        "sensor_x",
        "sensor_y",
        "sensor_z",
        "length",
        "width",
        "height",
        "n_points",
        "n_rays",
        "attempts",
    ):
        assert key in meta
    assert (meta["length"] > 3).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(classes=["spaceship"]), "unknown class"),
        (dict(n_samples_per_class=-1), ">= 0"),
        (dict(n_samples_per_class={"pole": -2}), ">= 0"),
        (dict(n_samples_per_class=1.5), "must be an int"),
        (dict(n_samples_per_class={"car": 1}), "not in classes"),
        (dict(sensor="kinect"), "unknown sensor"),
        (dict(min_points=0), "min_points"),
        (dict(occlusion=2.0), "occlusion"),
        (dict(attributes=("colour",)), "unknown attribute"),
        (dict(distance=(5, 1)), "distance"),
        (dict(distance=(5, float("inf"))), "distance must be finite"),
        (dict(distance=5), "distance must be finite"),
        (dict(distance=(200, 300)), "beyond the range"),
        (dict(occlusion=True), "occlusion"),
        (dict(attributes=("range", "range")), "more than once"),
        (dict(random_state=-3), "random_state"),
    ],
)
def test_invalid_arguments(kwargs, match):
    kw = dict(n_samples_per_class=1, classes=["pole"])
    kw.update(kwargs)
    with pytest.raises(ValueError, match=match):
        make_street_objects(**kw)


def test_invalid_scene_arguments():
    with pytest.raises(ValueError, match="length"):
        make_street_scene(length=-5)
    with pytest.raises(ValueError, match="unknown sensor"):
        make_street_scene(length=5, sensor="nope")
    with pytest.raises(ValueError, match="road_width"):
        make_street_scene(length=5, road_width=1.0)
    # too narrow for a lane between the parking strips (the scanner drove
    # through the parked vehicles at 6 m)
    with pytest.raises(ValueError, match="road_width must be a finite number >= 7.5"):
        make_street_scene(length=5, road_width=6.0)
    with pytest.raises(ValueError, match="pedestrians"):
        make_street_scene(length=5, pedestrians=True)
    # NaN, inf and negative values are named, not an empty scene
    for kw in [
        dict(margin=-5.0),
        dict(margin=float("nan")),
        dict(road_width=float("nan")),
        dict(speed=float("inf")),
        dict(object_density=float("nan")),
    ]:
        with pytest.raises(ValueError, match=f"{next(iter(kw))} must be a finite"):
            make_street_scene(length=5, **kw)


def test_the_narrowest_road_leaves_the_drive_clear():
    """At the least road width the sensor's path keeps clear of the parked
    vehicles on both sides, in the right-hand lane (y < 0)."""
    scene = make_street_scene(length=60.0, road_width=7.5, random_state=0)
    lane = float(scene.trajectory.y.iloc[0])
    assert lane < 0
    along = scene.sensor.speed * scene.time
    near = np.hypot(scene.points[:, 0] - along, scene.points[:, 1] - lane) < 1.0
    vehicles = np.isin(scene.labels, ["car", "van", "truck", "bus", "ute", "4wd"])
    assert vehicles.any() and not (near & vehicles).any()


def test_sensor_profiles():
    h = get_sensor("hdl64e")
    assert h.kind == "spinning" and len(h.elevations_deg) == 64
    assert max(h.elevations_deg) == pytest.approx(2.0)
    assert min(h.elevations_deg) == pytest.approx(-24.8)
    lx = get_sensor("lynx")
    assert lx.kind == "profile" and sorted(lx.scanner_yaws_deg) == [-45.0, 45.0]
    assert get_sensor(lx) is lx
    assert get_sensor("lynx", speed=3.0).speed == 3.0
    with pytest.raises(ValueError, match="unknown SensorProfile field"):
        get_sensor("lynx", warp=9)
    with pytest.raises(ValueError, match="kind"):
        SensorProfile(name="x", kind="flash", height=1.0)
    # a custom sensor: a sparse 16-beam spinning lidar gives fewer points
    vlp = SensorProfile(
        name="vlp16",
        kind="spinning",
        height=1.9,
        elevations_deg=tuple(np.linspace(15, -15, 16)),
        azimuth_step_deg=0.2,
        object_distance=(4.0, 8.0),
    )
    Xv, _ = make_street_objects(
        3, classes=["car"], sensor=vlp, random_state=0, min_points=5
    )
    Xh, _ = make_street_objects(3, classes=["car"], random_state=0, distance=(4.0, 8.0))
    assert np.median(Xv.lengths) < np.median(Xh.lengths)


# ------------------------------------------------------------ ray casting
def test_raycast_primitives_first_hit():
    prims = np.stack(
        [
            box_row([5.0, 0, 0], [0.5, 0.5, 0.5]),
            box_row([8.0, 0, 0], [0.5, 2.0, 2.0]),  # behind the first box
            cone_row([0, 3, -1], [0, 3, 1], 0.5),
            ellipsoid_rows([[0, -4, 0]], [[1.0, 1.0, 1.0]])[0],
            triangle_rows([0, 0, 6], [1, 0, 6], [0, 1, 6])[0],
        ]
    )
    d = np.array(
        [[1, 0, 0], [0, 1, 0], [0, -1, 0], [0.1, 0.1, 1], [0.1, 0.1, 1.5], [1, 0.2, 0]]
    )
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    t, hit, cos = cast(np.zeros((1, 3)), d, prims)
    assert t[0] == pytest.approx(4.5) and hit[0] == 0  # first hit, not the far box
    assert t[1] == pytest.approx(2.5) and hit[1] == 2
    assert t[2] == pytest.approx(3.0) and hit[2] == 3
    assert hit[3] == -1  # misses the triangle (u + v > 1)
    assert hit[4] == 4
    assert hit[5] == 1  # passes beside the small box, hits the big one
    assert cos[0] == pytest.approx(1.0)


def test_occlusion_one_sided_view():
    # engine level: a tall box seen from +x returns only its front face
    from sklearn_mls.datasets._sim_sensors import spinning_rays_for_box

    sensor = get_sensor("hdl64e", angle_noise_deg=0.0)
    lo, hi = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 4.0])
    origin = np.array([10.0, 0.0, sensor.height])
    d, _ = spinning_rays_for_box(sensor, origin, lo, hi, np.random.default_rng(0))
    t, hit, _ = cast(origin[None], d, box_row([0, 0, 2.0], [1.0, 1.0, 2.0])[None])
    pts = origin + t[hit >= 0, None] * d[hit >= 0]
    assert len(pts) > 100
    assert np.allclose(pts[:, 0], 1.0)
    # API level: objects are seen from the sensor's side only
    X, y, meta = make_street_objects(
        4,
        classes=["pillar", "4wd"],
        random_state=2,
        return_metadata=True,
        occlusion=0.0,
    )
    for i in range(len(X)):
        p = X[i]
        s = np.array([meta.sensor_x[i], meta.sensor_y[i]])
        along = p[:, :2] @ (s / np.linalg.norm(s))  # towards the sensor
        assert np.mean(along > 0) > 0.8


def test_occluders_remove_points():
    n = 6
    _, _, m1 = make_street_objects(
        n, classes=["building"], random_state=4, occlusion=1.0, return_metadata=True
    )
    _, _, m0 = make_street_objects(
        n, classes=["building"], random_state=4, occlusion=0.0, return_metadata=True
    )
    assert (m1["n_occluders"] > 0).any() and (m0["n_occluders"] == 0).all()


def test_density_falls_with_range():
    near, _ = make_street_objects(
        4, classes=["car"], random_state=0, distance=(5, 6), occlusion=0
    )
    far, _ = make_street_objects(
        4, classes=["car"], random_state=0, distance=(30, 35), occlusion=0
    )
    assert np.median(near.lengths) > 8 * np.median(far.lengths)


def test_porous_tree_canopy_lets_beams_through():
    from sklearn_mls.datasets._sim_models import build_model

    m = build_model("tree", np.random.default_rng(0))
    canopy = m.rows[m.rows[:, 2] > 0]
    c = canopy[:, 19:22].mean(0)
    d = np.tile([1.0, 0.0, 0.0], (400, 1))
    o = np.column_stack(
        [
            np.full(400, c[0] - 30),
            np.full(400, c[1]),
            np.linspace(c[2] - 0.5, c[2] + 0.5, 400),
        ]
    )
    _, hit_porous, _ = cast(o, d, canopy, seed=1)
    solid = canopy.copy()
    solid[:, 2] = 0.0
    _, hit_solid, _ = cast(o, d, solid)
    assert (hit_porous >= 0).sum() < (hit_solid >= 0).sum()


def test_every_class_has_a_model_builder():
    from sklearn_mls.datasets._sim_models import VEHICLES, build_model

    assert set(VEHICLES) <= set(CLASSES)
    for label in CLASSES:
        m = build_model(label, np.random.default_rng(0))
        assert m.rows.shape[0] > 0 and m.rows.shape[1] == 24
        assert m.height > 0 and m.length > 0 and m.width > 0


def test_stretch_x_scales_lengths_and_keeps_the_caller_rows():
    from sklearn_mls.datasets._sim_parts import stretch_x

    rows = np.vstack(
        [box_row((1.0, 0.0, 0.5), (0.5, 0.2, 0.5)), box_row((-1.0, 0, 0.5), (0.5,) * 3)]
    )
    before = rows.copy()
    lo, hi = rows_extent(stretch_x(rows, 2.0))
    np.testing.assert_allclose([lo[0], hi[0]], [-3.0, 3.0])
    np.testing.assert_array_equal(rows, before)
    lo, hi = rows_extent(stretch_x(rows, 0.5))
    np.testing.assert_allclose([lo[0], hi[0]], [-0.75, 0.75])


# ------------------------------------------------------------------ scene
def test_scene_ground_truth_consistency(small_scene):
    sc = small_scene
    n = len(sc.points)
    assert sc.points.shape == (n, 3) and sc.points.dtype == np.float64
    assert sc.labels.shape == sc.instance.shape == sc.ground.shape == (n,)
    assert sc.instance.dtype == np.int64
    valid = set(sc.class_names)
    assert set(np.unique(sc.labels)) <= valid  # every point has a class
    assert {"road", "curb", "sidewalk", "building"} <= set(np.unique(sc.labels))
    assert np.array_equal(sc.ground, np.isin(sc.labels, sc.ground_classes))
    # background (ground, facades) has instance -1, objects their id
    bg = sc.ground | (sc.labels == "building")
    assert (sc.instance[bg] == -1).all()
    assert (sc.instance[~bg] >= 0).all()
    # instance ids are unique per object: one label per id, matching the table
    objs = sc.objects.set_index("instance")
    for inst in np.unique(sc.instance[sc.instance >= 0]):
        labs = np.unique(sc.labels[sc.instance == inst])
        assert len(labs) == 1 and labs[0] == objs.loc[inst, "label"]
    assert objs.index.is_unique
    cnt = np.bincount(sc.instance[sc.instance >= 0], minlength=len(objs))
    assert np.array_equal(cnt, objs["n_points"].to_numpy())
    assert len(sc.trajectory) > 5
    assert {"time", "x", "y", "z", "heading"} <= set(sc.trajectory.columns)


def test_scene_points_are_spatially_sorted(small_scene):
    p = small_scene.points
    # consecutive points are close: far closer than in acquisition (random) order
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    rng = np.random.default_rng(0)
    q = p[rng.permutation(len(p))]
    step_rand = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.median(step) < 0.1 * np.median(step_rand)


def test_scene_ground_geometry(small_scene):
    sc = small_scene
    road = sc.points[sc.labels == "road"]
    walk = sc.points[sc.labels == "sidewalk"]
    # sidewalks sit a curb height above the road; the road is cambered
    assert np.median(walk[:, 2]) - np.median(road[:, 2]) > 0.05
    centre = np.abs(road[:, 1]) < 1.0
    edge = np.abs(road[:, 1]) > sc.street["road_width"] / 2 - 1.0
    assert np.median(road[centre, 2]) > np.median(road[edge, 2])


def test_scene_spinning_sensor():
    sc = make_street_scene(length=4.0, sensor="hdl64e", random_state=0, margin=1.0)
    assert len(sc.points) > 1000
    assert sc.ground.any()


def test_detection_drops_far_dark_and_grazing_returns():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3)) * 0.02 + np.array([1.0, 0.0, 0.0])
    d /= np.linalg.norm(d, axis=1, keepdims=True)

    def frac(x, refl, tilt=0.0):
        axes = np.array(
            [
                [np.cos(tilt), np.sin(tilt), 0],
                [-np.sin(tilt), np.cos(tilt), 0],
                [0, 0, 1],
            ]
        )
        wall = box_row([x, 0, 0], [0.01, 50, 50], axes, refl=refl)[None]
        _, hit, _ = cast(np.zeros((1, 3)), d, wall, detection_range=45.0, seed=3)
        return np.mean(hit >= 0)

    assert frac(10, 0.5) > 0.95
    assert frac(80, 0.5) < 0.5 * frac(10, 0.5)
    assert frac(40, 0.05) < frac(40, 0.8)
    assert frac(40, 0.5, tilt=1.45) < frac(40, 0.5)


# ------------------------------------------------------ clutter and effects
_NO_EFFECTS = dict(
    truncation=0.0,
    mixed_pixels=0.0,
    ground_contact=0.0,
    neighbours=0.0,
    distance_law="log-uniform",
)


def test_clutter_class_is_drawn_by_default_and_switches_off():
    from sklearn_mls.datasets import OTHER

    X, y, meta = make_street_objects(1, random_state=0, return_metadata=True)
    assert list(y) == [*CLASSES, OTHER]
    assert meta["kind"].iloc[-1] != OTHER  # the clutter kind is recorded
    X, y = make_street_objects(1, random_state=0, clutter=False)
    assert list(y) == list(CLASSES)
    # explicit class lists are honoured; "other" needs clutter=True
    _, y = make_street_objects({"pole": 1, OTHER: 2}, random_state=0)
    assert list(y) == ["pole", OTHER, OTHER]
    with pytest.raises(ValueError, match="clutter=True"):
        make_street_objects(1, classes=[OTHER], clutter=False)
    with pytest.raises(ValueError, match="clutter=True"):
        make_street_objects({OTHER: 1}, clutter=False)


def test_clutter_kinds_are_all_drawn_and_scanned():
    from sklearn_mls.datasets._sim_clutter import CLUTTER_KINDS, build_clutter

    for k, kind in enumerate(CLUTTER_KINDS):
        got, m = build_clutter(np.random.default_rng(k), kind)
        assert got == kind and m.rows.shape[0] > 0 and m.height > 0
    with pytest.raises(ValueError, match="unknown clutter kind"):
        build_clutter(np.random.default_rng(0), "spaceship")
    X, y, meta = make_street_objects(
        {"other": 40}, random_state=3, return_metadata=True
    )
    assert set(y) == {"other"} and X.lengths.min() >= 20
    assert meta["kind"].nunique() >= 8
    # walls and facades are large planar views: longer than any bin or bench
    big = meta["kind"].isin(["wall", "facade", "fence", "hedge"]).to_numpy()
    small = meta["kind"].isin(["bin", "bench", "cabinet"]).to_numpy()
    if big.any() and small.any():
        ext = np.array([np.ptp(X[i][:, :2], axis=0).max() for i in range(len(X))])
        assert np.median(ext[big]) > np.median(ext[small])


def test_named_classes_do_not_depend_on_clutter():
    a, ya = make_street_objects(2, classes=["car", "tree"], random_state=4)
    b, yb = make_street_objects(
        2, classes=["car", "tree"], random_state=4, clutter=False
    )
    assert list(ya) == list(yb)
    assert np.array_equal(a.points, b.points)


def test_effects_off_is_the_plain_scan():
    # each effect at 0 changes nothing that the others leave alone
    base, _ = make_street_objects(3, classes=["car"], random_state=2, **_NO_EFFECTS)
    again, _ = make_street_objects(3, classes=["car"], random_state=2, **_NO_EFFECTS)
    assert np.array_equal(base.points, again.points)
    on, _ = make_street_objects(
        3, classes=["car"], random_state=2, **{**_NO_EFFECTS, "mixed_pixels": 1.0}
    )
    assert not (
        on.points.shape == base.points.shape and np.allclose(on.points, base.points)
    )


def test_truncation_cuts_the_object():
    kw = dict(classes=["bus"], random_state=5, occlusion=0.0, distance=(10, 12))
    full, _, m0 = make_street_objects(6, return_metadata=True, **{**_NO_EFFECTS}, **kw)
    cut, _, m1 = make_street_objects(
        6, return_metadata=True, **{**_NO_EFFECTS, "truncation": 1.0}, **kw
    )
    assert m1["truncated"].all() and not m0["truncated"].any()
    assert (cut.lengths < full.lengths).all()


def test_ground_contact_leaves_ground_returns_and_cuts_the_base():
    kw = dict(classes=["car"], random_state=6, occlusion=0.0, distance=(6, 8))
    off, _ = make_street_objects(6, **_NO_EFFECTS, **kw)
    on, _ = make_street_objects(6, **{**_NO_EFFECTS, "ground_contact": 1.0}, **kw)

    # ground returns (z ~ 0) outside the car's footprint join the segment
    def low_far(p):
        r = np.hypot(p[:, 0], p[:, 1])
        return np.sum((np.abs(p[:, 2]) < 0.08) & (r > 2.6))

    assert sum(low_far(on[i]) for i in range(6)) > sum(
        low_far(off[i]) for i in range(6)
    )


def test_ground_contact_fringe_matches_a_full_search():
    # the fringe is found from the ground returns near the footprint only;
    # the masks equal those of a nearest-neighbour search over every return
    from scipy.spatial import cKDTree

    from sklearn_mls.datasets._sim_effects import ground_contact

    data = np.random.default_rng(0)
    for seed in range(20):
        obj = data.uniform([-1, -1, 0], [1, 2, 2], (int(data.integers(1, 400)), 3))
        gnd = np.c_[data.uniform(-8, 8, (3000, 2)), np.zeros(3000)]
        gnd[:5, :2] = obj[0, :2] + [0.1, 0.0]  # some on the fringe's edge
        keep, near = ground_contact(obj, gnd, np.random.default_rng(seed))
        rng = np.random.default_rng(seed)
        cut = rng.uniform(0.0, 0.15)
        reach = rng.uniform(0.1, 0.6)
        want_keep = obj[:, 2] >= cut
        np.testing.assert_array_equal(keep, want_keep)
        if not want_keep.any():
            assert not near.any()
            continue
        d, _ = cKDTree(obj[want_keep, :2]).query(gnd[:, :2], k=1)
        want = (d <= reach) & (rng.random(len(gnd)) < rng.uniform(0.2, 0.8))
        np.testing.assert_array_equal(near, want)


def test_mixed_pixels_trail_behind_edges():
    from sklearn_mls.datasets._sim_effects import MIXED_MAX_GAP, mixed_pixels

    t = np.array([10.0, 10.0, 10.0, 20.0, 10.2])
    is_obj = np.array([True, True, True, False, True])
    nb = [np.array([-1, 0, 1, 2, 3]), np.array([1, 2, 3, 4, -1])]
    shift, drop = mixed_pixels(t, is_obj, nb, np.random.default_rng(0), 1.0)
    # only the edge beams (beside the background at 20 m) move, away from the sensor
    assert shift[0] == shift[1] == 0.0 and not drop[:2].any()
    assert shift[2] > 0 or drop[2]
    assert (shift <= MIXED_MAX_GAP).all()


def test_neighbours_join_the_segment():
    kw = dict(classes=["car"], random_state=7, occlusion=0.0, distance=(8, 10))
    alone, _ = make_street_objects(8, **_NO_EFFECTS, **kw)
    near, _ = make_street_objects(8, **{**_NO_EFFECTS, "neighbours": 1.0}, **kw)

    def extent(X):
        return np.array([np.ptp(X[i][:, :2], axis=0).max() for i in range(len(X))])

    assert np.median(extent(near)) > np.median(extent(alone)) + 0.5


def test_distance_law_area_draws_far_objects():
    kw = dict(classes=["pole"], random_state=8, return_metadata=True)
    _, _, area = make_street_objects(40, distance_law="area", **kw)
    _, _, logu = make_street_objects(40, distance_law="log-uniform", **kw)
    assert area["distance"].median() > logu["distance"].median()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(clutter="yes"), "clutter"),
        (dict(truncation=1.5), "truncation"),
        (dict(mixed_pixels=-0.1), "mixed_pixels"),
        (dict(ground_contact=True), "ground_contact"),
        (dict(neighbours=2), "neighbours"),
        (dict(distance_law="cubic"), "distance_law"),
    ],
)
def test_invalid_effect_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_street_objects(1, classes=["pole"], **kwargs)


def test_scene_clutter_is_labelled_other():
    on = make_street_scene(length=40.0, random_state=3, margin=2.0)
    off = make_street_scene(length=40.0, random_state=3, margin=2.0, clutter=False)
    assert "other" in set(on.labels) and "other" not in set(off.labels)
    assert "other" in on.class_names
    # clutter objects are instances with their own rows in the object table
    inst = np.unique(on.instance[on.labels == "other"])
    assert (inst >= 0).all()
    table = on.objects.set_index("instance")
    assert (table.loc[inst, "label"] == "other").all()
    with pytest.raises(ValueError, match="clutter"):
        make_street_scene(length=5.0, clutter=1)


def test_building_base_clutter_scans_on_the_ground(monkeypatch):
    # building parts with depth (corners, bays, annexes): scanned,
    # deterministic for a seed, standing on the ground
    from sklearn_mls.datasets import _sim_clutter

    kind = "building_base"
    k1, m1 = _sim_clutter.build_clutter(np.random.default_rng(5), kind)
    k2, m2 = _sim_clutter.build_clutter(np.random.default_rng(5), kind)
    assert k1 == k2 == kind and np.array_equal(m1.rows, m2.rows)
    assert m1.length > 0 and m1.width > 0 and m1.height > 0
    monkeypatch.setattr(_sim_clutter, "CLUTTER_KINDS", {kind: 1.0})
    X, y, meta = make_street_objects(
        {"other": 6}, random_state=1, return_metadata=True, **_NO_EFFECTS
    )
    again, _ = make_street_objects({"other": 6}, random_state=1, **_NO_EFFECTS)
    assert set(meta["kind"]) == {kind} and X.lengths.min() >= 20
    assert np.array_equal(X.points, again.points)
    for i in range(len(X)):
        z = X[i][:, 2]
        assert z.min() > -0.05 and z.min() < 0.5  # on the ground, not below
        # a piece with depth: its footprint is not a thin line
        assert np.ptp(X[i][:, :2], axis=0).min() > 0.3
