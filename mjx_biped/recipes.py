"""Recipes trained together: the members of a population, and which recipe values may differ between them.

A population is one config trained as several members in one process (:mod:`mjx_biped.seeds`): each
member a recipe (a name and the values it changes) and a seed. What may differ between members is what
the compiled training step takes as a traced input, per member:

- PPO's numbers (:data:`mjx_biped.ppo_iteration.PPO_TRACED`): learning rate, entropy cost, clipping,
  the policy's initial noise scale, the symmetry loss's weight. ``ppo.symmetry`` may differ too,
  between ``none`` and ``loss``: the population then computes the symmetry loss for every member,
  weighted 0 where a member asks for none (0 times the loss adds nothing to its gradient);
- the env's task values (``TASK_FIELDS``: every reward weight and shape, the initial pose and
  heading noise, the layout's ranges): each member's envs carry its own.

Anything else sets a shape or the program (network sizes, num_envs, batch and unroll sizes, the
observation, the physics) and is refused in one line naming it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjx_biped.config import TASK_FIELDS, Config, ConfigError, config_from_dict, config_to_dict, parse_override
from mjx_biped.ppo_iteration import PPO_TRACED


@dataclasses.dataclass(frozen=True)
class Member:
    """One member of a population: its recipe's name and overrides, its seed, its config (the base with the
    recipe and ``train.seed``: what it would be trained with alone, and what its policy is exported with)."""

    recipe: str
    overrides: tuple
    seed: int
    config: Config

    @property
    def name(self) -> str:
        """``std0.4/seed_1`` (``seed_1`` for the unnamed base recipe): the member's directory in the study."""
        return f"{self.recipe}/seed_{self.seed}" if self.recipe else f"seed_{self.seed}"


def parse_recipe(text: str) -> tuple[str, list[tuple[str, Any]]]:
    """``NAME:KEY=VALUE,KEY=VALUE`` (``NAME`` alone: the base config) -> (name, [(key, value), ...])."""
    name, _, rest = text.partition(":")
    if not name or not all(c.isalnum() or c in "._+-" for c in name) or name.startswith("."):
        raise ConfigError("--recipe", f"a recipe is NAME:KEY=VALUE,... with NAME of letters, digits and ._+-, "
                                      f"got {text!r}")  # fmt: skip
    pairs = [parse_override(item) for item in _split(rest)] if rest else []
    for key, _ in pairs:
        check_traceable(key)
    return name, pairs


def _split(text: str) -> list[str]:
    """``a=1,b=[2,3]`` at the commas outside brackets."""
    out, depth, cur = [], 0, ""
    for c in text:
        depth += (c == "[") - (c == "]")
        if c == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += c
    return [*out, cur] if cur else out


def check_traceable(key: str) -> None:
    """Nothing if ``key`` may differ between members; else ConfigError naming it."""
    section, _, field = key.partition(".")
    if (section == "ppo" and field in (*PPO_TRACED, "symmetry")) or (section == "env" and field in TASK_FIELDS):
        return
    raise ConfigError(key, "cannot differ between the members of one population (it sets a shape or the program); "
                           f"members may differ in ppo.{{{', '.join(PPO_TRACED)}, symmetry}} and in the env's task "
                           "values (env.init_joint_noise, env.reward.*, env.scenario's ranges): train it in a study "
                           "of its own")  # fmt: skip


def members(base: Config, recipes: Sequence[tuple[str, list]], seeds: Sequence[int]) -> list[Member]:
    """Every recipe with every seed, recipe by recipe; each member's config validated as a config of its own."""
    names = [r for r, _ in recipes]
    if len(set(names)) != len(names):
        raise ConfigError("--recipe", f"each recipe name once, got {names}")
    if len(set(seeds)) != len(seeds):  # two members of one name would share a run directory
        raise ConfigError("--seeds", f"each seed once, got {list(seeds)}")
    out = []
    for name, overrides in recipes:
        cfg = config_from_dict(config_to_dict(base), overrides) if overrides else base
        if cfg.ppo.symmetry not in ("none", "loss") and any(k == "ppo.symmetry" for k, _ in overrides):
            raise ConfigError("ppo.symmetry", f"members differ between none and loss only, got {cfg.ppo.symmetry!r}")
        for s in seeds:
            seeded = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, seed=s))
            out.append(Member(name, tuple(overrides), s, seeded))
    return out


def program_config(base: Config, population: Sequence[Member]) -> Config:
    """The config the population's training step is built from: ``base``, with the symmetry loss on when any
    member asks for it."""
    if base.ppo.symmetry != "loss" and any(m.config.ppo.symmetry == "loss" for m in population):
        return dataclasses.replace(base, ppo=dataclasses.replace(base.ppo, symmetry="loss"))
    return base


def traced_values(program: Config, population: Sequence[Member]) -> dict[str, np.ndarray] | None:
    """Each member's PPO values, ``(S,)`` float32 arrays (a member without the symmetry loss in a population
    that computes it: weight 0); None when every member's equal the program's (a seed study: the learner of
    ``train.py``, unchanged)."""
    rows = []
    for m in population:
        values = {k: float(getattr(m.config.ppo, k)) for k in PPO_TRACED}
        if program.ppo.symmetry == "loss" and m.config.ppo.symmetry != "loss":
            values["symmetry_coef"] = 0.0
        rows.append(values)
    if all(r == {k: float(getattr(program.ppo, k)) for k in PPO_TRACED} for r in rows):
        return None
    return {k: np.array([r[k] for r in rows], np.float32) for k in PPO_TRACED}


def describe(member: Member) -> str:
    """``ppo.policy_std_scale=0.4, ppo.symmetry=loss`` (``as configured`` for none)."""
    return ", ".join(f"{k}={v}" for k, v in member.overrides) or "as configured"
