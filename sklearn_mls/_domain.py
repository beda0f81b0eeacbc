"""Domains of samples: ``sample_domain`` (skada's convention).

``sample_domain`` is an integer array with one entry per sample: positive
values (1, 2, ...) mark source domains, negative values (-1, -2, ...) target
domains; zero is invalid. ``sample_domain=None`` means every sample is target
(plain, non-transfer learning).

Unlabelled target samples (unsupervised transfer) carry the label
:data:`UNLABELED` (``-1``) in ``y`` when labels are integers, as in skada, and
:data:`UNLABELED_STR` (``"__unlabeled__"``) when labels are strings.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "UNLABELED",
    "UNLABELED_STR",
    "DomainAwareMixin",
    "TransferLearningWarning",
    "check_sample_domain",
    "source_mask",
    "target_mask",
    "unlabeled_mask",
]

#: Label of an unlabelled sample when class labels are integers (skada's).
UNLABELED = -1
#: Label of an unlabelled sample when class labels are strings.
UNLABELED_STR = "__unlabeled__"


class TransferLearningWarning(UserWarning):
    """A transfer-learning estimator changed course or fell back.

    Raised (as a warning) when, for instance, boosting for transfer finds a
    round no better than chance on the target samples and restarts or falls
    back to pooled training, or when a domain-adaptive model selection has too
    few labelled target samples to tell its candidates apart. The message says
    what happened and what the estimator did instead.
    """


def check_sample_domain(sample_domain, n_samples, *, input_name="sample_domain"):
    """Validate ``sample_domain`` and return it as a new int64 array.

    Parameters
    ----------
    sample_domain : array-like of int of shape (n_samples,) or None
        ``None`` gives all ``-1`` (every sample target).
    n_samples : int
        The number of samples it must describe.
    input_name : str, default="sample_domain"
        Name used in error messages.

    Returns
    -------
    sample_domain : ndarray of int64, shape (n_samples,)
        Always a new array; the input is never modified.

    Raises
    ------
    ValueError
        Wrong length or shape, zero entries (naming the first such sample).
    TypeError
        Non-integer dtype.

    Examples
    --------
    >>> from sklearn_mls.utils import check_sample_domain
    >>> check_sample_domain([1, 1, -1], 3).tolist()
    [1, 1, -1]
    >>> check_sample_domain(None, 2).tolist()
    [-1, -1]
    """
    if sample_domain is None:
        return np.full(n_samples, -1, dtype=np.int64)
    sd = np.asarray(sample_domain)
    if sd.ndim != 1:
        raise ValueError(
            f"{input_name} must be 1-D with one entry per sample, got shape {sd.shape}."
        )
    if sd.shape[0] != n_samples:
        raise ValueError(
            f"{input_name} has {sd.shape[0]} entries but there are {n_samples} samples."
        )
    if sd.dtype == bool or not np.issubdtype(sd.dtype, np.integer):
        raise TypeError(
            f"{input_name} must have an integer dtype (positive = source, negative "
            f"= target), got dtype {sd.dtype}."
        )
    zero = np.flatnonzero(sd == 0)
    if zero.size:
        raise ValueError(
            f"{input_name}[{zero[0]}] is 0; domains are positive (source) or "
            f"negative (target), never 0 ({zero.size} zero entries)."
        )
    return sd.astype(np.int64, copy=True)


def source_mask(sample_domain):
    """Boolean mask of source samples (``sample_domain > 0``)."""
    if sample_domain is None:
        raise ValueError("sample_domain=None has no source samples.")
    return np.asarray(sample_domain) > 0


def target_mask(sample_domain):
    """Boolean mask of target samples (``sample_domain < 0``)."""
    if sample_domain is None:
        raise ValueError("pass an array; sample_domain=None means all target.")
    return np.asarray(sample_domain) < 0


def unlabeled_mask(y):
    """Boolean mask of samples whose label is the unlabelled marker.

    Integer labels use :data:`UNLABELED` (-1), string labels
    :data:`UNLABELED_STR`; other label types have no unlabelled samples.
    """
    y = np.asarray(y)
    if y.dtype.kind in "iu":
        return y == UNLABELED
    if y.dtype.kind in "UO":
        return np.asarray([v == UNLABELED_STR or v is None for v in y.ravel()]).reshape(
            y.shape
        )
    if y.dtype.kind == "f":
        return y == UNLABELED
    return np.zeros(y.shape, dtype=bool)


class DomainAwareMixin:
    """Mixin for estimators whose ``fit`` uses ``sample_domain``.

    It requests ``sample_domain`` for ``fit`` at class level, so that with
    metadata routing enabled (``sklearn.set_config(enable_metadata_routing=
    True)``) a plain :class:`~sklearn.pipeline.Pipeline` or
    :class:`~sklearn.model_selection.GridSearchCV` passes it on without any
    ``set_fit_request`` call. The package never enables routing itself.
    """

    __metadata_request__fit = {"sample_domain": True}
