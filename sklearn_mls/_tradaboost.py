"""Multiclass TrAdaBoost: boosting for transfer from source to target samples.

The estimator follows the thesis' Algorithm 1: SAMME (multiclass AdaBoost) on
the target samples, with the source samples down-weighted by TrAdaBoost's
weighted-majority factor ``beta`` whenever the current learner misclassifies
them, and a dynamic correction factor that stops the source weights from
collapsing too early. Its code is modelled on scikit-learn's
``sklearn/ensemble/_weight_boosting.py`` (a ``fit`` owning the loop, a
``_boost`` step per round), so that with every sample in the target domain it
*is* scikit-learn's SAMME and gives the same ensemble.
"""

from __future__ import annotations

import warnings
from numbers import Integral, Real

import numpy as np
from scipy.special import softmax
from sklearn.base import ClassifierMixin
from sklearn.ensemble import BaseEnsemble
from sklearn.metrics import accuracy_score
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils import check_random_state
from sklearn.utils.validation import (
    check_is_fitted,
    has_fit_parameter,
    validate_data,
)

from ._domain import (
    DomainAwareMixin,
    TransferLearningWarning,
    check_sample_domain,
    unlabeled_mask,
)
from .utils._sklearn import (
    HasMethods,
    Interval,
    StrOptions,
    _check_sample_weight,
    _fit_context,
    _num_samples,
)

__all__ = ["MultiClassTrAdaBoostClassifier"]


class MultiClassTrAdaBoostClassifier(DomainAwareMixin, ClassifierMixin, BaseEnsemble):
    """Multiclass TrAdaBoost with a dynamic correction factor (SAMME-based).

    Boosting for transfer learning: labelled *source* samples (another sensor,
    another city, a simulator) help a classifier of the *target* samples, of
    which only a few are labelled. Every round fits the base learner on source
    and target samples together with the normalised weights ``p^t`` and then

    - measures its error ``eps_t`` on the **target** samples only (weighted by
      ``p^t``) and gives it the SAMME weight
      ``alpha_t = learning_rate * (ln((1 - eps_t) / eps_t) + ln(K - 1))``;
    - multiplies the weight of each misclassified target sample by
      ``exp(alpha_t)`` (as SAMME does);
    - multiplies the weight of each source sample by ``C_t`` and, when it is
      misclassified, by ``beta = 1 / (1 + sqrt(2 ln m / N))`` (``m`` source
      samples, ``N = n_estimators``): source samples the target concept keeps
      contradicting fade out, the others keep helping.

    The prediction is ``argmax_k sum_t alpha_t [h_t(x) = k]`` over **all**
    rounds (unlike the original binary TrAdaBoost, which votes with the second
    half only; the dynamic correction makes the early rounds usable).

    With ``sample_domain=None`` every sample is target, the source terms
    vanish, and the estimator is scikit-learn's
    :class:`~sklearn.ensemble.AdaBoostClassifier` (SAMME): with the same
    ``estimator``, ``n_estimators``, ``learning_rate`` and ``random_state`` it
    builds the same ensemble and predicts the same.

    Parameters
    ----------
    estimator : object, default=None
        The base classifier. ``None`` means a depth-2
        :class:`~sklearn.tree.DecisionTreeClassifier` (deeper trees fit the
        few target samples at once and lost on real DALES -> LiDARNet
        features; stumps lost on global shape features). A classifier whose
        ``fit`` takes ``sample_weight`` is fit with the weights ``p^t``; any
        other is fit on a weighted resample (drawn with replacement with
        probabilities ``p^t``, ``n_samples`` draws) instead.

    n_estimators : int, default=200
        The number of boosting rounds ``N`` (fewer when boosting stops early).
        It also sets ``beta``. 200 rounds scored at least as well as 50 or 100
        on the real DALES -> LiDARNet benchmark.

    learning_rate : float, default=1.0
        Shrinks ``alpha_t``; as in :class:`~sklearn.ensemble.AdaBoostClassifier`.

    correction : {"binary", "multiclass"} or None, default="binary"
        The dynamic correction factor ``C_t`` applied to the source weights
        each round (Al-Stouhi & Reddy's dynamic TrAdaBoost):

        - ``"binary"``: ``C_t = 2 (1 - eps_t)``;
        - ``"multiclass"``: ``C_t = K (1 - eps_t)``, the factor by which SAMME
          multiplies the total target weight in a round (learning rate 1), so
          that correctly classified source samples keep their share;
        - ``None``: ``C_t = 1``, the original TrAdaBoost (source weights only
          ever shrink, so the source share collapses within a few rounds).

        The default is ``"binary"``, the factor the thesis recommends in
        practice: for ``K > 2`` it is smaller than the exact multiclass factor,
        so the source share drifts down slowly rather than being held
        constant; a source whose labels disagree with the target loses its
        influence, which bounds negative transfer, while a helpful source
        still counts for many rounds. ``"multiclass"`` keeps the source share
        nearly constant (``K (1 - eps_t) > 1`` while the learner beats
        chance); it can help when the source is close to the target, but when
        the source outweighs the target the learners follow the source, the
        target error reaches ``1 - 1/K`` and boosting stops after a few rounds.

    source_weight : float or "balanced", default=1.0
        Initial weight of a source sample relative to a target sample (both
        multiplied by ``sample_weight``). ``1.0`` weights every sample the same,
        as the original TrAdaBoost; ``"balanced"`` gives the source and the
        target the same total initial weight.

    on_chance : {"pooled", "balanced", "stop"}, default="pooled"
        What to do when, with source samples present, a round's learner is no
        better than chance on the target (weighted error ``>= 1 - 1/K``)
        before ``max(2, ceil(n_estimators / 10))`` rounds were kept: the
        ensemble collapses to a learner or two (typically when the source
        outweighs the target and the learners follow the source). Each case
        issues a :class:`~sklearn_mls.TransferLearningWarning` saying what
        happened.

        - ``"pooled"``: fall back to pooled boosting (SAMME over source and
          target samples alike, i.e. scikit-learn's AdaBoost on the pooled
          set), the choice that won on real DALES -> LiDARNet features;
        - ``"balanced"``: first restart with the source and the target given
          the same total weight, then fall back to pooled boosting if that
          collapses too;
        - ``"stop"``: the thesis' Algorithm 1 as written: drop the round and
          stop (``ValueError`` when it is the first round), with the warning.

        A chance round after that many rounds stops boosting, as in SAMME.

        The same number of rounds guards the other early stop: a learner
        that fits the few labelled target samples perfectly (target error 0)
        ends boosting, as in SAMME, yet says little about the rest of the
        target domain. Unless ``on_chance="stop"``, pooled boosting is then
        fit too and kept, with the warning, when its weighted error on the
        labelled target samples is no larger; otherwise the TrAdaBoost
        ensemble stays. On real DALES -> LiDARNet objects with 1 to 10
        labelled target objects per class this is what made TrAdaBoost score
        as well as pooled AdaBoost (``benchmarks/bench_transfer.py``).
        ``fit_strategy_`` records what was fit.

    random_state : int, RandomState instance or None, default=None
        Seeds the base estimator of each round exactly as
        :class:`~sklearn.ensemble.AdaBoostClassifier` does (one integer per
        ``random_state`` parameter of the base estimator, drawn in order), and
        the weighted resampling when the base estimator takes no
        ``sample_weight``.

    Attributes
    ----------
    estimator_ : estimator
        The base estimator the ensemble is grown from.

    estimators_ : list of classifiers
        The fitted base classifiers.

    classes_ : ndarray of shape (n_classes,)
        The class labels (source and target classes together).

    n_classes_ : int
        ``K``, the number of classes.

    estimator_weights_ : ndarray of shape (n_estimators,)
        ``alpha_t`` of each round (0 for rounds not run).

    estimator_errors_ : ndarray of shape (n_estimators,)
        ``eps_t``, the weighted error on the target samples (1 for rounds not
        run).

    source_errors_ : ndarray of shape (n_estimators,)
        The weighted error on the source samples of each round (NaN for rounds
        not run or without source samples).

    correction_factors_ : ndarray of shape (n_estimators,)
        ``C_t`` of each round (NaN for rounds not run).

    source_weight_share_ : ndarray of shape (n_estimators,)
        The share of the total weight ``p^t`` that lies on source samples when
        round ``t`` fits its learner (NaN for rounds not run): the thesis'
        "weight drift".

    target_weight_share_ : ndarray of shape (n_estimators,)
        ``1 - source_weight_share_``.

    beta_ : float
        TrAdaBoost's source factor ``1 / (1 + sqrt(2 ln m / N))``.

    n_source_samples_, n_target_samples_ : int
        Labelled source and target samples used in ``fit``.

    feature_importances_ : ndarray of shape (n_features,)
        ``alpha``-weighted mean of the base estimators' importances.

    fit_strategy_ : {"tradaboost", "tradaboost-balanced", "pooled"}
        What the ensemble is: TrAdaBoost as asked, TrAdaBoost restarted with
        balanced source and target weight, or pooled boosting (see
        ``on_chance``: after a collapse, or after an early stop on a learner
        perfect on the target when pooled boosting fits the target as well).

    n_features_in_ : int
        Number of features seen during :term:`fit`.

    feature_names_in_ : ndarray of shape (`n_features_in_`,)
        Names of features seen during :term:`fit` (string names only).

    See Also
    --------
    sklearn.ensemble.AdaBoostClassifier : SAMME, the all-target special case.
    sklearn_mls.model_selection.StratifiedTargetKFold : cross-validation that
        keeps every source sample in training.

    Notes
    -----
    Samples with a zero weight are left out, as if absent. When
    ``sample_domain`` is given, target samples labelled with the unlabelled
    marker (:data:`~sklearn_mls.UNLABELED` / :data:`~sklearn_mls.UNLABELED_STR`)
    are left out too (TrAdaBoost is supervised); at least one labelled target
    sample is needed.

    The thesis' Algorithm 1 exactly (no restart, no fallback, a stop on a
    learner perfect on the target kept as it is) is ``on_chance="stop"`` with
    ``source_weight=1.0`` and the correction of choice; only the warning on a
    chance round is added.

    References
    ----------
    .. [1] W. Dai, Q. Yang, G.-R. Xue, Y. Yu, "Boosting for transfer learning",
       ICML 2007.
    .. [2] S. Al-Stouhi, C. K. Reddy, "Adaptive boosting for transfer learning
       using dynamic updates", ECML PKDD 2011.
    .. [3] J. Zhu, H. Zou, S. Rosset, T. Hastie, "Multi-class AdaBoost",
       Statistics and its Interface 2 (2009).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import MultiClassTrAdaBoostClassifier
    >>> rng = np.random.RandomState(0)
    >>> X = rng.normal(size=(150, 2))
    >>> y = (X[:, 0] + 0.5 * rng.normal(size=150) > 0).astype(int)
    >>> sample_domain = np.r_[np.ones(100, int), -np.ones(50, int)]
    >>> clf = MultiClassTrAdaBoostClassifier(n_estimators=20, random_state=0)
    >>> clf.fit(X, y, sample_domain=sample_domain).predict([[2, 0], [-2, 0]])
    array([1, 0])
    >>> clf.source_weight_share_[:3].round(2)
    array([0.67, 0.66, 0.65])
    """

    _parameter_constraints: dict = {
        "estimator": [HasMethods(["fit", "predict"]), None],
        "n_estimators": [Interval(Integral, 1, None, closed="left")],
        "learning_rate": [Interval(Real, 0, None, closed="neither")],
        "correction": [StrOptions({"binary", "multiclass"}), None],
        "source_weight": [
            Interval(Real, 0, None, closed="neither"),
            StrOptions({"balanced"}),
        ],
        "on_chance": [StrOptions({"pooled", "balanced", "stop"})],
        "random_state": ["random_state"],
    }

    # BaseEnsemble._make_estimator sets these parameters of the base estimator
    estimator_params = ()

    def __init__(
        self,
        estimator=None,
        *,
        n_estimators=200,
        learning_rate=1.0,
        correction="binary",
        source_weight=1.0,
        on_chance="pooled",
        random_state=None,
    ):
        self.estimator = estimator
        self.n_estimators = n_estimators
        self.learning_rate = learning_rate
        self.correction = correction
        self.source_weight = source_weight
        self.on_chance = on_chance
        self.random_state = random_state

    def _check_X(self, X):
        return validate_data(
            self,
            X,
            accept_sparse=["csr", "csc"],
            ensure_2d=True,
            allow_nd=True,
            dtype=None,
            reset=False,
        )

    # ------------------------------------------------------------------ fit
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y, sample_domain=None, sample_weight=None):
        """Build the boosted ensemble from source and target samples.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            Training samples of all domains.

        y : array-like of shape (n_samples,)
            Class labels.

        sample_domain : array-like of int of shape (n_samples,), default=None
            Domain of each sample: positive = source, negative = target.
            ``None`` means all target (plain SAMME).

        sample_weight : array-like of shape (n_samples,), default=None
            Initial sample weights (non-negative); ``None`` means uniform.

        Returns
        -------
        self : object
            Fitted estimator.
        """
        X, y = validate_data(
            self,
            X,
            y,
            accept_sparse=["csr", "csc"],
            ensure_2d=True,
            allow_nd=True,
            dtype=None,
        )
        n_samples = _num_samples(X)
        given_domain = sample_domain is not None
        sample_domain = check_sample_domain(sample_domain, n_samples)
        sample_weight = _check_sample_weight(
            sample_weight, X, dtype=np.float64, copy=True, ensure_non_negative=True
        )
        is_source = sample_domain > 0

        # samples left out: zero weight, and unlabelled targets
        keep = sample_weight > 0
        if given_domain:
            unlabelled = unlabeled_mask(y)
            bad = np.flatnonzero(unlabelled & is_source)
            if bad.size:
                raise ValueError(
                    f"y[{bad[0]}] is the unlabelled marker but sample {bad[0]} is "
                    "a source sample; source samples must be labelled."
                )
            keep &= ~unlabelled
        if not keep.all():
            idx = np.flatnonzero(keep)
            X, y = X[idx], y[idx]
            sample_weight, is_source = sample_weight[idx], is_source[idx]
        is_target = ~is_source
        n_source, n_target = int(is_source.sum()), int(is_target.sum())
        if n_target == 0:
            raise ValueError(
                "MultiClassTrAdaBoostClassifier needs labelled target samples "
                "with positive weight (sample_domain < 0); got none."
            )

        self._validate_estimator(default=DecisionTreeClassifier(max_depth=2))
        self._use_sample_weight = has_fit_parameter(self.estimator_, "sample_weight")
        self.classes_ = np.unique(y)
        self.n_classes_ = len(self.classes_)
        self.n_source_samples_, self.n_target_samples_ = n_source, n_target
        self.beta_ = (
            1.0 / (1.0 + np.sqrt(2.0 * np.log(n_source) / self.n_estimators))
            if n_source
            else 1.0
        )

        # attempts: as asked; then (on_chance="balanced") the source and the
        # target given the same total weight; then (unless on_chance="stop")
        # pooled boosting, SAMME over every sample
        plan = [("tradaboost", self.source_weight)]
        if n_source and self.on_chance == "balanced":
            balanced = self._source_factor("balanced", sample_weight, is_source)
            start = self._source_factor(self.source_weight, sample_weight, is_source)
            if start > balanced * (1 + 1e-9):
                plan.append(("tradaboost-balanced", "balanced"))
        if n_source and self.on_chance != "stop":
            plan.append(("pooled", self.source_weight))
        for attempt, (strategy, source_weight) in enumerate(plan):
            w = sample_weight.copy()
            if n_source:
                w[is_source] *= self._source_factor(source_weight, w, is_source)
            w /= w.sum()
            pooled = strategy == "pooled"
            chance_round = self._boost_all(X, y, w, is_source, pooled=pooled)
            self.fit_strategy_ = strategy
            if n_source and not pooled and self._perfect_too_early(plan):
                self._prefer_pooled_if_as_good(X, y, sample_weight, is_source, plan)
                break
            early = chance_round is not None and chance_round < self._min_rounds()
            if not (n_source and early):
                break
            last = attempt == len(plan) - 1
            on = "samples" if pooled else f"{n_target} labelled target samples"
            what = (
                f"MultiClassTrAdaBoostClassifier ({strategy}): the learner of "
                f"round {chance_round + 1} is no better than chance on the {on} "
                f"(weighted error >= 1 - 1/K = {1 - 1 / self.n_classes_:.3f}; "
                f"source share of the initial weights {self._first_share:.2f}), "
                f"so boosting stopped after {len(self.estimators_)} round(s)"
            )
            if last:
                if not self.estimators_:
                    raise ValueError(
                        f"{what}: worse than random on the target samples, the "
                        "ensemble can not be fit."
                    )
                keep = (
                    "pooled boosting was the last resort; this ensemble is kept"
                    if pooled
                    else f"on_chance={self.on_chance!r} keeps this ensemble "
                    "(on_chance='pooled' would fall back to pooled boosting)"
                )
                warnings.warn(
                    f"{what}; {keep}.",
                    TransferLearningWarning,
                    stacklevel=3,
                )
                break
            nxt = plan[attempt + 1][0]
            action = (
                "restarting with source and target given the same total weight"
                if nxt == "tradaboost-balanced"
                else "falling back to pooled boosting (SAMME over source and "
                "target samples alike)"
            )
            warnings.warn(f"{what}; {action}.", TransferLearningWarning, stacklevel=3)
        self.target_weight_share_ = 1.0 - self.source_weight_share_
        return self

    def _perfect_too_early(self, plan):
        """Whether TrAdaBoost stopped on a learner perfect on the target before
        :meth:`_min_rounds` rounds, with pooled boosting left to fall back to:
        a few labelled target samples are easily fit perfectly by a learner
        that is poor on the rest of the target domain."""
        n_kept = len(self.estimators_)
        return (
            plan[-1][0] == "pooled"
            and 0 < n_kept < self._min_rounds()
            and self.estimator_errors_[n_kept - 1] == 0
        )

    def _fitted_state(self):
        names = (
            "estimators_",
            "estimator_weights_",
            "estimator_errors_",
            "source_errors_",
            "correction_factors_",
            "source_weight_share_",
            "_first_share",
            "fit_strategy_",
        )
        return {name: getattr(self, name) for name in names}

    def _prefer_pooled_if_as_good(self, X, y, sample_weight, is_source, plan):
        """After a TrAdaBoost that stopped early on a learner perfect on the
        target: fit pooled boosting and keep it (with a warning) when its
        weighted error on the labelled target samples is no larger; keep the
        TrAdaBoost ensemble otherwise (the source then contradicts the
        target)."""
        is_target = ~is_source
        w_t = sample_weight[is_target]

        def target_error():
            wrong = self.predict(X[is_target]) != y[is_target]
            return float(np.average(wrong, weights=w_t))

        n_kept, tra_error = len(self.estimators_), target_error()
        tradaboost = self._fitted_state()
        w = sample_weight.copy()
        w[is_source] *= self._source_factor(plan[-1][1], w, is_source)
        self._boost_all(X, y, w / w.sum(), is_source, pooled=True)
        self.fit_strategy_ = "pooled"
        pooled_error = target_error()
        if pooled_error > tra_error:
            for name, value in tradaboost.items():
                setattr(self, name, value)
            return
        warnings.warn(
            f"MultiClassTrAdaBoostClassifier ({tradaboost['fit_strategy_']}): "
            f"the learner of round {n_kept} fits the {len(w_t)} labelled target "
            f"samples perfectly, so boosting stopped after {n_kept} round(s), "
            f"fewer than {self._min_rounds()}; falling back to pooled boosting "
            "(SAMME over source and target samples alike), whose weighted error "
            f"on the labelled target samples is no larger ({pooled_error:.3f}).",
            TransferLearningWarning,
            stacklevel=4,
        )

    def _min_rounds(self):
        """Rounds a fit must keep before a chance round counts as a collapse."""
        return max(2, int(np.ceil(0.1 * self.n_estimators)))

    @staticmethod
    def _source_factor(source_weight, sample_weight, is_source):
        if source_weight == "balanced":
            return sample_weight[~is_source].sum() / max(
                sample_weight[is_source].sum(), np.finfo(float).tiny
            )
        return float(source_weight)

    def _boost_all(self, X, y, sample_weight, is_source, *, pooled):
        """The boosting loop of one attempt; returns the index of the round
        that was no better than chance on the target (``None`` when none)."""
        n = self.n_estimators
        n_source = int(is_source.sum())
        self.estimators_ = []
        self.estimator_weights_ = np.zeros(n, dtype=np.float64)
        self.estimator_errors_ = np.ones(n, dtype=np.float64)
        self.source_errors_ = np.full(n, np.nan)
        self.correction_factors_ = np.full(n, np.nan)
        self.source_weight_share_ = np.full(n, np.nan)
        self._first_share = sample_weight[is_source].sum() / sample_weight.sum()

        # all-target fast path: index-free arrays (and bit-identical to SAMME);
        # pooled boosting takes it too, with every sample counted as target
        domains = (is_source, ~is_source) if n_source and not pooled else None
        random_state = check_random_state(self.random_state)
        epsilon = np.finfo(sample_weight.dtype).eps
        for iboost in range(n):
            # avoid extremely small weights (scikit-learn issue #20320)
            sample_weight = np.clip(sample_weight, a_min=epsilon, a_max=None)
            self.source_weight_share_[iboost] = (
                sample_weight[is_source].sum() / sample_weight.sum()
                if n_source
                else 0.0
            )
            sample_weight, estimator_weight, estimator_error = self._boost(
                iboost, X, y, sample_weight, random_state, domains
            )
            if sample_weight is None:  # no better than chance: dropped, stop
                self.source_weight_share_[iboost] = np.nan
                self.source_errors_[iboost] = np.nan
                if not (self.estimators_ or n_source):
                    raise ValueError(
                        "BaseClassifier in MultiClassTrAdaBoostClassifier ensemble "
                        "is worse than random on the target samples, ensemble can "
                        "not be fit."
                    )
                return iboost
            self.estimator_weights_[iboost] = estimator_weight
            self.estimator_errors_[iboost] = estimator_error
            if estimator_error == 0:
                break
            sample_weight_sum = np.sum(sample_weight)
            if not np.isfinite(sample_weight_sum):
                warnings.warn(
                    "Sample weights have reached infinite values, at iteration "
                    f"{iboost}, causing overflow. Iterations stopped. Try lowering "
                    "the learning rate.",
                    stacklevel=3,
                )
                break
            if sample_weight_sum <= 0:
                break
            if iboost < n - 1:
                sample_weight /= sample_weight_sum
        return None

    def _correction(self, error):
        if self.correction is None:
            return 1.0
        k = 2.0 if self.correction == "binary" else float(self.n_classes_)
        return k * (1.0 - error)

    def _fit_estimator(self, estimator, X, y, sample_weight, random_state):
        if self._use_sample_weight:
            estimator.fit(X, y, sample_weight=sample_weight)
        else:
            p = sample_weight / sample_weight.sum()
            idx = random_state.choice(len(p), size=len(p), replace=True, p=p)
            estimator.fit(X[idx], y[idx])

    def _boost(self, iboost, X, y, sample_weight, random_state, domains):
        """One round of Algorithm 1; returns ``(weights, alpha_t, eps_t)``.

        ``(None, None, None)`` when the learner is no better than chance on the
        target (it is dropped and boosting stops).
        """
        estimator = self._make_estimator(random_state=random_state)
        self._fit_estimator(estimator, X, y, sample_weight, random_state)
        incorrect = estimator.predict(X) != y
        n_classes = self.n_classes_

        if domains is None:
            w_t, inc_t = sample_weight, incorrect
        else:
            is_source, is_target = domains
            w_t, inc_t = sample_weight[is_target], incorrect[is_target]
        estimator_error = np.mean(np.average(inc_t, weights=w_t, axis=0))
        if domains is not None:
            self.source_errors_[iboost] = np.average(
                incorrect[is_source], weights=sample_weight[is_source]
            )

        if estimator_error <= 0:  # perfect on the target: stop (as SAMME)
            self.correction_factors_[iboost] = self._correction(0.0)
            return sample_weight, 1.0, 0.0
        # chance level; with source samples, up to round-off too (an error of
        # 1 - 1/K that float sums put a hair below gives alpha ~ 1e-16)
        chance = 1.0 - (1.0 / n_classes) - (0.0 if domains is None else 1e-9)
        if estimator_error >= chance:
            self.estimators_.pop(-1)
            return None, None, None

        estimator_weight = self.learning_rate * (
            np.log((1.0 - estimator_error) / estimator_error) + np.log(n_classes - 1.0)
        )
        correction = self._correction(estimator_error)
        self.correction_factors_[iboost] = correction

        if iboost != self.n_estimators - 1:  # only if it will fit again
            if domains is None:
                sample_weight = np.exp(
                    np.log(sample_weight) + estimator_weight * incorrect
                )
            else:
                log_w = np.log(sample_weight)
                log_w[is_target] += estimator_weight * inc_t
                log_w[is_source] += (
                    np.log(correction) + np.log(self.beta_) * (incorrect[is_source])
                )
                sample_weight = np.exp(log_w)
        return sample_weight, estimator_weight, estimator_error

    # -------------------------------------------------------------- predict
    def predict(self, X):
        """Predict classes: ``argmax_k sum_t alpha_t [h_t(x) = k]``.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            The samples to classify.

        Returns
        -------
        y : ndarray of shape (n_samples,)
            The predicted classes.
        """
        return self._classes_from_decision(self.decision_function(X))

    def staged_predict(self, X):
        """Yield :meth:`predict` after each boosting round.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            As for :meth:`predict`.

        Yields
        ------
        y : ndarray of shape (n_samples,)
        """
        for pred in self.staged_decision_function(X):
            yield self._classes_from_decision(pred)

    def _classes_from_decision(self, pred):
        if self.n_classes_ == 2:
            return self.classes_.take(pred > 0, axis=0)
        return self.classes_.take(np.argmax(pred, axis=1), axis=0)

    def _normalised_decision(self, pred, norm):
        # a new array: for two classes the 1-D score, positive for classes_[1]
        pred = pred / norm
        if self.n_classes_ == 2:
            pred[:, 0] *= -1
            return pred.sum(axis=1)
        return pred

    def _vote(self, estimator, w, X, classes):
        return np.where(
            (estimator.predict(X) == classes).T, w, -1 / (self.n_classes_ - 1) * w
        )

    def decision_function(self, X):
        """SAMME decision function: normalised, ``alpha``-weighted votes.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            The input samples.

        Returns
        -------
        score : ndarray of shape (n_samples, n_classes) or (n_samples,)
            In the order of :term:`classes_`; for two classes a 1-D score,
            positive for ``classes_[1]``.
        """
        check_is_fitted(self)
        X = self._check_X(X)
        if self.n_classes_ == 1:
            return np.zeros((X.shape[0], 1))
        classes = self.classes_[:, np.newaxis]
        pred = sum(
            self._vote(est, w, X, classes)
            for est, w in zip(self.estimators_, self.estimator_weights_)
        )
        return self._normalised_decision(pred, self.estimator_weights_.sum())

    def staged_decision_function(self, X):
        """Yield :meth:`decision_function` after each boosting round.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            As for :meth:`decision_function`.

        Yields
        ------
        score : ndarray of shape (n_samples, n_classes) or (n_samples,)
        """
        check_is_fitted(self)
        X = self._check_X(X)
        if self.n_classes_ == 1:  # as decision_function, once per round
            for _ in self.estimators_:
                yield np.zeros((X.shape[0], 1))
            return
        classes = self.classes_[:, np.newaxis]
        pred, norm = None, 0.0
        for w, est in zip(self.estimator_weights_, self.estimators_):
            norm += w
            current = self._vote(est, w, X, classes)
            pred = current if pred is None else pred + current
            yield self._normalised_decision(pred, norm)

    @staticmethod
    def _proba_from_decision(decision, n_classes):
        # Zhu et al. (2009), eq. (15): softmax(f(x) / (K - 1))
        if n_classes == 2:
            decision = np.vstack([-decision, decision]).T / 2
        else:
            decision = decision / (n_classes - 1)
        return softmax(decision, axis=1)

    def predict_proba(self, X):
        """Class probabilities, ``softmax(f(x) / (K - 1))`` of the decision.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            The samples to score.

        Returns
        -------
        p : ndarray of shape (n_samples, n_classes)
            In the order of :term:`classes_`.
        """
        check_is_fitted(self)
        if self.n_classes_ == 1:
            return np.ones((self._check_X(X).shape[0], 1))
        return self._proba_from_decision(self.decision_function(X), self.n_classes_)

    def staged_predict_proba(self, X):
        """Yield :meth:`predict_proba` after each boosting round.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            As for :meth:`predict_proba`.

        Yields
        ------
        p : ndarray of shape (n_samples, n_classes)
        """
        check_is_fitted(self)
        for decision in self.staged_decision_function(X):
            if self.n_classes_ == 1:
                yield np.ones((_num_samples(X), 1))
            else:
                yield self._proba_from_decision(decision, self.n_classes_)

    def predict_log_proba(self, X):
        """Log of :meth:`predict_proba` (same ``X``, same shape)."""
        return np.log(self.predict_proba(X))

    def staged_score(self, X, y, sample_weight=None):
        """Yield the accuracy on ``(X, y)`` after each boosting round.

        Parameters
        ----------
        X : {array-like, sparse matrix} of shape (n_samples, n_features)
            Test samples (usually target samples).
        y : array-like of shape (n_samples,)
            Their labels.
        sample_weight : array-like of shape (n_samples,), default=None
            Sample weights.

        Yields
        ------
        score : float
        """
        for y_pred in self.staged_predict(X):
            yield accuracy_score(y, y_pred, sample_weight=sample_weight)

    @property
    def feature_importances_(self):
        """``alpha``-weighted mean of the base estimators' importances.

        Returns
        -------
        feature_importances_ : ndarray of shape (n_features,)
        """
        check_is_fitted(self)
        try:
            norm = self.estimator_weights_.sum()
            return (
                sum(
                    w * est.feature_importances_
                    for w, est in zip(self.estimator_weights_, self.estimators_)
                )
                / norm
            )
        except AttributeError as e:
            raise AttributeError(
                "Unable to compute feature importances since the base estimator "
                "has no feature_importances_ attribute."
            ) from e

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True
        return tags
