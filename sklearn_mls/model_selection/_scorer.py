"""Scorers that score the labelled target samples only.

A transfer experiment is judged on the target domain. :func:`make_target_scorer`
turns any metric (or scorer) into a scorer that requests ``sample_domain`` for
``score`` at class level, so ``GridSearchCV`` / ``cross_validate`` pass it on
once metadata routing is enabled, and that drops the source samples and the
unlabelled target samples before scoring.
"""

from __future__ import annotations

from functools import partial

import numpy as np
from sklearn.metrics import get_scorer, make_scorer

from .._domain import check_sample_domain, unlabeled_mask
from ..utils._sklearn import (
    _BaseScorer,
    _cached_call,
    _check_method_params,
    _num_samples,
    _raise_for_params,
    _safe_indexing,
)

__all__ = ["make_target_scorer"]


class _TargetScorer(_BaseScorer):
    """Wrap a scorer so that it scores labelled target samples only."""

    __metadata_request__score = {"sample_domain": True}

    def __init__(self, scorer):
        self._scorer = scorer
        if isinstance(scorer, _BaseScorer):
            super().__init__(
                scorer._score_func,
                scorer._sign,
                scorer._kwargs,
                scorer._response_method,
            )
        else:  # a plain callable scorer(estimator, X, y)
            super().__init__(scorer, 1, {}, "predict")

    def __repr__(self):
        return f"make_target_scorer({self._scorer!r})"

    def __call__(self, estimator, X, y_true, *, sample_domain=None, **kwargs):
        """Score ``estimator`` on the labelled target samples of ``(X, y_true)``.

        Parameters
        ----------
        estimator : object
            A fitted estimator.
        X : array-like of shape (n_samples, ...)
            Test samples (any sample container the estimator accepts).
        y_true : array-like of shape (n_samples,)
            True labels.
        sample_domain : array-like of int of shape (n_samples,), default=None
            Positive = source (not scored), negative = target. ``None`` means
            all target (then the unlabelled marker is an ordinary label).
        **kwargs : dict
            Other metadata (e.g. ``sample_weight``), indexed like ``X``; only
            with metadata routing enabled, as for scikit-learn's scorers.

        Returns
        -------
        score : float
        """
        _raise_for_params(kwargs, self, None, allow={"sample_weight"})
        return self._score(
            partial(_cached_call, None),
            estimator,
            X,
            y_true,
            sample_domain=sample_domain,
            **kwargs,
        )

    def _score(self, method_caller, estimator, X, y_true, sample_domain=None, **kw):
        n = _num_samples(X)
        if sample_domain is None:
            keep = None
        else:
            sd = check_sample_domain(sample_domain, n)
            mask = (sd < 0) & ~unlabeled_mask(np.asarray(y_true))
            if not mask.any():
                raise ValueError(
                    "make_target_scorer: no labelled target samples to score "
                    "(sample_domain < 0 and a label other than the unlabelled "
                    "marker)."
                )
            keep = None if mask.all() else np.flatnonzero(mask)
        if keep is not None:
            X_sub = _safe_indexing(X, keep)
            y_sub = _safe_indexing(y_true, keep)
            kw = _check_method_params(X, params=kw, indices=keep)
        else:
            X_sub, y_sub = X, y_true

        if not isinstance(self._scorer, _BaseScorer):
            return self._scorer(estimator, X_sub, y_sub, **kw)
        if keep is None:
            return self._scorer._score(method_caller, estimator, X_sub, y_sub, **kw)

        # predict on all of X and select, so that a multimetric cache (keyed
        # by response method) holds full-length responses for every scorer
        def caller(est, response_method, _X, **params):
            return _safe_indexing(
                method_caller(est, response_method, X, **params), keep
            )

        return self._scorer._score(caller, estimator, X_sub, y_sub, **kw)


def make_target_scorer(
    score_func, *, response_method="predict", greater_is_better=True, **kwargs
):
    """Make a scorer that scores labelled target samples only.

    The scorer requests ``sample_domain`` for ``score`` (class level), so with
    metadata routing enabled ``GridSearchCV(..., scoring=scorer)`` and
    ``cross_validate`` route it; it drops source samples
    (``sample_domain > 0``) and, when ``sample_domain`` is given, target
    samples labelled with the unlabelled marker (``-1`` /
    ``"__unlabeled__"``) before computing the metric. Without
    ``sample_domain`` every sample is scored.

    Parameters
    ----------
    score_func : callable, str or scorer
        A metric ``score_func(y_true, y_pred, **kwargs)`` (as for
        :func:`sklearn.metrics.make_scorer`), the name of a scikit-learn
        scorer (``"f1_macro"``), or a scorer ``scorer(estimator, X, y)``
        (told apart by its first parameter, ``estimator`` / ``clf`` /
        ``model`` against ``y_true``, or else by its three required
        positional parameters against a metric's two).
    response_method : str or list of str, default="predict"
        Estimator method giving the metric's input (metrics only).
    greater_is_better : bool, default=True
        ``False`` for a loss (metrics only; the score is negated).
    **kwargs
        Passed to ``score_func`` (metrics only), e.g. ``average="macro"``.

    Returns
    -------
    scorer : callable
        ``scorer(estimator, X, y, sample_domain=None)``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.dummy import DummyClassifier
    >>> from sklearn.metrics import f1_score
    >>> from sklearn_mls.model_selection import make_target_scorer
    >>> X, y = np.zeros((6, 1)), np.array([0, 0, 0, 1, 1, 1])
    >>> clf = DummyClassifier(strategy="constant", constant=1).fit(X, y)
    >>> scorer = make_target_scorer(f1_score, average="macro")
    >>> float(scorer(clf, X, y, sample_domain=[1, 1, 1, -1, -1, -1]))
    1.0
    >>> round(float(scorer(clf, X, y)), 3)  # all samples are target
    0.333
    """
    if isinstance(score_func, str):
        if kwargs:
            raise TypeError("make_target_scorer: kwargs need a metric, not a name.")
        scorer = get_scorer(score_func)
    elif isinstance(score_func, _BaseScorer) or (
        callable(score_func) and _is_scorer_callable(score_func)
    ):
        if kwargs:
            raise TypeError("make_target_scorer: kwargs need a metric, not a scorer.")
        scorer = score_func
    elif callable(score_func):
        scorer = make_scorer(
            score_func,
            response_method=response_method,
            greater_is_better=greater_is_better,
            **kwargs,
        )
    else:
        raise TypeError(
            "score_func must be a metric, a scorer name or a scorer, got "
            f"{score_func!r}."
        )
    return _TargetScorer(scorer)


def _is_scorer_callable(func):
    """Whether ``func`` is a scorer ``(estimator, X, y)`` rather than a metric
    ``(y_true, y_pred)``: by its first parameter's name where it is a known
    one, else by its count of required positional parameters (3 or more)."""
    import inspect

    try:
        params = list(inspect.signature(func).parameters.values())
    except (TypeError, ValueError):
        return False
    if not params:
        return False
    if params[0].name in {"estimator", "clf", "model"}:
        return True
    if params[0].name in {"y_true", "y", "labels_true", "y_test"}:
        return False
    positional = (params[0].POSITIONAL_ONLY, params[0].POSITIONAL_OR_KEYWORD)
    required = [p for p in params if p.kind in positional and p.default is p.empty]
    return len(required) >= 3
