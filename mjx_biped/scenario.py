"""Scenarios: where the obstacles and the destination are (SPEC section 6).

A :class:`Scenario` is a NamedTuple of arrays, hence a JAX pytree and a plain
NumPy record at the same time. The random-layout sampler is written once
(:func:`layout_from_draws`) for NumPy and jax.numpy: :func:`sample_random`
feeds it JAX draws inside jit, :func:`sample_random_numpy` NumPy draws for
the plain-MuJoCo rollout, which never imports JAX.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from mjx_biped import shortest_path


class Scenario(NamedTuple):
    obstacles_xy: Any  # (N, 2) world x-y of each obstacle slot
    obstacle_radius: Any  # (N,)
    obstacle_active: Any  # (N,) bool: inactive slots are parked out of the world
    goal_xy: Any  # (2,)
    start_xy: Any  # (2,)
    start_yaw: Any  # ()


def paper_scenario(cfg) -> Scenario:
    """The fixed layout of configs/paper.yaml (``cfg``: a ScenarioConfig), one slot per paper obstacle."""
    n = len(cfg.paper_obstacles)
    obstacles = np.asarray(cfg.paper_obstacles, dtype=np.float32).reshape(n, 2)
    return Scenario(
        obstacles_xy=obstacles,
        obstacle_radius=np.full((n,), cfg.obstacle_radius, dtype=np.float32),
        obstacle_active=np.ones((n,), dtype=bool),
        goal_xy=np.asarray(cfg.paper_destination, dtype=np.float32),
        start_xy=np.zeros((2,), dtype=np.float32),
        start_yaw=np.float32(0.0),
    )


def displaced(scenario: Scenario, obstacle_offset=None, goal_offset=None) -> Scenario:
    """Shift obstacles by ``obstacle_offset`` ((N, 2) or (2,)) and the goal by ``goal_offset``."""
    obs = scenario.obstacles_xy
    goal = scenario.goal_xy
    if obstacle_offset is not None:
        obs = (obs + obstacle_offset).astype(np.float32)
    if goal_offset is not None:
        goal = (goal + goal_offset).astype(np.float32)
    return scenario._replace(obstacles_xy=obs, goal_xy=goal)


TRIES = 16  # candidate positions per obstacle
DEG = np.pi / 180.0


def draw_shapes(cfg) -> dict[str, tuple]:
    """Shapes of the uniform [0, 1) draws one random layout consumes (NumPy draws them in this order)."""
    n = cfg.max_obstacles
    return {"dist": (), "bearing": (), "num": (), "radius": (n,), "along": (n, TRIES), "lateral": (n, TRIES),
            "heading": (), "wall": (), "side": (), "gap": (n,)}  # fmt: skip


def layout_from_draws(u: dict, cfg, xp=np) -> Scenario:
    """Random layout from uniform [0, 1) draws ``u`` (NumPy or jax.numpy, same algorithm).

    ``cfg`` is a ScenarioConfig or a view of it whose task values are traced
    (:mod:`mjx_biped.task`), so no Python branch depends on them. The
    destination is ``goal_distance`` away within +-``goal_bearing_deg``; the
    start faces the destination's bearing +-``start_heading_deg``. Between
    ``obstacle_count`` low and high obstacles lie in a band along the
    start-destination line (``clearance_start`` to distance -
    ``clearance_goal``, widened by ``spread`` for all but the first), within
    ``lateral_range`` of the line; the first within ``first_lateral``, so that
    avoidance is needed. Each takes the first of its candidates that keeps
    ``min_gap`` to those placed before and ``keep_clear`` from the start and the
    destination; a slot with no valid candidate stays inactive. With
    probability ``wall_probability`` the others instead line up beside the
    first, on one side, ``wall_gap`` apart: that side is closed.
    """
    n = cfg.max_obstacles
    lo_d, hi_d = cfg.goal_distance
    dist = lo_d + (hi_d - lo_d) * u["dist"]
    bearing = DEG * cfg.goal_bearing_deg * (2.0 * u["bearing"] - 1.0)
    start_yaw = (bearing + DEG * cfg.start_heading_deg * (2.0 * u["heading"] - 1.0)).astype(np.float32)
    heading = xp.stack([xp.cos(bearing), xp.sin(bearing)])
    normal = xp.stack([-heading[1], heading[0]])
    goal = (dist * heading).astype(np.float32)
    zero2 = xp.zeros((2,), dtype=np.float32)
    if n == 0:
        return Scenario(xp.zeros((0, 2), np.float32), xp.zeros((0,), np.float32), xp.zeros((0,), bool),
                        goal, zero2, start_yaw)  # fmt: skip
    lo_n, hi_n = cfg.obstacle_count
    hi_n = xp.minimum(hi_n, n)
    num = lo_n + xp.minimum(xp.floor(u["num"] * (hi_n - lo_n + 1)), hi_n - lo_n)
    r_lo, r_hi = cfg.radius_range
    radius = (r_lo + (r_hi - r_lo) * u["radius"]).astype(np.float32)
    first = np.arange(n) == 0
    a_lo = cfg.clearance_start - xp.where(first, 0.0, cfg.spread)
    a_hi = xp.maximum(dist - cfg.clearance_goal, cfg.clearance_start + 1e-3) + xp.where(first, 0.0, cfg.spread)
    along = a_lo[:, None] + (a_hi - a_lo)[:, None] * u["along"]
    lat_scale = xp.where(first, xp.minimum(cfg.first_lateral, cfg.lateral_range), cfg.lateral_range)[:, None]
    lateral = (2.0 * u["lateral"] - 1.0) * lat_scale
    cand = along[..., None] * heading + lateral[..., None] * normal  # (n, tries, 2)
    g_lo, g_hi = cfg.wall_gap
    wall = u["wall"] < cfg.wall_probability
    side = xp.where(u["side"] < 0.5, -1.0, 1.0)
    gaps = g_lo + (g_hi - g_lo) * u["gap"]

    pos, active = _place(cand, radius, num, goal, normal, wall, side, gaps, cfg, xp)
    return Scenario(pos.astype(np.float32), radius, active, goal, zero2, start_yaw)


def _place(cand, radius, num, goal, normal, wall, side, gaps, cfg, xp=np):
    """(positions, active) of the obstacles: each slot below ``num`` takes the first of its candidates
    ``cand`` (n, tries, 2) that is spaced and clear (:func:`layout_from_draws`), or in a wall the one beside
    the wall's outermost member; a slot with no such candidate stays inactive."""
    n = cand.shape[0]
    pos = xp.zeros((n, 2), dtype=cand.dtype)
    active = xp.zeros((n,), dtype=bool)
    tip, tip_r = xp.zeros((2,), dtype=np.float32), xp.asarray(0.0)  # the wall's outermost obstacle so far
    for i in range(n):  # n is small and static: unrolled under jit
        if i > 0:
            # in a wall, the one candidate is beside the last wall member, on the closed side
            beside = tip + side * normal * (tip_r + radius[i] + gaps[i])
            cand_i = xp.where(wall, xp.broadcast_to(beside, cand[i].shape), cand[i])
        else:
            cand_i = cand[i]
        gap = xp.linalg.norm(cand_i[:, None, :] - pos[None, :, :], axis=-1) - radius[i] - radius[None, :]
        spaced = xp.all((gap >= cfg.min_gap) | ~active[None, :], axis=-1) | (wall & (i > 0))
        clear = (xp.linalg.norm(cand_i, axis=-1) - radius[i] >= cfg.keep_clear) & (
            xp.linalg.norm(cand_i - goal, axis=-1) - radius[i] >= cfg.keep_clear
        )
        free = spaced & clear
        if i > 0:
            free = free & (~wall | active[0])  # no wall without its first obstacle
        ok = xp.any(free) & (i < num)
        chosen = cand_i[xp.argmax(free)]
        here = np.arange(n) == i
        pos = xp.where(here[:, None] & ok, chosen[None, :], pos)
        active = xp.where(here, ok, active)
        tip = xp.where(ok, chosen, tip)
        tip_r = xp.where(ok, radius[i], tip_r)
    return pos, active


def sample_random(rng, cfg) -> Scenario:
    """Random layout inside jit, from a JAX key (see :func:`layout_from_draws`)."""
    import jax
    import jax.numpy as jnp

    shapes = draw_shapes(cfg)
    keys = jax.random.split(rng, len(shapes))
    u = {k: jax.random.uniform(key, shape) for key, (k, shape) in zip(keys, shapes.items())}
    return layout_from_draws(u, cfg, jnp)


def sample_random_numpy(rng: np.random.Generator, cfg) -> Scenario:
    """Random layout from a NumPy generator: the same sampler without JAX."""
    u = {k: rng.random(shape) for k, shape in draw_shapes(cfg).items()}
    return layout_from_draws(u, cfg, np)


def jitter_paper(scenario: Scenario, u_obstacles, u_goal, amount: float) -> Scenario:
    """Paper layout with every obstacle and the goal moved by up to +-``amount`` (uniform draws in [0, 1))."""
    return displaced(scenario, (2.0 * u_obstacles - 1.0) * amount, (2.0 * u_goal - 1.0) * amount)


def pushed_clear(obstacles_xy, radius, point_xy, clear, xp=np):
    """Obstacles whose surface comes within ``clear`` of ``point_xy`` moved straight away from it until it is
    ``clear`` away (one on the point itself: along +y); the others as they are. (N, 2); MJX and NumPy."""
    v = obstacles_xy - point_xy
    d = xp.linalg.norm(v, axis=-1, keepdims=True)
    away = xp.where(d > 1e-6, v / xp.maximum(d, 1e-6), xp.asarray([0.0, 1.0], dtype=v.dtype))
    need = (radius + clear)[..., None]
    return xp.where((d < need) & (clear > 0), point_xy + away * need, obstacles_xy)


def goal_shift(paper: Scenario, u_shift, cfg, xp=np):
    """(2,) world offset of the destination: ``goal_along`` (m, uniform in [low, high]) along the start-destination
    line and +-``goal_side`` (m) across it, from uniform draws ``u_shift`` (2,) in [0, 1); MJX and NumPy."""
    course = paper.goal_xy - paper.start_xy
    u = course / xp.maximum(xp.linalg.norm(course), 1e-6)
    lo, hi = cfg.goal_along[0], cfg.goal_along[1]
    along = lo + (hi - lo) * u_shift[0]
    side = cfg.goal_side * (2.0 * u_shift[1] - 1.0)
    return along * u + side * xp.stack([-u[1], u[0]])


def paper_episode(paper: Scenario, u_obstacles, u_goal, u_heading, cfg, xp=np, u_shift=None) -> Scenario:
    """An episode of the paper layout: jittered by up to +-``cfg.paper_jitter``, the destination moved on its own
    (:func:`goal_shift`, from ``u_shift``; none when it is None), obstacles then kept ``cfg.keep_clear`` from the
    destination and the start (:func:`pushed_clear`), the start turned from the destination's bearing by up to
    +-``cfg.start_heading_deg`` (uniform draws in [0, 1); MJX and NumPy)."""
    sc = jitter_paper(paper, u_obstacles, u_goal, cfg.paper_jitter)
    if u_shift is not None:
        sc = sc._replace(goal_xy=(sc.goal_xy + goal_shift(paper, u_shift, cfg, xp)).astype(np.float32))
    obs = pushed_clear(sc.obstacles_xy, sc.obstacle_radius, sc.goal_xy, cfg.keep_clear, xp)
    obs = pushed_clear(obs, sc.obstacle_radius, sc.start_xy, cfg.keep_clear, xp)
    sc = sc._replace(obstacles_xy=obs.astype(xp.float32))
    to_goal = sc.goal_xy - sc.start_xy
    turn = DEG * cfg.start_heading_deg * (2.0 * u_heading - 1.0)
    return sc._replace(start_yaw=(xp.arctan2(to_goal[1], to_goal[0]) + turn).astype(xp.float32))


def sample_paper_numpy(rng: np.random.Generator, cfg) -> Scenario:
    """A training episode's paper layout from a NumPy generator (as the env draws it; the shift's draws come
    last, so that layouts without one are those drawn before it existed)."""
    paper = paper_scenario(cfg)
    u_o, u_g, u_h = rng.random(paper.obstacles_xy.shape), rng.random(2), rng.random()
    return paper_episode(paper, u_o, u_g, u_h, cfg, np, rng.random(2))


def to_json(scenario: Scenario) -> dict:
    return {k: np.asarray(v).tolist() for k, v in scenario._asdict().items()}


class ScenarioFileError(ValueError):
    """A scenario file that cannot be read or does not describe a layout (one line, naming the field)."""


# the JSON fields of a scenario file: (shape per entry, default, what it is)
SCENARIO_FIELDS = {
    "goal_xy": ("[x, y]", None, "destination (m), required"),
    "obstacles_xy": ("[[x, y], ...]", [], "obstacle centres (m), at most the policy's obstacle slots"),
    "obstacle_radius": ("[r, ...]", "0.1 each", "radius of each obstacle (m, > 0), one per obstacle"),
    "obstacle_active": ("[true|false, ...]", "true each", "whether each obstacle is there"),
    "start_xy": ("[x, y]", [0.0, 0.0], "start position (m)"),
    "start_yaw": ("number", 0.0, "start heading (rad, 0 faces +x)"),
}


def _numbers(data: dict, key: str, shape: tuple, where: str, default=None) -> np.ndarray:
    if key not in data:
        if default is None:
            raise ScenarioFileError(f"{where}: field {key!r} is missing (expected {SCENARIO_FIELDS[key][0]})")
        return np.asarray(default, dtype=np.float32).reshape(shape)
    try:
        arr = np.asarray(data[key], dtype=np.float32)
    except (TypeError, ValueError):
        raise ScenarioFileError(f"{where}: field {key!r} must be {SCENARIO_FIELDS[key][0]} of numbers, "
                                f"got {data[key]!r}") from None  # fmt: skip
    if arr.shape != shape:
        raise ScenarioFileError(f"{where}: field {key!r} must be {SCENARIO_FIELDS[key][0]} (shape {list(shape)}), "
                                f"got shape {list(arr.shape)}")  # fmt: skip
    if not np.all(np.isfinite(arr)):
        raise ScenarioFileError(f"{where}: field {key!r} must be finite, got {data[key]!r}")
    return arr


def from_json(data: Any, where: str = "scenario") -> Scenario:
    """A scenario from its JSON form (:data:`SCENARIO_FIELDS`), each field checked; ``where`` names the source."""
    if not isinstance(data, dict):
        raise ScenarioFileError(f"{where}: the top level must be a JSON object with the fields "
                                f"{', '.join(SCENARIO_FIELDS)}, got {type(data).__name__}")  # fmt: skip
    unknown = sorted(set(data) - set(SCENARIO_FIELDS) - {"$schema", "comment"})
    if unknown:
        raise ScenarioFileError(f"{where}: unknown field {unknown[0]!r} (known: {', '.join(SCENARIO_FIELDS)})")
    obs = data.get("obstacles_xy", [])
    n = len(obs) if isinstance(obs, list) else -1
    obstacles = _numbers(data, "obstacles_xy", (max(n, 0), 2), where, []) if n else np.zeros((0, 2), np.float32)
    if n < 0:
        raise ScenarioFileError(f"{where}: field 'obstacles_xy' must be [[x, y], ...], got {obs!r}")
    radius = _numbers(data, "obstacle_radius", (n,), where, [0.1] * n)
    if np.any(radius <= 0):
        raise ScenarioFileError(f"{where}: field 'obstacle_radius' must be > 0, got {data['obstacle_radius']!r}")
    active = data.get("obstacle_active", [True] * n)
    if not (isinstance(active, list) and len(active) == n and all(isinstance(a, bool) for a in active)):
        raise ScenarioFileError(f"{where}: field 'obstacle_active' must be {n} true/false values, got {active!r}")
    yaw = data.get("start_yaw", 0.0)
    if isinstance(yaw, bool) or not isinstance(yaw, (int, float)) or not np.isfinite(yaw):
        raise ScenarioFileError(f"{where}: field 'start_yaw' must be a number (rad), got {yaw!r}")
    sc = Scenario(
        obstacles_xy=obstacles,
        obstacle_radius=radius,
        obstacle_active=np.asarray(active, dtype=bool).reshape(n),
        goal_xy=_numbers(data, "goal_xy", (2,), where),
        start_xy=_numbers(data, "start_xy", (2,), where, [0.0, 0.0]),
        start_yaw=np.float32(yaw),
    )
    _check_clear(sc, where)
    return sc


# room the robot needs beyond an obstacle's radius at its start (m): its feet and legs reach about this far,
# the half-width its shortest way keeps from obstacles
START_CLEARANCE = shortest_path.INFLATE


def _check_clear(sc: Scenario, where: str) -> None:
    """ScenarioFileError when the destination lies inside an active obstacle, the start touches one, or no way
    leads from the start to the destination for the robot (:func:`mjx_biped.shortest_path.reachable`)."""
    for i, (xy, r, on) in enumerate(zip(sc.obstacles_xy, sc.obstacle_radius, sc.obstacle_active)):
        if not on:
            continue
        for what, p, need in (("destination", sc.goal_xy, r), ("start", sc.start_xy, r + START_CLEARANCE)):
            gap = float(np.hypot(*(np.asarray(p) - xy)))
            if gap <= need:
                why = "the robot cannot reach it" if what == "destination" else "the robot cannot stand there"
                at, centre = [round(float(v), 3) for v in p], [round(float(v), 3) for v in xy]
                raise ScenarioFileError(f"{where}: the {what} {at} is {gap:.2f} m from the centre of obstacle {i} "
                                        f"{centre} (radius {float(r):g}): it needs more than {need:.2f} m, else "
                                        f"{why}")  # fmt: skip
    if not shortest_path.reachable(sc):
        at, start = [round(float(v), 3) for v in sc.goal_xy], [round(float(v), 3) for v in sc.start_xy]
        width = 2 * shortest_path.INFLATE
        raise ScenarioFileError(f"{where}: no way leads from the start {start} to the destination {at}: the obstacles "
                                f"enclose it or leave gaps narrower than the robot ({width:g} m)")  # fmt: skip


def load_scenario_file(path: str | Path, num_slots: int) -> Scenario:
    """Read a JSON scenario file and pad it to ``num_slots`` obstacle slots (errors name the file)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioFileError(f"{path}: cannot read the scenario file ({e.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ScenarioFileError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    sc = from_json(data, str(path))
    n = len(sc.obstacle_radius)
    if n > num_slots:
        raise ScenarioFileError(f"{path}: {n} obstacles, but the policy's model has {num_slots} obstacle slots")
    pad = num_slots - n
    return sc._replace(
        obstacles_xy=np.concatenate([sc.obstacles_xy, np.zeros((pad, 2), np.float32)]),
        obstacle_radius=np.concatenate([sc.obstacle_radius, np.full((pad,), 0.1, np.float32)]),
        obstacle_active=np.concatenate([sc.obstacle_active, np.zeros((pad,), bool)]),
    )


# clearance reported when no obstacle is active (finite, so means and JSON stay finite)
NO_OBSTACLE_CLEARANCE = 100.0


def clearance(base_xy, scenario: Scenario, xp=np):
    """Smallest horizontal gap between the base and an active obstacle's surface."""
    if np.shape(scenario.obstacle_radius)[-1] == 0:
        return xp.asarray(NO_OBSTACLE_CLEARANCE, dtype=np.float32)
    gap = xp.linalg.norm(scenario.obstacles_xy - base_xy, axis=-1) - scenario.obstacle_radius
    return xp.min(xp.where(scenario.obstacle_active, gap, NO_OBSTACLE_CLEARANCE))


def mocap_positions(scenario: Scenario, parked_z: float, xp=np):
    """(N, 3) mocap positions: active obstacles on the floor, inactive parked below it."""
    z = xp.where(scenario.obstacle_active, 0.0, parked_z)[..., None]
    return xp.concatenate([scenario.obstacles_xy, z], axis=-1)
