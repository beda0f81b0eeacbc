"""Test configuration of the conformance suites, in one place.

``TEST_PARAMS``: per-estimator constructor parameters that keep the common
checks fast (keyed by class name). ``EXPECTED_FAILED_CHECKS``: per-estimator
``{check_name: reason}`` for scikit-learn checks that cannot pass; every entry
carries a reason a reviewer would accept. Estimators not listed are built with
their defaults and must pass everything.
"""

from sklearn.linear_model import LogisticRegression

TEST_PARAMS = {
    # issue 5 (helper: BoF + two-step)
    "BagOfFeaturesEncoder": {"n_words": 8},
    "TwoStepHierarchicalClassifier": {
        "coarse_estimator": LogisticRegression(),
        "fine_estimator": LogisticRegression(),
        "cv": 3,
    },
}

EXPECTED_FAILED_CHECKS = {}
