"""One PPO iteration as pure functions: unroll the envs, then learn from the batch (no I/O).

Brax's PPO, assembled from its own parts (``acting.generate_unroll``,
``ppo_losses.compute_ppo_loss``, ``gradients.loss_and_pgrad``,
``running_statistics``). Everything here runs inside the trainer's
``shard_map`` over the device axis :data:`AXIS`: gradients and observation
statistics are averaged over it, as Brax does under ``pmap``.

Two shapes of one iteration:

- :func:`make_iteration`: one training state, one batch of envs (``train.py``).
- :func:`make_seed_iteration`: ``S`` training states stacked on a leading
  member axis, stepping one flat batch of ``S * E`` envs (member-fastest
  order: env ``g`` belongs to member ``g % S``), so that ``S`` small runs
  share the accelerator as one large one; each member learns from its own
  envs only, with its own PPO values where given (``hps``: the traced
  :data:`PPO_TRACED` values, per member, of :mod:`mjx_biped.recipes`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax
from jax.sharding import PartitionSpec as P

# before brax, which imports MJX too: physics imports it without its "Failed to import warp" prints
from mjx_biped import physics  # noqa: F401

# isort: split
from brax.training import acting, distribution, gradients
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks
from flax import linen

from mjx_biped import symmetry
from mjx_biped.brax_adapter import EPISODE_KEYS
from mjx_biped.config import Config
from mjx_biped.env import PHYSICS_KEYS

AXIS = "devices"
# PPO values the learner takes as traced inputs (per member of a population: mjx_biped.recipes)
PPO_TRACED = ("learning_rate", "entropy_cost", "clipping_epsilon", "policy_std_scale", "symmetry_coef")
ACTIVATIONS = {"relu": linen.relu, "swish": linen.swish, "tanh": linen.tanh, "elu": linen.elu}
EXTRAS = ("truncation", "episode_metrics", "episode_done", "physics")


class TrainState(NamedTuple):
    """Everything a resume needs (replicated over devices while training)."""

    params: ppo_losses.PPONetworkParams
    normalizer: running_statistics.RunningStatisticsState
    optimizer: optax.OptState
    rng: jax.Array


def make_networks(cfg: Config, obs_size: int, action_size: int) -> ppo_networks.PPONetworks:
    p = cfg.ppo
    normalize = running_statistics.normalize if p.normalize_observations else (lambda x, y: x)
    nets = ppo_networks.make_ppo_networks(
        obs_size,
        action_size,
        preprocess_observations_fn=normalize,
        policy_hidden_layer_sizes=tuple(p.policy_hidden),
        value_hidden_layer_sizes=tuple(p.value_hidden),
        activation=ACTIVATIONS[p.activation],
    )
    return with_std_scale(nets, action_size, p.policy_std_scale)


def with_std_scale(networks: ppo_networks.PPONetworks, action_size: int, scale) -> ppo_networks.PPONetworks:
    """``networks`` with Brax's own tanh-Gaussian, its std scaled by ``scale`` (1: the same distribution; a
    traced value for a population's member)."""
    dist = distribution.NormalTanhDistribution(action_size, var_scale=scale)
    return networks.replace(parametric_action_distribution=dist)


def make_optimizer(cfg: Config, learning_rate=None) -> optax.GradientTransformation:
    """Adam after global-norm clipping; ``learning_rate`` (default: the config's) may be traced: the state's
    structure does not depend on it."""
    lr = cfg.ppo.learning_rate if learning_rate is None else learning_rate
    return optax.chain(optax.clip_by_global_norm(cfg.ppo.max_grad_norm), optax.adam(lr))


def init_train_state(cfg: Config, networks: ppo_networks.PPONetworks, obs_size: int, optimizer, key) -> TrainState:
    k_policy, k_value, k_rng = jax.random.split(key, 3)
    params = ppo_losses.PPONetworkParams(
        policy=networks.policy_network.init(k_policy), value=networks.value_network.init(k_value)
    )
    normalizer = running_statistics.init_state(
        specs.Array((obs_size,), jnp.dtype("float32")), std_eps=cfg.ppo.obs_std_eps
    )
    return TrainState(params, normalizer, optimizer.init(params), k_rng)


def params_of(ts: TrainState) -> tuple:
    """(normaliser, policy, value): what inference and export take."""
    return (ts.normalizer, ts.params.policy, ts.params.value)


def static_values(cfg: Config) -> dict:
    """The config's :data:`PPO_TRACED` values (Python floats: a run of its own)."""
    return {k: getattr(cfg.ppo, k) for k in PPO_TRACED}


def loss_gradient(cfg: Config, networks, maps: symmetry.Maps, hp: dict | None = None) -> Callable:
    """Brax's PPO loss (GAE, clipped surrogate, value, entropy), with the symmetry loss when asked, and its
    gradient: ``grad_fn(params, normalizer, data, key) -> ((loss, metrics), grads)``; ``hp``: the
    :data:`PPO_TRACED` values (default: the config's)."""
    p, hp = cfg.ppo, hp or static_values(cfg)
    loss_fn = functools.partial(
        ppo_losses.compute_ppo_loss,
        entropy_cost=hp["entropy_cost"],
        discounting=p.discounting,
        reward_scaling=p.reward_scaling,
        gae_lambda=p.gae_lambda,
        clipping_epsilon=hp["clipping_epsilon"],
        normalize_advantage=p.normalize_advantage,
    )
    if p.symmetry == "loss":
        loss_fn = symmetry.with_symmetry_loss(loss_fn, networks, maps, hp["symmetry_coef"])
    else:
        loss_fn = functools.partial(loss_fn, ppo_network=networks)
    return gradients.loss_and_pgrad(loss_fn, pmap_axis_name=AXIS, has_aux=True)


def make_learner(cfg: Config, networks, optimizer, maps: symmetry.Maps, hp: dict | None = None) -> Callable:
    """``learn(ts, data, key) -> (ts, loss_metrics)``: normaliser update and minibatch SGD on one batch.

    ``data``: transitions (batch, T, ...). ``ts.rng`` is left as given. ``hp``: traced :data:`PPO_TRACED`
    values (a population's member) in place of the config's; ``networks`` and ``optimizer`` are then
    rebuilt around them.
    """
    p = cfg.ppo
    if hp is not None:
        networks = with_std_scale(networks, networks.parametric_action_distribution.param_size // 2,
                                  hp["policy_std_scale"])  # fmt: skip
        optimizer = make_optimizer(cfg, hp["learning_rate"])
    grad_fn = loss_gradient(cfg, networks, maps, hp)
    make_policy = ppo_networks.make_inference_fn(networks)
    augment = p.symmetry == "augment"  # each transition once more in the mirrored world

    def minibatch_step(carry, data, normalizer):
        opt_state, params, key = carry
        key, k_loss = jax.random.split(key)
        (_, metrics), grads = grad_fn(params, normalizer, data, k_loss)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (opt_state, optax.apply_updates(params, updates), key), metrics

    def sgd_step(carry, _, data, normalizer):
        opt_state, params, key = carry
        key, k_perm, k_grad = jax.random.split(key, 3)

        def shuffle(x):
            x = jax.random.permutation(k_perm, x)
            return x.reshape((p.num_minibatches, -1) + x.shape[1:])

        (opt_state, params, _), metrics = jax.lax.scan(
            functools.partial(minibatch_step, normalizer=normalizer),
            (opt_state, params, k_grad),
            jax.tree.map(shuffle, data),
        )
        return (opt_state, params, key), metrics

    def learn(ts: TrainState, data, key):
        normalizer = ts.normalizer
        if p.normalize_observations:
            seen = symmetry.with_mirror(data.observation, maps) if augment else data.observation
            normalizer = running_statistics.update(normalizer, seen, pmap_axis_name=AXIS)
        batch = symmetry.augment(data, maps) if augment else data
        (opt_state, params, _), loss_metrics = jax.lax.scan(
            functools.partial(sgd_step, data=batch, normalizer=normalizer),
            (ts.optimizer, ts.params, key),
            None,
            length=p.num_updates_per_batch,
        )
        loss_metrics = jax.tree.map(jnp.mean, loss_metrics)
        mode = make_policy((normalizer, params.policy, params.value), deterministic=True)
        loss_metrics["asymmetry"] = symmetry.asymmetry(lambda o: mode(o, key)[0], data.observation[:, 0], maps)
        return TrainState(params, normalizer, opt_state, ts.rng), loss_metrics

    return learn


def unroll(env, env_state, policy: Callable, key, unroll_length: int, unrolls: int):
    """``unrolls`` unrolls of ``unroll_length`` steps: (env_state, data (unrolls, T, envs, ...)).

    ``key``: one key, or ``(S, 2)`` keys, one per member of a population: ``policy`` then gets each step's
    ``(S, 2)`` keys, every member's split from its own stream, so that what a member explores does not depend
    on which other members train beside it (a culled population carries on as it would have)."""
    per_member = jnp.ndim(key) == 2
    split = _split_each if per_member else jax.random.split
    generate = _members_unroll if per_member else acting.generate_unroll

    def one(c, _):
        s, k = c
        k, k_next = split(k)
        s, data = generate(env, s, policy, k, unroll_length, extra_fields=EXTRAS)
        return (s, k_next), data

    (env_state, _), data = jax.lax.scan(one, (env_state, key), None, length=unrolls)
    return env_state, data


def _split_each(keys):
    """(S, 2) keys -> two (S, 2): each member's key split in two."""
    both = jax.vmap(jax.random.split)(keys)
    return both[:, 0], both[:, 1]


def _members_unroll(env, env_state, policy: Callable, keys, unroll_length: int, extra_fields=()):
    """brax's ``generate_unroll`` with one key per population member, each split on its own at every step."""

    def step(carry, _):
        state, k = carry
        k, k_next = _split_each(k)
        nstate, transition = acting.actor_step(env, state, policy, k, extra_fields=extra_fields)
        return (nstate, k_next), transition

    (final, _), data = jax.lax.scan(step, (env_state, keys), (), length=unroll_length)
    return final, data


def episode_sums(data) -> dict[str, jax.Array]:
    """Sums over the batch of the ended episodes' statistics, the step count and Warp's physics flags."""
    st = data.extras["state_extras"]
    ep_done, ep = st["episode_done"], st["episode_metrics"]
    sums = {k: jnp.sum(ep[k] * ep_done) for k in EPISODE_KEYS}
    sums["episodes"] = jnp.sum(ep_done)
    sums["steps"] = jnp.asarray(ep_done.size, jnp.float32)
    phys = jnp.sum(st["physics"].reshape(-1, len(PHYSICS_KEYS)), axis=0)
    sums.update({f"physics/{k}": phys[i] for i, k in enumerate(PHYSICS_KEYS)})
    return sums


def _env_ids(envs_per_device: int) -> jax.Array:
    """Global indices of this device's envs: exploration noise does not depend on the device split."""
    return jax.lax.axis_index(AXIS) * envs_per_device + jnp.arange(envs_per_device)


def make_collector(cfg: Config, networks, env, envs_per_device: int, unrolls: int) -> Callable:
    """``collect(ts, env_state, key) -> (env_state, data)``: an iteration's unrolls with the training state's
    policy, the transitions as the learner takes them, (unrolls * envs, T, ...)."""
    make_policy = ppo_networks.make_inference_fn(networks)

    def collect(ts: TrainState, env_state, key):
        env_ids = _env_ids(envs_per_device)
        sample = make_policy(params_of(ts))

        def policy(obs, k):
            return jax.vmap(sample)(obs, jax.vmap(lambda i: jax.random.fold_in(k, i))(env_ids))

        env_state, data = unroll(env, env_state, policy, key, cfg.ppo.unroll_length, unrolls)
        # (unrolls, T, envs, ...) -> (unrolls * envs, T, ...)
        data = jax.tree.map(lambda x: jnp.swapaxes(x, 1, 2), data)
        return env_state, jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), data)

    return collect


def make_iteration(cfg: Config, networks, optimizer, env, maps: symmetry.Maps, envs_per_device: int,
                   unrolls: int) -> Callable:  # fmt: skip
    """``iteration(ts, env_state) -> (ts, env_state, loss_metrics, episode sums)``: one PPO iteration."""
    learn = make_learner(cfg, networks, optimizer, maps)
    collect = make_collector(cfg, networks, env, envs_per_device, unrolls)

    def iteration(ts: TrainState, env_state):
        rng, k_unroll, k_sgd = jax.random.split(ts.rng, 3)
        env_state, data = collect(ts, env_state, k_unroll)
        ts, loss_metrics = learn(ts._replace(rng=rng), data, k_sgd)
        return ts, env_state, loss_metrics, episode_sums(data)

    return iteration


def make_seed_iteration(cfg: Config, networks, optimizer, env, maps: symmetry.Maps, envs_per_device: int,
                        unrolls: int, num_seeds: int, hps: dict | None = None) -> Callable:  # fmt: skip
    """The same iteration for ``num_seeds`` stacked training states over one flat env batch.

    ``envs_per_device`` counts every member's envs (a multiple of ``num_seeds``). Loss metrics and
    episode sums come back per member (leading axis ``num_seeds``). ``hps``: each member's
    :data:`PPO_TRACED` values, ``(num_seeds,)`` arrays (default: the config's for all).
    """
    S = num_seeds
    if hps is None:
        learn = jax.vmap(make_learner(cfg, networks, optimizer, maps))
        policies = lambda params, hp: ppo_networks.make_inference_fn(networks)(params)  # noqa: E731
    else:
        hps = {k: jnp.asarray(v, jnp.float32) for k, v in hps.items()}
        learner = lambda ts, data, key, hp: make_learner(cfg, networks, optimizer, maps, hp)(ts, data, key)  # noqa: E731
        learn = lambda ts, data, key: jax.vmap(learner)(ts, data, key, hps)  # noqa: E731
        size = networks.parametric_action_distribution.param_size // 2

        def policies(params, hp):
            return ppo_networks.make_inference_fn(with_std_scale(networks, size, hp["policy_std_scale"]))(params)

    def iteration(ts: TrainState, env_state):
        keys = jax.vmap(lambda r: jax.random.split(r, 3))(ts.rng)
        rng, k_unroll, k_sgd = keys[:, 0], keys[:, 1], keys[:, 2]
        env_ids = _env_ids(envs_per_device).reshape(-1, S)  # (E, S): env g is seed g % S

        def policy(obs, keys):
            by_seed = obs.reshape(-1, S, obs.shape[-1]).swapaxes(0, 1)  # (S, E, obs)

            def one_seed(params, o, ids, k, hp):
                sample = policies(params, hp)
                return jax.vmap(sample)(o, jax.vmap(lambda i: jax.random.fold_in(k, i))(ids))

            per = hps if hps is not None else {"policy_std_scale": jnp.zeros(S)}  # unused without hps
            # a member's own key and its own env index (env g is member g % S's env g // S)
            act, extras = jax.vmap(one_seed)(params_of(ts), by_seed, env_ids.T // S, keys, per)
            flat = lambda x: x.swapaxes(0, 1).reshape((-1,) + x.shape[2:])  # noqa: E731  (S, E, ...) -> (E * S, ...)
            return flat(act), jax.tree.map(flat, extras)

        env_state, data = unroll(env, env_state, policy, k_unroll, cfg.ppo.unroll_length, unrolls)

        def per_seed(x):  # (unrolls, T, E * S, ...) -> (S, unrolls * E, T, ...)
            u, t, n = x.shape[:3]
            x = x.reshape((u, t, n // S, S) + x.shape[3:])
            x = jnp.moveaxis(x, 3, 0).swapaxes(2, 3)
            return x.reshape((S, u * (n // S), t) + x.shape[4:])

        data = jax.tree.map(per_seed, data)
        ts, loss_metrics = learn(ts._replace(rng=rng), data, k_sgd)
        return ts, env_state, loss_metrics, jax.vmap(episode_sums)(data)

    return iteration


def make_chunk(iteration: Callable) -> Callable:
    """``chunk(ts, env_state, n_iters)``: ``n_iters`` iterations (a traced count: the last call may be
    shorter), loss metrics averaged and episode sums added over them and over the devices."""

    # jitted once here so that the loop body reuses the trace eval_shape made (jit caches traces by
    # signature): tracing an iteration (the env's step under vmap) is seconds; twice was half of a start
    iteration = jax.jit(iteration)

    def chunk(ts, env_state, n_iters):
        _, _, loss0, sums0 = jax.eval_shape(iteration, ts, env_state)
        zeros = lambda tree: jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), tree)  # noqa: E731

        def body(_, carry):
            ts, env_state, loss_acc, sums_acc = carry
            ts, env_state, loss_m, sums = iteration(ts, env_state)
            add = lambda a, b: a + b  # noqa: E731
            return ts, env_state, jax.tree.map(add, loss_acc, loss_m), jax.tree.map(add, sums_acc, sums)

        init = (ts, env_state, zeros(loss0), zeros(sums0))
        ts, env_state, loss_m, sums = jax.lax.fori_loop(0, n_iters, body, init)
        sums = jax.tree.map(lambda x: jax.lax.psum(x, AXIS), sums)
        loss_m = jax.tree.map(lambda x: jax.lax.pmean(x / jnp.maximum(n_iters, 1), AXIS), loss_m)
        return ts, env_state, loss_m, sums

    return chunk


def compile_on(mesh, chunk: Callable, reset: Callable) -> tuple[Callable, Callable]:
    """``chunk`` and the env batch's ``reset`` compiled over ``mesh``: envs split over the devices,
    training state, keys and results replicated (by construction: pmean-ed gradients, psum-ed sums)."""
    rep, shard = P(), P(AXIS)
    chunk = jax.jit(
        jax.shard_map(chunk, mesh=mesh, in_specs=(rep, shard, rep), out_specs=(rep, shard, rep, rep), check_vma=False),
        donate_argnums=(0, 1),
    )
    reset = jax.jit(jax.shard_map(reset, mesh=mesh, in_specs=(shard, shard), out_specs=shard, check_vma=False))
    return chunk, reset


def metrics_row(steps: int, wall: float, sps: float, sums: dict, loss_m: dict) -> dict[str, float]:
    """One log row (host floats) from a call's episode sums and loss metrics: per-episode means."""
    n_ep = float(sums["episodes"])
    row = {"env_steps": float(steps), "wall_time_s": wall, "sps": sps, "episodes": n_ep}
    for k in EPISODE_KEYS:
        row[f"episode/{k}"] = float(sums[k]) / n_ep if n_ep else float("nan")
    reached = float(sums["reached"])
    # time to arrival averages over the episodes that arrived
    row["episode/time_to_reach_s"] = float(sums["time_to_reach_s"]) / reached if reached else float("nan")
    for k in PHYSICS_KEYS:
        row[f"physics/{k}"] = float(sums[f"physics/{k}"]) / max(float(sums["steps"]), 1.0)
    row.update({f"loss/{k}": float(v) for k, v in loss_m.items()})
    return row
