"""Parametric street-object models built from ray-castable primitives.

Every builder takes a NumPy ``Generator`` and returns a :class:`Model`: a
primitive table (see :mod:`._sim_raycast`) in the object's canonical frame
(x along the object's length, y across, z up, base on the ground at z = 0,
footprint centred on the origin) plus its true dimensions. Parameter ranges
are wide on purpose (vehicle sizes, pole heights, arm lengths, plate shapes,
canopy shapes and porosity) and the pole-like classes share one shaft model,
so that ``pole``, ``lamp_post``, ``street_light``, ``traffic_sign`` and
``traffic_light`` differ only in their small parts, as on a real street.

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_models import build_model
>>> m = build_model("street_light", np.random.default_rng(0))
>>> m.rows.shape[1], bool(m.height > 5)
(24, True)
"""

from __future__ import annotations

import numpy as np

from ._sim_furniture import (
    _building,
    _lamp_post,
    _pillar,
    _pole,
    _street_light,
    _traffic_light,
    _traffic_sign,
)
from ._sim_parts import _B, Model
from ._sim_raycast import rows_extent, transform_rows

__all__ = ["CLASSES", "VEHICLES", "Model", "build_model", "occluder", "place"]

CLASSES = (
    "car",
    "van",
    "ute",
    "4wd",
    "truck",
    "bus",
    "pedestrian",
    "tree",
    "trunk",
    "pole",
    "pillar",
    "lamp_post",
    "street_light",
    "traffic_sign",
    "traffic_light",
    "building",
)

#: The vehicle classes among :data:`CLASSES`.
VEHICLES = ("car", "van", "ute", "4wd", "truck", "bus")

# part ids (column 3) used by the scene to tell parts apart; informational
OCCLUDER_PART = 99


# ------------------------------------------------------------------ vehicles
def _wheels(b, rng, xs, half_w, r, width=0.22):
    tyre = rng.uniform(0.06, 0.14)
    for x in xs:
        for s in (-1.0, 1.0):
            yo = s * (half_w - width / 2 - 0.02)
            b.cyl((x, yo - width / 2, r), (x, yo + width / 2, r), r, refl=tyre)
            b.cyl(
                (x, yo + s * width / 2, r),
                (x, yo + s * (width / 2 + 0.01), r),
                0.6 * r,
                refl=0.5,
            )  # rim


def _paint(rng):
    # dark paints are common and return weakly
    return float(np.clip(rng.beta(2.0, 2.2), 0.04, 0.95))


def _glass(rng):
    return (rng.uniform(0.03, 0.12), rng.uniform(0.45, 0.8))


def _mirrors(b, x, half_w, z, paint):
    for s in (-1.0, 1.0):
        b.box((x, s * (half_w + 0.08), z), (0.08, 0.08, 0.06), paint)


def _car_like(rng, L, W, H, clear, hood, trunk, cabin_h, upright, wheel_r, label):
    b = _B()
    paint = _paint(rng)
    body_top = H - cabin_h
    hw = W / 2
    # lower body: a rounded hexagonal side profile
    nose = rng.uniform(0.15, 0.35)
    body = [
        (-L / 2, clear + 0.1),
        (-L / 2 + 0.1, clear),
        (L / 2 - 0.15, clear),
        (L / 2, clear + 0.15),
        (L / 2 - 0.05, body_top - nose * 0.4),
        (L / 2 - hood * 0.3, body_top),
        (-L / 2 + 0.05, body_top),
        (-L / 2, body_top - 0.15),
    ]
    b.prism(body, -hw, hw, (paint, 0.0), [(paint, 0.0)] * len(body))
    # cabin: trapezoid; the windows are glass (porous, dark)
    g = _glass(rng)
    x_front = L / 2 - hood
    x_rear = -L / 2 + trunk
    slant_f = cabin_h / np.tan(
        np.deg2rad(rng.uniform(25, 40) if not upright else rng.uniform(55, 75))
    )
    slant_r = cabin_h / np.tan(
        np.deg2rad(rng.uniform(35, 65) if not upright else rng.uniform(70, 88))
    )
    cab = [
        (x_rear, body_top),
        (x_front, body_top),
        (x_front - slant_f, H),
        (x_rear + slant_r, H),
    ]
    cw = hw * rng.uniform(0.86, 0.95)
    b.prism(cab, -cw, cw, g, [(paint, 0.0), g, (paint, 0.0), g])
    # interior: seats and dashboard, seen through the glass
    b.box(
        (0.5 * (x_front + x_rear), 0, body_top + 0.2),
        (0.35 * (x_front - x_rear), cw * 0.8, 0.22),
        0.2,
    )
    _mirrors(b, x_front - 0.15, cw, body_top + 0.1, paint)
    wb = L * rng.uniform(0.58, 0.64)
    _wheels(b, rng, (-wb / 2 + 0.05 * L * rng.uniform(-1, 1), wb / 2), hw, wheel_r)
    return b, paint


def _car(rng):
    L, W, H = rng.uniform(3.6, 5.0), rng.uniform(1.62, 1.9), rng.uniform(1.36, 1.58)
    cabin_h = H * rng.uniform(0.38, 0.46)
    hatch = rng.random() < 0.4
    trunk = rng.uniform(0.15, 0.3) if hatch else rng.uniform(0.6, 1.1)
    b, _ = _car_like(
        rng,
        L,
        W,
        H,
        rng.uniform(0.14, 0.22),
        rng.uniform(0.9, 1.4),
        trunk,
        cabin_h,
        False,
        rng.uniform(0.29, 0.34),
        "car",
    )
    return Model(b.rows(), L, W, H)


def _4wd(rng):
    L, W, H = rng.uniform(4.1, 4.95), rng.uniform(1.78, 2.0), rng.uniform(1.65, 1.95)
    cabin_h = H * rng.uniform(0.36, 0.44)
    b, paint = _car_like(
        rng,
        L,
        W,
        H,
        rng.uniform(0.22, 0.32),
        rng.uniform(0.9, 1.3),
        rng.uniform(0.1, 0.25),
        cabin_h,
        True,
        rng.uniform(0.34, 0.4),
        "4wd",
    )
    if rng.random() < 0.4:  # spare wheel on the tailgate
        r = rng.uniform(0.3, 0.37)
        b.cyl((-L / 2 - 0.25, 0, H * 0.5), (-L / 2, 0, H * 0.5), r, refl=0.1)
    if rng.random() < 0.35:  # roof rack
        b.box((-0.1, 0, H + 0.06), (L * 0.3, W * 0.4, 0.04), 0.4, passp=0.3)
        H += 0.1
    return Model(b.rows(), L, W, H)


def _van(rng):
    L, W, H = rng.uniform(4.4, 5.9), rng.uniform(1.8, 2.05), rng.uniform(1.9, 2.7)
    b = _B()
    paint = _paint(rng) * 0.5 + 0.4  # vans are mostly white
    hw = W / 2
    clear = rng.uniform(0.16, 0.25)
    bonnet = rng.uniform(0.3, 0.9)
    belt = rng.uniform(0.9, 1.1)
    prof = [
        (-L / 2, clear),
        (L / 2 - 0.1, clear),
        (L / 2, clear + 0.2),
        (L / 2, belt),
        (L / 2 - bonnet, belt + 0.15),
        (L / 2 - bonnet - rng.uniform(0.4, 0.8), H),
        (-L / 2 + 0.05, H),
        (-L / 2, H - 0.1),
    ]
    b.prism(prof, -hw, hw, (paint, 0.0), [(paint, 0.0)] * len(prof))
    g = _glass(rng)
    # side windows of the cab (glass plates just outside the body)
    xw0, xw1 = L / 2 - bonnet - 1.0, L / 2 - bonnet - 0.1
    for s in (-1.0, 1.0):
        y = s * (hw + 0.005)
        b.poly(
            [
                (xw0, y, belt + 0.2),
                (xw1, y, belt + 0.2),
                (xw1 - 0.3, y, H - 0.2),
                (xw0, y, H - 0.2),
            ],
            *g,
        )
    b.poly(
        [
            (L / 2 - bonnet + 0.01, -hw * 0.85, belt + 0.2),
            (L / 2 - bonnet + 0.01, hw * 0.85, belt + 0.2),
            (L / 2 - bonnet - 0.45, hw * 0.85, H - 0.15),
            (L / 2 - bonnet - 0.45, -hw * 0.85, H - 0.15),
        ],
        *g,
    )
    _mirrors(b, xw1, hw, belt + 0.4, paint)
    wb = L * rng.uniform(0.55, 0.65)
    _wheels(b, rng, (-wb / 2, wb / 2 + 0.2), hw, rng.uniform(0.31, 0.36))
    return Model(b.rows(), L, W, H)


def _ute(rng):
    L, W, H = rng.uniform(4.8, 5.5), rng.uniform(1.78, 1.92), rng.uniform(1.65, 1.88)
    b = _B()
    paint = _paint(rng)
    hw = W / 2
    clear = rng.uniform(0.22, 0.3)
    belt = H * rng.uniform(0.55, 0.62)
    tray_len = L * rng.uniform(0.3, 0.37)
    x_tray = -L / 2 + tray_len
    hood = rng.uniform(1.0, 1.4)
    lower = [
        (-L / 2, clear),
        (L / 2 - 0.1, clear),
        (L / 2, clear + 0.25),
        (L / 2 - 0.1, belt),
        (x_tray, belt),
        (-L / 2, belt - 0.05),
    ]
    b.prism(lower, -hw, hw, (paint, 0.0), [(paint, 0.0)] * len(lower))
    g = _glass(rng)
    cab = [
        (x_tray + 0.05, belt),
        (L / 2 - hood, belt),
        (L / 2 - hood - 0.5, H),
        (x_tray + 0.15, H),
    ]
    b.prism(cab, -hw * 0.92, hw * 0.92, g, [(paint, 0.0), g, (paint, 0.0), g])
    # open tray: floor is the body top, walls around it
    wall_h = rng.uniform(0.35, 0.55)
    zc = belt + wall_h / 2
    tr = 0.2 if rng.random() < 0.5 else paint
    b.box((-L / 2 + 0.03, 0, zc), (0.03, hw, wall_h / 2), tr)
    for s in (-1.0, 1.0):
        b.box(
            (-L / 2 + tray_len / 2, s * (hw - 0.03), zc),
            (tray_len / 2, 0.03, wall_h / 2),
            tr,
        )
    if rng.random() < 0.3:  # load in the tray
        b.box(
            (-L / 2 + tray_len / 2, 0, belt + 0.3),
            (tray_len * 0.3, hw * 0.6, 0.3),
            rng.uniform(0.2, 0.7),
        )
    wb = L * rng.uniform(0.58, 0.62)
    _wheels(b, rng, (-wb / 2, wb / 2), hw, rng.uniform(0.34, 0.39))
    return Model(b.rows(), L, W, H)


def _truck(rng):
    b = _B()
    W = rng.uniform(2.3, 2.5)
    hw = W / 2
    cab_l = rng.uniform(1.7, 2.4)
    cab_h = rng.uniform(2.6, 3.3)
    body_l = rng.uniform(3.5, 8.0)
    L = cab_l + body_l + 0.2
    paint = _paint(rng) * 0.6 + 0.3
    clear = rng.uniform(0.35, 0.55)
    xf = L / 2
    cab = [
        (xf - cab_l, clear),
        (xf, clear),
        (xf, cab_h * 0.9),
        (xf - 0.15, cab_h),
        (xf - cab_l, cab_h),
    ]
    g = _glass(rng)
    b.prism(
        cab,
        -hw,
        hw,
        (paint, 0.0),
        [(paint, 0.0), (paint, 0.0), g, (paint, 0.0), (paint, 0.0)],
    )
    kind = rng.choice(["box", "flatbed", "tipper", "tank"], p=[0.5, 0.2, 0.15, 0.15])
    x1 = xf - cab_l - 0.2
    x0 = -L / 2
    deck = clear + rng.uniform(0.6, 0.9)
    b.box(
        (0.5 * (x0 + x1), 0, 0.5 * (clear + deck)),
        (0.5 * (x1 - x0), hw * 0.9, 0.5 * (deck - clear)),
        0.25,
    )
    if kind == "box":
        H = rng.uniform(max(cab_h, 3.0), 4.0)
        b.box(
            (0.5 * (x0 + x1), 0, 0.5 * (deck + H)),
            (0.5 * (x1 - x0), hw, 0.5 * (H - deck)),
            rng.uniform(0.3, 0.85),
        )
    elif kind == "tank":
        r = rng.uniform(0.9, 1.2)
        b.ell(
            [(0.5 * (x0 + x1), 0, deck + r)],
            [(0.5 * (x1 - x0), hw, r)],
            rng.uniform(0.4, 0.8),
        )
        H = max(cab_h, deck + 2 * r)
    else:
        wall = rng.uniform(0.3, 1.4) if kind == "tipper" else 0.15
        H = max(cab_h, deck + wall)
        zc = deck + wall / 2
        b.box((x0 + 0.03, 0, zc), (0.03, hw, wall / 2), 0.4)
        for s in (-1.0, 1.0):
            b.box(
                (0.5 * (x0 + x1), s * (hw - 0.03), zc),
                (0.5 * (x1 - x0), 0.03, wall / 2),
                0.4,
            )
    r = rng.uniform(0.45, 0.55)
    axles = [xf - cab_l / 2 - 0.1, x0 + 1.2]
    if body_l > 5.5:
        axles.append(x0 + 1.2 + 2.2 * r)
    _wheels(b, rng, axles, hw, r, width=0.3)
    _mirrors(b, xf - 0.3, hw + 0.1, cab_h * 0.7, 0.5)
    return Model(b.rows(), L, W, H)


def _bus(rng):
    b = _B()
    L, W, H = rng.uniform(9.5, 13.5), rng.uniform(2.45, 2.55), rng.uniform(2.9, 3.4)
    hw = W / 2
    paint = rng.uniform(0.3, 0.85)
    clear = rng.uniform(0.25, 0.35)
    win0, win1 = rng.uniform(0.95, 1.2), H - rng.uniform(0.25, 0.45)
    g = _glass(rng)
    # lower body, window band (glass sides and front), roof strip
    b.box((0, 0, 0.5 * (clear + win0)), (L / 2, hw, 0.5 * (win0 - clear)), paint)
    band = [(-L / 2, win0), (L / 2, win0), (L / 2 - 0.1, win1), (-L / 2, win1)]
    b.prism(band, -hw, hw, g, [(paint, 0.0), g, (paint, 0.0), g])
    b.box((0, 0, 0.5 * (win1 + H)), (L / 2, hw, 0.5 * (H - win1)), paint)
    # window pillars every ~1.5 m
    n = int(L / 1.5)
    for x in np.linspace(-L / 2 + 0.4, L / 2 - 0.8, n):
        for s in (-1.0, 1.0):
            b.box(
                (x, s * (hw - 0.04), 0.5 * (win0 + win1)),
                (0.06, 0.04, 0.5 * (win1 - win0)),
                paint,
            )
    # seats inside
    b.box((-0.3, 0, win0 + 0.1), (L / 2 - 1.2, hw - 0.35, 0.3), 0.25)
    if rng.random() < 0.5:  # roof equipment
        b.box((-L * 0.2, 0, H + 0.15), (rng.uniform(0.8, 1.5), hw * 0.7, 0.15), 0.6)
        H += 0.3
    r = rng.uniform(0.48, 0.53)
    _wheels(b, rng, (L / 2 - 2.5, -L / 2 + 2.8), hw, r, width=0.3)
    return Model(b.rows(), L, W, H)


# ---------------------------------------------------------------- pedestrian
def _pedestrian(rng):
    b = _B()
    H = rng.uniform(1.5, 1.95)
    sh = H * rng.uniform(0.12, 0.14)  # half shoulder width
    cloth_top, cloth_bot = rng.uniform(0.08, 0.7), rng.uniform(0.08, 0.6)
    hip = H * 0.52
    stride = rng.uniform(-0.35, 0.35)
    lr = H * rng.uniform(0.038, 0.05)
    for s, ph in ((-1.0, 1.0), (1.0, -1.0)):
        foot = (ph * stride * 0.45, s * sh * 0.5, 0.04)
        b.cyl(foot, (0, s * sh * 0.45, hip), lr * 0.8, lr * 1.3, refl=cloth_bot)
        b.box((foot[0] + 0.06, foot[1], 0.04), (0.12, 0.05, 0.04), 0.1)
    # torso and hips
    b.ell([(0, 0, H * 0.69)], [(H * 0.075, sh * 0.95, H * 0.17)], cloth_top)
    b.ell([(0, 0, hip + 0.02)], [(H * 0.07, sh * 0.8, H * 0.07)], cloth_bot)
    # head and neck
    hr = H * rng.uniform(0.058, 0.066)
    b.ell([(0, 0, H - hr)], [(hr * 1.1, hr * 0.95, hr * 1.05)], rng.uniform(0.15, 0.5))
    b.cyl((0, 0, H * 0.82), (0, 0, H - 1.6 * hr), 0.05, refl=0.4)
    # arms swing against the legs
    for s, ph in ((-1.0, -1.0), (1.0, 1.0)):
        sh_p = (0, s * sh, H * 0.81)
        hand = (ph * stride * 0.5, s * (sh + 0.04), H * 0.45)
        b.cyl(sh_p, hand, 0.045, 0.035, refl=cloth_top)
    r = rng.random()
    if r < 0.25:  # backpack
        b.box((-H * 0.11, 0, H * 0.68), (0.09, sh * 0.75, 0.2), rng.uniform(0.1, 0.5))
    elif r < 0.4:  # shoulder bag or umbrella
        b.box((0.0, (sh + 0.1), H * 0.5), (0.15, 0.06, 0.13), rng.uniform(0.1, 0.5))
    W = 2 * sh + 0.12
    return Model(b.rows(), max(0.35, abs(stride) + 0.3), W, H)


# --------------------------------------------------------------- vegetation
def _trunk_cones(b, rng, h, r0, r1, bark, segments=3):
    """A gently curved, tapering trunk from the ground to height h."""
    lean = rng.normal(0, 0.04, size=2)
    pts = [np.zeros(3)]
    for k in range(1, segments + 1):
        f = k / segments
        wob = rng.normal(0, 0.03 * h / segments, size=2)
        pts.append(
            np.array([lean[0] * h * f + wob[0], lean[1] * h * f + wob[1], h * f])
        )
    rads = np.linspace(r0, r1, segments + 1)
    for k in range(segments):
        b.cyl(pts[k], pts[k + 1], rads[k], rads[k + 1], refl=bark)
    return pts[-1]


def _tree(rng):
    b = _B()
    bark = rng.uniform(0.2, 0.4)
    shape = rng.choice(
        ["round", "oval", "cone", "column", "spread"], p=[0.35, 0.25, 0.15, 0.1, 0.15]
    )
    trunk_h = rng.uniform(1.2, 3.5)
    if shape == "round":
        rx = rng.uniform(1.0, 3.5)
        rz = rx * rng.uniform(0.8, 1.1)
    elif shape == "oval":
        rx = rng.uniform(1.0, 3.0)
        rz = rx * rng.uniform(1.3, 2.0)
    elif shape == "cone":
        rx = rng.uniform(0.9, 2.5)
        rz = rx * rng.uniform(1.8, 3.0)
        trunk_h = rng.uniform(0.4, 1.5)
    elif shape == "column":
        rx = rng.uniform(0.6, 1.3)
        rz = rng.uniform(2.0, 4.5)
    else:
        rx = rng.uniform(2.5, 5.0)
        rz = rx * rng.uniform(0.45, 0.7)
    ry = rx * rng.uniform(0.75, 1.0)
    r0 = float(np.clip(0.05 + 0.06 * rx * rng.uniform(0.6, 1.4), 0.06, 0.45))
    top = _trunk_cones(b, rng, trunk_h + rz * 0.6, r0, r0 * 0.55, bark)
    cz = trunk_h + rz
    centre = np.array([top[0], top[1], cz])
    # main branches into the crown
    for _ in range(rng.integers(2, 6)):
        d = rng.normal(size=3)
        d[2] = abs(d[2]) + 0.5
        d /= np.linalg.norm(d)
        start = np.array(
            [top[0] * 0.5, top[1] * 0.5, trunk_h + rz * rng.uniform(0.1, 0.5)]
        )
        b.cyl(
            start,
            start + d * np.array([rx, ry, rz]) * rng.uniform(0.5, 0.85),
            r0 * 0.35,
            r0 * 0.12,
            refl=bark,
        )
    # porous crown: many leaf clusters, denser near the crown's surface
    vol = rx * ry * rz
    n = int(np.clip(rng.uniform(14, 28) * vol**0.75, 25, 320))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rad = rng.uniform(0.0, 1.0, n) ** 0.3 * 0.85
    pos = u * rad[:, None] * np.array([rx, ry, rz])
    if shape == "cone":  # narrow the crown upwards
        f = np.clip(1.0 - (pos[:, 2] + rz) / (2 * rz), 0.05, 1.0)
        pos[:, :2] *= (f * 1.6)[:, None]
    pos += centre
    blob = np.clip(0.18 * vol ** (1 / 6) * rng.uniform(0.7, 1.3), 0.15, 0.55)
    radii = blob * rng.uniform(0.6, 1.4, size=(n, 3))
    porosity = rng.uniform(0.2, 0.55)
    b.ell(pos, radii, refl=rng.uniform(0.3, 0.55), passp=porosity)
    rows = b.rows()
    return Model.from_extent(rows)


def _trunk(rng):
    b = _B()
    bark = rng.uniform(0.2, 0.4)
    h = rng.uniform(1.5, 5.0)
    r0 = rng.uniform(0.1, 0.35)
    b.cyl(
        (0, 0, 0), (0, 0, 0.3), r0 * rng.uniform(1.2, 1.6), r0, refl=bark
    )  # root flare
    top = _trunk_cones(b, rng, h, r0, r0 * rng.uniform(0.6, 0.9), bark, segments=4)
    if rng.random() < 0.3:  # fork
        for s in (-1.0, 1.0):
            d = np.array([s * rng.uniform(0.3, 0.6), rng.normal(0, 0.2), 1.0])
            b.cyl(top, top + d * rng.uniform(0.6, 1.5), r0 * 0.6, r0 * 0.4, refl=bark)
    for _ in range(rng.integers(0, 4)):  # pruned branch stubs
        z = rng.uniform(0.4, 0.95) * h
        a = rng.uniform(0, 2 * np.pi)
        p0 = np.array([0, 0, z])
        d = np.array([np.cos(a), np.sin(a), rng.uniform(0.2, 1.0)])
        b.cyl(p0, p0 + d * rng.uniform(0.2, 0.8), r0 * 0.35, r0 * 0.2, refl=bark)
    rows = b.rows()
    return Model.from_extent(rows)


#: Builder of every class in :data:`CLASSES`.
_BUILDERS = {
    "car": _car,
    "van": _van,
    "ute": _ute,
    "4wd": _4wd,
    "truck": _truck,
    "bus": _bus,
    "pedestrian": _pedestrian,
    "tree": _tree,
    "trunk": _trunk,
    "pole": _pole,
    "pillar": _pillar,
    "lamp_post": _lamp_post,
    "street_light": _street_light,
    "traffic_sign": _traffic_sign,
    "traffic_light": _traffic_light,
    "building": _building,
}


def build_model(label, rng):
    """Draw one object of class ``label`` in its canonical frame."""
    return _BUILDERS[label](rng)


def place(model, yaw):
    """Rotate a model by ``yaw`` about z and centre its footprint on (0, 0).

    Returns the transformed rows and the AABB ``(lo, hi)`` after placement.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rows = transform_rows(model.rows, rot, np.zeros(3))
    lo, hi = rows_extent(rows)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, 0.0])
    rows[:, 4:7] += shift
    rows[:, 19:22] += shift
    return rows, lo + shift, hi + shift


def occluder(rng):
    """A random occluding object (pole, bush, pedestrian, parked car, bin)."""
    kind = rng.choice(
        ["pole", "bush", "pedestrian", "car", "bin"], p=[0.3, 0.25, 0.2, 0.15, 0.1]
    )
    if kind == "pole":
        m = build_model("pole", rng)
    elif kind == "pedestrian":
        m = _pedestrian(rng)
    elif kind == "car":
        m = _car(rng)
    elif kind == "bin":
        b = _B()
        b.box((0, 0, 0.5), (0.3, 0.3, 0.5), rng.uniform(0.2, 0.6))
        m = Model(b.rows(), 0.6, 0.6, 1.0)
    else:
        b = _B()
        n = int(rng.integers(8, 25))
        r = rng.uniform(0.4, 1.0)
        pos = rng.normal(size=(n, 3)) * np.array([r, r, r * 0.6]) * 0.6 + (
            0,
            0,
            r * 0.7,
        )
        pos[:, 2] = np.maximum(pos[:, 2], 0.2)
        b.ell(pos, np.full((n, 3), r * 0.35), refl=0.4, passp=0.4)
        m = Model(b.rows(), 2 * r, 2 * r, 2 * r)
    return m
