"""
From files to a classified LAS file with the command line
=========================================================

The surveyor's path, with the ``sklearn-mls`` command line only (called here
from Python through :func:`sklearn_mls._cli.main`, which is what the
``sklearn-mls`` script runs): write labelled objects as files in class
folders, ``train`` a model on them, ``predict`` the classes of a scan (LAS
in, LAS out, plus a per-object CSV) and look at the result.
"""

import csv
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sklearn_mls._cli import main
from sklearn_mls.datasets import (
    make_street_objects,
    make_street_scene,
    read_las,
    write_las,
)

work = Path(tempfile.mkdtemp())

# %%
# Inputs: labelled object files and a scan
# ----------------------------------------
# ``objects/<class>/<name>.xyz``, one object per file (any of .csv .txt .xyz
# .pts .npy .las .laz .bin), and a LAZ scan of a simulated street.
classes = ["car", "van", "tree", "pole", "pedestrian", "traffic_sign", "street_light"]
X, y = make_street_objects(5, classes=classes, sensor="lynx", random_state=0)
for i, (points, label) in enumerate(zip(X, y)):
    folder = work / "objects" / label
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / f"{label}_{i}.xyz", points[:, :3], fmt="%.3f")
scene = make_street_scene(length=15.0, random_state=3)
write_las(work / "street.laz", scene.points)

# %%
# ``sklearn-mls train objects/ -o model.skmls --features shape``
# --------------------------------------------------------------
# Global shape features and a random forest (``--features pfh`` is the
# thesis' PFH + bag of features; ``--classifier two-step`` its classifier).
main(
    [
        "train",
        str(work / "objects"),
        "-o",
        str(work / "model.skmls"),
        "--features",
        "shape",
    ]
)
main(["info", str(work / "model.skmls")])

# %%
# ``sklearn-mls predict street.laz --model model.skmls -o classified.laz``
# ------------------------------------------------------------------------
main(
    [
        "predict",
        str(work / "street.laz"),
        "--model",
        str(work / "model.skmls"),
        "-o",
        str(work / "classified.laz"),
    ]
)
with open(work / "classified_objects.csv", newline="") as fh:
    rows = list(csv.DictReader(fh))
for row in rows[:5]:
    print(row)

# %%
# The classified scan: a class per point, ground and unclassified kept
# --------------------------------------------------------------------
out = read_las(work / "classified.laz", attributes=["classification", "segment_id"])
names = np.array([out.class_names[int(c)] for c in out.attributes["classification"]])
print({n: int((names == n).sum()) for n in np.unique(names)})
rng = np.random.default_rng(0)
show = rng.choice(len(names), min(60_000, len(names)), replace=False)
fig, ax = plt.subplots(figsize=(9, 4))
for name in np.unique(names[show]):
    sel = show[names[show] == name]
    style = {"c": "0.85", "s": 0.2} if name in ("ground", "unclassified") else {"s": 1}
    ax.scatter(*out.points[sel, :2].T, label=name, **style)
ax.set_aspect("equal")
ax.legend(markerscale=8, fontsize=7, loc="upper right", ncol=2)
ax.set(xlabel="x (m)", ylabel="y (m)", title="predicted class per point (top view)")
