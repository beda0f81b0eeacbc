"""Conformance checks for estimators whose input is a collection of segments.

scikit-learn's ``check_estimator`` feeds 2-D arrays; estimators that take
segments (:class:`~sklearn_mls.base.SegmentInputMixin`) are checked here
instead. The suite reuses scikit-learn's input-independent API checks
(parameters, cloning, ``__init__`` rules) and mirrors its data checks on
segment input:

- fit returns self; not-fitted error before fit;
- pickling round trip gives the same output; refitting gives the same output;
- ``X``, ``y``, ``sample_weight`` and ``sample_domain`` are not modified;
- same output for ``n_jobs=1`` and ``n_jobs=2``; determinism under
  ``random_state``;
- the same output for a :class:`~sklearn_mls.SegmentArray`, a list of arrays
  and a 1-D object array;
- clear ``ValueError`` for bad segments (empty, non-finite, fewer than three
  columns, fewer points than the stage's minimum), naming the segment index;
- invariance to the order of points within a segment, and to translation for
  stages that centre each segment (segment tags, see
  :class:`~sklearn_mls.base.SegmentInputMixin`).

Examples
--------
>>> from sklearn_mls import GlobalShapeFeatures
>>> from sklearn_mls.utils.estimator_checks import check_segment_estimator
>>> check_segment_estimator(GlobalShapeFeatures())
"""

from __future__ import annotations

import functools
import pickle
import re

import numpy as np
from sklearn import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils import estimator_checks as _skchecks

from .._domain import DomainAwareMixin
from .._segments import RaggedArray, SegmentArray
from ..base import SegmentInputMixin

__all__ = [
    "check_segment_estimator",
    "make_check_segments",
    "parametrize_with_segment_checks",
    "yield_segment_checks",
]

_OUTPUT_METHODS = (
    "predict",
    "predict_proba",
    "predict_log_proba",
    "decision_function",
    "transform",
    "score_samples",
)

# scikit-learn's checks that need no data (they inspect parameters and init)
_SKLEARN_API_CHECKS = (
    "check_estimator_cloneable",
    "check_estimator_repr",
    "check_no_attributes_set_in_init",
    "check_parameters_default_constructible",
    "check_get_params_invariance",
    "check_set_params",
    "check_do_not_raise_errors_in_init_or_set_params",
    "check_mixin_order",
    "check_valid_tag_types",
)


# --------------------------------------------------------------------- data
def make_check_segments(n_per_class=6, random_state=0):
    """Small labelled segments for the checks: poles, boxes and blobs.

    Each class is a different shape (thin vertical cylinder, box surface,
    ellipsoid) with 60-120 points, random size and a random horizontal
    position, so classifiers can learn it and translation tests are
    meaningful. Returns ``(SegmentArray, y)`` with string labels.
    """
    rng = np.random.default_rng(random_state)
    segs, labels = [], []
    for _ in range(n_per_class):
        for label in ("pole", "box", "blob"):
            m = int(rng.integers(60, 121))
            if label == "pole":
                h = rng.uniform(2.5, 4.0)
                t = rng.uniform(0, 2 * np.pi, m)
                r = rng.uniform(0.05, 0.12)
                p = np.c_[r * np.cos(t), r * np.sin(t), rng.uniform(0, h, m)]
            elif label == "box":
                size = rng.uniform([2.0, 1.2, 1.0], [3.0, 1.8, 1.6])
                p = rng.uniform(0, 1, (m, 3)) * size
                face = rng.integers(0, 3, m)
                p[np.arange(m), face] = np.where(rng.random(m) < 0.5, 0, size[face])
                p -= [size[0] / 2, size[1] / 2, 0]
            else:
                d = rng.normal(size=(m, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                p = d * rng.uniform([0.8, 0.8, 0.5], [1.4, 1.4, 0.9]) + [0, 0, 1.0]
            p += rng.normal(scale=0.01, size=p.shape)
            p[:, :2] += rng.uniform(-2, 2, 2)
            segs.append(p)
            labels.append(label)
    return SegmentArray.from_list(segs), np.asarray(labels)


# ------------------------------------------------------------------ helpers
def _fit_args(estimator, X, y):
    kwargs = {}
    if isinstance(estimator, DomainAwareMixin):
        sd = np.where(np.arange(len(y)) % 2 == 0, 1, -1)
        kwargs["sample_domain"] = sd
    return (X, y), kwargs


def _fit(estimator, X, y, **extra):
    args, kwargs = _fit_args(estimator, X, y)
    kwargs.update(extra)
    return estimator.fit(*args, **kwargs)


def _methods(estimator):
    return [m for m in _OUTPUT_METHODS if hasattr(estimator, m)]


def _outputs(estimator, X):
    return {m: getattr(estimator, m)(X) for m in _methods(estimator)}


def _as_comparable(a):
    if isinstance(a, RaggedArray):
        return a
    if hasattr(a, "toarray") and not isinstance(a, np.ndarray):
        return np.asarray(a.toarray())
    return np.asarray(a)


def _assert_same(a, b, rtol, what):
    a, b = _as_comparable(a), _as_comparable(b)
    if isinstance(a, RaggedArray) or isinstance(b, RaggedArray):
        assert type(a) is type(b), f"{what}: output types differ"
        np.testing.assert_array_equal(a.offsets, b.offsets, err_msg=f"{what}: offsets")
        a, b = a.data, b.data
    assert a.shape == b.shape, f"{what}: shapes differ {a.shape} != {b.shape}"
    if a.dtype.kind in "fc":
        scale = float(np.nanmax(np.abs(a))) if a.size else 1.0
        np.testing.assert_allclose(
            a, b, rtol=rtol, atol=rtol * max(scale, 1.0), err_msg=what
        )
    else:
        np.testing.assert_array_equal(a, b, err_msg=what)


def _assert_outputs_same(out1, out2, rtol, what):
    for m in out1:
        _assert_same(out1[m], out2[m], rtol, f"{what}: {m}")


def _rtol(estimator):
    return float(getattr(estimator, "_segment_rtol", 1e-7))


def _seeded(estimator):
    est = clone(estimator)
    if "random_state" in est.get_params():
        est.set_params(random_state=0)
    return est


# ------------------------------------------------------------------- checks
def check_segment_fit_returns_self(name, estimator_orig):
    X, y = make_check_segments()
    est = _seeded(estimator_orig)
    assert _fit(est, X, y) is est, f"{name}.fit must return self"


def check_segment_not_fitted(name, estimator_orig):
    X, _ = make_check_segments()
    est = clone(estimator_orig)
    for m in _methods(est):
        try:
            getattr(est, m)(X)
        except NotFittedError:
            continue
        except (AttributeError, ValueError) as exc:
            if not isinstance(exc, NotFittedError):
                raise AssertionError(
                    f"{name}.{m} before fit raised {type(exc).__name__}, "
                    "expected NotFittedError"
                ) from exc
        raise AssertionError(f"{name}.{m} before fit did not raise NotFittedError")


def check_segment_pickle(name, estimator_orig):
    X, y = make_check_segments()
    est = _fit(_seeded(estimator_orig), X, y)
    before = _outputs(est, X)
    est2 = pickle.loads(pickle.dumps(est))
    _assert_outputs_same(before, _outputs(est2, X), _rtol(est), f"{name} pickled")


def check_segment_fit_idempotent(name, estimator_orig):
    X, y = make_check_segments()
    est = _fit(_seeded(estimator_orig), X, y)
    first = _outputs(est, X)
    _fit(est, X, y)
    _assert_outputs_same(first, _outputs(est, X), _rtol(est), f"{name} refit")


def check_segment_random_state(name, estimator_orig):
    if "random_state" not in estimator_orig.get_params():
        return
    X, y = make_check_segments()
    a = _fit(_seeded(estimator_orig), X, y)
    b = _fit(_seeded(estimator_orig), X, y)
    _assert_outputs_same(_outputs(a, X), _outputs(b, X), _rtol(a), f"{name} seeded")


def check_segment_n_jobs(name, estimator_orig):
    if "n_jobs" not in estimator_orig.get_params():
        return
    X, y = make_check_segments()
    a = _fit(_seeded(estimator_orig).set_params(n_jobs=1), X, y)
    b = _fit(_seeded(estimator_orig).set_params(n_jobs=2), X, y)
    _assert_outputs_same(_outputs(a, X), _outputs(b, X), _rtol(a), f"{name} n_jobs")


def check_segment_no_mutation(name, estimator_orig):
    X, y = make_check_segments()
    pts, off = X.points.copy(), X.offsets.copy()
    y_copy = y.copy()
    est = _seeded(estimator_orig)
    args, kwargs = _fit_args(est, X, y)
    kw_copy = {k: np.array(v, copy=True) for k, v in kwargs.items()}
    as_list = X.to_list()
    list_copy = [s.copy() for s in as_list]
    est.fit(*args, **kwargs)
    _outputs(est, X)
    _outputs(est, as_list)
    np.testing.assert_array_equal(X.points, pts, err_msg=f"{name} modified X")
    np.testing.assert_array_equal(X.offsets, off, err_msg=f"{name} modified X")
    np.testing.assert_array_equal(y, y_copy, err_msg=f"{name} modified y")
    for k, v in kwargs.items():
        np.testing.assert_array_equal(v, kw_copy[k], err_msg=f"{name} modified {k}")
    for s, c in zip(as_list, list_copy):
        np.testing.assert_array_equal(s, c, err_msg=f"{name} modified a list segment")


def check_segment_input_types(name, estimator_orig):
    X, y = make_check_segments()
    est = _fit(_seeded(estimator_orig), X, y)
    ref = _outputs(est, X)
    as_obj = np.empty(len(X), dtype=object)
    for i, s in enumerate(X):
        as_obj[i] = s
    for kind, Xk in (
        ("list", X.to_list()),
        ("tuple", tuple(X)),
        ("object array", as_obj),
    ):
        _assert_outputs_same(ref, _outputs(est, Xk), _rtol(est), f"{name} {kind} input")


def _bad_inputs(estimator):
    X, _ = make_check_segments()
    segs = X.to_list()
    cases = []
    empty = list(segs)
    empty[3] = np.empty((0, 3))
    cases.append(("empty", 3, empty))
    nan = [s.copy() for s in segs]
    nan[2][5, 1] = np.nan
    cases.append(("non-finite", 2, nan))
    inf = [s.copy() for s in segs]
    inf[4][0, 2] = np.inf
    cases.append(("non-finite", 4, inf))
    cases.append(("two columns", 0, [s[:, :2] for s in segs]))
    min_pts = int(getattr(estimator, "_segment_min_points", 1))
    if getattr(estimator, "_segment_below_min", "raise") == "raise" and min_pts > 1:
        few = list(segs)
        few[5] = segs[5][: min_pts - 1]
        cases.append(("too few points", 5, few))
    if getattr(estimator, "_input_kind", "points") == "ragged":
        # descriptor sets: empty sets and any width are valid input
        cases = [c for c in cases if c[0] == "non-finite"]
    return cases


def _assert_clear_error(name, what, idx, func):
    try:
        func()
    except ValueError as exc:
        msg = str(exc)
        if "segment" not in msg or not re.search(rf"\b{idx}\b", msg):
            raise AssertionError(
                f"{name}: error for a {what} segment must name 'segment {idx}', got: "
                f"{msg!r}"
            ) from exc
        if "X" not in msg:
            raise AssertionError(
                f"{name}: error for a {what} segment must name the argument X, "
                f"got: {msg!r}"
            ) from exc
        return
    raise AssertionError(f"{name} accepted a {what} segment without a ValueError")


def check_segment_bad_input(name, estimator_orig):
    X, y = make_check_segments()
    fitted = _fit(_seeded(estimator_orig), X, y)
    for what, idx, bad in _bad_inputs(estimator_orig):
        est = _seeded(estimator_orig)
        _assert_clear_error(name, what, idx, lambda est=est, bad=bad: _fit(est, bad, y))
        for m in _methods(fitted):
            _assert_clear_error(
                name, what, idx, lambda m=m, bad=bad: getattr(fitted, m)(bad)
            )


def _within_order(X, rng):
    """A random permutation of the points that keeps each in its segment."""
    keys = rng.random(X.n_points) + X.segment_ids()
    return np.argsort(keys, kind="stable")


def _sorted_rows(output):
    """Each segment's rows of a ragged output in lexicographic order."""
    data, off = np.asarray(output.data), output.offsets
    order = np.concatenate(
        [a + np.lexsort(data[a:b].T[::-1]) for a, b in zip(off[:-1], off[1:])]
        or [np.zeros(0, dtype=np.int64)]
    )
    return RaggedArray(data[order], off, output.columns)


def check_segment_order_invariance(name, estimator_orig):
    """Same output for points permuted within their segments; for an
    estimator whose output rows follow the input points
    (``_segment_rows_follow_points``), the same multiset of rows per
    segment."""
    if not getattr(estimator_orig, "_segment_order_invariant", True):
        return
    X, y = make_check_segments()
    est = _fit(_seeded(estimator_orig), X, y)
    order = _within_order(X, np.random.default_rng(1))
    Xp = SegmentArray(X.points[order], X.offsets, X.columns)
    got, expected = _outputs(est, Xp), _outputs(est, X)
    if getattr(estimator_orig, "_segment_rows_follow_points", False):
        got = {m: _sorted_rows(v) for m, v in got.items()}
        expected = {m: _sorted_rows(v) for m, v in expected.items()}
    _assert_outputs_same(expected, got, _rtol(est), f"{name} point order")


def check_segment_translation_invariance(name, estimator_orig):
    if not getattr(estimator_orig, "_segment_translation_invariant", False):
        return
    X, y = make_check_segments()
    est = _fit(_seeded(estimator_orig), X, y)
    rng = np.random.default_rng(2)
    shift = rng.uniform(-50, 50, (len(X), 3))
    pts = X.points.copy()
    pts[:, :3] += shift[X.segment_ids()]
    Xt = SegmentArray(pts, X.offsets, X.columns)
    _assert_outputs_same(
        _outputs(est, X), _outputs(est, Xt), _rtol(est), f"{name} translation"
    )


_SEGMENT_CHECKS = (
    check_segment_fit_returns_self,
    check_segment_not_fitted,
    check_segment_pickle,
    check_segment_fit_idempotent,
    check_segment_random_state,
    check_segment_n_jobs,
    check_segment_no_mutation,
    check_segment_input_types,
    check_segment_bad_input,
    check_segment_order_invariance,
    check_segment_translation_invariance,
)


def yield_segment_checks(estimator):
    """Yield ``check(estimator)`` callables: scikit-learn's API checks, then ours."""
    name = type(estimator).__name__
    for check_name in _SKLEARN_API_CHECKS:
        check = getattr(_skchecks, check_name, None)
        if check is not None:
            yield functools.partial(check, name)
    for check in _SEGMENT_CHECKS:
        yield functools.partial(check, name)


def _check_name(check):
    func = check.func if isinstance(check, functools.partial) else check
    return func.__name__


def check_segment_estimator(estimator):
    """Run the whole segment conformance suite on ``estimator``.

    Parameters
    ----------
    estimator : estimator instance
        A segment-input estimator (:class:`~sklearn_mls.base.SegmentInputMixin`).

    Raises
    ------
    AssertionError
        From the first failing check, prefixed with its name.
    """
    if not isinstance(estimator, SegmentInputMixin):
        raise TypeError(
            f"{type(estimator).__name__} is not a segment-input estimator; use "
            "sklearn.utils.estimator_checks.check_estimator for 2-D input."
        )
    for check in yield_segment_checks(estimator):
        try:
            check(estimator)
        except AssertionError as exc:
            raise AssertionError(f"{_check_name(check)}: {exc}") from exc


def parametrize_with_segment_checks(estimators):
    """A pytest decorator parametrizing a test over (estimator, check) pairs.

    Like :func:`sklearn.utils.estimator_checks.parametrize_with_checks`.
    """
    import pytest

    pairs, ids = [], []
    for est in estimators:
        for check in yield_segment_checks(est):
            pairs.append((est, check))
            ids.append(f"{type(est).__name__}-{_check_name(check)}")
    return pytest.mark.parametrize("estimator, check", pairs, ids=ids)
