"""MJX's Warp backend through the env: the same episode as impl=jax, resets, overflow reports.

Warp runs on a CUDA GPU; these tests run there (``bash scripts/gpu_session.sh check``) and are
skipped elsewhere, unless ``MJX_BIPED_WARP_ON_CPU=1`` lets Warp's (slow) CPU kernels stand in.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytestmark = pytest.mark.timeout(900)


def _warp_usable() -> tuple[bool, str]:
    if os.environ.get("JAX_PLATFORMS") == "cpu" and os.environ.get("MJX_BIPED_WARP_ON_CPU") != "1":
        return False, "warp needs a CUDA GPU (or MJX_BIPED_WARP_ON_CPU=1 with warp-lang installed)"
    from mjx_biped.physics import warp_status

    return warp_status()


_ok, _why = _warp_usable()
requires_warp = pytest.mark.skipif(not _ok, reason=f"impl=warp unavailable: {_why}")


@pytest.fixture(scope="module")
def envs():
    from mjx_biped import load_config
    from mjx_biped.env import BipedEnv

    stiff = [("env.sim.kp", [5000, 5000, 5000, 6000, 3000, 3000]), ("env.sim.kd", [30, 30, 30, 50, 20, 20])]
    out = {}
    for impl in ("jax", "warp"):
        out[impl] = BipedEnv(load_config("paper", [*stiff, ("env.sim.impl", impl)]), max_worlds=8)
    return out


@requires_warp
def test_auto_takes_warp_where_it_can_run():
    import jax

    from mjx_biped import load_config
    from mjx_biped.physics import resolve_impl, warp_can_step

    # auto: warp on a GPU; on the CPU (Warp's CPU kernels allowed for these tests) it stays on jax
    want = "warp" if jax.default_backend() == "gpu" else "jax"
    assert resolve_impl(load_config("paper").env.sim) == want
    assert resolve_impl(load_config("paper", ["env.sim.impl=warp"]).env.sim) == "warp"
    # a model warp cannot step (obstacles resized per env) stays on jax under auto: the env's own rule decides
    contacts = load_config("paper", ["env.termination.detection=contacts"]).env
    assert not warp_can_step(contacts) and warp_can_step(load_config("paper").env)
    assert resolve_impl(contacts.sim, warp_ok=warp_can_step(contacts)) == "jax"


@requires_warp
def test_warp_and_jax_step_the_same_episode(envs):
    """Same start, same actions for 1 s: base and joints agree, and so does the observation."""
    import jax
    import jax.numpy as jnp

    t = np.arange(40) * 0.025
    actions = jnp.asarray(0.2 * np.sin(2 * np.pi * 0.8 * t[:, None] + np.linspace(0, np.pi, 12)[None, :]), jnp.float32)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    out = {}
    for impl, env in envs.items():

        def roll(keys, env=env):
            s = jax.vmap(env.reset)(keys)

            def body(s, a):
                s = jax.vmap(env.step)(s, jnp.broadcast_to(a, (keys.shape[0], 12)))
                return s, (s.pipeline_state.qpos, s.obs, s.done)

            return jax.lax.scan(body, s, actions)[1]

        out[impl] = jax.device_get(jax.jit(roll)(keys))
    (qj, oj, dj), (qw, ow, dw) = out["jax"], out["warp"]
    assert np.all(qj[..., 2] > 0.7) and np.all(dj == 0) and np.all(dw == 0)
    assert np.abs(qj[..., 0:3] - qw[..., 0:3]).max() < 0.03
    assert np.abs(qj[..., 7:] - qw[..., 7:]).max() < 0.05
    # attitude and joint angles (angular rates are noisier in the first transient of the stiff servos)
    angles = np.r_[0:2, 5:17]
    np.testing.assert_allclose(oj[..., angles], ow[..., angles], atol=0.05)


@requires_warp
def test_warp_steps_perturbed_envs_as_jax_does():
    """Each env its own friction, masses, gains, damping, delay and pushes (per-world model fields under
    Warp): 4 envs for 1 s agree with impl=jax, and differ from each other (the draws reached the physics)."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import load_config
    from mjx_biped.env import BipedEnv

    stiff = [("env.sim.kp", [5000, 5000, 5000, 6000, 3000, 3000]), ("env.sim.kd", [30, 30, 30, 50, 20, 20])]
    perturbed = [("env.perturb.friction", [0.5, 1.2]), ("env.perturb.mass_scale", [0.9, 1.1]),
                 ("env.perturb.kp_scale", [0.8, 1.2]), ("env.perturb.damping_scale", [0.5, 2.0]),
                 ("env.perturb.action_delay", [0, 1]), ("env.perturb.push_impulse", [20, 20]),
                 ("env.perturb.push_interval_s", [0.5, 0.5])]  # fmt: skip
    t = np.arange(40) * 0.025
    actions = jnp.asarray(0.2 * np.sin(2 * np.pi * 0.8 * t[:, None] + np.linspace(0, np.pi, 12)[None, :]), jnp.float32)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    out = {}
    for impl in ("jax", "warp"):
        env = BipedEnv(load_config("paper", [*stiff, *perturbed, ("env.sim.impl", impl)]), max_worlds=8)

        def roll(keys, env=env):
            s = jax.vmap(env.reset)(keys)

            def body(s, a):
                s = jax.vmap(env.step)(s, jnp.broadcast_to(a, (keys.shape[0], 12)))
                return s, s.pipeline_state.qpos

            return jax.lax.scan(body, s, actions)[1]

        out[impl] = np.asarray(jax.device_get(jax.jit(roll)(keys)))
    qj, qw = out["jax"], out["warp"]
    assert np.all(qj[..., 2] > 0.7)
    assert np.abs(qj[..., 0:3] - qw[..., 0:3]).max() < 0.03
    assert np.abs(qj[..., 7:] - qw[..., 7:]).max() < 0.05
    spread = np.abs(qw[:, -1, 0:2] - qw[:1, -1, 0:2]).max()
    assert spread > 3 * np.abs(qj[..., 0:3] - qw[..., 0:3]).max(), spread


@requires_warp
def test_warp_auto_reset_replaces_finished_envs_only(envs):
    import jax
    import jax.numpy as jnp

    from mjx_biped.brax_adapter import TrainingWrapper

    env = envs["warp"]
    w = TrainingWrapper(env)
    s = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(1), 4))
    n = env.config.episode_length
    s = s.replace(step_count=jnp.array([n - 1, 0, n - 1, 0], jnp.int32))
    out = jax.jit(w.step)(s, jnp.zeros((4, 12)))
    np.testing.assert_array_equal(np.asarray(out.done), [1, 0, 1, 0])
    np.testing.assert_array_equal(np.asarray(out.step_count), [0, 1, 0, 1])
    q0 = np.asarray(s.pipeline_state.qpos)
    q1 = np.asarray(out.pipeline_state.qpos)
    # the finished envs start over at their start pose, the others moved on by one step
    np.testing.assert_allclose(q1[[0, 2], 0:2], 0.0, atol=1e-6)
    assert np.abs(q1[[1, 3]] - q0[[1, 3]]).max() > 0


@requires_warp
def test_warp_buffer_overflow_is_reported():
    """One contact slot per env cannot hold two feet on the floor: the env says so, every step."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import load_config
    from mjx_biped.env import BipedEnv

    flags = {}
    for naconmax in (1, 0):  # 0: sized from the model
        env = BipedEnv(load_config("paper", ["env.sim.impl=warp", f"env.sim.naconmax={naconmax}"]), max_worlds=4)
        s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 4))
        out = jax.jit(jax.vmap(env.step))(s, jnp.zeros((4, 12)))
        flags[naconmax] = np.asarray(out.metrics["buffer_overflow"])
    assert np.all(flags[1] == 1.0) and np.all(flags[0] == 0.0)
