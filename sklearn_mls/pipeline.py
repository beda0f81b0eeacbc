"""The segment classifier that ``sklearn-mls train`` fits, as a library call.

:func:`make_segment_classifier` builds features -> scaler -> classifier for
segments in metres, z up. The command line builds its models with it, so a
model trained in Python equals the one the CLI trains with the same choices.
"""

from __future__ import annotations

from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

__all__ = [
    "CLASSIFIERS",
    "FEATURES",
    "make_classifier",
    "make_feature_steps",
    "make_segment_classifier",
]

#: Feature choices: ``auto`` is :class:`~sklearn_mls.SegmentFeatures`.
FEATURES = ("auto", "pfh", "shape", "voxnet")
#: Classifier choices: ``auto`` is a random forest of 300 trees.
CLASSIFIERS = ("auto", "rf", "et", "svm", "two-step")


def make_feature_steps(
    features="auto", *, random_state=0, n_jobs=None, n_words=50, epochs=8, device="cpu"
):
    """The feature steps of the segment classifier, as a list of estimators.

    Parameters
    ----------
    features : {"auto", "pfh", "shape", "voxnet"}, default="auto"
        ``"auto"``: :class:`~sklearn_mls.SegmentFeatures` with its defaults
        (its global shape part: the measured best on real mobile lidar and
        the most robust across scanners, and as fast as ``"shape"``).
        ``"pfh"``: the thesis' exact path, PFH
        with ``k=6`` neighbours and 5 bins (:class:`~sklearn_mls.PFHExtractor`)
        then a hard bag of features of ``n_words`` words
        (:class:`~sklearn_mls.BagOfFeaturesEncoder`). ``"shape"``:
        :class:`~sklearn_mls.GlobalShapeFeatures`. ``"voxnet"``: 32**3
        occupancy grids at 0.2 m (:class:`~sklearn_mls.VoxelGridTransformer`)
        then :class:`~sklearn_mls.VoxNetFeaturizer` (torch).
    random_state : int, RandomState instance or None, default=0
        Seed of every random step.
    n_jobs : int, default=None
        Threads of the descriptor stages.
    n_words : int, default=50
        Vocabulary size of ``"pfh"``.
    epochs : int, default=8
        VoxNet training epochs (``"voxnet"``).
    device : str, default="cpu"
        Torch device of VoxNet (``"voxnet"``).

    Returns
    -------
    steps : list of estimators

    Raises
    ------
    ValueError
        Unknown ``features``, or a CUDA ``device`` torch cannot see.
    ImportError
        ``"voxnet"`` without torch.
    """
    if features == "auto":
        from ._segment_features import SegmentFeatures

        return [SegmentFeatures(random_state=random_state, n_jobs=n_jobs)]
    if features == "pfh":
        from ._bof import BagOfFeaturesEncoder
        from ._pfh import PFHExtractor

        return [
            PFHExtractor(k=6, n_bins=5, n_jobs=n_jobs),
            BagOfFeaturesEncoder(n_words=n_words, random_state=random_state),
        ]
    if features == "shape":
        from ._shape import GlobalShapeFeatures

        return [GlobalShapeFeatures()]
    if features == "voxnet":
        from ._voxel import VoxelGridTransformer
        from .deep import VoxNetFeaturizer

        if str(device).startswith("cuda"):
            import torch

            if not torch.cuda.is_available():
                raise ValueError(f"device={device!r}: torch sees no CUDA GPU here.")
        return [
            VoxelGridTransformer(grid_size=32, resolution=0.2, n_jobs=n_jobs),
            VoxNetFeaturizer(
                max_epochs=epochs,
                random_state=random_state,
                train_split=None,
                device=device,
            ),
        ]
    raise ValueError(f"unknown features {features!r}; choose from {FEATURES}.")


def make_classifier(classifier="auto", *, random_state=0, n_jobs=None, groups=None):
    """The final classifier of the segment classifier.

    Parameters
    ----------
    classifier : {"auto", "rf", "et", "svm", "two-step"}, default="auto"
        ``"auto"``: a random forest of 300 trees. Chosen by measurement
        (``benchmarks/bench_real.py``): within noise of extra trees, gradient
        boosting and an SVM on real objects, and no alternative was better
        on every real row; its own probabilities (the trees' mean class
        shares) had a lower log-loss in cross-validation on real objects
        than sigmoid or isotonic calibration
        (:class:`~sklearn.calibration.CalibratedClassifierCV`; sigmoid was
        slightly better in simulated-to-real transfer, isotonic much worse),
        so they are used as they are. ``"rf"``: a random forest of 200 trees (the former
        default). ``"et"``: 300 extremely randomised trees. ``"svm"``: an RBF
        SVM (``C=10``) with sigmoid-calibrated probabilities. ``"two-step"``:
        :class:`~sklearn_mls.TwoStepHierarchicalClassifier`.
    random_state : int, RandomState instance or None, default=0
        Seed.
    n_jobs : int, default=None
        Parallel jobs of the forests.
    groups : dict of {str: list of str}, default=None
        Class groups of ``"two-step"`` (``None``: learnt).

    Returns
    -------
    estimator : classifier

    Raises
    ------
    ValueError
        Unknown ``classifier``.
    """
    if classifier in ("auto", "rf"):
        from sklearn.ensemble import RandomForestClassifier

        return RandomForestClassifier(
            n_estimators=300 if classifier == "auto" else 200,
            random_state=random_state,
            n_jobs=n_jobs,
        )
    if classifier == "et":
        from sklearn.ensemble import ExtraTreesClassifier

        return ExtraTreesClassifier(
            n_estimators=300, random_state=random_state, n_jobs=n_jobs
        )
    if classifier == "svm":
        from sklearn.calibration import CalibratedClassifierCV
        from sklearn.svm import SVC

        # calibrated probabilities (SVC(probability=True) is deprecated)
        return CalibratedClassifierCV(SVC(C=10.0), cv=3, ensemble=False)
    if classifier == "two-step":
        from ._hierarchical import TwoStepHierarchicalClassifier

        return TwoStepHierarchicalClassifier(
            groups=groups, random_state=random_state, n_jobs=n_jobs
        )
    raise ValueError(f"unknown classifier {classifier!r}; choose from {CLASSIFIERS}.")


def make_segment_classifier(
    features="auto",
    classifier="auto",
    *,
    random_state=0,
    n_jobs=None,
    n_words=50,
    groups=None,
    epochs=8,
    device="cpu",
    final_estimator=None,
):
    """Build the segment classifier ``sklearn-mls train`` fits.

    Features -> :class:`~sklearn.preprocessing.StandardScaler` -> classifier,
    for segments in metres with z up (a :class:`~sklearn_mls.SegmentArray`
    or a list of ``(n_points, >=3)`` arrays).

    Parameters
    ----------
    features : {"auto", "pfh", "shape", "voxnet"}, default="auto"
        See :func:`make_feature_steps`; ``"pfh"`` is the thesis' exact PFH
        ``k=6`` + bag-of-features path.
    classifier : {"auto", "rf", "et", "svm", "two-step"}, default="auto"
        See :func:`make_classifier`.
    random_state : int, RandomState instance or None, default=0
        Seed of every random step: equal seeds, equal models.
    n_jobs : int, default=None
        Parallel jobs / threads of the stages.
    n_words : int, default=50
        Bag-of-features vocabulary of ``features="pfh"``.
    groups : dict of {str: list of str}, default=None
        Class groups of ``classifier="two-step"``.
    epochs : int, default=8
        VoxNet epochs (``features="voxnet"``).
    device : str, default="cpu"
        Torch device of VoxNet (``features="voxnet"``).
    final_estimator : estimator, default=None
        Replaces the classifier (e.g. a transfer-learning booster).

    Returns
    -------
    model : sklearn.pipeline.Pipeline
        Unfitted.

    Examples
    --------
    >>> from sklearn_mls.datasets import make_street_objects
    >>> from sklearn_mls.pipeline import make_segment_classifier
    >>> X, y = make_street_objects(
    ...     6, classes=["car", "pole", "tree"], random_state=0)
    >>> model = make_segment_classifier().fit(X, y)
    >>> [name for name, _ in model.steps]
    ['segmentfeatures', 'standardscaler', 'randomforestclassifier']
    >>> model.predict_proba(X[:2]).shape
    (2, 3)
    """
    steps = make_feature_steps(
        features,
        random_state=random_state,
        n_jobs=n_jobs,
        n_words=n_words,
        epochs=epochs,
        device=device,
    )
    if final_estimator is None:
        final_estimator = make_classifier(
            classifier, random_state=random_state, n_jobs=n_jobs, groups=groups
        )
    return make_pipeline(*steps, StandardScaler(), final_estimator)
