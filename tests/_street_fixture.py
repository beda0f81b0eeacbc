"""A small synthetic street scene with exact ground truth (a test fixture).

This is *not* the package's scanner simulator
(:func:`sklearn_mls.datasets.make_street_scene`, ray cast); it samples points
directly on the surfaces of a sloped, cambered street with curbs, raised
sidewalks, facades and simple objects (cars, poles, trees, pedestrians, signs),
so the ground filter and the segmenter can be tested and benchmarked
without the simulator, and at any size (``density`` scales the point count).

It lives with the tests, not in the installed package; the benchmarks import
it as ``tests._street_fixture`` (the repository root on ``sys.path``).
"""

from __future__ import annotations

import numpy as np
from sklearn.utils import Bunch, check_random_state

__all__ = ["synthetic_street"]


def _plane_z(x, y, slope, cross_slope, camber, road_half, curb, curve=0.0):
    """Terrain height: graded (vertical curve) street, cross slope, crown, curbs."""
    z = slope * x + 0.5 * curve * x * x + cross_slope * y
    ay = np.abs(y)
    on_road = ay <= road_half
    z = z + np.where(on_road, camber * (road_half - ay), 0.0)
    z = z + np.where(on_road, 0.0, curb + 0.02 * (ay - road_half))
    return z


class _Scene:
    """The pieces of a scene being sampled, and the shape samplers."""

    def __init__(self, rng, density, noise):
        self.rng = rng
        self.density = density
        self.noise = noise
        self.pieces, self.grounds, self.insts = [], [], []
        self.kinds, self.isolated = [], []

    def density_at(self, y):
        # points thin out away from the trajectory (the street's centre line)
        return self.density / (1.0 + (np.abs(y) / 6.0) ** 2)

    def add(self, pts, inst, kind=None, iso=True):
        pts = pts + self.rng.normal(scale=self.noise, size=pts.shape)
        self.pieces.append(pts)
        self.grounds.append(np.full(len(pts), inst < 0))
        self.insts.append(np.full(len(pts), inst, dtype=np.int64))
        if inst >= 0:
            self.kinds.append(kind)
            self.isolated.append(iso)

    def box(self, cx, cy, sx, sy, z0, h, yaw):
        rng = self.rng
        faces = []
        dens = self.density_at(cy)
        for w, hh, kind in ((sx, h, "x"), (sy, h, "y"), (sx, sy, "top")):
            n = max(8, rng.poisson(w * hh * dens))
            if kind == "top":
                u = rng.uniform(-sx / 2, sx / 2, n)
                v = rng.uniform(-sy / 2, sy / 2, n)
                z = np.full(n, z0 + h)
                faces.append(np.column_stack([u, v, z]))
                continue
            for s in (-1, 1):
                a = rng.uniform(-w / 2, w / 2, n)
                z = z0 + rng.uniform(0, h, n)
                if kind == "x":
                    faces.append(np.column_stack([a, np.full(n, s * sy / 2), z]))
                else:
                    faces.append(np.column_stack([np.full(n, s * sx / 2), a, z]))
        p = np.concatenate(faces)
        c, s_ = np.cos(yaw), np.sin(yaw)
        x = cx + c * p[:, 0] - s_ * p[:, 1]
        y = cy + s_ * p[:, 0] + c * p[:, 1]
        return np.column_stack([x, y, p[:, 2]])

    def cylinder(self, cx, cy, r, z0, h):
        rng = self.rng
        n = max(8, rng.poisson(2 * np.pi * r * h * self.density_at(cy)))
        t = rng.uniform(0, 2 * np.pi, n)
        return np.column_stack(
            [cx + r * np.cos(t), cy + r * np.sin(t), z0 + rng.uniform(0, h, n)]
        )

    def blob(self, cx, cy, cz, rx, rz, fill=1.5):
        rng = self.rng
        n = max(8, rng.poisson(4 * np.pi * rx * rz * self.density_at(cy) * fill))
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        rad = rng.uniform(0.7, 1.0, n)[:, None]
        return np.array([cx, cy, cz]) + v * rad * np.array([rx, rx, rz])

    def bunch(self):
        points = np.concatenate(self.pieces)
        ground = np.concatenate(self.grounds)
        instance = np.concatenate(self.insts)
        perm = self.rng.permutation(len(points))
        return Bunch(
            points=points[perm],
            ground=ground[perm],
            instance=instance[perm],
            kinds=np.array(self.kinds, dtype=object),
            isolated=np.array(self.isolated, dtype=bool),
        )


def _add_ground(sc, length, half, road_half, curb, ground_z):
    """Road and sidewalks (rejection-sampled to the density profile), curbs."""
    rng = sc.rng
    area = length * 2 * half
    n_try = rng.poisson(area * sc.density)
    gx = rng.uniform(0, length, n_try)
    gy = rng.uniform(-half, half, n_try)
    keep = rng.uniform(size=n_try) < sc.density_at(gy) / sc.density
    gx, gy = gx[keep], gy[keep]
    sc.add(np.column_stack([gx, gy, ground_z(gx, gy)]), -1)
    # curb faces (vertical, 0.15 m): ground too
    for side in (-1, 1):
        n = rng.poisson(length * curb * sc.density)
        cx = rng.uniform(0, length, n)
        cy = np.full(n, side * road_half)
        cz = ground_z(cx, cy * 0.999) + rng.uniform(0, curb, n)
        sc.add(np.column_stack([cx, cy, cz]), -1)


def _add_facades(sc, length, half, ground_z, next_id):
    rng = sc.rng
    for side in (-1, 1):
        n = rng.poisson(length * 10.0 * sc.density_at(half) * 0.6)
        fx = rng.uniform(0, length, n)
        fz = rng.uniform(0, 10.0, n)
        fy = np.full(n, side * (half + 0.05))
        sc.add(
            np.column_stack([fx, fy, ground_z(fx, fy * 0.99) + fz]),
            next_id,
            "building",
            False,
        )
        next_id += 1
    return next_id


def _object_points(sc, kind, cx, cy, gz):
    """Points of one object of ``kind`` standing at ``(cx, cy)``, ground ``gz``."""
    rng = sc.rng
    if kind == "car":
        sx, sy, h = (
            rng.uniform(3.8, 4.8),
            rng.uniform(1.6, 1.9),
            rng.uniform(1.3, 1.6),
        )
        return sc.box(cx, cy, sx, sy, gz + 0.25, h, rng.uniform(-0.05, 0.05))
    if kind == "pole":
        return sc.cylinder(cx, cy, rng.uniform(0.06, 0.12), gz, rng.uniform(3, 8))
    if kind == "pedestrian":
        return sc.cylinder(cx, cy, rng.uniform(0.18, 0.25), gz, rng.uniform(1.5, 1.9))
    if kind == "traffic_sign":
        h = rng.uniform(2.0, 3.0)
        return np.concatenate(
            [
                sc.cylinder(cx, cy, 0.04, gz, h),
                sc.box(cx, cy, 0.6, 0.04, gz + h, 0.6, rng.uniform(0, np.pi)),
            ]
        )
    # tree: trunk + porous canopy
    h = rng.uniform(2.0, 3.5)
    rc = rng.uniform(1.5, 2.8)
    return np.concatenate(
        [
            sc.cylinder(cx, cy, rng.uniform(0.12, 0.25), gz, h + 0.5),
            sc.blob(cx, cy, gz + h + rc * 0.8, rc, rc * 0.9),
        ]
    )


def _add_objects(sc, length, half, road_half, n_objects, ground_z, next_id):
    """Objects placed at least 1 m apart: cars, poles, trees, pedestrians, signs."""
    rng = sc.rng
    placed = []  # (x, y, radius)
    kinds_cycle = ["car", "pole", "tree", "pedestrian", "traffic_sign"]
    tries = 0
    while len(placed) < n_objects and tries < 50 * n_objects:
        tries += 1
        kind = kinds_cycle[rng.randint(len(kinds_cycle))]
        if kind == "car":
            side = rng.choice([-1, 1])
            cy = side * rng.uniform(road_half - 1.6, road_half - 1.1)
            rad = 2.5
        elif kind == "pedestrian":
            cy = rng.choice([-1, 1]) * rng.uniform(road_half + 0.6, half - 0.6)
            rad = 0.4
        else:
            cy = rng.choice([-1, 1]) * rng.uniform(road_half + 0.5, half - 0.4)
            rad = 3.0 if kind == "tree" else 0.5
        cx = rng.uniform(rad, length - rad)
        if any(np.hypot(cx - px, cy - py) < rad + pr + 1.0 for px, py, pr in placed):
            continue
        placed.append((cx, cy, rad))
        gz = float(ground_z(np.array([cx]), np.array([cy]))[0])
        sc.add(_object_points(sc, kind, cx, cy, gz), next_id, kind, True)
        next_id += 1


def synthetic_street(
    length=60.0,
    *,
    density=120.0,
    n_objects=None,
    slope=-0.03,
    vertical_curve=0.0012,
    cross_slope=0.01,
    camber=0.02,
    road_half=3.5,
    sidewalk=3.0,
    curb=0.15,
    facades=True,
    noise=0.01,
    random_state=None,
):
    """Sample a street scene; returns a Bunch(points, ground, instance, kind).

    ``points`` (n, 3) in metres, ``ground`` bool, ``instance`` int (-1 for
    ground, facades get their own ids), ``kind`` a str array per instance id
    (``kinds[instance]``), ``isolated`` bool per instance (objects placed at
    least 1 m from any other object).
    """
    sc = _Scene(check_random_state(random_state), density, noise)
    half = road_half + sidewalk

    def ground_z(x, y):
        return _plane_z(
            x, y, slope, cross_slope, camber, road_half, curb, vertical_curve
        )

    _add_ground(sc, length, half, road_half, curb, ground_z)
    next_id = _add_facades(sc, length, half, ground_z, 0) if facades else 0
    if n_objects is None:
        n_objects = int(length / 4)
    _add_objects(sc, length, half, road_half, n_objects, ground_z, next_id)
    return sc.bunch()
