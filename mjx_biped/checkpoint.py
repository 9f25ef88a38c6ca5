"""Full training-state checkpoints with orbax.

Brax's own checkpoints hold only (normalizer, policy, value); a real resume
also needs the optimizer state, the env-step counter and the RNG. Each
checkpoint here is one orbax step directory holding:

- ``state``: the pytree {params, normalizer, optimizer, env_steps, rng};
- ``meta``: JSON with the format version, the config it was trained with,
  observation/action sizes and the network layout.

Saves are synchronous and atomic (orbax writes a temporary directory and
renames it), so a run killed at any moment leaves only complete checkpoints.
Each finished checkpoint also lists its files' sizes and SHA-256 digests
(``files.sha256.json``), checked before a restore: a file damaged later (a full
disk, a torn copy) is reported in one line without orbax reading it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
from pathlib import Path
from typing import Any

import jax
import numpy as np

from mjx_biped import faults

FORMAT_VERSION = 1


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, corrupted or does not fit this run."""


class _ReadOnlyNote(logging.Filter):
    """orbax warns "Given directory is read only" each time we open checkpoints to read them, as we mean to."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "Given directory is read only" not in record.getMessage()


def _quiet_failed_reads(unraisable) -> None:
    """sys.unraisablehook: orbax's per-array read coroutines of a checkpoint that failed to restore are left
    unawaited and print their own error when collected, often after the run's one error line; that failure is
    the CheckpointError already raised, so these copies are dropped (every other unraisable goes on)."""
    if getattr(unraisable.object, "__name__", "") == "_read_array_index_and_device_put":
        return
    _previous_hook(unraisable)


_previous_hook = sys.unraisablehook


def _ocp():
    import orbax.checkpoint as ocp

    if sys.unraisablehook is not _quiet_failed_reads:
        sys.unraisablehook = _quiet_failed_reads

    absl = logging.getLogger("absl")
    if not any(isinstance(f, _ReadOnlyNote) for f in absl.filters):
        absl.addFilter(_ReadOnlyNote())
    return ocp


def manager(directory: str | Path, keep: int = 3, read_only: bool = False):
    ocp = _ocp()
    kw = dict(enable_async_checkpointing=False)
    if jax.process_count() > 1:  # a multi-process job: its process 0 alone reads and writes (the state is replicated)
        kw["multiprocessing_options"] = ocp.options.MultiprocessingOptions(primary_host=0, active_processes={0})
    if read_only:
        options = ocp.CheckpointManagerOptions(
            read_only=True, create=False, save_interval_steps=0, max_to_keep=None, **kw
        )
        return ocp.CheckpointManager(Path(directory).resolve(), options=options)
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, **kw)
    return ocp.CheckpointManager(Path(directory).resolve(), options=options)


def save(mngr, step: int, state: Any, meta: dict) -> None:
    ocp = _ocp()
    meta = dict(meta, format_version=FORMAT_VERSION)
    state = _plain(state)
    mngr.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)))
    mngr.wait_until_finished()
    faults.point("checkpoint", str(step))
    write_manifest(Path(mngr.directory) / str(step))


def _plain(tree: Any) -> Any:
    """``tree`` with NumPy leaves and Brax's UInt64 counters as ``{"hi", "lo"}`` dicts (the same leaves in the same
    order, under the same names in the checkpoint). UInt64's constructor turns NumPy halves back into jax arrays,
    and orbax saves no host-local jax array in a multi-process job, where process 0 alone saves."""
    from brax.training.types import UInt64

    def one(x):
        return {"hi": np.asarray(x.hi), "lo": np.asarray(x.lo)} if isinstance(x, UInt64) else np.asarray(x)

    return jax.tree.map(one, tree, is_leaf=lambda x: isinstance(x, UInt64))


MANIFEST = "files.sha256.json"


def _digests(step_dir: Path) -> dict[str, list]:
    out = {}
    for f in sorted(p for p in step_dir.rglob("*") if p.is_file() and p.name != MANIFEST):
        data = f.read_bytes()
        out[str(f.relative_to(step_dir))] = [len(data), hashlib.sha256(data).hexdigest()]
    return out


def write_manifest(step_dir: Path) -> None:
    """Size and SHA-256 of every file of a finished checkpoint, so that damage is found before orbax reads it
    (orbax's failed reads print tracebacks from its threads after the error, which a check beforehand avoids)."""
    from mjx_biped import atomic

    atomic.write_text(step_dir / MANIFEST, json.dumps(_digests(step_dir)))


def verify(step_dir: Path) -> None:
    """CheckpointError naming the first file that differs from the checkpoint's manifest (none: not checked)."""
    path = step_dir / MANIFEST
    if not path.is_file():
        return  # written before manifests (or not by this library): orbax's own reading is the check
    try:
        want = json.loads(path.read_text())
    except ValueError:
        raise CheckpointError(f"{path}: the checkpoint's file list is unreadable") from None
    have = _digests(step_dir)
    for name, (size, digest) in want.items():
        if name not in have:
            raise CheckpointError(f"checkpoint {step_dir} is damaged: {name} is missing")
        if have[name] != [size, digest]:
            what = f"{have[name][0]} bytes, not the {size} written" if have[name][0] != size else "other contents"
            raise CheckpointError(f"checkpoint {step_dir} is damaged: {name} has {what}")


def checkpoint_dirs(directory: str | Path) -> list[int]:
    d = Path(directory)
    if not d.is_dir():
        return []
    return sorted(int(p.name) for p in d.iterdir() if p.is_dir() and p.name.isdigit())


def none_found(directory: str | Path) -> CheckpointError:
    """The error for a checkpoint directory without a finished checkpoint, saying what it holds instead: a
    checkpoint orbax was still writing when its run stopped (``3840.orbax-checkpoint-tmp...``) cannot be resumed."""
    d = Path(directory)
    partial = sorted(p.name for p in d.iterdir() if ".orbax-checkpoint-tmp" in p.name) if d.is_dir() else []
    if not partial:
        return CheckpointError(f"no checkpoint found in {d}")
    return CheckpointError(f"no checkpoint found in {d}: it holds only {', '.join(partial)}, unfinished (the run "
                           "stopped while writing it) and not resumable; train afresh (another --output, or "
                           "remove the directory)")  # fmt: skip


def read_meta(directory: str | Path, step: int | None = None) -> tuple[int, dict]:
    """(step, meta) of the latest (or given) checkpoint, without loading arrays."""
    ocp = _ocp()
    directory = Path(directory)
    steps = checkpoint_dirs(directory)
    if not steps:
        raise none_found(directory)
    step = steps[-1] if step is None else step
    if step not in steps:
        raise CheckpointError(f"no checkpoint for step {step} in {directory} (have {steps})")
    verify(directory / str(step))
    mngr = manager(directory, read_only=True)
    try:
        restored = mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))
    except Exception as e:  # orbax raises many types; the user needs one message
        raise CheckpointError(f"cannot read checkpoint {directory / str(step)}: {type(e).__name__}: {e}") from None
    finally:
        mngr.close()  # its threads end here, not at exit, where they printed tracebacks after an error line
    meta = restored["meta"]
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{directory / str(step)} has format {meta.get('format_version') if isinstance(meta, dict) else '?'}, "
            f"this version reads format {FORMAT_VERSION}"
        )
    from mjx_biped.provenance import check_versions

    check_versions(meta.get("versions"), f"checkpoint {directory / str(step)}")
    return step, meta


def restore(directory: str | Path, target: Any, step: int | None = None) -> tuple[Any, dict]:
    """Restore the pytree shaped like ``target`` (arrays or ShapeDtypeStructs) and the meta."""
    ocp = _ocp()
    step, meta = read_meta(directory, step)
    # an explicit sharding: without it orbax reuses the saved one, so a GPU checkpoint would not load on a CPU
    here = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype, sharding=here), _plain(target))
    mngr = manager(directory, read_only=True)
    try:
        restored = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
    except Exception as e:
        raise CheckpointError(
            f"checkpoint {Path(directory) / str(step)} does not match this run's networks or is corrupted "
            f"({type(e).__name__}: {str(e).splitlines()[0][:300]})"
        ) from None
    finally:
        mngr.close()
    # host arrays: the restored layout must not leak into the trainer's device placement
    state = jax.tree.unflatten(jax.tree.structure(target), [np.asarray(x) for x in jax.tree.leaves(restored["state"])])
    want = jax.tree.map(np.shape, target)
    got = jax.tree.map(np.shape, state)
    if jax.tree.structure(want) != jax.tree.structure(got) or want != got:
        raise CheckpointError(f"checkpoint {Path(directory) / str(step)} has other shapes than this run's networks")
    return state, meta
