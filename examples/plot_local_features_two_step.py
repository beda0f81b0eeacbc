"""
PFH, bag of features and the two-step classifier
================================================

The thesis' Chapter 3 path on a few simulated objects: point feature
histograms (PFH, :math:`k = 6` neighbours, 125 bins) at every point, a bag of
features over a small vocabulary, then one-step and two-step classification
(the pole-like classes grouped) compared class by class. With so few objects
the numbers are noisy; ``benchmarks/bench_chapter3.py`` runs the full
experiment.
"""

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from sklearn_mls import (
    BagOfFeaturesEncoder,
    PFHExtractor,
    TwoStepHierarchicalClassifier,
)
from sklearn_mls.datasets import make_street_objects
from sklearn_mls.metrics import (
    cross_val_report,
    plot_confusion_matrix,
    plot_per_class_bars,
)

classes = ["tree", "car", "lamp_post", "traffic_sign", "street_light"]
X, y = make_street_objects(5, classes=classes, sensor="lynx", random_state=0)
print(f"{len(X)} objects, {X.n_points:,} points")

# %%
# Dense PFH descriptors, computed once
# ------------------------------------
# The descriptors do not depend on the labels, so they are computed once for
# all folds; the vocabulary is learnt inside each training fold.
D = PFHExtractor(k=6, n_bins=5).fit_transform(X)
print(f"{D.n_rows:,} descriptors of {D.n_columns} bins")

# %%
# One-step and two-step classification, 3-fold cross-validation
# -------------------------------------------------------------
cv = StratifiedKFold(3, shuffle=True, random_state=0)


def pipeline(classifier):
    return make_pipeline(
        BagOfFeaturesEncoder(
            n_words=20, max_descriptors=20_000, n_init=1, random_state=0
        ),
        StandardScaler(),
        classifier,
    )


one = cross_val_report(
    pipeline(RandomForestClassifier(100, random_state=0)), D, y, cv=cv, labels=classes
)
two = cross_val_report(
    pipeline(
        TwoStepHierarchicalClassifier(
            groups={"pole-like": ["lamp_post", "traffic_sign", "street_light"]},
            random_state=0,
        )
    ),
    D,
    y,
    cv=cv,
    labels=classes,
)
print("one-step\n" + one.report.to_string())
print("two-step\n" + two.report.to_string())
print(two.summary())

# %%
# Per-class recall of both, and the two-step confusion matrix
# -----------------------------------------------------------
ax = plot_per_class_bars(
    {"one-step": one.report, "two-step": two.report}, metric="recall"
)
ax.set_title("per-class recall, PFH + bag of features + random forest")

# %%
ax = plot_confusion_matrix(y, np.asarray(list(two.y_pred)), labels=classes)
ax.set_title("two-step, rows true, columns predicted")
