"""Open-set classification: segments unlike every trained class are rejected.

A street scan is mostly things nobody trained for. :class:`OpenSetClassifier`
wraps any probabilistic classifier and sends a sample to ``unknown_label``
when one of two rules fires:

* ``"min_probability"``: the classifier's highest class probability is below
  ``min_probability``;
* ``"novelty"``: the sample lies far from every training sample in feature
  space. Features are standardised with the training mean and spread; the
  distance to the ``n_neighbors``-th nearest training sample is compared with
  the ``novelty_quantile`` of the same distance over the training samples
  themselves (each left out of its own neighbours), times ``novelty_factor``.

:meth:`OpenSetClassifier.predict_with_rule` says, per sample, which rule fired
(``"classifier"`` when none did); :func:`classify_segments` applies any fitted
model, open-set or not, to many segments in batches and gives the same three
answers.
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, MetaEstimatorMixin, clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.neighbors import NearestNeighbors
from sklearn.utils.metadata_routing import (
    MetadataRouter,
    MethodMapping,
    process_routing,
)
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from .utils._sklearn import (
    HasMethods,
    Interval,
    StrOptions,
    _fit_context,
    _routing_enabled,
)

__all__ = ["UNKNOWN", "OpenSetClassifier", "classify_segments"]

RULES = ("classifier", "min_probability", "novelty")
#: Label of rejected segments when the classes are strings.
UNKNOWN = "unknown"


class OpenSetClassifier(MetaEstimatorMixin, ClassifierMixin, BaseEstimator):
    """A classifier that answers ``unknown`` for samples unlike its training set.

    Parameters
    ----------
    estimator : classifier, default=None
        A classifier with ``predict_proba``; ``None`` means
        ``RandomForestClassifier(n_estimators=200, random_state=random_state)``.
    min_probability : float in [0, 1], default=0.0
        Samples whose highest class probability is below this are rejected.
    novelty : {"knn", None}, default="knn"
        ``"knn"``: reject samples far from every training sample (see the
        module description); ``None``: no novelty rule.
    n_neighbors : int, default=5
        Neighbour whose distance measures how far a sample is from the
        training set (fewer training samples: all but one of them).
    novelty_quantile : float in (0, 1], default=0.99
        Quantile of the training samples' own neighbour distances taken as
        the edge of the training distribution.
    novelty_factor : float, default=2.0
        How far past that edge (as a multiple of it) a sample must be to be
        rejected. Larger is more lenient.
    unknown_label : str, int or "auto", default="auto"
        Label of rejected samples. ``"auto"``: ``"unknown"`` for string
        classes; for number classes (integer, unsigned, boolean or float)
        ``-1``, or one below the smallest class when ``-1`` is a class.
        :meth:`predict` returns a type that holds it beside every class
        (``int16`` for ``uint8`` classes, objects for booleans).
    random_state : int, RandomState instance or None, default=None
        Seed of the default forest (``estimator=None``): an int gives the
        same model on every fit, ``None`` a different one. A given
        ``estimator`` keeps its own seed.

    Attributes
    ----------
    estimator_ : classifier
        The fitted classifier.
    classes_ : ndarray
        The trained classes (the columns of :meth:`predict_proba`);
        :meth:`predict` may also return :attr:`unknown_label_`.
    unknown_label_ : str or int
        The label given to rejected samples.
    novelty_threshold_ : float or None
        Standardised neighbour distance above which a sample is novel,
        measured among the distinct training samples (repeated ones count
        once); ``None`` without ``novelty`` or with fewer than 3 of them.
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import OpenSetClassifier
    >>> rng = np.random.default_rng(0)
    >>> X = np.r_[rng.normal(0, 1, (40, 2)), rng.normal(6, 1, (40, 2))]
    >>> y = np.array(["car"] * 40 + ["tree"] * 40)
    >>> clf = OpenSetClassifier(random_state=0).fit(X, y)
    >>> clf.predict([[0.0, 0.0], [6.0, 6.0], [60.0, -60.0]]).tolist()
    ['car', 'tree', 'unknown']
    >>> clf.predict_with_rule([[60.0, -60.0]])[2].tolist()
    ['novelty']
    """

    _parameter_constraints = {
        "estimator": [HasMethods(["fit", "predict_proba"]), None],
        "min_probability": [Interval(numbers.Real, 0, 1, closed="both")],
        "novelty": [StrOptions({"knn"}), None],
        "n_neighbors": [Interval(numbers.Integral, 1, None, closed="left")],
        "novelty_quantile": [Interval(numbers.Real, 0, 1, closed="right")],
        "novelty_factor": [Interval(numbers.Real, 0, None, closed="neither")],
        "unknown_label": [str, numbers.Integral],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        estimator=None,
        *,
        min_probability=0.0,
        novelty="knn",
        n_neighbors=5,
        novelty_quantile=0.99,
        novelty_factor=2.0,
        unknown_label="auto",
        random_state=None,
    ):
        self.estimator = estimator
        self.min_probability = min_probability
        self.novelty = novelty
        self.n_neighbors = n_neighbors
        self.novelty_quantile = novelty_quantile
        self.novelty_factor = novelty_factor
        self.unknown_label = unknown_label
        self.random_state = random_state

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y, sample_weight=None, **fit_params):
        """Fit the classifier and the novelty rule.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
        sample_weight : array-like of shape (n_samples,), default=None
            Passed to the classifier's ``fit`` when given, with or without
            metadata routing (the novelty rule weighs every training sample
            alike).
        **fit_params : dict
            Passed to the classifier's ``fit`` (with metadata routing
            enabled, those it requests, e.g. ``sample_domain`` for a
            domain-aware classifier).

        Returns
        -------
        self
        """
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        est = clone(self._template())
        if _routing_enabled():
            fit_params = dict(process_routing(self, "fit", **fit_params).estimator.fit)
        if sample_weight is not None:  # given to the classifier, routed or not
            fit_params = {**fit_params, "sample_weight": sample_weight}
        self.estimator_ = est.fit(X, y, **fit_params)
        self.classes_ = self.estimator_.classes_
        self.unknown_label_ = self._resolve_unknown(self.classes_)
        self._fit_novelty(X)
        return self

    def _template(self):
        if self.estimator is not None:
            return self.estimator
        return RandomForestClassifier(n_estimators=200, random_state=self.random_state)

    def get_metadata_routing(self):
        """Get metadata routing of this object.

        ``fit`` metadata other than ``sample_weight`` (which ``fit`` always
        hands to the classifier) go to ``fit`` of the wrapped classifier
        where it requests them.

        Returns
        -------
        routing : MetadataRouter
        """
        router = MetadataRouter(owner=self).add_self_request(self)
        return router.add(
            estimator=self._template(),
            method_mapping=MethodMapping().add(caller="fit", callee="fit"),
        )

    def _resolve_unknown(self, classes):
        label = self.unknown_label
        numeric = classes.dtype.kind in "iubf"
        if isinstance(label, str) and label == "auto":
            label = UNKNOWN
            if numeric:
                label = -1 if -1 not in classes else int(classes.min()) - 1
        if numeric != isinstance(label, numbers.Integral):
            raise ValueError(
                f"unknown_label={self.unknown_label!r} does not match the "
                f"classes' type ({classes.dtype}); give a label of the same type"
            )
        if label in set(classes.tolist()):
            raise ValueError(
                f"unknown_label={label!r} is one of the trained classes; "
                "choose a label the training data does not use"
            )
        return label

    def _fit_novelty(self, X):
        self.novelty_threshold_ = None
        if self.novelty is None or len(X) < 3:
            return
        self.center_ = X.mean(axis=0)
        scale = X.std(axis=0)
        self.scale_ = np.where(scale > 0, scale, 1.0)
        # distinct points only: a repeated sample (a duplicate object, count
        # features) would be its own neighbour at distance 0, and a zero
        # edge rejects every sample not exactly on a training one
        Z = np.unique((X - self.center_) / self.scale_, axis=0)
        if len(Z) < 3:
            return
        self.k_ = min(self.n_neighbors, len(Z) - 1)
        self.neighbors_ = NearestNeighbors(n_neighbors=self.k_ + 1).fit(Z)
        dist, _ = self.neighbors_.kneighbors(Z)
        # each training sample is its own first neighbour: leave it out
        own = dist[:, self.k_]
        edge = float(np.quantile(own, self.novelty_quantile))
        self.novelty_threshold_ = edge * self.novelty_factor

    def _novelty_scores(self, X):
        Z = (X - self.center_) / self.scale_
        dist, _ = self.neighbors_.kneighbors(Z, n_neighbors=self.k_)
        return dist[:, -1]

    def predict_proba(self, X):
        """Class probabilities of the wrapped classifier (trained classes)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return self.estimator_.predict_proba(X)

    def predict_with_rule(self, X):
        """Labels, highest probability and the rule that decided each sample.

        Returns
        -------
        labels : ndarray of shape (n_samples,)
            Trained classes, or :attr:`unknown_label_` for rejected samples.
        probability : ndarray of shape (n_samples,)
            Highest class probability (of the classifier, before rejection).
        rule : ndarray of str, shape (n_samples,)
            ``"classifier"``, ``"min_probability"`` or ``"novelty"``.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        proba = self.estimator_.predict_proba(X)
        best = proba.argmax(axis=1)
        top = proba[np.arange(len(X)), best]
        labels = self.classes_[best].astype(object)
        rule = np.full(len(X), RULES[0], dtype=object)
        low = top < self.min_probability
        rule[low] = RULES[1]
        if self.novelty_threshold_ is not None:
            novel = self._novelty_scores(X) > self.novelty_threshold_
            rule[novel] = RULES[2]
        labels[rule != RULES[0]] = self.unknown_label_
        labels = np.asarray(labels.tolist(), dtype=self._label_dtype())
        return labels, top, rule.astype(str)

    def _label_dtype(self):
        """A dtype that holds every class and the unknown label unchanged:
        the classes' own when it can, a wider number type for unsigned
        classes (``-1`` does not fit ``uint8``), objects for booleans (a
        rejected sample must not read ``True``); strings widen to fit."""
        kind = self.classes_.dtype.kind
        if kind == "b":
            return object
        if kind in "iuf":
            dtype = np.result_type(
                self.classes_.dtype, np.min_scalar_type(self.unknown_label_)
            )
            # uint64 classes and a negative label: float64 would round them
            return object if dtype.kind == "f" and kind in "iu" else dtype
        return None

    def predict(self, X):
        """Trained classes, or :attr:`unknown_label_` for rejected samples."""
        return self.predict_with_rule(X)[0]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.classifier_tags.poor_score = False
        return tags


def _final_step(model):
    return model.steps[-1][1] if hasattr(model, "steps") else model


#: features stacked (bytes) before the classifier is called on them: one
#: call per few thousand segments costs its per-call overhead (a forest's
#: per-tree dispatch) again and again
_BLOCK_BYTES = 64 << 20


def _feature_blocks(model, final, segments, batch_size):
    """The input of the final step, segment batch by batch, stacked into
    blocks of up to :data:`_BLOCK_BYTES` (a model that is no pipeline:
    the segment batches themselves)."""
    if final is model or len(model.steps) == 1:  # no step before the last
        for start in range(0, len(segments), batch_size):
            yield segments[start : start + batch_size]
        return
    head = model[:-1]
    pending, size = [], 0
    for start in range(0, len(segments), batch_size):
        features = head.transform(segments[start : start + batch_size])
        if not isinstance(features, np.ndarray) or features.ndim != 2:
            if pending:  # grids, sparse or lazy forms: one batch at a time
                yield np.concatenate(pending)
                pending, size = [], 0
            yield features
            continue
        pending.append(features)
        size += features.nbytes
        if size >= _BLOCK_BYTES:
            yield np.concatenate(pending)
            pending, size = [], 0
    if pending:
        yield np.concatenate(pending)


def _classify_block(model, final, block):
    """``(labels, probability, rule)`` of one block from
    :func:`_feature_blocks`."""
    # an OpenSetClassifier, or a model that delegates to one (the transfer
    # guard's refit candidate)
    if hasattr(final, "predict_with_rule"):
        return final.predict_with_rule(block)
    if hasattr(model, "predict_proba") and hasattr(final, "classes_"):
        proba = np.asarray(final.predict_proba(block))
        best = proba.argmax(axis=1)
        lab = np.asarray(final.classes_)[best]
        return lab, proba[np.arange(len(best)), best], np.full(len(best), RULES[0])
    lab = np.asarray(final.predict(block))
    return lab, np.full(len(lab), np.nan), np.full(len(lab), RULES[0])


def classify_segments(model, segments, *, batch_size=2048, min_probability=None):
    """Class, probability and deciding rule of every segment, in batches.

    Parameters
    ----------
    model : fitted classifier or Pipeline
        A model whose input is segments (e.g. what ``sklearn-mls train``
        saves). When its last step is an :class:`OpenSetClassifier`, rejected
        segments get its ``unknown_label_`` and the rule that fired.
    segments : SegmentArray
    batch_size : int, default=2048
        Segments featurised at a time (bounds the memory of the
        featurisation); the feature rows of consecutive batches are
        classified together, up to 64 MiB of them.
    min_probability : float in [0, 1], default=None
        Segments the classifier decided with a highest probability below this
        get :data:`UNKNOWN` and rule ``"min_probability"`` (on top of the
        model's own rules); ``None``: only the model's rules.

    Returns
    -------
    labels : ndarray of str, shape (n_segments,)
    probability : ndarray of float, shape (n_segments,)
        Highest class probability; NaN for a model without ``predict_proba``.
    rule : ndarray of str, shape (n_segments,)
        ``"classifier"``, ``"min_probability"`` or ``"novelty"``.

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn_mls import GlobalShapeFeatures, OpenSetClassifier
    >>> from sklearn_mls.datasets import make_street_objects
    >>> X, y = make_street_objects(8, classes=["car", "pole"], random_state=0)
    >>> model = make_pipeline(GlobalShapeFeatures(), OpenSetClassifier()).fit(X, y)
    >>> labels, probability, rule = classify_segments(model, X[:3])
    >>> labels.tolist(), rule.tolist()
    (['car', 'car', 'car'], ['classifier', 'classifier', 'classifier'])
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}.")
    final = _final_step(model)
    labels, probs, rules = [], [], []
    for block in _feature_blocks(model, final, segments, batch_size):
        lab, top, rule = _classify_block(model, final, block)
        labels.append(np.asarray(lab).astype(str))
        probs.append(np.asarray(top, dtype=np.float64))
        rules.append(np.asarray(rule).astype(str))
    if not labels:
        return np.zeros(0, dtype=str), np.zeros(0), np.zeros(0, dtype=str)
    labels, probs, rules = map(np.concatenate, (labels, probs, rules))
    if min_probability is not None:
        low = (probs < min_probability) & (rules == RULES[0])
        labels = np.where(low, UNKNOWN, labels)
        rules = np.where(low, RULES[1], rules)
    return labels, probs, rules
