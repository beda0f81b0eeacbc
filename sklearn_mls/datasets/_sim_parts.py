"""Primitive building blocks shared by the simulator's object models.

:class:`Model` is a primitive table (see :mod:`._sim_raycast`) plus the
object's true size; :class:`_B` collects boxes, cones, ellipsoids and
triangles and builds their rows in a few vectorised calls. The model
builders (:mod:`._sim_models`, :mod:`._sim_furniture`, :mod:`._sim_clutter`)
all build on these.

Examples
--------
>>> from sklearn_mls.datasets._sim_parts import _B, Model
>>> b = _B()
>>> b.box((0, 0, 0.5), (1.0, 0.5, 0.5), refl=0.4)
>>> b.cyl((2, 0, 0), (2, 0, 3), 0.1)
>>> m = Model(b.rows(), 2.0, 1.0, 3.0)
>>> m.rows.shape, m.height
((2, 24), 3.0)
"""

from __future__ import annotations

import numpy as np

from ._sim_raycast import (
    NCOL,
    box_rows,
    cone_rows,
    ellipsoid_rows,
    rows_extent,
    triangle_rows,
)

__all__ = ["Model", "stretch_x"]


class Model:
    """A primitive table plus the object's true size."""

    __slots__ = ("rows", "length", "width", "height", "front_only")

    def __init__(self, rows, length, width, height, front_only=False):
        self.rows = rows
        self.length = float(length)
        self.width = float(width)
        self.height = float(height)
        self.front_only = front_only  # seen from its +y side only (facades)

    @classmethod
    def from_extent(cls, rows):
        """The model of ``rows`` sized by their bounding box (height: top z)."""
        lo, hi = rows_extent(rows)
        return cls(rows, hi[0] - lo[0], hi[1] - lo[1], hi[2])


class _B:
    """Collects primitives and builds their rows in a few vectorised calls."""

    def __init__(self):
        self.parts = []  # ready-made row blocks
        self._box = []
        self._cyl = []
        self._tri = []

    def box(self, center, half, refl, passp=0.0, yaw=0.0, pitch=0.0, roll=0.0):
        axes = (
            _EYE9
            if (yaw == 0.0 and pitch == 0.0 and roll == 0.0)
            else _rot(yaw, pitch, roll).ravel()
        )
        self._box.append((*center, *half, *axes, refl, passp))

    def cyl(self, p0, p1, r0, r1=None, refl=0.5, passp=0.0):
        self._cyl.append((*p0, *p1, r0, r0 if r1 is None else r1, refl, passp))

    def ell(self, centers, radii, refl=0.5, passp=0.0, axes=None):
        self.parts.append(ellipsoid_rows(centers, radii, axes, refl, passp))

    def tri(self, v0, v1, v2, refl=0.5, passp=0.0):
        v0, v1, v2 = np.atleast_2d(v0), np.atleast_2d(v1), np.atleast_2d(v2)
        n = v0.shape[0]
        block = np.empty((n, 11))
        block[:, 0:3], block[:, 3:6], block[:, 6:9] = v0, v1, v2
        block[:, 9], block[:, 10] = refl, passp
        self._tri.append(block)

    def poly(self, verts, refl=0.5, passp=0.0):
        """A convex planar polygon as a triangle fan."""
        v = np.asarray(verts, dtype=np.float64)
        n = len(v)
        self.tri(np.repeat(v[:1], n - 2, 0), v[1:-1], v[2:], refl, passp)

    def prism(self, profile_xz, y0, y1, cap_mat, edge_mats):
        """Extrude a convex x-z polygon over ``y0..y1``.

        ``cap_mat`` is (refl, passp) of both side faces, ``edge_mats`` a list of
        (refl, passp), one per polygon edge (edge i joins vertex i and i+1).
        """
        p = np.asarray(profile_xz, dtype=np.float64)
        n = len(p)
        a = np.column_stack([p[:, 0], np.full(n, y0), p[:, 1]])
        b = np.column_stack([p[:, 0], np.full(n, y1), p[:, 1]])
        self.poly(a, *cap_mat)
        self.poly(b, *cap_mat)
        j = (np.arange(n) + 1) % n
        mats = np.asarray(edge_mats, dtype=np.float64)
        block = np.empty((2 * n, 11))
        block[:n, 0:3], block[:n, 3:6], block[:n, 6:9] = a, a[j], b[j]
        block[n:, 0:3], block[n:, 3:6], block[n:, 6:9] = a, b[j], b
        block[:n, 9:11] = mats
        block[n:, 9:11] = mats
        self._tri.append(block)

    def rows(self):
        out = list(self.parts)
        if self._box:
            b = np.asarray(self._box, dtype=np.float64)
            out.append(box_rows(b[:, 0:3], b[:, 3:6], b[:, 6:15], b[:, 15], b[:, 16]))
        if self._cyl:
            c = np.asarray(self._cyl, dtype=np.float64)
            out.append(
                cone_rows(c[:, 0:3], c[:, 3:6], c[:, 6], c[:, 7], c[:, 8], c[:, 9])
            )
        if self._tri:
            t = np.concatenate(self._tri, axis=0)
            out.append(
                triangle_rows(t[:, 0:3], t[:, 3:6], t[:, 6:9], t[:, 9], t[:, 10])
            )
        return np.concatenate(out, axis=0) if out else np.zeros((0, NCOL))


_EYE9 = tuple(np.eye(3).ravel().tolist())


def _rot(yaw=0.0, pitch=0.0, roll=0.0):
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    # rows of the returned matrix are the local axes in the parent frame
    return (rz @ ry @ rx).T


def stretch_x(rows, f):
    """Scale a canonical-frame model's x coordinates (its length) by ``f``.

    Exact for world-aligned boxes (centre x and half extent x) and triangles
    (first vertex x and both edges' x); every bounding-sphere centre moves
    with them and the bounding radius grows by ``f`` (kept when ``f < 1``,
    so it stays an upper bound). Returns a scaled copy of ``rows``.
    """
    out = rows.copy()
    out[:, 4] *= f
    out[:, 19] *= f
    box = out[:, 0] == 0
    out[box, 16] *= f
    tri = out[:, 0] == 3
    out[tri, 7] *= f
    out[tri, 10] *= f
    out[:, 22] *= max(f, 1.0)
    return out
