"""The guided observation and progress along the shortest way (obs_mode guided, reward.way_distance): the env's
values against NumPy's (mjx_biped.shortest_path with numpy, as the C-MuJoCo rollout computes them), the training
batch planning only the episodes that start, within its slots, and the config's refusals."""

import dataclasses
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_biped import brax_adapter, observation, shortest_path
from mjx_biped.config import ConfigError, load_config

N = 16  # the batch: brax_adapter.PLAN_SHARE gives it SLOTS planning slots a step
SLOTS = max(1, -(-N // brax_adapter.PLAN_SHARE))


@pytest.fixture(scope="module")
def guided():
    """A navigator env with the guided observation and progress along the way, 4-step episodes (impl=jax)."""
    from mjx_biped import make_env

    cfg = load_config("navigate", ["env.sim.impl=jax", "env.obs_mode=guided", "env.reward.way_distance=1.0",
                                   "env.episode_length=4", "env.perturb.noise_positions=0.0"])  # fmt: skip
    env = make_env(cfg)
    wrap = brax_adapter.TrainingWrapper(env)
    return env, wrap, jax.jit(wrap.reset), jax.jit(wrap.step)


def _np(tree, i=None):
    return jax.tree.map(lambda x: np.asarray(x if i is None else x[i], np.float64 if x.dtype == jnp.float32 else None),
                        tree)  # fmt: skip


def _way_numpy(env, sc, qpos, way_input=1.0):
    """The way values the C-MuJoCo rollout computes: NumPy's plan and guide from the base pose."""
    yaw = observation.heading(qpos[3:7])
    return observation.guided_task(sc, qpos[0:2], yaw, shortest_path.plan(sc), way_input)[-observation.WAY_SIZE :]


def _host(state, i):
    sc = _np(state.scenario, i)
    return sc._replace(obstacle_active=np.asarray(state.scenario.obstacle_active[i])), _np(state.pipeline_state.qpos, i)


@pytest.mark.timeout(900)
def test_reset_plans_every_env_and_its_way_values_are_numpys(guided):
    env, _, reset, _ = guided
    assert env.observation_size == observation.observation_size("relative", 4) + observation.WAY_SIZE
    state = reset(jax.random.split(jax.random.PRNGKey(0), N))
    assert bool(jnp.all(shortest_path.ready(state.way)))
    detours = 0
    for i in range(N):
        sc, qpos = _host(state, i)
        ref = _way_numpy(env, sc, qpos)
        np.testing.assert_allclose(np.asarray(state.obs[i, -3:]), ref, atol=2e-4, err_msg=f"env {i}")
        detours += ref[2] > np.linalg.norm(sc.goal_xy - qpos[0:2]) + 0.02
    assert detours >= 2, "the layouts must block some straight lines for this to mean something"


@pytest.mark.timeout(900)
def test_the_batch_plans_the_starting_episodes_a_few_a_step_and_the_progress_is_along_the_way(guided):
    env, wrap, reset, step = guided
    state = reset(jax.random.split(jax.random.PRNGKey(1), N))
    zero = jnp.zeros((N, 12))
    for k in range(3):
        prev, state = state, step(state, zero)
        assert not bool(jnp.any(state.done)) and bool(jnp.all(shortest_path.ready(state.way)))
        for i in range(0, N, 5):  # progress: the change of the way's length (NumPy's), as the reward pays it
            sc, before = _host(prev, i)
            after = _np(state.pipeline_state.qpos, i)
            pl = shortest_path.plan(sc)
            paid = (shortest_path.guide(before[0:2], sc, pl)[0] - shortest_path.guide(after[0:2], sc, pl)[0]) / env.dt
            rcfg = env.config.reward
            ref = rcfg.progress_weight * np.clip(paid, -rcfg.progress_max_speed, rcfg.progress_max_speed)
            assert float(state.metrics["progress"][i]) == pytest.approx(ref, abs=2e-3), (k, i)
            goal = rcfg.goal_weight * np.exp(-rcfg.goal_k * shortest_path.guide(after[0:2], sc, pl)[0])
            assert float(state.metrics["goal"][i]) == pytest.approx(goal, abs=1e-4), (k, i)  # the way's length too
    state = step(state, zero)  # the 4th step: every episode ends at once, and SLOTS of the 16 new ones get their way
    assert bool(jnp.all(state.done))
    for k in range(4):  # then SLOTS more a step, until these 4-step episodes end together again
        assert int(jnp.sum(shortest_path.ready(state.way))) == SLOTS * (k + 1), k
        for i in np.flatnonzero(np.asarray(shortest_path.ready(state.way))):
            sc, qpos = _host(state, i)
            np.testing.assert_allclose(np.asarray(state.obs[i, -3:]), _way_numpy(env, sc, qpos), atol=2e-4)
        for i in np.flatnonzero(~np.asarray(shortest_path.ready(state.way))):  # waiting: the straight line
            sc, qpos = _host(state, i)
            d = np.linalg.norm(sc.goal_xy - qpos[0:2])
            assert float(state.obs[i, -1]) == pytest.approx(d, abs=2e-4)
        state = step(state, zero)
    assert bool(jnp.all(state.done)) and int(jnp.sum(shortest_path.ready(state.way))) == SLOTS


@pytest.mark.timeout(600)
def test_way_input_zero_leaves_the_way_out(guided):
    env, wrap, reset, _ = guided
    task = jax.tree.map(lambda x: jnp.broadcast_to(x, (N,) + x.shape), env.default_task())
    task["way_input"] = jnp.zeros((N,))
    state = reset(jax.random.split(jax.random.PRNGKey(0), N), task)
    assert not np.any(np.asarray(state.obs[:, -3:]))
    full = reset(jax.random.split(jax.random.PRNGKey(0), N))
    np.testing.assert_array_equal(np.asarray(state.obs[:, :-3]), np.asarray(full.obs[:, :-3]))


def test_progress_along_the_way_needs_the_guided_observation():
    with pytest.raises(ConfigError, match=r"reward\.way_distance.*obs_mode guided"):
        load_config("navigate", ["env.reward.way_distance=1.0"])
    cfg = load_config("navigate", ["env.obs_mode=guided", "env.reward.way_distance=0.5"])
    assert cfg.env.reward.way_distance == 0.5
    from mjx_biped.config import config_from_dict, config_to_dict

    d = config_to_dict(load_config("navigate"))
    d["curriculum"]["stages"][1]["set"]["reward.way_distance"] = 1.0  # a stage may move it, the relative obs can't
    with pytest.raises(ConfigError, match=r"curriculum\.stages\[1\]\.set\.reward\.way_distance"):
        config_from_dict(d)


@pytest.mark.timeout(300)
def test_the_c_mujoco_rollout_plans_each_episode_and_observes_the_way():
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.rollout import MujocoRunner

    cfg = load_config("navigate", ["env.obs_mode=guided"]).env
    runner = MujocoRunner(cfg, None)
    sc = scenario_lib.sample_random_numpy(np.random.default_rng(3), cfg.scenario)
    phase = runner.reset(sc, np.random.default_rng(0))
    for a, b in zip(runner.way, shortest_path.plan(sc)):
        np.testing.assert_array_equal(a, b)
    obs = runner.observe(phase, sc)
    assert obs.shape == (observation.observation_size("guided", 4),)
    np.testing.assert_allclose(obs[-3:], _way_numpy(None, sc, runner.data.qpos), atol=1e-9)
    half = dataclasses.replace(cfg, way_input=0.5)
    runner = MujocoRunner(half, None)
    runner.reset(sc, np.random.default_rng(0))
    np.testing.assert_allclose(runner.observe(phase, sc)[-3:], 0.5 * obs[-3:], atol=1e-9)


@pytest.mark.timeout(600)
def test_the_distance_progress_is_paid_on_is_the_way_round_a_blocking_obstacle(guided):
    """env._course on a layout whose straight line is blocked: the way's length (NumPy's) at way_distance 1, the
    straight line at 0, the blend between."""
    env, _, _, _ = guided
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    sc = state.scenario._replace(
        obstacles_xy=jnp.asarray([[1.5, 0.0], [9.0, 9.0], [9.0, -9.0], [-9.0, 9.0]], jnp.float32),
        obstacle_radius=jnp.full((4,), 0.3, jnp.float32), obstacle_active=jnp.asarray([True, False, False, False]),
        goal_xy=jnp.asarray([3.0, 0.0], jnp.float32), start_xy=jnp.zeros(2, jnp.float32))  # fmt: skip
    state = state.replace(scenario=sc, way=shortest_path.plan(sc, xp=jnp))
    host = _np(sc)._replace(obstacle_active=np.asarray(sc.obstacle_active))
    xy = np.array([0.4, -0.1])
    along = shortest_path.way(xy, host, shortest_path.plan(host))[0]
    straight = float(np.linalg.norm(host.goal_xy - xy))
    assert along > straight + 0.05
    at = jnp.asarray(xy, jnp.float32)
    course = jax.jit(lambda s, share: env._course(at, s, types.SimpleNamespace(way_distance=share)))
    for share in (0.0, 0.5, 1.0):
        want = (1 - share) * straight + share * along
        assert float(course(state, share)) == pytest.approx(want, abs=1e-4), share


@pytest.mark.timeout(600)
def test_way_carrot_shows_the_planners_point_as_the_destination_env_rollout_and_numpy_alike(guided):
    """env.way_carrot (traced): the env's destination values at reset and after the batch plans a late start
    (plan_way) are NumPy's carrot (shortest_path.carrot) in the heading frame; the C-MuJoCo rollout observes the
    same; everything else in the observation is as without it; it needs obs_mode guided."""
    from mjx_biped.rollout import MujocoRunner

    env, _, reset, _ = guided
    task = jax.tree.map(lambda x: jnp.broadcast_to(x, (N,) + x.shape), env.default_task())
    task["way_carrot"] = jnp.full((N,), 1.0)
    state = reset(jax.random.split(jax.random.PRNGKey(0), N), task)
    plain = reset(jax.random.split(jax.random.PRNGKey(0), N))
    goal = slice(-observation.WAY_SIZE - 4, -observation.WAY_SIZE - 2)  # relative mode's destination (dx, dy)
    moved = 0
    for i in range(N):
        sc, qpos = _host(state, i)
        ref = observation.guided_task(sc, qpos[0:2], observation.heading(qpos[3:7]), shortest_path.plan(sc), 1.0, 1.0)
        np.testing.assert_allclose(np.asarray(state.obs[i, -ref.shape[0] :]), ref, atol=2e-4, err_msg=f"env {i}")
        moved += not np.allclose(np.asarray(state.obs[i, goal]), np.asarray(plain.obs[i, goal]), atol=1e-3)
    assert moved >= N // 2, "most destinations lie more than 1 m away"
    rest = np.r_[0 : state.obs.shape[1] + goal.start, state.obs.shape[1] + goal.stop : state.obs.shape[1]]
    np.testing.assert_array_equal(np.asarray(state.obs[:, rest]), np.asarray(plain.obs[:, rest]))
    one = jax.tree.map(lambda x: x[0], task)
    sc0, q0 = jax.tree.map(lambda x: x[0], state.scenario), state.pipeline_state.qpos[0]
    _, obs = jax.jit(env.plan_way)(sc0, q0, jnp.zeros_like(state.obs[0]), one)
    np.testing.assert_allclose(np.asarray(obs[goal]), np.asarray(state.obs[0, goal]), atol=2e-4)
    cfg = dataclasses.replace(load_config("navigate", ["env.obs_mode=guided"]).env, way_carrot=1.0)
    runner = MujocoRunner(cfg, None)
    host, qpos = _host(state, 0)
    phase = runner.reset(host, np.random.default_rng(0))
    ref = observation.guided_task(host, runner.data.qpos[0:2], observation.heading(runner.data.qpos[3:7]),
                                  shortest_path.plan(host), 1.0, 1.0)  # fmt: skip
    np.testing.assert_allclose(runner.observe(phase, host)[-ref.shape[0] :], ref, atol=1e-9)
    with pytest.raises(ConfigError, match=r"env\.way_carrot.*obs_mode guided"):
        load_config("navigate", ["env.way_carrot=1.0"])
