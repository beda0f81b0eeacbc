"""The one module that imports scikit-learn's private helpers.

Everything else in the package imports these names from here, so a change in
scikit-learn's internals is mended in one place.
"""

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

# --- model selection: scorer protocol and metadata helpers ---
from sklearn.metrics._scorer import _BaseScorer, _cached_call  # noqa: E402
from sklearn.utils.metadata_routing import _raise_for_params  # noqa: E402
from sklearn.utils.validation import _check_method_params  # noqa: E402

__all__ += ["_BaseScorer", "_cached_call", "_check_method_params", "_raise_for_params"]

# --- CDANClassifier: skorch nets shadow BaseEstimator._validate_params,
# so they validate their own constraints with this helper ---
from sklearn.utils._param_validation import (  # noqa: E402
    validate_parameter_constraints,
)

__all__ += ["validate_parameter_constraints"]
