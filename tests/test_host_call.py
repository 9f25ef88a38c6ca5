"""mjx_biped.host_call: a NumPy function as a named XLA FFI target, and impl=c's step program cached by it."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_biped import host_call

pytestmark = pytest.mark.timeout(300)


def _affine(inputs, outputs):
    x, k, on = inputs
    outputs[0][...] = np.where(on, x * k[..., None], -1.0)
    outputs[1][...] = k.sum(axis=-1, keepdims=True) if k.ndim else k


def test_a_target_reads_and_writes_every_buffer_batched_or_not():
    name = host_call.target("mjx_biped_test_affine", _affine)
    assert host_call.target(name, None) == name  # a second registration keeps the first function

    def one(x, k, on):
        return host_call.call(name, (jax.ShapeDtypeStruct(x.shape, jnp.float32),
                                     jax.ShapeDtypeStruct(k.shape if k.ndim else (), jnp.int32)), x, k, on)  # fmt: skip

    x = jnp.arange(12, dtype=jnp.float32).reshape(4, 3)
    k = jnp.array([1, 2, 3, 4], jnp.int32)
    on = jnp.array([[True, False, True]] * 4)
    y, _ = jax.jit(jax.vmap(one))(x, k, on)  # the target sees the batch of 4 in one call
    np.testing.assert_array_equal(np.asarray(y), np.where(np.asarray(on), np.asarray(x) * np.arange(1, 5)[:, None], -1))
    y1, s1 = jax.jit(one)(x[1], k[1], on[1])
    np.testing.assert_array_equal(np.asarray(y1), np.asarray(y[1]))
    assert int(s1) == 2


def test_an_error_in_the_target_reaches_the_caller_with_its_message():
    def fails(inputs, outputs):
        raise ValueError(f"bad input of shape {inputs[0].shape}")

    name = host_call.target("mjx_biped_test_fails", fails)
    f = jax.jit(lambda x: host_call.call(name, (jax.ShapeDtypeStruct(x.shape, x.dtype),), x)[0])
    with pytest.raises(Exception, match=r"ValueError: bad input of shape \(5,\)"):
        jax.block_until_ready(f(jnp.zeros(5)))


STEP = textwrap.dedent("""
    import jax, jax.numpy as jnp, numpy as np
    from jax._src import monitoring
    hits = []
    monitoring.register_event_listener(lambda event, **kw: hits.append(event))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    from mjx_biped.config import load_config
    from mjx_biped.env import BipedEnv
    env = BipedEnv(load_config("smoke", ["env.sim.impl=c", "env.sim.threads=1"]).env)
    def rollout(key):
        s = jax.vmap(env.reset)(jax.random.split(key, 3))
        s = jax.vmap(env.step)(s, jnp.zeros((3, env.action_size)))
        return s.pipeline_state.qpos
    print(np.asarray(jax.jit(rollout)(jax.random.PRNGKey(0))).sum())
    print(hits.count("/jax/compilation_cache/cache_hits"))
""")


def test_an_impl_c_program_is_kept_in_the_persistent_cache_and_loaded_by_the_next_process(tmp_path):
    """The point of the FFI target: pure_callback's programs are never cached, so each start compiled again."""
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "cache"), "JAX_PLATFORMS": "cpu"}

    def run():
        r = subprocess.run([sys.executable, "-c", STEP], capture_output=True, text=True, env=env, timeout=250)
        assert r.returncode == 0, r.stderr[-3000:]
        total, hits = r.stdout.split()
        return float(total), int(hits)

    first, hits_first = run()
    assert any(p.name.startswith("jit_rollout") for p in (tmp_path / "cache").iterdir())
    second, hits_second = run()
    assert second == first and hits_second > hits_first
