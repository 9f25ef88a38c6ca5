"""Left-right mirror symmetry: the maps are involutions, and the env is equivariant under them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_biped import mirror, observation, shortest_path, symmetry
from mjx_biped import scenario as scenario_lib
from mjx_biped.clock import build_clock_tables
from mjx_biped.robot_model import LEG_JOINTS

pytestmark = pytest.mark.timeout(300)


def _all_maps(info):
    qmap, vmap = mirror.coordinate_maps(info)
    return {
        "obs paper": mirror.observation_map("paper", 4),
        "obs relative": mirror.observation_map("relative", 4),
        "obs relative, no obstacles": mirror.observation_map("relative", 0),
        "action": mirror.action_map(),
        "policy output": mirror.policy_output_map(),
        "qpos": qmap,
        "qvel": vmap,
    }


def test_every_map_is_an_involution_and_not_the_identity(env):
    rng = np.random.default_rng(0)
    for name, m in _all_maps(env.model_info).items():
        x = rng.normal(size=(5, len(m.perm)))
        np.testing.assert_array_equal(m(m(x)), x, err_msg=name)
        np.testing.assert_array_equal(m.matrix() @ m.matrix(), np.eye(len(m.perm)), err_msg=name)
        assert not np.allclose(m(x), x), name
    assert [mirror.mirror_phase(mirror.mirror_phase(p, 88), 88) for p in range(88)] == list(range(88))


def test_action_map_by_joint_name():
    """Written from the joint names and axes, independently of the map's own tables."""
    a = np.arange(1.0, 13.0)
    out = mirror.action_map()(a)
    for i, name in enumerate(LEG_JOINTS):
        other = LEG_JOINTS.index(("L_" if name.startswith("R_") else "R_") + name[2:])
        sign = -1.0 if name.endswith(("_R", "_Y")) else 1.0  # roll (x) and yaw (z) axes reverse
        assert out[other] == sign * a[i], name


def test_model_is_mirror_symmetric(env):
    """Each right-leg body mirrors its left twin: mass, offset (y negated), inertia; joint ranges mirror."""
    m = env.mj_model
    for name in LEG_JOINTS[:6]:
        r, left = m.joint(name), m.joint("L" + name[1:])
        rb, lb = m.jnt_bodyid[r.id], m.jnt_bodyid[left.id]
        np.testing.assert_allclose(m.body_mass[rb], m.body_mass[lb], err_msg=name)
        np.testing.assert_allclose(m.body_pos[rb] * [1, -1, 1], m.body_pos[lb], atol=1e-9, err_msg=name)
        np.testing.assert_allclose(m.body_inertia[rb], m.body_inertia[lb], rtol=1e-9, err_msg=name)
        sign = -1.0 if name.endswith(("_R", "_Y")) else 1.0
        expect = np.sort(sign * m.jnt_range[r.id]) if sign < 0 else m.jnt_range[r.id]
        np.testing.assert_allclose(m.jnt_range[left.id], expect, err_msg=name)


def test_clock_half_a_period_on_swaps_the_feet():
    t = build_clock_tables(0.75, 0.35, 0.1, 0.025)
    shifted = [mirror.mirror_phase(p, t.period) for p in range(t.period)]
    np.testing.assert_allclose(t.force[shifted][:, ::-1], t.force, atol=1e-6)
    np.testing.assert_allclose(t.velocity[shifted][:, ::-1], t.velocity, atol=1e-6)


@pytest.mark.parametrize("mode", ["paper", "relative", "guided"])
def test_observation_of_the_mirrored_world_is_the_mirrored_observation(env, mode):
    """build_observation (NumPy) of a mirrored pose, velocity, phase and layout equals the map of the original."""
    info, rng = env.model_info, np.random.default_rng(1)
    qmap, vmap = mirror.coordinate_maps(info)
    qpos = info.init_qpos + rng.normal(scale=0.2, size=info.init_qpos.shape)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = rng.normal(size=18)
    sc = scenario_lib.Scenario(rng.normal(size=(4, 2)), rng.uniform(0.08, 0.2, 4), np.array([1, 1, 0, 1], bool),
                               rng.normal(size=2), rng.normal(size=2), np.float64(0.3))  # fmt: skip
    period, phase = 88, 13
    msc = mirror.mirror_scenario(sc)
    obs = observation.build_observation(mode, qpos, qvel, _clock(phase, period), sc, info.leg_qpos_adr,
                                        info.leg_qvel_adr, plan=shortest_path.plan(sc))  # fmt: skip
    mirrored = observation.build_observation(
        mode, qmap(qpos), vmap(qvel), _clock(mirror.mirror_phase(phase, period), period),
        msc, info.leg_qpos_adr, info.leg_qvel_adr, plan=shortest_path.plan(msc),
    )  # fmt: skip
    np.testing.assert_allclose(mirror.observation_map(mode, 4)(obs), mirrored, atol=1e-12)


def _clock(phase, period):
    from mjx_biped.clock import clock_observation

    return clock_observation(phase, period)


def test_env_is_equivariant_over_20_control_steps(env, jit_reset, jit_step):
    """mirror(step(s, a)) == step(mirror(s), mirror(a)) along 20 steps: observation, pose, reward, ends."""
    om = mirror.observation_map(env.config.obs_mode, env.model_info.num_obstacles)
    am = mirror.action_map()
    qmap, _ = mirror.coordinate_maps(env.model_info)
    flip = jax.jit(lambda s: mirror.mirror_state(env, s))
    s = jit_reset(jax.random.PRNGKey(1))
    m = flip(s)
    np.testing.assert_allclose(np.asarray(m.obs), np.asarray(om(s.obs, jnp)), atol=1e-6)
    actions = 0.5 * jax.random.uniform(jax.random.PRNGKey(2), (20, 12), minval=-1, maxval=1)
    for i in range(20):
        s, m = jit_step(s, actions[i]), jit_step(m, am(actions[i], jnp))
        where = f"control step {i + 1}"
        np.testing.assert_allclose(np.asarray(m.obs), np.asarray(om(s.obs, jnp)), atol=2e-4, err_msg=where)
        np.testing.assert_allclose(np.asarray(m.pipeline_state.qpos), np.asarray(qmap(s.pipeline_state.qpos, jnp)),
                                   atol=1e-5, err_msg=where)  # fmt: skip
        # float32 sums in another order: 1.1e-5 at step 20 on one 2-core CPU (the same at the commit before it)
        np.testing.assert_allclose(float(m.reward), float(s.reward), atol=5e-5, err_msg=where)
        assert float(m.done) == float(s.done), where
    # not trivially equal: the robot has moved, and the mirrored robot is elsewhere
    assert abs(float(s.pipeline_state.qpos[1])) > 1e-3
    assert not np.allclose(np.asarray(m.obs), np.asarray(s.obs), atol=1e-3)


def test_symmetry_loss_and_asymmetry_vanish_for_a_symmetric_policy_only():
    maps = symmetry.Maps("relative", 4, 12)
    rng = np.random.default_rng(2)
    obs = jnp.asarray(rng.normal(size=(64, len(maps.obs.perm))), jnp.float32)
    w = rng.normal(size=(len(maps.obs.perm), 24))
    # symmetrised linear policy: W_s = (W + M_o^T W M_p) / 2 satisfies mu(M_o o) = M_a mu(o)
    mo, mp = maps.obs.matrix(), mirror.policy_output_map().matrix()
    w_sym = jnp.asarray((w + mo.T @ w @ mp.T) / 2, jnp.float32)

    def apply(_, params, o):
        return o @ params

    for weights, symmetric in ((w_sym, True), (jnp.asarray(w, jnp.float32), False)):
        loss = float(symmetry.symmetry_loss(apply, None, weights, obs, maps))
        asym = float(symmetry.asymmetry(lambda o, p=weights: jnp.tanh(o @ p)[:, :12], obs, maps))
        assert (loss < 1e-9 and asym < 1e-6) if symmetric else (loss > 0.1 and asym > 0.05), (loss, asym)
        # the statistic against an independent NumPy evaluation
        o, p = np.asarray(obs, np.float64), np.asarray(weights, np.float64)
        expect = np.mean(np.abs(np.tanh(o @ mo.T @ p)[:, :12] - np.tanh(o @ p)[:, :12] @ maps.act.matrix().T))
        np.testing.assert_allclose(asym, expect, rtol=1e-4, atol=1e-6)


def test_mirrored_samples_are_exact_for_a_symmetric_policy_and_mirror_back():
    """augment: twice the sequences; the mirrored half's reference log-probabilities are what a symmetric
    behaviour policy gives its mirrored actions (ratio 1), and mirroring twice gives the batch back."""
    from brax.training import distribution
    from brax.training.types import Transition

    maps = symmetry.Maps("relative", 4, 12)
    rng = np.random.default_rng(3)
    n_obs = len(maps.obs.perm)
    mo, mp = maps.obs.matrix(), maps.out.matrix()
    w = rng.normal(scale=0.3, size=(n_obs, 24))
    w_sym = jnp.asarray((w + mo @ w @ mp.T) / 2, jnp.float32)
    dist = distribution.NormalTanhDistribution(12)
    obs = jnp.asarray(rng.normal(size=(6, 5, n_obs)), jnp.float32)  # (sequences, time, obs)
    logits = obs @ w_sym
    raw = dist.sample_no_postprocessing(logits, jax.random.PRNGKey(0))
    pe = {"raw_action": raw, "log_prob": dist.log_prob(logits, raw), "distribution_params": logits}
    extras = {"policy_extras": pe, "state_extras": {"truncation": jnp.zeros((6, 5))}}
    data = Transition(observation=obs, action=jnp.tanh(raw), reward=jnp.ones((6, 5)), discount=jnp.ones((6, 5)),
                      next_observation=obs + 1.0, extras=extras)  # fmt: skip
    both = symmetry.augment(data, maps)
    assert both.observation.shape == (12, 5, n_obs) and both.reward.shape == (12, 5)
    m = jax.tree.map(lambda x: x[6:], both)
    np.testing.assert_allclose(m.observation, maps.obs(obs, jnp))
    np.testing.assert_allclose(m.next_observation, maps.obs(obs + 1.0, jnp))
    target = dist.log_prob(m.observation @ w_sym, m.extras["policy_extras"]["raw_action"])
    np.testing.assert_allclose(target, m.extras["policy_extras"]["log_prob"], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(m.observation @ w_sym, m.extras["policy_extras"]["distribution_params"], atol=1e-5)
    back = symmetry.mirrored_transitions(m, maps)
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(data)):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_the_shared_forward_symmetry_loss_equals_three_separate_passes_in_value_and_gradient(paper_cfg):
    """with_symmetry_loss hands Brax's PPO loss the logits of one joint pass over the batch and its mirror; the
    loss and its gradient must be those of Brax's loss plus symmetry_loss, each applying the policy itself."""
    import functools

    from brax.training.agents.ppo import losses as ppo_losses
    from brax.training.types import Transition

    from mjx_biped.ppo_iteration import init_train_state, make_networks, make_optimizer

    cfg = paper_cfg
    maps = symmetry.Maps(cfg.env.obs_mode, 4, 12)
    n_obs, batch, steps = len(maps.obs.perm), 6, 5
    nets = make_networks(cfg, n_obs, 12)
    ts = init_train_state(cfg, nets, n_obs, make_optimizer(cfg), jax.random.PRNGKey(0))
    params, normalizer = ts.params, ts.normalizer
    r = np.random.default_rng(3)
    f = lambda *shape: jnp.asarray(r.normal(size=shape), jnp.float32)  # noqa: E731
    data = Transition(observation=f(batch, steps, n_obs), action=f(batch, steps, 12), reward=f(batch, steps),
                      discount=jnp.ones((batch, steps)), next_observation=f(batch, steps, n_obs),
                      extras={"state_extras": {"truncation": jnp.zeros((batch, steps))},
                              "policy_extras": {"raw_action": f(batch, steps, 12), "log_prob": f(batch, steps),
                                                "distribution_params": f(batch, steps, 24)}})  # fmt: skip
    brax_loss = functools.partial(ppo_losses.compute_ppo_loss, entropy_cost=0.01, discounting=0.99,
                                  reward_scaling=1.0, gae_lambda=0.95, clipping_epsilon=0.2)  # fmt: skip

    def separate(p):
        total, _ = brax_loss(p, normalizer, data, jax.random.PRNGKey(1), ppo_network=nets)
        return total + 0.7 * symmetry.symmetry_loss(nets.policy_network.apply, normalizer, p.policy,
                                                    data.observation, maps)  # fmt: skip

    shared = symmetry.with_symmetry_loss(brax_loss, nets, maps, 0.7)
    (got, metrics), grads = jax.value_and_grad(lambda p: shared(p, normalizer, data, jax.random.PRNGKey(1)),
                                               has_aux=True)(params)  # fmt: skip
    want, want_grads = jax.value_and_grad(separate)(params)
    assert float(metrics["symmetry_loss"]) > 1e-4  # an asymmetric policy: the term is there
    np.testing.assert_allclose(float(got), float(want), rtol=1e-5)
    for g, w in zip(jax.tree.leaves(grads), jax.tree.leaves(want_grads)):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-4, atol=1e-6)
