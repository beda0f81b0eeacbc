"""Pole-like street furniture and facade models for the simulated scanner.

``pole``, ``lamp_post``, ``street_light``, ``traffic_sign`` and
``traffic_light`` share one shaft model and one set of small attachments
(boxes, bands, small plates), and their parameter ranges overlap (short street
lights with post-top luminaires, lamp posts with brackets, signs mounted on
light poles), so they differ only in small parts, as on a real street.

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_furniture import _traffic_sign
>>> m = _traffic_sign(np.random.default_rng(0))
>>> bool(m.height > 1.5)
True
"""

from __future__ import annotations

import numpy as np

from ._sim_parts import _B, Model, _rot

__all__ = []


# ----------------------------------------------------------------- pole-like
def _shaft(b, rng, h, r0, r1=None, metal=None):
    """The common shaft of every pole-like class (optionally with a base)."""
    metal = rng.uniform(0.3, 0.7) if metal is None else metal
    r1 = r0 * rng.uniform(0.6, 1.0) if r1 is None else r1
    if rng.random() < 0.3:  # concrete footing or decorative base
        b.cyl(
            (0, 0, 0),
            (0, 0, rng.uniform(0.2, 0.8)),
            r0 * rng.uniform(1.4, 2.2),
            r0 * 1.1,
            refl=metal,
        )
    b.cyl((0, 0, 0), (0, 0, h), r0, r1, refl=metal)
    return metal


def _attachments(b, rng, h, r, metal, p=0.25):
    """Small things on any pole (boxes, bands, bins): shared confusers."""
    if rng.random() < p:
        z = rng.uniform(0.8, 2.0)
        a = rng.uniform(0, 2 * np.pi)
        b.box(
            (np.cos(a) * (r + 0.08), np.sin(a) * (r + 0.08), z),
            (0.08, 0.12, rng.uniform(0.12, 0.3)),
            rng.uniform(0.2, 0.7),
            yaw=a,
        )
    if rng.random() < p * 0.6:
        z = rng.uniform(1.5, 0.8 * h)
        a = rng.uniform(0, 2 * np.pi)
        w = rng.uniform(0.2, 0.45)
        b.box(
            (np.cos(a) * (r + 0.02), np.sin(a) * (r + 0.02), z),
            (0.01, w / 2, w * 0.7),
            0.8,
            yaw=a,
        )


def _pole(rng):
    b = _B()
    h = float(np.exp(rng.uniform(np.log(2.0), np.log(9.0))))
    r = rng.uniform(0.04, 0.14)
    metal = _shaft(b, rng, h, r)
    _attachments(b, rng, h, r, metal, p=0.35)
    if rng.random() < 0.15 and h > 5:  # utility pole cross-arm
        b.box((0, 0, h - 0.4), (0.05, rng.uniform(0.6, 1.2), 0.05), 0.3)
    if rng.random() < 0.2:  # cap
        b.ell([(0, 0, h)], [(r * 1.3, r * 1.3, r)], metal)
    return Model(b.rows(), 2 * r, 2 * r, h)


def _pillar(rng):
    b = _B()
    h = rng.uniform(2.4, 5.5)
    conc = rng.uniform(0.3, 0.7)
    if rng.random() < 0.5:
        r = rng.uniform(0.15, 0.42)
        b.cyl((0, 0, 0), (0, 0, h), r, refl=conc)
        s = 2 * r
    else:
        s = rng.uniform(0.3, 0.8)
        b.box((0, 0, h / 2), (s / 2, s / 2 * rng.uniform(0.8, 1.2), h / 2), conc)
    if rng.random() < 0.4:  # plinth
        b.box((0, 0, 0.15), (s * 0.7, s * 0.7, 0.15), conc)
    if rng.random() < 0.5:  # capital / beam stub at the top
        b.box((0, 0, h - 0.15), (s * 0.75, s * rng.uniform(0.75, 2.5), 0.15), conc)
    return Model(b.rows(), s * 1.4, s * 1.4, h)


def _arm(b, rng, z0, r, length, rise, curved, metal, direction=0.0):
    """A (curved) arm from the shaft top; returns the arm's tip."""
    c, s = np.cos(direction), np.sin(direction)
    n = 5 if curved else 1
    f = np.linspace(0, 1, n + 1)
    xs = f * length
    zs = z0 + rise * (np.sin(f * np.pi / 2) if curved else f)
    pts = np.column_stack([xs * c, xs * s, zs])
    for k in range(n):
        b.cyl(pts[k], pts[k + 1], r, r * 0.9, refl=metal)
    return pts[-1]


def _luminaire(b, rng, tip, direction, metal):
    L = rng.uniform(0.45, 0.95)
    W = rng.uniform(0.2, 0.42)
    T = rng.uniform(0.09, 0.2)
    c, s = np.cos(direction), np.sin(direction)
    centre = tip + np.array([c * L * 0.4, s * L * 0.4, -T * 0.3])
    if rng.random() < 0.6:
        b.box(
            centre,
            (L / 2, W / 2, T / 2),
            metal,
            yaw=direction,
            pitch=-rng.uniform(0, 0.2),
        )
    else:
        axes = _rot(direction, -rng.uniform(0, 0.2))
        b.ell([centre], [(L / 2, W / 2, T)], metal, axes=axes[None].reshape(1, 9))
    return L


def _street_light(rng, h=None):
    b = _B()
    h = float(np.exp(rng.uniform(np.log(4.5), np.log(11.5)))) if h is None else h
    r0 = rng.uniform(0.07, 0.14)
    metal = _shaft(b, rng, h, r0, r0 * rng.uniform(0.45, 0.8))
    _attachments(b, rng, h, r0, metal, p=0.25)
    if rng.random() < 0.15:  # post-top luminaire: no arm (the lamp_post confuser)
        L = _luminaire(
            b, rng, np.array([0.0, 0.0, h + 0.05]), rng.uniform(0, 2 * np.pi), metal
        )
        return Model(b.rows(), L, 0.4, h + 0.2)
    n_arms = 2 if rng.random() < 0.2 else 1
    a0 = rng.uniform(0, 2 * np.pi)
    length = float(np.exp(rng.uniform(np.log(0.4), np.log(3.2))))
    curved = rng.random() < 0.55
    rise = rng.uniform(0.2, 1.2) if curved else length * np.tan(rng.uniform(0.0, 0.3))
    for k in range(n_arms):
        d = a0 + k * np.pi
        tip = _arm(
            b, rng, h - rng.uniform(0.0, 0.3), r0 * 0.5, length, rise, curved, metal, d
        )
        _luminaire(b, rng, tip, d, metal)
    L = 2 * length + 1 if n_arms == 2 else length + 0.6
    return Model(b.rows(), L, 0.5, h + rise)


def _lamp_post(rng):
    b = _B()
    h = rng.uniform(2.8, 6.5)
    r = rng.uniform(0.05, 0.12)
    metal = _shaft(b, rng, h, r)
    _attachments(b, rng, h, r, metal, p=0.3)
    glass = rng.uniform(0.15, 0.6)
    kind = rng.choice(
        ["globe", "lantern", "cylinder", "twin", "bracket"],
        p=[0.25, 0.25, 0.2, 0.15, 0.15],
    )
    top = h
    if kind == "globe":
        rg = rng.uniform(0.18, 0.32)
        b.ell([(0, 0, h + rg * 0.9)], [(rg, rg, rg)], glass, passp=0.2)
        top = h + 2 * rg
    elif kind == "lantern":
        rl = rng.uniform(0.15, 0.3)
        hl = rng.uniform(0.4, 0.8)
        b.cyl((0, 0, h), (0, 0, h + hl), rl * 0.6, rl, refl=glass, passp=0.2)
        b.cyl((0, 0, h + hl), (0, 0, h + hl + 0.2), rl * 1.2, 0.02, refl=metal)
        top = h + hl + 0.2
    elif kind == "cylinder":
        rl = rng.uniform(0.12, 0.25)
        hl = rng.uniform(0.3, 0.9)
        b.cyl((0, 0, h), (0, 0, h + hl), rl, refl=glass)
        top = h + hl
    else:  # short bracket(s) with head(s): the confuser of street_light
        n = 2 if kind == "twin" else 1
        a0 = rng.uniform(0, 2 * np.pi)
        arm = rng.uniform(0.25, 0.7)
        for k in range(n):
            d = a0 + k * np.pi
            tip = _arm(
                b,
                rng,
                h - 0.1,
                r * 0.6,
                arm,
                rng.uniform(-0.1, 0.3),
                rng.random() < 0.5,
                metal,
                d,
            )
            rg = rng.uniform(0.15, 0.28)
            b.ell(
                [tip + (0, 0, rg * 0.5)],
                [(rg, rg, rg * rng.uniform(0.8, 1.4))],
                glass,
                passp=0.1,
            )
        top = h + 0.4
    return Model(b.rows(), 0.6, 0.6, top)


def _plate(b, rng, centre, normal_yaw, size, shape):
    """A sign plate: retro-reflective face plus a duller back 1 cm behind."""
    c, s = np.cos(normal_yaw), np.sin(normal_yaw)
    n = np.array([c, s, 0.0])
    u = np.array([-s, c, 0.0])
    w = np.array([0, 0, 1.0])
    if shape == "rect":
        asp = rng.uniform(0.5, 1.8)
        hu, hw = size / 2 * np.sqrt(asp), size / 2 / np.sqrt(asp)
        uv = [(-hu, -hw), (hu, -hw), (hu, hw), (-hu, hw)]
    elif shape == "triangle":
        sgn = 1.0 if rng.random() < 0.7 else -1.0
        uv = [
            (-size / 2, -sgn * size * 0.29),
            (size / 2, -sgn * size * 0.29),
            (0, sgn * size * 0.58),
        ]
    elif shape == "diamond":
        uv = [(0, -size / 2), (size / 2, 0), (0, size / 2), (-size / 2, 0)]
    else:  # circle or octagon
        k = 8 if shape == "octagon" else 14
        a = np.arange(k) * 2 * np.pi / k + (np.pi / 8 if k == 8 else 0)
        uv = list(zip(np.cos(a) * size / 2, np.sin(a) * size / 2))
    face = [centre + n * 0.012 + u * a + w * bb for a, bb in uv]
    back = [centre + u * a + w * bb for a, bb in uv]
    b.poly(face, refl=rng.uniform(0.8, 1.0))
    b.poly(back, refl=rng.uniform(0.3, 0.6))


def _traffic_sign(rng):
    b = _B()
    on_light = rng.random() < 0.2
    if on_light:  # a sign mounted on a light pole: label stays traffic_sign
        m = (
            _street_light(rng, h=rng.uniform(5.0, 9.0))
            if rng.random() < 0.6
            else _pole(rng)
        )
        b.parts.append(m.rows)
        r = 0.1
        h_top = min(m.height, 3.6)
    else:
        h_top = rng.uniform(2.0, 3.9)
        r = rng.uniform(0.025, 0.055)
        _shaft(b, rng, h_top, r, r)
        _attachments(b, rng, h_top, r, 0.5, p=0.1)
    yaw = rng.uniform(0, 2 * np.pi)
    n_pl = rng.choice([1, 2, 3], p=[0.62, 0.3, 0.08])
    z = h_top
    big = 0.0
    for _ in range(n_pl):
        shape = rng.choice(
            ["rect", "circle", "triangle", "octagon", "diamond"],
            p=[0.4, 0.25, 0.17, 0.08, 0.1],
        )
        size = rng.uniform(0.35, 1.0)
        big = max(big, size)
        zc = z - size / 2
        if zc - size / 2 < 1.2:
            break
        off = r + 0.03
        centre = np.array([np.cos(yaw) * off, np.sin(yaw) * off, zc])
        _plate(b, rng, centre, yaw + rng.normal(0, 0.1), size, shape)
        z = zc - size / 2 - rng.uniform(0.03, 0.3)
        yaw += rng.choice([0.0, 0.0, np.pi / 2, np.pi])
    top = h_top if not on_light else max(h_top, m.height)
    return Model(b.rows(), max(big, 2 * r), max(big, 2 * r), top)


def _signal_head(b, rng, centre, yaw, n_lamps):
    hh = 0.3 * n_lamps + 0.05
    dark = rng.uniform(0.05, 0.25)
    b.box(centre, (0.14, 0.17, hh / 2), dark, yaw=yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    for k in range(n_lamps):  # visors
        z = centre[2] + hh / 2 - 0.17 - 0.3 * k
        p = centre + np.array([c * 0.2, s * 0.2, 0.0])
        b.box((p[0], p[1], z + 0.11), (0.08, 0.15, 0.01), dark, yaw=yaw)
    if rng.random() < 0.5:  # backboard
        b.box(
            centre - np.array([c * 0.16, s * 0.16, 0]),
            (0.01, 0.3, hh / 2 + 0.1),
            dark,
            yaw=yaw,
        )
    return hh


def _traffic_light(rng):
    b = _B()
    h = rng.uniform(2.6, 4.8)
    r = rng.uniform(0.06, 0.11)
    metal = _shaft(b, rng, h, r)
    yaw = rng.uniform(0, 2 * np.pi)
    n_heads = rng.choice([1, 2, 3], p=[0.5, 0.35, 0.15])
    top = h
    L = 0.5
    for k in range(n_heads):
        y = yaw + k * rng.choice([np.pi / 2, np.pi])
        lamps = rng.choice([1, 2, 3], p=[0.15, 0.2, 0.65])
        hh = 0.3 * lamps + 0.05
        zc = h - hh / 2 - rng.uniform(0, 0.2) if k == 0 else rng.uniform(2.0, h - 0.3)
        off = r + 0.16
        _signal_head(
            b, rng, np.array([np.cos(y) * off, np.sin(y) * off, max(zc, 1.5)]), y, lamps
        )
    if rng.random() < 0.3:  # mast arm over the road with hanging heads
        length = rng.uniform(2.0, 6.0)
        tip = _arm(
            b, rng, h - 0.2, r * 0.7, length, rng.uniform(0, 0.3), False, metal, yaw
        )
        _signal_head(b, rng, tip - np.array([0, 0, 0.6]), yaw + np.pi / 2, 3)
        L = length + 0.5
        top = max(top, tip[2])
    if rng.random() < 0.5:  # push-button box
        b.box(
            (np.cos(yaw + 1) * (r + 0.05), np.sin(yaw + 1) * (r + 0.05), 1.1),
            (0.05, 0.07, 0.1),
            0.5,
            yaw=yaw + 1,
        )
    return Model(b.rows(), L, 0.5, top)


# ------------------------------------------------------------------ building
def _building(rng):
    """A facade patch seen from the street (its +y side)."""
    b = _B()
    width = rng.uniform(4.0, 20.0)
    floors = int(rng.integers(1, 5))
    fh = rng.uniform(2.8, 3.6)
    H = floors * fh + rng.uniform(0.3, 1.2)
    wall = rng.uniform(0.25, 0.75)
    depth = rng.uniform(0.15, 0.35)  # window recess
    x0 = -width / 2
    # facade as horizontal bands and piers between window openings
    n_win = max(1, int(width / rng.uniform(1.8, 3.5)))
    win_w = (width / n_win) * rng.uniform(0.35, 0.7)
    pitch = width / n_win
    glass_r, glass_q = rng.uniform(0.03, 0.15), rng.uniform(0.3, 0.8)
    shop = rng.random() < 0.5
    for f in range(floors):
        z0 = f * fh
        sill = 0.9 if not (shop and f == 0) else 0.4
        head = fh - 0.5
        wh = head - sill
        # sill band and head band
        b.box((0, 0, z0 + sill / 2), (width / 2, depth / 2 + 0.05, sill / 2), wall)
        b.box(
            (0, 0, z0 + (head + fh) / 2),
            (width / 2, depth / 2 + 0.05, (fh - head) / 2),
            wall,
        )
        ww = win_w if not (shop and f == 0) else pitch * 0.85
        for k in range(n_win):
            xc = x0 + pitch * (k + 0.5)
            # pier right of window k (and the first pier)
            for xe, xn in (
                (xc - pitch / 2, xc - ww / 2),
                (xc + ww / 2, xc + pitch / 2),
            ):
                if xn - xe > 0.01:
                    b.box(
                        ((xe + xn) / 2, 0, z0 + sill + wh / 2),
                        ((xn - xe) / 2, depth / 2 + 0.05, wh / 2),
                        wall,
                    )
            # recessed glass and the room behind it
            b.box(
                (xc, -depth / 2, z0 + sill + wh / 2),
                (ww / 2, 0.01, wh / 2),
                glass_r,
                glass_q,
            )
            b.box(
                (xc, -depth - rng.uniform(1.5, 5.0), z0 + sill + wh / 2),
                (ww / 2 + 0.3, 0.05, wh / 2),
                rng.uniform(0.1, 0.5),
            )
    b.box(
        (0, 0, floors * fh + (H - floors * fh) / 2),
        (width / 2, depth / 2 + 0.05, (H - floors * fh) / 2),
        wall,
    )
    if rng.random() < 0.35:  # awning over the ground floor
        b.box(
            (0, depth / 2 + 0.8, fh - 0.3),
            (width / 2 * 0.9, 0.8, 0.04),
            rng.uniform(0.2, 0.7),
            roll=-0.15,
        )
    if floors > 1 and rng.random() < 0.25:  # balconies
        for k in range(n_win):
            xc = x0 + pitch * (k + 0.5)
            b.box(
                (xc, depth / 2 + 0.6, fh + 0.5),
                (pitch * 0.4, 0.6, 0.5),
                wall,
                passp=0.3,
            )
    if rng.random() < 0.3:  # corner: a return wall
        s = rng.choice([-1.0, 1.0])
        dl = rng.uniform(2, 8)
        b.box((s * width / 2, -dl / 2, H / 2), (0.15, dl / 2, H / 2), wall)
    rows = b.rows()
    return Model(rows, width, max(1.0, depth + 1.0), H, front_only=True)
