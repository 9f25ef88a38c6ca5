"""vmap in bounded chunks: the batch size the XLA CPU backend can step without deadlocking.

On the CPU, jaxlib's batched LAPACK kernels (the Cholesky factorisations inside
``mjx.step``) split a large batch into tasks on XLA's intra-op thread pool and
block a pool thread until they finish. When as many such kernels run at once
as the pool has threads (2 on a 2-core machine), every thread waits and none
is left to run the tasks: the program hangs with all threads idle (seen here
at batches of 100-256; gdb: two ``tf_XLAEigen`` threads in
``jax::ParallelBatchMap`` -> ``BlockingCounter::Wait``). Below the size at
which the kernel splits its batch there is nothing to wait for, so on the CPU
``vmap_chunked`` steps a large batch as a ``lax.map`` over chunks of at most
``CPU_MAX_BATCH``. On GPUs it is plain ``jax.vmap``.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

CPU_MAX_BATCH = 32  # no hang seen at <= 64 in any CPU run here; half of it for margin


def default_max_batch() -> int | None:
    """``CPU_MAX_BATCH`` on the CPU backend, None (no limit) elsewhere."""
    return CPU_MAX_BATCH if jax.default_backend() == "cpu" else None


def vmap_chunked(fn: Callable, max_batch: int | None = None) -> Callable:
    """``jax.vmap(fn)`` over the leading axis, run as sequential chunks of at most ``max_batch``.

    ``max_batch=None`` picks ``default_max_batch()`` when the function is traced; 0 never chunks.
    A batch that is not a multiple of the chunk is padded with copies of its
    last element, whose results are dropped. Results equal ``jax.vmap(fn)``'s.
    """
    batched = jax.vmap(fn)

    def run(*args):
        limit = default_max_batch() if max_batch is None else max_batch
        batch = jax.tree.leaves(args)[0].shape[0]
        if not limit or batch <= limit:
            return batched(*args)
        chunks = -(-batch // limit)
        pad = chunks * limit - batch

        def split(x):
            x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]) if pad else x
            return x.reshape((chunks, limit) + x.shape[1:])

        out = jax.lax.map(lambda a: batched(*a), jax.tree.map(split, args))
        return jax.tree.map(lambda x: x.reshape((chunks * limit,) + x.shape[2:])[:batch], out)

    return run
