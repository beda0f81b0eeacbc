"""Scene-level estimators: ground filter, connected-component segmenter, CLI."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from _street_fixture import synthetic_street
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from sklearn.base import clone
from sklearn.metrics import f1_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from sklearn_mls import (
    ConnectedComponentSegmenter,
    GroundFilter,
    SceneSegmenter,
    SegmentArray,
)
from sklearn_mls._components import (
    canonical_labels,
    radius_components,
    tiled_radius_components,
)
from sklearn_mls.exceptions import PrecisionWarning
from sklearn_mls.utils._test_common import EXPECTED_FAILED_CHECKS, TEST_PARAMS

DATA = Path(__file__).parents[1].parent / "shared" / "data"


def _reference_labels(xyz, radius):
    """Exact radius-graph components: cKDTree pairs + scipy csgraph."""
    n = len(xyz)
    pairs = cKDTree(xyz).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return canonical_labels(labels)


@pytest.fixture(scope="module")
def street():
    return synthetic_street(40.0, density=150.0, random_state=0)


# --------------------------------------------------------------- conformance
def _instances():
    for cls in (GroundFilter, ConnectedComponentSegmenter, SceneSegmenter):
        yield cls(**TEST_PARAMS.get(cls.__name__, {}))
    # scene segmenter without its ground stage: a plain clusterer
    yield SceneSegmenter(
        ground_filter="passthrough",
        segmenter=ConnectedComponentSegmenter(max_distance=1.0, min_points=1),
    )


@parametrize_with_checks(
    list(_instances()),
    expected_failed_checks=lambda est: EXPECTED_FAILED_CHECKS.get(
        type(est).__name__, {}
    ),
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


# ---------------------------------------------------------- exact components
@pytest.mark.parametrize("seed", range(6))
def test_components_match_exact_reference(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 4000))
    xyz = rng.uniform(0, rng.uniform(0.5, 4.0), size=(n, 3)) * rng.uniform(0.1, 1.0, 3)
    radius = float(rng.uniform(0.03, 0.3))
    labels, k = radius_components(xyz, radius)
    ref = _reference_labels(xyz, radius)
    np.testing.assert_array_equal(labels, ref)
    assert k == ref.max() + 1
    # the estimator with no rules is the same partition
    est = ConnectedComponentSegmenter(
        max_distance=radius, min_points=1, refine=False, max_extent=None
    ).fit(xyz)
    np.testing.assert_array_equal(est.labels_, ref)


def test_components_on_a_street_match_reference(street):
    xyz = street.points[~street.ground]
    np.testing.assert_array_equal(
        radius_components(xyz, 0.2)[0], _reference_labels(xyz, 0.2)
    )


@pytest.mark.parametrize("slabs_per_thread", [1, 3, 10_000])
def test_components_by_slabs_match_reference(street, monkeypatch, slabs_per_thread):
    # the union-find cut into slabs (joined each on its own, then across the
    # cuts; the narrowest slabs one x column of cells) is the same partition
    from sklearn_mls import _components

    monkeypatch.setattr(_components, "_SLAB_CELLS", 1)
    monkeypatch.setattr(_components, "_SLABS_PER_THREAD", slabs_per_thread)
    xyz = street.points[~street.ground]
    ref = _reference_labels(xyz, 0.2)
    np.testing.assert_array_equal(radius_components(xyz, 0.2)[0], ref)
    # from another thread than the main one: one slab, serial
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        other = pool.submit(radius_components, xyz, 0.2).result()[0]
    np.testing.assert_array_equal(other, ref)


def test_slab_bounds_cut_between_x_columns(monkeypatch):
    from sklearn_mls import _components

    monkeypatch.setattr(_components, "_SLAB_CELLS", 1)
    monkeypatch.setattr(_components, "_SLABS_PER_THREAD", 100)
    col = 10
    key = np.sort(np.random.default_rng(0).integers(0, 50 * col, 400))
    key = np.unique(key)
    start = np.arange(key.size + 1, dtype=np.int64)
    bounds = _components._slab_bounds(start, key, col)
    assert bounds[0] == 0 and bounds[-1] == key.size
    assert np.all(np.diff(bounds) > 0) and bounds.size > 2
    # every cut starts an x column
    ix = key // col
    assert np.all(ix[bounds[1:-1]] != ix[bounds[1:-1] - 1])


def test_components_edge_cases():
    assert radius_components(np.empty((0, 3)), 0.2)[1] == 0
    assert radius_components(np.zeros((1, 3)), 0.2)[1] == 1
    # duplicates and points exactly at the radius are linked (inclusive)
    x = np.array([[0.0, 0, 0], [0, 0, 0], [0.25, 0, 0], [0.5, 0, 0], [2, 0, 0]])
    np.testing.assert_array_equal(radius_components(x, 0.25)[0], [0, 0, 0, 0, 1])
    # large georeferenced coordinates
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 3, (2000, 3)) + [6.3e5, 8.5e6, 400.0]
    np.testing.assert_array_equal(
        radius_components(x, 0.15)[0], _reference_labels(x, 0.15)
    )


@pytest.mark.parametrize("tile_size", [0.7, 3.0, 11.0])
def test_tiled_equals_untiled(street, tile_size):
    xyz = street.points[~street.ground]
    untiled, k = radius_components(xyz, 0.2)
    tiled, kt = tiled_radius_components(xyz, 0.2, tile_size, n_jobs=2)
    np.testing.assert_array_equal(tiled, untiled)
    assert kt == k


def test_segmenter_tiled_equals_untiled(street):
    xyz = street.points[~street.ground]
    params = dict(min_points=50, refine_extent=3.0)
    a = ConnectedComponentSegmenter(**params).fit(xyz)
    b = ConnectedComponentSegmenter(**params, tile_size=5.0, n_jobs=2).fit(xyz)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    assert a.n_segments_ == b.n_segments_ > 10


def test_tiles_scale_out_with_dask(street):
    pytest.importorskip("dask")
    distributed = pytest.importorskip("dask.distributed")
    from joblib import parallel_config

    xyz = street.points[~street.ground]
    ref = ConnectedComponentSegmenter(min_points=50).fit(xyz).labels_
    with (
        distributed.LocalCluster(
            n_workers=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster),
        parallel_config(backend="dask"),
    ):
        got = ConnectedComponentSegmenter(min_points=50, tile_size=6.0, n_jobs=-1).fit(
            xyz
        )
    np.testing.assert_array_equal(got.labels_, ref)


def test_labels_do_not_depend_on_point_order(street):
    xyz = street.points[~street.ground]
    perm = np.random.default_rng(0).permutation(len(xyz))
    seg = ConnectedComponentSegmenter(min_points=50)
    a = seg.fit(xyz).labels_
    b = clone(seg).fit(xyz[perm]).labels_
    # same partition: relabelling b in the original order gives a
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    np.testing.assert_array_equal(canonical_labels(b[inv]), a)


# ------------------------------------------------------------------- rules
def test_min_points_refine_and_extent_rules():
    rng = np.random.default_rng(0)
    blob_a = rng.uniform([0, 0, 0], [1, 1, 1], (3000, 3))
    blob_b = rng.uniform([1.4, 0, 0], [2.4, 1, 1], (3000, 3))
    # a sparse bridge: linked at 0.2, broken at 0.15
    bridge = np.column_stack(
        [np.arange(1.0, 1.45, 0.18), np.full(3, 0.5), np.full(3, 0.5)]
    )
    wall = np.column_stack(
        [rng.uniform(10, 60, 20000), np.full(20000, 5.0), rng.uniform(0, 3, 20000)]
    )
    tiny = rng.uniform([20, 20, 0], [20.1, 20.1, 0.1], (20, 3))
    X = np.vstack([blob_a, blob_b, bridge, wall, tiny])
    seg = ConnectedComponentSegmenter(
        max_distance=0.2, min_points=100, refine=False, max_extent=None
    ).fit(X)
    assert seg.n_segments_ == 2  # blobs joined by the bridge, wall; tiny dropped
    assert (seg.labels_[-20:] == -1).all()
    seg = ConnectedComponentSegmenter(
        min_points=100, refine_extent=2.0, max_extent=None
    ).fit(X)
    assert seg.n_segments_ == 3  # refinement split the blobs
    assert len(np.unique(seg.labels_[:3000])) == 1
    assert seg.labels_[0] != seg.labels_[3000]
    seg = ConnectedComponentSegmenter(
        min_points=100, refine_extent=2.0, max_extent=30.0
    ).fit(X)
    assert (
        seg.n_segments_ == 2 and (seg.labels_[6003:26003] == -1).all()
    )  # wall removed
    seg = ConnectedComponentSegmenter(
        min_points=100, refine=False, max_points=5000
    ).fit(X)
    assert seg.n_segments_ == 0
    labels = seg.labels_
    assert labels.dtype == np.int64


def test_unit_parameter_converts_feet():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.uniform(0, 1, (800, 3)), rng.uniform(1.5, 2.5, (800, 3))])
    metres = ConnectedComponentSegmenter(min_points=100).fit(X).labels_
    feet = (
        ConnectedComponentSegmenter(min_points=100, unit=0.3048).fit(X / 0.3048).labels_
    )
    np.testing.assert_array_equal(metres, feet)


def test_input_not_modified(street):
    X = street.points[:20000].copy()
    X.setflags(write=False)
    before = X.copy()
    SceneSegmenter(segmenter=ConnectedComponentSegmenter(min_points=50)).fit(X)
    np.testing.assert_array_equal(X, before)


def test_invalid_parameters():
    X = np.random.default_rng(0).uniform(size=(50, 3))
    with pytest.raises(ValueError, match="max_distance"):
        ConnectedComponentSegmenter(max_distance=-1).fit(X)
    with pytest.raises(ValueError, match="cell_size"):
        GroundFilter(cell_size=0).fit(X)
    with pytest.raises(ValueError, match="1 feature"):
        GroundFilter().fit(X[:, :1])
    with pytest.raises(ValueError, match="raster"):
        GroundFilter(tile_size=None).fit(np.array([[0.0, 0, 0], [1e5, 1e5, 0]]))
    with pytest.raises(ValueError, match="tile_size"):
        GroundFilter(tile_size=-5.0).fit(X)


def test_one_column_is_refused():
    X = np.random.default_rng(0).uniform(size=(50, 1))
    for est in (
        GroundFilter(),
        ConnectedComponentSegmenter(min_points=1),
        SceneSegmenter(ground_filter="passthrough"),
    ):
        with pytest.raises(ValueError, match=r"X has 1 column \(1 feature"):
            est.fit(X)


UTM = np.array([500_000.0, 5_000_000.0, 0.0])


def _scene_results(X):
    gf = GroundFilter().fit(X)
    seg = ConnectedComponentSegmenter(min_points=50).fit(X[gf.labels_ == 0])
    return gf.labels_, seg.labels_


def test_utm_float64_results_equal_local_ones_without_warning(street):
    X = street.points[:, :3]
    with warnings.catch_warnings():
        warnings.simplefilter("error", PrecisionWarning)
        ground, labels = _scene_results(X)
        ground_utm, labels_utm = _scene_results(X + UTM)
        # float32 near the origin is precise enough: no warning
        _scene_results(X.astype(np.float32))
    assert labels.max() > 3
    np.testing.assert_array_equal(ground_utm, ground)
    np.testing.assert_array_equal(labels_utm, labels)


def test_utm_float32_warns(street):
    X32 = (street.points[:, :3] + UTM).astype(np.float32)
    with pytest.warns(
        PrecisionWarning, match=r"GroundFilter: X is float32 .* up to 5\.0+1?e\+06"
    ):
        GroundFilter().fit(X32)
    with pytest.warns(PrecisionWarning, match="max_distance=0.2 m"):
        ConnectedComponentSegmenter(refine=False).fit(X32)
    with pytest.warns(PrecisionWarning, match="refine_distance=0.15 m"):
        ConnectedComponentSegmenter().fit(X32)
    with pytest.warns(PrecisionWarning, match="ConnectedComponentSegmenter"):
        SceneSegmenter(ground_filter="passthrough").fit(X32)
    gf = GroundFilter().fit(street.points[:, :3] + UTM)
    with pytest.warns(PrecisionWarning, match="float32"):
        gf.predict(X32)


# ------------------------------------------------------------- ground filter
def _ransac_plane(X, threshold, n_iter=300, seed=0):
    """Single-plane RANSAC ground (the baseline the filter must beat)."""
    rng = np.random.default_rng(seed)
    best, best_n = None, -1
    for _ in range(n_iter):
        p = X[rng.choice(len(X), 3, replace=False), :3]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        inl = np.abs((X[:, :3] - p[0]) @ n) <= threshold
        if inl.sum() > best_n:
            best, best_n = inl, inl.sum()
    return best.astype(int)


def test_ground_filter_on_cambered_sloped_street(street):
    labels = GroundFilter().fit_predict(street.points)
    f1 = f1_score(street.ground, labels)
    assert f1 >= 0.97, f1
    assert f1 > f1_score(street.ground, _ransac_plane(street.points, 0.2))


def test_ground_filter_on_simulated_scene():
    try:
        from sklearn_mls.datasets import make_street_scene

        scene = make_street_scene(25.0, sensor="lynx", random_state=0)
    except (ImportError, AttributeError, NotImplementedError) as exc:
        pytest.skip(f"simulator not available: {exc}")
    labels = GroundFilter().fit_predict(scene.points)
    assert f1_score(np.asarray(scene.ground, bool), labels) >= 0.97


def test_ground_filter_predict_and_height(street):
    gf = GroundFilter().fit(street.points)
    np.testing.assert_array_equal(gf.predict(street.points), gf.labels_)
    h = gf.height_above_ground(street.points)
    assert np.quantile(np.abs(h[street.ground]), 0.999) < 0.2
    # feet in, unit=0.3048: the same labels
    feet = GroundFilter(unit=0.3048).fit_predict(street.points / 0.3048)
    assert (feet == gf.labels_).mean() > 0.999


@pytest.mark.parametrize(
    "params", [{}, {"object_threshold": None}, {"unit": 0.3048, "slope_scaling": 2}]
)
def test_ground_filter_one_pass_labels_are_the_array_formula(street, params):
    from sklearn_mls._ground import cell_index

    X = street.points / params.get("unit", 1.0)
    gf = GroundFilter(**params).fit(X)
    xy, z = X[:, :2], X[:, 2]
    # the cells, as the array formula gives them
    ij = np.floor((xy - gf.origin_) / gf.cell_).astype(np.int64)
    ny, nx = gf.surface_.shape
    ix, iy = cell_index(xy, gf.origin_, gf.cell_, (ny, nx))
    np.testing.assert_array_equal(ix, np.clip(ij[:, 0], 0, nx - 1))
    np.testing.assert_array_equal(iy, np.clip(ij[:, 1], 0, ny - 1))
    # the labels, from the sampled terrain with array arithmetic
    terrain, slope, tight = gf._terrain(xy)
    allowed = (gf.threshold + gf.slope_scaling * slope) / gf.unit
    if gf.object_threshold is not None:
        allowed = np.where(
            tight, np.minimum(allowed, gf.object_threshold / gf.unit), allowed
        )
    expected = (np.abs(z - terrain) <= allowed).astype(np.int64)
    assert 0 < expected.sum() < len(expected)
    np.testing.assert_array_equal(gf.labels_, expected)
    np.testing.assert_array_equal(gf.predict(X[::3]), expected[::3])


@pytest.mark.parametrize("tile_size", [6.0, 15.0])
def test_ground_filter_tiled_equals_one_raster(street, tile_size):
    one = GroundFilter(tile_size=None).fit(street.points)
    tiled = GroundFilter(tile_size=tile_size).fit(street.points)
    assert one.tiles_ is None and one.tile_cells_ is None
    assert tiled.surface_ is None and tiled.tile_cells_ == round(tile_size / 0.5)
    assert len(tiled.tiles_) > 1
    # same terrain in every tile core, hence the same labels and heights (up
    # to a void's interpolation reaching beyond a 6 m tile's context: < 1 mm)
    np.testing.assert_array_equal(tiled.labels_, one.labels_)
    np.testing.assert_allclose(
        tiled.height_above_ground(street.points),
        one.height_above_ground(street.points),
        atol=1e-9 if tile_size > 10 else 1e-3,
    )
    # points beyond every tile take the nearest tile's terrain (no crash)
    far = street.points[:5] + [500.0, -300.0, 0.0]
    assert tiled.predict(far).shape == (5,)


def test_ground_filter_tiles_n_jobs_and_feet(street):
    a = GroundFilter(tile_size=10.0).fit_predict(street.points)
    b = GroundFilter(tile_size=10.0, n_jobs=2).fit_predict(street.points)
    np.testing.assert_array_equal(a, b)
    feet = GroundFilter(tile_size=10.0, unit=0.3048).fit_predict(street.points / 0.3048)
    assert (feet == a).mean() > 0.999


def test_ground_filter_warns_when_the_points_are_too_sparse_for_the_cell():
    # 300 points over 2 km x 2 km at 0.5 m cells: the tiles are almost empty
    pts = np.c_[np.random.default_rng(0).uniform(0, 2000, (300, 2)), np.zeros(300)]
    with pytest.warns(
        UserWarning, match=r"300 points over \d+ tiles .*raise cell_size"
    ):
        GroundFilter(tile_size=50.0, max_window=2.0).fit(pts)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dense = np.c_[
            np.random.default_rng(1).uniform(0, 100, (8000, 2)), np.zeros(8000)
        ]
        GroundFilter(tile_size=50.0, max_window=2.0).fit(dense)  # 2,000 per tile


def test_ground_filter_auto_tiles_a_long_corridor():
    """A diagonal 3 km corridor: its bounding box needs 4.5 M cells of 1 m,
    over "auto"'s one-raster limit; only the tiles the road crosses are built."""
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 3000, 60_000)
    across = rng.uniform(-4, 4, t.size)
    d = np.array([1.0, 1.0]) / np.sqrt(2)
    xy = t[:, None] * d + across[:, None] * np.array([-d[1], d[0]])
    z = 0.01 * t + 0.02 * np.cos(across) + rng.normal(0, 0.005, t.size)
    ground = np.column_stack([xy, z])
    # a car-sized box every 100 m along the corridor
    boxes = []
    for s in np.arange(50, 3000, 100):
        local = rng.uniform([-2, -0.9, 0.3], [2, 0.9, 1.6], (300, 3))
        c = s * d
        boxes.append(
            np.column_stack(
                [
                    c[0] + local[:, 0] * d[0] - local[:, 1] * d[1],
                    c[1] + local[:, 0] * d[1] + local[:, 1] * d[0],
                    0.01 * s + local[:, 2],
                ]
            )
        )
    X = np.vstack([ground] + boxes)
    truth = np.r_[np.ones(len(ground)), np.zeros(len(X) - len(ground))]
    gf = GroundFilter(cell_size=1.0).fit(X)
    assert gf.tile_cells_ == 500 and gf.surface_ is None
    # the tiles along the diagonal (and neighbours it clips), not all 5 x 5
    assert len(gf.tiles_) < 15
    assert f1_score(truth, gf.labels_) >= 0.99


def test_ground_filter_two_columns_is_a_profile():
    s = np.linspace(0, 30, 600)
    z = 0.05 * s
    z[200:240] += 1.5  # a car on a slope
    labels = GroundFilter().fit_predict(np.column_stack([s, z]))
    assert labels[:200].all() and not labels[200:240].any() and labels[240:].all()


@pytest.mark.data
def test_ground_filter_on_autzen():
    path = DATA / "las" / "autzen_trim.laz"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    laspy = pytest.importorskip("laspy")
    las = laspy.read(path)
    X = np.column_stack([las.x, las.y, las.z])
    truth = np.asarray(las.classification) == 2
    labels = GroundFilter(unit=0.3048, cell_size=1.0, max_window=20.0).fit_predict(X)
    # class 1 holds ~55k points at ground level (|dz| <= 1 ft from the labelled
    # ground): not decidable from geometry; score the decidable points
    g = X[truth]
    d, i = cKDTree(g[:, :2]).query(X[:, :2], k=6)
    w = np.where(d < 1e-9, 0.0, 1.0 / (d + 0.5))
    dz = X[:, 2] - (g[i, 2] * w).sum(1) / w.sum(1)
    decided = truth | (np.abs(dz) > 1.0)
    assert labels[truth].mean() >= 0.93
    assert f1_score(truth[decided], labels[decided]) >= 0.90
    ransac = _ransac_plane(X, 0.2 / 0.3048)
    assert f1_score(truth[decided], labels[decided]) > f1_score(
        truth[decided], ransac[decided]
    )


# ------------------------------------------------------------ scene segmenter
def test_scene_segmenter_quality(street):
    seg, index = SceneSegmenter(
        segmenter=ConnectedComponentSegmenter(min_points=100)
    ).segment(street.points)
    assert isinstance(seg, SegmentArray) and index.shape == (len(street.points),)
    # consistency of segments and index
    np.testing.assert_array_equal(seg.lengths, np.bincount(index[index >= 0]))
    np.testing.assert_array_equal(seg[0], street.points[index == 0])
    good = 0
    iso = np.flatnonzero(street.isolated)
    for obj in iso:
        members = index[street.instance == obj]
        lab, cnt = np.unique(members[members >= 0], return_counts=True)
        if lab.size and cnt.max() >= 0.8 * members.size:
            good += 1
    assert good / iso.size >= 0.9, (good, iso.size)


def test_scene_segmenter_passthrough_and_attributes(street):
    X = np.column_stack([street.points, np.arange(len(street.points), dtype=float)])
    nonground = X[~street.ground]
    scene = SceneSegmenter(
        "passthrough", ConnectedComponentSegmenter(min_points=50)
    ).fit(nonground)
    assert scene.ground_filter_ is None and not scene.ground_.any()
    seg = scene.segments_
    assert seg.points.shape[1] == 4  # attributes travel with the points
    rows = seg.points[:, 3].astype(int)
    np.testing.assert_array_equal(
        scene.labels_[np.searchsorted(X[~street.ground][:, 3], rows)], seg.segment_ids()
    )


# ------------------------------------------------------------------------ CLI
def _write_small_scan(path):
    laspy = pytest.importorskip("laspy")
    b = synthetic_street(20.0, density=80.0, random_state=1)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [0.001, 0.001, 0.001]
    header.offsets = b.points.min(axis=0)
    las = laspy.LasData(header)
    las.x, las.y, las.z = b.points.T
    las.intensity = np.arange(len(b.points)) % 1000
    las.write(path)
    return b


def test_cli_segment(tmp_path, capsys):
    from sklearn_mls._cli import main

    scan = tmp_path / "scan.las"
    b = _write_small_scan(scan)
    out = tmp_path / "out"
    code = main(
        [
            "segment",
            str(scan),
            "-o",
            str(out),
            "--min-points",
            "50",
            "--per-segment",
            "xyz",
        ]
    )
    assert code == 0
    assert "segments" in capsys.readouterr().out
    laspy = pytest.importorskip("laspy")
    las = laspy.read(out / "scan_segmented.las")
    assert len(las.points) == len(b.points)
    ground = np.asarray(las.classification) == 2
    assert f1_score(b.ground, ground) > 0.95
    seg_id = np.asarray(las.segment_id)
    assert (seg_id[ground] == -1).all() and seg_id.max() >= 3
    with np.load(out / "segments.npz") as f:
        segs = SegmentArray(f["points"], f["offsets"], f["columns"])
        np.testing.assert_array_equal(
            np.sort(f["point_index"]), np.flatnonzero(seg_id >= 0)
        )
    assert segs.columns[:4] == ("x", "y", "z", "intensity")
    assert len(segs) == seg_id.max() + 1
    assert len(list((out / "segments").glob("*.xyz"))) == len(segs)
    # one LAS per segment carries the scan's dimensions (intensity was 0)
    out_las = tmp_path / "out_las"
    argv = ["segment", str(scan), "-o", str(out_las), "--min-points", "50"]
    assert main([*argv, "--per-segment", "las", "-q"]) == 0
    first = laspy.read(out_las / "segments" / "segment_000000.las")
    np.testing.assert_array_equal(first.intensity, segs[0][:, 3])
    np.testing.assert_allclose(
        np.c_[first.x, first.y, first.z], segs[0][:, :3], atol=1e-3
    )


def test_cli_segment_errors(tmp_path, capsys):
    from sklearn_mls._cli import main

    assert main(["segment", str(tmp_path / "missing.laz"), "-o", str(tmp_path)]) == 2
    bad = tmp_path / "bad.las"
    bad.write_bytes(b"not a las file")
    assert main(["segment", str(bad), "-o", str(tmp_path / "o")]) == 2
    assert "error" in capsys.readouterr().err


def test_cli_segment_flat_ground_finds_nothing_exit_1(tmp_path, capsys):
    # flat ground only: the outputs are written, and the exit code says
    # that nothing was found
    from sklearn_mls._cli import main
    from sklearn_mls.datasets import write_las

    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, 30, (20000, 2)), rng.normal(0, 0.01, 20000)]
    write_las(tmp_path / "flat.las", pts)
    out = tmp_path / "seg"
    assert main(["segment", str(tmp_path / "flat.las"), "-o", str(out), "-q"]) == 1
    assert "no segment found" in capsys.readouterr().out
    assert (out / "summary.json").exists()


@pytest.mark.data
def test_cli_segment_real_file(tmp_path):
    path = DATA / "las" / "simple.las"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    from sklearn_mls._cli import main

    args = [
        "segment",
        str(path),
        "-o",
        str(tmp_path),
        "-q",
        "--unit",
        "0.3048",
        "--cell-size",
        "10",
        "--max-window",
        "50",
        "--max-distance",
        "3",
        "--min-points",
        "5",
    ]
    rc = main(args)
    assert (tmp_path / "simple_segmented.las").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["points"] > 0
    assert rc == (0 if summary["segments"] else 1)  # 1: nothing found


def test_make_scene_segmenter_presets_and_overrides():
    from sklearn_mls import SceneSegmenter, make_scene_segmenter
    from sklearn_mls._scene import SEGMENTATION_PRESETS, scan_density

    sparse = np.c_[np.random.default_rng(0).uniform(0, 100, (2000, 2)), np.zeros(2000)]
    assert scan_density(sparse) < 1
    scene, preset = make_scene_segmenter(points=sparse)
    assert isinstance(scene, SceneSegmenter) and preset == "airborne"
    assert (
        scene.segmenter.max_distance == SEGMENTATION_PRESETS["airborne"]["max_distance"]
    )
    scene, preset = make_scene_segmenter(density=500.0, min_points=7, max_extent=0)
    assert preset == "mobile"
    assert scene.segmenter.min_points == 7 and scene.segmenter.max_extent is None
    assert scene.segmenter.refine
    scene, _ = make_scene_segmenter("mobile", ground=False, ground_threshold=0.3)
    assert scene.ground_filter == "passthrough"
    scene, _ = make_scene_segmenter("mobile", ground_threshold=0.3)
    assert scene.ground_filter.threshold == 0.3
    with pytest.raises(ValueError, match="needs points or density"):
        make_scene_segmenter()
    with pytest.raises(ValueError, match="preset must be"):
        make_scene_segmenter("satellite")


def test_scene_segmenter_refuses_a_bad_segmenter_before_the_ground_filter(monkeypatch):
    """A bad segmenter parameter is refused at once, not after the ground
    filter ran (minutes on a large scan)."""
    from sklearn_mls import GroundFilter, SceneSegmenter

    def never(self, X, y=None):
        raise AssertionError("the ground filter ran")

    monkeypatch.setattr(GroundFilter, "fit_predict", never)
    scene = SceneSegmenter(GroundFilter(), ConnectedComponentSegmenter(min_points=0))
    with pytest.raises(ValueError, match="'min_points' parameter"):
        scene.fit(np.random.default_rng(0).uniform(0, 10, (50, 3)))


@pytest.mark.parametrize(
    "make", [GroundFilter, ConnectedComponentSegmenter, SceneSegmenter]
)
def test_scan_estimators_check_the_coordinates_only_and_name_the_row(make):
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(0, 20, (3000, 2)), rng.uniform(0, 2, 3000)])
    X = np.column_stack([X, np.full(len(X), np.nan)])  # intensity: ignored
    make().fit(X)
    X[1234, 2] = np.nan
    with pytest.raises(ValueError, match=r"X has NaN or infinity .* point 1234"):
        make().fit(X)
