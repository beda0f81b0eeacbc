"""Tests of SegmentFeatures: shapes, names, invariances, errors, parts."""

import numpy as np
import pytest

from sklearn_mls import GlobalShapeFeatures, SegmentArray, SegmentFeatures

# every part but the local descriptors switched off
NO_GLOBAL_PART = dict(
    shape=False,
    surface_k=0,
    height_quantiles=False,
    height_bins=0,
    n_slices=0,
    occupancy=False,
)


@pytest.fixture(scope="module")
def objects():
    # small synthetic objects (a car-like box side, a pole, a crown on a
    # trunk), a few hundred points each: fast even for radius descriptors
    rng = np.random.default_rng(0)
    car = rng.uniform([0, 0, 0], [4.2, 0.1, 1.5], size=(300, 3))
    car[:150, 1] = rng.uniform(0, 1.8, 150)
    car[:150, 2] = 1.5
    pole = np.c_[rng.normal(0, 0.05, (200, 2)), rng.uniform(0, 6, 200)]
    crown = rng.normal(size=(300, 3)) * [1.2, 1.0, 0.9] + [0, 0, 4]
    trunk = np.c_[rng.normal(0, 0.1, (60, 2)), rng.uniform(0, 3, 60)]
    tree = np.vstack([crown, trunk])
    X = SegmentArray.from_list([car, pole, tree, car[::2] + 3.0])
    return X, np.array(["car", "pole", "tree", "car"])


def _rotate_z(X, angle):
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return X.with_data(X.points[:, :3] @ R.T)


def test_shape_and_names(objects):
    X, _ = objects
    est = SegmentFeatures(
        height_quantiles=True, height_bins=8, n_slices=4, occupancy=True
    ).fit(X)
    F = est.transform(X)
    names = est.get_feature_names_out()
    assert F.shape == (len(X), est.n_features_out_) == (len(X), len(names))
    assert len(set(names)) == len(names)
    assert np.all(np.isfinite(F))
    assert "shape_log_n_points" not in names
    assert (
        "shape_log_n_points"
        in SegmentFeatures(with_count=True).fit(X).get_feature_names_out()
    )
    assert "height_q50" in names and "slice_3_offset" in names
    assert "footprint_area" in names and "height_bin_7" in names


def test_fit_transform_equals_fit_then_transform(objects):
    X, _ = objects
    est = SegmentFeatures(local="fpfh", radii=(0.3,), n_words=4, random_state=0)
    np.testing.assert_allclose(est.fit_transform(X), est.fit(X).transform(X))


def test_shape_part_reuses_global_shape_features(objects):
    X, _ = objects
    shape = GlobalShapeFeatures(with_count=False).fit_transform(X)
    only = SegmentFeatures(surface_k=0)  # the shape part alone
    np.testing.assert_allclose(only.fit_transform(X), shape)
    # the default: the shape part first, then the surface part
    default = SegmentFeatures().fit(X)
    np.testing.assert_allclose(default.transform(X)[:, : shape.shape[1]], shape)
    assert default.get_feature_names_out()[shape.shape[1]] == "surface_nz_bin_0"


@pytest.mark.parametrize(
    "params, width",
    [
        ({"shape": False, "surface_k": 0, "height_quantiles": True}, 5),
        ({"shape": False}, 12),
        (
            {
                "shape": False,
                "surface_k": 0,
                "height_quantiles": False,
                "n_slices": 0,
                "occupancy": False,
                "height_bins": 6,
            },
            6,
        ),
        (
            {
                "shape": False,
                "surface_k": 0,
                "height_quantiles": False,
                "height_bins": 0,
                "occupancy": False,
                "n_slices": 3,
            },
            9,
        ),
        (
            {
                "shape": False,
                "surface_k": 0,
                "height_quantiles": False,
                "height_bins": 0,
                "n_slices": 0,
                "occupancy": True,
            },
            5,
        ),
    ],
)
def test_each_part_on_its_own(objects, params, width):
    X, _ = objects
    F = SegmentFeatures(**params).fit_transform(X)
    assert F.shape == (len(X), width)


def test_local_part_on_its_own(objects):
    X, _ = objects
    est = SegmentFeatures(
        **NO_GLOBAL_PART,
        local="pfh",
        radii=(0.3, 0.6),
        n_words=3,
        random_state=0,
    )
    F = est.fit_transform(X)
    assert F.shape == (len(X), 6)
    assert est.get_feature_names_out()[0] == "pfh_r0.3_word_0"
    # soft word shares of each radius sum to 1
    np.testing.assert_allclose(F[:, :3].sum(axis=1), 1.0)
    assert len(est.local_extractors_) == 2


def test_order_rotation_translation_invariance(objects):
    X, _ = objects
    est = SegmentFeatures(
        height_quantiles=True, height_bins=8, n_slices=4, occupancy=True
    ).fit(X)
    F = est.transform(X)
    rng = np.random.default_rng(1)
    shuffled = SegmentArray.from_list([s[rng.permutation(len(s))] for s in X])
    np.testing.assert_allclose(est.transform(shuffled), F, rtol=1e-6, atol=1e-9)
    moved = X.with_data(X.points[:, :3] + [105.3, -42.1, 3.7])
    np.testing.assert_allclose(est.transform(moved), F, rtol=1e-6, atol=1e-6)
    for angle in (0.3, np.pi / 2, 2.0):
        Fr = est.transform(_rotate_z(X, angle))
        names = est.get_feature_names_out()
        occ = np.isin(
            names, ["footprint_area", "volume", "footprint_fill", "volume_fill"]
        )
        # exact up to round-off, except occupied-cell counts: points on a
        # cell boundary may fall on either side after a rotation
        np.testing.assert_allclose(Fr[:, ~occ], F[:, ~occ], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(Fr[:, occ], F[:, occ], rtol=0.05)


def test_surface_part_tells_walls_roofs_and_foliage():
    rng = np.random.default_rng(3)
    wall = np.c_[
        rng.uniform(0, 4, 400), rng.normal(0, 0.005, 400), rng.uniform(0, 2, 400)
    ]
    roof = np.c_[
        rng.uniform(0, 4, 400), rng.uniform(0, 2, 400), rng.normal(1, 0.005, 400)
    ]
    bush = rng.normal(size=(400, 3)) * 0.6
    tiny = np.zeros((2, 3))  # too few points for a neighbourhood: zeros
    est = SegmentFeatures(shape=False, surface_k=10).fit([wall, roof, bush])
    names = list(est.get_feature_names_out())
    F = est.transform([wall, roof, bush, tiny])
    bins = F[:, [names.index(f"surface_nz_bin_{i}") for i in range(5)]]
    np.testing.assert_allclose(bins[:3].sum(axis=1), 1.0)
    assert bins[0, 0] > 0.95 and bins[1, 4] > 0.95  # wall normals level, roof up
    curv = F[:, names.index("surface_curv_q50")]
    assert curv[0] < 0.01 and curv[1] < 0.01 and curv[2] > 0.1
    np.testing.assert_array_equal(F[3], 0.0)


def test_surface_part_of_large_segments_uses_an_even_subsample():
    from sklearn_mls._segment_features import _even_subsample

    rng = np.random.default_rng(4)
    big = rng.normal(size=(5000, 3))
    small = rng.normal(size=(300, 3))
    X = SegmentArray.from_list([big, small])
    sub = _even_subsample(X, 1024)
    lens = np.diff(sub.offsets)
    assert 512 <= lens[0] <= 1024 and lens[1] == 300
    # the same points whatever the input order
    shuffled = SegmentArray.from_list([big[rng.permutation(5000)], small])
    again = _even_subsample(shuffled, 1024)
    key = np.lexsort(sub.points[: lens[0]].T)
    key2 = np.lexsort(again.points[: lens[0]].T)
    np.testing.assert_array_equal(
        sub.points[: lens[0]][key], again.points[: lens[0]][key2]
    )
    est = SegmentFeatures(shape=False, surface_max_points=1024).fit(X)
    np.testing.assert_allclose(est.transform(shuffled), est.transform(X))
    # segments under the cap are described by every point
    full = SegmentFeatures(shape=False, surface_max_points=None).fit(X)
    np.testing.assert_allclose(full.transform(X)[1], est.transform(X)[1])


def test_even_subsample_is_every_mth_point_in_the_principal_frame():
    from sklearn_mls._segment_features import _even_subsample

    rng = np.random.default_rng(5)
    # coarse coordinates: ties and whole duplicate points
    parts = [np.round(rng.normal(size=(n, 3)), 1) for n in (3000, 40, 2049, 700)]
    X = SegmentArray.from_list(parts)
    sub = _even_subsample(X, 700)
    # the rule over all points at once: (u, v, z) order within each segment,
    # u and v along the principal horizontal axes, each pointing to the
    # side its coordinates are skewed to
    off = X.offsets
    ids = np.repeat(np.arange(len(parts)), np.diff(off))
    u, v = np.empty(len(ids)), np.empty(len(ids))
    for i, p in enumerate(parts):
        c = p[:, :2] - p[:, :2].mean(axis=0)
        w, vec = np.linalg.eigh(c.T @ c)
        axes = vec[:, ::-1].T  # major first
        proj = c @ axes.T
        proj *= np.where(np.sum(proj**3, axis=0) < 0, -1.0, 1.0)
        u[off[i] : off[i + 1]], v[off[i] : off[i + 1]] = proj.T
    order = np.lexsort((X.points[:, 2], np.round(v, 9), np.round(u, 9), ids))
    rank = np.arange(len(order)) - off[:-1][ids[order]]
    stride = -(-np.diff(off) // 700)
    keep = np.sort(order[rank % stride[ids[order]] == 0])
    np.testing.assert_array_equal(sub.points, X.points[keep])
    np.testing.assert_array_equal(np.diff(sub.offsets), np.bincount(ids[keep]))
    assert np.diff(sub.offsets).tolist() == [600, 40, 683, 700]


def test_surface_subsample_is_rotation_invariant():
    """A segment larger than ``surface_max_points`` is described by the same
    subsample after a rotation about z (the former (x, y, z)-order stride
    took other points: surface_nz_bin_0 moved by 0.027 at 0.3 rad)."""
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -1, 0], [2, 1, 1.5], (6000, 3))
    face = rng.integers(0, 3, 6000)
    for j, (lo, hi) in enumerate([(-2, 2), (-1, 1), (0, 1.5)]):
        s = face == j
        pts[s, j] = np.where(rng.random(s.sum()) < 0.5, lo, hi)
    pts += rng.normal(0, 0.01, pts.shape)
    est = SegmentFeatures(surface_max_points=2048).fit([pts])
    F = est.transform([pts])
    for angle in (0.3, 2.0):
        rotated = _rotate_z(SegmentArray.from_list([pts]), angle)
        np.testing.assert_allclose(est.transform(rotated), F, atol=1e-9)
        moved = [pts + [5e5, 5e6, 100.0]]
        np.testing.assert_allclose(est.transform(moved), F, atol=1e-6)


def test_occupancy_fills_are_at_most_one():
    """The fills divide by the cells the centred rounding can reach: a dense
    solid cube filled 1.25 of its 'rectangle' before."""
    rng = np.random.default_rng(0)
    est = SegmentFeatures(shape=False, surface_k=0, occupancy=True)
    est.fit([np.zeros((3, 3))])
    names = list(est.get_feature_names_out())
    cubes = [rng.uniform(0, e, (20000, 3)) for e in (0.3, 0.55, 1.0, 2.13)]
    F = est.transform(cubes)
    fills = F[:, [names.index("footprint_fill"), names.index("volume_fill")]]
    assert np.all(fills <= 1.0) and np.all(fills > 0.4)


def test_segment_min_max_equals_the_per_point_reduction():
    from sklearn_mls._shape import _segment_min_max

    rng = np.random.default_rng(6)
    values = np.round(rng.normal(size=50), 1)
    values[[3, 4, 20]] = [0.0, -0.0, -0.0]
    for offsets in ([0, 10, 11, 50], [0, 10, 10, 50]):  # the second: one empty
        offsets = np.array(offsets)
        ids = np.repeat(np.arange(3), np.diff(offsets))
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        np.minimum.at(lo, ids, values)
        np.maximum.at(hi, ids, values)
        got = _segment_min_max(values, ids, offsets)
        assert got[0].tobytes() == lo.tobytes() and got[1].tobytes() == hi.tobytes()


def test_surface_k_must_give_a_neighbourhood(objects):
    X, _ = objects
    with pytest.raises(ValueError, match="surface_k must be 0"):
        SegmentFeatures(surface_k=2).fit(X)


def test_density_robust_occupancy():
    # a 2 m x 1 m x 1 m box surface sampled at two densities: the footprint
    # area does not grow with the number of points, the count does
    rng = np.random.default_rng(0)

    def box(n):
        p = rng.uniform([0, 0, 0], [2, 1, 1], size=(n, 3))
        face = rng.integers(0, 3, n)
        p[np.arange(n), face] = np.where(
            rng.random(n) < 0.5, 0.0, np.array([2, 1, 1])[face]
        )
        return p

    est = SegmentFeatures(with_count=True, occupancy=True).fit([box(500)])
    names = list(est.get_feature_names_out())
    F = est.transform([box(2000), box(20000)])
    area = F[:, names.index("footprint_area")]
    # 2 m2 plus at most one ring of boundary cells (9 x 5 cells of 0.25 m)
    assert 2.0 <= area[0] <= 45 * 0.25**2 and abs(area[1] - area[0]) < 0.2
    assert (
        F[1, names.index("shape_log_n_points")]
        > F[0, names.index("shape_log_n_points")]
    )


def test_height_quantiles_and_profile():
    z = np.linspace(0.0, 4.0, 401)
    pole = np.c_[np.zeros_like(z), np.zeros_like(z), z + 10.0]
    est = SegmentFeatures(height_quantiles=True, height_bins=4).fit([pole])
    names = list(est.get_feature_names_out())
    F = est.transform([pole])[0]
    np.testing.assert_allclose(F[names.index("height_q50")], 2.0)
    np.testing.assert_allclose(F[names.index("height_q90")], 3.6)
    profile = F[[names.index(f"height_bin_{i}") for i in range(4)]]
    np.testing.assert_allclose(profile.sum(), 1.0)
    np.testing.assert_allclose(profile, 0.25, atol=0.01)


def test_deterministic(objects):
    X, _ = objects
    a = SegmentFeatures(local="fpfh", radii=(0.4,), n_words=3, random_state=5)
    b = SegmentFeatures(local="fpfh", radii=(0.4,), n_words=3, random_state=5)
    np.testing.assert_array_equal(a.fit_transform(X), b.fit_transform(X))


def test_tiny_segments_give_finite_features():
    X = [np.zeros((1, 3)), np.array([[0, 0, 0], [1, 0, 1.0]]), np.ones((5, 3))]
    F = SegmentFeatures(
        height_quantiles=True, height_bins=8, n_slices=3, occupancy=True
    ).fit_transform(X)
    assert F.shape[0] == 3 and np.all(np.isfinite(F))


def test_set_output_pandas(objects):
    pd = pytest.importorskip("pandas")
    X, _ = objects
    est = SegmentFeatures().set_output(transform="pandas").fit(X)
    df = est.transform(X)
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(est.get_feature_names_out())


def test_bad_input_names_the_segment():
    good = np.zeros((5, 3))
    bad = np.zeros((5, 3))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"segment 1"):
        SegmentFeatures().fit([good, bad])
    with pytest.raises(ValueError, match=r"segment 1"):
        SegmentFeatures().fit([good, np.zeros((0, 3))])


def test_bad_parameters():
    X = [np.random.default_rng(0).normal(size=(20, 3))]
    with pytest.raises(ValueError, match="every part is switched off"):
        SegmentFeatures(**NO_GLOBAL_PART).fit(X)
    with pytest.raises(ValueError, match="radii"):
        SegmentFeatures(local="fpfh", radii=(0.2, -1.0)).fit(X)
    with pytest.raises(ValueError, match="cell_size"):
        SegmentFeatures(cell_size=0).fit(X)
    with pytest.raises(ValueError, match="n_words"):
        SegmentFeatures(local="fpfh", n_words=500).fit(X)


def test_eigenvalue_features_are_zero_under_three_points():
    """As GlobalShapeFeatures' Notes say: with 1 or 2 points linearity,
    planarity, scattering and verticality are 0 (2 points gave linearity 1
    and verticality 0.707; 1 point verticality 1)."""
    from sklearn_mls import GlobalShapeFeatures

    est = GlobalShapeFeatures().fit([np.zeros((4, 3))])
    names = list(est.get_feature_names_out())
    eig = [
        names.index(n) for n in ("linearity", "planarity", "scattering", "verticality")
    ]
    X = [
        np.zeros((1, 3)),
        np.array([[0, 0, 0], [1, 0, 1.0]]),
        np.array([[0, 0, 0], [0, 0, 1.0], [0.1, 0, 2.0]]),
    ]
    F = est.transform(X)
    np.testing.assert_array_equal(F[:2, eig], 0.0)
    assert F[2, eig[0]] > 0.9 and F[2, eig[3]] > 0.9  # 3 points: a vertical line


def test_a_fit_that_raises_leaves_the_estimator_as_it_was():
    from sklearn.exceptions import NotFittedError

    rng = np.random.default_rng(0)
    segs = [rng.normal(size=(60, 3)) * [0.5, 0.5, 2] for _ in range(4)]
    est = SegmentFeatures(local="fpfh", n_words=10_000)
    with pytest.raises(ValueError, match="n_words=10000"):
        est.fit(segs)
    with pytest.raises(NotFittedError):
        est.transform(segs)
    # a refit that raises keeps the first fit whole: output, count and names agree
    est = SegmentFeatures(local="fpfh", n_words=3, random_state=0).fit(segs)
    before = est.transform(segs)
    est.set_params(n_words=10_000)
    with pytest.raises(ValueError, match="n_words=10000"):
        est.fit(segs)
    after = est.transform(segs)
    np.testing.assert_array_equal(after, before)
    assert after.shape[1] == est.n_features_out_ == len(est.get_feature_names_out())


def test_local_words_are_zero_under_three_points():
    rng = np.random.default_rng(1)
    segs = [rng.normal(size=(80, 3)) for _ in range(3)] + [
        rng.normal(size=(1, 3)),
        rng.normal(size=(2, 3)),
    ]
    for assignment in ("soft", "hard"):
        est = SegmentFeatures(
            **NO_GLOBAL_PART,
            local="fpfh",
            radii=(0.5,),
            n_words=4,
            assignment=assignment,
            random_state=0,
        )
        F = est.fit_transform(segs)
        np.testing.assert_array_equal(F[3:], 0.0)
        np.testing.assert_array_equal(est.transform(segs[3:]), 0.0)
        assert (F[:3].sum(axis=1) > 0).all()
