"""The shortest way round a layout's obstacles to the destination, for MJX (inside jit, vmapped) and NumPy alike.

A visibility graph over the floor: each active obstacle, grown by the robot's half-width (``inflate``), gets
``K`` corners on a circle just outside it (the polygon they make contains the grown circle), and the
destination is one more node. Two points see each other when the segment between them keeps clear of every
grown obstacle. :func:`plan` computes, once per layout (at reset), every node's distance to the destination
along the graph (Bellman-Ford: rounds of min-plus over a fixed-size matrix until no distance changes, at most
``n_nodes - 1``, so the shapes are static); :func:`way` then gives, for any base position, the length of the
shortest way from there and its first leg's direction (towards the next corner, or the destination when it is
in sight).

Corners inside another grown obstacle, and points from which nothing is in sight, are infinitely far: a
destination enclosed by obstacles, or behind a gap narrower than the robot, has no finite way from the start
(:func:`reachable`). The length is that of the polygon path, at most ``1 / cos(pi / K)`` of the true
geodesic along each arc (K = 12: 3.5 %), exact on open floor (the straight line).

Every function takes the array namespace ``xp`` (numpy or jax.numpy) and uses elementwise and reduction
operations only (and, in JAX, one while loop for the rounds); obstacle slots are fixed, inactive ones take no part.
:func:`guide` falls back on the straight line where a plan gives no way, and :func:`blank` is a plan not made yet.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

CORNERS = 12  # per obstacle
INFLATE = 0.2  # m: the robot's half-width round its legs (scenario.START_CLEARANCE is this too)
FAR = 1e6  # stands for "no way" (finite, so that sums and mins stay finite in float32)


class Plan(NamedTuple):
    """A layout's graph and every node's distance to the destination (a pytree: goes in an env state)."""

    nodes: Any  # (M, 2) corners of every obstacle slot, then the destination (M = N * K + 1)
    usable: Any  # (M,) bool: an active obstacle's corner clear of every other grown obstacle, or the destination
    to_goal: Any  # (M,) length of the shortest way from each node to the destination (>= FAR: none)


def _grown(scenario, inflate):
    """(centres (N, 2), grown radii (N,), active (N,)) of the obstacles."""
    return scenario.obstacles_xy, scenario.obstacle_radius + inflate, scenario.obstacle_active


def _touching(p, centres, radii, xp=np):
    """(N,) bool: the grown obstacles point ``p`` (2,) lies in. A base or a destination that close to an obstacle
    is still a place to walk from or to: the obstacles it touches take no part in what it sees."""
    return xp.sum((p - centres) ** 2, axis=-1) < radii**2


def corners(centres, radii, k: int = CORNERS, xp=np):
    """(N * K, 2): K points per obstacle on the circle of radius ``r / cos(pi / K)`` (the polygon through them
    contains the circle of radius r), obstacle by obstacle."""
    angle = 2.0 * np.pi * np.arange(k) / k
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (K, 2)
    pts = centres[:, None, :] + (radii / np.cos(np.pi / k))[:, None, None] * ring[None]
    return xp.reshape(pts, (-1, 2))


def clear(a, b, centres, radii, active, xp=np):
    """Whether the segments a -> b (broadcast over leading axes, last axis x-y) keep clear of every active
    grown obstacle: the segment's nearest point to each centre is at least its radius away."""
    d = b - a
    length2 = xp.sum(d * d, axis=-1, keepdims=True)
    rel = centres - a[..., None, :]  # (..., N, 2)
    t = xp.clip(xp.sum(rel * d[..., None, :], axis=-1) / xp.maximum(length2, 1e-12), 0.0, 1.0)  # (..., N)
    nearest = a[..., None, :] + t[..., None] * d[..., None, :]
    gap2 = xp.sum((nearest - centres) ** 2, axis=-1)
    return xp.all((gap2 >= radii**2 * (1.0 - 1e-6)) | ~active, axis=-1)


def inside(points, centres, radii, active, xp=np):
    """(...,) bool: the points lie inside some active grown obstacle."""
    gap2 = xp.sum((points[..., None, :] - centres) ** 2, axis=-1)
    return xp.any((gap2 < radii**2 * (1.0 - 1e-6)) & active, axis=-1)


def _mutual_sight(pts, centres, radii, active, xp):
    """(M, M) bool: which of the points see each other (:func:`clear`), each pair tested once (sight is
    symmetric, and the test is most of a plan's cost), a point not itself."""
    m = pts.shape[0]
    i, j = np.triu_indices(m, 1)
    pairs = clear(pts[i], pts[j], centres, radii, active, xp)
    index = np.full((m, m), len(i))  # the diagonal: the False appended below
    index[i, j] = index[j, i] = np.arange(len(i))
    return xp.concatenate([pairs, xp.zeros((1,), bool)])[index]


def plan(scenario, inflate: float = INFLATE, k: int = CORNERS, xp=np) -> Plan:
    """Every graph node's distance to ``scenario``'s destination round its grown obstacles (see the module)."""
    centres, radii, active = _grown(scenario, inflate)
    n = centres.shape[0]
    pts = xp.concatenate([corners(centres, radii, k, xp), scenario.goal_xy[None, :]], axis=0)  # (M, 2)
    owner_on = xp.repeat(active, k) if n else xp.zeros((0,), bool)
    usable = xp.concatenate([owner_on & ~inside(pts[:-1], centres, radii, active, xp), xp.ones((1,), bool)])
    sees = _mutual_sight(pts, centres, radii, active, xp)
    near_goal = _touching(scenario.goal_xy, centres, radii, xp)
    to_dest = clear(pts, xp.broadcast_to(scenario.goal_xy, pts.shape), centres, radii, active & ~near_goal, xp)
    last = np.arange(pts.shape[0]) == pts.shape[0] - 1
    sees = xp.where(last[None, :], to_dest[:, None], xp.where(last[:, None], to_dest[None, :], sees))
    sees = sees & usable[:, None] & usable[None, :]
    step = xp.where(sees, xp.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1), FAR)
    to_goal = xp.where(last, 0.0, FAR).astype(pts.dtype)
    return Plan(pts, usable, _bellman_ford(step, to_goal, xp))


def _bellman_ford(step, to_goal, xp):
    """``to_goal`` relaxed over the edge lengths ``step`` until no distance changes (at most M - 1 rounds, M static).
    In JAX a while loop: vmapped, it runs until the slowest layout of the batch settles (a few rounds on these
    layouts, not M - 1)."""
    relax = lambda d: xp.minimum(d, xp.min(step + d[None, :], axis=1))  # noqa: E731
    limit = step.shape[0] - 1
    if xp is np:
        for _ in range(limit):
            d = relax(to_goal)
            if np.array_equal(d, to_goal):
                break
            to_goal = d
        return to_goal
    import jax

    def body(carry):
        i, d, _ = carry
        new = relax(d)
        return i + 1, new, xp.any(new < d)

    return jax.lax.while_loop(lambda c: (c[0] < limit) & c[2], body, (0, to_goal, True))[1]


def way(p, scenario, the_plan: Plan, inflate: float = INFLATE, xp=np):
    """(length, direction): the shortest way from base position ``p`` (2,) to the destination, and the unit
    direction of its first leg (towards the next corner or the destination; (0, 0) where none is in sight or
    at the destination). The grown obstacles ``p`` lies in are left out of its sight test (:func:`_touching`), so
    that a robot brushing an obstacle keeps a way."""
    centres, radii, active = _grown(scenario, inflate)
    touching = _touching(p, centres, radii, xp)
    sees = clear(p[None, :], the_plan.nodes, centres, radii, active & ~touching, xp) & the_plan.usable
    legs = xp.linalg.norm(the_plan.nodes - p[None, :], axis=-1)
    total = xp.where(sees, legs + the_plan.to_goal, FAR)
    best = xp.argmin(total)
    length = xp.minimum(total[best], FAR)
    leg = the_plan.nodes[best] - p
    norm = xp.linalg.norm(leg)
    direction = xp.where((norm > 1e-6) & (length < FAR), leg / xp.maximum(norm, 1e-6), xp.zeros((2,), leg.dtype))
    return length, direction


def guide(p, scenario, the_plan: Plan, inflate: float = INFLATE, xp=np):
    """(length, direction) as :func:`way`, or the straight line to the destination where the plan gives no way
    (a plan not made yet, :func:`blank`, or a base cornered inside obstacles): what the guided observation and
    the rewards along the way read, finite everywhere."""
    length, direction = way(p, scenario, the_plan, inflate, xp)
    rel = scenario.goal_xy - p
    straight = xp.linalg.norm(rel)
    line = xp.where(straight > 1e-6, rel / xp.maximum(straight, 1e-6), xp.zeros((2,), rel.dtype))
    found = length < FAR
    return xp.where(found, length, straight), xp.where(found, direction, line)


def carrot(p, goal_xy, length, direction, lookahead, xp=np):
    """The destination a policy under the planner is shown: the point ``lookahead`` m from ``p`` along the way's
    first leg (``length`` and ``direction`` from :func:`guide`), or the destination itself where the way is no longer
    than that or ``lookahead`` is 0. Past a corner the point moves on to the next leg as the base does, so each step
    the policy walks to a place in sight, round the obstacles, wherever the destination is."""
    ahead = p + direction * xp.minimum(length, lookahead)
    return xp.where((lookahead > 0) & (length > lookahead), ahead, goal_xy)


def blank(num_obstacles: int, k: int = CORNERS, xp=np, dtype=np.float32) -> Plan:
    """A plan not made yet: no usable node, so :func:`guide` gives the straight line (:func:`ready` is False)."""
    m = num_obstacles * k + 1
    return Plan(xp.zeros((m, 2), dtype), xp.zeros((m,), bool), xp.full((m,), FAR, dtype))


def ready(the_plan: Plan):
    """Whether ``the_plan`` was made (:func:`plan`; the destination node is always usable there), per layout."""
    return the_plan.usable[..., -1]


def reachable(scenario, inflate: float = INFLATE) -> bool:
    """Whether a layout's destination can be reached from its start by a robot of half-width ``inflate`` (NumPy)."""
    length, _ = way(np.asarray(scenario.start_xy, np.float64), scenario, plan(scenario, inflate), inflate)
    return bool(length < FAR)
