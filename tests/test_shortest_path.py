"""The shortest way round a layout (mjx_biped.shortest_path) against an independent grid Dijkstra, on hand-made
layouts: open floor, a wall with one gap, a gap too narrow for the robot, a U round the destination, a slalom,
a destination enclosed; and JAX (jit, vmap) against NumPy."""

import heapq
import math

import numpy as np
import pytest

from mjx_biped import shortest_path as sp
from mjx_biped.scenario import Scenario

CELL = 0.025  # m, the reference grid
# a 32-neighbour stencil (every coprime step up to 3 cells): within 1 % of the straight line in any direction
STEPS = [(dx, dy) for dx in range(-3, 4) for dy in range(-3, 4) if (dx, dy) != (0, 0) and math.gcd(dx, dy) == 1]


def layout(obstacles, goal, radius=0.1, start=(0.0, 0.0)):
    n = len(obstacles)
    return Scenario(np.asarray(obstacles, np.float32).reshape(n, 2), np.full((n,), radius, np.float32),
                    np.ones((n,), bool), np.asarray(goal, np.float32), np.asarray(start, np.float32),
                    np.float32(0.0))  # fmt: skip


def grid_distance(sc, inflate=sp.INFLATE) -> float:
    """Dijkstra on a 32-neighbour grid of CELL over the layout's box (+1.5 m): cells whose centre lies inside a
    grown obstacle are walls; the start's and the destination's cells are always free (as the robot is)."""
    pts = np.concatenate([sc.obstacles_xy, sc.start_xy[None], sc.goal_xy[None]])
    lo, hi = pts.min(0) - 1.5, pts.max(0) + 1.5
    nx, ny = (np.ceil((hi - lo) / CELL)).astype(int) + 1
    xs, ys = lo[0] + CELL * np.arange(nx), lo[1] + CELL * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    blocked = np.zeros((nx, ny), bool)
    for c, r in zip(sc.obstacles_xy, sc.obstacle_radius + inflate):
        blocked |= (gx - c[0]) ** 2 + (gy - c[1]) ** 2 < r * r
    cell = lambda p: tuple(np.round((np.asarray(p) - lo) / CELL).astype(int))  # noqa: E731
    s, g = cell(sc.start_xy), cell(sc.goal_xy)
    blocked[s] = blocked[g] = False
    dist = np.full((nx, ny), np.inf)
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == g:
            return d
        if d > dist[i, j]:
            continue
        for dx, dy in STEPS:
            a, b = i + dx, j + dy
            if 0 <= a < nx and 0 <= b < ny and not blocked[a, b]:
                # a long step may not jump a wall: the cells it crosses must be free too
                if any(blocked[i + round(t * dx), j + round(t * dy)] for t in (1 / 3, 1 / 2, 2 / 3)):
                    continue
                nd = d + CELL * math.hypot(dx, dy)
                if nd < dist[a, b]:
                    dist[a, b] = nd
                    heapq.heappush(heap, (nd, (a, b)))
    return math.inf


# x = 1.5; centres 0.6 apart touch once grown (0.1 + 0.2 m each): closed but for 0.8 m of floor at y 0.1-0.9
WALL_GAP = [[1.5, y] for y in (-1.8, -1.2, -0.6, 0.0, 1.0, 1.6, 2.2)]
NARROW = [[1.5, 0.55 * k - 1.375] for k in range(6)]  # 0.35 m between surfaces everywhere: round the ends
U = [[2.6, -0.4], [2.6, 0.0], [2.6, 0.4], [3.0, -0.55], [3.4, -0.55], [3.0, 0.55], [3.4, 0.55]]  # open at +x
SLALOM = [[1.0, 0.15], [1.8, -0.15], [2.6, 0.15]]
RING = [[3.0 + 0.45 * math.cos(a), 0.45 * math.sin(a)] for a in np.linspace(0, 2 * np.pi, 9)[:-1]]


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "name,obstacles,goal",
    [("wall with one gap", WALL_GAP, (3.0, 0.0)), ("gap too narrow: round the wall", NARROW, (3.0, 0.0)),
     ("a U round the destination", U, (3.0, 0.0)), ("slalom", SLALOM, (3.4, 0.0)),
     ("behind one obstacle", [[1.5, 0.0]], (3.0, 0.0))],
)  # fmt: skip
def test_the_way_matches_a_grid_dijkstra(name, obstacles, goal):
    sc = layout(obstacles, goal)
    length, direction = sp.way(sc.start_xy.astype(np.float64), sc, sp.plan(sc))
    ref = grid_distance(sc)
    straight = float(np.linalg.norm(sc.goal_xy - sc.start_xy))
    assert math.isfinite(ref) and length < sp.FAR, name
    # the polygon path is at most 1/cos(pi/12) = 3.5 % longer along arcs; the grid up to 1 % and a cell or two
    assert 0.985 * ref - 0.05 <= length <= 1.04 * ref + 0.05, (name, length, ref)
    assert length > straight + 0.02  # every one of these layouts blocks the straight line
    assert abs(np.linalg.norm(direction) - 1.0) < 1e-6


def test_open_floor_is_the_straight_line():
    sc = layout([[5.0, 5.0]], (2.0, 1.0))._replace(obstacle_active=np.zeros((1,), bool))
    length, direction = sp.way(np.zeros(2), sc, sp.plan(sc))
    assert length == pytest.approx(math.hypot(2.0, 1.0), rel=1e-6)
    np.testing.assert_allclose(direction, np.array([2.0, 1.0]) / math.hypot(2.0, 1.0), rtol=1e-6)
    # an obstacle beside the line leaves it straight
    beside = layout([[1.0, 1.2]], (2.0, 0.0))
    assert sp.way(np.zeros(2), beside, sp.plan(beside))[0] == pytest.approx(2.0, rel=1e-6)


def test_an_enclosed_destination_and_a_closed_wall_have_no_way():
    ring = layout(RING, (3.0, 0.0))
    assert not sp.reachable(ring) and math.isinf(grid_distance(ring))
    assert sp.reachable(layout(WALL_GAP, (3.0, 0.0)))


def test_the_first_leg_points_round_the_obstacle_and_the_length_falls_as_the_robot_walks_it():
    sc = layout([[1.5, 0.0]], (3.0, 0.0), radius=0.3)
    pl = sp.plan(sc)
    length, direction = sp.way(np.zeros(2), sc, pl)
    assert abs(direction[1]) > 0.15  # off the straight line, to one side of the obstacle
    later, _ = sp.way(0.5 * direction, sc, pl)
    assert later == pytest.approx(length - 0.5, abs=1e-4)  # walking the first leg shortens the way by as much


@pytest.mark.timeout(300)
def test_jax_under_jit_and_vmap_agrees_with_numpy():
    import jax
    import jax.numpy as jnp

    rng = np.random.default_rng(0)
    layouts = []
    for _ in range(16):
        obs = rng.uniform([0.8, -1.0], [2.6, 1.0], (4, 2))
        sc = layout(obs, (3.2, rng.uniform(-0.5, 0.5)), radius=0.12)
        layouts.append(sc._replace(obstacle_active=rng.random(4) < 0.8))
    batch = jax.tree.map(lambda *x: jnp.stack(x), *layouts)
    starts = rng.uniform(-0.3, 0.3, (16, 2)).astype(np.float32)

    def both(sc, p):
        return sp.way(p, sc, sp.plan(sc, xp=jnp), xp=jnp)

    lengths, dirs = jax.jit(jax.vmap(both))(batch, jnp.asarray(starts))
    for i, sc in enumerate(layouts):
        ref_len, ref_dir = sp.way(starts[i], sc, sp.plan(sc))
        if ref_len >= sp.FAR:
            assert float(lengths[i]) >= sp.FAR
            continue
        np.testing.assert_allclose(float(lengths[i]), ref_len, rtol=1e-4)
        np.testing.assert_allclose(np.asarray(dirs[i]), ref_dir, atol=1e-4)


def test_a_destination_without_a_way_is_refused_in_files_and_configs(tmp_path):
    """A scenario file and a config whose layouts enclose the destination are one line each, naming them."""
    import json

    from mjx_biped import load_config
    from mjx_biped.config import ConfigError, check_trainable
    from mjx_biped.scenario import ScenarioFileError, load_scenario_file

    path = tmp_path / "ring.json"
    path.write_text(json.dumps({"goal_xy": [3.0, 0.0], "obstacles_xy": [list(map(float, p)) for p in RING]}))
    with pytest.raises(ScenarioFileError, match=r"ring.json: no way leads from the start \[0.0, 0.0\] to the "
                                                r"destination \[3.0, 0.0\]: the obstacles enclose it"):  # fmt: skip
        load_scenario_file(path, 8)
    ring = str([[round(x, 3), round(y, 3)] for x, y in RING]).replace(" ", "")
    cfg = load_config("paper", [f"env.scenario.paper_obstacles={ring}", "env.scenario.max_obstacles=8",
                                "env.scenario.paper_jitter=0", "env.scenario.goal_along=[0,0]",
                                "env.scenario.goal_side=0"])  # fmt: skip
    with pytest.raises(ConfigError, match=r"env.scenario: layout 0 of the 200 it draws leaves no way to the "
                                          r"destination \[3.0, 0.0\] for a robot 0.4 m wide"):  # fmt: skip
        check_trainable(cfg)
    for name in ("paper", "navigate", "random_relative"):
        check_trainable(load_config(name))  # the shipped configs' layouts all have a way


def test_guide_falls_back_on_the_straight_line_where_the_plan_gives_no_way():
    sc = layout([[1.5, 0.0]], (3.0, 0.0), radius=0.3)
    blank = sp.blank(1)
    assert not sp.ready(blank) and sp.ready(sp.plan(sc))
    length, direction = sp.guide(np.zeros(2), sc, blank)  # a plan not made yet: the straight line, obstacle or not
    assert length == pytest.approx(3.0) and np.allclose(direction, [1.0, 0.0])
    ring = layout(RING, (3.0, 0.0))  # enclosed: no way from outside the ring, so the straight line too
    length, direction = sp.guide(np.zeros(2), ring, sp.plan(ring))
    assert length == pytest.approx(3.0) and np.allclose(direction, [1.0, 0.0])
    planned = sp.guide(np.zeros(2), sc, sp.plan(sc))  # with a plan, the way round
    assert planned[0] == sp.way(np.zeros(2), sc, sp.plan(sc))[0] and planned[0] > 3.05
    assert sp.guide(sc.goal_xy, sc, sp.plan(sc))[0] == pytest.approx(0.0, abs=1e-6)  # at the destination


def test_the_carrot_is_a_point_in_sight_along_the_way_and_the_destination_near_it():
    """shortest_path.carrot: L m along the first leg where the way is longer than L (round an obstacle: off the
    blocked line, and clear of the grown obstacle), the destination itself within L of it or with L = 0."""
    sc = layout([[1.5, 0.0]], (3.0, 0.0), radius=0.3)
    pl = sp.plan(sc)
    p = np.zeros(2)
    length, direction = sp.guide(p, sc, pl)
    point = sp.carrot(p, sc.goal_xy, length, direction, 1.0)
    assert np.linalg.norm(point - p) == pytest.approx(1.0, abs=1e-6) and abs(point[1]) > 0.15
    assert sp.clear(p, point, *sp._grown(sc, sp.INFLATE))  # the robot sees it
    np.testing.assert_array_equal(sp.carrot(p, sc.goal_xy, length, direction, 0.0), sc.goal_xy)
    near = np.array([2.5, 0.1])  # past the obstacle, 0.51 m from the destination
    np.testing.assert_array_equal(sp.carrot(near, sc.goal_xy, *sp.guide(near, sc, pl), 1.0), sc.goal_xy)
    open_floor = layout([[9.0, 9.0]], (4.0, 3.0))  # open floor: on the straight line
    point = sp.carrot(p, open_floor.goal_xy, *sp.guide(p, open_floor, sp.plan(open_floor)), 2.0)
    np.testing.assert_allclose(point, [1.6, 1.2], atol=1e-6)
