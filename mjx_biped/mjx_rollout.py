"""Batched episodes in MJX with a fixed policy (evaluation inside JAX).

One compiled ``lax.scan`` over the episode, vmapped over episodes; each
episode's statistics (:mod:`mjx_biped.episode`, the same as the C-MuJoCo
rollout's) freeze at its end. Used by the trainer's periodic evaluation and
by the MJX side of the MJX-vs-MuJoCo report.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from mjx_biped import episode
from mjx_biped.env import BipedEnv
from mjx_biped.scenario import Scenario
from mjx_biped.task import Task

PolicyFn = Callable[[jax.Array], jax.Array]  # (batch, obs) -> (batch, 12)


def run_episodes(
    env: BipedEnv,
    policy_fn: PolicyFn,
    keys: jax.Array,
    scenarios: Scenario | None = None,
    record_path: bool = False,
    task: Task | None = None,
    tasks: Task | None = None,
) -> dict[str, jax.Array]:
    """Run one episode per key (and per scenario, if given, batched on axis 0).

    ``task``: unbatched task values to draw and reward the episodes with (default: the config's);
    ``tasks``: instead, one per episode (batched on axis 0: a population's members each on its own).
    Returns per-episode arrays of :data:`mjx_biped.episode.STAT_KEYS` (outcome codes, reached,
    time_to_reach_s, ...), and path_xy (T + 1, B, 2) with ``record_path``.
    """
    batch = keys.shape[0]
    if env.impl == "warp" and batch > env.max_worlds:
        raise ValueError(f"{batch} episodes at once, but this env was built for at most {env.max_worlds} "
                         "(impl=warp sizes its contact buffer by it): BipedEnv(cfg, max_worlds=...)")  # fmt: skip
    if tasks is None:
        task = env.default_task() if task is None else task
        tasks = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + jnp.shape(x)), task)
    state = env.batched(env.reset)(keys, scenarios, tasks)
    stats0 = episode.new_stats(state.metrics["distance_to_goal"], state.metrics["min_clearance"], jnp)
    step = env.batched(env.step)

    def body(carry, _):
        state, st = carry
        nstate = step(state, policy_fn(state.obs))
        m = nstate.metrics
        alive = st["outcome"] == episode.RUNNING
        new = episode.update_stats(st, m["outcome"], m["fall_cause"], nstate.flags, nstate.reward,
                                   m["distance_to_goal"], m["min_clearance"], env.dt, jnp)  # fmt: skip
        st = jax.tree.map(lambda a, b: jnp.where(alive, a, b), new, st)
        path = nstate.pipeline_state.qpos[:, 0:2] if record_path else None
        return (nstate, st), path

    (_, stats), path = jax.lax.scan(body, (state, stats0), None, length=env.config.episode_length)
    if record_path:
        start = state.pipeline_state.qpos[None, :, 0:2]
        stats["path_xy"] = jnp.concatenate([start, path], axis=0)
    return stats


def evaluation_rates(stats: dict[str, jax.Array], num_groups: int = 1) -> dict[str, jax.Array]:
    """Outcome rates (success, collision, fall, ...), reached rate, mean return, length and progress share.

    With ``num_groups`` > 1 the episodes interleave groups (episode ``i`` is group ``i % num_groups``, as
    the seed-batched trainer lays them out) and every value has one entry per group.
    """
    mean = lambda x: jnp.mean(jnp.reshape(x, (-1, num_groups)), axis=0).squeeze()  # noqa: E731
    ends = episode.outcome_flags(stats["outcome"], stats["fall_cause"], jnp)
    out = {k: mean(v) for k, v in ends.items()}
    out.update(
        reached=mean(stats["reached"]),
        **{k: mean(stats[k]) for k in ("return", "length")},
        progress=mean(episode.progress_share(stats["start_distance"], stats["final_distance"], jnp)),
    )
    return out
