"""
Transfer with multiclass TrAdaBoost
===================================

A target sensor with few labelled objects (a static Velodyne-like HDL-64E)
borrows labelled objects from a source sensor (a Lynx-like mobile mapper).
We compare, for :math:`k` labelled target objects per class, AdaBoost on the
target samples alone, AdaBoost on source and target pooled, and
:class:`~sklearn_mls.MultiClassTrAdaBoostClassifier`, on global shape
features (fast; the thesis boosts on VoxNet features), and look at how
TrAdaBoost shifts weight between the domains.
"""

import numpy as np
import sklearn
from sklearn.ensemble import AdaBoostClassifier
from sklearn.metrics import f1_score
from sklearn.preprocessing import StandardScaler
from sklearn.tree import DecisionTreeClassifier

from sklearn_mls import GlobalShapeFeatures, MultiClassTrAdaBoostClassifier
from sklearn_mls.datasets import make_street_objects
from sklearn_mls.metrics import plot_learning_curves, plot_weight_drift

classes = ["car", "tree", "pole", "pedestrian", "traffic_sign"]
Xs, ys = make_street_objects(20, classes=classes, sensor="lynx", random_state=0)
Xt, yt = make_street_objects(14, classes=classes, sensor="hdl64e", random_state=1)
features = GlobalShapeFeatures(with_count=False).fit(Xs)
Fs, Ft = features.transform(Xs), features.transform(Xt)

# %%
# k labelled target objects per class, the rest of the target is the test set
# ---------------------------------------------------------------------------
rng = np.random.default_rng(0)
ks = [2, 4, 8]
scores = {"target-only": [], "pooled": [], "TrAdaBoost": []}
tree = DecisionTreeClassifier(max_depth=2)
for k in ks:
    train = np.concatenate(
        [rng.choice(np.flatnonzero(yt == c), k, replace=False) for c in classes]
    )
    test = np.setdiff1d(np.arange(len(yt)), train)
    F = np.vstack([Fs, Ft[train]])
    y = np.concatenate([ys, yt[train]])
    sd = np.r_[np.ones(len(ys), int), -np.ones(len(train), int)]
    scaler = StandardScaler().fit(F)
    models = {
        "target-only": AdaBoostClassifier(tree, n_estimators=50, random_state=0).fit(
            scaler.transform(Ft[train]), yt[train]
        ),
        "pooled": AdaBoostClassifier(tree, n_estimators=50, random_state=0).fit(
            scaler.transform(F), y
        ),
        "TrAdaBoost": MultiClassTrAdaBoostClassifier(
            tree, n_estimators=50, random_state=0
        ).fit(scaler.transform(F), y, sample_domain=sd),
    }
    for name, model in models.items():
        pred = model.predict(scaler.transform(Ft[test]))
        scores[name].append(f1_score(yt[test], pred, average="macro"))
    print(f"k={k}: " + ", ".join(f"{n} {s[-1]:.3f}" for n, s in scores.items()))

ax = plot_learning_curves(ks, scores)
ax.set_title("macro F1 on the target sensor")

# %%
# Weight drift: how much of the total weight the source keeps per round
# ---------------------------------------------------------------------
ax = plot_weight_drift(models["TrAdaBoost"])

# %%
# The same model inside a pipeline, ``sample_domain`` routed
# ----------------------------------------------------------
from sklearn.pipeline import make_pipeline  # noqa: E402

from sklearn_mls import SegmentArray  # noqa: E402

X = SegmentArray.concatenate([Xs, Xt[train]])
with sklearn.config_context(enable_metadata_routing=True):
    pipe = make_pipeline(
        GlobalShapeFeatures(with_count=False),
        StandardScaler(),
        MultiClassTrAdaBoostClassifier(tree, n_estimators=50, random_state=0),
    ).fit(X, y, sample_domain=sd)
print("pipeline macro F1:", f1_score(yt[test], pipe.predict(Xt[test]), average="macro"))
