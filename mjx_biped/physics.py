"""The simulator behind the env: MJX (jax or warp) or C MuJoCo (c); building, stepping, resetting, overflow.

Everything that differs between the backends lives here, so the env and the
trainer are written once:

- ``impl``: ``env.sim.impl`` resolved once (``auto`` takes warp on a CUDA GPU
  when warp-lang imports, c on a CPU, where training on C MuJoCo runs ~4x
  faster than on MJX: docs/cpu.md); :func:`impl_reason` says why.
- ``c``: C MuJoCo on the host's cores (:class:`mjx_biped.host_sim.HostBatch`),
  called from the jitted step as a named XLA FFI target on a CPU (so the step's
  program is cached like any other: :mod:`mjx_biped.host_call`), through
  ``jax.pure_callback`` on a GPU, with a batched vmap method (one call per
  control step for the whole batch). The env's state
  is then a :class:`HostData` (the physics state and the step's reads) instead
  of MJX's ``Data``; :func:`readout` gives the env the same reads from either.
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
import hashlib
import io
import os
import warnings
from collections import Counter
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints "Failed to import warp" when warp-lang is absent
    from mujoco import mjx

from mjx_biped import host_call
from mjx_biped import readout as readout_lib
from mjx_biped.config import ConfigError, SimConfig
from mjx_biped.host_sim import HostBatch
from mjx_biped.robot_model import buffer_sizes, build_model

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
    """``jax``, ``warp`` or ``c`` for ``sim.impl``; asking for warp where it cannot run is a ConfigError.

    ``auto``: warp on a CUDA GPU (jax there for a model warp cannot step: ``warp_ok=False``), c elsewhere.
    """
    if sim.impl in ("jax", "c"):
        return sim.impl
    if sim.impl == "auto" and jax.default_backend() != "gpu":
        return "c"
    if sim.impl == "auto" and not warp_ok:
        return "jax"
    ok, why = warp_status()
    if sim.impl == "warp" and not ok:
        raise ConfigError("env.sim.impl", f"warp cannot run here: {why}; use impl=jax, c or auto")
    return "warp" if ok and (sim.impl == "warp" or jax.default_backend() == "gpu") else "jax"


def mjx_impl(sim: SimConfig, warp_ok: bool = True) -> str:
    """The MJX impl (jax or warp) ``sim`` gets here, where the env must be MJX's (c is C MuJoCo)."""
    impl = resolve_impl(sim, warp_ok)
    return "jax" if impl == "c" else impl


def impl_reason(sim: SimConfig, impl: str, warp_ok: bool = True) -> str:
    """Why ``impl`` steps the env, in a few words (the trainer's first line)."""
    if sim.impl != "auto":
        return "as configured"
    if impl == "c":
        return f"auto on a {jax.default_backend().upper()}: C MuJoCo trains ~4x faster than MJX there"
    if impl == "jax" and not warp_ok:
        return "auto: warp cannot resize obstacles per env (termination.detection: contacts)"
    return f"auto: {warp_status()[1]}" if impl == "warp" else f"auto: warp unusable ({warp_status()[1]})"


@struct.dataclass
class HostData:
    """impl=c's physics state of one env (a pytree, as MJX's ``Data`` is for jax and warp): what C MuJoCo
    needs to continue it, the inputs of the next step, and the reads of the step that made it."""

    qpos: jax.Array
    qvel: jax.Array
    qacc_warmstart: jax.Array  # the solver's warm start (mjx_biped.host_sim)
    ctrl: jax.Array
    mocap_pos: jax.Array
    xfrc_applied: jax.Array  # (nbody, 6): a push on the base
    reads: readout_lib.Readout


@dataclasses.dataclass(frozen=True)
class Physics:
    """The simulator of one env config: its model and the data template its envs start from."""

    impl: str
    model: mjx.Model | None  # None for impl=c
    data0: mjx.Data | HostData
    max_worlds: int
    naconmax: int  # contacts per env (warp: times max_worlds in the shared buffer)
    njmax: int  # constraint rows per env
    host: HostBatch | None = None  # impl=c's stepper
    host_name: str = ""  # impl=c: its key and how many batches of that key this process made before it
    reason: str = "as configured"  # why this impl (impl_reason)

    def describe(self) -> str:
        """``C MuJoCo on 2 threads (impl=c: auto on a CPU: ...)``: what steps the env, and why."""
        what = f"C MuJoCo on {self.host.threads} threads" if self.impl == "c" else f"MJX {self.impl}"
        return f"{what} (impl={self.impl}: {self.reason})"

    @property
    def batch_limit(self) -> int | None:
        """``max_batch`` for :func:`mjx_biped.batching.vmap_chunked`: Warp calls no LAPACK and C MuJoCo steps a
        whole batch in one call, so neither is chunked."""
        return 0 if self.impl in ("warp", "c") else None


def for_env(env_cfg, max_worlds: int = 1) -> tuple[Physics, mujoco.MjModel, object]:
    """(physics, MuJoCo model, ModelInfo) of an env config: impl resolved, the model built for it (with
    :mod:`mjx_biped.readout`'s sensors for impl=c)."""
    warp_ok = warp_can_step(env_cfg)
    impl = resolve_impl(env_cfg.sim, warp_ok)
    mj_model, info = build_model(env_cfg, readouts=impl == "c")
    if impl == "c":
        phys = _host_physics(mj_model, info, env_cfg, max_worlds)
    else:
        phys = build(mj_model, env_cfg.sim, max_worlds, warp_ok)
    return dataclasses.replace(phys, reason=impl_reason(env_cfg.sim, impl, warp_ok)), mj_model, info


_HOST_KEYS: Counter = Counter()  # impl=c batches made in this process, by key


def _host_physics(mj_model: mujoco.MjModel, info, env_cfg, max_worlds: int) -> Physics:
    sim = env_cfg.sim
    host = HostBatch(mj_model, info, sim.substeps, sim.threads, push=env_cfg.perturb.push_on)
    d = mujoco.MjData(mj_model)
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    shapes = readout_lib.of_sensordata(np.zeros(mj_model.nsensordata), host.layout)  # no step yet: zeros
    data0 = HostData(qpos=f32(d.qpos), qvel=f32(d.qvel), qacc_warmstart=f32(d.qacc_warmstart), ctrl=f32(d.ctrl),
                     mocap_pos=f32(d.mocap_pos), xfrc_applied=f32(d.xfrc_applied),
                     reads=jax.tree.map(lambda x: jnp.zeros(np.shape(x), jnp.float32), shapes))  # fmt: skip
    need_con, need_rows = buffer_sizes(mj_model)
    key = host.key
    name = f"{key}_{_HOST_KEYS[key]}"  # each env its own batch (and warnings), named the same each run
    _HOST_KEYS[key] += 1
    return Physics("c", None, data0, max_worlds, need_con, need_rows, host, name)


def build(mj_model: mujoco.MjModel, sim: SimConfig, max_worlds: int = 1, warp_ok: bool = True) -> Physics:
    """The MJX physics (jax or warp) of ``mj_model``; impl=c needs the model's reads: :func:`for_env`."""
    impl = resolve_impl(sim, warp_ok)
    if impl == "c":
        raise ConfigError("env.sim.impl", "c steps an env's model (physics.for_env), not a bare MJX model; "
                                          "use impl=jax or warp here")  # fmt: skip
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


def step(phys: Physics, data, fields: dict, substeps: int):
    """``substeps`` physics steps of one env from ``data``, in its model with ``fields`` (per-env model
    fields, e.g. a perturbation's masses; empty for the nominal model) in place."""
    if phys.impl == "c":
        return _host_step(phys, data, fields)
    model = phys.model.replace(**fields) if fields else phys.model
    return jax.lax.fori_loop(0, substeps, lambda _, d: mjx.step(model, d), data)


def _host_step(phys: Physics, data: HostData, fields: dict) -> HostData:
    """One control step in C MuJoCo: a host call for the whole batch when vmapped (``broadcast_all``)."""
    like = lambda x: jax.ShapeDtypeStruct(jnp.shape(x), jnp.float32)  # noqa: E731
    shapes = (like(data.qpos), like(data.qvel), like(data.qvel), jax.tree.map(like, data.reads))
    args = (data.qpos, data.qvel, data.qacc_warmstart, data.ctrl, data.mocap_pos, data.xfrc_applied, fields)
    flat_args, tree_in = jax.tree.flatten(args)
    # on a GPU the buffers are on the device, where pure_callback copies them
    name = _host_target(phys, tree_in) if jax.default_backend() == "cpu" else None
    if name is None:
        host = lambda *a: jax.tree.map(lambda x: np.asarray(x, np.float32), phys.host.step(*a))  # noqa: E731
        out = jax.pure_callback(host, shapes, *args, vmap_method="broadcast_all")
    else:
        flat_shapes, tree_out = jax.tree.flatten(shapes)
        out = tree_out.unflatten(host_call.call(name, flat_shapes, *flat_args))
    qpos, qvel, qacc, reads = out
    return data.replace(qpos=qpos, qvel=qvel, qacc_warmstart=qacc, reads=reads)


def _host_target(phys: Physics, tree_in) -> str | None:
    """The FFI target stepping ``phys.host`` on inputs of structure ``tree_in`` (the per-env model fields given
    differ between call sites): named by what it steps, so a second process's program is the first's."""
    fields = ",".join(sorted(tree_in.unflatten(range(tree_in.num_leaves))[-1]))
    name = f"mjx_biped_c_{phys.host_name}_{hashlib.sha256(fields.encode()).hexdigest()[:8]}"

    def step(inputs, outputs):
        *state, field_values = tree_in.unflatten(inputs)
        for out, value in zip(outputs, jax.tree.leaves(phys.host.step(*state, field_values))):
            np.copyto(out, value, casting="unsafe")

    try:
        return host_call.target(name, step)
    except Exception as e:  # noqa: BLE001 - an XLA whose FFI the bridge does not speak: the callback still steps
        warnings.warn(f"impl=c: C MuJoCo is called through jax.pure_callback, whose programs JAX does not cache "
                      f"(the FFI target was refused: {e})", RuntimeWarning, stacklevel=2)  # fmt: skip
        return None


def readout(data, info) -> readout_lib.Readout:
    """What the env reads of ``data`` after a step (:mod:`mjx_biped.readout`), from either backend."""
    if isinstance(data, HostData):
        return data.reads
    return readout_lib.of_data(data, info, jnp)


def merge(done: jax.Array, fresh, current):
    """Per env: ``fresh`` where ``done`` else ``current`` (batched data, ``done`` of shape (batch,))."""
    if isinstance(current, HostData):
        pick = lambda f, c: jnp.where(done.reshape(done.shape + (1,) * (f.ndim - done.ndim)), f, c)  # noqa: E731
        return jax.tree.map(pick, fresh, current)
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
    if isinstance(data, HostData) or data.impl != mjx.Impl.WARP:
        return data
    return data.replace(_impl=data._impl.replace(overflow=jnp.zeros_like(_impl_field(data, "overflow"))))


def overflow_bits(data: mjx.Data) -> jax.Array:
    """Warp's overflow bitmask of this world (0 for impl=jax, which has static buffers and fixed iterations)."""
    if isinstance(data, HostData) or data.impl != mjx.Impl.WARP:
        return jnp.zeros((), jnp.int32)
    return jnp.asarray(_impl_field(data, "overflow"), jnp.int32).reshape(())
