"""The MJX env: purity, vmap/scan, NaN safety, observation modes, scenarios, contacts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import FIXED_DEST, check_touch_detection

from mjx_biped import episode, observation
from mjx_biped import scenario as scenario_lib


def _tree_equal(a, b):
    return all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))  # fmt: skip


def test_import_compiles_nothing():
    import subprocess
    import sys

    code = (
        "import sys, mjx_biped; assert 'jax' not in sys.modules, 'jax imported'; "
        "print(mjx_biped.load_config('paper').name)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "paper", r.stderr


def test_sizes(env, jit_reset):
    s = jit_reset(jax.random.PRNGKey(0))
    assert env.action_size == 12
    assert env.observation_size == 29 + 2 + 2 * 4 + 2 + 4 == s.obs.shape[0]


def test_pure_functional(env, jit_reset, jit_step):
    key = jax.random.PRNGKey(3)
    a = jax.random.uniform(jax.random.PRNGKey(4), (12,), minval=-1, maxval=1)
    s1, s2 = jit_reset(key), jit_reset(key)
    assert _tree_equal(s1, s2)
    n1, n2 = jit_step(s1, a), jit_step(s1, a)
    assert _tree_equal(n1, n2)
    assert _tree_equal(s1, s2)  # inputs untouched
    # ... and the output is a function of them: another action or another key gives another result
    assert not np.allclose(np.asarray(jit_step(s1, -a).pipeline_state.qpos), np.asarray(n1.pipeline_state.qpos))
    assert not _tree_equal(jit_reset(jax.random.PRNGKey(4)).pipeline_state.qpos, s1.pipeline_state.qpos)
    phases = {int(jit_reset(jax.random.PRNGKey(k)).phase) for k in range(12)}
    assert len(phases) > 3  # random initial phase


def test_a_step_returns_the_types_it_was_given_whatever_the_actions_type(env):
    """The state is a fixed point of the step's types: a weakly typed or float64 action does not make
    the next step another signature (another compile) by being stored in the state."""
    s = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    aval = lambda x: (x.shape, x.dtype, x.weak_type)  # noqa: E731
    for action in (jnp.full(12, 0.3), np.zeros(12), jnp.zeros(12, jnp.bfloat16)):
        out = jax.eval_shape(env.step, s, action)
        assert jax.tree.structure(out) == jax.tree.structure(s)
        assert jax.tree.leaves(jax.tree.map(aval, out)) == jax.tree.leaves(jax.tree.map(aval, s)), action.dtype


@pytest.fixture(scope="module")
def batch_step(env):
    """The trainer's batch step (vmap, auto-reset, episode statistics) compiled once for 4 envs; it is the
    same with or without staggered starts (only the reset differs)."""
    from mjx_biped.brax_adapter import TrainingWrapper

    return jax.jit(TrainingWrapper(env).step)


def _on_device(tree):
    """``tree`` with every leaf committed to the device: jit keys its cache on each leaf's commitment too (and
    its outputs keep their inputs'), so the eager reset's mix of both kinds would compile the step again."""
    return jax.device_put(tree, jax.devices()[0])


def _batch_reset(env, keys, stagger: bool = False):
    from mjx_biped.brax_adapter import TrainingWrapper

    return _on_device(TrainingWrapper(env, stagger=stagger).reset(keys))


def test_the_batch_step_equals_separate_steps(env, jit_reset, jit_step, batch_step):
    keys = jax.random.split(jax.random.PRNGKey(7), 4)
    actions = jax.random.uniform(jax.random.PRNGKey(8), (4, 12), minval=-1, maxval=1)
    out = batch_step(_batch_reset(env, keys), actions)
    assert float(out.done.sum()) == 0.0  # no auto-reset: each row is that env's own step
    for i, k in enumerate(keys):
        single = jit_step(jit_reset(k), actions[i])
        np.testing.assert_allclose(np.asarray(out.obs[i]), np.asarray(single.obs), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(float(out.reward[i]), float(single.reward), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(np.asarray(out.pipeline_state.qpos[i]), np.asarray(single.pipeline_state.qpos),
                                   rtol=1e-4, atol=1e-5)  # fmt: skip


def test_no_nan_over_200_random_steps_with_resets(env, batch_step):
    s = _batch_reset(env, jax.random.split(jax.random.PRNGKey(11), 4))
    rows = []
    for k in jax.random.split(jax.random.PRNGKey(12), 200):
        s = batch_step(s, jax.random.uniform(k, (4, 12), minval=-1, maxval=1))
        rows.append([np.asarray(x) for x in (s.obs, s.reward, s.done, s.info["episode_done"], s.phase)])
    obs, rew, done, ep_done, phase = (np.stack(x) for x in zip(*rows))
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
    assert float(done.sum()) >= 4, "random actions should end episodes (falls) and trigger resets"
    np.testing.assert_array_equal(done, ep_done)
    # fresh randomness: phases right after resets are not all the same
    assert len(set(phase[done > 0].tolist())) > 1
    assert float(jnp.max(s.info["episode_metrics"]["length"])) > 0


def test_staggered_first_episodes_are_spread_and_not_counted(env, batch_step):
    n = env.config.episode_length
    start = _batch_reset(env, jax.random.split(jax.random.PRNGKey(3), 64), stagger=True)
    counts = np.asarray(start.step_count)
    assert counts.min() >= 0 and counts.max() < n and len(set(counts.tolist())) > 32
    np.testing.assert_array_equal(np.asarray(start.info["partial"]), (counts > 0).astype(np.float32))

    # envs one step before truncation: the staggered ones' episodes are not published
    four = jax.tree.map(lambda x: x[:4], start)
    info = dict(four.info, partial=jnp.array([1.0, 0.0, 1.0, 0.0]))
    four = _on_device(four.replace(step_count=jnp.full((4,), n - 1, jnp.int32), info=info))
    out = batch_step(four, jnp.zeros((4, 12)))
    np.testing.assert_array_equal(np.asarray(out.done), [1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(np.asarray(out.info["episode_done"]), [0.0, 1.0, 0.0, 1.0])
    np.testing.assert_array_equal(np.asarray(out.info["partial"]), [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(np.asarray(out.step_count), [0, 0, 0, 0])
    assert float(out.info["episode_metrics"]["length"][0]) == 0.0


def _with_reward(state, **values):
    """``state`` with reward task values set (traced: the same compiled step serves every value)."""
    reward = dict(state.task["reward"], **{k: jnp.float32(v) for k, v in values.items()})
    return state.replace(task=dict(state.task, reward=reward))


def test_non_finite_state_is_terminated_and_sanitised(env, jit_reset, jit_step):
    s = jit_reset(jax.random.PRNGKey(0))
    bad = s.replace(pipeline_state=s.pipeline_state.replace(qvel=s.pipeline_state.qvel.at[0].set(jnp.nan)))
    out = jit_step(bad, jnp.zeros(12))
    assert float(out.done) == 1.0
    assert np.all(np.isfinite(np.asarray(out.obs))) and np.isfinite(float(out.reward))
    assert float(out.metrics["fall"]) == 1.0 and int(out.metrics["outcome"]) == episode.FALL
    assert episode.FALL_CAUSES[int(out.metrics["fall_cause"])] == "diverged"
    # its terms are unknown (0), but it pays the termination penalty like any other fall
    assert float(out.reward) == pytest.approx(float(out.task["reward"]["termination_penalty"]), abs=1e-6)
    # a penalty unlike the config's own: the reward follows the episode's task value, not a constant
    paid = jit_step(_with_reward(bad, termination_penalty=-37.5), jnp.zeros(12))
    assert float(paid.reward) == pytest.approx(-37.5, abs=1e-6)


def test_termination_penalty_is_paid_once_on_the_step_that_ends_the_episode(jit_reset, jit_step):
    s = jit_reset(jax.random.PRNGKey(0))
    low = s.replace(pipeline_state=s.pipeline_state.replace(qpos=s.pipeline_state.qpos.at[2].set(0.3)))
    free, paid = (jit_step(_with_reward(low, termination_penalty=p), jnp.zeros(12)) for p in (0.0, -20.0))
    assert float(free.done) == 1.0 and float(free.metrics["fall"]) == 1.0
    assert float(paid.reward) == pytest.approx(float(free.reward) - 20.0, abs=1e-4)
    standing, standing_free = (jit_step(_with_reward(s, termination_penalty=p), jnp.zeros(12)) for p in (-20.0, 0.0))
    assert float(standing.done) == 0.0
    assert float(standing.reward) == pytest.approx(float(standing_free.reward), abs=1e-6)


# strongly typed, like jnp.zeros(12): the session's compiled step serves it (a weak type is another signature)
ACTION = np.full(12, 0.3, np.float32)


def _walked(jit_reset, jit_step, steps: int = 3):
    """A state a few steps into an episode, so that the base has moved from its start."""
    s = jit_reset(jax.random.PRNGKey(0))
    for _ in range(steps):
        s = jit_step(s, ACTION)
    return s


def test_progress_pays_the_closing_speed_from_the_states_own_base_position(env, jit_reset, jit_step):
    s = _walked(jit_reset, jit_step)  # the task value below changes nothing compiled
    off, on = (jit_step(_with_reward(s, progress_weight=w), ACTION) for w in (0.0, 2.0))
    goal = np.asarray(s.scenario.goal_xy)
    before, after = np.asarray(s.pipeline_state.qpos[:2]), np.asarray(on.pipeline_state.qpos[:2])
    speed = (np.linalg.norm(before - goal) - np.linalg.norm(after - goal)) / env.dt
    expected = 2.0 * np.clip(speed, -0.5, 0.5)
    assert abs(speed) > 1e-3  # the base did move
    assert float(on.metrics["progress"]) == pytest.approx(expected, abs=1e-4)
    assert float(off.metrics["progress"]) == 0.0
    assert float(on.reward) - float(off.reward) == pytest.approx(expected, abs=1e-4)


def test_a_fall_takes_back_the_share_of_progress_set_by_progress_forfeit(env, jit_reset, jit_step):
    s = _walked(jit_reset, jit_step)

    def step(state, forfeit):
        return jit_step(_with_reward(state, progress_weight=2.0, progress_forfeit=forfeit), jnp.zeros(12))

    # lifted by the termination height: the next step ends in a fall (base high)
    qpos = s.pipeline_state.qpos.at[2].add(env.config.termination.max_height)
    high = s.replace(pipeline_state=s.pipeline_state.replace(qpos=qpos))
    keep, lose = step(high, 0.0), step(high, 0.5)
    assert float(keep.done) == 1.0 and int(keep.metrics["outcome"]) == episode.FALL
    goal, start = np.asarray(s.scenario.goal_xy), np.asarray(s.scenario.start_xy)
    paid = (np.linalg.norm(start - goal) - np.linalg.norm(np.asarray(s.pipeline_state.qpos[:2]) - goal)) / env.dt
    assert abs(paid) > 1e-2  # the base did move since the start
    taken = 0.5 * 2.0 * paid
    assert float(keep.metrics["progress"]) - float(lose.metrics["progress"]) == pytest.approx(taken, abs=1e-4)
    w_distance = float(s.task["reward"]["w_distance"])
    assert float(keep.reward) - float(lose.reward) == pytest.approx(w_distance * taken, abs=1e-4)
    # a step that does not end the episode keeps all of it
    assert float(step(s, 0.0).reward) == float(step(s, 1.0).reward)


def test_self_and_obstacle_collisions_detected_in_mjx(env, jit_reset, jit_step):
    from mjx_biped.robot_model import buffer_sizes, collision_pairs

    # distance detection: only the feet meet the floor in the physics (4 contacts a foot, 4 rows each + limits)
    names = {tuple(env.mj_model.geom(g).name for g in pair) for pair in collision_pairs(env.mj_model)}
    assert names == {("floor", "R_FOOT"), ("floor", "L_FOOT")}
    assert buffer_sizes(env.mj_model) == (8, 8 * 4 + 12)
    check_touch_detection(env, jit_reset, jit_step)


def test_episode_truncates_at_length(env, jit_reset, jit_step):
    s = jit_reset(jax.random.PRNGKey(0))
    n = env.config.episode_length
    near_end = s.replace(step_count=jnp.asarray(n - 2, jnp.int32))
    s1 = jit_step(near_end, jnp.zeros(12))
    s2 = jit_step(s1, jnp.zeros(12))
    assert (float(s1.done), float(s2.done)) == (0.0, 1.0)
    assert float(s2.info["truncation"]) == 1.0 and int(s2.step_count) == n


def test_relative_observation_is_in_heading_frame():
    sc = scenario_lib.Scenario(
        obstacles_xy=np.array([[2.0, 1.0], [0.0, 0.0]], np.float32),
        obstacle_radius=np.array([0.1, 0.2], np.float32),
        obstacle_active=np.array([True, False]),
        goal_xy=np.array([1.0, 1.0], np.float32),
        start_xy=np.zeros(2, np.float32),
        start_yaw=np.float32(0),
    )
    yaw = np.pi / 2
    task = observation.task_observation("relative", sc, np.array([1.0, 0.0]), yaw)
    # obstacle 0 at world offset (1, 1): ahead 1, to the right 1 when facing +y
    np.testing.assert_allclose(task[0:4], [1.0, -1.0, 0.1, 1.0], atol=1e-6)
    np.testing.assert_allclose(task[4:8], 0.0)  # inactive slot is zeros
    np.testing.assert_allclose(task[8:10], [1.0, 0.0], atol=1e-6)  # goal straight ahead
    paper = observation.task_observation("paper", sc, np.array([1.0, 0.0]), yaw)
    np.testing.assert_allclose(paper, [2.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0], atol=1e-7)
    assert observation.observation_size("relative", 2) == 31 + 4 * 2 + 4


@pytest.mark.parametrize("sampler", ["jax", "numpy"])
def test_random_layouts(sampler):
    from mjx_biped import load_config

    cfg = load_config("paper", ["env.scenario.kind=random", "env.scenario.obstacle_count=[4,4]"]).env.scenario
    if sampler == "jax":
        batch = jax.jit(jax.vmap(lambda k: scenario_lib.sample_random(k, cfg)))(
            jax.random.split(jax.random.PRNGKey(0), 64)
        )
        layouts = [jax.tree.map(lambda x, i=i: np.asarray(x[i]), batch) for i in range(64)]
    else:
        rng = np.random.default_rng(0)
        layouts = [scenario_lib.sample_random_numpy(rng, cfg) for _ in range(64)]
    n_active = []
    for sc in layouts:
        act = np.asarray(sc.obstacle_active)
        n_active.append(act.sum())
        dist = np.linalg.norm(sc.goal_xy)
        assert cfg.goal_distance[0] - 1e-5 <= dist <= cfg.goal_distance[1] + 1e-5
        pos, r = np.asarray(sc.obstacles_xy)[act], np.asarray(sc.obstacle_radius)[act]
        for i in range(len(pos)):
            assert np.linalg.norm(pos[i]) >= cfg.clearance_start - 1e-5
            for j in range(i):
                assert np.linalg.norm(pos[i] - pos[j]) - r[i] - r[j] >= cfg.min_gap - 1e-5
        if act[0]:  # the first obstacle blocks the straight line
            g = sc.goal_xy / dist
            assert abs(g[0] * pos[0][1] - g[1] * pos[0][0]) <= 0.2 + 1e-5
    assert np.mean(n_active) > 3.0  # min 4 requested; rejection rarely drops one


@pytest.mark.timeout(120)
def test_keep_clear_pushes_jittered_obstacles_off_the_destination_and_the_start():
    """+-0.5 m can put obstacle 2 on the destination; with keep_clear every obstacle's surface stays that far
    from it and from the start, in NumPy and in JAX alike, and the training check then allows the jitter."""
    from mjx_biped import load_config
    from mjx_biped.config import check_trainable

    cfg = load_config("paper", [*FIXED_DEST, "env.scenario.paper_jitter=0.5", "env.scenario.keep_clear=0.3"])
    check_trainable(cfg)  # refused without keep_clear (tests/test_config.py)
    sc_cfg = cfg.env.scenario
    paper = scenario_lib.paper_scenario(sc_cfg)
    rng = np.random.default_rng(0)
    draw = jax.jit(lambda *u: scenario_lib.paper_episode(jax.tree.map(jnp.asarray, paper), *u, sc_cfg, jnp))
    near = 0
    for _ in range(200):
        u = rng.random(paper.obstacles_xy.shape), rng.random(2), rng.random()
        a = scenario_lib.paper_episode(paper, *u, sc_cfg, np)
        for x, y in zip(a, draw(*u)):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=1e-5)
        for point in (a.goal_xy, a.start_xy):
            surface = np.linalg.norm(a.obstacles_xy - point, axis=-1) - a.obstacle_radius
            assert surface.min() >= 0.3 - 1e-5
        jittered = scenario_lib.jitter_paper(paper, u[0], u[1], 0.5)
        moved = np.linalg.norm(jittered.obstacles_xy - a.obstacles_xy, axis=-1) > 1e-6
        near += int(moved.any())
        # an obstacle that was pushed ends exactly keep_clear from the destination or the start
        for k in np.flatnonzero(moved):
            gaps = [np.linalg.norm(a.obstacles_xy[k] - p) - a.obstacle_radius[k] for p in (a.goal_xy, a.start_xy)]
            assert min(abs(g - 0.3) for g in gaps) < 1e-4
    assert 0 < near < 200  # some draws pushed, most not


@pytest.mark.timeout(120)
def test_the_destination_moves_on_its_own_within_its_ranges_alike_in_jax_and_numpy():
    """goal_along / goal_side move the destination along and across the course, uniform over the whole box
    (every quarter drawn), obstacles kept clear of it; the env's draws and NumPy's follow the same rule."""
    from mjx_biped import load_config

    cfg = load_config("paper", ["env.scenario.paper_jitter=0", "env.scenario.goal_along=[-1.5,1.0]",
                                "env.scenario.goal_side=0.75", "env.scenario.keep_clear=0.3"]).env.scenario  # fmt: skip
    paper = scenario_lib.paper_scenario(cfg)
    rng = np.random.default_rng(4)
    draw = jax.jit(lambda uo, ug, uh, us: scenario_lib.paper_episode(jax.tree.map(jnp.asarray, paper), uo, ug, uh,
                                                                     cfg, jnp, us))  # fmt: skip
    offsets = []
    for _ in range(100):
        u = rng.random(paper.obstacles_xy.shape), rng.random(2), rng.random(), rng.random(2)
        a = scenario_lib.paper_episode(paper, *u[:3], cfg, np, u[3])
        b = draw(*u)
        for x, y in zip(a, b):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=1e-5)
        # independent of the formula: the course is +x, so along is x and across is y
        np.testing.assert_allclose(a.goal_xy, [3.0 - 1.5 + 2.5 * u[3][0], 0.75 * (2 * u[3][1] - 1)], atol=1e-5)
        offsets.append(a.goal_xy - paper.goal_xy)
        surface = np.linalg.norm(a.obstacles_xy - a.goal_xy, axis=-1) - a.obstacle_radius
        assert surface.min() >= 0.3 - 1e-5
    off = np.asarray(offsets)
    assert off[:, 0].min() < -1.2 and off[:, 0].max() > 0.7 and np.abs(off[:, 1]).max() > 0.6
    assert {(bool(x > -0.25), bool(y > 0)) for x, y in off} == {(False, False), (False, True), (True, False),
                                                                (True, True)}  # fmt: skip
    # the env's own reset draws a moved destination too (a key of its own: u_shift above is the test's)
    env_cfg = load_config("paper", ["env.scenario.goal_side=0.75", "env.scenario.keep_clear=0.3"]).env
    from mjx_biped.env import BipedEnv

    env = BipedEnv(env_cfg)
    goals = np.asarray(jax.jit(jax.vmap(env.sample_scenario))(jax.random.split(jax.random.PRNGKey(0), 64)).goal_xy)
    assert np.abs(goals[:, 1]).max() > 0.5 and np.abs(goals[:, 1]).max() <= 0.75 + 0.25 + 1e-5


def test_jittered_paper_layouts_are_drawn_alike_in_the_env_and_in_numpy():
    """The evaluation's NumPy draws of a paper policy's training layouts follow the env's rule."""
    from mjx_biped import load_config
    from mjx_biped.evaluate import evaluation_layouts

    cfg = load_config("paper", ["env.scenario.paper_jitter=0.1", "env.scenario.start_heading_deg=30",
                                *FIXED_DEST]).env.scenario  # fmt: skip
    paper = scenario_lib.paper_scenario(cfg)
    rng = np.random.default_rng(3)
    u_o, u_g, u_h = rng.random(paper.obstacles_xy.shape), rng.random(2), rng.random()
    a = scenario_lib.paper_episode(paper, u_o, u_g, u_h, cfg, np)
    b = jax.jit(lambda *u: scenario_lib.paper_episode(jax.tree.map(jnp.asarray, paper), *u, cfg, jnp))(u_o, u_g, u_h)
    for x, y in zip(a, b):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=1e-6)
    # independent of the formula: each point within the jitter, the start within 30 deg of the bearing
    lays = evaluation_layouts(cfg, 40)
    assert len({tuple(np.round(sc.goal_xy, 5)) for sc in lays}) == 40  # unseen, distinct layouts
    for sc in lays:
        assert np.abs(sc.obstacles_xy - paper.obstacles_xy).max() <= 0.1 + 1e-6
        assert np.abs(sc.goal_xy - paper.goal_xy).max() <= 0.1 + 1e-6
        bearing = np.arctan2(sc.goal_xy[1], sc.goal_xy[0])
        assert abs(np.angle(np.exp(1j * (sc.start_yaw - bearing)))) <= np.deg2rad(30) + 1e-5
    again = evaluation_layouts(cfg, 40)
    assert all(np.array_equal(x.obstacles_xy, y.obstacles_xy) for x, y in zip(lays, again))  # fixed seeds
    fixed = evaluation_layouts(load_config("paper", ["env.scenario.paper_jitter=0"]).env.scenario, 3)  # no jitter
    assert all(np.allclose(sc.obstacles_xy, paper.obstacles_xy) for sc in fixed)
    # and the env draws within the same bounds
    from mjx_biped.env import BipedEnv

    env_cfg = load_config("paper", ["env.scenario.paper_jitter=0.1"]).env
    env = BipedEnv(env_cfg)
    drawn = jax.jit(jax.vmap(env.sample_scenario))(jax.random.split(jax.random.PRNGKey(1), 16))
    assert 0 < float(jnp.abs(drawn.obstacles_xy - paper.obstacles_xy).max()) <= 0.1 + 1e-6


def test_random_scenario_env_varies_layout_per_reset():
    from mjx_biped import load_config, make_env

    cfg = load_config("paper", ["env.scenario.kind=random", "env.obs_mode=relative"])
    e = make_env(cfg)
    reset = jax.jit(jax.vmap(e.reset))
    s = reset(jax.random.split(jax.random.PRNGKey(1), 8))
    goals = np.asarray(s.scenario.goal_xy)
    assert len({tuple(np.round(g, 4)) for g in goals}) == 8
    assert s.obs.shape == (8, e.observation_size)
    # inactive obstacles are parked out of the world
    mocap = np.asarray(s.pipeline_state.mocap_pos)[:, e.model_info.obstacle_mocap]
    inactive = ~np.asarray(s.scenario.obstacle_active)
    assert np.all(mocap[inactive][:, 2] < -10)


def test_warp_is_kept_off_models_it_cannot_step():
    """The env asks physics for Warp only where the obstacle pairs do not resize per env."""
    from mjx_biped import load_config
    from mjx_biped.physics import resolve_impl, warp_can_step

    contacts = load_config("paper", ["env.termination.detection=contacts"]).env
    assert warp_can_step(load_config("paper").env) and not warp_can_step(contacts)
    auto = load_config("paper", ["env.termination.detection=contacts", "env.sim.impl=auto"]).env
    # on a CPU auto takes C MuJoCo, which resizes obstacles per env (a model each); on a GPU jax (test_gpu.py)
    assert resolve_impl(auto.sim, warp_ok=warp_can_step(auto)) == "c"
