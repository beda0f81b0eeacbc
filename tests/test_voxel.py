"""Tests of VoxelGridTransformer and its lazy / sparse containers."""

import pickle

import numpy as np
import pytest

from sklearn_mls import SegmentArray, VoxelGridTransformer
from sklearn_mls._voxel import (
    LazyVoxelGrids,
    SparseVoxelGrids,
    VoxelGridSpec,
    rotation_angles,
)
from sklearn_mls._voxel_kernels import voxelize_numpy_loop, voxelize_numpy_vectorized


def _random_segments(n=12, seed=0, d=3):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        m = int(rng.integers(5, 300))
        p = rng.normal(size=(m, d)) * rng.uniform(0.2, 1.0, size=d)
        p[:, :3] += rng.uniform(-50, 50, size=3)
        out.append(p)
    return out


def _occupied(grid):
    return sorted(map(tuple, np.argwhere(grid[0] > 0).tolist()))


@pytest.mark.parametrize(
    "centering, expected",
    [
        # bottom: bbox centre in x, y (0.5, 0.25), lowest z in layer 0
        ("bottom", [(5, 6, 0), (10, 9, 10)]),
        # centroid and bbox centre coincide for two points: (0.5, 0.25, 1.05)
        ("centroid", [(5, 6, 2), (10, 9, 13)]),
        ("bbox", [(5, 6, 2), (10, 9, 13)]),
    ],
)
def test_known_point_lands_in_known_voxel(centering, expected):
    seg = [np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 2.1]])]
    grids = VoxelGridTransformer(16, 0.2, centering=centering).fit_transform(seg)
    assert grids.shape == (1, 1, 16, 16, 16) and grids.dtype == np.uint8
    assert _occupied(grids[0]) == expected
    assert grids.sum() == 2


def test_out_of_grid_drop_or_clip():
    seg = [np.array([[0.0, 0.0, 0.0], [0.05, 0.05, 100.0]])]
    dropped = VoxelGridTransformer(8, 0.2).fit_transform(seg)
    # bbox centre x, y = 0.025: (0 - 0.025) / 0.2 + 4 = 3.875 -> voxel 3
    assert _occupied(dropped[0]) == [(3, 3, 0)]
    clipped = VoxelGridTransformer(8, 0.2, out_of_grid="clip").fit_transform(seg)
    assert _occupied(clipped[0]) == [(3, 3, 0), (4, 4, 7)]


def test_matches_numpy_peers():
    seg = SegmentArray.from_list(_random_segments(30))
    grids = VoxelGridTransformer(16, 0.15).fit_transform(seg)
    loop = voxelize_numpy_loop(seg.points, seg.offsets, 16, 0.15)
    vec = voxelize_numpy_vectorized(seg.points, seg.offsets, 16, 0.15)
    np.testing.assert_array_equal(grids, loop)
    np.testing.assert_array_equal(grids, vec)


@pytest.mark.parametrize("centering", ["bottom", "centroid", "bbox"])
@pytest.mark.parametrize("resolution", [0.1, "fit"])
def test_quarter_turn_permutes_grid_exactly(centering, resolution):
    segs = _random_segments(10, seed=1)
    vt = VoxelGridTransformer(12, resolution, centering=centering, n_rotations=4).fit(
        segs
    )
    lazy = vt.transform(segs)
    assert isinstance(lazy, LazyVoxelGrids) and lazy.n_rotations == 4
    idx = np.arange(len(segs))
    g0 = lazy.batch(idx, 0)
    assert g0.sum() > 0
    for k in (1, 2, 3):
        # rotating the points by k * 90 degrees about z = rot90 of (x, y) axes
        np.testing.assert_array_equal(lazy.batch(idx, k), np.rot90(g0, k, axes=(2, 3)))
    # 18 rotations as in the thesis: index 9 is a half turn
    half = VoxelGridSpec(12, resolution, centering, n_rotations=18)
    np.testing.assert_array_equal(
        half.voxelize(lazy.segments, idx, 9), np.rot90(g0, 2, axes=(2, 3))
    )


def test_rotation_angles():
    np.testing.assert_allclose(rotation_angles(4), [0, np.pi / 2, np.pi, 1.5 * np.pi])
    assert (
        len(VoxelGridTransformer(n_rotations=18).fit(_random_segments(2)).angles_) == 18
    )


def test_rotation_is_exact_not_grid_resampled():
    # a 45 degree turn of a bar along x puts it on the diagonal
    bar = np.column_stack([np.linspace(-1, 1, 201), np.zeros(201), np.zeros(201)])
    lazy = VoxelGridTransformer(16, 0.2, centering="bbox", n_rotations=8).fit_transform(
        [bar]
    )
    diag = lazy.batch([0], 1)[0, 0, :, :, 8]
    ii, jj = np.nonzero(diag)
    assert np.all(np.abs(ii - jj) <= 1) and len(ii) >= 7


def test_density_and_fit_resolution():
    p = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [1.0, 0.1, 0.2]])
    d = VoxelGridTransformer(
        8, 0.2, occupancy="density", dtype="float32"
    ).fit_transform([p])
    assert d.max() == 1.0
    np.testing.assert_allclose(sorted(d[d > 0]), [1 / 3, 1.0])
    f = VoxelGridTransformer(8, "fit", centering="bbox").fit_transform([p])
    ii = np.nonzero(f[0, 0].sum(axis=(1, 2)))[0]
    assert ii.min() == 0 and ii.max() == 7  # the longest edge spans the grid


def test_free_space_rays():
    # one point, sensor 10 m away along -x: voxels on the ray are free (< 0)
    p = np.array([[0.0, 0.0, 0.0, -10.0, 0.0, 0.0]])
    vt = VoxelGridTransformer(
        16,
        0.2,
        centering="bbox",
        occupancy="free_space",
        sensor_position_columns=[3, 4, 5],
        dtype="float32",
    )
    g = vt.fit_transform([p])[0, 0]
    np.testing.assert_allclose(g[8, 8, 8], 1 / 3)  # 1 hit, prior Beta(1, 1)
    np.testing.assert_allclose(g[:8, 8, 8], -1 / 3)  # 1 pass each
    assert np.count_nonzero(g) == 9
    named = SegmentArray(p, [0, 1], columns=["x", "y", "z", "sx", "sy", "sz"])
    vt2 = vt.set_params(sensor_position_columns=["sx", "sy", "sz"])
    np.testing.assert_array_equal(vt2.fit_transform(named)[0, 0], g)


def test_free_space_needs_sensor_columns():
    with pytest.raises(ValueError, match="sensor_position_columns"):
        VoxelGridTransformer(occupancy="free_space", dtype="float32").fit(
            _random_segments(2)
        )
    with pytest.raises(ValueError, match="'sx'"):
        VoxelGridTransformer(
            occupancy="free_space",
            sensor_position_columns=["sx", "y", "z"],
            dtype="float32",
        ).fit(_random_segments(2))


def test_free_space_refuses_non_finite_sensor_positions():
    good = np.array([[0.0, 0.0, 0.0, -10.0, 0.0, 0.0], [0.1, 0, 0, -10, 0, 0]])
    bad = good.copy()
    bad[1, 3] = np.nan
    vt = VoxelGridTransformer(
        16,
        0.2,
        occupancy="free_space",
        sensor_position_columns=[3, 4, 5],
        dtype="float32",
    )
    with pytest.raises(ValueError, match=r"segment 1 has non-finite sensor.*point 1"):
        vt.fit([good, bad])
    vt.fit([good])
    with pytest.raises(ValueError, match=r"segment 0 has non-finite sensor"):
        vt.transform([bad])
    with pytest.raises(ValueError, match=r"segment 0 has non-finite sensor"):
        vt.voxelize([bad])


def test_half_precision_points_give_the_float64_grids():
    segs = SegmentArray.from_list(_random_segments(3, seed=4))
    half = segs.astype(np.float16)  # a SegmentArray keeps its type
    same = half.astype(np.float64)  # what check_segments makes of it
    vt = VoxelGridTransformer(8, "fit")
    np.testing.assert_array_equal(
        vt.fit(half).transform(half), vt.fit(same).transform(same)
    )


def test_rotations_need_lazy_output():
    with pytest.raises(ValueError, match="lazy"):
        VoxelGridTransformer(n_rotations=3, output="dense").fit(_random_segments(2))


def test_sparse_output_equals_dense():
    segs = _random_segments(20, seed=3)
    dense = VoxelGridTransformer(10, 0.3).fit_transform(segs)
    sp = VoxelGridTransformer(10, 0.3, output="sparse").fit_transform(segs)
    assert isinstance(sp, SparseVoxelGrids)
    assert sp.shape == dense.shape and sp.nnz == np.count_nonzero(dense)
    np.testing.assert_array_equal(sp.toarray(), dense)
    np.testing.assert_array_equal(np.asarray(sp), dense)
    np.testing.assert_array_equal(sp[[4, 1, 1]].toarray(), dense[[4, 1, 1]])
    np.testing.assert_array_equal(sp[2], dense[2])
    np.testing.assert_array_equal(sp[5:9].toarray(), dense[5:9])
    np.testing.assert_array_equal(SparseVoxelGrids.from_dense(dense).toarray(), dense)
    sp2 = pickle.loads(pickle.dumps(sp))
    np.testing.assert_array_equal(sp2.toarray(), dense)


def test_lazy_container_indexing_and_pickle():
    segs = _random_segments(9, seed=4)
    lazy = VoxelGridTransformer(8, 0.3, n_rotations=6).fit_transform(segs)
    dense = VoxelGridTransformer(8, 0.3).fit_transform(segs)
    assert lazy.shape == (9, 1, 8, 8, 8) and len(lazy) == 9
    np.testing.assert_array_equal(lazy.toarray(), dense)
    mask = np.arange(9) % 2 == 0
    np.testing.assert_array_equal(lazy[mask].toarray(), dense[mask])
    np.testing.assert_array_equal(lazy[[3, 0]].toarray(), dense[[3, 0]])
    np.testing.assert_array_equal(lazy[-1], dense[-1])
    back = pickle.loads(pickle.dumps(lazy))
    np.testing.assert_array_equal(
        back.batch([1, 2], [2, 5]), lazy.batch([1, 2], [2, 5])
    )
    with pytest.raises(IndexError):
        lazy[9]


def test_lazy_output_holds_points_not_grids():
    segs = SegmentArray.from_list(_random_segments(50, seed=5))
    lazy = VoxelGridTransformer(32, 0.2, n_rotations=18).fit_transform(segs)
    size = len(pickle.dumps(lazy))
    # 50 x 18 grids of 32^3 float32 would be 118 MB; the container is the points
    assert size < 2 * segs.points.nbytes + 10_000


def test_invariances_and_input_untouched():
    segs = _random_segments(6, seed=6)
    before = [s.copy() for s in segs]
    vt = VoxelGridTransformer(12, 0.2, centering="centroid").fit(segs)
    g = vt.transform(segs)
    shifted = [s + [1000.0, -2000.0, 30.0] for s in segs]
    np.testing.assert_array_equal(vt.transform(shifted), g)
    rng = np.random.default_rng(0)
    shuffled = [s[rng.permutation(len(s))] for s in segs]
    np.testing.assert_array_equal(vt.transform(shuffled), g)
    for a, b in zip(segs, before):
        np.testing.assert_array_equal(a, b)


def test_n_jobs_and_float32_points():
    segs = _random_segments(15, seed=7)
    g1 = VoxelGridTransformer(12, 0.2, n_jobs=1).fit_transform(segs)
    g2 = VoxelGridTransformer(12, 0.2, n_jobs=2).fit_transform(segs)
    np.testing.assert_array_equal(g1, g2)
    # float32 points: same grids up to float32 round-off at voxel borders
    g32 = VoxelGridTransformer(12, 0.2).fit_transform(
        [s.astype(np.float32) for s in segs]
    )
    assert np.mean(g32 != g1) < 1e-3


def test_errors_name_the_segment():
    segs = _random_segments(3)
    segs[1] = segs[1].copy()
    segs[1][0, 2] = np.nan
    with pytest.raises(ValueError, match="segment 1"):
        VoxelGridTransformer().fit_transform(segs)
    vt = VoxelGridTransformer().fit(_random_segments(3, d=4))
    with pytest.raises(ValueError, match="point columns"):
        vt.transform(_random_segments(3))


DATA = __import__("pathlib").Path(__file__).parents[1].parent / "shared" / "data"


@pytest.mark.data
def test_real_lidarnet_objects_voxelise():
    root = DATA / "lidarnet-v1"
    if not root.is_dir():
        pytest.skip(f"real data not found at {root}")
    from sklearn_mls.datasets import load_lidarnet

    X, _ = load_lidarnet(root, classes=["car"], return_X_y=True)  # 64 files
    grids = VoxelGridTransformer(32, 0.2).fit_transform(X)
    occupied = grids.reshape(len(X), -1).sum(1)
    assert np.all(occupied > 0)
    # bottom centring: every object touches layer 0
    assert np.all(grids[:, 0, :, :, 0].reshape(len(X), -1).max(1) == 1)


def test_dtype_uint8_default_and_float32():
    segs = _random_segments(5)
    g8 = VoxelGridTransformer(16, 0.2).fit_transform(segs)
    g32 = VoxelGridTransformer(16, 0.2, dtype="float32").fit_transform(segs)
    assert g8.dtype == np.uint8 and g32.dtype == np.float32
    assert g8.nbytes * 4 == g32.nbytes
    np.testing.assert_array_equal(g8, g32)
    # the containers' batches stay float32 (what the deep loaders take)
    lazy = VoxelGridTransformer(16, 0.2, output="lazy").fit_transform(segs)
    sparse = VoxelGridTransformer(16, 0.2, output="sparse").fit_transform(segs)
    assert lazy.toarray().dtype == np.float32 and sparse.toarray().dtype == np.float32
    np.testing.assert_array_equal(lazy.toarray(), g32)
    np.testing.assert_array_equal(sparse.toarray(), g32)
    with pytest.raises(ValueError, match="dtype='float32'"):
        VoxelGridTransformer(8, 0.2, occupancy="density").fit(segs)


@pytest.mark.parametrize("centering", ["bottom", "bbox", "centroid"])
def test_fit_resolution_keeps_every_point_whatever_the_centre(centering):
    # skewed segments: their centroids sit far from the bounding-box centres
    rng = np.random.default_rng(0)
    segs = [rng.exponential(size=(300, 3)) for _ in range(20)]
    segs.append(np.vstack([np.zeros((9, 3)), [[1.0, 1.0, 1.0]]]))
    kw = dict(grid_size=16, resolution="fit", centering=centering)
    dropped = VoxelGridTransformer(**kw, out_of_grid="drop").fit_transform(segs)
    clipped = VoxelGridTransformer(**kw, out_of_grid="clip").fit_transform(segs)
    np.testing.assert_array_equal(dropped, clipped)  # no point outside the grid
