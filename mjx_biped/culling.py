"""Stopping the members of a population that have clearly lost, so that its budget goes to those that can win.

A screen of recipes x seeds spends the same env steps on every member. Learning curves part early: in
the every-seed-arrives screen 3 the seeds that settled before the first obstacle were 1.4-2.0 m from the
destination at half the budget, those that went on to arrive 0.4-1.2 m (RESULTS.md). At each of the
rule's checkpoints (shares of the budget), every member is scored on the study's own evaluation, and the
members whose score lies more than ``margin`` below the leader's stop there; the others train on, faster
(a smaller batch), to the end.

The score (:data:`SCORES`) is the evaluation's mean progress share (:func:`mjx_biped.episode.progress_share`,
how much of the way to the destination an episode covered, in [0, 1]), or its mean with the success rate.
Neither depends on the reward, so members trained on other rewards and layouts compare on it, and progress
parts the members long before any succeeds. Success in the score stops late learners: replayed over
screens 3 and 4 (benchmarks/cull_replay.py, RESULTS.md) it stopped members that went on to arrive, where
progress alone did not. Pure functions over plain numbers: :func:`replay` runs the same rule over a
finished study's logged curves.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

from mjx_biped.config_rules import ConfigError


@dataclasses.dataclass(frozen=True)
class CullRule:
    """When and how far behind a member may be before it stops."""

    at: tuple[float, ...]  # shares of the budget (0, 1) at which members are judged, increasing
    margin: float = 0.3  # a member stops when its score is more than this below the leader's
    keep: int = 1  # at least this many members train on
    on: str = "progress"  # the score (:data:`SCORES`)

    def __post_init__(self):
        if not self.at or any(not 0.0 < a < 1.0 for a in self.at) or list(self.at) != sorted(set(self.at)):
            raise ConfigError("--cull-at", f"shares of the budget in (0, 1), increasing, got {list(self.at)}")
        if not 0.0 < self.margin <= 1.0:
            raise ConfigError("--cull-margin", f"must be in (0, 1] (scores are in [0, 1]), got {self.margin}")
        if self.keep < 1:
            raise ConfigError("--cull-keep", f"must be >= 1, got {self.keep}")
        if self.on not in SCORES:
            raise ConfigError("--cull-on", f"one of {list(SCORES)}, got {self.on!r}")

    def score(self, success: float, progress: float) -> float:
        """The member's score from its evaluation's success rate and mean progress share (:data:`SCORES`)."""
        return SCORES[self.on](float(success), float(progress))


# progress: the share of the way covered (a member that stands before an obstacle scores low, one that
# arrives late does not); both: (success + progress) / 2, which also ranks the members that already arrive
SCORES = {"progress": lambda success, progress: progress, "both": lambda success, progress: 0.5 * (success + progress)}


def lagging(scores: Sequence[float], rule: CullRule) -> list[int]:
    """The indices of ``scores`` that stop: more than ``rule.margin`` below the best, the worst first to go,
    with at least ``rule.keep`` members kept (the best ones)."""
    best = max(scores)
    behind = sorted((s, i) for i, s in enumerate(scores) if s < best - rule.margin)
    room = max(0, len(scores) - rule.keep)
    return sorted(i for _, i in behind[:room])


def checkpoint_due(rule: CullRule, done: int, steps: int, target: int) -> bool:
    """Whether a judgement is due at ``steps`` of ``target`` env steps, ``done`` of the rule's points passed."""
    return done < len(rule.at) and steps >= rule.at[done] * target


def points_passed(rule: CullRule, steps: int, target: int) -> int:
    """How many of the rule's points lie at or before ``steps`` (a judgement covers every point it passed)."""
    return sum(steps >= a * target for a in rule.at)


def replay(curves: Mapping[str, Sequence[tuple[int, float]]], target: int, rule: CullRule) -> dict:
    """The rule run over finished curves: ``curves`` maps each member to its (env steps, score) points in
    order, ``target`` the env steps each was to train. Returns when each member would have stopped (None:
    never), the member env steps it would have saved and their share of the whole budget."""
    stopped: dict[str, int | None] = {m: None for m in curves}
    done = 0
    times = sorted({s for pts in curves.values() for s, _ in pts})
    for t in times:
        if not checkpoint_due(rule, done, t, target):
            continue
        done = points_passed(rule, t, target)
        alive = [m for m in curves if stopped[m] is None]
        now = [_at(curves[m], t) for m in alive]
        for k in lagging(now, rule):
            stopped[alive[k]] = t
    saved = sum(target - t for t in stopped.values() if t is not None)
    return {"stopped_at": stopped, "saved_env_steps": saved, "saved_share": saved / (target * len(curves))}


def _at(points: Sequence[tuple[int, float]], t: int) -> float:
    """The last score logged at or before ``t`` (0 before the first)."""
    last = 0.0
    for s, v in points:
        if s > t:
            break
        last = v
    return last
