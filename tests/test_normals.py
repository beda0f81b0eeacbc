"""estimate_normals: PCA normals against numpy's eigh, orientation, segments."""

import math

import numpy as np
import pytest

from sklearn_mls import SegmentArray, estimate_normals


def _wavy(rng, n, noise=0.01):
    uv = rng.random((n, 2)) * 3
    z = 0.4 * np.sin(uv[:, 0]) * np.cos(1.3 * uv[:, 1]) + rng.normal(
        scale=noise, size=n
    )
    return np.c_[uv, z]


def _ref(pts, k=None, radius=None):
    """Brute-force neighbourhood + numpy eigh; returns unsigned normals, curvature."""
    n = len(pts)
    out = np.empty((n, 3))
    curv = np.empty(n)
    for i in range(n):
        d = np.array([math.dist(pts[i], pts[j]) for j in range(n)])
        ids = (
            np.argsort(d, kind="stable")[:k]
            if radius is None
            else np.flatnonzero(d <= radius)
        )
        cov = np.cov(pts[ids].T, bias=True)
        w, v = np.linalg.eigh(cov)
        out[i] = v[:, 0]
        curv[i] = w[0] / w.sum()
    return out, curv


def test_matches_eigh_reference_knn_and_radius():
    rng = np.random.default_rng(0)
    pts = _wavy(rng, 150)
    nrm, curv = estimate_normals([pts], k=10, return_curvature=True)
    ref, rcurv = _ref(pts, k=10)
    np.testing.assert_allclose(np.abs(np.sum(nrm * ref, axis=1)), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(curv, rcurv, atol=1e-10)
    # outward: n . (p - centroid) >= 0
    assert np.all(np.sum(nrm * (pts - pts.mean(axis=0)), axis=1) >= 0)
    nrm_r = estimate_normals([pts], radius=0.5, orient="up")
    ref_r, _ = _ref(pts, radius=0.5)
    np.testing.assert_allclose(np.abs(np.sum(nrm_r * ref_r, axis=1)), 1.0, atol=1e-9)
    assert np.all(nrm_r[:, 2] >= 0)


def test_plane_sphere_and_viewpoint_orientation():
    rng = np.random.default_rng(1)
    plane = np.c_[rng.random((80, 2)) * 5, np.full(80, 2.0)]
    np.testing.assert_allclose(
        estimate_normals([plane], k=8, orient="up"), [[0, 0, 1]] * 80, atol=1e-12
    )
    down = estimate_normals([plane], k=8, viewpoint=[0, 0, -5])
    np.testing.assert_allclose(down, [[0, 0, -1]] * 80, atol=1e-12)
    d = rng.normal(size=(400, 3))
    sphere = d / np.linalg.norm(d, axis=1, keepdims=True) * 3 + [10, -4, 2]
    n = estimate_normals([sphere], k=12)  # outward from the centroid
    radial = (sphere - [10, -4, 2]) / 3
    assert np.min(np.sum(n * radial, axis=1)) > 0.95
    inward = estimate_normals([sphere], k=12, viewpoint=[10, -4, 2])
    assert np.max(np.sum(inward * radial, axis=1)) < -0.95
    # a viewpoint per segment
    two = estimate_normals(
        [plane, plane + 10], k=8, viewpoint=[[0, 0, 10], [0, 0, -10]]
    )
    assert np.all(two[:80, 2] > 0.99) and np.all(two[80:, 2] < -0.99)


def test_neighbourhoods_stay_within_segments():
    rng = np.random.default_rng(2)
    a = _wavy(rng, 120)
    b = a[:, [1, 0, 2]] + rng.normal(
        scale=0.05, size=a.shape
    )  # same place, other shape
    both = estimate_normals([a, b], k=8)
    np.testing.assert_allclose(both[:120], estimate_normals([a], k=8), atol=1e-12)
    np.testing.assert_allclose(both[120:], estimate_normals([b], k=8), atol=1e-12)
    # chunks of segments give the same
    many = [_wavy(rng, int(m)) for m in rng.integers(5, 60, 30)]
    full = estimate_normals(many, k=6)
    np.testing.assert_allclose(
        estimate_normals(many, k=6, chunk_size=70), full, atol=1e-12
    )
    np.testing.assert_array_equal(
        estimate_normals(many, k=6, n_jobs=1), estimate_normals(many, k=6, n_jobs=2)
    )


def test_invariance_order_and_rotation():
    rng = np.random.default_rng(3)
    pts = _wavy(rng, 200)
    n = estimate_normals([pts], k=9)
    perm = rng.permutation(200)
    np.testing.assert_allclose(estimate_normals([pts[perm]], k=9), n[perm], atol=1e-10)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = estimate_normals([pts @ q.T + 100.0], k=9)
    np.testing.assert_allclose(rot, n @ q.T, atol=1e-8)


@pytest.mark.parametrize("orient", ["outward", "up"])
def test_flat_segments_get_one_normal_side_wherever_they_stand(orient):
    # an exactly planar wall (and a 3-point segment): every neighbourhood is
    # level with the centroid, so the outward product is round-off; the
    # normals still agree, and a translation keeps them (a turn about z may
    # not: a flat wall has no side to turn with)
    rng = np.random.default_rng(0)
    u, h = rng.uniform(0, 4, 200), rng.uniform(0, 3, 200)
    a = np.pi / 6
    wall = np.column_stack([u * np.cos(a), u * np.sin(a), h])
    tri = rng.normal(size=(3, 3))
    for pts in (wall, tri):
        n = estimate_normals([pts], k=10, orient=orient)
        assert np.allclose(n, n[0], atol=1e-8)
        moved = estimate_normals([pts + [1e4, -3e3, 50]], k=10, orient=orient)
        np.testing.assert_allclose(moved, n, atol=1e-6)


def test_small_segments_columns_and_errors():
    rng = np.random.default_rng(4)
    segs = [
        rng.normal(size=(1, 3)),
        rng.normal(size=(2, 3)),
        rng.normal(size=(3, 3)),
        _wavy(rng, 20),
    ]
    n = estimate_normals(segs, k=5)
    assert np.isnan(n[:3]).all()
    assert np.isfinite(n[3:]).all()  # 3 points: their plane
    p = segs[2]
    normal = np.cross(p[1] - p[0], p[2] - p[0])
    assert abs(abs(n[3] @ normal) / np.linalg.norm(normal) - 1) < 1e-10
    X = SegmentArray.from_list(
        [np.c_[s, np.ones((len(s), 1))] for s in segs[3:]],
        columns=["x", "y", "z", "intensity"],
    )
    out = estimate_normals(X, k=5, as_columns=True)
    assert out.columns == ("x", "y", "z", "intensity", "nx", "ny", "nz")
    np.testing.assert_allclose(out.points[:, 4:], estimate_normals(X, k=5))
    again = estimate_normals(out, k=5, as_columns=True)  # replaces, does not duplicate
    assert again.columns == out.columns
    with pytest.raises(ValueError, match="k must"):
        estimate_normals(segs, k=0)
    with pytest.raises(ValueError, match="viewpoint"):
        estimate_normals(segs, viewpoint=[[0, 0, 0]])
    with pytest.raises(ValueError, match="orient"):
        estimate_normals(segs, orient="sideways")
    with pytest.raises(ValueError, match="segment 1"):
        estimate_normals([segs[3], np.empty((0, 3))])


def test_grid_knn_matches_kdtree():
    """The grid kNN (default) finds the same neighbour distances as cKDTree."""
    from sklearn_mls._normals import _SortedBlock

    rng = np.random.default_rng(5)
    segs = [
        rng.normal(size=(m, 3)) * rng.uniform(0.1, 10, 3) for m in (1, 2, 5, 7, 300)
    ]
    segs.append(np.zeros((9, 3)))  # all identical
    segs.append(np.r_[_wavy(rng, 400), [[50.0, 50, 50], [-40, 3, 0]]])  # far outliers
    segs.append(np.r_[rng.normal(size=(200, 3)), rng.normal(size=(200, 3)) * 0.01 + 30])
    X = SegmentArray.from_list(segs)
    for k in (1, 6, 13):
        b = _SortedBlock(X.points, X.offsets, workers=1)
        b.layout(None)
        grid = b.search(k=k)[0].reshape(-1, k)
        tree = b.search(k=k, method="kdtree")[0].reshape(-1, k)

        def dist(nb, b=b):
            ok = nb < b.n
            d = np.linalg.norm(b.xyz[np.where(ok, nb, 0)] - b.xyz[:, None], axis=2)
            return np.where(ok, d, -1.0)

        np.testing.assert_allclose(dist(grid), dist(tree), atol=1e-12)
        seg_of = np.repeat(np.arange(len(segs)), X.lengths)
        ok = grid < b.n
        assert np.all(
            seg_of[np.where(ok, grid, 0)][ok]
            == np.broadcast_to(seg_of[:, None], grid.shape)[ok]
        )
        assert np.all(grid[:, 0][X.lengths[seg_of] > 0] >= 0)


def test_k_beyond_every_segment_is_the_whole_segment():
    """A k larger than every segment gives the normals of the whole segment
    (the neighbours come from the segment only) without sizing the arrays by
    k: k = 10**9 raised MemoryError for 1.99 TiB on 111 points."""
    rng = np.random.default_rng(0)
    X = SegmentArray.from_list([rng.normal(size=(n, 3)) for n in (40, 7, 111)])
    whole = estimate_normals(X, k=111)
    np.testing.assert_allclose(estimate_normals(X, k=10**9), whole)
    np.testing.assert_allclose(estimate_normals(X, k=500), whole)
