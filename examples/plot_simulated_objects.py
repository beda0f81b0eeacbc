"""
Simulated street objects from two sensors
=========================================

Renders a few objects of every class as the two built-in sensors see them:
a static spinning HDL-64E-like sensor (sparse, one-sided, tops cut off close
to the sensor) and a Lynx-like mobile mapper driving past (dense, multi-view
strips), plus a short street scene coloured by class. Object colour is
height. Run as ``python examples/plot_simulated_objects.py [OUT_DIR]``; PNGs
go to ``benchmarks/results/`` by default.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sklearn_mls.datasets import (  # noqa: E402
    CLASSES,
    make_street_objects,
    make_street_scene,
)


def plot_sensor(sensor, n_per_class=2, random_state=0, max_points=5000):
    X, y, meta = make_street_objects(
        n_per_class, sensor=sensor, random_state=random_state, return_metadata=True
    )
    ncol = 8
    nrow = int(np.ceil(len(X) / ncol))
    fig = plt.figure(figsize=(2.6 * ncol, 2.8 * nrow))
    rng = np.random.default_rng(0)
    for i in range(len(X)):
        p = X[i]
        if len(p) > max_points:
            p = p[rng.choice(len(p), max_points, replace=False)]
        ax = fig.add_subplot(nrow, ncol, i + 1, projection="3d")
        ax.scatter(
            p[:, 0], p[:, 1], p[:, 2], c=p[:, 2], s=0.5, cmap="viridis", linewidths=0
        )
        # equal aspect: a cube around the object
        c = 0.5 * (p.max(0) + p.min(0))
        r = 0.5 * float(np.max(p.max(0) - p.min(0))) + 0.1
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(max(0, c[2] - r), max(0, c[2] - r) + 2 * r)
        # look from the sensor's side
        sx, sy = meta.sensor_x[i], meta.sensor_y[i]
        ax.view_init(elev=15, azim=np.degrees(np.arctan2(sy, sx)) + 30)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        ax.set_title(
            f"{y[i]}\n{meta.n_points[i]} pts, {meta.distance[i]:.0f} m", fontsize=8
        )
    fig.suptitle(f"make_street_objects(sensor={sensor!r})", fontsize=12)
    fig.tight_layout()
    return fig


def plot_scene(length=40.0, sensor="lynx", random_state=2, max_points=200_000):
    """A street scene coloured by its per-point class: oblique and top views."""
    sc = make_street_scene(length, sensor=sensor, random_state=random_state)
    p = sc.points
    rng = np.random.default_rng(0)
    idx = rng.choice(len(p), min(len(p), max_points), replace=False)
    labs = sc.labels[idx]
    names = sorted(set(labs))
    cmap = plt.get_cmap("tab20")
    col = np.array([cmap(names.index(lb) % 20) for lb in labs])
    fig = plt.figure(figsize=(14, 11))
    ax = fig.add_subplot(2, 1, 1, projection="3d")
    ax.scatter(p[idx, 0], p[idx, 1], p[idx, 2], c=col, s=0.2, linewidths=0)
    ax.set_box_aspect((np.ptp(p[:, 0]), np.ptp(p[:, 1]), 3 * np.ptp(p[:, 2])))
    ax.view_init(elev=30, azim=-70)
    ax.set_title(f"make_street_scene({length:g}, sensor={sensor!r}): {len(p)} points")
    ax2 = fig.add_subplot(2, 1, 2)
    ax2.scatter(p[idx, 0], p[idx, 1], c=col, s=0.2, linewidths=0)
    ax2.plot(sc.trajectory.x, sc.trajectory.y, "k--", lw=0.8, label="trajectory")
    ax2.set_aspect("equal")
    for i, n in enumerate(names):
        ax2.scatter([], [], color=cmap(i % 20), label=n)
    ax2.legend(
        markerscale=3,
        fontsize=7,
        ncol=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.08),
    )
    fig.tight_layout()
    return fig


def main(out_dir=None):
    out_dir = Path(out_dir or Path(__file__).parents[1] / "benchmarks" / "results")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for sensor in ("hdl64e", "lynx"):
        fig = plot_sensor(sensor)
        path = out_dir / f"simulated_objects_{sensor}.png"
        fig.savefig(path, dpi=70)
        plt.close(fig)
        paths.append(path)
    fig = plot_scene()
    path = out_dir / "simulated_scene_lynx.png"
    fig.savefig(path, dpi=70)
    plt.close(fig)
    paths.append(path)
    return paths


if __name__ == "__main__":
    assert len(CLASSES) == 16
    for p in main(sys.argv[1] if len(sys.argv) > 1 else None):
        print(p)
