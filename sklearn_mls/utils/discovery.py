"""Discovery of the public estimators (like ``sklearn.utils.all_estimators``)."""

from __future__ import annotations

import inspect
import pkgutil
from importlib import import_module
from operator import itemgetter

from sklearn.base import BaseEstimator

from ..base import SegmentInputMixin

__all__ = ["all_estimators", "is_segment_estimator"]

_SKIP_MODULES = ("tests", "_cli", "estimator_checks")


def is_segment_estimator(estimator):
    """True when ``estimator`` (class or instance) takes segments as ``X``."""
    cls = estimator if inspect.isclass(estimator) else type(estimator)
    return issubclass(cls, SegmentInputMixin)


def all_estimators(type_filter=None):
    """List every public estimator class defined in ``sklearn_mls``.

    Walks all modules of the package (so an estimator added later is found
    without registering it), keeping public, concrete ``BaseEstimator``
    subclasses defined in the package.

    Parameters
    ----------
    type_filter : {"segment", "array"} or None, default=None
        ``"segment"`` keeps segment-input estimators, ``"array"`` the others
        (2-D input, checked by scikit-learn's ``check_estimator``).

    Returns
    -------
    list of (name, class) tuples, sorted by name.
    """
    import sklearn_mls

    found = {}
    for info in pkgutil.walk_packages(sklearn_mls.__path__, prefix="sklearn_mls."):
        if any(part in _SKIP_MODULES for part in info.name.split(".")):
            continue
        module = import_module(info.name)
        for name, cls in list(vars(module).items()):
            if (
                not inspect.isclass(cls)
                or name.startswith("_")
                or not cls.__module__.startswith("sklearn_mls")
                or not issubclass(cls, BaseEstimator)
                or inspect.isabstract(cls)
                or name.endswith("Mixin")
            ):
                continue
            found[name] = cls
    estimators = sorted(found.items(), key=itemgetter(0))
    if type_filter == "segment":
        return [(n, c) for n, c in estimators if is_segment_estimator(c)]
    if type_filter == "array":
        return [(n, c) for n, c in estimators if not is_segment_estimator(c)]
    if type_filter is not None:
        raise ValueError(
            f"type_filter must be 'segment', 'array' or None, got {type_filter!r}"
        )
    return estimators
