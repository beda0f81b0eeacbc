"""A negative-transfer guard: pick the transfer method by target-only CV.

:class:`DomainAdaptiveClassifier` fits several ways of using (or ignoring) the
source samples and keeps the one that cross-validates best on the labelled
target samples, every source sample staying in every training set. A way
that uses the source replaces one that does not only when a paired test on
the labelled target samples says it is clearly better; the candidates are
ordered from simple to elaborate, and ties go to the simpler.
"""

from __future__ import annotations

import warnings
from numbers import Integral, Real

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, ClassifierMixin, MetaEstimatorMixin, clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import f1_score
from sklearn.pipeline import Pipeline
from sklearn.utils import check_random_state
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, has_fit_parameter, validate_data

from ._domain import (
    DomainAwareMixin,
    TransferLearningWarning,
    check_sample_domain,
    unlabeled_mask,
)
from ._tradaboost import MultiClassTrAdaBoostClassifier
from .model_selection import StratifiedTargetKFold, TargetKFold
from .utils._sklearn import N_JOBS, HasMethods, Interval, StrOptions, _fit_context

__all__ = ["DomainAdaptiveClassifier"]

#: candidate families, simplest first (the tie-break order)
METHODS = (
    "target_only",
    "source_only",
    "pooled",
    "align",
    "coral",
    "tradaboost",
    "self_training",
)
#: the families tried by default: all but ``"source_only"`` (with 1-3
#: labelled target samples per class its cross-validated score is too noisy:
#: on real airborne -> mobile objects it won at one labelled sample per class
#: and scored at source-only level on the unseen objects)
DEFAULT_METHODS = tuple(m for m in METHODS if m != "source_only")


class _TargetScaler(BaseEstimator):
    """Standardise with statistics of one domain (fitted by the caller)."""

    def __init__(self, mean=None, scale=None):
        self.mean = mean
        self.scale = scale

    def fit(self, X, y=None):
        return self

    def transform(self, X):
        return (np.asarray(X, dtype=np.float64) - self.mean) / self.scale

    def __sklearn_is_fitted__(self):
        return self.mean is not None and self.scale is not None


def _scaler(X):
    X = np.asarray(X, dtype=np.float64)
    scale = X.std(axis=0) if len(X) > 1 else np.ones(X.shape[1])
    scale = np.where(scale > 1e-12, scale, 1.0)
    return _TargetScaler(X.mean(axis=0), scale)


def _sqrtm(C, inverse=False):
    vals, vecs = np.linalg.eigh(C)
    vals = np.clip(vals, 1e-12, None) ** (-0.5 if inverse else 0.5)
    return (vecs * vals) @ vecs.T


def _coral(Zs, Zt):
    """Recolour standardised source features with the target's covariance
    (Sun, Feng & Saenko's CORAL, with their ``+ I`` regularisation)."""
    eye = np.eye(Zs.shape[1])
    Cs = np.cov(Zs, rowvar=False) + eye if len(Zs) > 1 else eye
    Ct = np.cov(Zt, rowvar=False) + eye if len(Zt) > 1 else eye
    return Zs @ _sqrtm(np.atleast_2d(Cs), inverse=True) @ _sqrtm(np.atleast_2d(Ct))


class _Data:
    """The parts of one training set: labelled source, labelled and
    unlabelled target (indices into ``X``)."""

    def __init__(self, X, y, src, tgt, unl):
        self.X, self.y = X, y
        self.src, self.tgt, self.unl = src, tgt, unl

    def subset(self, tgt):
        return _Data(self.X, self.y, self.src, tgt, self.unl)


def _weighted_fit(estimator, X, y, w, rng):
    """Fit with sample weights, or on a weighted resample without them."""
    if has_fit_parameter(estimator, "sample_weight"):
        return estimator.fit(X, y, sample_weight=w)
    p = w / w.sum()
    idx = rng.choice(len(p), size=len(p), replace=True, p=p)
    return estimator.fit(X[idx], y[idx])


def _pool_weights(n_src, n_tgt, source_weight):
    """Per-sample weights: source total = ``source_weight`` x target total
    (every sample 1 when there is no labelled target to weigh against)."""
    if source_weight is None or n_src == 0 or n_tgt == 0:
        return np.ones(n_src + n_tgt)
    return np.r_[np.full(n_src, source_weight * n_tgt / n_src), np.ones(n_tgt)]


def _fit_candidate(method, params, base, d, seed):
    """Fit one candidate on ``d``; return an estimator predicting target X."""
    rng = check_random_state(seed)
    X, y = d.X, d.y
    est = clone(base)
    # the seed of every random step, a wrapped classifier's included
    seeds = [k for k in est.get_params() if k.split("__")[-1] == "random_state"]
    est.set_params(**dict.fromkeys(seeds, seed))
    if method == "target_only":
        if not len(d.tgt):
            raise ValueError(
                "DomainAdaptiveClassifier: target_only needs labelled target "
                "samples (sample_domain < 0 with a label); none were given."
            )
        return est.fit(X[d.tgt], y[d.tgt])
    if method == "source_only":
        return est.fit(X[d.src], y[d.src])
    if method == "pooled":
        idx = np.r_[d.src, d.tgt]
        w = _pool_weights(len(d.src), len(d.tgt), params["source_weight"])
        return _weighted_fit(est, X[idx], y[idx], w, rng)
    if method in ("align", "coral"):
        tgt_all = np.r_[d.tgt, d.unl]
        if not len(tgt_all):
            raise ValueError(
                f"DomainAdaptiveClassifier: {method} needs target samples "
                "(sample_domain < 0, labelled or not) to align the source to; "
                "none were given."
            )
        to_t = _scaler(X[tgt_all])
        Zs = _scaler(X[d.src]).transform(X[d.src])
        if method == "coral":
            Zs = _coral(Zs, to_t.transform(X[tgt_all]))
        Z = np.r_[Zs, to_t.transform(X[d.tgt])]
        w = _pool_weights(len(d.src), len(d.tgt), params["source_weight"])
        _weighted_fit(est, Z, np.r_[y[d.src], y[d.tgt]], w, rng)
        return Pipeline([("align", to_t), ("estimator", est)])
    if method == "tradaboost":
        tra = MultiClassTrAdaBoostClassifier(random_state=seed)
        idx = np.r_[d.src, d.tgt]
        sd = np.r_[np.ones(len(d.src), int), -np.ones(len(d.tgt), int)]
        return tra.fit(X[idx], y[idx], sample_domain=sd)
    # self_training: pseudo-label confident unlabelled target samples
    # source-free needs labelled target samples to start from
    src = d.src if params["source_weight"] or not len(d.tgt) else d.src[:0]
    X_lab, y_lab = X[np.r_[src, d.tgt]], y[np.r_[src, d.tgt]]
    w_lab = _pool_weights(len(src), len(d.tgt), params["source_weight"])
    pool = X[d.unl]
    _weighted_fit(est, X_lab, y_lab, w_lab, rng)
    for _ in range(params["max_iter"]):
        if not len(pool):
            break
        proba = est.predict_proba(pool)
        sure = proba.max(axis=1) >= params["threshold"]
        if not sure.any():
            break
        X_lab = np.r_[X_lab, pool[sure]]
        y_lab = np.r_[y_lab, est.classes_[proba[sure].argmax(axis=1)]]
        w_lab = np.r_[w_lab, np.ones(int(sure.sum()))]
        pool = pool[~sure]
        est = clone(est)
        _weighted_fit(est, X_lab, y_lab, w_lab, rng)
    return est


def _source_free(method, params):
    """Whether a candidate learns from the target alone."""
    return method == "target_only" or (
        method == "self_training" and not params["source_weight"]
    )


def _predict_among(model, X, labels):
    """``model``'s predictions restricted to ``labels`` (the labelled target's
    classes): its most probable class among them. A candidate that learnt
    source classes the target labels never use (a finer taxonomy, say van and
    4wd where the target says car) is scored on what the target labels can
    verify, not penalised for naming a class they lack."""
    classes = getattr(model, "classes_", None)
    if labels is None or classes is None or not hasattr(model, "predict_proba"):
        return model.predict(X)
    cols = np.flatnonzero(np.isin(classes, labels))
    if len(cols) in (0, len(classes)):
        return model.predict(X)
    proba = model.predict_proba(X)
    return np.asarray(classes)[cols[proba[:, cols].argmax(axis=1)]]


def _cv_score(method, params, base, d, folds, seed, labels):
    """Macro-F1 of the out-of-fold target predictions, one per repeat; which
    labelled target samples were predicted right (shape ``(n_repeats,
    n_target)``); and the error message of a candidate that cannot be fit
    (``""`` otherwise)."""
    if method == "self_training" and not len(d.unl):
        return None, None, "skipped: no unlabelled target samples"
    scores, correct = [], []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TransferLearningWarning)
            # the source-only model does not see the target: fit it once
            fixed = (
                _fit_candidate(method, params, base, d, seed)
                if method == "source_only"
                else None
            )
            for r, splits in enumerate(folds):
                pred = np.empty(len(d.tgt), dtype=d.y.dtype)
                for i, (train, test) in enumerate(splits):
                    model = fixed
                    if model is None:
                        sub = d.subset(d.tgt[train])
                        model = _fit_candidate(
                            method, params, base, sub, seed + 1000 * r + i
                        )
                    pred[test] = _predict_among(model, d.X[d.tgt[test]], labels)
                scores.append(
                    f1_score(
                        d.y[d.tgt],
                        pred,
                        labels=labels,
                        average="macro",
                        zero_division=0,
                    )
                )
                correct.append(pred == d.y[d.tgt])
    except (ValueError, AttributeError) as e:
        return None, None, f"{type(e).__name__}: {e}"
    return scores, np.array(correct, dtype=bool), ""


class DomainAdaptiveClassifier(
    DomainAwareMixin, ClassifierMixin, MetaEstimatorMixin, BaseEstimator
):
    """Choose how to use the source samples by cross-validation on the target.

    A guard against negative transfer for a few labelled target samples
    (another sensor, another city) and many labelled source samples. Each
    candidate way of learning is cross-validated on the **labelled target
    samples only**, every source sample (and every unlabelled target sample)
    staying in every training set; the best is refit on everything. The
    candidates, simplest first:

    - ``"target_only"``: the base estimator on the labelled target samples;
    - ``"source_only"`` (only when listed in ``methods``): the base
      estimator on the source samples alone, the labelled target samples only
      scoring it;
    - ``"pooled"``: source and target together, the source's total weight
      ``source_weight`` times the target's (one candidate per entry of
      ``source_weights``; ``None`` weights every sample 1);
    - ``"align"``: each domain standardised with its own statistics (the
      target's over labelled and unlabelled target samples), then pooled;
    - ``"coral"``: ``"align"`` and the source features recoloured to the
      target's covariance (CORAL), then pooled;
    - ``"tradaboost"``: :class:`~sklearn_mls.MultiClassTrAdaBoostClassifier`
      with its defaults (its own weak learner);
    - ``"self_training"``: the base estimator pseudo-labels the unlabelled
      target samples it is sure of (``self_training_threshold``) and is refit,
      up to 3 times; once from the target alone and once pooled with the
      smallest positive ``source_weights`` entry. Skipped (score NaN) without
      unlabelled target samples.

    Scores are macro-F1 of the out-of-fold predictions of the labelled target
    samples, per repeat. A handful of labelled samples ranks candidates
    noisily (one sample more or less right moves the score of 15 samples by
    about 0.07), so the best mean does not simply win. A *reference*
    candidate is kept unless another predicts the labelled target samples
    right more often by more than ``min_gain_std_errors`` standard errors
    of the paired per-sample difference (a paired test against the
    reference); among the reference and the candidates that clear it, the
    best mean score wins and, among those within ``tie_tolerance`` of it,
    the simplest. The reference (``reference="auto"``) is self-training
    from the target alone when unlabelled target samples are given, and
    target-only otherwise: the ways of learning that do not use the source.
    When the source has classes the labelled target lacks, the ways that do
    not use the source cannot predict the union of the classes: they are not
    chosen, and plain pooling (``source_weight=None``) is the reference.
    Such a candidate's out-of-fold prediction is then its most probable class
    among the target's classes: a source with a finer taxonomy (``van``,
    ``4wd`` where the target says ``car``) is scored on what the target
    labels can verify.

    Parameters
    ----------
    estimator : classifier, default=None
        The base classifier of every candidate but ``"tradaboost"``; any
        scikit-learn classifier (``predict_proba`` is needed for
        self-training, ``sample_weight`` in ``fit`` is used when available,
        a weighted resample otherwise). ``None`` means
        ``RandomForestClassifier(n_estimators=100)``.
    methods : sequence of str, default=None
        The candidate families to try, among ``"target_only"``,
        ``"source_only"``, ``"pooled"``, ``"align"``, ``"coral"``, ``"tradaboost"``,
        ``"self_training"``; ``None`` means all but ``"source_only"``.
    source_weights : sequence of float or None, default=(0.3, 1.0, None)
        Total source weight relative to the total labelled target weight, one
        ``"pooled"`` candidate each; ``None`` is plain pooling (weight 1 per
        sample). ``"align"`` and ``"coral"`` use 1.0.
    self_training_threshold : float in (0, 1], default=0.8
        Least predicted probability for a pseudo-label.
    cv : int, default=5
        Most folds of the labelled target samples. Fewer when a class has
        fewer samples (stratified folds, at least 2); leave-one-out when
        every target class has a single sample.
    n_repeats : int or "auto", default="auto"
        Repeats of the cross-validation with reshuffled folds; ``"auto"``
        repeats until about 6 fits per candidate (so tiny targets are
        folded several ways); once for leave-one-out.
    tie_tolerance : float, default=0.0
        Candidates within this of the best mean score count as tied; the
        simplest of them (order above) is chosen.
    reference : {"auto", "target_only", "self_training"}, default="auto"
        The candidate the others must clearly beat: ``"target_only"``, or
        ``"self_training"`` without source samples; ``"auto"`` means the
        latter when unlabelled target samples are given, and plain pooling
        (the ways without the source excluded) when the source has classes
        the labelled target lacks. The simplest scored candidate when the
        reference is not among them.
    min_gain_std_errors : float, default=1.5
        A candidate can replace the reference only when its share of
        labelled target samples predicted right (out of fold, averaged over
        repeats) exceeds the reference's by more than this many standard
        errors of the paired per-sample difference. ``0`` turns the test
        off: the best mean score of all candidates wins.
    random_state : int, RandomState instance or None, default=None
        Seeds the folds and every candidate's estimator.
    n_jobs : int, default=None
        Candidates cross-validated in parallel (joblib; ``None`` means 1,
        ``-1`` all cores). The results do not depend on it.
    verbose : int, default=0
        Print each candidate's score.

    Attributes
    ----------
    best_method_ : str
        The chosen family (e.g. ``"pooled"``).
    best_params_ : dict
        The chosen candidate's parameters (e.g. ``{"source_weight": 0.3}``).
    best_score_ : float
        Its mean cross-validated macro-F1.
    best_estimator_ : estimator
        The chosen candidate refit on every sample; it predicts target
        samples (for ``"align"``/``"coral"`` a pipeline whose first step
        standardises them with the target's statistics).
    cv_results_ : dict of arrays
        One entry per candidate: ``"method"``, ``"params"``, ``"complexity"``
        (the tie-break rank), ``"mean_test_score"``, ``"std_test_score"``,
        ``"rank_test_score"``, ``"split<i>_test_score"`` (repeat ``i``) and
        ``"fit_error"`` (the error message of a failed candidate, ``""``
        otherwise), ``"is_reference"``, ``"gain_over_reference"`` and
        ``"gain_std_error"`` (the mean paired gain in share of labelled
        target samples right over the reference, and its standard error) and
        ``"eligible"`` (the reference or clearly better than it: the choice
        is among these). Failed and skipped candidates score NaN.
    classes_ : ndarray
        Every label seen in ``fit``: source and target classes together.
    n_source_samples_, n_target_samples_, n_unlabeled_samples_ : int
        Labelled source, labelled target and unlabelled target samples.
    source_only_classes_ : ndarray
        Source classes no labelled target sample has (with
        ``reference="auto"``, a non-empty set keeps the choice to candidates
        that use the source).
    n_splits_ : int
        Folds per repeat (0 when too few labelled target samples to fold).
    n_features_in_ : int
        Number of features seen during :term:`fit`.

    See Also
    --------
    sklearn_mls.MultiClassTrAdaBoostClassifier : boosting for transfer.
    sklearn_mls.model_selection.StratifiedTargetKFold : the folds used here.

    Notes
    -----
    With fewer than two labelled target samples nothing can be
    cross-validated: the estimator then fits ``"pooled"`` with
    ``source_weight=1.0`` (or target-only without source samples) and warns
    with :class:`~sklearn_mls.TransferLearningWarning`. A target class the
    source lacks is learnt from the target alone, a source class the target
    lacks is kept by the pooled candidates: ``classes_`` and the predictions
    cover the union of the label sets (a held-out target sample of a class
    that is then absent from the training folds counts as an error for
    target-only, as it would be in use).

    References
    ----------
    .. [1] B. Sun, J. Feng, K. Saenko, "Return of frustratingly easy domain
       adaptation", AAAI 2016 (CORAL).
    .. [2] D. Yarowsky, "Unsupervised word sense disambiguation rivaling
       supervised methods", ACL 1995 (self-training).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import DomainAdaptiveClassifier
    >>> rng = np.random.RandomState(0)
    >>> y = np.r_[np.repeat(["car", "pole"], 40), np.repeat(["car", "pole"], 5)]
    >>> X = rng.normal(size=(90, 2)) + (y == "pole")[:, None] * 3
    >>> X[80:] += 0.5  # the target is shifted
    >>> sample_domain = np.r_[np.ones(80, int), -np.ones(10, int)]
    >>> clf = DomainAdaptiveClassifier(methods=["target_only", "pooled"],
    ...                                random_state=0)
    >>> clf.fit(X, y, sample_domain=sample_domain).predict([[3.5, 3.5]])
    array(['pole'], dtype='<U4')
    >>> sorted(clf.cv_results_)[:3]
    ['complexity', 'eligible', 'fit_error']
    """

    _parameter_constraints: dict = {
        "estimator": [HasMethods(["fit", "predict"]), None],
        "methods": ["array-like", None],
        "source_weights": ["array-like"],
        "self_training_threshold": [Interval(Real, 0, 1, closed="right")],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "n_repeats": [Interval(Integral, 1, None, closed="left"), StrOptions({"auto"})],
        "tie_tolerance": [Interval(Real, 0, None, closed="left")],
        "reference": [StrOptions({"auto", "target_only", "self_training"})],
        "min_gain_std_errors": [Interval(Real, 0, None, closed="left")],
        "random_state": ["random_state"],
        "n_jobs": N_JOBS,
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        estimator=None,
        *,
        methods=None,
        source_weights=(0.3, 1.0, None),
        self_training_threshold=0.8,
        cv=5,
        n_repeats="auto",
        tie_tolerance=0.0,
        reference="auto",
        min_gain_std_errors=1.5,
        random_state=None,
        n_jobs=None,
        verbose=0,
    ):
        self.estimator = estimator
        self.methods = methods
        self.source_weights = source_weights
        self.self_training_threshold = self_training_threshold
        self.cv = cv
        self.n_repeats = n_repeats
        self.tie_tolerance = tie_tolerance
        self.reference = reference
        self.min_gain_std_errors = min_gain_std_errors
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose

    # ----------------------------------------------------------- candidates
    def _candidates(self, has_source):
        methods = DEFAULT_METHODS if self.methods is None else tuple(self.methods)
        bad = [m for m in methods if m not in METHODS]
        if bad or not methods:
            raise ValueError(
                f"methods must be a non-empty subset of {list(METHODS)}, got "
                f"{list(methods)!r}."
            )
        weights = list(self.source_weights)
        for w in weights:
            if w is not None and not (isinstance(w, Real) and w > 0):
                raise ValueError(
                    f"source_weights entries must be positive numbers or None, "
                    f"got {w!r}."
                )
        positive = sorted(w for w in weights if w is not None)
        st_weights = [0.0] + positive[:1]
        out = []
        for rank, m in enumerate(METHODS):
            needs_source = m not in ("target_only", "self_training")
            if m not in methods or (needs_source and not has_source):
                continue
            if m == "pooled":
                out += [(m, {"source_weight": w}, rank) for w in weights]
            elif m in ("align", "coral"):
                out.append((m, {"source_weight": 1.0}, rank))
            elif m == "self_training":
                st = {"threshold": self.self_training_threshold, "max_iter": 3}
                out += [
                    (m, {**st, "source_weight": w}, rank)
                    for w in (st_weights if has_source else [0.0])
                ]
            else:
                out.append((m, {}, rank))
        return out

    def _folds(self, y, tgt, seed):
        """Repeated target folds (indices into ``tgt``), or [] if too few."""
        n_t = len(tgt)
        if n_t < 2:
            return 0, []
        counts = np.unique(y[tgt], return_counts=True)[1]
        if counts.max() < 2:
            n_splits, make = n_t, lambda r: TargetKFold(n_t)
        else:
            n_splits = int(min(self.cv, counts.max()))
            make = lambda r: StratifiedTargetKFold(  # noqa: E731
                n_splits, shuffle=True, random_state=seed + r
            )
        repeats = self.n_repeats
        if repeats == "auto":
            repeats = 1 if counts.max() < 2 else max(1, round(6 / n_splits))
        folds = []
        with warnings.catch_warnings():
            # classes with fewer samples than folds: some folds lack them
            warnings.filterwarnings("ignore", "The least populated class")
            for r in range(repeats):
                folds.append(list(make(r).split(np.zeros(n_t), y[tgt])))
        return n_splits, folds

    # ------------------------------------------------------------------ fit
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y, sample_domain=None):
        """Cross-validate every candidate on the target and refit the best.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Features of the samples of all domains.
        y : array-like of shape (n_samples,)
            Class labels (strings or integers); unlabelled target samples
            carry :data:`~sklearn_mls.UNLABELED` / :data:`~sklearn_mls.UNLABELED_STR`.
        sample_domain : array-like of int of shape (n_samples,), default=None
            Positive = source, negative = target; ``None`` means all target.

        Returns
        -------
        self : object
        """
        X, y = validate_data(self, X, y, dtype=np.float64)
        sd = check_sample_domain(sample_domain, len(y))
        unl_mask = (
            unlabeled_mask(y) if sample_domain is not None else np.zeros(len(y), bool)
        )
        bad = np.flatnonzero(unl_mask & (sd > 0))
        if bad.size:
            raise ValueError(
                f"y[{bad[0]}] is the unlabelled marker but sample {bad[0]} is a "
                "source sample; source samples must be labelled."
            )
        src = np.flatnonzero((sd > 0) & ~unl_mask)
        tgt = np.flatnonzero((sd < 0) & ~unl_mask)
        unl = np.flatnonzero(unl_mask)
        if not len(tgt) and not len(src):
            raise ValueError("y holds no labelled sample: nothing to classify.")
        check_classification_targets(y[~unl_mask])
        self.classes_ = np.unique(y[~unl_mask])
        self.n_source_samples_, self.n_target_samples_ = len(src), len(tgt)
        self.n_unlabeled_samples_ = len(unl)
        self.source_only_classes_ = (
            np.setdiff1d(np.unique(y[src]), np.unique(y[tgt]))
            if len(tgt)
            else np.unique(y[src])[:0]
        )
        d = _Data(X, y, src, tgt, unl)
        base = (
            RandomForestClassifier(n_estimators=100)
            if self.estimator is None
            else self.estimator
        )
        seed = int(check_random_state(self.random_state).randint(2**31 - 1 - 10**6))
        cands = self._candidates(has_source=len(src) > 0)
        self.n_splits_, folds = self._folds(y, tgt, seed)
        labels = np.unique(y[tgt]) if len(tgt) else None
        results = self._evaluate(cands, base, d, folds, seed, labels)
        best = self._select(cands, results, folds, has_source=len(src) > 0)
        self.best_method_, self.best_params_ = cands[best][0], dict(cands[best][1])
        self.best_score_ = results["mean_test_score"][best]
        self.cv_results_ = results
        self.best_estimator_ = _fit_candidate(
            self.best_method_, self.best_params_, base, d, seed
        )
        return self

    def _evaluate(self, cands, base, d, folds, seed, labels):
        n_rep = len(folds)
        split = np.full((len(cands), n_rep), np.nan)
        # per candidate, the share of repeats predicting each target sample right
        correct = np.full((len(cands), len(d.tgt)), np.nan)
        errors = [""] * len(cands)
        if folds:
            out = Parallel(n_jobs=self.n_jobs)(
                delayed(_cv_score)(method, params, base, d, folds, seed, labels)
                for method, params, _ in cands
            )
            for c, (scores, right, errors[c]) in enumerate(out):
                if scores is not None:
                    split[c], correct[c] = scores, right.mean(axis=0)
                if self.verbose:
                    print(
                        f"[DomainAdaptiveClassifier] {cands[c][0]} {cands[c][1]}: "
                        f"{np.mean(split[c]):.3f} {errors[c]}"
                    )
        mean = split.mean(axis=1) if n_rep else np.full(len(cands), np.nan)
        std = split.std(axis=1) if n_rep else np.full(len(cands), np.nan)
        order = np.argsort(-np.nan_to_num(mean, nan=-np.inf), kind="stable")
        rank = np.empty(len(cands), dtype=np.int32)
        rank[order] = np.arange(1, len(cands) + 1)
        results = {
            "method": np.array([c[0] for c in cands], dtype=object),
            "params": [dict(c[1]) for c in cands],
            "complexity": np.array([c[2] for c in cands]),
            "mean_test_score": mean,
            "std_test_score": std,
            "rank_test_score": rank,
            "fit_error": np.array(errors, dtype=object),
        }
        for r in range(n_rep):
            results[f"split{r}_test_score"] = split[:, r]
        (
            results["eligible"],
            results["is_reference"],
            results["gain_over_reference"],
            results["gain_std_error"],
        ) = self._eligible(cands, mean, correct)
        return results

    def _union_needed(self):
        """Whether ``reference="auto"`` must keep to candidates that use the
        source: the source has classes the labelled target lacks."""
        return self.reference == "auto" and len(self.source_only_classes_) > 0

    def _reference(self, cands, ok, free):
        """Index of the reference candidate among the scored ones (``ok``);
        ``free`` marks the candidates that do not use the source."""
        want = self.reference
        if self._union_needed():
            for i, (m, p, _) in enumerate(cands):
                if ok[i] and m == "pooled" and p["source_weight"] is None:
                    return i
            usable = np.flatnonzero(ok & ~free)
            return int(usable[0] if len(usable) else np.flatnonzero(ok)[0])
        if want == "auto":
            has_st = any(
                ok[i] and m == "self_training" and not p["source_weight"]
                for i, (m, p, _) in enumerate(cands)
            )
            want = "self_training" if has_st else "target_only"
        for i, (m, p, _) in enumerate(cands):
            if ok[i] and m == want and not p.get("source_weight"):
                return i
        return int(np.flatnonzero(ok)[0])  # the simplest scored candidate

    def _eligible(self, cands, mean, correct):
        """Which candidates may be chosen: the reference, and those predicting
        the labelled target samples right more often than it by more than
        ``min_gain_std_errors`` standard errors of the paired per-sample
        difference (all scored candidates when that is 0). Returns the
        eligibility, the reference mask, the gains and their standard
        errors."""
        ok = ~np.isnan(mean)
        gain, se = np.full(len(mean), np.nan), np.full(len(mean), np.nan)
        is_ref = np.zeros(len(mean), dtype=bool)
        if not ok.any():
            return ok, is_ref, gain, se
        free = np.array([_source_free(m, p) for m, p, _ in cands])
        ref = self._reference(cands, ok, free)
        is_ref[ref] = True
        diff = correct[ok] - correct[ref]  # (n_ok, n_target)
        gain[ok] = diff.mean(axis=1)
        se[ok] = diff.std(axis=1, ddof=1) / np.sqrt(diff.shape[1])
        eligible = ok.copy()
        if self.min_gain_std_errors > 0:
            eligible &= gain > np.maximum(self.min_gain_std_errors * se, 0) + 1e-12
        if self._union_needed():
            eligible &= ~free
        eligible[ref] = True
        return eligible, is_ref, gain, se

    def _select(self, cands, results, folds, has_source):
        mean = results["mean_test_score"]
        if not folds or np.all(np.isnan(mean)):
            fallback = next(
                (
                    i
                    for i, (m, p, _) in enumerate(cands)
                    if (m == "pooled" and p["source_weight"] == 1.0)
                ),
                None,
            )
            if fallback is None:  # no source, or pooled not among the methods
                fallback = next(
                    (i for i, c in enumerate(cands) if c[0] != "self_training"), 0
                )
            warnings.warn(
                f"DomainAdaptiveClassifier: {self.n_target_samples_} labelled "
                "target sample(s) cannot be cross-validated (at least 2 are "
                f"needed); fitting {cands[fallback][0]} "
                f"{cands[fallback][1]} without a comparison.",
                TransferLearningWarning,
                stacklevel=3,
            )
            return fallback
        score = np.where(results["eligible"], mean, -np.inf)
        tied = np.flatnonzero(score >= score.max() - self.tie_tolerance - 1e-12)
        return int(tied[np.argmin(results["complexity"][tied])])

    # -------------------------------------------------------------- predict
    def predict(self, X):
        """Predict classes of target samples with the chosen candidate.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        y : ndarray of shape (n_samples,)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return self.best_estimator_.predict(X)

    def predict_proba(self, X):
        """Class probabilities in the order of ``classes_`` (the union).

        Classes the chosen candidate never saw (e.g. source-only classes for
        target-only) get probability 0.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        p : ndarray of shape (n_samples, n_classes)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        p = self.best_estimator_.predict_proba(X)
        out = np.zeros((len(X), len(self.classes_)))
        out[:, np.searchsorted(self.classes_, self.best_estimator_.classes_)] = p
        return out

    def _rule_step(self):
        """The refit candidate's open-set step (raises AttributeError when it
        has none, so that ``predict_with_rule`` is then absent)."""
        best = self.best_estimator_
        last = best.steps[-1][1] if isinstance(best, Pipeline) else best
        if not hasattr(last, "predict_with_rule"):
            raise AttributeError(
                f"the chosen {self.best_method_!r} model has no open-set rules"
            )
        return last

    @available_if(_rule_step)
    def predict_with_rule(self, X):
        """Labels, probability and deciding rule of the refit candidate.

        Available when the base ``estimator`` is an
        :class:`~sklearn_mls.OpenSetClassifier` (and the chosen candidate is
        not ``"tradaboost"``, which uses its own learner): see
        :meth:`~sklearn_mls.OpenSetClassifier.predict_with_rule`.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        labels, probability, rule : ndarray of shape (n_samples,)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        best = self.best_estimator_
        if isinstance(best, Pipeline):
            X = best[:-1].transform(X)
        return self._rule_step().predict_with_rule(X)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        return tags
