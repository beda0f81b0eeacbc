"""Two-step (coarse, then fine) hierarchical classification."""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Mapping

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, ClassifierMixin, MetaEstimatorMixin, clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import StratifiedKFold, check_cv, cross_val_predict
from sklearn.preprocessing import LabelEncoder
from sklearn.utils import check_random_state
from sklearn.utils.metadata_routing import (
    MetadataRouter,
    MethodMapping,
    process_routing,
)
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from .utils._sklearn import (
    N_JOBS,
    HasMethods,
    Interval,
    _check_sample_weight,
    _fit_context,
    _routing_enabled,
    _safe_indexing,
)

__all__ = ["TwoStepHierarchicalClassifier"]


def _fine_name(group):
    return f"fine_estimators[{group!r}]"


def _subset_params(params, mask, n_samples):
    """Index sample-aligned metadata (length ``n_samples``) with ``mask``."""
    out = {}
    for key, value in params.items():
        if (
            value is not None
            and hasattr(value, "__len__")
            and not isinstance(value, str)
        ) and len(value) == n_samples:
            value = _safe_indexing(value, np.flatnonzero(mask))
        out[key] = value
    return out


def _fit_one(estimator, X, y, params):
    return estimator.fit(X, y, **params)


def _has_method(name):
    def check(self):
        if hasattr(self, "fine_estimators_"):
            ests = [self.coarse_estimator_, *self.fine_estimators_.values()]
        else:
            ests = [self._coarse_template(), self._fine_template(None)]
            ests += list((self.fine_estimators or {}).values())
        return all(e is None or hasattr(e, name) for e in ests)

    return check


class TwoStepHierarchicalClassifier(MetaEstimatorMixin, ClassifierMixin, BaseEstimator):
    """Classify in two steps: coarse groups first, then the classes of a group.

    Classes that a one-step model confuses (e.g. the pole-like lamp posts,
    traffic signs and street lights) are merged into one *coarse* class for
    the first step; a second, *fine* model per group then separates the
    group's members, trained only on the true members of the group (the
    thesis' two-step classification, its Chapter 3).

    Parameters
    ----------
    groups : dict or list of lists, default=None
        ``{coarse_label: [fine_label, ...]}`` (a list of lists is named
        ``"a+b+..."`` after its members). Classes in no group pass through to
        the first step unchanged. Every label of a group must be a class of
        ``y`` (a misspelt or absent label raises ``ValueError``); a fine label
        may belong to one group only. ``None`` learns
        the groups from the cross-validated confusion of a one-step model
        (a clone of the coarse estimator trained on all classes), by this
        rule: with ``C[i, j]`` the number of samples of class ``i`` predicted
        as ``j`` and ``n_i`` the size of class ``i``, two clusters of classes
        ``A`` and ``B`` are confused at the rate ``(sum_{i in A, j in B}
        C[i, j] + C[j, i]) / (n_A + n_B)``; starting from single classes,
        the most confused pair of clusters is merged while that rate exceeds
        ``confusion_threshold`` and more than two clusters remain (average
        linkage agglomeration). Clusters of two or more classes become the
        groups (``groups_``).
    coarse_estimator : classifier, default=None
        First-step model (cloned), trained on the coarse labels. ``None``
        uses ``RandomForestClassifier(n_estimators=100)`` seeded from
        ``random_state``.
    fine_estimator : classifier, default=None
        Second-step model, cloned for each group. ``None``: same default as
        the coarse estimator.
    fine_estimators : dict, default=None
        ``{coarse_label: classifier}`` overrides of ``fine_estimator`` for
        individual groups. A key that is no group is an error with given
        ``groups`` and a warning with learned ones (the data decide which
        groups form).
    cv : int, cross-validation generator or iterable, default=5
        Folds of the one-step model when ``groups=None``. An integer gives a
        shuffled :class:`~sklearn.model_selection.StratifiedKFold` (reduced
        to the size of the smallest class when that is smaller).
    confusion_threshold : float in [0, 1], default=0.1
        Merge rate of the group-learning rule (see ``groups``).
    random_state : int, RandomState instance or None, default=None
        Seeds the default sub-estimators and the shuffled folds.
    n_jobs : int, default=None
        Number of jobs fitting the coarse and fine models in parallel.
    verbose : int, default=0
        Verbosity of the parallel fits.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        The fine class labels.
    groups_ : dict
        ``{coarse_label: [fine labels]}`` of the groups used; a group of one
        class needs no second step (it has no entry in ``fine_estimators_``).
    coarse_classes_ : ndarray of shape (n_coarse,), dtype=object
        The coarse labels: group names and pass-through classes.
    coarse_estimator_ : classifier or None
        The fitted first step (trained on integer codes into
        ``coarse_classes_``); ``None`` when only one coarse class exists.
    fine_estimators_ : dict
        ``{coarse_label: fitted second step}`` (trained on integer codes into
        ``classes_``), for groups with two or more members.
    confusion_ : ndarray of shape (n_classes, n_classes) or None
        Cross-validated confusion matrix of the one-step model (``groups=None``
        only).
    n_features_in_ : int
    feature_names_in_ : ndarray of str
        When ``X`` has feature names.

    Notes
    -----
    ``predict_proba`` multiplies the steps: ``P(fine) = P(coarse group) x
    P(fine | group)`` (a pass-through class keeps its coarse probability), so
    each row sums to 1, and ``predict`` is its argmax. When a sub-estimator
    has no ``predict_proba``, ``predict`` is the hard cascade instead (coarse
    prediction, then the group's fine prediction) and ``predict_proba`` is not
    available.

    ``sample_weight`` is passed to every sub-estimator (sliced to the group
    members for the fine ones). With metadata routing enabled
    (``sklearn.set_config(enable_metadata_routing=True)``) any metadata the
    sub-estimators request — e.g. ``sample_domain`` — is routed the same way;
    the default sub-estimators request ``sample_weight``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LogisticRegression
    >>> from sklearn_mls import TwoStepHierarchicalClassifier
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat(["tree", "lamp", "sign"], 20)
    >>> X = rng.normal(size=(60, 2)) + np.where(y == "tree", 3.0, 0.0)[:, None]
    >>> X[y == "sign", 1] += 1.5
    >>> clf = TwoStepHierarchicalClassifier(
    ...     groups={"pole": ["lamp", "sign"]}, coarse_estimator=LogisticRegression(),
    ...     fine_estimator=LogisticRegression()).fit(X, y)
    >>> clf.coarse_classes_.tolist()
    ['pole', 'tree']
    >>> P = clf.predict_proba(X)
    >>> bool(np.all(clf.classes_[P.argmax(axis=1)] == clf.predict(X)))
    True
    """

    _parameter_constraints = {
        "groups": [Mapping, list, tuple, None],
        "coarse_estimator": [HasMethods(["fit", "predict"]), None],
        "fine_estimator": [HasMethods(["fit", "predict"]), None],
        "fine_estimators": [Mapping, None],
        "cv": ["cv_object"],
        "confusion_threshold": [Interval(numbers.Real, 0, 1, closed="both")],
        "random_state": ["random_state"],
        "n_jobs": N_JOBS,
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        groups=None,
        *,
        coarse_estimator=None,
        fine_estimator=None,
        fine_estimators=None,
        cv=5,
        confusion_threshold=0.1,
        random_state=None,
        n_jobs=None,
        verbose=0,
    ):
        self.groups = groups
        self.coarse_estimator = coarse_estimator
        self.fine_estimator = fine_estimator
        self.fine_estimators = fine_estimators
        self.cv = cv
        self.confusion_threshold = confusion_threshold
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose

    # ------------------------------------------------------------ templates
    def _default(self):
        rs = self.random_state
        if not isinstance(rs, (numbers.Integral, type(None))):
            rs = check_random_state(rs).randint(np.iinfo(np.int32).max)
        est = RandomForestClassifier(n_estimators=100, random_state=rs)
        if _routing_enabled():
            est.set_fit_request(sample_weight=True)
        return est

    def _coarse_template(self):
        return (
            self._default() if self.coarse_estimator is None else self.coarse_estimator
        )

    def _fine_template(self, group):
        over = self.fine_estimators or {}
        if group is not None and group in over:
            return over[group]
        return self._default() if self.fine_estimator is None else self.fine_estimator

    # ------------------------------------------------------------ routing
    def get_metadata_routing(self):
        """Get metadata routing of this object.

        ``fit`` metadata go to ``fit`` of the coarse estimator (also used for
        the one-step model that learns the groups), of ``fine_estimator`` and
        of each override in ``fine_estimators`` (named
        ``"fine_estimators[<label>]"``).

        Returns
        -------
        routing : MetadataRouter
        """
        router = MetadataRouter(owner=self).add_self_request(self)
        fit_map = MethodMapping().add(caller="fit", callee="fit")
        router.add(coarse_estimator=self._coarse_template(), method_mapping=fit_map)
        router.add(fine_estimator=self._fine_template(None), method_mapping=fit_map)
        for group, est in (self.fine_estimators or {}).items():
            router.add(**{_fine_name(group): est}, method_mapping=fit_map)
        return router

    def _route(self, sample_weight, fit_params):
        names = ["coarse_estimator", "fine_estimator"] + [
            _fine_name(g) for g in (self.fine_estimators or {})
        ]
        if _routing_enabled():
            if sample_weight is not None:
                fit_params = {**fit_params, "sample_weight": sample_weight}
            routed = process_routing(self, "fit", **fit_params)
            return {name: dict(routed[name]["fit"]) for name in names}
        if fit_params:
            raise ValueError(
                f"Passing extra keyword arguments to {type(self).__name__}.fit is only "
                "supported if enable_metadata_routing=True, which you can set using "
                "`sklearn.set_config`. Extra parameters passed are: "
                f"{set(fit_params)}"
            )
        sw = {} if sample_weight is None else {"sample_weight": sample_weight}
        return {name: dict(sw) for name in names}

    # ------------------------------------------------------------ groups
    def _check_overrides(self, code_groups):
        unused = [g for g in self.fine_estimators or {} if g not in code_groups]
        if not unused:
            return
        msg = (
            f"fine_estimators names {', '.join(map(repr, unused))}, which "
            f"{'is' if len(unused) == 1 else 'are'} not a group (groups: "
            f"{', '.join(map(repr, code_groups)) or 'none'})"
        )
        if self.groups is not None:
            raise ValueError(msg + ".")
        # learned groups: a name the data did not form is not the user's error
        warnings.warn(
            msg + "; the learned groups use fine_estimator.", UserWarning, stacklevel=4
        )

    def _check_groups(self, classes):
        groups = self.groups
        if isinstance(groups, (list, tuple)):
            named = {}
            for k, members in enumerate(groups):
                if isinstance(members, (str, bytes)) or not hasattr(
                    members, "__iter__"
                ):
                    raise ValueError(
                        f"groups[{k}] must be a list of fine labels, got {members!r}."
                    )
                named["+".join(str(m) for m in members)] = members
            groups = named
        known = {c: i for i, c in enumerate(classes.tolist())}
        owner = {}
        out = {}
        for g, members in groups.items():
            if isinstance(members, (str, bytes)) or not hasattr(members, "__iter__"):
                raise ValueError(
                    f"groups[{g!r}] must be a list of fine labels, got {members!r}."
                )
            members = list(members)
            if not members:
                raise ValueError(f"groups[{g!r}] is empty.")
            present = []
            for m in members:
                m = m.item() if isinstance(m, np.generic) else m
                if m in owner:
                    raise ValueError(
                        f"fine label {m!r} is in groups {owner[m]!r} and {g!r}; "
                        "a label may belong to one group only."
                    )
                owner[m] = g
                if m not in known:
                    raise ValueError(
                        f"groups[{g!r}] names {m!r}, which is not a class of y "
                        f"(classes: {', '.join(map(repr, known))})."
                    )
                present.append(known[m])
            out[g] = sorted(present)
        for g, members in out.items():
            # a group named after a class it does not hold: two coarse classes
            # would carry one name
            if g in known and known[g] not in members:
                raise ValueError(
                    f"groups[{g!r}] is named after the class {g!r}, which it "
                    "does not hold; rename the group."
                )
        return out

    def _learn_groups(self, X, y_enc, n_classes, params):
        counts = np.bincount(y_enc, minlength=n_classes)
        self.confusion_ = None
        cv = self.cv
        if isinstance(cv, numbers.Integral):
            n_splits = int(min(cv, counts.min()))
            if n_splits < 2:
                warnings.warn(
                    f"{type(self).__name__}: the smallest class has {counts.min()} "
                    "sample(s), too few to cross-validate; no groups are learnt "
                    "(one-step classification).",
                    UserWarning,
                    stacklevel=3,
                )
                return {}
            rs = check_random_state(self.random_state).randint(np.iinfo(np.int32).max)
            cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=rs)
        else:
            cv = check_cv(cv, y_enc, classifier=True)
        pred = cross_val_predict(
            clone(self._coarse_template()), X, y_enc, cv=cv, params=params
        )
        C = confusion_matrix(y_enc, pred, labels=np.arange(n_classes)).astype(float)
        self.confusion_ = C
        S = C + C.T
        clusters = [[i] for i in range(n_classes)]
        while len(clusters) > 2:
            best, pair = -1.0, None
            for a in range(len(clusters)):
                for b in range(a + 1, len(clusters)):
                    A, B = clusters[a], clusters[b]
                    rate = S[np.ix_(A, B)].sum() / (counts[A].sum() + counts[B].sum())
                    if rate > best:
                        best, pair = rate, (a, b)
            if best <= self.confusion_threshold:
                break
            a, b = pair
            clusters[a] = sorted(clusters[a] + clusters[b])
            del clusters[b]
        return {
            "+".join(str(self.classes_[i]) for i in c): c
            for c in clusters
            if len(c) > 1
        }

    # ------------------------------------------------------------ fit
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y, sample_weight=None, **fit_params):
        """Fit the coarse step and, per group, the fine step.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
            Fine class labels.
        sample_weight : array-like of shape (n_samples,), default=None
            Passed to every sub-estimator (sliced for the fine ones).
        **fit_params : dict
            Other metadata (e.g. ``sample_domain``), routed to the
            sub-estimators that request it; only with metadata routing
            enabled.

        Returns
        -------
        self : TwoStepHierarchicalClassifier
        """
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        le = LabelEncoder().fit(y)
        self.classes_ = le.classes_
        y_enc = le.transform(y)
        n_classes = len(self.classes_)
        if n_classes < 2:
            raise ValueError(
                f"{type(self).__name__} needs at least 2 classes; only one class is "
                f"present in y ({self.classes_[0]!r})."
            )
        if sample_weight is not None:
            sample_weight = _check_sample_weight(sample_weight, X)
        n = X.shape[0]
        routed = self._route(sample_weight, fit_params)

        if self.groups is None:
            code_groups = self._learn_groups(
                X, y_enc, n_classes, routed["coarse_estimator"]
            )
        else:
            self.confusion_ = None
            code_groups = self._check_groups(self.classes_)
        self._check_overrides(code_groups)

        # coarse labels: groups first (in the given order), then pass-through
        grouped = {i for members in code_groups.values() for i in members}
        coarse_names, fine_to_coarse = [], np.empty(n_classes, dtype=np.intp)
        for g, members in code_groups.items():
            fine_to_coarse[members] = len(coarse_names)
            coarse_names.append(g)
        for i in range(n_classes):
            if i not in grouped:
                fine_to_coarse[i] = len(coarse_names)
                coarse_names.append(self.classes_[i : i + 1].tolist()[0])
        order = sorted(range(len(coarse_names)), key=lambda k: str(coarse_names[k]))
        remap = np.empty(len(coarse_names), dtype=np.intp)
        remap[order] = np.arange(len(order))
        self.coarse_classes_ = np.empty(len(coarse_names), dtype=object)
        self.coarse_classes_[:] = [coarse_names[k] for k in order]
        self._fine_to_coarse = remap[fine_to_coarse]
        self.groups_ = {
            g: self.classes_[members].tolist() for g, members in code_groups.items()
        }

        tasks = []
        y_coarse = self._fine_to_coarse[y_enc]
        if len(self.coarse_classes_) > 1:
            tasks.append(
                (
                    None,
                    clone(self._coarse_template()),
                    X,
                    y_coarse,
                    routed["coarse_estimator"],
                )
            )
        for g, members in code_groups.items():
            if len(members) < 2:
                continue
            mask = np.isin(y_enc, members)
            key = (
                _fine_name(g) if g in (self.fine_estimators or {}) else "fine_estimator"
            )
            tasks.append(
                (
                    g,
                    clone(self._fine_template(g)),
                    X[mask],
                    y_enc[mask],
                    _subset_params(routed[key], mask, n),
                )
            )
        fitted = Parallel(n_jobs=self.n_jobs, verbose=self.verbose)(
            delayed(_fit_one)(est, Xs, ys, params) for _, est, Xs, ys, params in tasks
        )
        self.coarse_estimator_ = None
        self.fine_estimators_ = {}
        for (g, *_), est in zip(tasks, fitted):
            if g is None:
                self.coarse_estimator_ = est
            else:
                self.fine_estimators_[g] = est
        return self

    # ------------------------------------------------------------ predict
    def _coarse_proba(self, X):
        if self.coarse_estimator_ is None:
            return np.ones((X.shape[0], 1))
        P = self.coarse_estimator_.predict_proba(X)
        out = np.zeros((X.shape[0], len(self.coarse_classes_)))
        out[:, self.coarse_estimator_.classes_.astype(np.intp)] = P
        return out

    def _coarse_of(self, group):
        return int(
            np.flatnonzero(np.asarray([c == group for c in self.coarse_classes_]))[0]
        )

    @available_if(_has_method("predict_proba"))
    def predict_proba(self, X):
        """Class probabilities ``P(coarse group) x P(fine | group)``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Samples with the features seen in :meth:`fit`.

        Returns
        -------
        P : ndarray of shape (n_samples, n_classes)
            Columns in the order of ``classes_``; rows sum to 1.
        """
        check_is_fitted(self, "fine_estimators_")
        X = validate_data(self, X, reset=False)
        Pc = self._coarse_proba(X)
        P = Pc[:, self._fine_to_coarse].copy()
        for g, est in self.fine_estimators_.items():
            c = self._coarse_of(g)
            Pf = est.predict_proba(X)
            members = np.flatnonzero(self._fine_to_coarse == c)
            P[:, members] = 0.0
            P[:, est.classes_.astype(np.intp)] = Pc[:, [c]] * Pf
        return P

    def predict(self, X):
        """Predict fine class labels.

        The argmax of :meth:`predict_proba` when every sub-estimator has
        ``predict_proba``, else the hard cascade (coarse, then fine).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            The samples to classify.

        Returns
        -------
        y : ndarray of shape (n_samples,)
        """
        check_is_fitted(self, "fine_estimators_")
        if _has_method("predict_proba")(self):
            return self.classes_[np.argmax(self.predict_proba(X), axis=1)]
        X = validate_data(self, X, reset=False)
        if self.coarse_estimator_ is None:
            coarse = np.zeros(X.shape[0], dtype=np.intp)
        else:
            coarse = np.asarray(self.coarse_estimator_.predict(X)).astype(np.intp)
        # a coarse class with one member maps straight to it
        first = np.full(len(self.coarse_classes_), -1, dtype=np.intp)
        for i in range(len(self.classes_) - 1, -1, -1):
            first[self._fine_to_coarse[i]] = i
        pred = first[coarse]
        for g, est in self.fine_estimators_.items():
            rows = coarse == self._coarse_of(g)
            if rows.any():
                pred[rows] = np.asarray(est.predict(X[rows])).astype(np.intp)
        return self.classes_[pred]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = False
        return tags
