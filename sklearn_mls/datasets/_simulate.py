"""Simulated mobile-lidar scanner: labelled street objects.

The scanner casts every beam of a sensor (a spinning Velodyne HDL-64E-like
multi-beam sensor, or an Optech Lynx-like pair of profile scanners on a
driving vehicle, see :class:`SensorProfile`) against object surfaces built from
primitives (boxes, cylinders and cones, ellipsoids, triangles) and keeps the
*first* hit of each beam. Occlusion and self-occlusion, one-sided views,
density falling with range, grazing-angle and dark-surface dropout, porous tree
crowns and see-through windows therefore come from the geometry, not from
sampling points on shapes. The ray casting is one compiled, parallel numba
kernel over all beams of a batch.

Frames
------
:func:`make_street_objects` returns every object in its own local frame: the
footprint's centre at the origin on the ground (z = 0 is the ground), z up,
x and y horizontal and axis-aligned with the sensor's world frame (objects are
not rotated back to a canonical heading; their yaw is random). The sensor's
position in that frame is in the metadata. Returns from occluding objects in
front are removed, so occluded objects have holes, as after a real
segmentation; ground returns are not part of a segment except for what a
ground filter leaves (``ground_contact``, see :mod:`._sim_effects` for this
and the other realism effects). Besides the named :data:`CLASSES` the
simulator draws background clutter as the class ``"other"``
(:mod:`._sim_clutter`). Whole streets scanned along a trajectory are
simulated by :func:`~sklearn_mls.datasets.make_street_scene`
(:mod:`._sim_scene`).

Examples
--------
>>> from sklearn_mls.datasets import make_street_objects
>>> X, y = make_street_objects(2, classes=["car", "pole"], random_state=0)
>>> len(X), sorted(set(y))
(4, ['car', 'pole'])
>>> bool(X.lengths.min() >= 20)
True
"""

from __future__ import annotations

import numbers
from typing import NamedTuple

import numpy as np

from .._segments import SegmentArray
from ..utils._progress import progress
from ._sim_clutter import OTHER, build_clutter
from ._sim_effects import ground_contact, mixed_pixels, truncation_mask
from ._sim_models import CLASSES, VEHICLES, build_model, occluder, place
from ._sim_params import check_flag, seed_from
from ._sim_raycast import cast, chunk_order, rows_extent, transform_rows, zplane_row
from ._sim_sensors import (
    SensorProfile,
    get_sensor,
    intensity,
    profile_rays_for_box,
    spinning_rays_for_box,
)

__all__ = [
    "CLASSES",
    "OTHER",
    "SensorProfile",
    "get_sensor",
    "make_street_objects",
]

_ATTRIBUTES = ("intensity", "range", "ring", "time")
_ROLE_OBJECT, _ROLE_OCCLUDER, _ROLE_GROUND = 0.0, 1.0, 2.0
_BATCH = 96  # objects per ray-casting call


def _resolve_counts(n_samples_per_class, classes, clutter=False):
    valid = (*CLASSES, OTHER) if clutter else CLASSES
    if classes is None:
        classes = (
            list(valid)
            if not isinstance(n_samples_per_class, dict)
            else list(n_samples_per_class)
        )
    elif isinstance(classes, str):
        classes = [classes]
    classes = list(classes)
    unknown = [c for c in classes if c not in valid]
    if OTHER in unknown:
        raise ValueError(
            f"class {OTHER!r} (background clutter) is drawn only with clutter=True."
        )
    if unknown:
        raise ValueError(
            f"unknown class(es) {unknown}; valid classes are {list(valid)}."
        )
    if len(set(classes)) != len(classes):
        raise ValueError(f"classes contains duplicates: {classes}.")
    if isinstance(n_samples_per_class, dict):
        unknown = [c for c in n_samples_per_class if c not in valid]
        if unknown:
            raise ValueError(
                f"unknown class(es) {unknown} in n_samples_per_class; valid "
                f"classes are {list(valid)}"
                + ("" if clutter else f" ({OTHER!r} needs clutter=True)")
                + "."
            )
        extra = [c for c in n_samples_per_class if c not in classes]
        if extra:
            raise ValueError(
                f"n_samples_per_class names class(es) {extra} that are not in "
                f"classes={classes}."
            )
        counts = {c: n_samples_per_class.get(c, 0) for c in classes}
    else:
        counts = dict.fromkeys(classes, n_samples_per_class)
    for c, n in counts.items():
        if isinstance(n, bool) or not isinstance(n, numbers.Integral):
            raise ValueError(
                f"n_samples_per_class for {c!r} must be an int, got {n!r}."
            )
        if n < 0:
            raise ValueError(f"n_samples_per_class for {c!r} must be >= 0, got {n}.")
    return counts


def _log_uniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


_DISTANCE_LAWS = ("auto", "log-uniform", "uniform", "area")


def _draw_distance(rng, lo, hi, law):
    """One object distance in [lo, hi] (one uniform draw for every law)."""
    if law == "area":  # objects spread evenly over the ground: p(d) ~ d
        return float(np.sqrt(rng.uniform(lo * lo, hi * hi)))
    if law == "uniform":
        return float(rng.uniform(lo, hi))
    return _log_uniform(rng, lo, hi)


def _push_out(s_xy, lo, hi, margin):
    """Move a sensor position radially outward until it is ``margin`` from a box."""
    d = np.hypot(
        max(lo[0] - s_xy[0], 0, s_xy[0] - hi[0]),
        max(lo[1] - s_xy[1], 0, s_xy[1] - hi[1]),
    )
    if d >= margin:
        return s_xy
    u = s_xy / max(np.linalg.norm(s_xy), 1e-9)
    half = 0.5 * np.hypot(hi[0] - lo[0], hi[1] - lo[1])
    return u * (half + margin)


def _place_occluders(rng, s_xy, lo, hi, occlusion):
    rows = []
    if occlusion <= 0 or rng.random() >= occlusion:
        return rows
    c = 0.5 * (lo[:2] + hi[:2])
    v = c - s_xy
    dist = np.linalg.norm(v)
    if dist < 3.0:
        return rows
    u = v / dist
    perp = np.array([-u[1], u[0]])
    half = 0.5 * np.hypot(hi[0] - lo[0], hi[1] - lo[1])
    for _ in range(rng.integers(1, 3)):
        m = occluder(rng)
        orow, olo, ohi = place(m, rng.uniform(0, 2 * np.pi))
        orad = 0.5 * np.hypot(ohi[0] - olo[0], ohi[1] - olo[1])
        f = rng.uniform(0.2, 0.8)
        p = s_xy + u * dist * f + perp * rng.normal(0, 0.6 * half + 0.3)
        # keep it off the object and off the sensor
        if (
            np.linalg.norm(p - c) < half + orad + 0.3
            or np.linalg.norm(p - s_xy) < orad + 1.5
        ):
            continue
        orow = transform_rows(orow, np.eye(3), np.array([p[0], p[1], 0.0]))
        orow[:, 3] = _ROLE_OCCLUDER
        rows.append(orow)
    return rows


_ROW_P = np.array([0.5, 0.1, 0.1, 0.2, 0.05, 0.05])  # neighbours in a parked row
_SMALL = ("bush", "bin", "bollards", "cabinet", "bench", "pole", "traffic_sign")
_BEHIND = ("tree", "pole", "traffic_sign", "street_light", "bush", "bin", "cabinet")


def _neighbour(rng, label, model, yaw, s_xy):
    """Something standing within a segmentation's link distance of the object.

    A real segmentation joins such neighbours to the object: the next car of
    a parked row, the tree, pole or bin on the sidewalk behind a parked car,
    a bin beside a pole. They keep the object's label. Returns placed
    primitive rows, or None when the neighbour would stand on the sensor.
    """
    along = 0.0
    if label in VEHICLES and rng.random() < 0.55:
        nb = build_model(VEHICLES[rng.choice(len(VEHICLES), p=_ROW_P)], rng)
        nyaw = yaw + rng.normal(0, 0.05) + (np.pi if rng.random() < 0.2 else 0.0)
        gap = model.length / 2 + rng.uniform(0.3, 1.4) + nb.length / 2
        a = yaw + (0.0 if rng.random() < 0.5 else np.pi)
    else:
        kinds = _BEHIND if label in VEHICLES else _SMALL
        kind = kinds[rng.integers(len(kinds))]
        nb = build_model(kind, rng) if kind in CLASSES else build_clutter(rng, kind)[1]
        nyaw = rng.uniform(0, 2 * np.pi)
        size = 0.5 * max(nb.length, nb.width)
        if label in VEHICLES:  # on the sidewalk, on the far side from the road
            a = yaw + np.pi / 2
            if np.cos(a) * s_xy[0] + np.sin(a) * s_xy[1] > 0:
                a += np.pi
            gap = model.width / 2 + rng.uniform(0.2, 1.2) + size
            along = rng.uniform(-0.4, 0.4) * model.length
        else:
            reach = 0.5 * np.hypot(model.length, model.width)
            gap = reach + rng.uniform(0.2, 1.0) + size
            a = rng.uniform(0, 2 * np.pi)
    nrows, nlo, nhi = place(nb, nyaw)
    c = gap * np.array([np.cos(a), np.sin(a)])
    c = c + along * np.array([np.cos(yaw), np.sin(yaw)])
    half = 0.5 * np.hypot(nhi[0] - nlo[0], nhi[1] - nlo[1])
    if np.linalg.norm(s_xy - c) < half + 1.5:
        return None
    return transform_rows(nrows, np.eye(3), np.array([c[0], c[1], 0.0]))


def _with_neighbour(erng, effects, label, model, yaw, s_xy, rows):
    """``rows`` plus, with probability ``effects["neighbours"]``, a neighbour's.

    Returns the rows and their new extent (``None, None`` when unchanged).
    """
    lo = hi = None
    if effects and effects["neighbours"] > 0 and erng.random() < effects["neighbours"]:
        extra = _neighbour(erng, label, model, yaw, s_xy)
        if extra is not None:
            rows = np.concatenate([rows, extra], axis=0)
            lo, hi = rows_extent(rows)
    return rows, lo, hi


def _truncate(sensor, rng, o, dirs, ring, t, s_xy):
    """Cut one object's beams at the scan's edge (see :mod:`._sim_effects`)."""
    if sensor.kind == "spinning":
        a_c = np.arctan2(-s_xy[1], -s_xy[0])  # bearing of the object's centre
        key = (np.arctan2(dirs[:, 1], dirs[:, 0]) - a_c + np.pi) % (2 * np.pi)
    else:
        key = t
    keep = truncation_mask(key, rng)
    if sensor.kind != "spinning":
        o = o[keep]
    return o, dirs[keep], ring[keep], t[keep]


def _draw_one(label, sensor, rng, occlusion, distance, erng=None, effects=None):
    """One object, its sensor pose and the beams that can hit it.

    ``erng`` draws the scan effects (a stream of its own, so that the
    objects themselves do not change with the effects' settings).
    """
    if label == OTHER:
        kind, model = build_clutter(rng)
    else:
        kind, model = label, build_model(label, rng)
    yaw = rng.uniform(0, 2 * np.pi)
    dlo, dhi = distance
    meta = {
        "kind": kind,
        "yaw": yaw,
        "length": model.length,
        "width": model.width,
        "height": model.height,
    }
    if sensor.kind == "spinning":
        rows, lo, hi = place(model, yaw)
        d = _draw_distance(rng, dlo, dhi, effects["distance_law"] if effects else "")
        if model.front_only:  # facades are seen from the street in front of them
            a = yaw + np.pi / 2 + rng.uniform(-1.0, 1.0)
        else:
            a = rng.uniform(-np.pi, np.pi)
        s_xy = _push_out(np.array([np.cos(a), np.sin(a)]) * d, lo, hi, 1.0)
        occ = _place_occluders(rng, s_xy, lo, hi, occlusion)
        rows, nlo, nhi = _with_neighbour(erng, effects, label, model, yaw, s_xy, rows)
        if nlo is not None:
            lo, hi = nlo, nhi
        origin = np.array([s_xy[0], s_xy[1], sensor.height])
        dirs, ring = spinning_rays_for_box(sensor, origin, lo, hi, rng)
        o = origin
        t = np.zeros(len(dirs))
        meta.update(
            sensor_x=s_xy[0], sensor_y=s_xy[1], sensor_z=sensor.height, heading=np.nan
        )
    else:
        # the trajectory passes at lateral distance D; vehicles park along it
        beta = rng.uniform(-np.pi, np.pi)
        if model.front_only:
            beta = yaw + np.pi / 2 + rng.normal(0, 0.05)
        heading = beta + (np.pi / 2 if rng.random() < 0.5 else -np.pi / 2)
        if label in VEHICLES:
            yaw = heading + (0.0 if rng.random() < 0.5 else np.pi) + rng.normal(0, 0.05)
            meta["yaw"] = yaw
        rows, lo, hi = place(model, yaw)
        u = np.array([np.cos(beta), np.sin(beta)])
        cx = np.array([lo[0], hi[0], hi[0], lo[0]])
        cy = np.array([lo[1], lo[1], hi[1], hi[1]])
        reach = float(np.max(cx * u[0] + cy * u[1]))
        law = effects["distance_law"] if effects else ""
        D = max(_draw_distance(rng, dlo, dhi, law), reach + 1.5 + rng.uniform(0, 0.5))
        s_xy = u * D
        occ = _place_occluders(rng, s_xy, lo, hi, occlusion)
        rows, nlo, nhi = _with_neighbour(erng, effects, label, model, yaw, s_xy, rows)
        if nlo is not None:
            lo, hi = nlo, nhi
        o, dirs, ring, t = profile_rays_for_box(sensor, s_xy, heading, lo, hi, rng)
        meta.update(
            sensor_x=s_xy[0], sensor_y=s_xy[1], sensor_z=sensor.height, heading=heading
        )
    truncation = effects["truncation"] if effects else 0.0
    meta["truncated"] = bool(truncation > 0 and erng.random() < truncation)
    if meta["truncated"] and len(dirs):
        o, dirs, ring, t = _truncate(sensor, erng, o, dirs, ring, t, s_xy)
    rows = rows.copy()
    rows[:, 3] = _ROLE_OBJECT
    ground = zplane_row(0.0, refl=0.2)[None]
    ground[:, 3] = _ROLE_GROUND
    solid = np.concatenate([rows, *occ], axis=0)
    order, bounds = chunk_order(solid)
    prims = np.concatenate([solid[order], ground], axis=0)
    chunks = np.append(bounds, prims.shape[0])
    meta["distance"] = float(np.hypot(meta["sensor_x"], meta["sensor_y"]))
    meta["n_occluders"] = len(occ)
    meta["n_rays"] = len(dirs)
    return prims, chunks, o, dirs, ring, t, meta


def _neighbours(batch, sensor, obj, ring, tt):
    """Index of the previous and next beam of each beam along its scan line."""
    n = obj.size
    if sensor.kind == "spinning":
        # beams are azimuth-major: the same laser one firing away
        stride = np.concatenate(
            [
                np.full(b[3].shape[0], max(len(np.unique(b[4])), 1), dtype=np.int64)
                for b in batch
            ]
        )
        same = lambda i, j: (obj[j] == obj[i]) & (ring[j] == ring[i])  # noqa: E731
    else:
        stride = np.ones(n, dtype=np.int64)
        dt = 0.5 / sensor.line_rate

        def same(i, j):
            return (obj[j] == obj[i]) & (ring[j] == ring[i]) & (abs(tt[j] - tt[i]) < dt)

    i = np.arange(n)
    out = []
    for sgn in (-1, 1):
        j = i + sgn * stride
        ok = (j >= 0) & (j < n)
        jj = np.where(ok, j, 0)
        out.append(np.where(ok & same(i, jj), jj, -1))
    return out


def _apply_effects(
    sel, r, t_hit, p_hit, role, o, d, obj, batch, sensor, effects, erng, ring, tt
):
    """Mixed edge pixels and ground contact on one batch's returns."""
    is_obj = role == _ROLE_OBJECT
    if effects["mixed_pixels"] > 0:
        nbs = _neighbours(batch, sensor, obj, ring, tt)
        shift, drop = mixed_pixels(t_hit, is_obj, nbs, erng, effects["mixed_pixels"])
        r = r + shift[sel]
        keep = ~drop[sel]
        sel, r = sel[keep], r[keep]
    if effects["ground_contact"] <= 0:
        return sel, r
    gsel = np.flatnonzero(role == _ROLE_GROUND)
    gr = t_hit[gsel] + erng.normal(0.0, sensor.range_noise, size=gsel.size)
    origin = (lambda k: o[obj[k]]) if sensor.kind == "spinning" else (lambda k: o[k])
    p_obj = origin(sel) + r[:, None] * d[sel]
    p_gnd = origin(gsel) + gr[:, None] * d[gsel]
    keep_o = np.ones(sel.size, dtype=bool)
    keep_g = np.zeros(gsel.size, dtype=bool)
    # the rays are object-major and both selections ascend, so each object's
    # returns are one run of them: found by bisection, not a scan per object
    ks = np.arange(len(batch) + 1)
    at_o = np.searchsorted(obj[sel], ks)
    at_g = np.searchsorted(obj[gsel], ks)
    for k in range(len(batch)):
        if erng.random() >= effects["ground_contact"]:
            continue
        mo = slice(at_o[k], at_o[k + 1])
        mg = slice(at_g[k], at_g[k + 1])
        ko, kg = ground_contact(p_obj[mo], p_gnd[mg], erng)
        keep_o[mo] = ko
        keep_g[mg] = kg
    sel = np.concatenate([sel[keep_o], gsel[keep_g]])
    r = np.concatenate([r[keep_o], gr[keep_g]])
    order = np.argsort(sel, kind="stable")
    return sel[order], r[order]


class _Run(NamedTuple):
    """Validated settings of one :func:`make_street_objects` call."""

    labels: list
    sensor: SensorProfile
    seed: int
    occlusion: float
    distance: tuple
    min_points: int
    attributes: tuple
    effects: dict


def _simulate_batch(run, pending, attempt, results, metas):
    """Draw and scan the ``pending`` objects in one ray-casting call.

    Fills ``results`` / ``metas`` for objects with enough returns and returns
    the indices that must be re-drawn.
    """
    labels, sensor, seed, effects = run.labels, run.sensor, run.seed, run.effects
    batch = []
    for i in pending:
        rng = np.random.default_rng([seed, i, attempt])
        erng = np.random.default_rng([seed, i, attempt, 7])
        batch.append(
            _draw_one(
                labels[i],
                sensor,
                rng,
                run.occlusion,
                run.distance,
                erng,
                effects,
            )
        )
    n_obj = len(batch)
    n_prim = np.array([b[0].shape[0] for b in batch])
    n_ray = np.array([b[3].shape[0] for b in batch])
    prims = np.concatenate([b[0] for b in batch], axis=0)
    pstart = np.concatenate([[0], np.cumsum(n_prim)[:-1]])
    # every object's primitive chunks become groups; a ray tests its object's
    bnd = [b[1][:-1] + ps for b, ps in zip(batch, pstart)]
    n_chunk = np.array([len(x) for x in bnd])
    starts = np.concatenate(bnd)
    ends = np.concatenate(
        [np.append(x[1:], ps + npr) for x, ps, npr in zip(bnd, pstart, n_prim)]
    )
    cstart = np.concatenate([[0], np.cumsum(n_chunk)])
    obj = np.repeat(np.arange(n_obj), n_ray)
    d = np.concatenate([b[3] for b in batch], axis=0)
    if sensor.kind == "spinning":
        o = np.stack([b[2] for b in batch])
        oidx = obj
    else:
        o = np.concatenate([b[2] for b in batch], axis=0)
        oidx = None
    # every first hit; the object's are filtered below (same hits, same hashes)
    t_hit, p_hit, cos = cast(
        o,
        d,
        prims,
        groups=np.column_stack([starts, ends]),
        origin_index=oidx,
        ray_object=obj,
        object_groups=np.column_stack([cstart[:-1], cstart[1:]]),
        tmin=sensor.min_range,
        tmax=sensor.max_range,
        seed=(seed * 1000003 + attempt * 7919 + pending[0]) % (2**62),
        detection_range=sensor.detection_range,
        dropout=sensor.dropout,
    )
    role = np.where(p_hit >= 0, prims[np.maximum(p_hit, 0), 3], -1.0)
    rng = np.random.default_rng([seed, 2**31 + attempt, pending[0]])
    idx = np.flatnonzero(role == _ROLE_OBJECT)
    r = t_hit[idx] + rng.normal(0.0, sensor.range_noise, size=idx.size)
    ring = np.concatenate([b[4] for b in batch])
    tt = np.concatenate([b[5] for b in batch])
    if effects["mixed_pixels"] > 0 or effects["ground_contact"] > 0:
        erng = np.random.default_rng([seed, 3**20 + attempt, pending[0]])
        idx, r = _apply_effects(
            idx,
            r,
            t_hit,
            p_hit,
            role,
            o,
            d,
            obj,
            batch,
            sensor,
            effects,
            erng,
            ring,
            tt,
        )
    refl = prims[p_hit[idx], 1]
    oo = o[obj[idx]] if sensor.kind == "spinning" else o[idx]
    cols = [oo + r[:, None] * d[idx]]
    for a in run.attributes:
        if a == "intensity":
            cols.append(intensity(refl, cos[idx], r, sensor, rng)[:, None])
        elif a == "range":
            cols.append(r[:, None])
        elif a == "ring":
            cols.append(ring[idx][:, None].astype(np.float64))
        else:
            cols.append(tt[idx][:, None])
    pts = np.concatenate(cols, axis=1) if len(cols) > 1 else cols[0]
    counts = np.bincount(obj[idx], minlength=n_obj)
    off = np.concatenate([[0], np.cumsum(counts)])
    still = []
    for k, i in enumerate(pending):
        if counts[k] < run.min_points:
            still.append(i)
            continue
        results[i] = pts[off[k] : off[k + 1]]
        meta = batch[k][6]
        meta["attempts"] = attempt + 1
        meta["n_points"] = int(counts[k])
        metas[i] = meta
    return still


def _resolve_effects(sensor, *, distance_law, **probabilities):
    """Validated realism settings: probabilities in [0, 1] and the distance law."""
    effects = {}
    for name, val in probabilities.items():
        if (
            isinstance(val, bool)
            or not isinstance(val, numbers.Real)
            or not 0 <= val <= 1
        ):
            raise ValueError(f"{name} must be a float in [0, 1], got {val!r}.")
        effects[name] = float(val)
    if distance_law not in _DISTANCE_LAWS:
        raise ValueError(
            f"distance_law must be one of {list(_DISTANCE_LAWS)}, got {distance_law!r}."
        )
    if distance_law == "auto":
        distance_law = "area" if sensor.kind == "spinning" else "uniform"
    effects["distance_law"] = distance_law
    return effects


def _check_count(name, value):
    """``value`` if it is an int >= 1, else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}.")
    return value


def _resolve_attributes(attributes):
    if isinstance(attributes, str):
        attributes = (attributes,)
    attributes = tuple(attributes)
    bad = [a for a in attributes if a not in _ATTRIBUTES]
    if bad:
        raise ValueError(
            f"unknown attribute(s) {bad}; valid ones are {list(_ATTRIBUTES)}."
        )
    twice = sorted({a for a in attributes if attributes.count(a) > 1})
    if twice:
        raise ValueError(f"attributes names {twice} more than once; name each once.")
    return attributes


def _resolve_distance(distance, sensor):
    if distance is None:
        distance = sensor.object_distance
    try:
        pair = tuple(float(v) for v in distance)
    except (TypeError, ValueError):
        pair = ()
    if len(pair) != 2 or not np.isfinite(pair).all() or not 0 < pair[0] <= pair[1]:
        raise ValueError(
            f"distance must be finite (lo, hi) with 0 < lo <= hi, got {distance!r}."
        )
    if pair[0] >= sensor.max_range:
        raise ValueError(
            f"distance {distance!r} lies beyond the range of the {sensor.name} "
            f"sensor ({sensor.max_range:g} m): no object there returns a point."
        )
    return pair


def _simulate_all(run, max_attempts, verbose):
    """Scan every object, re-drawing those with too few returns.

    Returns the objects' segments, their labels and metadata rows, in
    ``run.labels`` order.
    """
    n = len(run.labels)
    results = [None] * n
    metas = [None] * n
    pending = list(range(n))
    for attempt in progress(
        range(max_attempts), verbose=verbose, desc="simulating objects"
    ):
        if not pending:
            break
        still = []
        # batches of objects keep the ray arrays small (memory, cache)
        for b0 in range(0, len(pending), _BATCH):
            still += _simulate_batch(
                run, pending[b0 : b0 + _BATCH], attempt, results, metas
            )
        pending = still
    if pending:
        raise RuntimeError(
            f"{len(pending)} object(s) (first: {run.labels[pending[0]]!r}) got "
            f"fewer than min_points={run.min_points} returns in {max_attempts} "
            "attempts; lower min_points or the distance range."
        )
    y = np.empty(n, dtype=object)
    y[:] = run.labels
    return _segments(results, run.attributes), y, metas


_META_KEYS = (
    "distance",
    "sensor_x",
    "sensor_y",
    "sensor_z",
    "heading",
    "yaw",
    "length",
    "width",
    "height",
    "n_points",
    "n_rays",
    "n_occluders",
    "attempts",
    "kind",
    "truncated",
)


def _metadata(y, sensor, metas):
    """One row per object (a DataFrame; a dict of arrays without pandas)."""
    n = len(y)
    table = {"label": y.copy(), "sensor": np.full(n, sensor.name, dtype=object)}
    for key in _META_KEYS:
        table[key] = np.array([m[key] for m in metas]) if n else np.zeros(0)
    table["kind"] = table["kind"].astype(object)
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas is optional
        return table
    return pd.DataFrame(table)


def _validated_run(
    n_samples_per_class,
    classes,
    sensor,
    random_state,
    *,
    clutter,
    min_points,
    occlusion,
    attributes,
    distance,
    max_attempts,
    **effects,
):
    """Check :func:`make_street_objects`' arguments; returns the run settings.

    A ValueError names the first offending argument; the seed is drawn from
    ``random_state`` last, once every argument is valid.
    """
    clutter = check_flag("clutter", clutter)
    counts = _resolve_counts(n_samples_per_class, classes, clutter)
    sensor = get_sensor(sensor)
    effects = _resolve_effects(sensor, **effects)
    _check_count("min_points", min_points)
    if (
        isinstance(occlusion, bool)
        or not isinstance(occlusion, numbers.Real)
        or not 0 <= occlusion <= 1
    ):
        raise ValueError(f"occlusion must be a float in [0, 1], got {occlusion!r}.")
    attributes = _resolve_attributes(attributes)
    distance = _resolve_distance(distance, sensor)
    _check_count("max_attempts", max_attempts)
    return _Run(
        labels=[c for c, n in counts.items() for _ in range(n)],
        sensor=sensor,
        seed=seed_from(random_state),
        occlusion=occlusion,
        distance=distance,
        min_points=min_points,
        attributes=attributes,
        effects=effects,
    )


def _segments(results, attributes):
    """The objects' point arrays as one SegmentArray."""
    columns = ("x", "y", "z", *attributes)
    if not results:
        return SegmentArray(np.zeros((0, len(columns))), [0], columns)
    return SegmentArray.from_list(results, columns=columns, dtype=np.float64)


def make_street_objects(
    n_samples_per_class=10,
    classes=None,
    sensor="hdl64e",
    random_state=None,
    return_metadata=False,
    *,
    min_points=20,
    occlusion=0.25,
    attributes=(),
    distance=None,
    max_attempts=100,
    verbose=0,
    clutter=True,
    truncation=0.1,
    mixed_pixels=0.3,
    ground_contact=0.5,
    neighbours=0.0,
    distance_law="auto",
):
    """Simulate labelled street objects as a lidar sees them.

    Each object is drawn from its class' parameter distributions, placed at
    a random distance and bearing from the sensor, optionally partly hidden
    behind random occluders, and scanned by ray casting. Objects that get
    fewer than ``min_points`` returns are re-drawn, so the counts are exact.

    Besides the named classes (:data:`CLASSES`), the simulator draws
    background clutter as the class ``"other"`` (:data:`OTHER`): long walls
    and facades, low building corners, fences, hedges, bushes, bins, benches,
    bicycles, bus shelters, cabinets, bollards, barriers and pieces of
    non-vehicle objects cut by the scan's edge, the things that fill a real
    scan and that a classifier must be able to reject.

    Parameters
    ----------
    n_samples_per_class : int or dict of {str: int}, default=10
        Objects per class, or a count per class (then ``classes=None`` means
        the dict's classes).
    classes : sequence of str, default=None
        Classes to draw, in output order; ``None`` is all of :data:`CLASSES`
        followed by ``"other"`` (the latter only with ``clutter=True``).
    sensor : str or SensorProfile, default="hdl64e"
        ``"hdl64e"`` (static spinning 64-beam sensor, objects 3-40 m away),
        ``"lynx"`` (two profile scanners at +-45 degrees on a vehicle driving
        past, 3-15 m lateral distance) or a custom :class:`SensorProfile`.
    random_state : int, RandomState, Generator or None, default=None
        Seed; equal seeds give identical outputs.
    return_metadata : bool, default=False
        Also return a :class:`pandas.DataFrame` (a dict of arrays without
        pandas) with one row per object: ``label``, ``sensor``, ``distance``
        (horizontal, sensor or trajectory to object centre, m), ``sensor_x``,
        ``sensor_y``, ``sensor_z`` (sensor position in the object's frame; for
        a profile sensor the trajectory point closest to the object),
        ``heading`` (trajectory direction, profile sensors), ``yaw``,
        ``length``, ``width``, ``height`` (true size, m), ``n_points``,
        ``n_rays``, ``n_occluders``, ``attempts``, ``kind`` (the clutter kind
        of an ``"other"`` object, else the label) and ``truncated``.
    min_points : int, default=20
        Minimum returns per object; objects with fewer are re-drawn.
    occlusion : float in [0, 1], default=0.25
        Probability that one or two occluders (pole, bush, pedestrian, car,
        bin) stand between the sensor and the object.
    attributes : sequence of {"intensity", "range", "ring", "time"}, default=()
        Extra columns after x, y, z: return intensity (0-255), measured range
        (m), laser (spinning) or scanner (profile) index, and pulse time (s,
        profile sensors; 0 for a static spinning sensor).
    distance : (float, float), default=None
        Overrides the sensor profile's ``object_distance``.
    distance_law : {"auto", "area", "uniform", "log-uniform"}, default="auto"
        How distances are drawn in that range. ``"area"``: objects spread
        evenly over the ground around the sensor (density ~ distance, as in a
        real scan: most objects are far); ``"uniform"``: evenly in distance
        (objects spread across a street passed by a profile sensor);
        ``"log-uniform"``: near objects as often as far ones (the
        simulator's former law). ``"auto"`` is ``"area"`` for a spinning
        sensor and ``"uniform"`` for a profile sensor.
    max_attempts : int, default=100
        Re-draws allowed per object before giving up with an error.
    verbose : int, default=0
        Show a progress bar over the re-draw rounds.
    clutter : bool, default=True
        Allow the background-clutter class ``"other"`` and include it when
        ``classes`` is None (with ``n_samples_per_class`` objects, or the
        dict's count). ``False`` draws the named classes only.
    truncation : float in [0, 1], default=0.1
        Probability that an object is cut by the edge of the scan (the
        azimuth seam of a spinning sensor, the start or end of a drive): only
        25-80 % of its angular (or time) extent is scanned. The label is kept.
    mixed_pixels : float in [0, 1], default=0.3
        Probability that a return on a silhouette edge is a mixed pixel: its
        range lies between the object and the surface behind it (returns
        that land more than 1 m behind leave the segment).
    ground_contact : float in [0, 1], default=0.5
        Probability that an object keeps what a ground filter leaves: its
        lowest 0-15 cm are removed and some ground returns within 0.1-0.6 m
        of its footprint join it.
    neighbours : float in [0, 1], default=0.0
        Probability that something stands within a segmentation's link
        distance of the object and joins its segment: the next vehicle of a
        parked row beside a vehicle, a small thing (bush, bin, bollards,
        cabinet, bench, pole, sign) beside anything else. The label is kept.

        With ``clutter=False``, these four at 0 and ``distance_law="log-uniform"``
        the objects are plain first-hit scans, without any realism effect.

    Returns
    -------
    segments : SegmentArray
        One segment per object, in class order; columns ``x, y, z`` (m, local
        frame, see the module docstring) then ``attributes``.
    y : ndarray of shape (n_objects,), dtype=object
        Class label of each segment.
    metadata : pandas.DataFrame
        Only with ``return_metadata=True``.

    Examples
    --------
    >>> from sklearn_mls.datasets import make_street_objects
    >>> X, y, meta = make_street_objects({"tree": 2, "pedestrian": 1},
    ...     sensor="lynx", random_state=0, return_metadata=True,
    ...     attributes=("intensity",))
    >>> X.columns
    ('x', 'y', 'z', 'intensity')
    >>> list(y)
    ['tree', 'tree', 'pedestrian']
    >>> bool((meta["n_points"] == X.lengths).all())
    True
    """
    run = _validated_run(
        n_samples_per_class,
        classes,
        sensor,
        random_state,
        clutter=clutter,
        min_points=min_points,
        occlusion=occlusion,
        attributes=attributes,
        distance=distance,
        max_attempts=max_attempts,
        truncation=truncation,
        mixed_pixels=mixed_pixels,
        ground_contact=ground_contact,
        neighbours=neighbours,
        distance_law=distance_law,
    )
    segments, y, metas = _simulate_all(run, max_attempts, verbose)
    if not return_metadata:
        return segments, y
    return segments, y, _metadata(y, run.sensor, metas)
