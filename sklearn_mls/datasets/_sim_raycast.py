"""Vectorised first-hit ray casting against primitive surfaces (numba).

The simulated scanner (:mod:`sklearn_mls.datasets._simulate`) describes every
surface as a row of a float64 *primitive table* (see :data:`NCOL`) and casts all
beams of a batch in one compiled, parallel kernel that returns, per ray, the
distance to the first surface hit, the primitive hit and the cosine of the
incidence angle. Porous surfaces (leaf clusters, glass) let a ray pass with a
per-primitive probability drawn from a counter-based hash, so results do not
depend on thread scheduling.

Primitive row layout (``NCOL`` float64 columns)::

    0      type: BOX, ELLIPSOID, CONE, TRIANGLE, ZPLANE
    1      reflectivity in (0, 1]
    2      pass-through probability in [0, 1)
    3      part id (free for the caller)
    4:7    centre c (box, ellipsoid), base point (cone), vertex v0 (triangle),
           point on the plane (z plane)
    7:16   local axes as rows (ax, ay, az) in world coordinates; for a
           triangle the edges e1 = v1 - v0, e2 = v2 - v0 and the unit normal
    16:19  box half extents / ellipsoid radii / cone (r0, r1, height)
    19:22  bounding-sphere centre
    22     bounding-sphere radius (< 0: no sphere test, the z plane)
    23     spare

Groups are contiguous ranges of primitives with an axis-aligned bounding box;
each ray tests the groups in its own range ``[g0, g1)``.

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_raycast import box_row, cast
>>> prims = box_row([5.0, 0.0, 0.0], [0.5, 0.5, 0.5])[None, :]
>>> t, hit, cos = cast(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), prims)
>>> float(t[0]), int(hit[0]), float(cos[0])
(4.5, 0, 1.0)
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import njit

__all__ = ["BOX", "CONE", "ELLIPSOID", "NCOL", "TRIANGLE", "ZPLANE", "cast"]

BOX, ELLIPSOID, CONE, TRIANGLE, ZPLANE = 0, 1, 2, 3, 4
NCOL = 24
_EPS = 1e-12


# ---------------------------------------------------------------- row helpers
def _frame_from_axis(axis):
    """An orthonormal frame (rows ax, ay, az) whose third axis is ``axis``."""
    az = np.asarray(axis, dtype=np.float64)
    az = az / np.linalg.norm(az)
    helper = (
        np.array([1.0, 0.0, 0.0]) if abs(az[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    )
    ax = np.cross(helper, az)
    ax /= np.linalg.norm(ax)
    ay = np.cross(az, ax)
    return np.stack([ax, ay, az])


def _new_rows(n, kind, refl, passp, part):
    """``n`` rows of primitive type ``kind``: columns 0 to 3 set, the rest 0."""
    rows = np.zeros((n, NCOL))
    rows[:, 0] = kind
    rows[:, 1], rows[:, 2], rows[:, 3] = refl, passp, part
    return rows


def box_row(center, half, axes=None, refl=0.5, passp=0.0, part=0):
    """One primitive row for an oriented box."""
    axes = np.eye(3) if axes is None else axes
    return box_rows(center, half, axes, refl, passp, part)[0]


def ellipsoid_rows(centers, radii, axes=None, refl=0.5, passp=0.0, part=0):
    """Rows for ``n`` ellipsoids (``centers``, ``radii`` of shape (n, 3))."""
    centers = np.atleast_2d(np.asarray(centers, dtype=np.float64))
    radii = np.atleast_2d(np.asarray(radii, dtype=np.float64))
    n = centers.shape[0]
    rows = _new_rows(n, ELLIPSOID, refl, passp, part)
    rows[:, 4:7] = centers
    if axes is None:
        rows[:, 7:16] = np.eye(3).ravel()
    else:
        rows[:, 7:16] = np.asarray(axes).reshape(-1, 9)
    rows[:, 16:19] = radii
    rows[:, 19:22] = centers
    rows[:, 22] = radii.max(axis=1)
    return rows


def cone_rows(p0, p1, r0, r1, refl=0.5, passp=0.0, part=0):
    """Rows for ``n`` capped truncated cones from ``p0`` to ``p1`` (n, 3)."""
    p0 = np.atleast_2d(np.asarray(p0, dtype=np.float64))
    p1 = np.atleast_2d(np.asarray(p1, dtype=np.float64))
    r0 = np.broadcast_to(np.asarray(r0, dtype=np.float64), (p0.shape[0],))
    r1 = np.broadcast_to(np.asarray(r1, dtype=np.float64), (p0.shape[0],))
    axis = p1 - p0
    h = np.linalg.norm(axis, axis=1)
    az = axis / np.maximum(h, _EPS)[:, None]
    helper = np.zeros_like(az)
    use_x = np.abs(az[:, 0]) < 0.9
    helper[use_x, 0] = 1.0
    helper[~use_x, 1] = 1.0
    ax = np.cross(helper, az)
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    ay = np.cross(az, ax)
    rows = _new_rows(p0.shape[0], CONE, refl, passp, part)
    rows[:, 4:7] = p0
    rows[:, 7:10], rows[:, 10:13], rows[:, 13:16] = ax, ay, az
    rows[:, 16], rows[:, 17], rows[:, 18] = r0, r1, np.maximum(h, 1e-6)
    rows[:, 19:22] = 0.5 * (p0 + p1)
    rows[:, 22] = np.hypot(0.5 * h, np.maximum(r0, r1))
    return rows


def cone_row(p0, p1, r0, r1=None, refl=0.5, passp=0.0, part=0):
    """A capped cylinder (``r1 is None``) or truncated cone from p0 to p1."""
    return cone_rows(p0, p1, r0, r0 if r1 is None else r1, refl, passp, part)[0]


def box_rows(centers, halves, axes, refl=0.5, passp=0.0, part=0):
    """Rows for ``n`` oriented boxes; ``axes`` (n, 9) are the local axes as rows."""
    centers = np.atleast_2d(np.asarray(centers, dtype=np.float64))
    halves = np.atleast_2d(np.asarray(halves, dtype=np.float64))
    rows = _new_rows(centers.shape[0], BOX, refl, passp, part)
    rows[:, 4:7] = centers
    rows[:, 7:16] = np.asarray(axes, dtype=np.float64).reshape(-1, 9)
    rows[:, 16:19] = halves
    rows[:, 19:22] = centers
    rows[:, 22] = np.linalg.norm(halves, axis=1)
    return rows


def triangle_rows(v0, v1, v2, refl=0.5, passp=0.0, part=0):
    """Rows for ``n`` triangles (vertex arrays of shape (n, 3))."""
    v0 = np.atleast_2d(np.asarray(v0, dtype=np.float64))
    v1 = np.atleast_2d(np.asarray(v1, dtype=np.float64))
    v2 = np.atleast_2d(np.asarray(v2, dtype=np.float64))
    e1, e2 = v1 - v0, v2 - v0
    nrm = np.cross(e1, e2)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), _EPS)
    rows = _new_rows(v0.shape[0], TRIANGLE, refl, passp, part)
    rows[:, 4:7] = v0
    rows[:, 7:10], rows[:, 10:13], rows[:, 13:16] = e1, e2, nrm
    cen = (v0 + v1 + v2) / 3.0
    rows[:, 19:22] = cen
    rows[:, 22] = np.sqrt(
        np.max(
            np.stack([((v - cen) ** 2).sum(1) for v in (v0, v1, v2)]),
            axis=0,
        )
    )
    return rows


def zplane_row(z=0.0, refl=0.2, part=0):
    """An infinite horizontal plane at height ``z`` (the ground under an object)."""
    row = np.zeros(NCOL)
    row[0] = ZPLANE
    row[1], row[3] = refl, part
    row[4:7] = (0.0, 0.0, z)
    row[7:16] = np.eye(3).ravel()
    row[22] = -1.0
    return row


def transform_rows(rows, rot, shift):
    """Rotate primitive rows by ``rot`` (3x3) and translate by ``shift``."""
    out = rows.copy()
    rot = np.asarray(rot, dtype=np.float64)
    shift = np.asarray(shift, dtype=np.float64)
    planes = rows[:, 0] == ZPLANE
    out[:, 4:7] = rows[:, 4:7] @ rot.T + shift
    for k in (7, 10, 13):
        out[:, k : k + 3] = rows[:, k : k + 3] @ rot.T
    out[:, 19:22] = rows[:, 19:22] @ rot.T + shift
    out[planes, 4:7] = rows[planes, 4:7] + shift  # a z plane only moves in z
    out[planes, 7:16] = rows[planes, 7:16]
    return out


def rows_boxes(rows):
    """Per-row AABBs ``(lo, hi)``, each (n, 3); z planes get +-1e9."""
    typ = rows[:, 0]
    c = rows[:, 4:7]
    A = rows[:, 7:16].reshape(-1, 3, 3)
    p = rows[:, 16:19]
    lo = np.full((rows.shape[0], 3), np.inf)
    hi = np.full((rows.shape[0], 3), -np.inf)
    m = typ == BOX
    if m.any():
        ext = np.einsum("nij,ni->nj", np.abs(A[m]), p[m])
        lo[m], hi[m] = c[m] - ext, c[m] + ext
    m = typ == ELLIPSOID
    if m.any():
        ext = np.sqrt(np.einsum("nij,ni->nj", A[m] ** 2, p[m] ** 2))
        lo[m], hi[m] = c[m] - ext, c[m] + ext
    m = typ == CONE
    if m.any():
        az = A[m, 2]
        top = c[m] + az * p[m, 2:3]
        rad = np.maximum(p[m, 0], p[m, 1])[:, None] * np.sqrt(np.clip(1 - az**2, 0, 1))
        lo[m] = np.minimum(c[m], top) - rad
        hi[m] = np.maximum(c[m], top) + rad
    m = typ == TRIANGLE
    if m.any():
        v = np.stack([c[m], c[m] + A[m, 0], c[m] + A[m, 1]])
        lo[m], hi[m] = v.min(0), v.max(0)
    m = typ == ZPLANE
    lo[m], hi[m] = -1e9, 1e9
    return lo, hi


def rows_extent(rows):
    """AABB ``(lo, hi)`` of primitive rows (exact for boxes, ellipsoids, triangles)."""
    keep = rows[:, 0] != ZPLANE
    if not keep.any():
        return np.zeros(3), np.zeros(3)
    lo, hi = rows_boxes(rows[keep])
    return lo.min(0), hi.max(0)


def chunk_order(rows, leaf=12):
    """Order rows into spatially coherent chunks of at most ``leaf`` rows.

    Returns the permutation and the chunk boundaries (a kd split on the
    bounding-sphere centres), so each chunk gets a tight AABB.
    """
    n = rows.shape[0]
    order = np.arange(n)
    bounds = [0]
    cen = rows[:, 19:22]
    stack = [(0, n)]
    out = []
    while stack:
        s, e = stack.pop()
        if e - s <= leaf:
            out.append((s, e))
            continue
        idx = order[s:e]
        axis = int(np.argmax(np.ptp(cen[idx], axis=0)))
        srt = idx[np.argsort(cen[idx, axis], kind="stable")]
        order[s:e] = srt
        mid = (s + e) // 2
        stack.append((mid, e))
        stack.append((s, mid))
    out.sort()
    bounds = [s for s, _ in out] + [n]
    return order, np.asarray(bounds, dtype=np.int64)


# -------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _hash_uniform(a, b, seed):
    # splitmix64 on a combined counter: a uniform float in [0, 1)
    x = (np.uint64(a) * np.uint64(0x9E3779B97F4A7C15)) ^ (
        np.uint64(b) * np.uint64(0xC2B2AE3D27D4EB4F)
    )
    x ^= np.uint64(seed)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    x = x ^ (x >> np.uint64(31))
    return (x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _intersect(pr, ox, oy, oz, dx, dy, dz, tmin):
    """Entry distance (> tmin) and incidence cosine of one ray on one primitive."""
    typ = int(pr[0])
    if typ == ZPLANE:
        if abs(dz) < _EPS:
            return np.inf, 0.0
        t = (pr[6] - oz) / dz
        if t <= tmin:
            return np.inf, 0.0
        return t, abs(dz)
    if typ == TRIANGLE:
        e1x, e1y, e1z = pr[7], pr[8], pr[9]
        e2x, e2y, e2z = pr[10], pr[11], pr[12]
        px = dy * e2z - dz * e2y
        py = dz * e2x - dx * e2z
        pz = dx * e2y - dy * e2x
        det = e1x * px + e1y * py + e1z * pz
        if abs(det) < _EPS:
            return np.inf, 0.0
        inv = 1.0 / det
        sx, sy, sz = ox - pr[4], oy - pr[5], oz - pr[6]
        u = (sx * px + sy * py + sz * pz) * inv
        if u < 0.0 or u > 1.0:
            return np.inf, 0.0
        qx = sy * e1z - sz * e1y
        qy = sz * e1x - sx * e1z
        qz = sx * e1y - sy * e1x
        v = (dx * qx + dy * qy + dz * qz) * inv
        if v < 0.0 or u + v > 1.0:
            return np.inf, 0.0
        t = (e2x * qx + e2y * qy + e2z * qz) * inv
        if t <= tmin:
            return np.inf, 0.0
        return t, abs(dx * pr[13] + dy * pr[14] + dz * pr[15])
    # local frame
    wx, wy, wz = ox - pr[4], oy - pr[5], oz - pr[6]
    lox = wx * pr[7] + wy * pr[8] + wz * pr[9]
    loy = wx * pr[10] + wy * pr[11] + wz * pr[12]
    loz = wx * pr[13] + wy * pr[14] + wz * pr[15]
    ldx = dx * pr[7] + dy * pr[8] + dz * pr[9]
    ldy = dx * pr[10] + dy * pr[11] + dz * pr[12]
    ldz = dx * pr[13] + dy * pr[14] + dz * pr[15]
    if typ == BOX:
        tn = -np.inf
        tf = np.inf
        cn = 0.0
        cf = 0.0
        for k in range(3):
            if k == 0:
                o, d, h = lox, ldx, pr[16]
            elif k == 1:
                o, d, h = loy, ldy, pr[17]
            else:
                o, d, h = loz, ldz, pr[18]
            if abs(d) < _EPS:
                if abs(o) > h:
                    return np.inf, 0.0
                continue
            t1 = (-h - o) / d
            t2 = (h - o) / d
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > tn:
                tn = t1
                cn = abs(d)
            if t2 < tf:
                tf = t2
                cf = abs(d)
            if tn > tf:
                return np.inf, 0.0
        if tn > tmin:
            return tn, cn
        if tf > tmin:
            return tf, cf
        return np.inf, 0.0
    if typ == ELLIPSOID:
        ax, ay, az = pr[16], pr[17], pr[18]
        px, py, pz = lox / ax, loy / ay, loz / az
        qx, qy, qz = ldx / ax, ldy / ay, ldz / az
        a = qx * qx + qy * qy + qz * qz
        b = 2.0 * (px * qx + py * qy + pz * qz)
        c = px * px + py * py + pz * pz - 1.0
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return np.inf, 0.0
        sq = np.sqrt(disc)
        t = (-b - sq) / (2.0 * a)
        if t <= tmin:
            t = (-b + sq) / (2.0 * a)
            if t <= tmin:
                return np.inf, 0.0
        hx = (lox + t * ldx) / (ax * ax)
        hy = (loy + t * ldy) / (ay * ay)
        hz = (loz + t * ldz) / (az * az)
        nn = np.sqrt(hx * hx + hy * hy + hz * hz)
        if nn < _EPS:
            return t, 1.0
        return t, abs(hx * ldx + hy * ldy + hz * ldz) / nn
    if typ == CONE:
        r0, r1, h = pr[16], pr[17], pr[18]
        k = (r1 - r0) / h
        best = np.inf
        bcos = 0.0
        rz = r0 + k * loz
        a = ldx * ldx + ldy * ldy - k * k * ldz * ldz
        b = 2.0 * (lox * ldx + loy * ldy - k * rz * ldz)
        c = lox * lox + loy * loy - rz * rz
        if abs(a) > _EPS:
            disc = b * b - 4.0 * a * c
            if disc >= 0.0:
                sq = np.sqrt(disc)
                for s in (-1.0, 1.0):
                    t = (-b + s * sq) / (2.0 * a)
                    if t > tmin and t < best:
                        z = loz + t * ldz
                        if z >= 0.0 and z <= h and r0 + k * z >= 0.0:
                            x = lox + t * ldx
                            y = loy + t * ldy
                            gz = -k * (r0 + k * z)
                            nn = np.sqrt(x * x + y * y + gz * gz)
                            best = t
                            bcos = abs(x * ldx + y * ldy + gz * ldz) / max(nn, _EPS)
        elif abs(b) > _EPS:
            t = -c / b
            if t > tmin and t < best:
                z = loz + t * ldz
                if z >= 0.0 and z <= h:
                    best = t
                    bcos = 0.5
        if abs(ldz) > _EPS:
            for cap in range(2):
                zc = 0.0 if cap == 0 else h
                rc = r0 if cap == 0 else r1
                t = (zc - loz) / ldz
                if t > tmin and t < best:
                    x = lox + t * ldx
                    y = loy + t * ldy
                    if x * x + y * y <= rc * rc:
                        best = t
                        bcos = abs(ldz)
        return best, bcos
    return np.inf, 0.0


@njit(cache=True, inline="always")
def _slab(ox, oy, oz, dx, dy, dz, lo, hi, tn, tf):
    """Ray-AABB overlap on [tn, tf]."""
    for k in range(3):
        o = ox if k == 0 else (oy if k == 1 else oz)
        d = dx if k == 0 else (dy if k == 1 else dz)
        if abs(d) < _EPS:
            if o < lo[k] or o > hi[k]:
                return False
            continue
        t1 = (lo[k] - o) / d
        t2 = (hi[k] - o) / d
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > tn:
            tn = t1
        if t2 < tf:
            tf = t2
        if tn > tf:
            return False
    return True


@njit(cache=True)
def _trace_groups(ray, tmin, hit, ga, gb, groups, prims, key, seed):
    """First hit among the primitives of groups [ga, gb), closer than ``best``.

    ``ray`` is ``(ox, oy, oz, dx, dy, dz)``; ``hit`` the best so far,
    ``(best, bp, bc)`` (distance, primitive, cosine), which is returned updated;
    ``groups`` is ``(glo, ghi, gstart, gend)``.
    """
    ox, oy, oz, dx, dy, dz = ray
    best, bp, bc = hit
    glo, ghi, gstart, gend = groups
    for g in range(ga, gb):
        if not _slab(ox, oy, oz, dx, dy, dz, glo[g], ghi[g], tmin, best):
            continue
        for p in range(gstart[g], gend[g]):
            rad = prims[p, 22]
            if rad >= 0.0:
                wx = prims[p, 19] - ox
                wy = prims[p, 20] - oy
                wz = prims[p, 21] - oz
                tc = wx * dx + wy * dy + wz * dz
                if tc + rad < tmin or tc - rad > best:
                    continue
                d2 = wx * wx + wy * wy + wz * wz - tc * tc
                if d2 > rad * rad:
                    continue
            t, c = _intersect(prims[p], ox, oy, oz, dx, dy, dz, tmin)
            if t < best:
                q = prims[p, 2]
                if q > 0.0 and _hash_uniform(key, p, seed) < q:
                    continue
                best = t
                bp = p
                bc = c
    return best, bp, bc


@njit(cache=True, inline="always")
def _detected(prims, bp, bc, best, det_range, keep_frac, key, seed):
    if det_range <= 0.0:
        return True
    # detection: dark, far and grazing returns drop out
    s = prims[bp, 1] * bc * (det_range / max(best, 1e-3)) ** 2
    pdet = (1.0 - np.exp(-s)) * keep_frac
    return _hash_uniform(key, 0x7FFFFFFF, seed + np.uint64(1)) < pdet


@njit(cache=True, inline="always")
def _ray(orig, oi, dirs, r):
    """Ray ``r`` as ``(ox, oy, oz, dx, dy, dz)``, from origin row ``oi``."""
    return (
        orig[oi, 0],
        orig[oi, 1],
        orig[oi, 2],
        dirs[r, 0],
        dirs[r, 1],
        dirs[r, 2],
    )


@njit(cache=True, inline="always")
def _no_hits(n):
    """Per-ray distance, primitive and cosine of ``n`` rays without a hit."""
    return np.full(n, np.inf), np.full(n, -1, dtype=np.int64), np.zeros(n)


@njit(cache=True, parallel=True)
def _cast_kernel(
    orig,
    oidx,
    dirs,
    robj,
    g0,
    g1,
    prims,
    gstart,
    gend,
    glo,
    ghi,
    tmin,
    tmax,
    seed,
    det_range,
    keep_frac,
    want_role,
):
    n = dirs.shape[0]
    out_t, out_p, out_c = _no_hits(n)
    groups = (glo, ghi, gstart, gend)
    for r in prange(n):
        ray = _ray(orig, oidx[r], dirs, r)
        ob = robj[r]
        hit = (tmax, -1, 0.0)
        best, bp, bc = _trace_groups(
            ray, tmin, hit, g0[ob], g1[ob], groups, prims, r, seed
        )
        if bp < 0 or (want_role >= 0.0 and prims[bp, 3] != want_role):
            continue
        if _detected(prims, bp, bc, best, det_range, keep_frac, r, seed):
            out_t[r], out_p[r], out_c[r] = best, bp, bc
    return out_t, out_p, out_c


@njit(cache=True, parallel=True)
def _cast_scene_kernel(
    orig,
    dirs,
    key0,
    cell_start,
    cell_objs,
    x0,
    cs,
    olo,
    ohi,
    og0,
    og1,
    glo,
    ghi,
    gstart,
    gend,
    prims,
    tmin,
    tmax,
    seed,
    det_range,
    keep_frac,
):
    n = dirs.shape[0]
    ncell = cell_start.shape[0] - 1
    out_t, out_p, out_c = _no_hits(n)
    groups = (glo, ghi, gstart, gend)
    for r in prange(n):
        ray = _ray(orig, r, dirs, r)
        ox, oy, oz, dx, dy, dz = ray
        key = key0 + r
        best = tmax
        bp = -1
        bc = 0.0
        c = int(np.floor((ox - x0) / cs))
        c = min(max(c, 0), ncell - 1)
        while True:
            for j in range(cell_start[c], cell_start[c + 1]):
                k = cell_objs[j]
                if not _slab(ox, oy, oz, dx, dy, dz, olo[k], ohi[k], tmin, best):
                    continue
                best, bp, bc = _trace_groups(
                    ray, tmin, (best, bp, bc), og0[k], og1[k], groups, prims, key, seed
                )
            if abs(dx) < _EPS:
                break
            if dx > 0:
                tb = (x0 + (c + 1) * cs - ox) / dx
                c += 1
            else:
                tb = (x0 + c * cs - ox) / dx
                c -= 1
            if tb > best or c < 0 or c >= ncell:
                break
        if bp >= 0 and _detected(prims, bp, bc, best, det_range, keep_frac, key, seed):
            out_t[r], out_p[r], out_c[r] = best, bp, bc
    return out_t, out_p, out_c


def cast(
    origins,
    directions,
    prims,
    *,
    groups=None,
    origin_index=None,
    ray_object=None,
    object_groups=None,
    tmin=1e-3,
    tmax=1e4,
    seed=0,
    detection_range=0.0,
    dropout=0.0,
    role=-1,
):
    """Cast rays and return the first hit of each.

    Parameters
    ----------
    origins : ndarray of shape (n_origins, 3)
        Ray origins; ray ``r`` starts at ``origins[origin_index[r]]``.
    directions : ndarray of shape (n_rays, 3)
        Unit ray directions.
    prims : ndarray of shape (n_prims, NCOL)
        The primitive table.
    groups : ndarray of shape (n_groups, 2), default=None
        ``[start, end)`` primitive range of each group (each gets an AABB);
        ``None`` is one group with every primitive.
    origin_index : ndarray of shape (n_rays,), default=None
        ``None`` means ``n_origins == n_rays`` and ray r uses origin r.
    ray_object : ndarray of shape (n_rays,), default=None
        Object of each ray; the ray tests the groups ``object_groups[obj]``.
        ``None``: every ray tests every group.
    object_groups : ndarray of shape (n_objects, 2), default=None
        ``[g0, g1)`` group range of each object.
    tmin, tmax : float
        Ray segment searched.
    seed : int
        Seed of the pass-through and detection hashes.
    detection_range : float, default=0.0
        When > 0, a hit is recorded with probability
        ``(1 - exp(-refl * cos * (detection_range / t) ** 2)) * (1 - dropout)``
        (see :class:`SensorProfile`); lost returns read as no hit.
    dropout : float, default=0.0
        Random pulse loss (with ``detection_range > 0``).
    role : float, default=-1
        When >= 0, hits on primitives whose column 3 differs read as no hit.

    Returns
    -------
    t : ndarray of shape (n_rays,)
        Distance to the first hit, ``inf`` where none.
    prim : ndarray of shape (n_rays,) of int64
        Index of the primitive hit, -1 where none.
    cos : ndarray of shape (n_rays,)
        Absolute cosine between the ray and the surface normal at the hit.
    """
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    prims = np.ascontiguousarray(prims, dtype=np.float64)
    n = directions.shape[0]
    if origin_index is None:
        if origins.shape[0] == 1:
            origin_index = np.zeros(n, dtype=np.int64)
        elif origins.shape[0] == n:
            origin_index = np.arange(n, dtype=np.int64)
        else:
            raise ValueError("origins must have one row per ray without origin_index.")
    if groups is None:
        groups = np.array([[0, prims.shape[0]]], dtype=np.int64)
    groups = np.ascontiguousarray(groups, dtype=np.int64)
    glo, ghi = group_boxes(prims, groups)
    if ray_object is None:
        ray_object = np.zeros(n, dtype=np.int64)
        object_groups = np.array([[0, groups.shape[0]]], dtype=np.int64)
    object_groups = np.asarray(object_groups, dtype=np.int64)
    return _cast_kernel(
        origins,
        np.ascontiguousarray(origin_index, dtype=np.int64),
        directions,
        np.ascontiguousarray(ray_object, dtype=np.int64),
        np.ascontiguousarray(object_groups[:, 0]),
        np.ascontiguousarray(object_groups[:, 1]),
        prims,
        np.ascontiguousarray(groups[:, 0]),
        np.ascontiguousarray(groups[:, 1]),
        glo,
        ghi,
        float(tmin),
        float(tmax),
        np.uint64(seed % (2**63)),
        float(detection_range),
        1.0 - float(dropout),
        float(role),
    )


def group_boxes(prims, groups):
    """AABB of every primitive group, (n_groups, 3) lows and highs."""
    glo = np.zeros((groups.shape[0], 3))
    ghi = -np.ones((groups.shape[0], 3))
    nonempty = groups[:, 1] > groups[:, 0]
    if prims.shape[0] and nonempty.any():
        lo, hi = rows_boxes(prims)
        lo -= 1e-6
        hi += 1e-6
        st = groups[nonempty, 0]
        order = np.argsort(st, kind="stable")
        st_sorted = st[order]
        ends = groups[nonempty, 1][order]
        nxt = np.append(st_sorted[1:], prims.shape[0])
        if np.all(ends == nxt):
            # contiguous, non-overlapping ranges: reduce on their starts
            gl = np.minimum.reduceat(lo, st_sorted)
            gh = np.maximum.reduceat(hi, st_sorted)
        else:
            gl = np.array([lo[s:e].min(0) for s, e in zip(st_sorted, ends)])
            gh = np.array([hi[s:e].max(0) for s, e in zip(st_sorted, ends)])
        idx = np.nonzero(nonempty)[0][order]
        glo[idx], ghi[idx] = gl, gh
    return glo, ghi


class SceneIndex:
    """Primitives of a whole scene, indexed for :meth:`cast`.

    Objects (contiguous primitive ranges, each split into spatial chunks) are
    registered in the cells of a 1-D grid along x (the street axis); a ray
    walks the cells from its origin outward and stops once the next cell lies
    beyond its current first hit.

    Parameters
    ----------
    prims : ndarray of shape (n_prims, NCOL)
    objects : ndarray of shape (n_objects, 2)
        ``[start, end)`` primitive range of each object (the caller orders
        each object's rows with :func:`chunk_order` first).
    chunks : list of ndarray
        Chunk boundaries (relative to the object's start, ending with its
        length) of each object.
    cell : float, default=4.0
        Grid cell size along x, metres.
    """

    def __init__(self, prims, objects, chunks, cell=4.0):
        self.prims = np.ascontiguousarray(prims, dtype=np.float64)
        objects = np.asarray(objects, dtype=np.int64)
        gs, ge, og0, og1 = [], [], [], []
        for (s, _e), b in zip(objects, chunks):
            og0.append(len(gs))
            gs.extend((s + b[:-1]).tolist())
            ge.extend((s + b[1:]).tolist())
            og1.append(len(gs))
        self.groups = np.column_stack([gs, ge]).astype(np.int64)
        self.glo, self.ghi = group_boxes(self.prims, self.groups)
        self.og0 = np.asarray(og0, dtype=np.int64)
        self.og1 = np.asarray(og1, dtype=np.int64)
        self.olo = np.array([self.glo[a:b].min(0) for a, b in zip(og0, og1)])
        self.ohi = np.array([self.ghi[a:b].max(0) for a, b in zip(og0, og1)])
        x_lo, x_hi = float(self.olo[:, 0].min()), float(self.ohi[:, 0].max())
        self.x0 = x_lo
        self.cs = float(cell)
        ncell = max(1, int(np.ceil((x_hi - x_lo) / cell)))
        c0 = np.clip(
            np.floor((self.olo[:, 0] - x_lo) / cell).astype(np.int64), 0, ncell - 1
        )
        c1 = np.clip(
            np.floor((self.ohi[:, 0] - x_lo) / cell).astype(np.int64), 0, ncell - 1
        )
        cnt = c1 - c0 + 1
        obj = np.repeat(np.arange(len(c0)), cnt)
        cell_of = c0[obj] + (
            np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        )
        order = np.argsort(cell_of, kind="stable")
        self.cell_objs = obj[order].astype(np.int64)
        self.cell_start = np.concatenate(
            [[0], np.cumsum(np.bincount(cell_of, minlength=ncell))]
        )

    def cast(
        self,
        origins,
        directions,
        *,
        key0=0,
        tmin=1e-3,
        tmax=1e4,
        seed=0,
        detection_range=0.0,
        dropout=0.0,
    ):
        """First hits of rays (one origin per ray); see :func:`cast`."""
        return _cast_scene_kernel(
            np.ascontiguousarray(origins, dtype=np.float64),
            np.ascontiguousarray(directions, dtype=np.float64),
            np.int64(key0),
            self.cell_start,
            self.cell_objs,
            self.x0,
            self.cs,
            self.olo,
            self.ohi,
            self.og0,
            self.og1,
            self.glo,
            self.ghi,
            np.ascontiguousarray(self.groups[:, 0]),
            np.ascontiguousarray(self.groups[:, 1]),
            self.prims,
            float(tmin),
            float(tmax),
            np.uint64(seed % (2**63)),
            float(detection_range),
            1.0 - float(dropout),
        )
