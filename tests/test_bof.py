"""Tests of BagOfFeaturesEncoder (ragged descriptor sets in, word histograms out)."""

import pickle

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import make_pipeline

import sklearn_mls._bof as bof_module
from sklearn_mls import BagOfFeaturesEncoder, RaggedArray
from sklearn_mls.utils.estimator_checks import _check_name, yield_segment_checks


def _sets(seed=0, sizes=(40, 25, 0, 60, 10, 33), d=5):
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=4.0, size=(4, d))
    out = []
    for n in sizes:
        lab = rng.integers(0, 4, n)
        out.append(centres[lab] + rng.normal(size=(n, d)))
    return out


def _ref_soft(D, words, sigma):
    """Loop-by-loop Gaussian soft assignment, in plain float arithmetic."""
    W = np.zeros((len(D), len(words)))
    for i, x in enumerate(D):
        e = [-np.sum((x - c) ** 2) / (2 * sigma**2) for c in words]
        m = max(e)
        w = [np.exp(v - m) for v in e]
        W[i] = np.asarray(w) / sum(w)
    return W


# ---------------------------------------------------------------- conformance
_SUITE = [
    c
    for c in yield_segment_checks(BagOfFeaturesEncoder(n_words=8))
    # bad-input cases of the point suite (empty segment, two columns) are valid
    # descriptor sets here; the equivalent checks are test_bad_input_* below
    if _check_name(c) != "check_segment_bad_input"
]
_SOFT = {
    "check_segment_pickle",
    "check_segment_fit_idempotent",
    "check_segment_random_state",
    "check_segment_n_jobs",
    "check_segment_order_invariance",
}
_CASES = [("hard", c) for c in _SUITE] + [
    ("soft", c) for c in _SUITE if _check_name(c) in _SOFT
]


@pytest.mark.parametrize(
    "assignment, check", _CASES, ids=[f"{a}-{_check_name(c)}" for a, c in _CASES]
)
def test_segment_suite(check, assignment):
    check(BagOfFeaturesEncoder(n_words=8, assignment=assignment))


def test_bad_input_non_finite_names_segment():
    sets = _sets()
    enc = BagOfFeaturesEncoder(n_words=4, random_state=0).fit(sets)
    bad = [s.copy() for s in sets]
    bad[3][2, 1] = np.nan
    for func in (BagOfFeaturesEncoder(n_words=4).fit, enc.transform):
        with pytest.raises(ValueError, match=r"X: segment 3 has non-finite"):
            func(bad)
    bad = [s.copy() for s in sets]
    bad[4][0, 0] = np.inf
    with pytest.raises(ValueError, match=r"segment 4"):
        enc.transform(bad)


def test_bad_input_other():
    sets = _sets()
    enc = BagOfFeaturesEncoder(n_words=4, random_state=0).fit(sets)
    with pytest.raises(ValueError, match=r"segment 0 has descriptors with 3 features"):
        enc.transform([s[:, :3] for s in sets])
    with pytest.raises(ValueError, match=r"segment 2 must be a 2-D"):
        enc.transform([sets[0], sets[1], np.ones(5)])
    with pytest.raises(ValueError, match="segment 1 has 4 columns"):
        enc.transform([sets[0], sets[1][:, :4]])
    with pytest.raises(TypeError, match="collection of descriptor sets"):
        enc.transform(np.vstack(sets))
    with pytest.raises(ValueError, match="0 segments"):
        enc.transform([])
    with pytest.raises(ValueError, match="at least n_words=50"):
        BagOfFeaturesEncoder(n_words=50).fit([np.ones((10, 2))])
    with pytest.raises(ValueError, match="n_words"):
        BagOfFeaturesEncoder(n_words=0).fit(sets)
    with pytest.raises(ValueError, match="assignment"):
        BagOfFeaturesEncoder(assignment="fuzzy").fit(sets)


# ---------------------------------------------------------------- encoding
def test_hard_matches_reference_counts():
    sets = _sets()
    enc = BagOfFeaturesEncoder(n_words=6, normalize=None, random_state=0).fit(sets)
    H = enc.transform(sets)
    words = enc.vocabulary_
    for i, s in enumerate(sets):
        ref = np.zeros(6)
        for x in s:
            ref[np.argmin(((words - x) ** 2).sum(axis=1))] += 1
        np.testing.assert_array_equal(H[i], ref)
    np.testing.assert_array_equal(H.sum(axis=1), [len(s) for s in sets])


def test_soft_matches_reference_and_sums_to_one_per_descriptor():
    sets = _sets()
    enc = BagOfFeaturesEncoder(
        n_words=6, assignment="soft", normalize=None, random_state=0
    ).fit(sets)
    H = enc.transform(sets)
    for i, s in enumerate(sets):
        ref = _ref_soft(s, enc.vocabulary_, enc.sigma_).sum(axis=0)
        np.testing.assert_allclose(H[i], ref, rtol=1e-10, atol=1e-12)
    # each descriptor's weights sum to 1: a segment's votes sum to its size
    np.testing.assert_allclose(H.sum(axis=1), [len(s) for s in sets], rtol=1e-12)


def test_soft_numerically_stable_far_away():
    sets = _sets()
    enc = BagOfFeaturesEncoder(
        n_words=5, assignment="soft", sigma=1e-3, normalize=None, random_state=0
    ).fit(sets)
    far = [s * 1e6 for s in sets]
    H = enc.transform(far)
    assert np.isfinite(H).all()
    np.testing.assert_allclose(H.sum(axis=1), [len(s) for s in sets])
    # a tiny sigma degenerates to hard assignment
    hard = clone(enc).set_params(assignment="hard").fit(sets).transform(sets)
    np.testing.assert_allclose(enc.transform(sets), hard, atol=1e-9)


def test_auto_sigma_rule():
    sets = _sets()
    enc = BagOfFeaturesEncoder(n_words=6, assignment="soft", random_state=0).fit(sets)
    D = np.vstack(sets)
    d = np.sqrt(((D[:, None, :] - enc.vocabulary_[None]) ** 2).sum(-1)).min(axis=1)
    assert enc.sigma_ == pytest.approx(np.median(d), rel=1e-9)
    assert BagOfFeaturesEncoder(n_words=6, sigma=0.7).fit(sets).sigma_ == 0.7
    # all descriptors identical to words: falls back to the word spacing, then 1
    dup = [np.repeat(np.eye(3), 4, axis=0)]
    enc = BagOfFeaturesEncoder(n_words=3, random_state=0).fit(dup)
    assert enc.sigma_ == pytest.approx(np.sqrt(2) / 2)
    assert BagOfFeaturesEncoder(n_words=1).fit([np.ones((5, 2))]).sigma_ == 1.0


@pytest.mark.parametrize("assignment", ["hard", "soft"])
def test_normalisation_and_empty_sets(assignment):
    sets = _sets()
    kw = dict(n_words=6, assignment=assignment, random_state=0)
    raw = BagOfFeaturesEncoder(normalize=None, **kw).fit(sets).transform(sets)
    l1 = BagOfFeaturesEncoder(normalize="l1", **kw).fit(sets).transform(sets)
    l2 = BagOfFeaturesEncoder(normalize="l2", **kw).fit(sets).transform(sets)
    nonempty = np.array([len(s) > 0 for s in sets])
    np.testing.assert_allclose(l1[nonempty].sum(axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(l2[nonempty], axis=1), 1.0)
    np.testing.assert_allclose(
        l1[nonempty], raw[nonempty] / raw[nonempty].sum(1)[:, None]
    )
    for H in (raw, l1, l2):
        np.testing.assert_array_equal(H[~nonempty], 0.0)
    # a collection of only empty sets encodes to zeros
    enc = BagOfFeaturesEncoder(**kw).fit(sets)
    np.testing.assert_array_equal(enc.transform([np.empty((0, 5))] * 2), 0.0)


@pytest.mark.parametrize("assignment", ["hard", "soft"])
def test_chunked_streaming_equals_one_chunk(monkeypatch, assignment):
    sets = _sets(sizes=(300, 7, 0, 150, 1, 90))
    enc = BagOfFeaturesEncoder(n_words=6, assignment=assignment, random_state=0).fit(
        sets
    )
    one = enc.transform(sets)
    # chunks of 2 rows: segments span many chunks and chunk boundaries
    monkeypatch.setattr(bof_module, "_CHUNK_CELLS", 30)
    many = enc.transform(sets)
    np.testing.assert_allclose(one, many, rtol=1e-12, atol=1e-15)
    many2 = clone(enc).set_params(n_jobs=2).fit(sets).transform(sets)
    np.testing.assert_allclose(one, many2, rtol=1e-12, atol=1e-15)
    # chunks of segments (e.g. PFHExtractor.iter_transform) give the same rows
    R = RaggedArray.from_list(sets)
    parts = np.vstack([enc.transform(R[a : a + 2]) for a in range(0, len(R), 2)])
    np.testing.assert_allclose(one, parts, rtol=1e-12, atol=1e-15)


def test_sampling_cap_and_determinism():
    sets = _sets(sizes=(400, 300, 200))
    enc = BagOfFeaturesEncoder(n_words=5, max_descriptors=250, random_state=3).fit(sets)
    assert enc.n_descriptors_fit_ == 250
    again = BagOfFeaturesEncoder(n_words=5, max_descriptors=250, random_state=3).fit(
        sets
    )
    np.testing.assert_array_equal(enc.vocabulary_, again.vocabulary_)
    assert BagOfFeaturesEncoder(n_words=5).fit(sets).n_descriptors_fit_ == 900


def test_input_types_float32_and_no_mutation():
    sets = _sets()
    copies = [s.copy() for s in sets]
    R = RaggedArray.from_list(sets)
    obj = np.empty(len(sets), dtype=object)
    obj[:] = sets
    enc = BagOfFeaturesEncoder(n_words=6, random_state=0).fit(R)
    ref = enc.transform(R)
    for X in (sets, tuple(sets), obj, R.astype(np.float32)):
        np.testing.assert_allclose(enc.transform(X), ref, atol=1e-6)
    for s, c in zip(sets, copies):
        np.testing.assert_array_equal(s, c)
    assert ref.dtype == np.float64


def test_feature_names_set_output_and_pickle():
    pd = pytest.importorskip("pandas")
    sets = _sets()
    enc = BagOfFeaturesEncoder(n_words=4, random_state=0).fit(sets)
    names = enc.get_feature_names_out()
    assert names.tolist() == ["word_0", "word_1", "word_2", "word_3"]
    ref = enc.transform(sets)
    enc2 = pickle.loads(pickle.dumps(enc))
    np.testing.assert_array_equal(enc2.transform(sets), ref)
    df = enc.set_output(transform="pandas").transform(sets)
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == names.tolist()
    np.testing.assert_array_equal(df.to_numpy(), ref)
    df2 = clone(enc).fit_transform(sets)
    assert isinstance(df2, pd.DataFrame)


def test_in_pipeline_with_cross_validation():
    rng = np.random.default_rng(0)
    sets, y = [], []
    for k in range(30):
        lab = k % 2
        centre = np.zeros(3) if lab == 0 else np.full(3, 3.0)
        sets.append(centre + rng.normal(size=(int(rng.integers(5, 30)), 3)))
        y.append(lab)
    R = RaggedArray.from_list(sets)
    pipe = make_pipeline(
        BagOfFeaturesEncoder(n_words=4, random_state=0), LogisticRegression()
    )
    scores = cross_val_score(pipe, R, np.asarray(y), cv=3)
    assert scores.mean() > 0.9


def test_streamed_encoding_of_pfh_chunks_equals_whole():
    from sklearn_mls import PFHExtractor
    from sklearn_mls.utils.estimator_checks import make_check_segments

    X, _ = make_check_segments(4)
    pfh = PFHExtractor().fit(X)
    enc = BagOfFeaturesEncoder(n_words=6, random_state=0).fit(pfh.transform(X))
    whole = enc.transform(pfh.transform(X))
    chunks = [enc.transform(d) for _, d in pfh.iter_transform(X, chunk_size=500)]
    assert len(chunks) > 1
    np.testing.assert_allclose(np.vstack(chunks), whole, rtol=1e-10, atol=1e-12)
