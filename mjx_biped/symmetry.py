"""Mirror symmetry in PPO (``ppo.symmetry``): a symmetry loss, mirrored samples, and the asymmetry statistic.

- ``loss`` (Yu, Turk and Liu 2018, "Learning Symmetric and Low-Energy Locomotion"): the PPO loss plus
  ``symmetry_coef * mean((mu(M_o o) - M_a mu(o))^2)`` over the minibatch, with ``mu`` the policy's
  pre-tanh mean. tanh is odd and ``M_a`` a signed permutation, so this also makes the squashed mean
  action symmetric. Both branches carry gradients, as in the paper.
- ``augment`` (mirrored samples, as in Mittal et al. 2024): every transition of the batch is added once
  more in the mirrored world (observations, actions, same rewards and ends), its behaviour probability
  taken as its original's (exact for a symmetric behaviour policy, and what keeps PPO's ratio bounded);
  the observation normaliser sees both halves and so becomes symmetric too.

The asymmetry of a policy is ``mean |pi(M_o o) - M_a pi(o)|`` of its deterministic action (each entry in
[-1, 1]), reported every training call as ``loss/asymmetry`` whatever the setting.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from mjx_biped import mirror


class Maps:
    """The signed permutations of one policy's observation and action (static NumPy arrays)."""

    def __init__(self, obs_mode: str, num_obstacles: int, action_size: int):
        self.obs = mirror.observation_map(obs_mode, num_obstacles)
        self.act = mirror.action_map()
        self.out = mirror.policy_output_map(action_size)
        self.action_size = action_size

    def loc(self, logits: jax.Array) -> jax.Array:
        """The pre-tanh mean (first ``action_size`` outputs) of the tanh-Gaussian's parameters."""
        return logits[..., : self.action_size]


def symmetry_loss(policy_apply: Callable, normalizer, policy_params, obs: jax.Array, maps: Maps) -> jax.Array:
    """mean((mu(M_o o) - M_a mu(o))^2) over a batch of observations (pre-tanh units)."""
    logits = policy_apply(normalizer, policy_params, obs)
    return _mirror_error(logits, policy_apply(normalizer, policy_params, maps.obs(obs, jnp)), maps)


def _mirror_error(logits: jax.Array, mirrored: jax.Array, maps: Maps) -> jax.Array:
    """mean((mu_mirrored - M_a mu)^2) of the policy's outputs on observations and on their mirror."""
    return jnp.mean((maps.loc(mirrored) - maps.act(maps.loc(logits), jnp)) ** 2)


def with_symmetry_loss(loss_fn: Callable, networks, maps: Maps, coef: float) -> Callable:
    """``loss_fn`` (Brax's PPO loss, taking ``ppo_network``) plus ``coef`` times :func:`symmetry_loss` on its batch.

    The policy runs once on the batch and its mirror together, and Brax's loss is handed those logits (a
    policy network whose apply returns them), so the PPO and symmetry terms share one forward and one backward
    pass of ``mu(o)``: the same loss and gradient as three separate passes, at two thirds of the policy's work
    (on a 2-core CPU the symmetry loss was 23 % of a training iteration).
    """

    def loss(params, normalizer, data, rng):
        obs = data.observation
        both = networks.policy_network.apply(normalizer, params.policy, jnp.concatenate([obs, maps.obs(obs, jnp)]))
        logits, mirrored = both[: obs.shape[0]], both[obs.shape[0] :]
        time_major = jnp.swapaxes(logits, 0, 1)  # Brax puts time first before it applies the policy

        def apply(_normalizer, _params, seen):
            if seen.shape != time_major.shape[:-1] + seen.shape[-1:]:
                raise ValueError(f"the PPO loss applied its policy to {seen.shape}, not the batch's observations")
            return time_major

        shared = networks.replace(policy_network=dataclasses.replace(networks.policy_network, apply=apply))
        total, metrics = loss_fn(params, normalizer, data, rng, ppo_network=shared)
        sym = _mirror_error(logits, mirrored, maps)
        return total + coef * sym, {**metrics, "total_loss": total + coef * sym, "symmetry_loss": sym}

    return loss


def mirrored_transitions(data, maps: Maps) -> object:
    """The batch's transitions in the mirrored world (a Brax ``Transition``, same shapes).

    The reference log-probability (PPO's ratio denominator) of a mirrored action is its original's under
    the behaviour policy, and its distribution parameters are the mirrored ones: exact for a symmetric
    behaviour policy. The mirrored action's own probability under the behaviour policy is not used: for
    an asymmetric policy it can lie far in the tail, and the ratio against it exploded within a few
    iterations on a CPU trial (policy loss 1e13, then NaN).
    """
    pe = data.extras["policy_extras"]
    extras = dict(data.extras)
    extras["policy_extras"] = {**pe, "raw_action": maps.act(pe["raw_action"], jnp),
                               "distribution_params": maps.out(pe["distribution_params"], jnp)}  # fmt: skip
    obs, nxt = maps.obs(data.observation, jnp), maps.obs(data.next_observation, jnp)
    return data._replace(observation=obs, next_observation=nxt, action=maps.act(data.action, jnp), extras=extras)


def with_mirror(obs: jax.Array, maps: Maps) -> jax.Array:
    """Observations (leading axis: sequences) followed by their mirrors."""
    return jnp.concatenate([obs, maps.obs(obs, jnp)], axis=0)


def augment(data, maps: Maps) -> object:
    """``data`` (leading axis: sequences) followed by its mirror: twice the sequences."""
    mirrored = mirrored_transitions(data, maps)
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=0), data, mirrored)


def asymmetry(act_fn: Callable, obs: jax.Array, maps: Maps) -> jax.Array:
    """mean |pi(M_o o) - M_a pi(o)| of a deterministic policy ``act_fn`` (actions in [-1, 1])."""
    return mirror.asymmetry(act_fn, obs, maps.obs, jnp)
