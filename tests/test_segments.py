"""SegmentArray, RaggedArray and check_segments (DESIGN §2)."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import GridSearchCV, KFold, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.tree import DecisionTreeClassifier

from sklearn_mls import GlobalShapeFeatures, RaggedArray, SegmentArray, check_segments
from sklearn_mls.utils._sklearn import _safe_indexing

lengths_st = st.lists(st.integers(0, 7), min_size=0, max_size=12)


def _make(lengths, d=3, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=(n, d)) for n in lengths]


def _same(seg, blocks):
    assert len(seg) == len(blocks)
    for a, b in zip(seg, blocks):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(lengths=lengths_st, data=st.data())
def test_indexing_round_trips(lengths, data):
    blocks = _make(lengths)
    seg = SegmentArray.from_list(blocks)
    n = len(blocks)
    assert seg.shape == (n,)
    assert seg.lengths.tolist() == lengths
    _same(seg, blocks)
    _same(SegmentArray.from_list(seg.to_list()), blocks)
    if n:
        i = data.draw(st.integers(-n, n - 1))
        np.testing.assert_array_equal(seg[i], blocks[i])
        assert np.shares_memory(seg[i], seg.points) or seg[i].size == 0
    idx = data.draw(st.lists(st.integers(0, max(n - 1, 0)), max_size=8)) if n else []
    _same(seg[np.asarray(idx, dtype=int)], [blocks[j] for j in idx])
    _same(seg[list(idx)], [blocks[j] for j in idx])
    mask = np.asarray(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool)
    _same(seg[mask], [b for b, m in zip(blocks, mask) if m])
    start = data.draw(st.integers(-n - 2, n + 2))
    stop = data.draw(st.integers(-n - 2, n + 2))
    step = data.draw(st.sampled_from([None, 1, 2, -1, 3]))
    _same(seg[start:stop:step], blocks[start:stop:step])
    # scikit-learn's indexing helper
    _same(_safe_indexing(seg, np.asarray(idx, dtype=int)), [blocks[j] for j in idx])


def test_empty_selection_and_errors():
    seg = SegmentArray.from_list(_make([3, 4]))
    empty = seg[np.array([], dtype=int)]
    assert len(empty) == 0 and empty.points.shape == (0, 3)
    assert len(seg[[]]) == 0
    assert len(seg[2:]) == 0
    with pytest.raises(IndexError):
        seg[2]
    with pytest.raises(IndexError):
        seg[[0, 5]]
    with pytest.raises(IndexError):
        seg[np.array([True])]
    with pytest.raises(IndexError):
        seg[np.array([0.5])]


@settings(max_examples=30, deadline=None)
@given(a=lengths_st, b=lengths_st)
def test_concatenate_and_pickle(a, b):
    sa, sb = (
        SegmentArray.from_list(_make(a, seed=1)),
        SegmentArray.from_list(_make(b, seed=2)),
    )
    both = SegmentArray.concatenate([sa, sb])
    _same(both, sa.to_list() + sb.to_list())
    again = pickle.loads(pickle.dumps(both))
    assert again.equals(both) and type(again) is SegmentArray
    assert again.columns == ("x", "y", "z")


def test_columns_and_attributes():
    seg = SegmentArray.from_list(_make([2, 3], d=5))
    assert seg.columns == ("x", "y", "z", "attr3", "attr4")
    named = SegmentArray(seg.points, seg.offsets, columns=["x", "y", "z", "i", "t"])
    assert named[[1]].columns == ("x", "y", "z", "i", "t")
    with pytest.raises(ValueError, match="columns"):
        SegmentArray(seg.points, seg.offsets, columns=["x"])
    with pytest.raises(ValueError, match="offsets"):
        SegmentArray(seg.points, [0, 2])
    with pytest.raises(ValueError, match="same columns"):
        SegmentArray.from_list([np.zeros((2, 3)), np.zeros((2, 4))])
    np.testing.assert_array_equal(seg.segment_ids(), [0, 0, 1, 1, 1])
    assert seg.xyz().shape == (5, 3)
    r = RaggedArray.from_list([np.ones((2, 7)), np.ones((1, 7))])
    assert r.columns[0] == "c0" and r.n_columns == 7 and len(r[[0]]) == 1


def test_integer_input_converted_to_float():
    seg = SegmentArray.from_list([np.arange(9).reshape(3, 3)])
    assert seg.dtype == np.float64
    seg32 = SegmentArray.from_list([np.zeros((3, 3), np.float32)])
    assert seg32.dtype == np.float32


def test_check_segments_keeps_float32_lists_float32():
    """``dtype=None`` keeps float32 for a list of float32 arrays, as it does
    for a float32 SegmentArray; anything else becomes float64."""
    f32 = [np.zeros((3, 3), np.float32), np.ones((2, 3), np.float32)]
    assert check_segments(f32).dtype == np.float32
    assert check_segments(f32 + [np.zeros((2, 3))]).dtype == np.float64
    assert check_segments([np.zeros((3, 3), int)]).dtype == np.float64
    assert check_segments(f32, dtype=np.float64).dtype == np.float64


def test_check_segments_accepts_containers_and_never_copies_needlessly():
    blocks = _make([3, 4])
    seg = SegmentArray.from_list(blocks)
    assert check_segments(seg) is seg
    obj = np.empty(2, dtype=object)
    obj[0], obj[1] = blocks
    for X in (blocks, tuple(blocks), obj):
        _same(check_segments(X), blocks)
    copied = check_segments(seg, copy=True)
    assert not np.shares_memory(copied.points, seg.points)


@pytest.mark.parametrize(
    "segments, index, words",
    [
        ([np.zeros((3, 3)), np.zeros((0, 3))], 1, "empty"),
        ([np.zeros((3, 3)), np.array([[0, np.nan, 0]] * 3)], 1, "non-finite"),
        (
            [np.zeros((3, 3)), np.zeros((3, 3)), np.array([[np.inf, 0, 0]])],
            2,
            "non-finite",
        ),
        ([np.zeros((3, 2))], 0, "columns"),
        ([np.zeros((3, 3)), np.zeros(3)], 1, "2-D"),
    ],
)
def test_check_segments_errors_name_segment(segments, index, words):
    with pytest.raises(ValueError, match=rf"X: segment {index} .*{words}"):
        check_segments(segments)


def test_check_segments_other_errors():
    with pytest.raises(ValueError, match="segment 0 has 2 points.*at least 5"):
        check_segments([np.zeros((2, 3))], min_points=5)
    with pytest.raises(ValueError, match="0 segments"):
        check_segments([])
    with pytest.raises(TypeError, match="collection of segments"):
        check_segments(np.zeros((10, 3)))
    with pytest.raises(TypeError):
        check_segments(3.0)
    # attributes may be NaN; only coordinates must be finite
    check_segments([np.c_[np.zeros((3, 3)), np.full(3, np.nan)]])


class _MeanHeightClassifier(ClassifierMixin, BaseEstimator):
    """Trivial segment classifier: threshold on mean height (for CV tests)."""

    def __init__(self, threshold=1.0):
        self.threshold = threshold

    def fit(self, X, y):
        X = check_segments(X)
        self.classes_ = np.unique(y)
        self.n_seen_ = len(X)
        return self

    def predict(self, X):
        X = check_segments(X)
        z = np.bincount(X.segment_ids(), X.points[:, 2]) / X.lengths
        return np.where(z > self.threshold, self.classes_[-1], self.classes_[0])


def _two_class_segments(n=20):
    rng = np.random.default_rng(0)
    blocks = [rng.normal(size=(5, 3)) + [0, 0, 3 * (i % 2)] for i in range(n)]
    y = np.arange(n) % 2  # 1 = high
    return SegmentArray.from_list(blocks), y


def test_cross_val_score_and_grid_search_index_segments():
    X, y = _two_class_segments()
    scores = cross_val_score(_MeanHeightClassifier(), X, y, cv=KFold(4))
    assert scores.shape == (4,) and scores.min() == 1.0
    gs = GridSearchCV(_MeanHeightClassifier(), {"threshold": [-10.0, 1.5]}, cv=3)
    gs.fit(X, y)
    assert gs.best_params_ == {"threshold": 1.5}
    assert gs.best_estimator_.n_seen_ == len(X)
    pipe = make_pipeline(GlobalShapeFeatures(), DecisionTreeClassifier(random_state=0))
    assert cross_val_score(pipe, X, y, cv=3, n_jobs=2).shape == (3,)


def test_large_collection_has_no_per_segment_objects():
    n = 1_000_000
    offsets = np.arange(n + 1, dtype=np.int64) * 2
    seg = SegmentArray(np.zeros((2 * n, 3), np.float32), offsets)
    sub = seg[np.arange(0, n, 3)]
    assert len(sub) == (n + 2) // 3 and sub.n_points == 2 * len(sub)
    blob = pickle.dumps(seg, protocol=5)
    # one flat buffer: points + offsets, no per-segment overhead
    assert len(blob) < seg.points.nbytes + seg.offsets.nbytes + 10_000
    assert len(seg[n // 2 :]) == n // 2


def test_segment_geometry_matches_per_segment_numpy():
    from sklearn_mls import segment_geometry

    rng = np.random.default_rng(0)
    parts = [rng.normal(size=(n, 4)) * 3 + 100 for n in (1, 5, 40)]
    centroid, size = segment_geometry(SegmentArray.from_list(parts))
    for i, p in enumerate(parts):
        np.testing.assert_allclose(centroid[i], p[:, :3].mean(axis=0))
        np.testing.assert_allclose(size[i], np.ptp(p[:, :3], axis=0))
    assert size[0].tolist() == [0.0, 0.0, 0.0]
    empty = segment_geometry(SegmentArray.from_list([]))
    assert empty[0].shape == (0, 3) and empty[1].shape == (0, 3)
    # an empty segment (last or in the middle) is named, not a crash or NaN
    pts = np.arange(12.0).reshape(4, 3)
    for offsets, i in [([0, 2, 4, 4], 2), ([0, 2, 2, 4], 1)]:
        with pytest.raises(ValueError, match=f"segment {i} is empty"):
            segment_geometry(SegmentArray(pts, offsets))


def test_check_segments_checks_the_cast_values_and_refuses_non_collections():
    import importlib.util

    big = SegmentArray.from_list([np.full((3, 3), 1e39)])
    with pytest.raises(ValueError, match="segment 0 has non-finite"):
        check_segments(big, dtype=np.float32)  # finite in float64 only
    half = SegmentArray.from_list([np.ones((3, 3))]).astype(np.float16)
    assert check_segments(half).dtype == np.float64  # as a list of blocks
    with pytest.raises(TypeError, match="floating dtype"):
        check_segments(half, dtype=int)
    bad = ["abc", b"abc"]
    if importlib.util.find_spec("pandas") is not None:
        import pandas as pd

        bad.append(pd.DataFrame(np.zeros((5, 3)), columns=list("xyz")))
    for X in bad:
        with pytest.raises(TypeError):
            check_segments(X)


def test_containers_share_read_only_offsets_and_keep_float_points():
    seg = SegmentArray.from_list([np.zeros((3, 3)), np.ones((2, 3))])
    out = check_segments(seg, dtype=np.float32)
    with pytest.raises(ValueError, match="read-only"):
        out.offsets[1] = 1
    assert seg.lengths.tolist() == [3, 2]
    mine = np.array([0, 3, 5])
    SegmentArray(np.zeros((5, 3)), mine)
    assert mine.flags.writeable  # the caller's array keeps its flags
    with pytest.raises(TypeError, match="floating point"):
        seg.astype(np.int32)
    with pytest.raises(TypeError, match="string"):
        SegmentArray(np.zeros((5, 3)), [0, 5], columns="xyz")


def test_indexing_and_building_edge_cases():
    seg = SegmentArray.from_list([np.zeros((3, 3)), np.ones((2, 3)), np.ones((1, 3))])
    assert seg[np.array(1)].shape == (2, 3)  # a 0-d integer array is an integer
    with pytest.raises(IndexError, match="1-D"):
        seg[[[0, 1], [1, 0]]]
    with pytest.raises(ValueError, match="segment 2 has 4 columns, segment 1 has 3"):
        RaggedArray.from_list([np.zeros((0, 5)), np.zeros((2, 3)), np.zeros((2, 4))])
    # an empty start of an accumulation decides neither columns nor type
    acc = RaggedArray.from_list([])
    part = RaggedArray.from_list([np.zeros((2, 7), np.float32)])
    both = RaggedArray.concatenate([acc, part])
    assert both.n_columns == 7 and both.dtype == np.float32 and len(both) == 1
    text = RaggedArray(np.array([["a"], ["b"]]), [0, 2])
    assert text.equals(text.copy())
    assert (seg == np.zeros(2)) is False
