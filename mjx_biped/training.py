"""PPO training with Brax's PPO pieces, a full-state checkpoint and resume.

Brax's ``ppo.train`` cannot resume (its checkpoints lack optimizer state and
the step counter) and breaks on JAX >= 0.10 (``device_put_replicated``). The
loop here is Brax's PPO, assembled from its own parts: ``ppo_networks`` (the
actor-critic and the tanh-normal policy), ``ppo_losses.compute_ppo_loss``,
``gradients.loss_and_pgrad``, ``acting.generate_unroll`` and
``running_statistics`` for observation normalisation. What we add is the
outer loop: a pmap over local devices (gradients pmean-ed, as Brax does),
an env that auto-resets with fresh randomness, orbax checkpoints of the whole
training state, and logs.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import signal
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training import acting, gradients
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks
from flax import linen

from mjx_biped import checkpoint as ckpt
from mjx_biped.brax_adapter import EPISODE_KEYS, TrainingWrapper
from mjx_biped.config import Config, ConfigError, config_from_dict, config_to_dict, dump_config
from mjx_biped.env import BipedEnv
from mjx_biped.metrics_log import MetricsLog, Stopwatch

AXIS = "devices"
ACTIVATIONS = {"relu": linen.relu, "swish": linen.swish, "tanh": linen.tanh, "elu": linen.elu}


class TrainState(NamedTuple):
    """Everything a resume needs (replicated over devices while training)."""

    params: ppo_losses.PPONetworkParams
    normalizer: running_statistics.RunningStatisticsState
    optimizer: optax.OptState
    rng: jax.Array


@dataclasses.dataclass
class TrainResult:
    config: Config
    output: Path | None
    env_steps: int
    wall_time_s: float
    time_to_first_step_s: float
    params: tuple  # (normalizer, policy, value), unreplicated
    metrics: dict[str, float]
    checkpoint_dir: Path | None
    policy_path: Path | None = None
    history: list[dict] = dataclasses.field(default_factory=list)


# ------------------------------------------------------------------ layout


@dataclasses.dataclass(frozen=True)
class Layout:
    """How a config's batch splits over devices (Brax's rules)."""

    num_devices: int
    envs_per_device: int
    minibatch_per_device: int
    unrolls: int
    steps_per_iteration: int
    iterations_per_call: int

    @property
    def steps_per_call(self) -> int:
        """Env steps of one compiled training call (all devices)."""
        return self.steps_per_iteration * self.iterations_per_call

    @staticmethod
    def of(cfg: Config, num_devices: int) -> Layout:
        p, t = cfg.ppo, cfg.train
        if t.num_envs % num_devices:
            raise ConfigError("train.num_envs", f"{t.num_envs} envs cannot be split over {num_devices} devices")
        if p.batch_size % num_devices:
            raise ConfigError("ppo.batch_size", f"{p.batch_size} cannot be split over {num_devices} devices")
        unrolls = p.batch_size * p.num_minibatches // t.num_envs
        steps = p.batch_size * p.num_minibatches * p.unroll_length
        k = t.iterations_per_call or max(1, t.log_every_steps // steps)
        return Layout(num_devices, t.num_envs // num_devices, p.batch_size // num_devices, unrolls, steps, k)


def make_networks(cfg: Config, obs_size: int, action_size: int) -> ppo_networks.PPONetworks:
    p = cfg.ppo
    normalize = running_statistics.normalize if p.normalize_observations else (lambda x, y: x)
    return ppo_networks.make_ppo_networks(
        obs_size,
        action_size,
        preprocess_observations_fn=normalize,
        policy_hidden_layer_sizes=tuple(p.policy_hidden),
        value_hidden_layer_sizes=tuple(p.value_hidden),
        activation=ACTIVATIONS[p.activation],
    )


def make_optimizer(cfg: Config) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(cfg.ppo.max_grad_norm), optax.adam(cfg.ppo.learning_rate))


def init_train_state(cfg: Config, networks: ppo_networks.PPONetworks, obs_size: int, optimizer, key) -> TrainState:
    k_policy, k_value, k_rng = jax.random.split(key, 3)
    params = ppo_losses.PPONetworkParams(
        policy=networks.policy_network.init(k_policy), value=networks.value_network.init(k_value)
    )
    normalizer = running_statistics.init_state(
        specs.Array((obs_size,), jnp.dtype("float32")), std_eps=cfg.ppo.obs_std_eps
    )
    return TrainState(params, normalizer, optimizer.init(params), k_rng)


def _strip_weak_type(tree):
    """Strong dtypes everywhere: a weak-typed leaf would make the second call recompile."""
    return jax.tree.map(lambda x: jnp.asarray(x).astype(jnp.asarray(x).dtype), tree)


def _replicate(tree, n: int, devices):
    """Stack ``n`` copies and lay them out as pmap does (so the first call's inputs match later ones)."""
    stacked = jax.tree.map(lambda x: jnp.stack([jnp.asarray(x)] * n), _strip_weak_type(tree))
    return jax.pmap(lambda x: x, axis_name=AXIS, devices=devices)(stacked)


def _unreplicate(tree):
    return jax.tree.map(lambda x: x[0], tree)


# ------------------------------------------------------------------ trainer


class Trainer:
    """Builds the compiled training step once; :meth:`run` drives it."""

    def __init__(
        self,
        cfg: Config | None,
        output: str | Path | None = None,
        resume: bool = False,
        verbose: bool = True,
        init_from: str | Path | None = None,
    ):
        self._clock = Stopwatch()  # time to first step counts env build and compile
        self.verbose = verbose
        self.output = Path(output) if output is not None else None
        self.resume = resume
        if resume and init_from is not None:
            raise ConfigError("--init-from", "a resume continues its own checkpoint; pass one of --resume, --init-from")
        # warm start (fine-tuning, curriculum): networks, normaliser and optimizer of another run, a new run
        self.init_from = _checkpoint_dir(Path(init_from)) if init_from is not None else None
        self._origin: dict = {"init_from": None, "init_env_steps": None}  # warm-start source, kept across resumes
        if resume:
            if self.output is None:
                raise ConfigError("", "--resume needs the run directory")
            cfg = _resume_config(self.output, cfg)
        self.cfg = cfg
        devices = jax.local_devices()
        self.devices = devices
        self.layout = Layout.of(cfg, len(devices))
        self.env = BipedEnv(cfg.env)
        self.train_env = TrainingWrapper(self.env, stagger=cfg.train.stagger_episodes)
        obs_size, act_size = self.env.observation_size, self.env.action_size
        self.networks = make_networks(cfg, obs_size, act_size)
        self.make_policy = ppo_networks.make_inference_fn(self.networks)
        self.optimizer = make_optimizer(cfg)
        self.obs_size, self.act_size = obs_size, act_size
        self._build()

    # ---------------------------------------------------------- compiled parts
    def _build(self) -> None:
        lay, p = self.layout, self.cfg.ppo
        env = self.train_env
        loss_fn = functools.partial(
            ppo_losses.compute_ppo_loss,
            ppo_network=self.networks,
            entropy_cost=p.entropy_cost,
            discounting=p.discounting,
            reward_scaling=p.reward_scaling,
            gae_lambda=p.gae_lambda,
            clipping_epsilon=p.clipping_epsilon,
            normalize_advantage=True,
        )
        grad_fn = gradients.loss_and_pgrad(loss_fn, pmap_axis_name=AXIS, has_aux=True)
        optimizer = self.optimizer
        make_policy = self.make_policy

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

        def iteration(carry, _):
            ts, env_state = carry
            rng, k_unroll, k_sgd = jax.random.split(ts.rng, 3)
            policy = make_policy((ts.normalizer, ts.params.policy, ts.params.value))

            def unroll(c, _):
                s, k = c
                k, k_next = jax.random.split(k)
                s, data = acting.generate_unroll(
                    env, s, policy, k, p.unroll_length, extra_fields=("truncation", "episode_metrics", "episode_done")
                )
                return (s, k_next), data

            (env_state, _), data = jax.lax.scan(unroll, (env_state, k_unroll), None, length=lay.unrolls)
            # (unrolls, T, envs, ...) -> (unrolls * envs, T, ...)
            data = jax.tree.map(lambda x: jnp.swapaxes(x, 1, 2), data)
            data = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), data)
            normalizer = ts.normalizer
            if p.normalize_observations:
                normalizer = running_statistics.update(normalizer, data.observation, pmap_axis_name=AXIS)
            (opt_state, params, _), loss_metrics = jax.lax.scan(
                functools.partial(sgd_step, data=data, normalizer=normalizer),
                (ts.optimizer, ts.params, k_sgd),
                None,
                length=p.num_updates_per_batch,
            )
            ep_done = data.extras["state_extras"]["episode_done"]
            ep = data.extras["state_extras"]["episode_metrics"]
            sums = {k: jnp.sum(ep[k] * ep_done) for k in EPISODE_KEYS}
            sums["episodes"] = jnp.sum(ep_done)
            new_ts = TrainState(params, normalizer, opt_state, rng)
            return (new_ts, env_state), (jax.tree.map(jnp.mean, loss_metrics), sums)

        def chunk(ts, env_state):
            (ts, env_state), (loss_m, sums) = jax.lax.scan(
                iteration, (ts, env_state), None, length=lay.iterations_per_call
            )
            sums = jax.tree.map(lambda x: jax.lax.psum(jnp.sum(x), AXIS), sums)
            loss_m = jax.tree.map(lambda x: jax.lax.pmean(jnp.mean(x), AXIS), loss_m)
            return ts, env_state, loss_m, sums

        self._chunk = jax.pmap(chunk, axis_name=AXIS, devices=self.devices, donate_argnums=(0, 1))
        self._reset = jax.pmap(env.reset, axis_name=AXIS, devices=self.devices)

    def _env_reset(self, key: jax.Array):
        keys = jax.random.split(key, self.cfg.train.num_envs)
        return self._reset(keys.reshape((self.layout.num_devices, self.layout.envs_per_device, -1)))

    # ---------------------------------------------------------- evaluation
    def _build_eval(self):
        from mjx_biped.mjx_rollout import run_episodes

        env, make_policy, n = self.env, self.make_policy, self.cfg.train.eval_episodes

        def evaluate(params, key):
            policy = make_policy(params, deterministic=True)
            stats = run_episodes(env, lambda obs: policy(obs, key)[0], jax.random.split(key, n))
            return {k: jnp.mean(stats[k]) for k in ("success", "collision", "fall", "return", "length")}

        return jax.jit(evaluate)

    # ---------------------------------------------------------- run
    def run(self, on_progress=None) -> TrainResult:
        cfg, lay, out = self.cfg, self.layout, self.output
        t = cfg.train
        clock = self._clock
        ts = init_train_state(cfg, self.networks, self.obs_size, self.optimizer, jax.random.PRNGKey(t.seed))
        mngr = None
        start_step = 0
        wall_before = 0.0  # wall-clock of earlier sessions of this run (resume)
        main = jax.process_index() == 0  # multi-host: every process restores, one logs and checkpoints
        if out is not None:
            ckdir = out / "checkpoints"
            if self.resume:
                ts, meta = restore_train_state(ckdir, ts)
                start_step, wall_before = int(meta["env_steps"]), float(meta.get("wall_time_s", 0.0))
                # a resumed warm start still names the run it started from
                self._origin = {k: meta.get(k) for k in ("init_from", "init_env_steps")}
                self._log(f"resumed {ckdir} at {start_step:,} env steps ({wall_before:.0f} s of training before)")
            if main:
                out.mkdir(parents=True, exist_ok=True)
                (out / "config.yaml").write_text(dump_config(cfg))
                mngr = ckpt.manager(ckdir, keep=t.keep_checkpoints)
            else:
                out = None
        if self.init_from is not None and not self.resume:
            ts, init_steps = self._warm_start(ts)
            self._origin = {"init_from": str(self.init_from), "init_env_steps": init_steps}
        run_wall = lambda: wall_before + clock()  # what metrics and checkpoints record
        steps_per_call = lay.steps_per_call
        log = None
        if out is not None:
            log = MetricsLog(out, t.num_timesteps, resume_step=start_step if self.resume else None)

        total_iters = math.ceil(max(t.num_timesteps - start_step, 0) / lay.steps_per_iteration)
        num_calls = math.ceil(total_iters / lay.iterations_per_call)
        self._log(
            f"{cfg.name}: {t.num_envs} envs on {lay.num_devices} x {self.devices[0].device_kind}, "
            f"{lay.steps_per_iteration:,} env steps/iteration, {lay.iterations_per_call} iterations/call, "
            f"{num_calls} calls"
        )
        evaluate = self._build_eval() if t.eval_every_steps > 0 else None
        eval_key = jax.random.PRNGKey(t.seed + 7919)  # fixed: every evaluation sees the same episodes
        # shared parameters, one RNG stream per device for rollouts and minibatches
        ts = ts._replace(rng=jax.random.fold_in(ts.rng, lay.num_devices))
        rep = _replicate(ts, lay.num_devices, self.devices)
        first_device = jax.process_index() * lay.num_devices
        rep = rep._replace(rng=jax.pmap(jax.random.fold_in, axis_name=AXIS, devices=self.devices)(
            rep.rng, first_device + jnp.arange(lay.num_devices)))  # fmt: skip
        env_key = jax.random.fold_in(jax.random.fold_in(ts.rng, start_step), jax.process_index())
        env_state = _strip_weak_type(self._env_reset(env_key))

        history: list[dict] = list(log.rows) if log is not None else []
        first_step_s, call_times = float("nan"), []
        steps = last_ckpt = last_eval = start_step
        metrics: dict[str, float] = {}
        stop = _StopFlag(enabled=out is not None)
        run_clock = Stopwatch()
        try:
            for call in range(num_calls):
                t_call = time.monotonic()
                rep, env_state, loss_m, sums = self._chunk(rep, env_state)
                sums = jax.device_get(_unreplicate(sums))
                loss_m = jax.device_get(_unreplicate(loss_m))
                dt = time.monotonic() - t_call
                call_times.append(dt)
                if call == 0:
                    first_step_s = clock()
                steps += steps_per_call
                row = self._row(steps, run_wall(), steps_per_call / dt, sums, loss_m)
                if evaluate is not None and (steps - last_eval >= t.eval_every_steps or call == num_calls - 1):
                    ev = jax.device_get(evaluate(_params_of(_unreplicate(rep)), eval_key))
                    row.update({f"eval/{k}_rate" if k in ("success", "collision", "fall") else f"eval/{k}": float(v)
                                for k, v in ev.items()})  # fmt: skip
                    last_eval = steps
                metrics = row
                history.append(row)
                if log is not None:
                    log.write(row)
                    self._log(log.progress(row, run_clock(), start_step))
                if on_progress is not None:
                    on_progress(row)
                last = call == num_calls - 1 or stop.flag
                if mngr is not None and (steps - last_ckpt >= t.checkpoint_every_steps or last):
                    self._save(mngr, rep, steps, run_wall())
                    last_ckpt = steps
                if stop.flag:
                    self._log("SIGTERM: checkpoint saved, stopping")
                    break
        except KeyboardInterrupt:
            if mngr is not None and steps > last_ckpt:
                self._save(mngr, rep, steps, run_wall())
                self._log(f"interrupted: checkpoint saved at {steps:,} env steps")
            raise
        finally:
            stop.restore()
            if log is not None:
                log.close()
        final = _unreplicate(rep)
        steady = float(np.median(call_times[1:])) if len(call_times) > 1 else float("nan")
        result = TrainResult(
            config=cfg, output=out, env_steps=steps, wall_time_s=clock(), time_to_first_step_s=first_step_s,
            params=_params_of(final), metrics=metrics, checkpoint_dir=(out / "checkpoints") if out else None,
            history=history,
        )  # fmt: skip
        if out is not None:
            from mjx_biped.plotting import learning_curves

            learning_curves(out / "metrics.csv", out / "learning_curves.png", title=cfg.name)
            summary = {
                "env_steps": steps,
                "wall_time_s": result.wall_time_s,
                "run_wall_time_s": wall_before + result.wall_time_s,
                "time_to_first_step_s": first_step_s,
                "compile_estimate_s": call_times[0] - steady if math.isfinite(steady) else None,
                "steady_sps": steps_per_call / steady if steady > 0 else None,
                "device": self.devices[0].device_kind,
                "num_devices": lay.num_devices,
                **self._origin,
                "final": {k: v for k, v in metrics.items() if isinstance(v, float) and math.isfinite(v)},
            }
            (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return result

    def _warm_start(self, ts: TrainState) -> tuple[TrainState, int]:
        """``ts`` with the networks, normaliser and optimizer of ``init_from`` (this run's RNG kept)."""
        _, meta = ckpt.read_meta(self.init_from)
        sizes = (meta.get("obs_size"), meta.get("action_size"))
        if sizes != (self.obs_size, self.act_size):
            raise ConfigError(
                "--init-from",
                f"{self.init_from} has observation/action sizes {sizes}, this config {(self.obs_size, self.act_size)}",
            )
        restored, meta = restore_train_state(self.init_from, ts)
        self._log(f"initialised from {self.init_from} ({int(meta['env_steps']):,} env steps there); counting from 0")
        return restored._replace(rng=ts.rng), int(meta["env_steps"])

    def _row(self, steps: int, wall: float, sps: float, sums: dict, loss_m: dict) -> dict[str, float]:
        n_ep = float(sums["episodes"])
        row = {"env_steps": float(steps), "wall_time_s": wall, "sps": sps, "episodes": n_ep}
        for k in EPISODE_KEYS:
            row[f"episode/{k}"] = float(sums[k]) / n_ep if n_ep else float("nan")
        row.update({f"loss/{k}": float(v) for k, v in loss_m.items()})
        return row

    def _save(self, mngr, rep, steps: int, wall: float) -> None:
        state = dict(_unreplicate(rep)._asdict(), env_steps=np.asarray(steps, np.int64))
        meta = {
            "env_steps": steps,
            "wall_time_s": wall,
            "config": config_to_dict(self.cfg),
            "obs_size": self.obs_size,
            "action_size": self.act_size,
            **self._origin,
        }
        ckpt.save(mngr, steps, state, meta)
        self._log(f"checkpoint {steps:,}")

    def _log(self, msg: str) -> None:
        if self.verbose:
            print(msg, flush=True)


class _StopFlag:
    """Turns SIGTERM into a clean stop after the next checkpoint."""

    def __init__(self, enabled: bool):
        self.flag = False
        self._old = None
        if enabled:
            try:
                self._old = signal.signal(signal.SIGTERM, self._handle)
            except ValueError:  # not the main thread
                self._old = None

    def _handle(self, signum, frame) -> None:
        self.flag = True

    def restore(self) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)


def _params_of(ts: TrainState) -> tuple:
    return (ts.normalizer, ts.params.policy, ts.params.value)


def restore_train_state(ckdir: Path, target: TrainState, step: int | None = None) -> tuple[TrainState, dict]:
    """(train state, checkpoint metadata); ``meta["env_steps"]`` is checked against the saved counter."""
    tree = dict(target._asdict(), env_steps=np.asarray(0, np.int64))
    state, meta = ckpt.restore(ckdir, tree, step)
    steps = int(np.asarray(state.pop("env_steps")))
    if steps != int(meta["env_steps"]):
        raise ckpt.CheckpointError(f"{ckdir}: step counter {steps} disagrees with its metadata {meta['env_steps']}")
    return TrainState(**state), meta


def _checkpoint_dir(path: Path) -> Path:
    """A run directory's ``checkpoints/`` or the checkpoint directory itself."""
    return path / "checkpoints" if (path / "checkpoints").is_dir() else path


def _resume_config(output: Path, cfg: Config | None) -> Config:
    """The run's own config; a resume may change ``train.*`` only."""
    _, meta = ckpt.read_meta(output / "checkpoints")
    saved = config_from_dict(meta["config"])
    if cfg is None:
        return saved
    for section in ("env", "ppo"):
        a, b = config_to_dict(getattr(saved, section)), config_to_dict(getattr(cfg, section))
        if a != b:
            raise ConfigError(
                f"{section}.{_first_difference(a, b)}",
                "differs from the checkpoint's config; a resume may change train.* only",
            )
    return dataclasses.replace(saved, train=cfg.train)


def _first_difference(a: dict, b: dict, prefix: str = "") -> str:
    for k in a:
        if a[k] != b.get(k):
            if isinstance(a[k], dict) and isinstance(b.get(k), dict):
                return _first_difference(a[k], b[k], f"{prefix}{k}.")
            return f"{prefix}{k}"
    return prefix.rstrip(".") or "?"


def train(
    config: Config,
    output: str | Path | None = None,
    resume: bool = False,
    verbose: bool = True,
    init_from: str | Path | None = None,
) -> TrainResult:
    """Train ``config`` (optionally writing logs/checkpoints to ``output``; see :class:`Trainer`)."""
    return Trainer(config, output, resume=resume, verbose=verbose, init_from=init_from).run()


def params_from_checkpoint(directory: str | Path, step: int | None = None) -> tuple[Config, tuple, dict]:
    """(config, (normalizer, policy, value), meta) of a checkpoint, without building the env."""
    ckdir = _checkpoint_dir(Path(directory))
    step, meta = ckpt.read_meta(ckdir, step)
    cfg = config_from_dict(meta["config"])
    networks = make_networks(cfg, meta["obs_size"], meta["action_size"])
    target = init_train_state(cfg, networks, meta["obs_size"], make_optimizer(cfg), jax.random.PRNGKey(0))
    ts, _ = restore_train_state(ckdir, target, step)
    return cfg, _params_of(ts), meta
