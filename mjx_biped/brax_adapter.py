"""Brax-compatible training wrapper: vmap, fresh auto-reset, episode statistics.

Brax's stock auto-reset swaps in a cached first state, so every episode
would restart from the same few states. Here a finished env is reset with a
key drawn from its own state: new phase, pose noise and (for random layouts)
a new scenario every episode. The wrapper also accumulates per-episode sums
of the reward and its terms and publishes them in ``info`` when an episode
ends, which the trainer averages over finished episodes.

With ``stagger=True`` the first episode of each env starts at a random step
in ``[0, episode_length)`` (legged_gym does the same). Without it every env
starts in lockstep, and once a good policy survives all 400 steps they stay
in lockstep: each PPO batch then holds one slice of episode time, and the
episode statistics alternate between windows with and without completed
episodes (seen after a resume). The shortened first episodes are left out
of the statistics.

With obs_mode guided, the fresh episodes are drawn without their shortest way, and
only envs that start an episode are planned, at most one in :data:`PLAN_SHARE` of
the batch per step (planning costs about as much as a step of C MuJoCo on a CPU).
More starts in one step (the lockstep first episodes, a batch of falls) wait for
the next steps' slots and until then read the straight line as their way.

It follows Brax's ``Env`` interface (``reset``, ``step``, ``observation_size``,
``action_size``), so ``brax.training.agents.ppo.train(env, wrap_env=False)`` or
``acting.generate_unroll`` can drive it as well as our trainer.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_biped import episode, physics, rewards, shortest_path
from mjx_biped.env import PHYSICS_KEYS, BipedEnv, EnvState

# guided: plan at most batch / PLAN_SHARE starting episodes per step. The slots are planned every step, used or not:
# 8 (256 of 2048 envs) cost 12 % of the env's time on a 2-core CPU, 32 (64 slots) 5 %, while even episodes of
# 60 steps (random actions) start about 34 a step (RESULTS.md, 2026-12-24)
PLAN_SHARE = 32

# per-episode statistics published when an episode ends: return and length, the outcome (one-hot, exactly
# one is 1), the fall split by cause, first arrival and its time (0 where not reached), final distance,
# closest approach, the sum of every reward term
OUTCOME_KEYS = episode.OUTCOMES
_TERMS = (*rewards.LOCOMOTION_TERMS, *rewards.DISTANCE_TERMS)
EPISODE_KEYS = (
    "return", "length", *OUTCOME_KEYS, *[f"fall/{k}" for k in episode.FALL_CAUSE_KEYS], "reached",
    "time_to_reach_s", "final_distance", "min_clearance", *[f"term/{k}" for k in _TERMS],
)  # fmt: skip


class TrainingWrapper:
    """A batch of ``BipedEnv`` with auto-reset and episode bookkeeping."""

    def __init__(self, env: BipedEnv, stagger: bool = False):
        self.env = env
        self.stagger = stagger
        # chunked on the CPU with impl=jax, where large batched LAPACK calls can deadlock (batching.py)
        self._reset = env.batched(env.reset)
        self._fresh = env.batched(lambda k, t: env.reset(k, None, t, plan_way=False))
        self._step = env.batched(env.step)
        self._plan = env.batched(env.plan_way)

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def backend(self) -> str:
        return self.env.backend

    @property
    def unwrapped(self) -> BipedEnv:
        return self.env

    def reset(self, rng: jax.Array, task=None) -> EnvState:
        """``rng``: (batch, 2) keys, one per env; ``task``: batched task values (default: the config's)."""
        batch = rng.shape[:-1]
        if task is None:
            task = jax.tree.map(lambda x: jnp.broadcast_to(x, batch + x.shape), self.env.default_task())
        state = self._reset(rng, None, task)
        info = dict(state.info)
        info["stats"] = episode.new_stats(state.metrics["distance_to_goal"], state.metrics["min_clearance"], jnp)
        info["terms"] = {k: jnp.zeros(batch) for k in _TERMS}
        info["episode_metrics"] = {k: jnp.zeros(batch) for k in EPISODE_KEYS}
        info["episode_done"] = jnp.zeros(batch)
        info["physics"] = jnp.zeros(batch + (len(PHYSICS_KEYS),))
        info["partial"] = jnp.zeros(batch)
        if self.stagger:
            # reset keys are consumed by env.reset; fold in a constant for an independent draw
            n = self.env.config.episode_length
            start = jax.vmap(lambda k: jax.random.randint(jax.random.fold_in(k, 0x5EED), (), 0, n))(rng)
            start = start.astype(state.step_count.dtype)
            info["partial"] = (start > 0).astype(jnp.float32)
            state = state.replace(step_count=start)
        return state.replace(info=info)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        nstate = self._step(state, action)
        m = nstate.metrics
        stats = episode.update_stats(state.info["stats"], m["outcome"], m["fall_cause"], nstate.flags, nstate.reward,
                                     m["distance_to_goal"], m["min_clearance"], self.env.dt, jnp)  # fmt: skip
        terms = {k: state.info["terms"][k] + m[k] for k in _TERMS}
        done = nstate.done > 0
        counted = done & (state.info["partial"] == 0)
        ends = episode.outcome_flags(stats["outcome"], stats["fall_cause"], jnp)
        finished = {
            "return": stats["return"],
            "length": stats["length"],
            **{k: v.astype(jnp.float32) for k, v in ends.items()},
            "reached": stats["reached"].astype(jnp.float32),
            "time_to_reach_s": jnp.where(stats["reached"], stats["time_to_reach_s"], 0.0),
            "final_distance": stats["final_distance"],
            "min_clearance": stats["min_clearance"],
            **{f"term/{k}": v for k, v in terms.items()},
        }
        episode_metrics = {k: jnp.where(counted, finished[k], state.info["episode_metrics"][k]) for k in EPISODE_KEYS}

        # a finished env starts over with a key of its own and the task values it ran with
        keys = jax.vmap(lambda k: jax.random.split(k)[1])(nstate.rng)
        fresh = self._fresh(keys, nstate.task)

        def pick(new, old):
            d = done.reshape(done.shape + (1,) * (new.ndim - done.ndim))
            return jnp.where(d, new, old)

        rest = jax.tree.map(pick, fresh.replace(pipeline_state=None, info=None),
                            nstate.replace(pipeline_state=None, info=None))  # fmt: skip
        pipeline = physics.merge(done, fresh.pipeline_state, nstate.pipeline_state)
        blank = episode.new_stats(fresh.metrics["distance_to_goal"], fresh.metrics["min_clearance"], jnp)
        info = dict(nstate.info)
        info["stats"] = jax.tree.map(pick, blank, stats)
        info["terms"] = {k: jnp.where(done, 0.0, v) for k, v in terms.items()}
        info["episode_metrics"] = episode_metrics
        info["episode_done"] = counted.astype(jnp.float32)
        info["physics"] = jnp.stack([m[k] for k in PHYSICS_KEYS], axis=-1)
        info["partial"] = jnp.where(done, 0.0, state.info["partial"])
        # the reset state carries on; reward, done, metrics describe the step just taken
        out = rest.replace(pipeline_state=pipeline, reward=nstate.reward, done=nstate.done, metrics=nstate.metrics,
                           info=info)  # fmt: skip
        return out if out.way is None else self._plan_starts(out)

    def _plan_starts(self, state: EnvState) -> EnvState:
        """``state`` with the shortest way planned for up to batch / PLAN_SHARE of the episodes without one."""
        n = state.obs.shape[0]
        need = ~shortest_path.ready(state.way)
        idx = jnp.nonzero(need, size=max(1, -(-n // PLAN_SHARE)), fill_value=n)[0]  # n: a free slot, dropped
        take = lambda x: x.at[idx].get(mode="fill", fill_value=0)  # noqa: E731
        sc = jax.tree.map(take, state.scenario)
        way, obs = self._plan(sc, take(state.pipeline_state.qpos), take(state.obs), jax.tree.map(take, state.task))
        put = lambda full, part: full.at[idx].set(part, mode="drop")  # noqa: E731
        return state.replace(way=jax.tree.map(put, state.way, way), obs=put(state.obs, obs))
