"""Touch detection shared by MJX and C MuJoCo: capsule distances from the geom poses.

The pairs that matter, leg against leg (crossing: self-collision) and leg
part against obstacle, are all capsules, so a touch is a negative surface gap
between two segments, computed the same way from either backend's geom poses
(equal to MuJoCo's capsule-capsule contact distance). ``termination.detection``
only chooses whether those pairs also take part in the physics (``contacts``:
legs and obstacles push back) or are left out of it (``distance``: cheaper in
MJX; the episode ends at the first touch anyway).
"""

from __future__ import annotations

import numpy as np


def segment_distance(p1, q1, p2, q2, xp=np):
    """Distance between segments [p1, q1] and [p2, q2] (..., 3), parallel ones included.

    The closest points are p1 + s (q1 - p1) and p2 + t (q2 - p2): s from the
    unclamped solution clamped to [0, 1], t from s, then s again from the
    clamped t (segments of non-zero length only).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    dot = lambda u, v: xp.sum(u * v, axis=-1)  # noqa: E731
    a, e, b, c, f = dot(d1, d1), dot(d2, d2), dot(d1, d2), dot(d1, r), dot(d2, r)
    denom = a * e - b * b
    parallel = denom <= 1e-7 * a * e
    s = xp.where(parallel, 0.0, xp.clip((b * f - c * e) / xp.where(parallel, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / e
    s = xp.where(t < 0.0, xp.clip(-c / a, 0.0, 1.0), xp.where(t > 1.0, xp.clip((b - c) / a, 0.0, 1.0), s))
    t = xp.clip(t, 0.0, 1.0)
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return xp.sqrt(dot(gap, gap))


def capsule_gaps(xpos, axis, radius, half_length, pairs, xp=np):
    """(P,) surface gaps of capsule geom pairs ``pairs`` (P, 2); negative = penetration.

    ``xpos`` (G, 3) and ``axis`` (G, 3) are the geoms' world centres and z axes (column 2 of
    ``geom_xmat``: a capsule's axis), ``radius`` and ``half_length`` (G,) their sizes, ``pairs`` index
    into them: the same quantity as MuJoCo's capsule-capsule contact distance.
    """
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)

    def ends(idx):
        half = axis[idx] * half_length[idx][:, None]
        return xpos[idx] - half, xpos[idx] + half

    (p1, q1), (p2, q2) = ends(pairs[:, 0]), ends(pairs[:, 1])
    return segment_distance(p1, q1, p2, q2, xp) - radius[pairs[:, 0]] - radius[pairs[:, 1]]


def z_axes(xmat, xp=np):
    """(ngeom, 3) z axes of ``geom_xmat`` (ngeom, 9 or 3x3)."""
    return xp.reshape(xmat, (-1, 3, 3))[:, :, 2]


def touches(xpos, axis, radius, half_length, self_pairs, obstacle_pairs, xp=np):
    """(self-collision, obstacle contact): any listed capsule pair in penetration.

    ``self_pairs``, ``obstacle_pairs``: geom pairs indexing ``xpos``/``axis`` (``ModelInfo``'s frozensets
    over all geoms, or its ``*_touch_pairs`` over :attr:`ModelInfo.touch_geoms`, as :mod:`mjx_biped.readout`
    reads them); ``radius`` must hold the episode's obstacle radii (inactive obstacles are parked far below).
    """

    def hit(pairs):
        if len(pairs) == 0:
            return xp.asarray(False)
        pairs = sorted(pairs) if isinstance(pairs, (set, frozenset)) else pairs
        return xp.any(capsule_gaps(xpos, axis, radius, half_length, pairs, xp) < 0.0)

    return hit(self_pairs), hit(obstacle_pairs)
