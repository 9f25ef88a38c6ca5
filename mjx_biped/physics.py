"""The MJX backend, jax or warp: building the model and data, stepping, resetting, overflow.

Everything that differs between MJX's two implementations lives here, so the
env and the trainer are written once:

- ``impl``: ``env.sim.impl`` resolved once (``auto`` takes warp on a CUDA GPU
  when warp-lang imports, jax elsewhere); :func:`resolve_impl` says why.
- Warp's contact buffer is shared by every world of a batch (``naconmax``
  counts contacts over all of them), so a :class:`Physics` is built for at most
  ``max_worlds`` envs; constraint rows are per world (``njmax``). Both default
  to the most the model can produce (:func:`mjx_biped.robot_model.buffer_sizes`).
- Warp data cannot be merged leaf by leaf: :func:`merge` uses MJX's
  ``Data.where`` (per-world fields only) inside a vmap, for either impl.
- Overflow: Warp's own warning prints are turned off (they flood stdout every
  step when the solver stops at its iteration budget); instead each control
  step's overflow bits are cleared before and read after the substeps, and the
  env reports them as metrics the trainer counts. MJX 3.17 has no public
  accessor for them, so :func:`_set_warn_overflow`, :func:`clear_overflow`
  and :func:`overflow_bits` are the only code in the project that touches
  ``_impl`` fields; they fail with one line if an MJX version moves them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import os
from typing import Any

import jax
import jax.numpy as jnp
import mujoco

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints "Failed to import warp" when warp-lang is absent
    from mujoco import mjx

from mjx_biped.config import ConfigError, SimConfig
from mjx_biped.robot_model import buffer_sizes

# Warp's overflow bits (mujoco_warp OverflowType), grouped as we report them
ITERATIONS = 1 << 9
LS_ITERATIONS = 1 << 10
BUFFERS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 6) | (1 << 7) | (1 << 8)
GRAPH_MODES = {"warp": "WARP", "warp_staged": "WARP_STAGED", "jax": "JAX", "none": "NONE"}


# Warp also runs its kernels on the CPU, slowly: impl=warp is allowed there only when asked for, so that
# the tests can exercise the warp code path on machines without a GPU (impl=auto still takes jax there)
WARP_ON_CPU = "MJX_BIPED_WARP_ON_CPU"


@functools.cache
def warp_status() -> tuple[bool, str]:
    """(usable, reason): warp needs warp-lang and a CUDA GPU visible to JAX (or $MJX_BIPED_WARP_ON_CPU=1)."""
    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco.mjx import warp as mjx_warp
    if not mjx_warp.WARP_INSTALLED:
        return False, "warp-lang is not installed (pip install warp-lang)"
    if os.environ.get(WARP_ON_CPU) == "1":
        return True, f"${WARP_ON_CPU}=1"
    try:
        has_gpu = bool(jax.devices("cuda"))
    except RuntimeError:
        has_gpu = False
    if not has_gpu:
        return False, f"no CUDA GPU (JAX runs on {jax.default_backend()})"
    return True, "CUDA GPU and warp-lang found"


def warp_can_step(env) -> bool:
    """Whether Warp can step the model of ``env`` (an EnvConfig): the obstacle-contact pairs of
    ``termination.detection: contacts`` resize per env, which Warp's model cannot."""
    return env.termination.detection == "distance"


def resolve_impl(sim: SimConfig, warp_ok: bool = True) -> str:
    """``jax`` or ``warp`` for ``sim.impl``; asking for warp where it cannot run is a ConfigError.

    ``warp_ok=False`` (a model warp cannot step, e.g. obstacles resized per env) makes ``auto`` take jax.
    """
    if sim.impl == "jax" or (sim.impl == "auto" and not warp_ok):
        return "jax"
    ok, why = warp_status()
    if sim.impl == "warp" and not ok:
        raise ConfigError("env.sim.impl", f"warp cannot run here: {why}; use impl=jax or impl=auto")
    return "warp" if ok and (sim.impl == "warp" or jax.default_backend() == "gpu") else "jax"


@dataclasses.dataclass(frozen=True)
class Physics:
    """An MJX model and the data template its envs start from, for one impl."""

    impl: str
    model: mjx.Model
    data0: mjx.Data
    max_worlds: int
    naconmax: int  # contacts per env (warp: times max_worlds in the shared buffer)
    njmax: int  # constraint rows per env

    @property
    def batch_limit(self) -> int | None:
        """``max_batch`` for :func:`mjx_biped.batching.vmap_chunked`: Warp calls no LAPACK, so it is never chunked."""
        return 0 if self.impl == "warp" else None


def build(mj_model: mujoco.MjModel, sim: SimConfig, max_worlds: int = 1, warp_ok: bool = True) -> Physics:
    impl = resolve_impl(sim, warp_ok)
    need_con, need_rows = buffer_sizes(mj_model)
    naconmax = sim.naconmax or need_con
    njmax = sim.njmax or need_rows
    if impl == "jax":
        # static contact slots per pair: no buffers to size
        return Physics("jax", mjx.put_model(mj_model, impl="jax"), mjx.make_data(mj_model, impl="jax"), max_worlds,
                       need_con, need_rows)  # fmt: skip
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no line per kernel module loaded; warnings and errors stay
    # CUDA graphs need a GPU; Warp's CPU kernels run under JAX's own graph
    mode_name = GRAPH_MODES[sim.graph_mode] if jax.default_backend() == "gpu" else "JAX"
    mode = getattr(wp.JaxCallableGraphMode, mode_name)
    model = _set_warn_overflow(mjx.put_model(mj_model, impl="warp", graph_mode=mode), 0)
    # naconmax must not be 0 (a model without contacts still needs one slot)
    data0 = mjx.make_data(mj_model, impl="warp", naconmax=max(1, naconmax * max_worlds), njmax=max(1, njmax))
    return Physics("warp", model, data0, max_worlds, naconmax, njmax)


def merge(done: jax.Array, fresh: mjx.Data, current: mjx.Data) -> mjx.Data:
    """Per env: ``fresh`` where ``done`` else ``current`` (batched data, ``done`` of shape (batch,))."""
    return jax.vmap(lambda d, f, c: c.where(d, f))(done, fresh, current)


def _impl_field(obj: Any, name: str) -> Any:
    try:
        return getattr(obj._impl, name)
    except AttributeError:
        raise RuntimeError(f"this MJX version has no {type(obj).__name__}._impl.{name}: mjx_biped needs "
                           "mujoco-mjx 3.17 for impl=warp") from None  # fmt: skip


def _set_warn_overflow(model: mjx.Model, bits: int) -> mjx.Model:
    _impl_field(model.opt, "warn_overflow")
    return model.replace(opt=model.opt.replace(_impl=model.opt._impl.replace(warn_overflow=bits)))


def clear_overflow(data: mjx.Data) -> mjx.Data:
    """Warp keeps overflow bits until a reset: clear them so that each control step reports its own."""
    if data.impl != mjx.Impl.WARP:
        return data
    return data.replace(_impl=data._impl.replace(overflow=jnp.zeros_like(_impl_field(data, "overflow"))))


def overflow_bits(data: mjx.Data) -> jax.Array:
    """Warp's overflow bitmask of this world (0 for impl=jax, which has static buffers and fixed iterations)."""
    if data.impl != mjx.Impl.WARP:
        return jnp.zeros((), jnp.int32)
    return jnp.asarray(_impl_field(data, "overflow"), jnp.int32).reshape(())
