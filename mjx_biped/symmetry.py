"""Mirror symmetry in PPO (``ppo.symmetry``): a symmetry loss, mirrored samples, and the asymmetry statistic.

- ``loss`` (Yu, Turk and Liu 2018, "Learning Symmetric and Low-Energy Locomotion"): the PPO loss plus
  ``symmetry_coef * mean((mu(M_o o) - M_a mu(o))^2)`` over the minibatch, with ``mu`` the policy's
  pre-tanh mean. tanh is odd and ``M_a`` a signed permutation, so this also makes the squashed mean
  action symmetric. Both branches carry gradients, as in the paper.
- ``augment`` (mirrored samples, as in Mittal et al. 2024): every transition of the batch is added once
  more in the mirrored world (observations, actions, same rewards and ends). The reference log-probability
  of a mirrored action (the ratio's denominator) is the one the update starts from: the parameters that
  collected the batch, with the normaliser updated on both halves, which therefore becomes symmetric.

The asymmetry of a policy is ``mean |pi(M_o o) - M_a pi(o)|`` of its deterministic action (each entry in
[-1, 1]), reported every training call as ``loss/asymmetry`` whatever the setting.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from mjx_biped import mirror

MODES = ("none", "loss", "augment")


class Maps:
    """The signed permutations of one policy's observation and action (static NumPy arrays)."""

    def __init__(self, obs_mode: str, num_obstacles: int, action_size: int):
        self.obs = mirror.observation_map(obs_mode, num_obstacles)
        self.act = mirror.action_map()
        self.action_size = action_size

    def loc(self, logits: jax.Array) -> jax.Array:
        """The pre-tanh mean (first ``action_size`` outputs) of the tanh-Gaussian's parameters."""
        return logits[..., : self.action_size]


def symmetry_loss(policy_apply: Callable, normalizer, policy_params, obs: jax.Array, maps: Maps) -> jax.Array:
    """mean((mu(M_o o) - M_a mu(o))^2) over a batch of observations (pre-tanh units)."""
    mu = maps.loc(policy_apply(normalizer, policy_params, obs))
    mu_m = maps.loc(policy_apply(normalizer, policy_params, maps.obs(obs, jnp)))
    return jnp.mean((mu_m - maps.act(mu, jnp)) ** 2)


def with_symmetry_loss(loss_fn: Callable, policy_apply: Callable, maps: Maps, coef: float) -> Callable:
    """``loss_fn`` (Brax's PPO loss signature) plus ``coef`` times :func:`symmetry_loss` on its batch."""

    def loss(params, normalizer, data, rng):
        total, metrics = loss_fn(params, normalizer, data, rng)
        sym = symmetry_loss(policy_apply, normalizer, params.policy, data.observation, maps)
        return total + coef * sym, {**metrics, "total_loss": total + coef * sym, "symmetry_loss": sym}

    return loss


def mirrored_transitions(data, maps: Maps, behaviour_logits: Callable, distribution) -> object:
    """The batch's transitions in the mirrored world (a Brax ``Transition``, same shapes).

    ``behaviour_logits(obs)``: the policy the update starts from; it gives the mirrored actions'
    reference log-probabilities and distribution parameters.
    """
    obs_m = maps.obs(data.observation, jnp)
    pe = data.extras["policy_extras"]
    raw_m = maps.act(pe["raw_action"], jnp)
    logits = jax.lax.stop_gradient(behaviour_logits(obs_m))
    extras = dict(data.extras)
    extras["policy_extras"] = {**pe, "raw_action": raw_m, "log_prob": distribution.log_prob(logits, raw_m),
                               "distribution_params": logits}  # fmt: skip
    return data._replace(observation=obs_m, next_observation=maps.obs(data.next_observation, jnp),
                         action=maps.act(data.action, jnp), extras=extras)  # fmt: skip


def with_mirror(obs: jax.Array, maps: Maps) -> jax.Array:
    """Observations (leading axis: sequences) followed by their mirrors."""
    return jnp.concatenate([obs, maps.obs(obs, jnp)], axis=0)


def augment(data, maps: Maps, behaviour_logits: Callable, distribution) -> object:
    """``data`` (leading axis: sequences) followed by its mirror: twice the sequences."""
    mirrored = mirrored_transitions(data, maps, behaviour_logits, distribution)
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=0), data, mirrored)


def asymmetry(act_fn: Callable, obs: jax.Array, maps: Maps) -> jax.Array:
    """mean |pi(M_o o) - M_a pi(o)| of a deterministic policy ``act_fn`` (actions in [-1, 1])."""
    return mirror.asymmetry(act_fn, obs, maps.obs, jnp)
