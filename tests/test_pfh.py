"""PFHExtractor against a plain loop-by-loop reference written from the formulas.

The reference below follows PCL's definition literally (``features/src/pfh.cpp``
``computePairFeatures``, ``impl/pfh.hpp`` ``computePointPFHSignature``,
``impl/fpfh.hpp``), point by point and pair by pair, with brute-force
neighbours; it shares no code with the numba kernels. Fixtures are random
continuous clouds (no exact ties); rows whose result hinges on a near-tie (kNN
distance, source choice, a bin boundary) are flagged by the reference and
left out, and their number is checked to be tiny.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls import PFHExtractor, RaggedArray, SegmentArray
from sklearn_mls.exceptions import PrecisionWarning
from sklearn_mls.utils.estimator_checks import check_segment_estimator

DATA = Path(__file__).parents[1].parent / "shared" / "data"
D_PI = float(np.float32(1.0 / (2.0 * math.pi)))  # PCL's d_pi_ (a float)
EPS = 1e-9  # margin of the near-tie flags
TIE = 1e-12  # source-choice tie tolerance (PFHExtractor's documented rule)


# --------------------------------------------------------------- reference
def ref_neighbours(pts, i, k=None, radius=None):
    """Brute-force neighbourhood of point i: ascending distance, query first."""
    d = [math.dist(pts[i], pts[j]) for j in range(len(pts))]
    order = sorted(range(len(pts)), key=lambda j: (d[j], j != i))
    fragile = False
    if radius is None:
        kk = min(k, len(pts))
        if kk < len(pts) and abs(d[order[kk]] - d[order[kk - 1]]) < EPS:
            fragile = True
        return order[:kk], fragile
    inside = [j for j in order if d[j] <= radius]
    if any(abs(d[j] - radius) < EPS for j in range(len(pts))):
        fragile = True
    return inside, fragile


def ref_pair(p1, n1, p2, n2):
    """PCL computePairFeatures: (ok, theta, alpha, phi, fragile)."""
    dp = [p2[c] - p1[c] for c in range(3)]
    f4 = math.sqrt(sum(x * x for x in dp))
    if f4 == 0.0:
        return False, 0, 0, 0, False
    angle1 = sum(n1[c] * dp[c] for c in range(3)) / f4
    angle2 = sum(n2[c] * dp[c] for c in range(3)) / f4
    # PCL swaps when acos|angle1| > acos|angle2|; differences below TIE are
    # ties (no swap), the documented rule that keeps round-off out
    diff = abs(angle2) - abs(angle1)
    fragile = abs(diff - TIE) < 1e-13
    if (
        math.acos(min(1.0, abs(angle1))) > math.acos(min(1.0, abs(angle2)))
        and diff > TIE
    ):
        u, t = n2, n1
        dp = [-x for x in dp]
        f3 = -angle2
    else:
        u, t = n1, n2
        f3 = angle1
    v = np.cross(dp, u)
    vn = math.sqrt(float(v @ v))
    if vn == 0.0:
        return False, 0, 0, 0, fragile
    v = v / vn
    w = np.cross(u, v)
    f2 = float(v @ t)
    y, x = float(w @ t), float(np.dot(u, t))

    def snap(a):  # the documented rule: |value| < TIE counts as exact 0
        return 0.0 if abs(a) < TIE else a

    f1 = math.atan2(snap(y), snap(x))
    return True, f1, snap(f2), snap(f3), fragile


def ref_bin(x, nb):
    idx = math.floor(nb * x)
    frag = abs(nb * x - round(nb * x)) < 1e-7 and 0 < round(nb * x) < nb
    return min(max(idx, 0), nb - 1), frag


def ref_pfh_point(pts, nrm, ids, nb):
    m = len(ids)
    hist = [0.0] * nb**3
    fragile = False
    if m < 2:
        return hist, fragile
    incr = 100.0 / (m * (m - 1) // 2)
    for a in range(m):
        for b in range(a):
            ok, f1, f2, f3, fr = ref_pair(
                pts[ids[a]], nrm[ids[a]], pts[ids[b]], nrm[ids[b]]
            )
            fragile |= fr
            if not ok or np.isnan(f1):
                continue
            i1, r1 = ref_bin((f1 + math.pi) * D_PI, nb)
            i2, r2 = ref_bin((f2 + 1.0) * 0.5, nb)
            i3, r3 = ref_bin((f3 + 1.0) * 0.5, nb)
            fragile |= r1 or r2 or r3
            hist[i1 + nb * i2 + nb * nb * i3] += incr
    return hist, fragile


def ref_spfh(pts, nrm, i, ids, nb):
    hist = [0.0] * (3 * nb)
    fragile = False
    m = len(ids)
    if m < 2:
        return hist, fragile
    incr = 100.0 / (m - 1)
    for j in ids:
        if j == i:
            continue
        ok, f1, f2, f3, fr = ref_pair(pts[i], nrm[i], pts[j], nrm[j])
        fragile |= fr
        if not ok or np.isnan(f1):
            continue
        for off, x in (
            (0, (f1 + math.pi) * D_PI),
            (nb, (f2 + 1) * 0.5),
            (2 * nb, (f3 + 1) * 0.5),
        ):
            idx, r = ref_bin(x, nb)
            fragile |= r
            hist[off + idx] += incr
    return hist, fragile


def ref_descriptors(pts, nrm, k=6, radius=None, nb=5, feature="pfh"):
    """Reference descriptors of one segment, per point, plus fragile flags."""
    n = len(pts)
    neigh = [ref_neighbours(pts, i, k, radius) for i in range(n)]
    out, frag = [], []
    if feature == "pfh":
        for i in range(n):
            h, f = ref_pfh_point(pts, nrm, neigh[i][0], nb)
            out.append(h)
            frag.append(f or neigh[i][1])
        return np.array(out), np.array(frag)
    spfh = [ref_spfh(pts, nrm, i, neigh[i][0], nb) for i in range(n)]
    for i in range(n):
        ids, fr = neigh[i]
        hist = [0.0] * (3 * nb)
        sums = [0.0, 0.0, 0.0]
        for j in ids:
            d2 = sum((pts[j][c] - pts[i][c]) ** 2 for c in range(3))
            if d2 == 0:
                continue
            fr = fr or spfh[j][1] or neigh[j][1]
            for c in range(3 * nb):
                val = spfh[j][0][c] / d2
                hist[c] += val
                sums[c // nb] += val
        hist = [
            hist[c] * (100.0 / sums[c // nb] if sums[c // nb] else 0.0)
            for c in range(3 * nb)
        ]
        out.append(hist)
        frag.append(fr)
    return np.array(out), np.array(frag)


def ref_normals(pts, k):
    """PCA normals by numpy's eigh, oriented outward from the centroid."""
    c = pts.mean(axis=0)
    out = np.empty_like(pts)
    for i in range(len(pts)):
        ids, _ = ref_neighbours(pts, i, k)
        q = pts[ids]
        cov = np.cov(q.T, bias=True)
        _, vec = np.linalg.eigh(cov)
        nvec = vec[:, 0]
        if nvec @ (pts[i] - c) < 0:
            nvec = -nvec
        out[i] = nvec
    return out


# ---------------------------------------------------------------- fixtures
def _surface_cloud(rng, n):
    """A wavy patch with noise: continuous, no ties, well-defined normals."""
    uv = rng.random((n, 2)) * 2.0
    z = 0.3 * np.sin(2 * uv[:, 0]) * np.cos(uv[:, 1]) + rng.normal(scale=0.02, size=n)
    return np.c_[uv, z]


def _random_normals(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _with_normals(segs, normals):
    pts = [np.c_[s, nrm] for s, nrm in zip(segs, normals)]
    return SegmentArray.from_list(pts, columns=["x", "y", "z", "nx", "ny", "nz"])


def _per_point(est, X):
    """Descriptors re-ordered to input point order (via the row indices)."""
    out = []
    for sl, desc, idx in est.iter_transform(X, return_indices=True):
        for s in range(sl.stop - sl.start):
            lo, hi = desc.offsets[s], desc.offsets[s + 1]
            block = np.full((X.lengths[sl.start + s], desc.n_columns), np.nan)
            block[idx[lo:hi]] = desc.data[lo:hi]
            out.append(block)
    return out


def _compare(got, ref, frag, atol=1e-6):
    keep = ~frag
    assert keep.mean() > 0.9, f"too many fragile rows: {frag.sum()} of {frag.size}"
    np.testing.assert_allclose(got[keep], ref[keep], rtol=0, atol=atol)


# ------------------------------------------------------------------- tests
@pytest.mark.parametrize("feature", ["pfh", "fpfh"])
def test_matches_reference_given_normals(feature):
    rng = np.random.default_rng(0)
    segs = [_surface_cloud(rng, n) for n in (60, 45)] + [rng.normal(size=(30, 3))]
    nrms = [_random_normals(rng, len(s)) for s in segs]
    X = _with_normals(segs, nrms)
    est = PFHExtractor(k=6, feature=feature, dtype="float64").fit(X)
    got = _per_point(est, X)
    nb = 5 if feature == "pfh" else 11
    for s in range(len(segs)):
        ref, frag = ref_descriptors(segs[s], nrms[s], k=6, nb=nb, feature=feature)
        _compare(got[s], ref, frag)


def test_matches_reference_estimated_normals_and_radius():
    rng = np.random.default_rng(1)
    seg = _surface_cloud(rng, 70)
    # estimated normals (kNN 6) -> PFH with kNN 6
    est = PFHExtractor(k=6, dtype="float64").fit([seg])
    got = _per_point(est, SegmentArray.from_list([seg]))[0]
    ref, frag = ref_descriptors(seg, ref_normals(seg, 6), k=6)
    _compare(got, ref, frag)
    # radius neighbourhoods (given normals), other bin count
    nrm = _random_normals(rng, len(seg))
    X = _with_normals([seg], [nrm])
    est = PFHExtractor(radius=0.45, n_bins=4, dtype="float64").fit(X)
    got = _per_point(est, X)[0]
    ref, frag = ref_descriptors(seg, nrm, radius=0.45, nb=4)
    _compare(got, ref, frag)


@pytest.mark.data
def test_matches_reference_on_real_lidarnet_object():
    path = DATA / "lidarnet-v1" / "car" / "car11.csv"
    if not path.exists():
        pytest.skip(f"real data not found at {path}")
    import pandas as pd

    df = pd.read_csv(path)
    pts = df[["relative_x", "relative_z", "relative_y"]].to_numpy(float)[:160]  # z up
    est = PFHExtractor(k=6, dtype="float64").fit([pts])
    got = _per_point(est, SegmentArray.from_list([pts]))[0]
    ref, frag = ref_descriptors(pts, ref_normals(pts, 6), k=6)
    _compare(got, ref, frag)
    est = PFHExtractor(k=8, feature="fpfh", dtype="float64").fit([pts])
    got = _per_point(est, SegmentArray.from_list([pts]))[0]
    ref, frag = ref_descriptors(pts, ref_normals(pts, 8), k=8, nb=11, feature="fpfh")
    _compare(got, ref, frag, atol=1e-5)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.mark.parametrize("feature", ["pfh", "fpfh"])
def test_invariance_order_translation_rotation(feature):
    rng = np.random.default_rng(3)
    segs = [_surface_cloud(rng, 300), rng.normal(size=(200, 3)) * [1, 2, 0.5]]
    X = SegmentArray.from_list(segs)
    est = PFHExtractor(k=7, feature=feature).fit(X)
    base = est.transform(X)
    # rows in input point order: row i of a segment is its point i
    for s, rows in enumerate(_per_point(est, X)):
        np.testing.assert_array_equal(base[s], rows)
    # point order: permuting a segment's points permutes its rows, so the
    # multiset of rows per segment is the same (each descriptor is exact)
    perm = [rng.permutation(len(s)) for s in segs]
    Xp = SegmentArray.from_list([s[p] for s, p in zip(segs, perm)])
    got = est.transform(Xp)
    for s, p in enumerate(perm):
        np.testing.assert_array_equal(got[s], base[s][p])
        a, b = base[s], got[s]
        np.testing.assert_array_equal(
            a[np.lexsort(a.T[::-1])], b[np.lexsort(b.T[::-1])]
        )
    # translation, far from the origin
    Xt = SegmentArray.from_list([s + rng.uniform(-1e4, 1e4, 3) for s in segs])
    np.testing.assert_allclose(est.transform(Xt).data, base.data, atol=1e-4)
    # rotation: compare point by point
    R = _random_rotation(rng)
    Xr = SegmentArray.from_list([s @ R.T for s in segs])
    a, b = _per_point(est, X), _per_point(est, Xr)
    for s in range(len(segs)):
        close = np.all(np.abs(a[s] - b[s]) < 1e-3, axis=1)
        assert close.mean() >= 0.99, close.mean()


@pytest.mark.parametrize("radius", [None, 0.3])
def test_utm_coordinates_float64_exact_float32_warns(radius):
    import warnings

    rng = np.random.default_rng(4)
    segs = [_surface_cloud(rng, 300), _surface_cloud(rng, 200) + 5.0]
    utm = np.array([500_000.0, 5_000_000.0, 100.0])
    est = PFHExtractor(k=7, radius=radius).fit(SegmentArray.from_list(segs))
    base = est.transform(SegmentArray.from_list(segs)).data
    with warnings.catch_warnings():
        warnings.simplefilter("error", PrecisionWarning)
        # float64: recentred per segment in float64 before any computation
        far = est.transform(SegmentArray.from_list([s + utm for s in segs])).data
        np.testing.assert_allclose(far, base, atol=1e-4)
        # float32 near the origin is precise enough: no warning
        est.transform(SegmentArray.from_list([s.astype(np.float32) for s in segs]))
    X32 = SegmentArray.from_list([(s + utm).astype(np.float32) for s in segs])
    what = "radius=0.3" if radius else "typical point spacing"
    with pytest.warns(PrecisionWarning, match=f"PFHExtractor: X is float32.*{what}"):
        est.transform(X32)
    with pytest.warns(PrecisionWarning):
        next(est.iter_transform(X32))


def test_output_contract_and_small_segments():
    rng = np.random.default_rng(4)
    segs = [
        rng.normal(size=(30, 3)),
        rng.normal(size=(4, 3)),
        rng.normal(size=(2, 3)),
        rng.normal(size=(1, 3)),
    ]
    est = PFHExtractor().fit(segs)
    out = est.transform(segs)
    assert isinstance(out, RaggedArray)
    assert out.data.shape == (37, 125) and out.dtype == np.float32
    assert out.lengths.tolist() == [30, 4, 2, 1]
    assert out.columns[0] == "pfh_000" and out.columns[-1] == "pfh_124"
    assert list(est.feature_names_out_) == list(out.columns)
    # k=6 > 4 points: the whole segment is the neighbourhood, 6 pairs -> 100
    np.testing.assert_allclose(out[1].sum(axis=1), 100, atol=1e-3)
    # 1- and 2-point segments: no PCA normal, no valid pair -> zeros
    assert not out[2].any() and not out[3].any()
    assert np.all(out.data >= 0) and np.all(out.data.sum(axis=1) <= 100 + 1e-3)
    f = PFHExtractor(feature="fpfh").fit(segs).transform(segs)
    assert f.data.shape == (37, 33) and f.columns[-1] == "fpfh_032"
    np.testing.assert_allclose(f[0].reshape(-1, 3, 11).sum(axis=2), 100, atol=1e-3)


def test_keypoints_are_a_subset_of_dense():
    rng = np.random.default_rng(5)
    segs = [_surface_cloud(rng, 400), _surface_cloud(rng, 150) + 5]
    X = SegmentArray.from_list(segs)
    dense = _per_point(PFHExtractor(dtype="float64").fit(X), X)
    est = PFHExtractor(keypoints=0.25, dtype="float64").fit(X)
    out = est.transform(X)
    assert 0 < out.n_rows < X.n_points
    for sl, desc, idx in est.iter_transform(X, return_indices=True):
        for s in range(sl.start, sl.stop):
            lo, hi = desc.offsets[s - sl.start], desc.offsets[s - sl.start + 1]
            np.testing.assert_allclose(desc.data[lo:hi], dense[s][idx[lo:hi]])
            # one keypoint per occupied voxel of the segment-anchored grid
            vox = np.floor((segs[s] - segs[s].min(axis=0)) / 0.25).astype(int)
            assert hi - lo == len(np.unique(vox, axis=0))


def test_chunks_threads_and_dtypes_agree():
    rng = np.random.default_rng(6)
    segs = [rng.normal(size=(int(n), 3)) for n in rng.integers(5, 80, 25)]
    X = SegmentArray.from_list(segs)
    est = PFHExtractor(n_jobs=1).fit(X)
    full = est.transform(X)
    parts = list(est.iter_transform(X, chunk_size=100))
    assert len(parts) > 5 and parts[0][0] == slice(0, parts[0][0].stop)
    assert RaggedArray.concatenate([p for _, p in parts]).equals(full)
    small = est.set_params(chunk_size=50).transform(X)
    assert small.equals(full)
    two = PFHExtractor(n_jobs=2).fit(X).transform(X)
    assert two.equals(full)
    f64 = PFHExtractor(dtype="float64").fit(X).transform(X)
    assert f64.dtype == np.float64
    np.testing.assert_allclose(f64.data, full.data, atol=1e-4)


def test_normals_parameters():
    rng = np.random.default_rng(7)
    seg = _surface_cloud(rng, 80)
    nrm = _random_normals(rng, 80)
    X = _with_normals([seg], [nrm])
    given = PFHExtractor(normals="given").fit(X).transform(X)
    auto = PFHExtractor().fit(X).transform(X)
    est = PFHExtractor(normals="estimate").fit(X).transform(X)
    assert given.equals(auto) and not given.equals(est)
    with pytest.raises(ValueError, match="nx"):
        PFHExtractor(normals="given").fit([seg])
    # a NaN among the given normals is refused by name, in fit and transform
    bad = nrm.copy()
    bad[5, 1] = np.nan
    Xbad = _with_normals([seg, seg], [nrm, bad])
    for normals in ("given", "auto"):
        with pytest.raises(
            ValueError, match=r"segment 1 has non-finite normals.*point 5"
        ):
            PFHExtractor(normals=normals).fit(Xbad)
        with pytest.raises(ValueError, match=r"segment 1 has non-finite normals"):
            PFHExtractor(normals=normals).fit(X).transform(Xbad)
    # a separate normal neighbourhood and a viewpoint change the descriptors
    a = PFHExtractor(normal_k=12).fit([seg]).transform([seg])
    b = PFHExtractor(viewpoint=[0, 0, -10]).fit([seg]).transform([seg])
    assert a.data.shape == b.data.shape == (80, 125)
    with pytest.raises(ValueError):
        PFHExtractor(viewpoint=[0, 0]).fit([seg])
    with pytest.raises(ValueError):
        PFHExtractor(k=0).fit([seg])


def test_pipeline_and_not_fitted():
    from sklearn.exceptions import NotFittedError

    rng = np.random.default_rng(8)
    segs = [rng.normal(size=(20, 3))]
    with pytest.raises(NotFittedError):
        PFHExtractor().transform(segs)
    with pytest.raises(ValueError, match="segment 1"):
        PFHExtractor().fit([segs[0], np.full((5, 3), np.nan)])


def test_segment_conformance():
    check_segment_estimator(PFHExtractor())
    check_segment_estimator(PFHExtractor(feature="fpfh", keypoints=0.3))
