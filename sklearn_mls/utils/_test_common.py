"""Test configuration of the conformance suites, in one place.

``TEST_PARAMS``: per-estimator constructor parameters that keep the common
checks fast (keyed by class name). ``EXPECTED_FAILED_CHECKS``: per-estimator
``{check_name: reason}`` for scikit-learn checks that cannot pass; every entry
carries a reason a reviewer would accept. Estimators not listed are built with
their defaults and must pass everything.
"""

from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LogisticRegression

from .._components import ConnectedComponentSegmenter

TEST_PARAMS = {
    # the checks' data are a few dozen standardised points, so link at 1.0
    # and keep every component
    "ConnectedComponentSegmenter": {"max_distance": 1.0, "min_points": 1},
    "SceneSegmenter": {
        "segmenter": ConnectedComponentSegmenter(max_distance=1.0, min_points=1)
    },
    # a small vocabulary: the checks' data sets have few descriptors
    "BagOfFeaturesEncoder": {"n_words": 8},
    "TwoStepHierarchicalClassifier": {
        "coarse_estimator": LogisticRegression(),
        "fine_estimator": LogisticRegression(),
        "cv": 3,
    },
    # small grids, and a small, fast net that still learns
    # check_classifiers_train's blobs (padded to a 12^3 grid)
    "VoxelGridTransformer": {"grid_size": 8, "resolution": 0.5},
    "VoxNetFeaturizer": {
        "max_epochs": 15,
        "lr": 0.01,
        "module__n_filters": 8,
        "module__n_hidden": 32,
        "module__dropout": 0.0,
        "random_state": 0,
        "n_threads": 1,
    },
    # few boosting rounds keep the checks fast
    "MultiClassTrAdaBoostClassifier": {"n_estimators": 5},
    # small forests, two candidate families and two folds keep the checks fast
    "DomainAdaptiveClassifier": {
        "estimator": RandomForestClassifier(n_estimators=5, random_state=0),
        "methods": ["target_only", "pooled"],
        "source_weights": [1.0],
        "cv": 2,
        "n_repeats": 1,
    },
    # tabular input through the small MLP feature
    # module; without sample_domain it trains as a plain classifier
    "CDANClassifier": {
        "module": "mlp",
        "module__hidden": (32,),
        "max_epochs": 15,
        "lr": 0.05,
        "discriminator_hidden": 8,
        "random_state": 0,
    },
}

EXPECTED_FAILED_CHECKS = {
    "OpenSetClassifier": {
        "check_sample_weight_equivalence_on_dense_data": (
            "the weights go to the wrapped classifier, by default a random "
            "forest, whose bootstrap draws samples rather than weights: a weight "
            "of 2 is not a repeated sample (scikit-learn expects the same of "
            "RandomForestClassifier); the novelty rule's neighbours count "
            "samples, not weights."
        ),
    },
    "CDANClassifier": {
        "check_no_attributes_set_in_init": (
            "skorch's NeuralNet.__init__ (the base class) sets history_, "
            "initialized_ and virtual_params_, and stores module__*/optimizer__* "
            "keyword parameters as attributes by design."
        ),
        "check_transformer_preserve_dtypes": (
            "transform returns the network's float32 activations for any input "
            "dtype: the torch modules compute in float32 (casting them up to "
            "float64 would only pretend a precision that is not there)."
        ),
    },
    "VoxNetFeaturizer": {
        "check_no_attributes_set_in_init": (
            "skorch's NeuralNet.__init__ (the base class) sets history_, "
            "initialized_ and virtual_params_, and stores module__*/optimizer__* "
            "keyword parameters as attributes by design."
        ),
        "check_do_not_raise_errors_in_init_or_set_params": (
            "skorch's NeuralNet.set_params re-initializes the component a "
            "parameter belongs to at once (e.g. callbacks=<int> rebuilds the "
            "callback list and fails); behaviour of the skorch base class."
        ),
    },
}
