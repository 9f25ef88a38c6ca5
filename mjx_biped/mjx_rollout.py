"""Batched episodes in MJX with a fixed policy (evaluation inside JAX).

One compiled ``lax.scan`` over the episode, vmapped over episodes; each
episode's statistics freeze at its first ``done``. Used by the trainer's
periodic evaluation and by the MJX side of the MJX-vs-MuJoCo report.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from mjx_biped.batching import vmap_chunked
from mjx_biped.env import BipedEnv
from mjx_biped.scenario import Scenario

PolicyFn = Callable[[jax.Array], jax.Array]  # (batch, obs) -> (batch, 12)


def run_episodes(
    env: BipedEnv,
    policy_fn: PolicyFn,
    keys: jax.Array,
    scenarios: Scenario | None = None,
    record_path: bool = False,
) -> dict[str, jax.Array]:
    """Run one episode per key (and per scenario, if given, batched on axis 0).

    Returns per-episode arrays: success, collision, fall, self_collision,
    length (steps), return, time_to_goal (s, NaN when not reached),
    final_distance, min_clearance; and path_xy (T, B, 2) with ``record_path``.
    """
    if scenarios is None:
        state = vmap_chunked(env.reset)(keys)
    else:
        state = vmap_chunked(env.reset)(keys, scenarios)
    batch = keys.shape[0]
    zeros = jnp.zeros((batch,))
    stats0 = {
        "alive": jnp.ones((batch,), bool),
        "success": zeros, "collision": zeros, "fall": zeros, "self_collision": zeros,
        "length": zeros, "return": zeros,
        "time_to_goal": jnp.full((batch,), jnp.nan),
        "final_distance": state.metrics["distance_to_goal"],
        "min_clearance": state.metrics["min_clearance"],
    }  # fmt: skip
    step = vmap_chunked(env.step)

    def body(carry, _):
        state, st = carry
        nstate = step(state, policy_fn(state.obs))
        m, alive = nstate.metrics, st["alive"]
        upd = lambda new, old: jnp.where(alive, new, old)
        st = dict(st)
        st["success"] = upd(m["success"], st["success"])
        for k in ("collision", "fall", "self_collision"):
            st[k] = upd(jnp.maximum(st[k], m[k]), st[k])
        st["length"] = st["length"] + alive
        st["return"] = st["return"] + jnp.where(alive, nstate.reward, 0.0)
        newly = alive & (m["success"] > 0) & jnp.isnan(st["time_to_goal"])
        st["time_to_goal"] = jnp.where(newly, nstate.step_count * env.dt, st["time_to_goal"])
        st["final_distance"] = upd(m["distance_to_goal"], st["final_distance"])
        st["min_clearance"] = upd(jnp.minimum(m["min_clearance"], st["min_clearance"]), st["min_clearance"])
        st["alive"] = alive & (nstate.done == 0)
        path = nstate.pipeline_state.qpos[:, 0:2] if record_path else None
        return (nstate, st), path

    (_, stats), path = jax.lax.scan(body, (state, stats0), None, length=env.config.episode_length)
    stats.pop("alive")
    if record_path:
        start = state.pipeline_state.qpos[None, :, 0:2]
        stats["path_xy"] = jnp.concatenate([start, path], axis=0)
    return stats


def summarize(stats: dict[str, jax.Array]) -> dict[str, float]:
    """Rates and means over episodes, as plain floats."""
    import numpy as np

    s = {k: np.asarray(v) for k, v in stats.items() if k != "path_xy"}
    reached = ~np.isnan(s["time_to_goal"])
    return {
        "episodes": int(len(s["success"])),
        "success_rate": float(np.mean(s["success"])),
        "collision_rate": float(np.mean(s["collision"])),
        "fall_rate": float(np.mean(s["fall"])),
        "mean_return": float(np.mean(s["return"])),
        "mean_length": float(np.mean(s["length"])),
        "mean_time_to_goal_s": float(np.mean(s["time_to_goal"][reached])) if reached.any() else float("nan"),
        "mean_final_distance": float(np.mean(s["final_distance"])),
    }
