"""impl=c: the env stepped by C MuJoCo (mjx_biped.host_sim behind physics.HostData).

It must step the model as a plain ``mj_step`` loop does (the reads included), stay with MJX's jax impl
within float32 and solver drift, step a batch as its envs one by one (each with its own model where the
world is perturbed), and be one piece with the plain-MuJoCo rollout."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT

pytestmark = pytest.mark.timeout(600)

STEPS = 25  # control steps compared: 0.625 s, a stride and a half


def _actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (n, 12)).astype(np.float32)


@pytest.fixture(scope="module")
def c_env(paper_cfg):
    from mjx_biped.env import BipedEnv

    return BipedEnv(dataclasses.replace(paper_cfg.env, sim=dataclasses.replace(paper_cfg.env.sim, impl="c",
                                                                               threads=2)))  # fmt: skip


def _fixed(env):
    """The paper layout itself, facing the destination: the start these tolerances were measured from (the
    paper config's jittered and turned starts drift one float32 joint velocity 4e-4 rad/s off over the steps)."""
    from mjx_biped.scenario import paper_scenario

    return paper_scenario(env.config.scenario)


@pytest.fixture(scope="module")
def c_rollout(c_env):
    """``STEPS`` control steps of the paper env from one reset: (first state, actions, qpos, qvel, reads)."""
    import jax

    def body(s, a):
        s = c_env.step(s, a)
        return s, (s.pipeline_state.qpos, s.pipeline_state.qvel, s.pipeline_state.reads)

    s0 = jax.jit(c_env.reset)(jax.random.PRNGKey(0), _fixed(c_env))
    acts = _actions(STEPS)
    _, out = jax.jit(lambda s, a: jax.lax.scan(body, s, a))(s0, acts)
    return s0, acts, *jax.tree.map(np.asarray, out)


def test_impl_c_steps_the_model_as_an_mj_step_loop(c_env, c_rollout):
    """The same model, state and controls in a plain MjData: the same states (float32 rounding; the solver's
    warm start is estimated between control steps) and the same reads as MuJoCo's own fields."""
    import mujoco

    from mjx_biped import episode, readout

    s0, acts, qpos, qvel, reads = c_rollout
    m, info = c_env.mj_model, c_env.model_info
    d = mujoco.MjData(m)
    d.qpos[:], d.mocap_pos[:] = np.asarray(s0.pipeline_state.qpos), np.asarray(s0.pipeline_state.mocap_pos)
    prev = np.zeros(12)
    for t, a in enumerate(acts.astype(np.float64)):
        d.ctrl[:] = episode.control_target(a, prev, info.default_pose, c_env.config.sim)
        prev = a
        for _ in range(c_env.substeps):
            mujoco.mj_step(m, d)
        np.testing.assert_allclose(qpos[t], d.qpos, atol=2e-5)
        np.testing.assert_allclose(qvel[t], d.qvel, atol=2e-4)
        want = readout.of_data(d, info)  # MuJoCo's fields, not its sensors
        for k, got in zip(readout.Readout._fields, reads):
            np.testing.assert_allclose(got[t], getattr(want, k), rtol=1e-4, atol=2e-4, err_msg=k)
    assert np.abs(np.diff(qpos[:, 7:], axis=0)).max() > 1e-3  # the joints did move


def test_impl_c_and_mjx_keep_the_base_and_joints_together(env, jit_reset, jit_step, c_rollout):
    """MJX (float32, its own solver and contacts) and C MuJoCo (float64) from the same state and actions:
    what we see over 25 steps of random actions is ~5 mm and ~0.02 rad apart at most."""
    s0, acts, qpos_c, _, _ = c_rollout
    assert env.impl == "jax"
    s = __import__("jax").jit(env.reset)(__import__("jax").random.PRNGKey(0), _fixed(env))
    np.testing.assert_array_equal(np.asarray(s.pipeline_state.qpos), np.asarray(s0.pipeline_state.qpos))
    base, joints = [], []
    for t, a in enumerate(acts):
        s = jit_step(s, a)
        q = np.asarray(s.pipeline_state.qpos)
        base.append(np.abs(q[0:3] - qpos_c[t, 0:3]).max())
        joints.append(np.abs(q[7:] - qpos_c[t, 7:]).max())
    assert max(base) < 0.02 and max(joints) < 0.08, (max(base), max(joints))


def test_a_batch_steps_as_its_envs_one_by_one_each_in_its_own_world(paper_cfg):
    """One host call for a vmapped batch, with per-env masses, gains and friction: each env as if alone."""
    import jax
    import jax.numpy as jnp

    from mjx_biped.config import perturbed_env
    from mjx_biped.env import BipedEnv

    cfg = perturbed_env(paper_cfg.env, ["mass_scale=[0.8,1.2]", "kp_scale=[0.8,1.2]", "friction=[0.5,1.5]"])
    env = BipedEnv(dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, impl="c", threads=2)))
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    acts = jnp.asarray(_actions(3, seed=1))
    batch = jax.jit(jax.vmap(env.step))(jax.jit(jax.vmap(env.reset))(keys), acts)
    one = jax.jit(env.step)
    masses = []
    for i in range(3):
        s = env.reset(keys[i])
        masses.append(float(s.perturb.mass_scale[env.model_info.pelvis_body]))
        alone = one(s, acts[i])
        np.testing.assert_allclose(np.asarray(batch.pipeline_state.qpos[i]), np.asarray(alone.pipeline_state.qpos),
                                   atol=1e-6)  # fmt: skip
    assert len(set(masses)) == 3  # three worlds, not one
    # the nominal model stepped the same start elsewhere: the perturbation reached the physics
    nominal = BipedEnv(dataclasses.replace(paper_cfg.env, sim=dataclasses.replace(paper_cfg.env.sim, impl="c")))
    s = nominal.reset(keys[0]).replace(pipeline_state=env.reset(keys[0]).pipeline_state)
    moved = np.asarray(jax.jit(nominal.step)(s, acts[0]).pipeline_state.qpos)
    assert np.abs(moved - np.asarray(batch.pipeline_state.qpos[0])).max() > 1e-5


def test_the_rollout_runner_is_impl_c_one_env_wide(c_env, c_rollout):
    """The plain-MuJoCo rollout steps the same model with the same stepper and reads: its states equal
    training's impl=c from the same start (float32 rounding of the env's state aside)."""
    from mjx_biped.rollout import MujocoRunner

    s0, acts, qpos, _, reads = c_rollout
    runner = MujocoRunner(c_env.config, policy=None)
    m, mc = runner.model, c_env.mj_model
    assert (m.nsensordata, m.opt.disableflags, m.opt.timestep) == (mc.nsensordata, mc.opt.disableflags, mc.opt.timestep)
    for name in ("body_mass", "actuator_gainprm", "actuator_biasprm", "geom_contype", "geom_size", "sensor_adr",
                 "dof_damping", "jnt_range"):  # fmt: skip
        np.testing.assert_array_equal(getattr(m, name), getattr(mc, name), err_msg=name)
    d = runner.data
    d.qpos[:], d.mocap_pos[:] = np.asarray(s0.pipeline_state.qpos), np.asarray(s0.pipeline_state.mocap_pos)
    prev = np.zeros(12)
    for t, a in enumerate(acts.astype(np.float64)):
        runner.apply(a, prev)
        prev = a
        np.testing.assert_allclose(d.qpos, qpos[t], atol=2e-5)
        np.testing.assert_allclose(runner.reads.foot_pos, reads.foot_pos[t], atol=2e-5)


def test_impl_c_options_it_cannot_honour_are_refused_in_one_line():
    from mjx_biped.config import ConfigError, load_config

    for bad, field in (("env.sim.graph_mode=warp_staged", "env.sim.graph_mode"), ("env.sim.njmax=64", "env.sim.njmax"),
                       ("env.sim.threads=-1", "env.sim.threads")):  # fmt: skip
        with pytest.raises(ConfigError) as e:
            load_config("paper", ["env.sim.impl=c", bad])
        assert e.value.field == field and "\n" not in str(e.value)


def test_auto_takes_c_on_a_cpu_and_says_why(c_env):
    from mjx_biped.config import load_config
    from mjx_biped.physics import impl_reason, resolve_impl

    sim = load_config("paper").env.sim
    assert sim.impl == "auto" and resolve_impl(sim) == "c"
    assert "C MuJoCo" in impl_reason(sim, "c") and "faster" in impl_reason(sim, "c")
    assert c_env.simulator == "C MuJoCo on 2 threads (impl=c: as configured)"


@pytest.mark.timeout(900)
def test_a_policys_episodes_end_alike_in_impl_c_and_mjx():
    """A shipped policy on the same 12 unseen layouts and keys, batched in the training env: C MuJoCo's and
    MJX's outcome rates agree within evaluate's noise (z <= 3)."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import episode
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.env import BipedEnv
    from mjx_biped.evaluate import agreement
    from mjx_biped.mjx_rollout import run_episodes
    from mjx_biped.numpy_policy import NumpyPolicy

    policy = NumpyPolicy(ROOT / "assets" / "policies" / "random_relative_wide_324M.npz")
    cfg = policy.config().env
    rng = np.random.default_rng(11)
    layouts = [scenario_lib.sample_random_numpy(rng, cfg.scenario) for _ in range(12)]
    scs = jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *layouts)
    keys = jax.random.split(jax.random.PRNGKey(5), len(layouts))
    rates = {}
    for impl in ("c", "jax"):
        env = BipedEnv(dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, impl=impl)), max_worlds=12)
        stats = jax.jit(lambda k, s, env=env: run_episodes(env, lambda o: policy.forward(o, jnp, jnp.float32), k, s))
        rates[impl] = episode.summarize(jax.device_get(stats(keys, scs)))
    c, m = rates["c"], rates["jax"]
    assert c["episodes"] == m["episodes"] == 12
    z, verdict = agreement(c["success_rate"], 12, m["success_rate"], 12)
    assert verdict == "agree within noise", (c, m)
    assert c["success_rate"] >= 0.75  # it walks there in C MuJoCo, as its evaluation says (95 % of 200)


def test_the_trainer_says_once_what_c_mujoco_warned(capsys):
    """C MuJoCo's warnings (a diverging env) are counted, not printed per step: the trainer notes each kind once."""
    from mjx_biped.config import load_config
    from mjx_biped.training import Trainer

    trainer = Trainer(load_config("smoke", ["env.sim.impl=c"]), None)
    host = trainer.env.physics.host
    host.warnings.update(
        {
            "Nan, Inf or huge value in QACC at DOF 0. The simulation is unstable. Time = 0.0050.": 2,
            "Nan, Inf or huge value in QACC at DOF 3. The simulation is unstable. Time = 1.2500.": 1,
        }
    )
    warned = set()
    trainer._note_host_warnings(warned)
    trainer._note_host_warnings(warned)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "C MuJoCo warned" in ln]
    assert lines == ["note: C MuJoCo warned 'Nan, Inf or huge value in QACC. The simulation is unstable.' (3 so far): "
                     "a diverging env, whose episode ends as a fall (cause diverged)"]  # fmt: skip
