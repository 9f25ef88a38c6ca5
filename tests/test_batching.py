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


def test_cpu_backend_is_limited():
    assert default_max_batch() == (CPU_MAX_BATCH if jax.default_backend() == "cpu" else None)
