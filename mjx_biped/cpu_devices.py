"""How many XLA devices a CPU run splits its env batch and update over (``train.cpu_devices``).

On a CPU, one XLA device runs the env's XLA work (observations, rewards, resets), inference and the PPO update on
one thread pool, while impl=c's C MuJoCo steps the envs on its own. Several devices run their shares beside each
other. Measured on the GPU host's 16 cores, paper config, impl=c, 2048 envs (RESULTS.md, 2026-12-24): training at
34.5 k env steps/s on 1 device, 54.9 k on 4, 49.6 k on 8, 47.1 k on 16; on 2 cores 13.3 k on 1, 14.0 k on 2. So
``auto`` (0) takes 4 on 8 cores or more and 1 below.

JAX fixes the count when it first makes its CPU backend: :func:`apply` must run before anything touches a device.
An ``XLA_FLAGS`` that forces a count (``--xla_force_host_platform_device_count``) is the user's and wins; an
accelerator's devices are not affected (the CPU backend is not the one training runs on there). ``train.py`` applies
it; the library's ``mjx_biped.train`` leaves JAX's devices as its caller made them.
"""

from __future__ import annotations

import os

FORCED = "--xla_force_host_platform_device_count"


def chosen(setting: int, cores: int) -> int:
    """The device count for ``train.cpu_devices`` = ``setting`` (0: auto) on a machine of ``cores`` cores."""
    if setting > 0:
        return setting
    return 4 if cores >= 8 else 1


def apply(setting: int) -> int | None:
    """Set JAX's CPU device count from ``setting`` before its backend starts; the count set, or None where
    ``XLA_FLAGS`` already forces one."""
    if FORCED in os.environ.get("XLA_FLAGS", ""):
        return None
    import jax

    from mjx_biped.host_sim import all_cores

    n = chosen(setting, all_cores())
    jax.config.update("jax_num_cpu_devices", n)
    return n
