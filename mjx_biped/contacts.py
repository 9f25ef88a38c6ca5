"""Touch detection shared by MJX and C MuJoCo.

Two ways, chosen by ``termination.detection``. ``contacts``: a contact counts
when its distance is negative (penetration) and its geom pair is in a table
built from the model: leg-crossing pairs (self-collision) and
robot-part-vs-obstacle pairs; the MJX env reads its static contact slots, the
plain-MuJoCo rollout ``data.contact``. ``distance``: the same pairs (all
capsules) measured directly from the geom poses, with the pairs left out of
the physics.
"""

from __future__ import annotations

import numpy as np


def pair_table(ngeom: int, pairs) -> np.ndarray:
    """(ngeom + 1, ngeom + 1) symmetric bool table; index -1 (empty slot) is False."""
    table = np.zeros((ngeom + 1, ngeom + 1), dtype=bool)
    for a, b in pairs:
        table[a, b] = table[b, a] = True
    return table


def touching(geom, dist, table, xp=np):
    """True where a contact slot holds a listed pair in penetration."""
    return table[geom[..., 0], geom[..., 1]] & (dist < 0.0)


def any_touching(geom, dist, table, xp=np):
    return xp.any(touching(geom, dist, table, xp), axis=-1)


def mujoco_contacts(data) -> tuple[np.ndarray, np.ndarray]:
    """(ncon, 2) geom ids and (ncon,) distances of a C MuJoCo ``MjData``."""
    n = data.ncon
    return np.asarray(data.contact.geom[:n]).reshape(n, 2), np.asarray(data.contact.dist[:n])


def hits_by_contacts(geom, dist, self_table, obstacle_table, xp=np):
    """(self-collision, obstacle contact) from the contact slots of one physics step."""
    if np.shape(dist)[-1] == 0:
        return xp.asarray(False), xp.asarray(False)
    return any_touching(geom, dist, self_table, xp), any_touching(geom, dist, obstacle_table, xp)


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


def capsule_gaps(xpos, xmat, radius, half_length, pairs, xp=np):
    """(P,) surface gaps of capsule geom pairs ``pairs`` (P, 2); negative = penetration.

    ``xpos`` (ngeom, 3) and ``xmat`` (ngeom, 9 or 3x3) are the geoms' world
    poses, ``radius`` and ``half_length`` (ngeom,) their sizes: the same
    quantity as MuJoCo's capsule-capsule contact distance.
    """
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)

    def ends(idx):
        axis = xp.reshape(xmat[idx], (-1, 3, 3))[:, :, 2] * half_length[idx][:, None]
        return xpos[idx] - axis, xpos[idx] + axis

    (p1, q1), (p2, q2) = ends(pairs[:, 0]), ends(pairs[:, 1])
    return segment_distance(p1, q1, p2, q2, xp) - radius[pairs[:, 0]] - radius[pairs[:, 1]]


def hits_by_distance(xpos, xmat, radius, half_length, self_pairs, obstacle_pairs, xp=np):
    """(self-collision, obstacle contact) from capsule distances, for models whose pairs are left out.

    ``self_pairs``, ``obstacle_pairs``: collections of geom id pairs (``ModelInfo``'s frozensets).
    """

    def hit(pairs):
        if len(pairs) == 0:
            return xp.asarray(False)
        return xp.any(capsule_gaps(xpos, xmat, radius, half_length, sorted(pairs), xp) < 0.0)

    return hit(self_pairs), hit(obstacle_pairs)
