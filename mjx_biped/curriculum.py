"""A curriculum's progress through one run: which stage, its task values, when the next one starts.

The stages come from the config (``curriculum.stages``, :class:`~mjx_biped.config.StageConfig`):
each sets task values (:data:`~mjx_biped.config.TASK_FIELDS`) that later stages keep, and ends
after ``max_steps`` env steps in it or once the trainer's evaluation success reaches ``success``
(after ``min_steps``). The trainer writes :meth:`Curriculum.task` into every env's state
(``EnvState.task``) when a stage starts, so nothing recompiles; :meth:`Curriculum.to_meta` goes into
every checkpoint and a resumed run continues from the stage it was in.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mjx_biped.config import Config, EnvConfig, stage_env
from mjx_biped.task import Task, task_values


@dataclasses.dataclass
class Curriculum:
    cfg: Config
    stage: int = dataclasses.field(init=False, default=0)
    stage_start: int = dataclasses.field(init=False, default=0)  # env steps when the current stage began
    _envs: dict = dataclasses.field(default_factory=dict, repr=False)  # stage -> its env config, built once

    def __post_init__(self) -> None:
        if self.active:
            self.stage = self.cfg.curriculum.start_stage - 1

    @property
    def stages(self):
        return self.cfg.curriculum.stages

    @property
    def active(self) -> bool:
        return bool(self.stages)

    @property
    def name(self) -> str:
        return self.stages[self.stage].name if self.active else ""

    def env_config(self, stage: int | None = None) -> EnvConfig:
        """The env config in effect in ``stage`` (default: the current one)."""
        if not self.active:
            return self.cfg.env
        stage = self.stage if stage is None else stage
        if stage not in self._envs:
            self._envs[stage] = stage_env(self.cfg.env, self.cfg.curriculum, stage)
        return self._envs[stage]

    def task(self) -> Task:
        """The current stage's task values (NumPy float32)."""
        return task_values(self.env_config())

    def moved_fields(self) -> list[str]:
        """The task fields any stage sets, in a stable order (what the logs show)."""
        return sorted({k for st in self.stages for k, _ in st.set})

    def update(self, env_steps: int, eval_success: float | None) -> bool:
        """Move to the next stage if the current one has ended; True when it did."""
        if not self.active or self.stage >= len(self.stages) - 1:
            return False
        st = self.stages[self.stage]
        spent = env_steps - self.stage_start
        by_steps = st.max_steps > 0 and spent >= st.max_steps
        by_success = st.success > 0 and eval_success is not None and eval_success >= st.success
        if by_steps or (by_success and spent >= st.min_steps):
            self.stage += 1
            self.stage_start = env_steps
            return True
        return False

    def describe(self) -> str:
        if not self.active:
            return ""
        return f"stage {self.stage + 1}/{len(self.stages)}" + (f" {self.name}" if self.name else "")

    def row(self) -> dict[str, float]:
        """Log columns: the stage index and every moved field's current value."""
        if not self.active:
            return {}
        env = self.env_config()
        row: dict[str, float] = {"curriculum/stage": float(self.stage)}
        for name in self.moved_fields():
            section, _, field = name.rpartition(".")
            value = getattr(getattr(env, section) if section else env, field)
            for i, v in enumerate(np.atleast_1d(np.asarray(value, dtype=float))):
                suffix = f"[{i}]" if np.ndim(value) else ""
                row[f"curriculum/{name}{suffix}"] = float(v)
        return row

    def to_meta(self) -> dict[str, Any]:
        return {"stage": self.stage, "stage_start": self.stage_start, "name": self.name}

    def restore(self, meta: dict[str, Any] | None) -> None:
        """Continue where a checkpoint's curriculum was (without one: where the config starts)."""
        if not meta or not self.active:
            return
        self.stage = min(int(meta["stage"]), len(self.stages) - 1)
        self.stage_start = int(meta["stage_start"])


def trained_stage(meta: dict) -> int | None:
    """The curriculum stage a checkpoint's weights last trained in (None without a curriculum).

    ``meta`` is a checkpoint's (``env_steps`` and :meth:`Curriculum.to_meta` under ``curriculum``).
    A checkpoint written at the step its stage began records that new stage, which its weights
    have not trained on yet: they come from the stage before.
    """
    cur = meta.get("curriculum") or {}
    if cur.get("stage") is None:
        return None
    stage = int(cur["stage"])
    if stage > 0 and int(cur.get("stage_start", 0)) >= int(meta.get("env_steps") or 0):
        return stage - 1
    return stage
