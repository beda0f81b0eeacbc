"""A simulated street scanned along a trajectory (ground truth for segmentation).

The street runs along +x from 0 to ``length``: a cambered, gently sloping
road, curbs, sidewalks, facades with gaps (alleys or driveways with terrain and
a back wall), parked vehicles along both road edges, and street furniture and
trees in a line on each sidewalk, plus pedestrians. The sensor vehicle drives
along the right-hand lane (y < 0) in +x and the sensor scans with its true beam
pattern; every beam's first hit is kept (see :mod:`._simulate`).

Examples
--------
>>> from sklearn_mls.datasets import make_street_scene
>>> scene = make_street_scene(length=20.0, random_state=0)
>>> scene.points.shape[1], bool(scene.ground.any())
(3, True)
>>> bool(((scene.instance >= 0) == ~scene.ground & (scene.labels != "building")).all())
True
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.utils import Bunch

from ..utils._progress import progress
from ..utils._spatial import morton_codes
from ._sim_clutter import OTHER, build_clutter
from ._sim_models import CLASSES, VEHICLES, build_model, place
from ._sim_params import check_flag, seed_from
from ._sim_parts import stretch_x
from ._sim_raycast import (
    SceneIndex,
    chunk_order,
    rows_extent,
    transform_rows,
    triangle_rows,
)
from ._sim_sensors import get_sensor, intensity

__all__ = ["GROUND_CLASSES", "make_street_scene"]

GROUND_CLASSES = ("road", "curb", "sidewalk", "terrain")
SCENE_CLASSES = GROUND_CLASSES + CLASSES + (OTHER,)
_VEHICLE_P = np.array([0.42, 0.12, 0.1, 0.2, 0.08, 0.08])
_FURNITURE = (
    "tree",
    "street_light",
    "lamp_post",
    "pole",
    "traffic_sign",
    "pillar",
    "traffic_light",
)
_FURNITURE_P = np.array([0.38, 0.16, 0.1, 0.12, 0.16, 0.03, 0.05])


class _Street:
    """Cross-section and height of the ground surfaces."""

    def __init__(self, rng, length, road_width, sidewalk_width):
        self.length = length
        self.rw = road_width if road_width is not None else rng.uniform(8.0, 11.0)
        self.sw = (
            sidewalk_width if sidewalk_width is not None else rng.uniform(2.0, 4.0)
        )
        self.camber = rng.uniform(0.015, 0.03)
        self.slope = rng.uniform(-0.02, 0.02)
        self.curb_h = rng.uniform(0.1, 0.16)
        self.curb_w = 0.15
        self.side_slope = 0.02  # sidewalks fall towards the road

    def road_z(self, x, y):
        return self.slope * x + self.camber * (self.rw / 2 - np.abs(y))

    def walk_z(self, x, y):
        edge = self.rw / 2 + self.curb_w
        return self.slope * x + self.curb_h + self.side_slope * (np.abs(y) - edge)

    @property
    def back(self):
        """|y| of the sidewalk's back edge (the facade line)."""
        return self.rw / 2 + self.curb_w + self.sw


def _strip(x, y0, y1, zfun, n_y=1):
    """Triangles of a surface z(x, y) over x-steps and n_y cross-steps."""
    ys = np.linspace(y0, y1, n_y + 1)
    X, Y = np.meshgrid(x, ys, indexing="ij")
    Z = zfun(X, Y)
    P = np.stack([X, Y, Z], axis=-1)
    a, b = P[:-1, :-1].reshape(-1, 3), P[1:, :-1].reshape(-1, 3)
    c, d = P[1:, 1:].reshape(-1, 3), P[:-1, 1:].reshape(-1, 3)
    return np.concatenate([a, a]), np.concatenate([b, c]), np.concatenate([c, d])


def _ground_pieces(st, rng, gaps):
    """Ground surfaces as (label, rows) pieces, each 5 m long."""
    pieces = []
    edges = np.arange(0.0, st.length + 5.0, 5.0)
    edges[-1] = st.length
    rw, cw = st.rw, st.curb_w
    for x0, x1 in zip(edges[:-1], edges[1:]):
        if x1 - x0 < 1e-6:
            continue
        x = np.linspace(x0, x1, 3)
        v = _strip(x, -rw / 2, rw / 2, st.road_z, n_y=4)
        pieces.append(("road", triangle_rows(*v, refl=rng.uniform(0.1, 0.25))))
        for s in (-1.0, 1.0):
            # curb: vertical face and top
            yr = s * rw / 2
            zr0, zr1 = st.road_z(x0, yr), st.road_z(x1, yr)
            zt0, zt1 = st.slope * x0 + st.curb_h, st.slope * x1 + st.curb_h
            face = triangle_rows(
                [(x0, yr, zr0), (x0, yr, zr0)],
                [(x1, yr, zr1), (x1, yr, zt1)],
                [(x1, yr, zt1), (x0, yr, zt0)],
                refl=0.45,
            )
            top = _strip(
                x,
                min(yr, yr + s * cw),
                max(yr, yr + s * cw),
                lambda X, Y: st.slope * X + st.curb_h,
            )
            pieces.append(
                ("curb", np.concatenate([face, triangle_rows(*top, refl=0.45)]))
            )
            ya, yb = sorted((s * (rw / 2 + cw), s * st.back))
            walk = _strip(x, ya, yb, st.walk_z, n_y=2)
            pieces.append(
                ("sidewalk", triangle_rows(*walk, refl=rng.uniform(0.25, 0.45)))
            )
    # terrain behind facade gaps
    for side, g0, g1 in gaps:
        ya, yb = sorted((side * st.back, side * (st.back + 8.0)))
        x = np.linspace(g0, g1, max(2, int(np.ceil((g1 - g0) / 2.5)) + 1))
        zb = st.walk_z(0.0, st.back)
        v = _strip(
            x,
            ya,
            yb,
            lambda X, Y, zb=zb: zb + st.slope * X + 0.05 * np.sin(X) * np.cos(Y),
            n_y=3,
        )
        pieces.append(
            ("terrain", triangle_rows(*v, refl=rng.uniform(0.3, 0.5), passp=0.0))
        )
    return pieces


def _facades(st, rng):
    """Facade patches along both sides; returns pieces and the gaps."""
    pieces, gaps = [], []
    for side in (-1.0, 1.0):
        x = 0.0
        while x < st.length:
            if rng.random() < 0.2:  # a gap: alley, driveway or garden
                g = rng.uniform(2.0, 6.0)
                x1 = min(st.length, x + g)
                gaps.append((side, x, x1))
                # back wall of the plot
                m = build_model("building", rng)
                rows = stretch_x(_facing(m, side), (x1 - x) / m.length)
                rows = transform_rows(
                    rows,
                    np.eye(3),
                    (
                        (x + x1) / 2,
                        side * (st.back + 8.0),
                        st.walk_z(0, st.back) + st.slope * (x + x1) / 2,
                    ),
                )
                pieces.append(("building", rows))
                x = x1
                continue
            m = build_model("building", rng)
            w = min(m.length, st.length - x)
            if w < 2.0:
                gaps.append((side, x, st.length))
                break
            rows = _facing(m, side)
            if w < m.length:
                rows = stretch_x(rows, w / m.length)
            xc = x + w / 2
            z = st.walk_z(xc, st.back) - 0.02
            # the wall's street face sits on the sidewalk's back edge
            rows = transform_rows(rows, np.eye(3), (xc, side * (st.back + 0.3), z))
            pieces.append(("building", rows))
            x += w
    return pieces, gaps


def _facing(model, side):
    """A facade model turned so that its street face looks at the road."""
    rot = np.eye(3) if side < 0 else np.diag([-1.0, -1.0, 1.0])
    return transform_rows(model.rows, rot, np.zeros(3))


def _line_objects(rng, st, labels, probs, y_line, gap_range, zfun, yaw_fn, density):
    """Place objects one after another along a line on the street."""
    out = []
    x = rng.uniform(0.0, gap_range[1])
    while x < st.length:
        label = labels[rng.choice(len(labels), p=probs)]
        m = build_model(label, rng)
        yaw = yaw_fn(label)
        rows, lo, hi = place(m, yaw)
        w = hi[0] - lo[0]
        xc = x + w / 2
        if xc + w / 2 > st.length:
            break
        y = y_line + rng.normal(0, 0.1)
        if rng.random() < density:
            z = zfun(xc, y)
            out.append((label, transform_rows(rows, np.eye(3), (xc, y, z)), m, yaw))
        x = xc + w / 2 + rng.uniform(*gap_range) / max(density, 0.05)
    return out


_WALK_CLUTTER = ("bin", "bench", "bikes", "cabinet", "bollards", "shelter", "bush")
_WALK_CLUTTER_P = np.array([0.25, 0.15, 0.2, 0.15, 0.1, 0.05, 0.1])
_BACK_CLUTTER = ("fence", "hedge", "wall", "vegetation")


def _clutter_objects(st, rng, gaps, objects, density):
    """Background clutter (class ``other``) placed where nothing else stands.

    Small street things on the sidewalks and fences, hedges, walls or
    vegetation across the gaps between facades; each is kept only if its
    footprint (plus 0.3 m) is clear of every object already placed.
    """
    boxes = [rows_extent(o[1]) for o in objects]
    out = []

    def free(lo, hi):
        for blo, bhi in boxes:
            if (lo[:2] - 0.3 < bhi[:2]).all() and (hi[:2] + 0.3 > blo[:2]).all():
                return False
        return True

    def add(kind, m, yaw, x, y, z):
        rows, lo, hi = place(m, yaw)
        lo, hi = lo + (x, y, z), hi + (x, y, z)
        if hi[0] > st.length or lo[0] < 0 or not free(lo, hi):
            return
        boxes.append((lo, hi))
        out.append((OTHER, transform_rows(rows, np.eye(3), (x, y, z)), m, yaw))

    edge = st.rw / 2 + st.curb_w
    for side in (-1.0, 1.0):
        n = rng.poisson(st.length / 10.0 * density)
        for _ in range(n):
            kind = _WALK_CLUTTER[rng.choice(len(_WALK_CLUTTER), p=_WALK_CLUTTER_P)]
            _, m = build_clutter(rng, kind)
            x = rng.uniform(0.0, st.length)
            y = side * rng.uniform(edge + 0.4, max(st.back - 0.6, edge + 0.5))
            yaw = rng.uniform(0, 2 * np.pi) if kind != "shelter" else 0.0
            add(kind, m, yaw, x, y, st.walk_z(x, y))
    for side, g0, g1 in gaps:
        if g1 - g0 < 1.5 or rng.random() > 0.7 * min(density, 1.0):
            continue
        kind = _BACK_CLUTTER[rng.integers(len(_BACK_CLUTTER))]
        _, m = build_clutter(rng, kind)
        if m.length > g1 - g0 - 0.4:
            continue
        x = 0.5 * (g0 + g1)
        y = side * (st.back + 0.3 + 0.5 * m.width)
        add(kind, m, 0.0 if side < 0 else np.pi, x, y, st.walk_z(x, st.back))
    return out


def _morton_sort(points, cell=0.1):
    """Permutation sorting points along a Morton (Z-order) curve.

    Points that share a ``cell`` keep their order (a stable sort).
    """
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    return np.argsort(morton_codes(points, cell=cell), kind="stable")


def _trajectory_rays(sensor, rng, st, lane_y, t0, t1):
    """Beams of the whole drive, generated per time window (a generator)."""
    v = sensor.speed
    z_of = lambda x: st.road_z(x, lane_y) + sensor.height  # noqa: E731
    if sensor.kind == "profile":
        dth = np.deg2rad(sensor.angular_step_deg)
        n_th = int(round(2 * np.pi / dth))
        th0 = np.arange(n_th) * dth
        window = 0.25
        for ta in np.arange(t0, t1, window):
            outs = []
            for k, (yaw_deg, (fo, lo_)) in enumerate(
                zip(sensor.scanner_yaws_deg, sensor.scanner_offsets)
            ):
                phase = (k * 0.37) % 1.0
                i0 = int(np.ceil(ta * sensor.line_rate - phase))
                i1 = int(np.ceil(min(ta + window, t1) * sensor.line_rate - phase)) - 1
                if i1 < i0:
                    continue
                tl = (np.arange(i0, i1 + 1) + phase) / sensor.line_rate
                th = th0[None, :] + rng.normal(
                    0, np.deg2rad(sensor.angle_noise_deg), (tl.size, 1)
                )
                t = (
                    tl[:, None]
                    + (np.mod(th, 2 * np.pi) / (2 * np.pi)) / sensor.line_rate
                )
                yaw = np.deg2rad(yaw_deg)
                h = np.array([np.cos(yaw), np.sin(yaw), 0.0])
                xs = v * t + fo
                o = np.stack(
                    [xs, np.full_like(xs, lane_y + lo_), z_of(v * t)], axis=-1
                ).reshape(-1, 3)
                c, s = np.cos(th).ravel(), np.sin(th).ravel()
                d = np.column_stack([c * h[0], c * h[1], s])
                outs.append((o, d, np.full(o.shape[0], k), t.ravel()))
            if outs:
                yield tuple(np.concatenate(z) for z in zip(*outs))
    else:
        elev = np.deg2rad(np.asarray(sensor.elevations_deg))
        step = np.deg2rad(sensor.azimuth_step_deg)
        n_az = int(round(2 * np.pi / step))
        f_rate = sensor.rotation_rate * n_az  # firings per second
        window = 0.1
        for ta in np.arange(t0, t1, window):
            i0 = int(np.ceil(ta * f_rate))
            i1 = int(np.ceil(min(ta + window, t1) * f_rate)) - 1
            if i1 < i0:
                continue
            i = np.arange(i0, i1 + 1)
            t = i / f_rate
            az = (i % n_az) * step + rng.normal(
                0, np.deg2rad(sensor.angle_noise_deg), i.size
            )
            ca, sa = np.cos(az), np.sin(az)
            ce, se = np.cos(elev), np.sin(elev)
            d = np.empty((i.size, elev.size, 3))
            d[..., 0] = ca[:, None] * ce
            d[..., 1] = sa[:, None] * ce
            d[..., 2] = se
            o = np.column_stack([v * t, np.full(i.size, lane_y), z_of(v * t)])
            o = np.repeat(o, elev.size, axis=0)
            yield (
                o,
                d.reshape(-1, 3),
                np.tile(np.arange(elev.size), i.size),
                np.repeat(t, elev.size),
            )


def _finite(name, val, lo, hi=np.inf, unit=""):
    """``val`` as a float in ``[lo, hi]`` (NaN and inf refused, by name)."""
    if (
        isinstance(val, bool)
        or not isinstance(val, numbers.Real)
        or not (np.isfinite(val) and lo <= val <= hi)
    ):
        span = f">= {lo}" if hi == np.inf else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} must be a finite number {span}{unit}, got {val!r}.")
    return float(val)


def _scene_sensor(
    length, sensor, speed, clutter, object_density, widths, pedestrians, margin=0.0
):
    """The validated sensor profile of a scene; a ValueError names a bad argument."""
    _finite("margin", margin, 0.0, unit=" m")
    if (
        isinstance(length, bool)
        or not isinstance(length, numbers.Real)
        or not 1.0 <= length <= 2000.0
    ):
        raise ValueError(
            f"length must be a number in [1, 2000] metres, got {length!r}."
        )
    prof = get_sensor(sensor)
    if speed is not None:
        if _finite("speed", speed, 0.0, unit=" m/s") <= 0:
            raise ValueError(f"speed must be > 0, got {speed!r}.")
        prof = get_sensor(prof, speed=float(speed))
    check_flag("clutter", clutter)
    _finite("object_density", object_density, 0.0)
    # a lane and a strip of parked vehicles (up to a bus's 2.5 m) on each
    # side: narrower, the sensor would drive through the parked vehicles
    for name, val, lo in zip(("road_width", "sidewalk_width"), widths, (7.5, 0.5)):
        if val is not None:
            _finite(name, val, lo, unit=" m")
    if pedestrians is not None and (
        isinstance(pedestrians, bool)
        or not isinstance(pedestrians, numbers.Integral)
        or pedestrians < 0
    ):
        raise ValueError(f"pedestrians must be an int >= 0, got {pedestrians!r}.")
    return prof


def _lined_objects(st, rng, object_density):
    """Parked vehicles along both road edges and furniture on both sidewalks."""
    objects = []
    park = st.rw / 2 - 1.0
    for side in (-1.0, 1.0):

        def vyaw(label, side=side):
            return (0.0 if side < 0 else np.pi) + rng.normal(0, 0.04)

        objects += _line_objects(
            rng,
            st,
            VEHICLES,
            _VEHICLE_P,
            side * park,
            (0.6, 7.0),
            st.road_z,
            vyaw,
            0.8 * object_density,
        )
        y_furn = side * (st.rw / 2 + st.curb_w + min(0.7, st.sw * 0.3))
        objects += _line_objects(
            rng,
            st,
            _FURNITURE,
            _FURNITURE_P,
            y_furn,
            (3.0, 14.0),
            st.walk_z,
            lambda label: rng.uniform(0, 2 * np.pi),
            object_density,
        )
    return objects


def _pedestrians(st, rng, n_ped, objects):
    """Up to ``n_ped`` pedestrians on the sidewalks, clear of other objects."""
    out = []
    length = st.length
    for _ in range(n_ped):
        side = rng.choice([-1.0, 1.0])
        m = build_model("pedestrian", rng)
        pyaw = rng.uniform(0, 2 * np.pi)
        rows, lo, hi = place(m, pyaw)
        x = rng.uniform(1.0, length - 1.0) if length > 2 else length / 2
        y = side * rng.uniform(
            st.rw / 2 + st.curb_w + 1.0, max(st.back - 0.5, st.rw / 2 + st.curb_w + 1.1)
        )
        # keep clear of other objects on the sidewalk
        clash = any(
            abs(0.5 * (rows_extent(o[1])[0][0] + rows_extent(o[1])[1][0]) - x) < 1.0
            and np.sign(o[1][0, 5]) == side
            and o[0] not in VEHICLES
            for o in objects + out
        )
        if clash:
            continue
        out.append(
            (
                "pedestrian",
                transform_rows(rows, np.eye(3), (x, y, st.walk_z(x, y))),
                m,
                pyaw,
            )
        )
    return out


_BASE_KEYS = ("instance", "label", "x", "y", "z", "yaw", "length", "width", "height")


def _scene_primitives(objects, pieces):
    """Index every primitive of the scene.

    ``objects`` are ``(label, rows, model, yaw)`` instances, ``pieces``
    ``(label, rows)`` background (facades, ground). Returns the
    :class:`SceneIndex`, the primitive table, each primitive's block, each
    block's label index and instance id (-1 for background) and the base
    columns of the object table.
    """
    blocks, chunks, labels_of, inst_of = [], [], [], []
    table = {k: [] for k in _BASE_KEYS}
    for inst, (label, rows, m, yaw) in enumerate(objects):
        order, b = chunk_order(rows)
        blocks.append(rows[order])
        chunks.append(b)
        labels_of.append(label)
        inst_of.append(inst)
        lo, hi = rows_extent(rows)
        table["instance"].append(inst)
        table["label"].append(label)
        table["x"].append(0.5 * (lo[0] + hi[0]))
        table["y"].append(0.5 * (lo[1] + hi[1]))
        table["z"].append(lo[2])
        table["yaw"].append(float(np.mod(yaw, 2 * np.pi)))
        table["length"].append(m.length)
        table["width"].append(m.width)
        table["height"].append(m.height)
    for label, rows in pieces:
        order, b = chunk_order(rows, leaf=16)
        blocks.append(rows[order])
        chunks.append(b)
        labels_of.append(label)
        inst_of.append(-1)
    sizes = np.array([b.shape[0] for b in blocks])
    starts = np.concatenate([[0], np.cumsum(sizes)])
    prims = np.concatenate(blocks, axis=0)
    index = SceneIndex(prims, np.column_stack([starts[:-1], starts[1:]]), chunks)
    lab_idx = np.array([SCENE_CLASSES.index(lb) for lb in labels_of])
    prim_obj = np.repeat(np.arange(len(blocks)), sizes)
    return index, prims, prim_obj, lab_idx, np.asarray(inst_of, dtype=np.int64), table


def _drive(prof, rng, st, lane_y, t0, t1, index, prims, seed, verbose):
    """Scan the scene along the drive: points, hit primitives, times, intensities."""
    out_p, out_h, out_t, out_int = [], [], [], []
    key = 0
    gen = _trajectory_rays(prof, rng, st, lane_y, t0, t1)
    for o, d, _ring, t in progress(gen, verbose=verbose, desc="scanning street"):
        th, ph, cs = index.cast(
            o,
            d,
            key0=key,
            tmin=prof.min_range,
            tmax=prof.max_range,
            seed=seed,
            detection_range=prof.detection_range,
            dropout=prof.dropout,
        )
        key += o.shape[0]
        ok = np.flatnonzero(ph >= 0)
        r = th[ok] + rng.normal(0, prof.range_noise, ok.size)
        out_p.append(o[ok] + r[:, None] * d[ok])
        out_h.append(ph[ok])
        out_t.append(t[ok])
        out_int.append(intensity(prims[ph[ok], 1], cs[ok], r, prof, rng))
    pts = np.concatenate(out_p) if out_p else np.zeros((0, 3))
    hit = np.concatenate(out_h) if out_h else np.zeros(0, dtype=np.int64)
    tt = np.concatenate(out_t) if out_t else np.zeros(0)
    inten = np.concatenate(out_int) if out_int else np.zeros(0)
    return pts, hit, tt, inten


def _object_table(base, instance, pts, n_inst):
    """One row per instance: its base columns, point box and point count."""
    cnt = np.bincount(instance[instance >= 0], minlength=n_inst)
    bb = {
        k: np.full(n_inst, np.nan)
        for k in ("xmin", "ymin", "zmin", "xmax", "ymax", "zmax")
    }
    has = instance >= 0
    if has.any():
        for a, ax in enumerate("xyz"):
            lo = np.full(n_inst, np.inf)
            hi = np.full(n_inst, -np.inf)
            np.minimum.at(lo, instance[has], pts[has, a])
            np.maximum.at(hi, instance[has], pts[has, a])
            seen = cnt > 0
            bb[ax + "min"][seen] = lo[seen]
            bb[ax + "max"][seen] = hi[seen]
    table = {k: np.asarray(v) for k, v in base.items()}
    table["label"] = table["label"].astype(object)
    table.update(bb)
    table["n_points"] = cnt
    return table


def _trajectory_table(prof, st, lane_y, t0, t1):
    """The sensor's ``time, x, y, z, heading`` every 0.1 s of the drive."""
    ts = np.arange(t0, t1 + 1e-9, 0.1)
    return {
        "time": ts,
        "x": prof.speed * ts,
        "y": np.full(ts.size, lane_y),
        "z": st.road_z(prof.speed * ts, lane_y) + prof.height,
        "heading": np.zeros(ts.size),
    }


def make_street_scene(
    length=100.0,
    sensor="lynx",
    random_state=None,
    *,
    road_width=None,
    sidewalk_width=None,
    object_density=1.0,
    pedestrians=None,
    speed=None,
    margin=10.0,
    verbose=0,
    clutter=True,
):
    """Simulate a street scanned along a trajectory, with full ground truth.

    Parameters
    ----------
    length : float, default=100.0
        Street length along x, metres (1 to 2000).
    sensor : str or SensorProfile, default="lynx"
        The scanner; a spinning sensor rides the same vehicle, turning at its
        ``rotation_rate``.
    random_state : int, RandomState, Generator or None, default=None
        Seed; equal seeds give identical scenes.
    road_width, sidewalk_width : float, default=None
        ``None`` draws 8-11 m (two lanes plus a parking strip on each side;
        at least 7.5 m, where one lane between the two parking strips is
        left) and 2-4 m.
    object_density : float, default=1.0
        Scales how densely vehicles and street furniture line the street.
    pedestrians : int, default=None
        Number of pedestrians on the sidewalks; ``None`` is about one per 15 m.
    speed : float, default=None
        Driving speed (m/s); ``None`` is the sensor profile's.
    margin : float, default=10.0
        The drive starts ``margin`` m before the street and ends after it.
    verbose : int, default=0
        Progress bar over the drive.
    clutter : bool, default=True
        Add background clutter, labelled ``other``: bins, benches, parked
        bicycles, cabinets, bollards, bus shelters and bushes on the
        sidewalks, fences, hedges, walls and vegetation across the gaps
        between facades. Drawn from a random stream of their own: with
        ``clutter=False`` the rest of the scene is as it was before the
        option existed.

    Returns
    -------
    scene : sklearn.utils.Bunch
        ``points`` (N, 3) float64, Morton-sorted; ``labels`` (N,) object class
        names: the ground classes ``road``, ``curb``, ``sidewalk``,
        ``terrain``, an object class (``building`` for facades and back
        walls) or ``other`` (background clutter, an instance each);
        ``instance`` (N,) int64: the object's id, -1 for ground and
        facades (background); ``ground`` (N,) bool: the ground classes;
        ``intensity`` (N,), ``time`` (N,) pulse time in s; ``objects``: a
        DataFrame (dict without pandas) with one row per instance (``instance,
        label, x, y, z`` of the base, ``yaw, length, width, height``, the
        ``xmin..zmax`` box of its points and ``n_points``); ``trajectory``:
        ``time, x, y, z, heading`` of the sensor every 0.1 s; ``sensor`` (the
        :class:`SensorProfile`), ``ground_classes`` and ``class_names``.

    Examples
    --------
    >>> from sklearn_mls.datasets import make_street_scene
    >>> scene = make_street_scene(length=15.0, random_state=1)
    >>> set(scene.labels[scene.ground]) <= {"road", "curb", "sidewalk", "terrain"}
    True
    """
    prof = _scene_sensor(
        length,
        sensor,
        speed,
        clutter,
        object_density,
        (road_width, sidewalk_width),
        pedestrians,
        margin,
    )
    seed = seed_from(random_state)
    rng = np.random.default_rng([seed, 424242])
    length = float(length)
    st = _Street(rng, length, road_width, sidewalk_width)

    # layout: facades with gaps, ground, lined objects, pedestrians, clutter
    facade_pieces, gaps = _facades(st, rng)
    ground_pieces = _ground_pieces(st, rng, gaps)
    objects = _lined_objects(st, rng, object_density)
    n_ped = int(round(length / 15.0)) if pedestrians is None else int(pedestrians)
    objects += _pedestrians(st, rng, n_ped, objects)
    if clutter:
        crng = np.random.default_rng([seed, 515151])
        objects += _clutter_objects(st, crng, gaps, objects, object_density)

    index, prims, prim_obj, lab_idx, inst_of, base = _scene_primitives(
        objects, facade_pieces + ground_pieces
    )
    lane_y = -(st.rw / 2 - 3.5)  # right-hand lane, next to the parking strip
    t0, t1 = -margin / prof.speed, (length + margin) / prof.speed
    pts, hit, tt, inten = _drive(
        prof, rng, st, lane_y, t0, t1, index, prims, seed, verbose
    )
    obj = prim_obj[hit]
    order = _morton_sort(pts)
    pts, obj, tt, inten = pts[order], obj[order], tt[order], inten[order]
    names = np.array(SCENE_CLASSES, dtype=object)
    labels = names[lab_idx[obj]]
    instance = inst_of[obj]
    ground = np.isin(lab_idx[obj], [SCENE_CLASSES.index(g) for g in GROUND_CLASSES])
    table = _object_table(base, instance, pts, len(objects))
    traj = _trajectory_table(prof, st, lane_y, t0, t1)
    try:
        import pandas as pd

        table = pd.DataFrame(table)
        traj = pd.DataFrame(traj)
    except ImportError:  # pragma: no cover
        pass
    return Bunch(
        points=pts,
        labels=labels,
        instance=instance,
        ground=ground,
        intensity=inten,
        time=tt,
        objects=table,
        trajectory=traj,
        sensor=prof,
        ground_classes=GROUND_CLASSES,
        class_names=SCENE_CLASSES,
        street={
            "road_width": st.rw,
            "sidewalk_width": st.sw,
            "camber": st.camber,
            "slope": st.slope,
            "curb_height": st.curb_h,
            "length": length,
        },
    )
