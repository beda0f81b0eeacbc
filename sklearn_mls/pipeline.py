"""The segment classifier that ``sklearn-mls train`` fits, as a library call.

:func:`make_segment_classifier` builds features -> scaler -> classifier for
segments in metres, z up. The command line builds its models with it, so a
model trained in Python equals the one the CLI trains with the same choices.
"""

from __future__ import annotations

__all__ = [
    "CLASSIFIERS",
    "FEATURES",
    "make_classifier",
    "make_feature_steps",
    "make_segment_classifier",
    "make_transfer_classifier",
    "TRANSFER_METHODS",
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
        (its global shape part and its surface part, the normals and surface
        variation of 20-point neighbourhoods: within 0.01 of the best set
        measured on real mobile lidar, and the best from simulated objects to
        real street frames, where the richer sets lose).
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
        so they are used as they are. Its classes are not reweighted:
        ``class_weight="balanced"`` lifted the macro-F1 of grouped 5-fold
        cross-validation on real LiDARNet objects from 0.967 to 0.971 (5
        splits), but on simulated HDL-64E objects it weighs the ``other``
        objects (five times as many as those of each class) down to one
        class's share, and the per-point vehicle F1 on the real
        SemanticKITTI frame fell from 0.92 to 0.71 (5 simulator seeds).
        ``"rf"``: a random forest of 200 trees (the former default).
        ``"et"``: 300 extremely randomised trees. ``"svm"``: an RBF SVM
        (``C=10``) with sigmoid-calibrated probabilities. ``"two-step"``:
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
    open_set=True,
    min_probability=0.25,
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
        Replaces the classifier (e.g. a transfer-learning booster); used as
        given (``open_set`` does not wrap it).
    open_set : bool, default=True
        Wrap the classifier in an :class:`~sklearn_mls.OpenSetClassifier`
        (novelty rule with its defaults, no probability threshold): segments
        far from every training segment in feature space get ``"unknown"``.
        Measured in 5-fold cross-validation on real LiDARNet objects (objects
        saved twice kept in one fold), it rejected none of them (macro-F1
        unchanged, 0.965).
    min_probability : float in [0, 1], default=0.25
        Probability rule of the :class:`~sklearn_mls.OpenSetClassifier`
        (``open_set=True`` only): a segment whose most likely class has a
        probability below this gets ``"unknown"``. It only acts on models
        with many classes (a 4-class model's top probability is never below
        0.25). A model trained on simulated HDL-64E objects (16 classes and
        ``other``) spreads its votes on segments it has not seen the like
        of, such as pieces of a building; trained on 20 objects per class,
        this rule took the per-point vehicle F1 on real street frames from
        0.630 to 0.646 (pooled over five frames, mean of 5 simulator seeds),
        and on the SemanticKITTI frame from 0.76 to 0.80; trained on 120 per
        class (what ``sklearn-mls simulate objects`` writes), the model's
        votes are sharper and the rule changed no vehicle point of those
        frames. ``0`` turns it off.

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
    ['segmentfeatures', 'standardscaler', 'opensetclassifier']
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
        if open_set:
            from ._open_set import OpenSetClassifier

            final_estimator = OpenSetClassifier(
                final_estimator,
                min_probability=min_probability,
                random_state=random_state,
            )
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(*steps, StandardScaler(), final_estimator)


#: Transfer methods of :func:`make_transfer_classifier` (and ``train --method``).
TRANSFER_METHODS = (
    "auto",
    "pooled",
    "target-only",
    "self-training",
    "tradaboost",
    "cdan",
)


def make_transfer_classifier(
    method="auto",
    features="auto",
    *,
    random_state=0,
    n_jobs=None,
    n_words=50,
    epochs=8,
    device="cpu",
):
    """Build the model ``sklearn-mls train SOURCE --target TARGET`` fits.

    Fit it with ``fit(X, y, sample_domain=...)`` under metadata routing
    (positive domains are source, negative target; unlabelled target samples
    carry :data:`~sklearn_mls.UNLABELED_STR`); the result predicts the union
    of the source and target classes.

    Parameters
    ----------
    method : {"auto", "pooled", "target-only", "self-training", "tradaboost", \
"cdan"}, default="auto"
        ``"auto"``: :class:`~sklearn_mls.DomainAdaptiveClassifier`, which
        picks among target-only, pooled with a tuned source weight, feature
        alignment, CORAL, TrAdaBoost and self-training by cross-validation on
        the labelled target samples only (a guard against negative
        transfer). ``"pooled"``, ``"target-only"``, ``"self-training"``: that
        candidate family alone (still tuned by the same cross-validation).
        ``"tradaboost"``: :class:`~sklearn_mls.MultiClassTrAdaBoostClassifier`.
        ``"cdan"``: 32**3 voxel grids at 0.2 m and
        :class:`~sklearn_mls.CDANClassifier` end to end (``features`` is
        ignored).
    features : {"auto", "pfh", "shape", "voxnet"}, default="auto"
        Feature steps (:func:`make_feature_steps`).
    random_state : int, RandomState instance or None, default=0
    n_jobs : int, default=None
    n_words, epochs, device
        As in :func:`make_segment_classifier`: VoxNet's with ``features=
        "voxnet"``, CDAN's for ``"cdan"``.

    Returns
    -------
    model : sklearn.pipeline.Pipeline
        Unfitted; its last step requests ``sample_domain``.

    Examples
    --------
    >>> import numpy as np, sklearn
    >>> from sklearn_mls import SegmentArray
    >>> from sklearn_mls.datasets import make_street_objects
    >>> from sklearn_mls.pipeline import make_transfer_classifier
    >>> Xs, ys = make_street_objects(6, classes=["car", "pole"], random_state=0)
    >>> Xt, yt = make_street_objects(
    ...     3, classes=["car", "pole"], sensor="hdl64e", random_state=1)
    >>> X = SegmentArray.concatenate([Xs, Xt])
    >>> domain = np.r_[np.ones(len(ys)), -np.ones(len(yt))].astype(int)
    >>> model = make_transfer_classifier("pooled")
    >>> with sklearn.config_context(enable_metadata_routing=True):
    ...     _ = model.fit(X, np.r_[ys, yt], sample_domain=domain)
    >>> model[-1].best_method_
    'pooled'
    """
    if method not in TRANSFER_METHODS:
        raise ValueError(
            f"unknown transfer method {method!r}; choose from {TRANSFER_METHODS}."
        )
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if method == "cdan":
        from ._voxel import VoxelGridTransformer
        from .deep import CDANClassifier

        return make_pipeline(
            VoxelGridTransformer(grid_size=32, resolution=0.2, n_jobs=n_jobs),
            CDANClassifier(max_epochs=epochs, random_state=random_state, device=device),
        )
    shared = {"random_state": random_state, "n_jobs": n_jobs, "n_words": n_words}
    steps = make_feature_steps(features, epochs=epochs, device=device, **shared)
    if method == "tradaboost":
        from ._tradaboost import MultiClassTrAdaBoostClassifier

        final = MultiClassTrAdaBoostClassifier(random_state=random_state)
    else:
        from ._domain_adaptive import DomainAdaptiveClassifier
        from ._open_set import OpenSetClassifier

        methods = None if method == "auto" else [method.replace("-", "_")]
        # every candidate's model carries the probability rule of the model
        # ``train`` builds without a target; not its novelty rule: a target
        # far from the source (airborne -> mobile) would be novel throughout
        base = OpenSetClassifier(
            make_classifier("auto", random_state=random_state, n_jobs=n_jobs),
            min_probability=0.25,
            novelty=None,
            random_state=random_state,
        )
        final = DomainAdaptiveClassifier(
            base,
            methods=methods,
            random_state=random_state,
            n_jobs=n_jobs,
        )
    return make_pipeline(*steps, StandardScaler(), final)
