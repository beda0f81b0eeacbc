"""Splitters that fold the target samples and keep every source sample in training.

The thesis' protocol for transfer experiments: the labelled source samples are
always available for training, and only the target samples are split into
training and test folds, so every test fold holds target samples only. Each
splitter here wraps the matching scikit-learn splitter, applied to the
labelled target samples.

``sample_domain`` (positive = source, negative = target) reaches
``split`` through metadata routing: the splitters request it at class level,
so ``GridSearchCV(..., cv=StratifiedTargetKFold())`` and ``cross_validate``
pass it on once routing is enabled. Without it (``sample_domain=None``) every
sample is target and the splitters behave as their scikit-learn counterparts.

When ``sample_domain`` is given, target samples whose label is the unlabelled
marker (``-1`` / ``"__unlabeled__"``, :data:`~sklearn_mls.UNLABELED`) are
never in a test fold: they stay in every training set (for domain adaptation
methods that use unlabelled target samples).
"""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import (
    BaseCrossValidator,
    KFold,
    ShuffleSplit,
    StratifiedGroupKFold,
    StratifiedKFold,
    StratifiedShuffleSplit,
)
from sklearn.utils import indexable

from .._domain import check_sample_domain, unlabeled_mask
from ..utils._sklearn import _num_samples

__all__ = [
    "PredefinedTargetSplit",
    "StratifiedGroupTargetKFold",
    "StratifiedTargetKFold",
    "StratifiedTargetShuffleSplit",
    "TargetKFold",
    "TargetShuffleSplit",
]


class _BaseTargetSplitter(BaseCrossValidator):
    """Base: fold the labelled target samples, source always in training."""

    # ``groups`` is unused (inherited request: UNUSED); sample_domain is routed
    __metadata_request__split = {"sample_domain": True}

    def _partition(self, X, y, sample_domain):
        """Return ``(always_train, foldable)`` index arrays."""
        n = _num_samples(X)
        if sample_domain is None:
            return np.empty(0, dtype=np.intp), np.arange(n)
        sd = check_sample_domain(sample_domain, n)
        foldable = sd < 0
        if y is not None:
            foldable &= ~unlabeled_mask(np.asarray(y))
        if not foldable.any():
            raise ValueError(
                f"{type(self).__name__}: no labelled target samples to split "
                "(sample_domain < 0 and a label other than the unlabelled marker)."
            )
        return np.flatnonzero(~foldable), np.flatnonzero(foldable)

    def _split_target(self, X_target, y_target):
        """Yield ``(train, test)`` positions within the foldable samples."""
        raise NotImplementedError

    def split(self, X, y=None, groups=None, sample_domain=None):
        """Generate train/test indices; test folds hold target samples only.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training data (only its length is used; any sample container).
        y : array-like of shape (n_samples,), default=None
            Labels (needed by stratified splitters).
        groups : object
            Ignored, for compatibility.
        sample_domain : array-like of int of shape (n_samples,), default=None
            Positive = source (always in training), negative = target
            (folded). ``None`` means all target.

        Yields
        ------
        train : ndarray
            Training indices: every source sample, the unlabelled target
            samples and the training part of the labelled target samples.
        test : ndarray
            Test indices (labelled target samples).
        """
        X, y = indexable(X, y)
        always, foldable = self._partition(X, y, sample_domain)
        y_t = None if y is None else np.asarray(y)[foldable]
        for train, test in self._split_target(foldable, y_t):
            train_idx = np.sort(np.concatenate([always, foldable[train]]))
            yield train_idx, foldable[test]

    def get_n_splits(self, X=None, y=None, groups=None, sample_domain=None):
        """Return the number of splits.

        Parameters
        ----------
        X, y, groups, sample_domain : object
            Ignored, for compatibility.

        Returns
        -------
        n_splits : int
        """
        return self.n_splits


class TargetKFold(_BaseTargetSplitter):
    """K-fold over the target samples; every source sample stays in training.

    Parameters
    ----------
    n_splits : int, default=5
        Number of folds of the target samples (at least 2).
    shuffle : bool, default=False
        Shuffle the target samples before folding.
    random_state : int, RandomState instance or None, default=None
        Used when ``shuffle=True``.

    See Also
    --------
    StratifiedTargetKFold : Folds that keep the target class proportions.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import TargetKFold
    >>> X = np.zeros((6, 1))
    >>> sample_domain = [1, 1, -1, -1, -1, -1]
    >>> for train, test in TargetKFold(2).split(X, sample_domain=sample_domain):
    ...     print(train, test)
    [0 1 4 5] [2 3]
    [0 1 2 3] [4 5]
    """

    def __init__(self, n_splits=5, *, shuffle=False, random_state=None):
        self.n_splits = n_splits
        self.shuffle = shuffle
        self.random_state = random_state

    def _splitter(self):
        return KFold(
            self.n_splits, shuffle=self.shuffle, random_state=self.random_state
        )

    def _split_target(self, foldable, y_target):
        return self._splitter().split(foldable)


class StratifiedTargetKFold(TargetKFold):
    """Stratified K-fold over the target samples; source always in training.

    Each test fold keeps the class proportions of the labelled target samples.

    Parameters
    ----------
    n_splits : int, default=5
        Number of folds of the target samples (at least 2).
    shuffle : bool, default=False
        Shuffle each class's target samples before folding.
    random_state : int, RandomState instance or None, default=None
        Used when ``shuffle=True``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import StratifiedTargetKFold
    >>> X, y = np.zeros((8, 1)), [0, 1, 0, 0, 1, 1, 0, 1]
    >>> sample_domain = [1, 1, -1, -1, -1, -1, -1, -1]
    >>> cv = StratifiedTargetKFold(2)
    >>> [test.tolist() for _, test in cv.split(X, y, sample_domain=sample_domain)]
    [[2, 3, 4], [5, 6, 7]]
    """

    def _split_target(self, foldable, y_target):
        if y_target is None:
            raise ValueError("StratifiedTargetKFold.split needs y.")
        cv = StratifiedKFold(
            self.n_splits, shuffle=self.shuffle, random_state=self.random_state
        )
        return cv.split(foldable, y_target)


class StratifiedGroupTargetKFold(StratifiedTargetKFold):
    """Stratified K-fold over the target samples that keeps groups apart.

    As :class:`StratifiedTargetKFold`, with ``groups`` (e.g.
    :func:`~sklearn_mls.model_selection.duplicate_groups`: one id for
    segments identical point for point): the target samples are folded with
    scikit-learn's :class:`~sklearn.model_selection.StratifiedGroupKFold`, so
    a group is tested in one fold only, and a training set holds no sample
    (source or target) of a group its test fold holds. No test fold is scored
    on a copy of a training sample, a source copy included.

    Parameters
    ----------
    n_splits : int, default=5
        Number of folds of the target samples (at least 2).
    shuffle : bool, default=False
        Shuffle the groups before folding.
    random_state : int, RandomState instance or None, default=None
        Used when ``shuffle=True``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import StratifiedGroupTargetKFold
    >>> X, y = np.zeros((6, 1)), [0, 1, 0, 1, 0, 1]
    >>> sample_domain = [1, 1, -1, -1, -1, -1]
    >>> groups = [0, 1, 0, 2, 3, 4]  # sample 2 is a copy of source sample 0
    >>> cv = StratifiedGroupTargetKFold(2)
    >>> for train, test in cv.split(X, y, groups, sample_domain=sample_domain):
    ...     print(train, test)
    [1 3 4] [2 5]
    [0 1 2 5] [3 4]
    """

    __metadata_request__split = {"sample_domain": True, "groups": True}

    def split(self, X, y=None, groups=None, sample_domain=None):
        """Generate train/test indices; test folds hold target samples only.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training data (only its length is used; any sample container).
        y : array-like of shape (n_samples,)
            Labels.
        groups : array-like of shape (n_samples,)
            Group of each sample; samples of one group are never split
            between a training set and its test fold.
        sample_domain : array-like of int of shape (n_samples,), default=None
            Positive = source, negative = target. ``None`` means all target.

        Yields
        ------
        train, test : ndarray
        """
        X, y, groups = indexable(X, y, groups)
        if groups is None:
            raise ValueError(f"{type(self).__name__}.split needs groups.")
        if y is None:
            raise ValueError(f"{type(self).__name__}.split needs y.")
        groups = np.asarray(groups)
        always, foldable = self._partition(X, y, sample_domain)
        cv = StratifiedGroupKFold(
            self.n_splits, shuffle=self.shuffle, random_state=self.random_state
        )
        y_t = np.asarray(y)[foldable]
        for train, test in cv.split(foldable, y_t, groups[foldable]):
            test_idx = foldable[test]
            train_idx = np.sort(np.concatenate([always, foldable[train]]))
            train_idx = train_idx[~np.isin(groups[train_idx], groups[test_idx])]
            yield train_idx, test_idx


class TargetShuffleSplit(_BaseTargetSplitter):
    """Random train/test splits of the target samples; source always in training.

    ``train_size`` and ``test_size`` count (int) or share (float) of the
    labelled **target** samples, e.g. ``train_size=30`` for "30 labelled
    target objects plus the whole source".

    Parameters
    ----------
    n_splits : int, default=10
        Number of re-shuffling and splitting iterations.
    test_size : float or int, default=None
        Target samples in each test set; ``None`` means the complement of
        ``train_size``, or 0.1 when both are ``None``.
    train_size : float or int, default=None
        Target samples in each training set; ``None`` means the complement of
        ``test_size``.
    random_state : int, RandomState instance or None, default=None
        Controls the randomness of the splits.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import TargetShuffleSplit
    >>> X, sd = np.zeros((10, 1)), [1] * 4 + [-1] * 6
    >>> cv = TargetShuffleSplit(3, train_size=2, test_size=4, random_state=0)
    >>> [len(tr) for tr, te in cv.split(X, sample_domain=sd)]
    [6, 6, 6]
    """

    def __init__(
        self, n_splits=10, *, test_size=None, train_size=None, random_state=None
    ):
        self.n_splits = n_splits
        self.test_size = test_size
        self.train_size = train_size
        self.random_state = random_state

    def _splitter(self, cls):
        test_size = self.test_size
        if test_size is None and self.train_size is None:
            test_size = 0.1
        return cls(
            self.n_splits,
            test_size=test_size,
            train_size=self.train_size,
            random_state=self.random_state,
        )

    def _split_target(self, foldable, y_target):
        return self._splitter(ShuffleSplit).split(foldable)


class StratifiedTargetShuffleSplit(TargetShuffleSplit):
    """Stratified random splits of the target samples; source always in training.

    As :class:`TargetShuffleSplit`, each split keeping the class proportions of
    the labelled target samples (scikit-learn's
    :class:`~sklearn.model_selection.StratifiedShuffleSplit` on the targets).

    Parameters
    ----------
    n_splits : int, default=10
        Number of re-shuffling and splitting iterations.
    test_size : float or int, default=None
        Target samples in each test set (see :class:`TargetShuffleSplit`).
    train_size : float or int, default=None
        Target samples in each training set.
    random_state : int, RandomState instance or None, default=None
        Controls the randomness of the splits.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import StratifiedTargetShuffleSplit
    >>> X, y = np.zeros((12, 1)), [0, 1] * 6
    >>> sd = [1, 1] + [-1] * 10
    >>> cv = StratifiedTargetShuffleSplit(2, train_size=4, random_state=0)
    >>> splits = cv.split(X, y, sample_domain=sd)
    >>> [np.bincount(np.take(y, tr)).tolist() for tr, _ in splits]
    [[3, 3], [3, 3]]
    """

    def _split_target(self, foldable, y_target):
        if y_target is None:
            raise ValueError("StratifiedTargetShuffleSplit.split needs y.")
        return self._splitter(StratifiedShuffleSplit).split(foldable, y_target)


class PredefinedTargetSplit(_BaseTargetSplitter):
    """Predefined folds of the target samples (e.g. Sydney Urban Objects' folds).

    Split ``i`` tests on the target samples of fold ``i`` and trains on every
    source sample and the target samples of the other folds, as scikit-learn's
    :class:`~sklearn.model_selection.PredefinedSplit` does for all samples.

    Parameters
    ----------
    test_fold : array-like of int
        The fold id of each sample. Either one entry per sample (entries of
        source samples are ignored) or one entry per **labelled target**
        sample, in order. ``-1`` means never in a test fold (always training).

    Attributes
    ----------
    unique_folds : ndarray
        The fold ids of ``test_fold`` other than ``-1``, sorted. Split ``i``
        tests on the ``i``-th of those that a labelled target sample
        carries (an id given only to source or unlabelled samples makes no
        split: its test fold would be empty).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.model_selection import PredefinedTargetSplit
    >>> X, sd = np.zeros((5, 1)), [1, -1, -1, -1, -1]
    >>> cv = PredefinedTargetSplit([0, 1, 0, 1])  # one id per target sample
    >>> [(tr.tolist(), te.tolist()) for tr, te in cv.split(X, sample_domain=sd)]
    [([0, 2, 4], [1, 3]), ([0, 1, 3], [2, 4])]
    """

    def __init__(self, test_fold):
        self.test_fold = test_fold

    @property
    def unique_folds(self):
        folds = np.unique(np.asarray(self.test_fold))
        return folds[folds != -1]

    def _check_folds(self, n_samples, foldable):
        folds = np.asarray(self.test_fold)
        if folds.ndim != 1 or not (
            np.issubdtype(folds.dtype, np.integer) or folds.size == 0
        ):
            raise ValueError(
                "test_fold must be a 1-D array of integer fold ids, got "
                f"shape {folds.shape} and dtype {folds.dtype}."
            )
        if len(folds) == n_samples:
            return folds[foldable]
        if len(folds) == len(foldable):
            return folds
        raise ValueError(
            f"test_fold has {len(folds)} entries; expected one per sample "
            f"({n_samples}) or one per labelled target sample ({len(foldable)})."
        )

    def split(self, X, y=None, groups=None, sample_domain=None):
        """Generate train/test indices of the predefined target folds.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training data (only its length is used).
        y : array-like of shape (n_samples,), default=None
            Labels; when ``sample_domain`` is given, unlabelled target samples
            are kept out of the test folds.
        groups : object
            Ignored, for compatibility.
        sample_domain : array-like of int of shape (n_samples,), default=None
            Positive = source, negative = target; ``None`` means all target.

        Yields
        ------
        train : ndarray
            Training indices.
        test : ndarray
            Test indices (target samples of one fold).
        """
        X, y = indexable(X, y)
        always, foldable = self._partition(X, y, sample_domain)
        folds = self._check_folds(_num_samples(X), foldable)
        always = np.concatenate([always, foldable[folds == -1]])
        for f in _fold_ids(folds):
            test = foldable[folds == f]
            train = np.sort(
                np.concatenate([always, foldable[(folds != f) & (folds != -1)]])
            )
            yield train, test

    def get_n_splits(self, X=None, y=None, groups=None, sample_domain=None):
        """Return the number of folds.

        Without ``X``: the fold ids of ``test_fold`` other than ``-1``. With
        ``X`` (and ``y``, ``sample_domain`` as for :meth:`split`): the ids
        that a labelled target sample carries, the splits :meth:`split`
        yields (an id only source samples carry is ignored, as theirs are).
        """
        if X is None:
            return len(self.unique_folds)
        X, y = indexable(X, y)
        _, foldable = self._partition(X, y, sample_domain)
        return len(_fold_ids(self._check_folds(_num_samples(X), foldable)))


def _fold_ids(folds):
    """The sorted fold ids of the foldable samples, ``-1`` left out."""
    ids = np.unique(folds)
    return ids[ids != -1]
