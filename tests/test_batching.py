"""vmap_chunked: same results as vmap, chunk sizes that divide the batch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_biped.batching import CPU_MAX_BATCH, chunk_size, default_max_batch, vmap_chunked

CASES = [(8, None, 8), (8, 16, 8), (100, 32, 25), (128, 32, 32), (97, 32, 1)]


@pytest.mark.parametrize(("batch", "limit", "want"), CASES)
def test_chunk_size_divides_the_batch(batch, limit, want):
    assert chunk_size(batch, limit) == want


def test_chunked_equals_vmap_on_pytrees():
    def fn(x, tree):
        # a batched Cholesky, the kernel that motivates the chunking
        m = x[:, None] * x[None, :] + 3.0 * jnp.eye(3)
        return {"chol": jnp.linalg.cholesky(m), "s": tree["a"] * x.sum()}

    xs = jax.random.normal(jax.random.PRNGKey(0), (12, 3))
    tree = {"a": jnp.arange(12.0)}
    want = jax.vmap(fn)(xs, tree)
    got = jax.jit(vmap_chunked(fn, max_batch=4))(xs, tree)
    for k in want:
        np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=1e-6, atol=1e-6)


def test_cpu_backend_is_limited():
    assert default_max_batch() == (CPU_MAX_BATCH if jax.default_backend() == "cpu" else None)
