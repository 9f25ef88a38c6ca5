"""Contact classification shared by MJX and C MuJoCo.

A contact counts when its distance is negative (penetration) and its geom
pair is in a table built from the model: leg-crossing pairs (self-collision)
and robot-part-vs-obstacle pairs. The same tables and rule serve the MJX env
(static contact slots) and the plain-MuJoCo rollout (``data.contact``).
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
