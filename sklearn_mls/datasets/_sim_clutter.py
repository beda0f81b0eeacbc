"""Background clutter for the simulated scanner: the ``other`` class.

Real street scans are mostly things no classifier was trained for: long
walls and facades seen in part, the low parts of buildings with their
corners and depth, fences, hedges and bushes, bins, benches,
parked bicycles, bus shelters, utility cabinets, bollards, barriers, and
fragments of objects cut by the edge of the scan. A model trained only on
the named classes forces all of them into one of those; training with this
class lets it say ``other``. Every builder returns a
:class:`~sklearn_mls.datasets._sim_parts.Model` in the canonical frame
(base on the ground at z = 0, footprint centred on the origin).

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_clutter import CLUTTER_KINDS, build_clutter
>>> kind, m = build_clutter(np.random.default_rng(0))
>>> kind in CLUTTER_KINDS, m.rows.shape[1]
(True, 24)
"""

from __future__ import annotations

import numpy as np

from ._sim_furniture import _building
from ._sim_models import build_model, place
from ._sim_parts import _B, Model, stretch_x
from ._sim_raycast import transform_rows

__all__ = ["CLUTTER_KINDS", "OTHER", "build_clutter"]

#: Class name of background clutter.
OTHER = "other"

#: Kinds of clutter and how often each is drawn.
CLUTTER_KINDS = {
    "wall": 0.08,
    "facade": 0.05,
    "fence": 0.08,
    "hedge": 0.08,
    "bush": 0.1,
    "bin": 0.05,
    "bench": 0.04,
    "bikes": 0.05,
    "shelter": 0.04,
    "cabinet": 0.04,
    "bollards": 0.03,
    "barrier": 0.04,
    "fragment": 0.06,
    "vegetation": 0.18,
    "group": 0.15,
    "building_base": 0.4,
}

# classes whose cut-off pieces are clutter (vehicles stay vehicles when cut)
_FRAGMENT_OF = ("building", "tree", "trunk", "pillar", "street_light", "pole")


def _wall(rng):
    """A plain wall: boundary wall, building side or noise barrier."""
    b = _B()
    L = float(np.exp(rng.uniform(np.log(3.0), np.log(45.0))))
    H = rng.uniform(0.6, 3.0) if rng.random() < 0.6 else rng.uniform(3.0, 12.0)
    t = rng.uniform(0.15, 0.5)
    refl = rng.uniform(0.15, 0.7)
    b.box((0, 0, H / 2), (L / 2, t / 2, H / 2), refl)
    if rng.random() < 0.3:  # coping or pillars along it
        n = max(2, int(L / rng.uniform(2.0, 5.0)))
        for x in np.linspace(-L / 2, L / 2, n):
            b.box((x, 0, H / 2 + 0.05), (0.2, t / 2 + 0.08, H / 2 + 0.05), refl)
    if rng.random() < 0.3:  # a return at one end
        s = rng.choice([-1.0, 1.0])
        d = rng.uniform(1.0, 6.0)
        b.box((s * L / 2, -d / 2, H / 2), (t / 2, d / 2, H / 2), refl)
    return Model(b.rows(), L, max(t, 1.0), H, front_only=True)


def _long_facade(rng):
    """A long facade seen in part (wider than the ``building`` class patches)."""
    m = _building(rng)
    f = rng.uniform(1.5, 3.5)
    rows = stretch_x(m.rows, f)
    return Model(rows, m.length * f, m.width, m.height, front_only=True)


def _fence(rng):
    b = _B()
    L = float(np.exp(rng.uniform(np.log(2.5), np.log(35.0))))
    H = rng.uniform(0.8, 2.2)
    metal = rng.uniform(0.2, 0.7)
    pitch = rng.uniform(1.8, 3.2)
    n = max(2, int(np.ceil(L / pitch)) + 1)
    r = rng.uniform(0.025, 0.06)
    for x in np.linspace(-L / 2, L / 2, n):
        b.cyl((x, 0, 0), (x, 0, H), r, refl=metal)
    kind = rng.choice(["mesh", "rails", "slats", "panel"], p=[0.35, 0.25, 0.2, 0.2])
    if kind == "mesh":  # chain-link or welded mesh: mostly see-through
        b.box((0, 0, H / 2), (L / 2, 0.01, H / 2), metal, passp=rng.uniform(0.5, 0.85))
    elif kind == "rails":
        for z in np.linspace(0.3, H - 0.05, int(rng.integers(2, 5))):
            b.box((0, 0, z), (L / 2, 0.03, 0.04), metal)
    elif kind == "slats":
        gap = rng.uniform(0.08, 0.2)
        w = rng.uniform(0.03, 0.1)
        for x in np.arange(-L / 2, L / 2, gap + w):
            b.box((x, 0, H / 2), (w / 2, 0.015, H / 2), metal)
        b.box((0, 0, H * 0.8), (L / 2, 0.03, 0.04), metal)
    else:  # solid boards or construction-site panels
        b.box((0, 0, H / 2), (L / 2, 0.02, H / 2), rng.uniform(0.2, 0.8))
    return Model(b.rows(), L, 0.3, H)


def _hedge(rng, bush=False):
    b = _B()
    if bush:
        L = rng.uniform(0.6, 3.0)
        D = L * rng.uniform(0.6, 1.0)
        H = rng.uniform(0.5, 2.2)
    else:
        L = float(np.exp(rng.uniform(np.log(2.0), np.log(30.0))))
        D = rng.uniform(0.5, 1.6)
        H = rng.uniform(0.6, 2.4)
    n = int(np.clip(L * D * H * rng.uniform(6, 12), 8, 360))
    r = np.clip(min(D, H) * rng.uniform(0.25, 0.45), 0.15, 0.6)
    pos = rng.uniform(-0.5, 0.5, size=(n, 3)) * np.array([L - r, D - r, H - r])
    pos[:, 2] += H / 2
    radii = r * rng.uniform(0.6, 1.3, size=(n, 3))
    radii[:, 2] = np.minimum(radii[:, 2], pos[:, 2])  # stay above the ground
    b.ell(pos, radii, refl=rng.uniform(0.25, 0.55), passp=rng.uniform(0.2, 0.6))
    if not bush and rng.random() < 0.3:  # a low wall under the hedge
        b.box((0, 0, 0.25), (L / 2, D / 2, 0.25), rng.uniform(0.3, 0.6))
    return Model(b.rows(), L, D, H)


def _bin(rng):
    b = _B()
    kind = rng.choice(["wheelie", "round", "large"], p=[0.5, 0.3, 0.2])
    refl = rng.uniform(0.1, 0.6)
    if kind == "wheelie":
        w, d, h = rng.uniform(0.5, 0.75), rng.uniform(0.55, 0.8), rng.uniform(0.9, 1.1)
        b.box((0, 0, h / 2 + 0.05), (d / 2, w / 2, h / 2), refl)
        b.box((d / 2 - 0.05, 0, h + 0.08), (0.1, w / 2, 0.03), refl)  # lid hinge
        size = (d, w, h + 0.1)
    elif kind == "round":
        r, h = rng.uniform(0.2, 0.35), rng.uniform(0.7, 1.1)
        b.cyl((0, 0, 0), (0, 0, h), r, r * 1.05, refl=refl)
        size = (2 * r, 2 * r, h)
    else:  # container / recycling bank
        w, d, h = rng.uniform(1.2, 2.2), rng.uniform(1.0, 1.6), rng.uniform(1.2, 1.8)
        b.box((0, 0, h / 2), (w / 2, d / 2, h / 2), refl)
        size = (w, d, h)
    return Model(b.rows(), *size)


def _bench(rng):
    b = _B()
    L = rng.uniform(1.2, 2.5)
    seat = rng.uniform(0.4, 0.48)
    d = rng.uniform(0.4, 0.6)
    wood = rng.uniform(0.2, 0.5)
    b.box((0, 0, seat), (L / 2, d / 2, 0.03), wood, passp=0.15)
    for x in (-L / 2 + 0.15, L / 2 - 0.15):
        b.box((x, 0, seat / 2), (0.03, d / 2 - 0.03, seat / 2), 0.4)
    top = seat
    if rng.random() < 0.7:  # backrest
        top = seat + rng.uniform(0.35, 0.5)
        b.box(
            (0, -d / 2, (seat + top) / 2),
            (L / 2, 0.02, (top - seat) / 2),
            wood,
            passp=0.2,
            roll=0.15,
        )
    return Model(b.rows(), L, d, top)


def _bike(b, rng, x, y, yaw):
    """One parked bicycle (wheels as tyre rings plus sparse spokes)."""
    R = rng.uniform(0.3, 0.36)
    wb = rng.uniform(1.0, 1.1)
    c, s = np.cos(yaw), np.sin(yaw)
    u = np.array([c, s, 0.0])
    base = np.array([x, y, 0.0])
    metal = rng.uniform(0.2, 0.7)
    hubs = [base + u * (-wb / 2) + (0, 0, R), base + u * (wb / 2) + (0, 0, R)]
    a = np.linspace(0, 2 * np.pi, 13)
    for h in hubs:
        ring = h + np.cos(a)[:, None] * u * R + np.sin(a)[:, None] * np.array([0, 0, R])
        for k in range(12):
            b.cyl(ring[k], ring[k + 1], 0.02, refl=0.1)
    seat = base + u * (-0.15) + (0, 0, R + 0.55)
    bar = base + u * (wb / 2 - 0.1) + (0, 0, R + 0.65)
    crank = base + (0, 0, R * 0.9)
    for p, q in ((hubs[0], seat), (seat, bar), (crank, seat), (crank, hubs[0])):
        b.cyl(p, q, 0.02, refl=metal)
    b.cyl(bar, hubs[1], 0.02, refl=metal)
    side = np.array([-s, c, 0.0])
    b.cyl(bar - side * 0.3, bar + side * 0.3, 0.015, refl=metal)


def _bikes(rng):
    b = _B()
    n = int(rng.choice([1, 1, 2, 3, 4, 6]))
    gap = rng.uniform(0.5, 0.9)
    yaw = np.pi / 2 + rng.normal(0, 0.15)
    for k in range(n):
        _bike(b, rng, (k - (n - 1) / 2) * gap, rng.normal(0, 0.1), yaw)
    if n > 1 and rng.random() < 0.5:  # the rack
        b.box((0, 0, 0.7), ((n - 1) * gap / 2 + 0.3, 0.02, 0.02), 0.5)
    return Model(b.rows(), max(1.0, (n - 1) * gap + 0.2), 1.2, 1.1)


def _shelter(rng):
    b = _B()
    L, D, H = rng.uniform(2.5, 6.0), rng.uniform(1.2, 1.8), rng.uniform(2.3, 2.8)
    metal = rng.uniform(0.3, 0.7)
    for x in (-L / 2, L / 2):
        for y in (-D / 2, D / 2):
            b.box((x, y, H / 2), (0.04, 0.04, H / 2), metal)
    b.box((0, 0, H), (L / 2 + 0.1, D / 2 + 0.15, 0.06), metal, passp=0.3)  # roof
    glass = rng.uniform(0.05, 0.2)
    b.box((0, -D / 2, H / 2 + 0.1), (L / 2, 0.01, H / 2 - 0.2), glass, passp=0.6)
    s = rng.choice([-1.0, 1.0])
    b.box((s * L / 2, 0, H / 2 + 0.1), (0.01, D / 2, H / 2 - 0.2), glass, passp=0.6)
    if rng.random() < 0.6:  # advertising panel
        b.box((-s * L / 2, 0, 1.2), (0.08, 0.6, 0.9), rng.uniform(0.4, 0.8))
    b.box((0, -D / 2 + 0.25, 0.45), (L / 2 * 0.8, 0.2, 0.03), 0.4)  # bench
    return Model(b.rows(), L, D, H)


def _cabinet(rng):
    b = _B()
    w, d, h = rng.uniform(0.4, 1.6), rng.uniform(0.25, 0.6), rng.uniform(0.6, 1.6)
    b.box((0, 0, h / 2), (w / 2, d / 2, h / 2), rng.uniform(0.2, 0.7))
    if rng.random() < 0.3:  # plinth
        b.box((0, 0, 0.08), (w / 2 + 0.05, d / 2 + 0.05, 0.08), 0.4)
    return Model(b.rows(), w, d, h)


def _bollards(rng):
    b = _B()
    n = int(rng.integers(1, 8))
    gap = rng.uniform(1.0, 2.0)
    r, h = rng.uniform(0.05, 0.15), rng.uniform(0.6, 1.2)
    refl = rng.uniform(0.2, 0.8)
    for k in range(n):
        x = (k - (n - 1) / 2) * gap
        b.cyl((x, 0, 0), (x, 0, h), r, refl=refl)
    return Model(b.rows(), max(2 * r, (n - 1) * gap + 2 * r), 2 * r, h)


def _barrier(rng):
    """Jersey barriers, planters or construction barriers in a row."""
    b = _B()
    kind = rng.choice(["jersey", "planter", "site"], p=[0.4, 0.3, 0.3])
    n = int(rng.integers(1, 6))
    refl = rng.uniform(0.3, 0.7)
    if kind == "jersey":
        seg, w, h = rng.uniform(2.0, 4.0), 0.6, rng.uniform(0.8, 1.05)
        L = n * seg
        b.box((0, 0, h * 0.2), (L / 2, w / 2, h * 0.2), refl)
        b.box((0, 0, h * 0.7), (L / 2, w / 4, h * 0.3), refl)
    elif kind == "planter":
        seg = rng.uniform(0.8, 1.8)
        w, h = seg * rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.9)
        L = n * (seg + 0.5)
        for k in range(n):
            x = (k - (n - 1) / 2) * (seg + 0.5)
            b.box((x, 0, h / 2), (seg / 2, w / 2, h / 2), refl)
            b.ell([(x, 0, h + 0.2)], [(seg / 2, w / 2, 0.35)], 0.4, passp=0.4)
        h += 0.5
    else:
        seg, w, h = rng.uniform(1.5, 3.5), 0.1, rng.uniform(1.0, 2.0)
        L = n * seg
        b.box((0, 0, h / 2), (L / 2, 0.02, h / 2), rng.uniform(0.3, 0.9), passp=0.5)
        for x in np.linspace(-L / 2, L / 2, n + 1):
            b.box((x, 0, 0.05), (0.3, 0.3, 0.05), 0.4)
    return Model(b.rows(), L, w, h)


def _fragment(rng):
    """A piece of a non-vehicle object, as left by a cut at the scan's edge."""
    label = _FRAGMENT_OF[rng.integers(len(_FRAGMENT_OF))]
    m = build_model(label, rng)
    rows = m.rows
    # keep the primitives on one side of a random vertical cut plane
    a = rng.uniform(0, 2 * np.pi)
    n = np.array([np.cos(a), np.sin(a)])
    proj = rows[:, 19:21] @ n
    cut = np.quantile(proj, rng.uniform(0.3, 0.7))
    keep = proj <= cut
    if rng.random() < 0.4:  # or a horizontal cut: the top outside the view
        keep = rows[:, 21] <= rng.uniform(0.3, 0.8) * max(m.height, 0.5)
    if not keep.any():
        keep[np.argmin(proj)] = True
    return Model(rows[keep], m.length, m.width, m.height, front_only=m.front_only)


def _vegetation(rng):
    """An irregular mass of foliage: shrubs and low crowns grown together."""
    b = _B()
    L = float(np.exp(rng.uniform(np.log(2.0), np.log(12.0))))
    D = rng.uniform(1.0, min(L, 5.0))
    n_blob = int(rng.integers(2, 7))
    leaf = rng.uniform(0.25, 0.55)
    for _ in range(n_blob):
        c = rng.uniform(-0.5, 0.5, 2) * np.array([L, D])
        h = rng.uniform(0.8, 5.0)
        w = rng.uniform(0.8, 3.0)
        z0 = rng.uniform(0.0, 0.4) * h if rng.random() < 0.4 else 0.0
        n = int(np.clip(w * w * (h - z0) * rng.uniform(3, 7), 6, 120))
        pos = rng.uniform(-0.5, 0.5, size=(n, 3)) * np.array([w, w, h - z0])
        pos[:, :2] += c
        pos[:, 2] += z0 + (h - z0) / 2
        r = rng.uniform(0.2, 0.55)
        radii = r * rng.uniform(0.6, 1.4, size=(n, 3))
        radii[:, 2] = np.minimum(radii[:, 2], np.maximum(pos[:, 2], 0.1))
        b.ell(pos, radii, refl=leaf, passp=rng.uniform(0.25, 0.65))
        if z0 > 0.3:  # stems under a raised crown
            for _ in range(int(rng.integers(1, 4))):
                x, y = c + rng.normal(0, 0.3, 2)
                b.cyl((x, y, 0), (x, y, z0 + 0.3), rng.uniform(0.03, 0.12), refl=0.3)
    rows = b.rows()
    return Model.from_extent(rows)


def _building_base(rng):
    """A building part with depth: a corner, a bay or an annex, mostly low.

    What segmentation keeps of a building close to the street: the lower
    floors (the upper ones cut away by the view or split off) with the
    return walls that give the piece its depth, window ledges, a plinth and
    steps before a door.
    """
    b = _B()
    L = float(np.exp(rng.uniform(np.log(2.5), np.log(12.0))))
    D = rng.uniform(1.0, 5.0)
    u = rng.random()  # mostly low: the upper floors out of the view
    H = rng.uniform(
        *((0.8, 2.0) if u < 0.5 else (2.0, 3.5) if u < 0.75 else (3.5, 8.0))
    )
    t = rng.uniform(0.2, 0.5)
    refl = rng.uniform(0.15, 0.7)
    b.box((0, 0, H / 2), (L / 2, t / 2, H / 2), refl)
    shape = rng.choice(["corner", "bay", "block"], p=[0.5, 0.25, 0.25])
    ends = [rng.choice([-1.0, 1.0])] if shape == "corner" else [-1.0, 1.0]
    for s in ends:  # return walls going back from the front face
        b.box((s * (L / 2 - t / 2), -D / 2, H / 2), (t / 2, D / 2, H / 2), refl)
    if shape == "block":  # a closed annex: its roof within the view
        b.box((0, -D + t / 2, H / 2), (L / 2, t / 2, H / 2), refl)
        b.box((0, -D / 2, H - 0.05), (L / 2, D / 2, 0.05), rng.uniform(0.1, 0.5))
    if rng.random() < 0.5:  # a protruding plinth
        ph = rng.uniform(0.2, 0.6)
        b.box((0, 0.05, ph / 2), (L / 2 + 0.03, t / 2 + 0.08, ph / 2), refl * 0.8)
    n_win = int(rng.integers(0, max(1, int(L / 2.0)) + 1))
    sill = rng.uniform(0.6, 1.1)
    xs = rng.uniform(-L / 2 + 0.6, L / 2 - 0.6, size=n_win)
    ws = rng.uniform(0.6, 1.4, size=n_win)
    glass = rng.uniform(0.03, 0.15), rng.uniform(0.3, 0.8)
    for z in np.arange(sill, H - 0.3, 3.0):  # one row of windows per storey
        top = min(H - 0.1, z + 1.3)
        for x, w in zip(xs, ws):  # the glass above a ledge
            b.box(
                (x, t / 2 + 0.001, (z + top) / 2), (w / 2, 0.01, (top - z) / 2), *glass
            )
            b.box((x, t / 2 + 0.06, z), (w / 2 + 0.05, 0.08, 0.03), refl)
    if rng.random() < 0.35:  # steps before a door
        w = rng.uniform(1.0, 3.0)
        x = rng.uniform(-L / 2 + w / 2, L / 2 - w / 2) if w < L else 0.0
        for k in range(int(rng.integers(1, 4))):
            h = 0.17 * (k + 1)
            d = 0.3 * (3 - k)
            b.box((x, t / 2 + d / 2, h / 2), (w / 2, d / 2, h / 2), 0.4)
    return Model.from_extent(b.rows())


_GROUP_OF = ("pole", "traffic_sign", "trunk", "tree", "street_light", "lamp_post")
_GROUP_CLUTTER = ("bush", "bin", "bench", "cabinet", "bollards", "bikes", "hedge")


def _group(rng):
    """Small street things standing close together: one segment in a real scan."""
    parts = []
    x = 0.0
    for k in range(int(rng.integers(2, 5))):
        if rng.random() < 0.5:
            m = build_model(_GROUP_OF[rng.integers(len(_GROUP_OF))], rng)
        else:
            m = _BUILDERS[_GROUP_CLUTTER[rng.integers(len(_GROUP_CLUTTER))]](rng)
        rows, lo, hi = place(m, rng.uniform(0, 2 * np.pi))
        w = hi[0] - lo[0]
        if k:
            x += w / 2
        parts.append(transform_rows(rows, np.eye(3), (x, rng.normal(0, 0.4), 0.0)))
        x += w / 2 + rng.uniform(0.1, 1.2)
    rows = np.concatenate(parts, axis=0)
    return Model.from_extent(rows)


_BUILDERS = {
    "wall": _wall,
    "facade": _long_facade,
    "fence": _fence,
    "hedge": _hedge,
    "bush": lambda rng: _hedge(rng, bush=True),
    "bin": _bin,
    "bench": _bench,
    "bikes": _bikes,
    "shelter": _shelter,
    "cabinet": _cabinet,
    "bollards": _bollards,
    "barrier": _barrier,
    "fragment": _fragment,
    "vegetation": _vegetation,
    "group": _group,
    "building_base": _building_base,
}


def build_clutter(rng, kind=None):
    """Draw one clutter object; returns ``(kind, model)``.

    Parameters
    ----------
    rng : numpy.random.Generator
    kind : str, default=None
        One of :data:`CLUTTER_KINDS`; ``None`` draws one by its frequency.
    """
    if kind is None:
        names = list(CLUTTER_KINDS)
        p = np.array([CLUTTER_KINDS[k] for k in names])
        kind = names[rng.choice(len(names), p=p / p.sum())]
    elif kind not in _BUILDERS:
        raise ValueError(
            f"unknown clutter kind {kind!r}; valid kinds are {list(CLUTTER_KINDS)}."
        )
    return kind, _BUILDERS[kind](rng)
