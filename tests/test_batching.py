"""vmap_chunked: the same results as jax.vmap, whatever the batch and chunk sizes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_biped.batching import CPU_MAX_BATCH, default_max_batch, vmap_chunked


def _fn(x, tree):
    # a batched Cholesky, the kernel that motivates the chunking
    m = x[:, None] * x[None, :] + 3.0 * jnp.eye(3)
    return {"chol": jnp.linalg.cholesky(m), "s": tree["a"] * x.sum()}


@pytest.mark.parametrize(("batch", "limit"), [(12, 4), (13, 4), (3, 4), (7, 1)])
def test_chunked_equals_vmap_on_pytrees(batch, limit):
    xs = jax.random.normal(jax.random.PRNGKey(batch), (batch, 3))
    tree = {"a": jnp.arange(float(batch))}
    want = jax.vmap(_fn)(xs, tree)
    got = jax.jit(vmap_chunked(_fn, max_batch=limit))(xs, tree)
    for k in want:
        assert got[k].shape == want[k].shape
        np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=1e-6, atol=1e-6)


def test_large_cpu_batches_run_as_a_loop_over_chunks():
    """On the CPU a batch above CPU_MAX_BATCH becomes a loop over chunks (what avoids the LAPACK hang)."""
    assert jax.default_backend() == "cpu" and default_max_batch() == CPU_MAX_BATCH
    big = jnp.zeros((CPU_MAX_BATCH * 3 + 1, 3))
    tree = {"a": jnp.zeros(big.shape[0])}
    text = str(jax.make_jaxpr(vmap_chunked(_fn))(big, tree))
    small = str(jax.make_jaxpr(vmap_chunked(_fn))(big[:CPU_MAX_BATCH], {"a": tree["a"][:CPU_MAX_BATCH]}))
    assert "scan" in text and "scan" not in small
    assert "scan" not in str(jax.make_jaxpr(vmap_chunked(_fn, max_batch=0))(big, tree))  # 0: never chunked
