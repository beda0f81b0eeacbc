"""Numba kernels of :class:`~sklearn_mls.PFHExtractor`: pair features and the
PFH, SPFH and FPFH histograms.

They work on one block of Morton-sorted segments with CSR neighbourhoods,
as laid out by the spatial kernels (:mod:`sklearn_mls.utils._spatial_kernels`,
whose module docstring describes the arrays). Parallel loops run over fixed
blocks of rows; each block writes only its own output rows, so results do
not depend on the number of threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._jit import PARALLEL_BLOCK as _BLOCK
from ._jit import njit
from ._jit import parallel_kernel as _parallel
from .utils._spatial_kernels import collect_neighbours


@njit(cache=True)
def _longest(ptr, rows):
    """Longest CSR neighbourhood among ``rows`` (at least 1)."""
    maxlen = 1
    for r in range(rows.shape[0]):
        i = rows[r]
        maxlen = max(maxlen, ptr[i + 1] - ptr[i])
    return maxlen


@njit(cache=True, inline="always")
def _row_blocks(ptr, rows):
    """Number of ``rows``, of blocks of them, and their longest neighbourhood."""
    n_rows = rows.shape[0]
    return n_rows, (n_rows + _BLOCK - 1) // _BLOCK, _longest(ptr, rows)


@njit(cache=True, inline="always")
def _segment_neighbours(nbr, ptr, i, seg, offsets, kmax, ids):
    """:func:`collect_neighbours` of row ``i`` within its segment."""
    s = seg[i]
    return collect_neighbours(nbr, ptr, i, offsets[s], offsets[s + 1], kmax, ids)


# PCL's d_pi_ is the float32 value of 1 / (2 pi); PCL bins theta with it
PCL_D_PI = float(np.float32(1.0 / (2.0 * np.pi)))
# |cos| differences below this count as a tie in the source choice
TIE = 1e-12


# ------------------------------------------------------------ pair features
@njit(cache=True, inline="always")
def _pair_features(xyz, nrm, p1, p2):
    """PCL's ``computePairFeatures`` for points ``p1``, ``p2`` (row indices).

    Returns ``(ok, y, x, f2, f3)``: ``theta = atan2(y, x)`` (``f1`` in PCL,
    left as its two arguments so that the binning needs no ``atan2``),
    ``f2`` = alpha, ``f3`` = phi. ``ok`` is False for coincident points, a
    connecting line parallel to the source normal (PCL's two failure cases)
    or a missing (NaN) normal.
    """
    n1x = nrm[p1, 0]
    n1y = nrm[p1, 1]
    n1z = nrm[p1, 2]
    n2x = nrm[p2, 0]
    n2y = nrm[p2, 1]
    n2z = nrm[p2, 2]
    if n1x != n1x or n2x != n2x:
        return False, 0.0, 0.0, 0.0, 0.0
    dx = xyz[p2, 0] - xyz[p1, 0]
    dy = xyz[p2, 1] - xyz[p1, 1]
    dz = xyz[p2, 2] - xyz[p1, 2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    a1 = (n1x * dx + n1y * dy + n1z * dz) / d
    a2 = (n2x * dx + n2y * dy + n2z * dz) / d
    # PCL: swap when acos(|a1|) > acos(|a2|); acos is decreasing on [0, 1]
    # (values above 1 from round-off are NaN for acos: never a swap). A
    # difference below TIE is a tie (no swap, PCL's rule for equal angles), so
    # that round-off in the normals cannot flip the choice.
    b1 = abs(a1)
    b2 = abs(a2)
    if b2 - b1 > TIE and b2 <= 1.0:
        ux, uy, uz = n2x, n2y, n2z
        tx, ty, tz = n1x, n1y, n1z
        dx, dy, dz = -dx, -dy, -dz
        f3 = -a2
    else:
        ux, uy, uz = n1x, n1y, n1z
        tx, ty, tz = n2x, n2y, n2z
        f3 = a1
    # v = dp x u, normalised; w = u x v
    vx = dy * uz - dz * uy
    vy = dz * ux - dx * uz
    vz = dx * uy - dy * ux
    vn = math.sqrt(vx * vx + vy * vy + vz * vz)
    if vn == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    vx /= vn
    vy /= vn
    vz /= vn
    wx = uy * vz - uz * vy
    wy = uz * vx - ux * vz
    wz = ux * vy - uy * vx
    f2 = vx * tx + vy * ty + vz * tz
    y = wx * tx + wy * ty + wz * tz
    x = ux * tx + uy * ty + uz * tz
    # round-off around 0 would decide a bin (theta = +-pi for opposite
    # normals, alpha or phi = 0 for parallel ones): snap it to exact 0
    if abs(y) < TIE:
        y = 0.0
    if abs(x) < TIE:
        x = 0.0
    if abs(f2) < TIE:
        f2 = 0.0
    if abs(f3) < TIE:
        f3 = 0.0
    return True, y, x, f2, f3


def theta_boundaries(nb, d_pi=PCL_D_PI):
    """Cosines and sines of the theta bin boundaries of PCL's binning.

    PCL's bin is ``floor(nb (theta + pi) d_pi)``: bin ``j`` starts at
    ``theta_j = j / (nb d_pi) - pi``, ``j = 1 .. nb - 1``.
    """
    j = np.arange(1, nb, dtype=np.float64)
    beta = j / (nb * d_pi) - np.pi
    return np.cos(beta), np.sin(beta)


@njit(cache=True, inline="always")
def _theta_bin(y, x, bc, bs, nb, d_pi):
    """``floor(nb (atan2(y, x) + pi) d_pi)`` clamped, without ``atan2``.

    Counts the boundaries ``theta_j <= theta``, comparing directions by the
    sign of a cross product within a half-plane (``y == -0.0`` never occurs:
    the pair features snap tiny values to ``+0.0``).
    """
    if x == 0.0 and y == 0.0:  # atan2(0, 0) = 0
        return _bin(math.pi * d_pi, nb)
    h = 0
    for j in range(nb - 1):
        cross = bc[j] * y - bs[j] * x  # r sin(theta - theta_j)
        if bs[j] >= 0.0:  # theta_j in [0, pi): need theta in the upper half
            if y >= 0.0 and cross >= 0.0:
                h += 1
        elif y >= 0.0 or cross >= 0.0:  # theta_j in (-pi, 0)
            h += 1
    return h


@njit(cache=True, inline="always")
def _bin(value, nb):
    """PCL's clamped ``floor(nb * value)`` for ``value`` scaled to [0, 1]."""
    f = math.floor(nb * value)
    if f < 0.0:
        return 0
    if f >= nb:
        return nb - 1
    return int(f)


@_parallel
def pfh_kernel(
    xyz, nrm, nbr, ptr, kmax, seg, offsets, rows, dest, nb, d_pi, bc, bs, out
):
    """PCL's ``computePointPFHSignature`` at each row in ``rows``.

    ``out[dest[r]]`` gets the ``nb**3`` histogram of row ``rows[r]``: bin
    ``i_theta + nb * i_alpha + nb**2 * i_phi``, ``100 / (m (m - 1) / 2)`` per
    valid pair of its ``m`` neighbours. Fewer than 2 neighbours: zeros.
    """
    nf = nb * nb * nb
    n_rows, n_blocks, maxlen = _row_blocks(ptr, rows)
    for b in prange(n_blocks):
        ids = np.empty(maxlen, dtype=np.int64)
        hist = np.zeros(nf)
        for r in range(b * _BLOCK, min(n_rows, (b + 1) * _BLOCK)):
            m = _segment_neighbours(nbr, ptr, rows[r], seg, offsets, kmax, ids)
            incr = 100.0 / max(1, (m * (m - 1)) // 2)
            for ia in range(m):
                p1 = ids[ia]
                for ib in range(ia):
                    ok, y, x, f2, f3 = _pair_features(xyz, nrm, p1, ids[ib])
                    if not ok:
                        continue
                    h = _theta_bin(y, x, bc, bs, nb, d_pi)
                    h += nb * _bin((f2 + 1.0) * 0.5, nb)
                    h += nb * nb * _bin((f3 + 1.0) * 0.5, nb)
                    hist[h] += incr
            # copy out and clear (this loop shape compiles to fast code)
            o = dest[r]
            for c in range(nf):
                out[o, c] = hist[c]
                hist[c] = 0.0


@_parallel
def spfh_kernel(xyz, nrm, nbr, ptr, kmax, seg, offsets, nb, d_pi, bc, bs):
    """PCL's ``computePointSPFHSignature`` at every row: ``(n, 3 nb)``.

    Pairs (query, neighbour) for every neighbour but the query itself, each
    adding ``100 / (m - 1)`` to one bin of each of the three sub-histograms.
    """
    n = xyz.shape[0]
    spfh = np.zeros((n, 3 * nb))
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    maxlen = 1
    for i in range(n):
        maxlen = max(maxlen, ptr[i + 1] - ptr[i])
    for b in prange(n_blocks):
        ids = np.empty(maxlen, dtype=np.int64)
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            m = _segment_neighbours(nbr, ptr, i, seg, offsets, kmax, ids)
            if m < 2:
                continue
            incr = 100.0 / (m - 1)
            for t in range(m):
                j = ids[t]
                if j == i:
                    continue
                ok, y, x, f2, f3 = _pair_features(xyz, nrm, i, j)
                if not ok:
                    continue
                spfh[i, _theta_bin(y, x, bc, bs, nb, d_pi)] += incr
                spfh[i, nb + _bin((f2 + 1.0) * 0.5, nb)] += incr
                spfh[i, 2 * nb + _bin((f3 + 1.0) * 0.5, nb)] += incr
    return spfh


@_parallel
def fpfh_kernel(xyz, spfh, nbr, ptr, kmax, seg, offsets, rows, dest, nb, out):
    """PCL's ``weightPointSPFHSignature`` at each row in ``rows``.

    Sum of the neighbours' SPFH weighted by ``1 / squared distance``,
    neighbours at distance 0 (the query itself) left out, then each of the
    three sub-histograms scaled to sum 100 (left at 0 when empty); into
    ``out[dest[r]]`` for row ``rows[r]``.
    """
    nf = 3 * nb
    n_rows, n_blocks, maxlen = _row_blocks(ptr, rows)
    for b in prange(n_blocks):
        ids = np.empty(maxlen, dtype=np.int64)
        hist = np.zeros(nf)
        for r in range(b * _BLOCK, min(n_rows, (b + 1) * _BLOCK)):
            i = rows[r]
            m = _segment_neighbours(nbr, ptr, i, seg, offsets, kmax, ids)
            s1 = s2 = s3 = 0.0
            for t in range(m):
                j = ids[t]
                dx = xyz[j, 0] - xyz[i, 0]
                dy = xyz[j, 1] - xyz[i, 1]
                dz = xyz[j, 2] - xyz[i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 == 0.0:
                    continue
                w = 1.0 / d2
                for c in range(nb):
                    val = spfh[j, c] * w
                    s1 += val
                    hist[c] += val
                for c in range(nb, 2 * nb):
                    val = spfh[j, c] * w
                    s2 += val
                    hist[c] += val
                for c in range(2 * nb, 3 * nb):
                    val = spfh[j, c] * w
                    s3 += val
                    hist[c] += val
            s1 = 100.0 / s1 if s1 != 0.0 else 0.0
            s2 = 100.0 / s2 if s2 != 0.0 else 0.0
            s3 = 100.0 / s3 if s3 != 0.0 else 0.0
            o = dest[r]
            for c in range(nb):
                out[o, c] = hist[c] * s1
                out[o, nb + c] = hist[nb + c] * s2
                out[o, 2 * nb + c] = hist[2 * nb + c] * s3
            for c in range(nf):
                hist[c] = 0.0
