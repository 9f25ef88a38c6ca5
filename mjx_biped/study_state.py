"""Where a seed study (:mod:`mjx_biped.seeds`) cut short resumes: its plan and its checkpoints.

A study stopped by its time limit, SIGTERM or a machine taken back goes on with ``--resume`` from its
newest checkpoint instead of from scratch (a GPU session's screen once stopped at 59 M of 130 M, and the
next session could only start it again). Under ``OUTPUT/``:

- ``study.json`` (written at the start): what rebuilds the members, the seeds, the recipes and the
  culling rule; the base config is ``config.yaml`` beside it;
- ``checkpoints/STEP/`` (orbax, the newest kept), ``STEP`` the env steps each member has trained: the
  training states of the members still active, stacked as they train, and in the metadata the loop's
  bookkeeping (which members are active, which were culled and why, marks, last rows, the wall-clock).

The envs are not saved: a resumed study starts new episodes, as a resumed ``train.py`` run does.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjx_biped import atomic, run_dir
from mjx_biped import checkpoint as ckpt
from mjx_biped.config import Config, ConfigError, dump_config, load_config
from mjx_biped.culling import CullRule
from mjx_biped.ppo_iteration import TrainState

PLAN = "study.json"
CHECKPOINTS = "checkpoints"


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a study trains: its base config, seeds, recipes (``(name, [(key, value), ...])``) and culling rule."""

    config: Config
    seeds: list[int]
    recipes: list[tuple[str, list]]
    cull: CullRule | None


def write_plan(out: Path, plan: Plan) -> None:
    atomic.write_text(out / "config.yaml", dump_config(plan.config))
    cull = dataclasses.asdict(plan.cull) if plan.cull is not None else None
    recipes = [[name, [list(kv) for kv in pairs]] for name, pairs in plan.recipes]
    atomic.write_text(out / PLAN, json.dumps({"seeds": plan.seeds, "recipes": recipes, "cull": cull}, indent=2))


def read_plan(out: Path) -> Plan:
    """The plan of the study in ``out``; ConfigError naming ``--resume`` where there is none."""
    path = Path(out) / PLAN
    if not path.is_file() or not (Path(out) / "config.yaml").is_file():
        raise ConfigError("--resume", f"{out} is not a resumable seed study (no {PLAN} and config.yaml)")
    got = json.loads(path.read_text())
    cull = CullRule(**{**got["cull"], "at": tuple(got["cull"]["at"])}) if got["cull"] else None
    recipes = [(name, [tuple(kv) for kv in pairs]) for name, pairs in got["recipes"]]
    return Plan(load_config(Path(out) / "config.yaml"), list(got["seeds"]), recipes, cull)


def manager(out: Path):
    return ckpt.manager(Path(out) / CHECKPOINTS, keep=1)


def save(mngr, host_ts: TrainState, steps: int, book: dict) -> None:
    """The active members' stacked state at ``steps`` env steps each, with the loop's ``book`` (JSON)."""
    state = dict(host_ts._asdict(), env_steps=np.asarray(steps, np.int64))
    ckpt.save(mngr, steps, state, {"env_steps": steps, "book": book})


def has_checkpoint(out: Path) -> bool:
    return bool(ckpt.checkpoint_dirs(Path(out) / CHECKPOINTS))


def book_of(out: Path) -> dict:
    """The newest checkpoint's bookkeeping (to know which members to build before their state is read)."""
    return run_dir.newest_meta(Path(out) / CHECKPOINTS)["book"]


def restore(out: Path, target: TrainState, log) -> TrainState:
    """The stacked state, shaped like ``target``, of the newest intact checkpoint (its book: :func:`book_of`)."""
    ckdir = Path(out) / CHECKPOINTS
    return run_dir.restore_newest_intact(ckdir, target, Path(out) / run_dir.DAMAGED, log)[0]
