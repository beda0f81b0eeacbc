"""Domain-aware model selection: target-only folds and target-only scores.

Splitters keep every source sample in training and fold only the labelled
target samples (the thesis' protocol); scorers score labelled target samples
only. All request ``sample_domain`` at class level, so with scikit-learn's
metadata routing enabled (``sklearn.set_config(enable_metadata_routing=True)``)
``GridSearchCV`` and ``cross_validate`` route it to them, as to the estimator.
They share skada's ``sample_domain`` convention (positive = source, negative =
target) and interoperate with skada's splitters and scorers.
:func:`duplicate_groups` gives identical segments one group id, so that
grouped folds never test on a copy of a training segment.

Examples
--------
>>> import numpy as np, sklearn
>>> from sklearn.metrics import f1_score
>>> from sklearn.model_selection import cross_validate
>>> from sklearn_mls import MultiClassTrAdaBoostClassifier
>>> from sklearn_mls.model_selection import StratifiedTargetKFold, make_target_scorer
>>> rng = np.random.RandomState(0)
>>> X = rng.normal(size=(90, 2)); y = (X[:, 0] > 0).astype(int)
>>> sd = np.r_[np.ones(60, int), -np.ones(30, int)]
>>> with sklearn.config_context(enable_metadata_routing=True):
...     res = cross_validate(
...         MultiClassTrAdaBoostClassifier(n_estimators=10, random_state=0), X, y,
...         cv=StratifiedTargetKFold(3),
...         scoring=make_target_scorer(f1_score, average="macro"),
...         params={"sample_domain": sd})
>>> res["test_score"].shape
(3,)
"""

from . import _split
from ._groups import duplicate_groups
from ._scorer import make_target_scorer

# the splitters
from ._split import *  # noqa: F403

__all__ = [*_split.__all__, "duplicate_groups", "make_target_scorer"]
