"""A run directory: where its parts live, and reading them back (checkpoints, resume, warm start).

    RUN/config.yaml  metrics.csv  summary.json  learning_curves.png  policy.npz
    RUN/checkpoints/STEP/            the newest few whole training states (orbax, with a file list)
    RUN/damaged_checkpoints/STEP/    ones a resume found damaged and skipped
    RUN/stages/stageN/STEP/          the state that ended curriculum stage N (for --init-from)
    RUN/policy_stageN.npz            the policy that ended stage N

The trainer writes these and both the trainer and the export read them here.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import jax
import numpy as np

from mjx_biped import checkpoint as ckpt
from mjx_biped.config import Config, ConfigError, config_from_dict, config_to_dict
from mjx_biped.metrics_log import plural
from mjx_biped.ppo_iteration import TrainState, init_train_state, make_networks, make_optimizer, params_of
from mjx_biped.run_lock import RUN_FILES, check_new_run_dir  # noqa: F401  (the run directory's rules, here too)

CHECKPOINTS = "checkpoints"
DAMAGED = "damaged_checkpoints"


def stage_policy(out: Path, n: int) -> Path:
    return out / f"policy_stage{n}.npz"


def stage_state(out: Path, n: int) -> Path:
    return out / "stages" / f"stage{n}"


def restore_train_state(ckdir: Path, target: TrainState, step: int | None = None) -> tuple[TrainState, dict]:
    """(train state, checkpoint metadata); ``meta["env_steps"]`` is checked against the saved counter."""
    tree = dict(target._asdict(), env_steps=np.asarray(0, np.int64))
    state, meta = ckpt.restore(ckdir, tree, step)
    steps = int(np.asarray(state.pop("env_steps")))
    if steps != int(meta["env_steps"]):
        raise ckpt.CheckpointError(f"{ckdir}: step counter {steps} disagrees with its metadata {meta['env_steps']}")
    return TrainState(**state), meta


def restore_newest_intact(ckdir: Path, target: TrainState, aside: Path, log) -> tuple[TrainState, dict]:
    """The newest checkpoint of ``ckdir`` that restores whole, as :func:`restore_train_state`.

    Each newer one that does not is said in one line (``log``) and, once an intact one is found, moved
    to ``aside``: left in place, the resumed run would reach its step again and find the name taken.
    None intact: CheckpointError, and nothing moved.
    """
    steps = ckpt.checkpoint_dirs(ckdir)
    if not steps:
        raise ckpt.none_found(ckdir)
    skipped, newest_error = [], None
    for step in reversed(steps):
        try:
            restored = restore_train_state(ckdir, target, step)
        except ckpt.CheckpointError as e:
            log(f"warning: skipping checkpoint {step:,}: {e}")
            skipped.append(step)
            newest_error = newest_error or e
            continue
        for bad in skipped:
            aside.mkdir(parents=True, exist_ok=True)
            shutil.move(str(ckdir / str(bad)), str(aside / str(bad)))
            log(f"moved the damaged checkpoint {bad:,} to {aside / str(bad)}; resuming from {step:,}")
        return restored
    raise _none_intact(ckdir, steps, newest_error)


def newest_meta(ckdir: Path) -> dict:
    """The metadata of the newest checkpoint that reads whole (a damaged newer one is skipped here, and said
    by :func:`restore_newest_intact`); none: the same error as there."""
    steps = ckpt.checkpoint_dirs(ckdir)
    if not steps:
        raise ckpt.none_found(ckdir)
    newest_error = None
    for step in reversed(steps):
        try:
            return ckpt.read_meta(ckdir, step)[1]
        except ckpt.CheckpointError as e:
            newest_error = newest_error or e
    raise _none_intact(ckdir, steps, newest_error)


def _none_intact(ckdir: Path, steps: list[int], newest_error: Exception) -> ckpt.CheckpointError:
    return ckpt.CheckpointError(f"no intact checkpoint in {ckdir}: none of {plural(len(steps), 'checkpoint')} "
                                f"restores (the newest: {newest_error})")  # fmt: skip


def checkpoint_dir(path: Path) -> Path:
    """A run directory's ``checkpoints/`` or the checkpoint directory itself."""
    return path / CHECKPOINTS if (path / CHECKPOINTS).is_dir() else path


def init_from_dir(path: Path) -> Path:
    """``--init-from``'s checkpoint directory; a file or a missing path is refused before anything is built."""
    if path.is_file():  # most often an exported policy.npz, which holds neither critic nor optimizer state
        raise ConfigError(
            "--init-from", f"{path} is a file; it takes a run directory (or its checkpoints/), not an exported policy"
        )
    if not path.is_dir():
        raise ConfigError("--init-from", f"{path} does not exist")
    return checkpoint_dir(path)


# what steps the env, not what the env is: a run may resume on another machine's simulator
SIMULATOR_FIELDS = ("impl", "threads")


def resume_config(output: Path, cfg: Config | None) -> Config:
    """The run's own config; a resume may change ``train.*`` and the simulator (``env.sim.impl``, ``threads``)."""
    meta = newest_meta(output / CHECKPOINTS)
    saved = config_from_dict(meta["config"])
    if cfg is None:
        return saved
    sim = {k: getattr(cfg.env.sim, k) for k in SIMULATOR_FIELDS}
    saved = dataclasses.replace(
        saved, env=dataclasses.replace(saved.env, sim=dataclasses.replace(saved.env.sim, **sim))
    )
    for section in ("env", "ppo", "curriculum"):
        a, b = config_to_dict(getattr(saved, section)), config_to_dict(getattr(cfg, section))
        if a != b:
            raise ConfigError(
                f"{section}.{_first_difference(a, b)}",
                "differs from the checkpoint's config; a resume may change train.*, env.sim.impl and "
                "env.sim.threads only",
            )
    return dataclasses.replace(saved, train=cfg.train)


def _first_difference(a, b, prefix: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in a:
            if a[k] != b.get(k):
                return _first_difference(a[k], b.get(k), f"{prefix}{k}.")
    return prefix.rstrip(".") or "?"


def params_from_checkpoint(directory: str | Path, step: int | None = None) -> tuple[Config, tuple, dict]:
    """(config, (normalizer, policy, value), meta) of a checkpoint, without building the env."""
    ckdir = checkpoint_dir(Path(directory))
    step, meta = ckpt.read_meta(ckdir, step)
    cfg = config_from_dict(meta["config"])
    networks = make_networks(cfg, meta["obs_size"], meta["action_size"])
    target = init_train_state(cfg, networks, meta["obs_size"], make_optimizer(cfg), jax.random.PRNGKey(0))
    ts, _ = restore_train_state(ckdir, target, step)
    return cfg, params_of(ts), meta
