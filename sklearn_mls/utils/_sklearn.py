"""The one module that imports scikit-learn's private helpers.

Everything else in the package imports these names from here, so a change in
scikit-learn's internals is mended in one place.
"""

import numbers

from sklearn.base import _fit_context
from sklearn.utils._indexing import _safe_indexing
from sklearn.utils._param_validation import (
    HasMethods,
    Interval,
    Options,
    StrOptions,
    validate_params,
)
from sklearn.utils.metadata_routing import _routing_enabled
from sklearn.utils.validation import _check_sample_weight, _num_samples

__all__ = [
    "N_JOBS",
    "HasMethods",
    "Interval",
    "Options",
    "StrOptions",
    "_check_sample_weight",
    "_fit_context",
    "_num_samples",
    "_routing_enabled",
    "_safe_indexing",
    "validate_params",
]

#: the ``n_jobs`` constraint of every estimator: None, >= 1, or <= -1 (all
#: cores, joblib's rule); 0 means nothing and is refused by name at ``fit``
N_JOBS = [
    None,
    Interval(numbers.Integral, 1, None, closed="left"),
    Interval(numbers.Integral, None, -1, closed="right"),
]

# --- model selection: scorer protocol and metadata helpers; the scorer's
# names load on first use (they import all of sklearn.metrics, which the
# estimators and the command line's predict never need) ---
from sklearn.utils.metadata_routing import _raise_for_params  # noqa: E402
from sklearn.utils.validation import _check_method_params  # noqa: E402

from ._lazy import lazy_attributes  # noqa: E402

_LAZY = {name: "sklearn.metrics._scorer" for name in ("_BaseScorer", "_cached_call")}
__all__ += ["_check_method_params", "_raise_for_params", *_LAZY]
__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)

# --- CDANClassifier: skorch nets shadow BaseEstimator._validate_params,
# so they validate their own constraints with this helper ---
from sklearn.utils._param_validation import (  # noqa: E402
    validate_parameter_constraints,
)

__all__ += ["validate_parameter_constraints"]
