"""Scan effects that decide how simulated objects look after a real segmentation.

The ray caster gives clean first hits. A real scan, once segmented, differs
in ways that matter to a classifier trained on simulated objects:

* **truncation**: an object cut by the edge of the scan (the azimuth seam of
  a spinning sensor, the start or end of a drive, a cropped frame) keeps only
  the part on one side of the cut;
* **mixed edge pixels**: a beam whose footprint straddles a silhouette edge
  returns a range between the object and what lies behind it, so edges trail
  points away from the sensor;
* **ground contact**: the ground filter removes the lowest few centimetres of
  an object with the ground and leaves some ground returns around its base
  in the segment.

The occlusion by other objects, the range-dependent density, the ring
geometry (gaps between lasers) and the grazing-angle and dark-surface dropout
come from the ray casting itself (see :mod:`._simulate`).

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_effects import truncation_mask
>>> key = np.linspace(-1, 1, 11)
>>> m = truncation_mask(key, np.random.default_rng(0))
>>> bool(0 < m.sum() < 11)
True
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["ground_contact", "mixed_pixels", "truncation_mask"]

#: Mixed returns farther than this behind their edge leave the segment.
MIXED_MAX_GAP = 1.0


def truncation_mask(key, rng, keep=(0.25, 0.8)):
    """Rays kept by a cut at the scan's edge.

    ``key`` orders the rays across the cut (azimuth relative to the object for
    a spinning sensor, pulse time for a profile sensor); a random fraction in
    ``keep`` of the key's range survives, on a random side.
    """
    if key.size == 0:
        return np.ones(0, dtype=bool)
    lo, hi = float(key.min()), float(key.max())
    f = rng.uniform(*keep)
    if rng.random() < 0.5:
        return key <= lo + f * (hi - lo)
    return key >= hi - f * (hi - lo)


def mixed_pixels(t_hit, is_obj, neighbours, rng, prob):
    """Edge returns moved towards the background (mixed pixels).

    Parameters
    ----------
    t_hit : ndarray (n_rays,)
        First-hit distance of every ray (``inf`` for none).
    is_obj : ndarray of bool (n_rays,)
        Rays whose first hit is the object.
    neighbours : list of ndarray of int (n_rays,)
        For each neighbour direction, the index of the ray next to each ray
        along the scan line (-1 where there is none).
    rng : numpy.random.Generator
    prob : float
        Probability that an edge return is mixed.

    Returns
    -------
    shift : ndarray (n_rays,)
        Range added to each ray's return (0 for most).
    drop : ndarray of bool (n_rays,)
        Returns that moved more than :data:`MIXED_MAX_GAP` behind the edge:
        they no longer join the object's segment.
    """
    n = t_hit.size
    bg = np.full(n, -np.inf)
    for nb in neighbours:
        ok = nb >= 0
        j = np.where(ok, nb, 0)
        behind = ok & ~is_obj[j] & np.isfinite(t_hit[j])
        bg = np.where(behind, np.maximum(bg, t_hit[j]), bg)
    edge = is_obj & np.isfinite(bg) & (bg > t_hit + 0.05)
    mixed = edge & (rng.random(n) < prob)
    shift = np.zeros(n)
    gap = np.where(mixed, bg - t_hit, 0.0)
    shift[mixed] = rng.uniform(0.0, 1.0, int(mixed.sum())) * gap[mixed]
    drop = shift > MIXED_MAX_GAP
    shift[drop] = 0.0
    return shift, drop


def ground_contact(obj_xyz, ground_xyz, rng, cut=(0.0, 0.15), fringe=(0.1, 0.6)):
    """What a ground filter leaves of one object and the ground around it.

    Returns a mask of the object points kept (those above a random cut
    height) and a mask of the ground returns that join the segment (within a
    random fringe of the object's footprint, each with a random probability).
    """
    keep_obj = obj_xyz[:, 2] >= rng.uniform(*cut)
    n = ground_xyz.shape[0]
    if n == 0 or not keep_obj.any():
        return keep_obj, np.zeros(n, dtype=bool)
    foot = obj_xyz[keep_obj, :2]
    reach = rng.uniform(*fringe)
    # only ground returns inside the footprint's box grown by the fringe can
    # lie within it, and the search may stop a little beyond the fringe (a
    # dense scanner puts most ground returns far from the object, where an
    # unbounded nearest-neighbour search is slow); the distances found are
    # the same, so is the mask
    g = ground_xyz[:, :2]
    box = np.all((g >= foot.min(0) - reach) & (g <= foot.max(0) + reach), axis=1)
    near = np.zeros(n, dtype=bool)
    if box.any():
        bound = reach * (1.0 + 1e-6) + 1e-9
        tree = cKDTree(foot, balanced_tree=False, compact_nodes=False)
        d, _ = tree.query(g[box], k=1, distance_upper_bound=bound)
        near[box] = d <= reach
    return keep_obj, near & (rng.random(n) < rng.uniform(0.2, 0.8))
