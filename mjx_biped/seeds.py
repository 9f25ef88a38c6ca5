"""A population trained at once, in one process: seeds and recipes as members (the training state vmapped).

``S`` members of ``E`` envs each step one flat batch of ``S * E`` envs, so the
physics sees one large batch (the card's room: one 8192-env run goes twice
as fast per env as one of 2048), while each member keeps its own networks,
normaliser, optimizer and exploration noise, and learns only from its own
envs (:func:`mjx_biped.ppo_iteration.make_seed_iteration`). A member is a
seed and a recipe (:mod:`mjx_biped.recipes`): the recipe's PPO values go
into the learner as traced inputs, its task values (reward weights, initial
noise, layout ranges) into its envs' state. Every member starts from the
initial weights ``train.py --seed s`` starts from; the env draws differ.

What this measures is how recipes learn across seeds: the config's first
curriculum stage only (its task is never changed), an evaluation of every
member on the same episodes, the env steps and wall-clock at which each
member's evaluation success first reached 50 / 90 / 95 %, and its policy.
A stop (SIGTERM, Ctrl-C, ``time_limit_s``) ends the study after the call in
progress, and the policies and tables are written then; it checkpoints after
each evaluation and at a stop, and :func:`resume_seeds` carries it on
(:mod:`mjx_biped.study_state`). Here: the compiled population and the entry
points; the host loop is :mod:`mjx_biped.study_loop`.

Files under ``output``, per member (``seed_S/``, or ``RECIPE/seed_S/`` when
recipes are named): ``metrics.csv``, ``policy.npz`` (the last weights),
``policy_stage1.npz`` (the weights whose evaluation first passed the first
stage's threshold, what ``train.py`` exports when that stage ends) and
``summary.json``; ``seeds.json`` and ``seeds.png`` for all.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

# before brax, which imports MJX too: physics imports it without its "Failed to import warp" prints
from mjx_biped import physics  # noqa: F401

# isort: split
from brax.training.agents.ppo import networks as ppo_networks

from mjx_biped import atomic, ppo_iteration, recipes, run_lock, study_state, symmetry
from mjx_biped.brax_adapter import TrainingWrapper
from mjx_biped.config import Config, ConfigError, check_trainable, dump_config
from mjx_biped.culling import CullRule
from mjx_biped.curriculum import Curriculum
from mjx_biped.env import BipedEnv
from mjx_biped.metrics_log import MetricsLog, Stopwatch, fmt_steps
from mjx_biped.mjx_rollout import evaluation_rates, run_episodes
from mjx_biped.study_loop import SeedStudy, StudyLoop
from mjx_biped.training import Layout


class _Batched:
    """The compiled parts for the ``members`` of a population (``cfg.train.num_envs`` envs each)."""

    def __init__(self, cfg: Config, members: list[recipes.Member]):
        self.S, self.members = len(members), members
        # the program's config: the symmetry loss for all when a member asks for it (weight 0 for the others)
        self.cfg = cfg = recipes.program_config(cfg, members)
        devices = jax.devices()
        self.mesh = Mesh(np.array(devices), (ppo_iteration.AXIS,))
        self.layout = Layout.of(cfg, len(devices))  # per member: unrolls and env steps per iteration
        self.target = self.layout.iterations(cfg.train.num_timesteps) * self.layout.steps_per_iteration  # per member
        t, S = cfg.train, self.S
        self.envs_per_device = S * self.layout.envs_per_device
        worlds = max(self.envs_per_device, S * t.eval_episodes)
        self.env = BipedEnv(cfg.env, max_worlds=worlds)
        train_env = TrainingWrapper(self.env, stagger=t.stagger_episodes)
        obs, act = self.env.observation_size, self.env.action_size
        self.networks = ppo_iteration.make_networks(cfg, obs, act)
        self.optimizer = ppo_iteration.make_optimizer(cfg)
        maps = symmetry.Maps(cfg.env.obs_mode, self.env.model_info.num_obstacles, act)
        iteration = ppo_iteration.make_seed_iteration(cfg, self.networks, self.optimizer, train_env, maps,
                                                      self.envs_per_device, self.layout.unrolls, S,
                                                      recipes.traced_values(cfg, members))  # fmt: skip
        self.chunk, self.reset = ppo_iteration.compile_on(self.mesh, ppo_iteration.make_chunk(iteration),
                                                          train_env.reset)  # fmt: skip
        init = lambda k: ppo_iteration.init_train_state(cfg, self.networks, obs, self.optimizer, k)  # noqa: E731
        self.init = jax.jit(jax.vmap(init))
        self.evaluate = jax.jit(self._evaluate)
        # each member's first-stage task (its own reward weights, noise, layout ranges), stacked (S, ...)
        self.tasks = jax.tree.map(lambda *x: np.stack(x), *[Curriculum(m.config).task() for m in members])

    def per_env(self, n: int):
        """The members' tasks for ``n`` envs in member-fastest order (env ``g`` is member ``g % S``)."""
        return jax.tree.map(lambda x: np.ascontiguousarray(x[np.arange(n) % self.S]), self.tasks)

    def _evaluate(self, params, key):
        """Every member's deterministic policy on the same ``eval_episodes`` episodes (episode i is member
        i % S, on its own task)."""
        make_policy, S, n = ppo_networks.make_inference_fn(self.networks), self.S, self.cfg.train.eval_episodes

        def policy_fn(obs):
            by_seed = obs.reshape(n, S, -1).swapaxes(0, 1)
            act = jax.vmap(lambda p, o: make_policy(p, deterministic=True)(o, key)[0])(params, by_seed)
            return act.swapaxes(0, 1).reshape(n * S, -1)

        keys = jnp.repeat(jax.random.split(key, n), S, axis=0)
        rates = evaluation_rates(run_episodes(self.env, policy_fn, keys, tasks=self.per_env(n * S)), S)
        return jax.tree.map(lambda x: jnp.reshape(x, (S,)), rates)  # one entry per member, also for one

    def start(self):
        """Stacked training states (each member's as ``train.py --seed s`` starts it) and the reset envs."""
        seeds = [m.seed for m in self.members]
        ts = self.init(jnp.stack([jax.random.PRNGKey(s) for s in seeds]))
        ts = ts._replace(rng=jax.vmap(lambda r: jax.random.fold_in(r, 1))(ts.rng))
        return self.carry_on(jax.device_get(ts), 0)

    def carry_on(self, host_ts, salt: int, envs=None):
        """``host_ts`` (stacked, on the host) placed for this population, with ``envs`` (the members' envs of an
        earlier population, :func:`mjx_biped.study_loop.members_envs`) or fresh ones (``salt``: their draws)."""
        rep = jax.device_put(host_ts, NamedSharding(self.mesh, P()))
        if envs is not None:
            return rep, jax.device_put(envs, NamedSharding(self.mesh, P(ppo_iteration.AXIS)))
        n = self.envs_per_device * len(self.mesh.devices.flat)
        keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(self.members[0].seed), salt), n)
        return rep, self.reset(keys, self.per_env(n))


def check_seeds(seeds: list[int]) -> None:
    if not seeds:
        raise ConfigError("--seeds", "give at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ConfigError("--seeds", f"each seed once, got {seeds}")
    if any(s < 0 for s in seeds):
        raise ConfigError("--seeds", f"seeds are >= 0, got {seeds}")


def train_seeds(cfg: Config, seeds: list[int], output: str | Path, time_limit_s: float | None = None,
                verbose: bool = True, recipe_list: list[tuple[str, list]] | None = None,
                cull: CullRule | None = None) -> SeedStudy:  # fmt: skip
    """Train every recipe of ``recipe_list`` (``(name, overrides)``, :func:`mjx_biped.recipes.parse_recipe`;
    default: ``cfg`` alone, unnamed) with every seed of ``seeds``, together, for ``cfg.train.num_timesteps``
    env steps each (see the module); with ``cull``, members that lag stop at its points (mjx_biped.culling)."""
    check_seeds(seeds)
    plan = study_state.Plan(cfg, list(seeds), recipe_list or [("", [])], cull)
    return _locked(plan, Path(output), time_limit_s, verbose, resume=False)


def resume_seeds(output: str | Path, time_limit_s: float | None = None, verbose: bool = True) -> SeedStudy:
    """Carry the study in ``output`` on from its newest checkpoint to its end (:mod:`mjx_biped.study_state`)."""
    out = Path(output)
    plan = study_state.read_plan(out)
    if not study_state.has_checkpoint(out):
        raise ConfigError("--resume", f"{out} holds no checkpoint of its study (it stopped before its first "
                                      "evaluation): start it again with --output")  # fmt: skip
    return _locked(plan, out, time_limit_s, verbose, resume=True)


def _locked(plan: study_state.Plan, out: Path, time_limit_s: float | None, verbose: bool,
            resume: bool) -> SeedStudy:  # fmt: skip
    cfg = plan.config
    if jax.process_count() > 1:
        raise ConfigError("--coordinator", "a seed study trains its members in one process (on all its local "
                                           "devices); run it on one host, or train.py across hosts")  # fmt: skip
    if cfg.train.eval_every_steps <= 0:
        raise ConfigError("train.eval_every_steps", "the seed study measures evaluation success: must be > 0")
    members = recipes.members(cfg, plan.recipes, plan.seeds)
    for m in members:
        check_trainable(m.config)
    lock = run_lock.acquire(out)  # one writer: a second study of this directory stops here
    try:
        if not resume and any(p.name != run_lock.LOCK_FILE for p in out.iterdir()):
            raise ConfigError("--output", f"{out} is not empty: a study writes a directory of its own")
        return _study(plan, members, out, time_limit_s, verbose, resume)
    except BaseException:
        lock.release(remove_new=not resume)
        raise
    finally:
        lock.release()


def _study(plan: study_state.Plan, members: list[recipes.Member], out: Path, time_limit_s: float | None,
           verbose: bool, resume: bool) -> SeedStudy:  # fmt: skip
    cfg, cull = plan.config, plan.cull
    clock = Stopwatch()
    say = print if verbose else (lambda *a, **k: None)
    book = study_state.book_of(out) if resume else None
    active = [m for m in members if book is None or m.name in book["active"]]
    b = _Batched(cfg, active)
    S, t, target = len(members), cfg.train, b.target
    steps = book["steps"] if book else None
    logs = [MetricsLog(out / m.name, target, resume_step=steps, tensorboard=False) if m in active else None
            for m in members]  # fmt: skip
    if not resume:
        study_state.write_plan(out, plan)
        for m in members:
            atomic.write_text(out / m.name / "config.yaml", dump_config(m.config))
    say(f"{cfg.name}: {S} members ({', '.join(m.name for m in members)}), {t.num_envs:,} envs each "
        f"({len(active) * t.num_envs:,} in one batch) on {jax.devices()[0].device_kind}, {b.env.simulator}; "
        f"{fmt_steps(target)} env steps per member")  # fmt: skip
    if cull is not None:
        say(f"culling: at {', '.join(f'{a:.0%}' for a in cull.at)} of the budget, members more than {cull.margin:g} "
            f"below the leader's {cull.on} score stop (at least {cull.keep} kept)")  # fmt: skip
    state = StudyLoop(cfg, b, out, logs, clock, say, cull, members, rebuild=_Batched)
    try:
        if book is not None:
            state.resume(book)
        state.run(time_limit_s)
    finally:
        for log in logs:
            if log is not None:
                log.close()
    return state.finish(cfg)
