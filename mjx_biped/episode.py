"""One episode's rules, written once for MJX (jax.numpy, inside jit) and C MuJoCo (NumPy).

- :func:`control_target`: action -> PD position targets (SPEC section 2).
- :func:`step_rules`: after one control step, what happened (fall, touches,
  arrival), whether the episode ends (termination, truncation) and, when it
  ends, its one outcome (SPEC section 6, 8).
- :func:`new_stats` / :func:`update_stats`: per-episode statistics, and
  :func:`summarize` the rates over episodes, for training logs, the batched
  MJX rollout and the C-MuJoCo rollout alike.

Every episode ends as exactly one of :data:`OUTCOMES`:

- ``collision``: an obstacle was touched (it ends the episode unless
  ``termination.obstacle_contact`` is off; then it still decides the outcome);
- ``fall``: base height out of [min_height, max_height], a non-finite state
  (the simulation diverged), or legs crossing when that ends the episode
  (which of them: :data:`FALL_CAUSES`, reported beside the outcome);
- ``success``: the time limit came with the base inside ``success_radius`` of
  the destination, where it has been ever since it first got there: a robot
  that walks on past its destination has not arrived;
- ``timeout``: the time limit came otherwise.

``reached`` (first arrival, whatever came after) and the time of that arrival
are reported beside the outcome. Only elementwise operators are used, so the
same code runs on NumPy scalars, NumPy arrays and jax arrays.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

OUTCOMES = ("success", "collision", "fall", "timeout")
SUCCESS, COLLISION, FALL, TIMEOUT = range(4)
RUNNING = -1
# what ended a fall; "base low" is a robot on the ground, "legs crossing" one still standing
FALL_CAUSES = ("base low", "base high", "diverged", "legs crossing")
BASE_LOW, BASE_HIGH, DIVERGED, LEGS_CROSSING = range(4)
NO_FALL = -1
FALL_CAUSE_KEYS = tuple(c.replace(" ", "_") for c in FALL_CAUSES)  # in metric names and csv columns


def control_target(action, prev_action, default_pose, sim, xp=np):
    """q* = q_half_sitting + action_scale * (s a_t + (1 - s) a_{t-1}), actions clipped to [-1, 1].

    ``s`` = ``sim.target_smoothing``; ``prev_action`` is the previous step's clipped action.
    """
    action = xp.clip(action, -1.0, 1.0)
    smoothed = sim.target_smoothing * action + (1.0 - sim.target_smoothing) * prev_action
    return default_pose + sim.action_scale * smoothed


class Flags(NamedTuple):
    """What an episode remembers between steps."""

    collided: Any  # an obstacle has been touched
    reached: Any  # the base has been inside the success radius
    left: Any  # it was outside again after first getting there
    reach_step: Any  # control step count at first arrival, -1 before


def initial_flags(xp=np, shape=()) -> Flags:
    false = xp.zeros(shape, dtype=bool)
    return Flags(false, false, false, xp.full(shape, -1, dtype=np.int32))


class StepResult(NamedTuple):
    flags: Flags  # after this step
    fall: Any
    self_collision: Any  # legs touching at this step
    collision: Any  # an obstacle touched at this step
    terminated: Any  # the episode ends early now
    truncated: Any  # the time limit ends it now
    done: Any
    outcome: Any  # one of SUCCESS..TIMEOUT when done, RUNNING before
    fall_cause: Any  # index into FALL_CAUSES when this step ends the episode as a fall would, else NO_FALL


def fall_cause(base_z, finite, self_hit, tcfg, xp=np):
    """Which of :data:`FALL_CAUSES` makes this step a fall, :data:`NO_FALL` if none: the first that holds of
    a non-finite state, base_z < min_height, base_z > max_height, legs touching (if ``tcfg.self_collision``)."""
    legs = xp.asarray(self_hit, dtype=bool) & bool(tcfg.self_collision)
    code = xp.where(legs, LEGS_CROSSING, NO_FALL)
    code = xp.where(base_z > tcfg.max_height, BASE_HIGH, code)
    code = xp.where(base_z < tcfg.min_height, BASE_LOW, code)
    return xp.where(~xp.asarray(finite, dtype=bool), DIVERGED, code).astype(np.int32)


def step_rules(flags: Flags, step_count, base_z, finite, self_hit, obstacle_hit, distance, env_cfg,
               xp=np) -> StepResult:  # fmt: skip
    """The rules after one control step.

    ``step_count``: control steps taken, this one included; ``distance``: base to destination (m);
    ``env_cfg``: an :class:`~mjx_biped.config.EnvConfig` (termination limits, success radius, length).
    """
    tcfg = env_cfg.termination
    finite, self_hit, obstacle_hit = (xp.asarray(v, dtype=bool) for v in (finite, self_hit, obstacle_hit))
    cause = fall_cause(base_z, finite, self_hit, tcfg, xp)
    failed = cause != NO_FALL
    fall = failed & (cause != LEGS_CROSSING)  # the base out of bounds or a diverged state
    collided = flags.collided | obstacle_hit
    inside = distance < env_cfg.scenario.success_radius
    first = inside & ~flags.reached
    new_flags = Flags(
        collided=collided,
        reached=flags.reached | inside,
        left=flags.left | (flags.reached & ~inside),
        reach_step=xp.where(first, step_count, flags.reach_step).astype(np.int32),
    )
    terminated = failed | (obstacle_hit if tcfg.obstacle_contact else False)
    truncated = (step_count >= env_cfg.episode_length) & ~terminated
    done = terminated | truncated
    arrived = new_flags.reached & ~new_flags.left
    final = xp.where(collided, COLLISION, xp.where(failed, FALL, xp.where(arrived, SUCCESS, TIMEOUT)))
    outcome = xp.where(done, final, RUNNING).astype(np.int32)
    return StepResult(new_flags, fall, self_hit, obstacle_hit, terminated, truncated, done, outcome, cause)


# ------------------------------------------------------------------ statistics

STAT_KEYS = ("return", "length", "outcome", "fall_cause", "reached", "time_to_reach_s", "final_distance",
             "min_clearance", "start_distance")  # fmt: skip


def new_stats(distance, clearance, xp=np) -> dict[str, Any]:
    """Statistics of an episode that has not taken a step (``distance``, ``clearance`` at its start)."""
    zero = xp.zeros_like(xp.asarray(distance, dtype=np.float32))
    return {
        "return": zero,
        "length": zero,
        "outcome": xp.full(zero.shape, RUNNING, dtype=np.int32),
        "fall_cause": xp.full(zero.shape, NO_FALL, dtype=np.int32),
        "reached": xp.zeros(zero.shape, dtype=bool),
        "time_to_reach_s": xp.full(zero.shape, np.nan, dtype=np.float32),
        "final_distance": zero + distance,
        "min_clearance": zero + clearance,
        "start_distance": zero + distance,
    }


def update_stats(stats: dict, outcome, cause, flags: Flags, reward, distance, clearance, dt: float,
                 xp=np) -> dict[str, Any]:  # fmt: skip
    """Statistics after one more step: its outcome code, fall cause and flags (:func:`step_rules`), reward,
    distance to the destination and clearance to the obstacles after it; ``dt`` the control step (s)."""
    reach = flags.reach_step
    return {
        "return": stats["return"] + reward,
        "length": stats["length"] + 1.0,
        "outcome": xp.asarray(outcome, dtype=np.int32),
        "fall_cause": xp.asarray(cause, dtype=np.int32),
        "reached": flags.reached,
        "time_to_reach_s": xp.where(reach >= 0, reach * dt, np.nan).astype(np.float32),
        "final_distance": xp.asarray(distance, dtype=np.float32),
        "min_clearance": xp.minimum(stats["min_clearance"], clearance),
        "start_distance": stats["start_distance"],
    }


def progress_share(start_distance, final_distance, xp=np):
    """clip(1 - d_end / d_start, 0, 1): the share of the way to the destination an episode covered (1 at it).

    A score that does not depend on the reward or on how far the destination was, so members of a
    population trained on other rewards and layouts compare on it (mjx_biped.culling).
    """
    return xp.clip(1.0 - final_distance / xp.maximum(start_distance, 1e-6), 0.0, 1.0)


def falls_by_cause(outcome, cause, xp=np) -> dict[str, Any]:
    """Per episode, for each of :data:`FALL_CAUSE_KEYS`: ended as a fall, by that cause (an episode that
    collided as it fell is a collision, with no fall cause)."""
    fell = xp.asarray(outcome) == FALL
    return {k: fell & (xp.asarray(cause) == i) for i, k in enumerate(FALL_CAUSE_KEYS)}


def outcome_flags(outcome, cause, xp=np) -> dict[str, Any]:
    """Per episode: which of :data:`OUTCOMES` it ended as (exactly one is true) and, keyed
    ``fall/<cause>``, :func:`falls_by_cause`; what training statistics and evaluations average."""
    outcome = xp.asarray(outcome)
    flags = {name: outcome == code for code, name in enumerate(OUTCOMES)}
    flags.update({f"fall/{k}": v for k, v in falls_by_cause(outcome, cause, xp).items()})
    return flags


def outcome_names(codes) -> list[str]:
    return [OUTCOMES[int(c)] if 0 <= int(c) < len(OUTCOMES) else "running" for c in np.ravel(codes)]


def summarize(stats: dict[str, Any]) -> dict[str, Any]:
    """Rates and means over finished episodes (per-episode arrays of STAT_KEYS), as plain numbers.

    Rates of the four outcomes add up to 1; ``fall_causes`` splits ``fall_rate`` by
    :data:`FALL_CAUSES`; ``reached_rate`` counts first arrivals; the time to arrival is averaged over
    the episodes that arrived. Means of nothing are None (JSON null).
    """
    s = {k: np.asarray(stats[k]) for k in STAT_KEYS if k in stats}  # C MuJoCo computes no reward: no return
    n = int(s["outcome"].size)
    if np.any(s["outcome"] == RUNNING):
        raise ValueError("summarize() got an episode that has not ended")

    def mean(x):
        return float(np.mean(x)) if np.size(x) else None

    out: dict[str, Any] = {"episodes": n}
    for code, name in enumerate(OUTCOMES):
        out[f"{name}_rate"] = mean(s["outcome"] == code)
    if "fall_cause" in s:
        by_cause = falls_by_cause(s["outcome"], s["fall_cause"]).values()
        out["fall_causes"] = {c: mean(v) for c, v in zip(FALL_CAUSES, by_cause)}
    out["reached_rate"] = mean(s["reached"])
    out["mean_time_to_reach_s"] = mean(s["time_to_reach_s"][s["reached"]])
    if "return" in s:
        out["mean_return"] = mean(s["return"])
    out["mean_length"] = mean(s["length"])
    out["mean_final_distance"] = mean(s["final_distance"])
    if "start_distance" in s:
        out["mean_progress"] = mean(progress_share(s["start_distance"], s["final_distance"]))
    return out


def outcome_line(rates: dict) -> str:
    """``success 0.90 | collision 0.05 | fall 0.05 (base low 0.04, legs crossing 0.01) | timeout 0.00 | reached 1.00``
    from :func:`summarize` (the fall's causes where it reports them)."""
    parts = []
    for n in (*OUTCOMES, "reached"):
        rate = rates.get(f"{n}_rate")
        if rate is None:
            continue
        causes = rates.get("fall_causes") if n == "fall" else None
        why = ", ".join(f"{c} {v:.2f}" for c, v in (causes or {}).items() if v)
        parts.append(f"{n} {rate:.2f}" + (f" ({why})" if why else ""))
    return " | ".join(parts)
