"""Scenarios: where the obstacles and the destination are (SPEC section 6).

A :class:`Scenario` is a NamedTuple of arrays, hence a JAX pytree and a plain
NumPy record at the same time. The paper layout and displacements work with
NumPy or jax.numpy; :func:`sample_random` is the per-env sampler used inside
jit (it imports JAX lazily, so the NumPy rollout never needs it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np


class Scenario(NamedTuple):
    obstacles_xy: Any  # (N, 2) world x-y of each obstacle slot
    obstacle_radius: Any  # (N,)
    obstacle_active: Any  # (N,) bool: inactive slots are parked out of the world
    goal_xy: Any  # (2,)
    start_xy: Any  # (2,)
    start_yaw: Any  # ()


def paper_scenario(cfg) -> Scenario:
    """The fixed layout of configs/paper.yaml (``cfg``: a ScenarioConfig)."""
    n = cfg.max_obstacles
    obstacles = np.asarray(cfg.paper_obstacles, dtype=np.float32).reshape(n, 2)
    return Scenario(
        obstacles_xy=obstacles,
        obstacle_radius=np.full((n,), cfg.obstacle_radius, dtype=np.float32),
        obstacle_active=np.ones((n,), dtype=bool),
        goal_xy=np.asarray(cfg.paper_destination, dtype=np.float32),
        start_xy=np.zeros((2,), dtype=np.float32),
        start_yaw=np.float32(0.0),
    )


def displaced(scenario: Scenario, obstacle_offset=None, goal_offset=None, xp=np) -> Scenario:
    """Shift obstacles by ``obstacle_offset`` ((N, 2) or (2,)) and the goal by ``goal_offset``."""
    obs = scenario.obstacles_xy
    goal = scenario.goal_xy
    if obstacle_offset is not None:
        obs = obs + xp.asarray(obstacle_offset, dtype=obs.dtype)
    if goal_offset is not None:
        goal = goal + xp.asarray(goal_offset, dtype=goal.dtype)
    return scenario._replace(obstacles_xy=obs, goal_xy=goal)


def sample_random(rng, cfg) -> Scenario:
    """Random layout inside jit: goal, 0..N obstacles, their sizes and places.

    The destination is ``goal_distance`` away within +-``goal_bearing_deg``.
    Obstacles lie in a corridor around the start-goal segment (along-track
    clear of the start and goal, lateral within +-``lateral_range``); the first
    one sits near the straight line so that avoidance is needed. Each obstacle
    takes the first of 16 candidates keeping ``min_gap`` of free space to those
    placed before; a slot with no valid candidate stays inactive.
    """
    import jax
    import jax.numpy as jnp

    n = cfg.max_obstacles
    k_dist, k_bear, k_num, k_rad, k_along, k_lat = jax.random.split(rng, 6)
    dist = jax.random.uniform(k_dist, (), minval=cfg.goal_distance[0], maxval=cfg.goal_distance[1])
    bearing = jnp.deg2rad(cfg.goal_bearing_deg) * jax.random.uniform(k_bear, (), minval=-1.0, maxval=1.0)
    heading = jnp.stack([jnp.cos(bearing), jnp.sin(bearing)])
    normal = jnp.stack([-heading[1], heading[0]])
    goal = dist * heading

    if n == 0:
        empty = jnp.zeros((0,), jnp.float32)
        return Scenario(jnp.zeros((0, 2)), empty, jnp.zeros((0,), bool), goal, jnp.zeros(2), jnp.float32(0.0))

    num = jax.random.randint(k_num, (), cfg.min_obstacles, n + 1)
    radius = jax.random.uniform(k_rad, (n,), minval=cfg.radius_range[0], maxval=cfg.radius_range[1])
    tries = 16
    lo = cfg.clearance_start
    hi = jnp.maximum(dist - cfg.clearance_goal, lo + 1e-3)
    along = jax.random.uniform(k_along, (n, tries), minval=0.0, maxval=1.0) * (hi - lo) + lo
    lat_scale = jnp.where(jnp.arange(n) == 0, 0.2, cfg.lateral_range)[:, None]
    lateral = jax.random.uniform(k_lat, (n, tries), minval=-1.0, maxval=1.0) * lat_scale
    cand = along[..., None] * heading + lateral[..., None] * normal  # (n, tries, 2)

    def place(i, carry):
        pos, ok = carry
        d = jnp.linalg.norm(cand[i][:, None, :] - pos[None, :, :], axis=-1)  # (tries, n)
        free = d - radius[i] - radius[None, :] >= cfg.min_gap
        free = jnp.all(free | ~ok[None, :], axis=-1)
        found = jnp.any(free)
        choice = jnp.argmax(free)
        want = i < num
        pos = pos.at[i].set(jnp.where(want & found, cand[i, choice], pos[i]))
        ok = ok.at[i].set(want & found)
        return pos, ok

    pos0 = jnp.zeros((n, 2))
    pos, active = jax.lax.fori_loop(0, n, place, (pos0, jnp.zeros((n,), bool)))
    return Scenario(
        obstacles_xy=pos.astype(jnp.float32),
        obstacle_radius=radius.astype(jnp.float32),
        obstacle_active=active,
        goal_xy=goal.astype(jnp.float32),
        start_xy=jnp.zeros((2,), jnp.float32),
        start_yaw=jnp.float32(0.0),
    )


def to_json(scenario: Scenario) -> dict:
    return {k: np.asarray(v).tolist() for k, v in scenario._asdict().items()}


def from_json(data: dict) -> Scenario:
    """Build a scenario from a JSON mapping (missing fields get paper-like defaults)."""
    obs = np.asarray(data.get("obstacles_xy", []), dtype=np.float32).reshape(-1, 2)
    n = len(obs)
    radius = np.asarray(data.get("obstacle_radius", [0.1] * n), dtype=np.float32).reshape(n)
    active = np.asarray(data.get("obstacle_active", [True] * n), dtype=bool).reshape(n)
    return Scenario(
        obstacles_xy=obs,
        obstacle_radius=radius,
        obstacle_active=active,
        goal_xy=np.asarray(data["goal_xy"], dtype=np.float32).reshape(2),
        start_xy=np.asarray(data.get("start_xy", [0.0, 0.0]), dtype=np.float32).reshape(2),
        start_yaw=np.float32(data.get("start_yaw", 0.0)),
    )


def load_scenario_file(path: str | Path, num_slots: int) -> Scenario:
    """Read a JSON scenario and pad it to ``num_slots`` obstacle slots."""
    sc = from_json(json.loads(Path(path).read_text()))
    n = len(sc.obstacle_radius)
    if n > num_slots:
        raise ValueError(f"{path}: {n} obstacles but the model has {num_slots} slots")
    pad = num_slots - n
    return sc._replace(
        obstacles_xy=np.concatenate([sc.obstacles_xy, np.zeros((pad, 2), np.float32)]),
        obstacle_radius=np.concatenate([sc.obstacle_radius, np.full((pad,), 0.1, np.float32)]),
        obstacle_active=np.concatenate([sc.obstacle_active, np.zeros((pad,), bool)]),
    )


def mocap_positions(scenario: Scenario, parked_z: float, xp=np):
    """(N, 3) mocap positions: active obstacles on the floor, inactive parked below it."""
    z = xp.where(scenario.obstacle_active, 0.0, parked_z)[..., None]
    return xp.concatenate([scenario.obstacles_xy, z], axis=-1)
