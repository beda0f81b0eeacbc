"""
Voxel grids of street objects
=============================

:class:`~sklearn_mls.VoxelGridTransformer` turns each segment into a
:math:`G^3` occupancy grid (the thesis: :math:`G = 32` voxels of 0.2 m, a
6.4 m cube), the input of VoxNet. Bottom centring puts every object on the
grid's floor, so heights stay comparable; ``n_rotations`` makes rotated
copies for augmentation on the fly.
"""

import matplotlib.pyplot as plt
import numpy as np

from sklearn_mls import VoxelGridTransformer
from sklearn_mls.datasets import make_street_objects

classes = ["car", "tree", "street_light", "pedestrian"]
X, y = make_street_objects(1, classes=classes, sensor="lynx", random_state=2)
grids = VoxelGridTransformer(grid_size=32, resolution=0.2).fit_transform(X)
print(grids.shape, grids.dtype, "occupied voxels:", grids.reshape(len(X), -1).sum(1))

# %%
# Occupied voxels, one object per panel
# -------------------------------------
G = 12  # a coarser grid draws faster
coarse = VoxelGridTransformer(
    grid_size=G, resolution=0.6, out_of_grid="clip"
).fit_transform(X)
fig = plt.figure(figsize=(12, 3.5))
for i, (grid, label) in enumerate(zip(coarse, y)):
    ax = fig.add_subplot(1, len(X), i + 1, projection="3d")
    ax.voxels(grid[0] > 0, facecolors="tab:blue", edgecolor="k", linewidth=0.1)
    ax.set_title(label)
    ax.set_axis_off()

# %%
# Rotated copies for augmentation
# -------------------------------
# With ``n_rotations`` the transformer returns lazy grids: the points are
# rotated about the vertical axis and voxelised per batch, never stored.
lazy = VoxelGridTransformer(grid_size=32, resolution=0.2, n_rotations=8).fit_transform(
    X
)
print(lazy)
car = np.stack([lazy.batch([0], rotations=r)[0, 0] for r in range(0, 8, 2)])
fig, axes = plt.subplots(1, 4, figsize=(10, 2.8))
for r, (ax, g) in enumerate(zip(axes, car)):
    ax.imshow(g.max(axis=2).T, origin="lower", cmap="Greys")
    ax.set_title(f"car, rotation {2 * r} of 8 (top view)")
    ax.set_axis_off()
