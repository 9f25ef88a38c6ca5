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

It follows Brax's ``Env`` interface (``reset``, ``step``, ``observation_size``,
``action_size``), so ``brax.training.agents.ppo.train(env, wrap_env=False)`` or
``acting.generate_unroll`` can drive it as well as our trainer.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_biped.batching import vmap_chunked
from mjx_biped.env import METRIC_KEYS, BipedEnv, EnvState

# per-episode statistics: return and length, sticky failure flags, success and
# distance at the end, closest approach, and the sum of every reward term
_FLAG_KEYS = ("distance_to_goal", "min_clearance", "success", "collision", "fall", "self_collision")
EPISODE_KEYS = (
    "return",
    "length",
    "success",
    "collision",
    "fall",
    "self_collision",
    "final_distance",
    "min_clearance",
    *[f"term/{k}" for k in METRIC_KEYS if k not in _FLAG_KEYS],
)


def _zeros_like_episode(batch_shape) -> dict[str, jax.Array]:
    return {k: jnp.zeros(batch_shape) for k in EPISODE_KEYS}


class TrainingWrapper:
    """A batch of ``BipedEnv`` with auto-reset and episode bookkeeping."""

    def __init__(self, env: BipedEnv, stagger: bool = False):
        self.env = env
        self.stagger = stagger
        # chunked on the CPU, where large batched LAPACK calls can deadlock (batching.py)
        self._reset = vmap_chunked(env.reset)
        self._step = vmap_chunked(env.step)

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

    def reset(self, rng: jax.Array) -> EnvState:
        """``rng``: (batch, 2) keys, one per env."""
        state = self._reset(rng)
        batch = rng.shape[:-1]
        info = dict(state.info)
        info["acc"] = _zeros_like_episode(batch)
        info["episode_metrics"] = _zeros_like_episode(batch)
        info["episode_done"] = jnp.zeros(batch)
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
        acc_prev = state.info["acc"]
        nstate = self._step(state, action)
        m = nstate.metrics
        acc = dict(acc_prev)
        acc["return"] = acc_prev["return"] + nstate.reward
        acc["length"] = acc_prev["length"] + 1.0
        for k in ("collision", "fall", "self_collision"):
            acc[k] = jnp.maximum(acc_prev[k], m[k])
        acc["success"] = m["success"]
        acc["final_distance"] = m["distance_to_goal"]
        first = acc_prev["length"] == 0
        acc["min_clearance"] = jnp.where(
            first, m["min_clearance"], jnp.minimum(acc_prev["min_clearance"], m["min_clearance"])
        )
        for k in EPISODE_KEYS:
            if k.startswith("term/"):
                acc[k] = acc_prev[k] + m[k[5:]]
        done = nstate.done > 0
        counted = done & (state.info["partial"] == 0)

        def pick(new, old):
            d = done.reshape(done.shape + (1,) * (new.ndim - done.ndim))
            return jnp.where(d, new, old)

        episode_metrics = {k: jnp.where(counted, acc[k], state.info["episode_metrics"][k]) for k in EPISODE_KEYS}
        acc = {k: jnp.where(done, 0.0, v) for k, v in acc.items()}

        keys = jax.vmap(lambda k: jax.random.split(k)[1])(nstate.rng)
        fresh = self._reset(keys)
        # the reset state carries on; reward, done, metrics describe the step just taken
        merged = jax.tree.map(pick, fresh.replace(info=nstate.info), nstate)
        info = dict(nstate.info)
        info["acc"] = acc
        info["episode_metrics"] = episode_metrics
        info["episode_done"] = counted.astype(jnp.float32)
        info["partial"] = jnp.where(done, 0.0, state.info["partial"])
        return merged.replace(reward=nstate.reward, done=nstate.done, metrics=nstate.metrics, info=info)
