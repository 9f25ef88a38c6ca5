"""Touch detection by capsule distance: equal to MuJoCo's, and the same episodes whether the leg pairs
take part in the physics (detection: contacts) or not (distance)."""

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import ROOT, check_touch_detection

from mjx_biped import contacts


def _pose_batch(n, seed=0):
    from mjx_biped import load_config
    from mjx_biped.robot_model import build_model

    model, info = build_model(load_config("paper").env)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        data.qpos[:] = info.init_qpos
        data.qpos[info.leg_qpos_adr] += rng.uniform(-0.6, 0.6, 12)
        data.mocap_pos[info.obstacle_mocap] = np.c_[rng.uniform(-0.3, 0.3, (4, 2)), np.zeros(4)]
        mujoco.mj_forward(model, data)
        yield model, data, sorted(info.self_pairs | info.obstacle_pairs)


def test_capsule_gaps_equal_mujoco_geom_distance_in_numpy_and_jax():
    import jax.numpy as jnp

    touching = 0
    for model, data, pairs in _pose_batch(60):
        r, h = model.geom_size[:, 0], model.geom_size[:, 1]
        gaps = contacts.capsule_gaps(data.geom_xpos, contacts.z_axes(data.geom_xmat), r, h, pairs)
        ref = np.array([mujoco.mj_geomDistance(model, data, a, b, 10.0, None) for a, b in pairs])
        np.testing.assert_allclose(gaps, ref, atol=1e-9)
        jgaps = contacts.capsule_gaps(jnp.asarray(data.geom_xpos), contacts.z_axes(jnp.asarray(data.geom_xmat), jnp),
                                      jnp.asarray(r), jnp.asarray(h), pairs, jnp)  # fmt: skip
        np.testing.assert_allclose(np.asarray(jgaps), ref, atol=2e-5)
        touching += int(np.sum(ref < 0))
    assert touching > 10  # the poses do make the legs and obstacles overlap


def test_segment_distance_parallel_crossing_and_apart():
    p = lambda *v: np.array(v, dtype=float)  # noqa: E731
    d = contacts.segment_distance
    assert d(p(0, 0, 0), p(0, 0, 1), p(1, 0, 0), p(1, 0, 1)) == pytest.approx(1.0)  # parallel, overlapping
    assert d(p(0, 0, 0), p(0, 0, 1), p(0, 1, 2), p(0, 1, 3)) == pytest.approx(np.sqrt(2.0))  # parallel, end to end
    assert d(p(-1, 0, 0), p(1, 0, 0), p(0, -1, 0.5), p(0, 1, 0.5)) == pytest.approx(0.5)  # crossing
    assert d(p(0, 0, 0), p(1, 0, 0), p(3, 0, 0), p(4, 0, 0)) == pytest.approx(2.0)  # collinear


def test_distance_detection_config_needs_terminating_touches():
    from mjx_biped import load_config
    from mjx_biped.config import ConfigError

    with pytest.raises(ConfigError, match="detection"):
        load_config("paper", [("env.termination.detection", "distance"), ("env.termination.obstacle_contact", False)])


def test_distance_detection_gives_the_same_c_mujoco_episodes():
    """Same outcomes, same paths up to brief touches inside a control step.

    Both modes check touches at the last substep of each control step; a touch in an earlier substep
    that is gone by then pushes the legs apart with contact pairs and not without, so a path may drift
    by a fraction of a millimetre; the outcome of the episode must not change.
    """
    from mjx_biped.evaluate import evaluation_layouts
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    policy = NumpyPolicy(ROOT / "assets" / "policies" / "random_relative_211M.npz")
    base = dataclasses.replace(policy.config().env, init_yaw_noise=0.0)
    layouts = evaluation_layouts(base.scenario, 16, 4)
    runs = {}
    for mode in ("contacts", "distance"):
        cfg = dataclasses.replace(base, termination=dataclasses.replace(base.termination, detection=mode))
        runner, rng = MujocoRunner(cfg, policy), np.random.default_rng(1)
        runs[mode] = [runner.episode(sc, rng) for sc in layouts]
    exact = 0
    for a, b in zip(runs["contacts"], runs["distance"]):
        assert (a.outcome, a.reached, a.steps) == (b.outcome, b.reached, b.steps)
        np.testing.assert_allclose(a.path_xy, b.path_xy, atol=0.01)
        exact += bool(np.allclose(a.path_xy, b.path_xy, rtol=0, atol=1e-9))
    assert exact >= len(layouts) // 2, exact
    assert any(r.success for r in runs["distance"]) or any(r.reached for r in runs["distance"])


@pytest.mark.timeout(900)
@pytest.mark.parametrize("impl", ["jax", "c"])
def test_env_with_contact_detection_ends_at_self_and_obstacle_touches(impl):
    # the configs use distance (the session env of test_env.py); this is the other mode, where the obstacles'
    # sizes take part in the physics: MJX replaces them per env, C MuJoCo steps each env in a model of its own
    import jax

    from mjx_biped import load_config, make_env
    from mjx_biped.robot_model import collision_pairs

    env = make_env(load_config("paper", [("env.termination.detection", "contacts"), f"env.sim.impl={impl}"]))
    info = env.model_info
    pairs = set(collision_pairs(env.mj_model))
    assert info.self_pairs <= pairs and info.obstacle_pairs <= pairs  # legs and obstacles push back here
    check_touch_detection(env, jax.jit(env.reset), jax.jit(env.step))
