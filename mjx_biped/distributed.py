"""Training over several processes (one per host, each driving all its local devices) on JAX's own runtime.

``train.py --coordinator HOST:PORT --num-processes N --process-id I`` starts process ``I`` of a job of
``N``. The trainer's mesh then holds every process's devices: the envs are split over all of them, the
training state is replicated, and the one compiled PPO step averages gradients (and the observation
statistics) over every device of every process, as it does over the local devices of one process.

What this module adds to ``jax.distributed``:

- :func:`initialize`: the CPU's collectives (gloo) switched on, and a job that has not come together
  within ``timeout_s`` (no coordinator, a peer missing) ended in one line, not a C++ abort trace;
  :class:`Watchdog` does the same for a training call that waits on a dead peer, :func:`leave` lets the
  processes end together;
- :func:`put` and :func:`fetch`: host values into global arrays and back. ``jax.device_put`` of a host
  value onto a sharding over every process checks that each process passed the same value, and that
  check fails on float64 leaves (it compares the float32 it gathered with the float64 it was given);
  :func:`put` builds each process's own shards instead, :func:`fetch` reads a replicated array from
  this process's first shard (``jax.device_get`` refuses arrays with shards on other hosts);
- :func:`share` and :func:`from_writer`: process 0's text, or training state, to every process, so that
  the others neither read the run directory nor need one (the writer is process 0: it alone locks the
  run directory, logs, checkpoints and exports).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

# JAX is imported by the functions that use it: train.py checks its flags and locks a plain run before it
DEFAULT_TIMEOUT_S = 120  # a coordinator or a peer silent this long ends the process


class DistributedError(RuntimeError):
    """A multi-process job that cannot start or go on (one line: which process, which coordinator, why)."""


def check_args(coordinator: str | None, num_processes: int | None, process_id: int | None) -> None:
    """Nothing for a single-process run or a whole multi-process triple; else DistributedError naming the flag."""
    given = [x is not None for x in (coordinator, num_processes, process_id)]
    if not any(given):
        return
    if not all(given):
        raise DistributedError("--coordinator, --num-processes and --process-id go together")
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit():
        raise DistributedError(f"--coordinator is HOST:PORT (the address of process 0), got {coordinator!r}")
    if num_processes < 1 or not 0 <= process_id < num_processes:
        raise DistributedError(f"--process-id must be in [0, {num_processes}) and --num-processes >= 1, got "
                               f"{process_id} of {num_processes}")  # fmt: skip


def initialize(coordinator: str, num_processes: int, process_id: int, timeout_s: int = DEFAULT_TIMEOUT_S) -> None:
    """Join the job (process 0 also serves as its coordinator), or end this process with one line when the job
    has not come together within ``timeout_s`` (XLA's runtime would abort it with a C++ trace instead)."""
    import jax

    check_args(coordinator, num_processes, process_id)
    # CPU devices have no collectives across processes unless one is named (GPUs use NCCL; this leaves them be)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    who = f"process {process_id} of {num_processes}"
    with Watchdog(timeout_s, f"{who} could not join the job at the coordinator {coordinator} within {timeout_s} s "
                             "(is process 0 started, every process given the same --num-processes, and the port "
                             "open to this host?)", code=2):  # fmt: skip
        # XLA's own limits later than ours; its heartbeat (a peer gone quiet) later than any training call's
        jax.distributed.initialize(coordinator, num_processes=num_processes, process_id=process_id,
                                   initialization_timeout=timeout_s + 60,
                                   heartbeat_timeout_seconds=HEARTBEAT_S)  # fmt: skip
    global _JOB, _TIMEOUT_S
    _JOB, _TIMEOUT_S = f"{who}, coordinator {coordinator}", timeout_s


_JOB = ""  # this process's place in its job, for the error lines
_TIMEOUT_S = DEFAULT_TIMEOUT_S
HEARTBEAT_S = 3600  # XLA's peer check: the trainer's own watch on each call (Watchdog) ends a stuck job first


class Watchdog:
    """``with Watchdog(seconds, message):`` ends the process (exit ``code``) with ``error: message`` on stderr
    when the block has not finished in time: a collective whose peer died waits for ever (NCCL), and XLA's
    runtime would end it later with a C++ abort trace. ``seconds`` None: no watch."""

    def __init__(self, seconds: float | None, message: str, code: int = 3):
        self.seconds, self.message, self.code, self._timer = seconds, message, code, None

    def _fire(self) -> None:
        import os
        import sys

        print(f"error: {self.message}", file=sys.stderr, flush=True)
        os._exit(self.code)

    def __enter__(self):
        import threading

        if self.seconds is not None:
            self._timer = threading.Timer(self.seconds, self._fire)
            self._timer.daemon = True
            self._timer.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._timer is not None:
            self._timer.cancel()


def call_limit(longest_s: float | None) -> float | None:
    """How long one training call may take before the job counts as broken: 10 x the longest so far, at least
    the join timeout (the first call, which compiles: 10 x the join timeout); None on a plain run."""
    import jax

    if jax.process_count() == 1:
        return None
    return 10.0 * max(longest_s or _TIMEOUT_S, _TIMEOUT_S / 10.0)


def lost(what: str) -> str:
    """The one line for a job that lost a process: where this one stands, and what failed."""
    return f"{_JOB}: {what}; another process of the job has died or cannot be reached"


def leave() -> None:
    """Leave the job together with the others (a barrier): a process 0 that ended first would take the
    coordinator with it, and the others' runtime would then abort with a C++ trace. Nothing on a plain run."""
    import jax

    if jax.process_count() > 1:
        jax.distributed.shutdown()


def is_writer() -> bool:
    """The process that locks, logs, checkpoints and exports: process 0 (the only one of a plain run)."""
    import jax

    return jax.process_index() == 0


def _host(x) -> np.ndarray:
    import jax

    a = np.asarray(x)
    return a.astype(jax.dtypes.canonicalize_dtype(a.dtype), copy=False)


def put(tree, sharding):
    """Host values (the same on every process) as global arrays of ``sharding``, each process making its own
    shards; the leaves' dtypes as JAX keeps them (float64 -> float32 without x64)."""
    import jax

    def one(x):
        a = _host(x)
        return jax.make_array_from_callback(a.shape, sharding, lambda index: a[index])

    return jax.tree.map(one, tree)


def fetch(tree):
    """Replicated (or this-process-only) arrays as host NumPy values, on every process."""
    import jax

    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            return np.asarray(x.addressable_data(0))
        return np.asarray(jax.device_get(x))

    return jax.tree.map(one, tree)


def share(text: str | None) -> str:
    """Process 0's ``text`` on every process (the others pass anything); ``text`` itself on a plain run."""
    import jax

    if jax.process_count() == 1:
        return text
    from jax.experimental import multihost_utils

    data = np.frombuffer((text or "").encode(), dtype=np.uint8) if is_writer() else np.zeros(0, np.uint8)
    n = int(multihost_utils.broadcast_one_to_all(np.int32(data.size)))
    padded = np.zeros(n, np.uint8)
    padded[: data.size] = data[:n]
    return bytes(np.asarray(multihost_utils.broadcast_one_to_all(padded))).decode()


def from_writer(tree, meta: dict[str, Any]):
    """(tree, meta) as process 0 has them, on every process: what it restored or warm-started from."""
    import jax

    if jax.process_count() == 1:
        return tree, meta
    from jax.experimental import multihost_utils

    tree = jax.tree.map(np.asarray, multihost_utils.broadcast_one_to_all(jax.tree.map(_host, tree)))
    return tree, json.loads(share(json.dumps(meta)))


def any_process(flag: bool) -> bool:
    """Whether ``flag`` is set on any process (a stop asked of one process stops the job together)."""
    import jax

    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(np.max(multihost_utils.process_allgather(np.int32(flag))))
