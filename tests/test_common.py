"""Common conformance checks over every public estimator of the package.

Estimators are discovered automatically (``all_estimators``): one added later
is checked without editing this file. 2-D-input estimators run scikit-learn's
``parametrize_with_checks``; segment-input estimators run the package's own
suite. Fast constructor parameters and the expected-failures dict live in
``sklearn_mls/utils/_test_common.py``.
"""

import inspect

from sklearn.utils.estimator_checks import parametrize_with_checks

import sklearn_mls
from sklearn_mls.utils._test_common import EXPECTED_FAILED_CHECKS, TEST_PARAMS
from sklearn_mls.utils.discovery import all_estimators
from sklearn_mls.utils.estimator_checks import parametrize_with_segment_checks


def _instances(type_filter):
    return [
        cls(**TEST_PARAMS.get(name, {})) for name, cls in all_estimators(type_filter)
    ]


def _expected_failed_checks(estimator):
    return EXPECTED_FAILED_CHECKS.get(type(estimator).__name__, {})


@parametrize_with_checks(
    _instances("array"), expected_failed_checks=_expected_failed_checks
)
def test_sklearn_compatible_estimator(estimator, check):
    check(estimator)


@parametrize_with_segment_checks(_instances("segment"))
def test_segment_estimator(estimator, check):
    check(estimator)


def test_every_public_estimator_is_discovered():
    discovered = {name for name, _ in all_estimators()}
    public = {
        name
        for name in sklearn_mls.__all__
        if inspect.isclass(obj := getattr(sklearn_mls, name))
        and hasattr(obj, "get_params")
    }
    assert public, "no public estimator found"
    assert public <= discovered, public - discovered


def test_expected_failures_have_reasons():
    names = {name for name, _ in all_estimators()}
    for est_name, failures in EXPECTED_FAILED_CHECKS.items():
        assert est_name in names, f"{est_name} in EXPECTED_FAILED_CHECKS does not exist"
        for check, reason in failures.items():
            assert isinstance(reason, str) and len(reason) > 20, (est_name, check)
