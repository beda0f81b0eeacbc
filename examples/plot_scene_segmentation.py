"""
Segmenting a simulated street scan
==================================

Simulate a short street scanned by a Lynx-like mobile mapper, remove the
ground with :class:`~sklearn_mls.GroundFilter` and cut the rest into objects
with :class:`~sklearn_mls.ConnectedComponentSegmenter`, both chained by
:class:`~sklearn_mls.SceneSegmenter`. Each point gets the index of its
segment (-1 for ground and discarded points), so classes predicted per
segment can be written back point by point.
"""

import matplotlib.pyplot as plt
import numpy as np

from sklearn_mls import SceneSegmenter
from sklearn_mls.datasets import make_street_scene
from sklearn_mls.metrics import plot_segments

scene = make_street_scene(length=20.0, random_state=3)
print(f"{len(scene.points):,} points; classes: {sorted(set(scene.labels))}")

# %%
# Ground filter and connected components (the thesis' 0.2 m, 500 points)
# ----------------------------------------------------------------------
segmenter = SceneSegmenter()
segments, index = segmenter.segment(scene.points)
print(f"{segmenter.ground_.sum():,} ground points, {len(segments)} segments")

# how well the ground filter matches the simulator's ground truth
agree = np.mean(segmenter.ground_ == scene.ground)
print(f"ground mask agrees with the ground truth on {agree:.1%} of the points")

# %%
# A top view: ground grey, every segment its own colour
# -----------------------------------------------------
rng = np.random.default_rng(0)
show = rng.choice(len(scene.points), 60_000, replace=False)
p, idx = scene.points[show], index[show]
fig, ax = plt.subplots(figsize=(9, 4))
ax.scatter(*p[idx < 0, :2].T, s=0.2, c="0.8")
ax.scatter(*p[idx >= 0, :2].T, s=0.5, c=idx[idx >= 0] % 20, cmap="tab20")
ax.set_aspect("equal")
ax.set(xlabel="x (m)", ylabel="y (m)", title="segments of the street (top view)")

# %%
# Each segment's majority ground-truth class
# ------------------------------------------
# The simulator knows the class of every point, so each segment can be named
# by the class most of its points carry: the labels a training set made from
# a classified scan would get (``sklearn-mls train SCAN.laz``).
order = np.argsort(index, kind="stable")
bounds = np.searchsorted(index[order], np.arange(len(segments) + 1))
majority = []
for i in range(len(segments)):
    values, counts = np.unique(
        scene.labels[order[bounds[i] : bounds[i + 1]]], return_counts=True
    )
    majority.append(values[counts.argmax()])
fig = plot_segments(segments, majority, max_segments=8, max_points=1500)
