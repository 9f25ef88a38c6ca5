"""The env's task values: what a curriculum moves, carried as traced inputs in ``EnvState.task``.

Reward weights and shapes, layout difficulty, start heading and destination
range (:data:`~mjx_biped.config.TASK_FIELDS`) are read by the env from its
state, not from the static config, so changing them between two compiled
calls recompiles nothing. :func:`task_values` turns an env config into that
pytree; :func:`view` lets code written against a config section
(``cfg.goal_k``, ``cfg.radius_range``) read the traced values instead, so the
reward terms and the layout sampler are the same functions for a plain
config (NumPy, C MuJoCo) and for traced values (MJX).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mjx_biped.config import TASK_FIELDS, EnvConfig

Task = dict[str, Any]  # {"init_joint_noise": x, "init_yaw_noise": x, "reward": {...}, "scenario": {...}}


def task_values(env: EnvConfig, xp=np) -> Task:
    """The task fields of ``env`` as float32 arrays (pairs as shape (2,)), nested by section."""
    out: Task = {}
    for name in TASK_FIELDS:
        section, _, field = name.rpartition(".")
        value = getattr(getattr(env, section) if section else env, field)
        node = out.setdefault(section, {}) if section else out
        node[field] = xp.asarray(value, dtype=np.float32)
    return out


class _View:
    """Attribute access that prefers traced task values over the static config section."""

    __slots__ = ("_static", "_values")

    def __init__(self, static: Any, values: dict[str, Any]):
        self._static = static
        self._values = values

    def __getattr__(self, name: str) -> Any:
        values = object.__getattribute__(self, "_values")
        if name in values:
            return values[name]
        return getattr(object.__getattribute__(self, "_static"), name)


def view(static_section: Any, task: Task | None, section: str) -> Any:
    """``static_section`` (e.g. ``env.reward``) with the fields of ``task[section]`` taken from ``task``."""
    if task is None:
        return static_section
    return _View(static_section, task[section])
