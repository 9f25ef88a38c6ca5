"""PPO training with Brax's PPO pieces, a full-state checkpoint, resume and a curriculum.

Brax's ``ppo.train`` cannot resume (its checkpoints lack optimizer state and
the step counter) and breaks on JAX >= 0.10 (``device_put_replicated``). The
loop here is Brax's PPO, assembled from its own parts: ``ppo_networks`` (the
actor-critic and the tanh-normal policy), ``ppo_losses.compute_ppo_loss``,
``gradients.loss_and_pgrad``, ``acting.generate_unroll`` and
``running_statistics`` for observation normalisation. What we add is the
outer loop: one ``jit`` of a ``shard_map`` over the devices (envs split
across them, parameters replicated, gradients and observation statistics
averaged with collectives as Brax does under pmap), an env that auto-resets
with fresh randomness, the curriculum's task values written into the env
state between calls, orbax checkpoints of the whole training state, logs.

A compiled call runs ``iterations_per_call`` PPO iterations (a traced count,
so the last, shorter call needs no second compile). The host waits for it by
polling, so SIGTERM and Ctrl-C are seen within a fraction of a second even
when a call takes minutes on a CPU: the run then checkpoints the state of the
last finished call and stops.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import time
from pathlib import Path

import jax
import numpy as np
from brax.training.agents.ppo import networks as ppo_networks
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from mjx_biped import atomic, ppo_iteration, provenance, run_dir, symmetry
from mjx_biped import checkpoint as ckpt
from mjx_biped.brax_adapter import OUTCOME_KEYS, TrainingWrapper
from mjx_biped.config import Config, ConfigError, config_to_dict, dump_config
from mjx_biped.curriculum import Curriculum
from mjx_biped.env import BipedEnv
from mjx_biped.metrics_log import MetricsLog, Stopwatch, fmt_steps, plural
from mjx_biped.ppo_iteration import AXIS, TrainState, init_train_state, make_networks, make_optimizer, params_of
from mjx_biped.signals import StopFlag, wait_ready

SUCCESS_MARKS = (0.5, 0.9, 0.95)  # evaluation success levels whose first wall-clock time summary.json records
CPU_SPS = 1_600  # env steps/s of the paper config at 2048 envs on a 2-core CPU (RESULTS.md): for the size warning


@dataclasses.dataclass
class TrainResult:
    config: Config
    output: Path | None
    env_steps: int
    wall_time_s: float
    time_to_first_step_s: float
    params: tuple  # (normalizer, policy, value), NumPy arrays
    metrics: dict[str, float]
    checkpoint_dir: Path | None
    policy_path: Path | None = None
    history: list[dict] = dataclasses.field(default_factory=list)
    stopped: str = ""  # "SIGTERM" or "interrupted" when a signal ended the run early


# ------------------------------------------------------------------ layout


@dataclasses.dataclass(frozen=True)
class Layout:
    """How a config's batch splits over devices (Brax's rules), and how many steps a run takes."""

    num_devices: int
    envs_per_device: int
    minibatch_per_device: int
    unrolls: int
    steps_per_iteration: int
    iterations_per_call: int

    @property
    def steps_per_call(self) -> int:
        """Env steps of one full compiled training call (all devices)."""
        return self.steps_per_iteration * self.iterations_per_call

    def iterations(self, num_timesteps: int, done_steps: int = 0) -> int:
        """Whole iterations still to run to reach ``num_timesteps`` (rounded up)."""
        return math.ceil(max(num_timesteps - done_steps, 0) / self.steps_per_iteration)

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


def _strong(tree):
    """Strong dtypes as NumPy arrays: a weak-typed leaf would make the second call recompile."""
    return jax.tree.map(lambda x: np.asarray(x, dtype=np.asarray(x).dtype), tree)


# ------------------------------------------------------------------ trainer


class Trainer:
    """Builds the compiled training call once; :meth:`run` drives it."""

    def __init__(
        self,
        cfg: Config | None,
        output: str | Path | None = None,
        resume: bool = False,
        verbose: bool = True,
        init_from: str | Path | None = None,
        export: bool = True,
    ):
        self._clock = Stopwatch()  # time to first step counts env build and compile
        self.verbose = verbose
        self.export = export
        self.output = Path(output) if output is not None else None
        self.resume = resume
        if resume and init_from is not None:
            raise ConfigError("--init-from", "a resume continues its own checkpoint; pass one of --resume, --init-from")
        # warm start (fine-tuning): networks, normaliser and optimizer of another run, a new run
        self.init_from = run_dir.init_from_dir(Path(init_from)) if init_from is not None else None
        self._origin: dict = {"init_from": None, "init_env_steps": None}  # warm-start source, kept across resumes
        self._sessions: list[dict] = []  # each train.py session of this run (resumes): its commit, device, start
        if resume:
            if self.output is None:
                raise ConfigError("", "--resume needs the run directory")
            cfg = run_dir.resume_config(self.output, cfg)
        elif self.output is not None:
            run_dir.check_new_run_dir(self.output)
        self.cfg = cfg
        devices = jax.devices()
        self.devices = devices
        self.mesh = Mesh(np.array(devices), (AXIS,))
        self.layout = Layout.of(cfg, jax.local_device_count())
        t = cfg.train
        # Warp sizes its contact buffer by the most worlds one device steps at once
        worlds = max(self.layout.envs_per_device, t.eval_episodes if t.eval_every_steps > 0 else 1)
        self.env = BipedEnv(cfg.env, max_worlds=worlds)
        self.train_env = TrainingWrapper(self.env, stagger=t.stagger_episodes)
        obs_size, act_size = self.env.observation_size, self.env.action_size
        self.networks = make_networks(cfg, obs_size, act_size)
        self.make_policy = ppo_networks.make_inference_fn(self.networks)
        self.optimizer = make_optimizer(cfg)
        self.obs_size, self.act_size = obs_size, act_size
        self.curriculum = Curriculum(cfg)
        self._build()

    # ---------------------------------------------------------- compiled parts
    def _build(self) -> None:
        lay = self.layout
        maps = symmetry.Maps(self.cfg.env.obs_mode, self.env.model_info.num_obstacles, self.act_size)
        iteration = ppo_iteration.make_iteration(self.cfg, self.networks, self.optimizer, self.train_env, maps,
                                                 lay.envs_per_device, lay.unrolls)  # fmt: skip
        chunk = ppo_iteration.make_chunk(iteration)
        env = self.train_env
        self._chunk, self._reset = ppo_iteration.compile_on(self.mesh, chunk, env.reset)

    def _env_reset(self, key: jax.Array, task) -> object:
        n = self.cfg.train.num_envs * jax.process_count()
        keys = jax.random.split(key, n)
        batched = jax.tree.map(lambda v: np.broadcast_to(v, (n,) + np.shape(v)).copy(), task)
        return self._reset(keys, batched)

    def _set_task(self, env_state, task):
        """Every env's task values set to ``task`` (same shapes and shardings: nothing recompiles)."""
        new = jax.tree.map(
            lambda old, v: jax.device_put(np.broadcast_to(v, old.shape).astype(old.dtype), old.sharding),
            env_state.task, task,
        )  # fmt: skip
        return env_state.replace(task=new)

    # ---------------------------------------------------------- evaluation
    def _build_eval(self):
        from mjx_biped.mjx_rollout import evaluation_rates, run_episodes

        env, make_policy, n = self.env, self.make_policy, self.cfg.train.eval_episodes

        def evaluate(params, key, task):
            policy = make_policy(params, deterministic=True)
            stats = run_episodes(env, lambda obs: policy(obs, key)[0], jax.random.split(key, n), task=task)
            return evaluation_rates(stats)

        return jax.jit(evaluate)

    # ---------------------------------------------------------- run
    def run(self, on_progress=None) -> TrainResult:
        cfg, lay, out = self.cfg, self.layout, self.output
        t = cfg.train
        clock = self._clock
        cur = self.curriculum
        ts = init_train_state(cfg, self.networks, self.obs_size, self.optimizer, jax.random.PRNGKey(t.seed))
        mngr = None
        start_step = 0
        wall_before = 0.0  # wall-clock of earlier sessions of this run (resume)
        marks: dict[str, dict] = {}  # first time evaluation success reached each of SUCCESS_MARKS
        earlier_sessions: list[dict] = []
        main = jax.process_index() == 0  # multi-host: every process restores, one logs and checkpoints
        # before the run's directory is made: a source that cannot be read leaves nothing behind
        if self.init_from is not None and not self.resume:
            ts, init_steps = self._warm_start(ts)
            self._origin = {"init_from": str(self.init_from), "init_env_steps": init_steps}
        if out is not None:
            ckdir = out / run_dir.CHECKPOINTS
            if self.resume:
                ts, meta = run_dir.restore_newest_intact(ckdir, ts, out / run_dir.DAMAGED, self._log)
                start_step, wall_before = int(meta["env_steps"]), float(meta.get("wall_time_s", 0.0))
                # a resumed warm start still names the run it started from
                self._origin = {k: meta.get(k) for k in ("init_from", "init_env_steps")}
                earlier_sessions = list(meta.get("sessions") or [])
                cur.restore(meta.get("curriculum"))
                marks = dict(meta.get("success_marks") or {})
                self._log(f"resumed {ckdir} at {start_step:,} env steps ({wall_before:.0f} s of training before)")
            if main:
                out.mkdir(parents=True, exist_ok=True)
                atomic.write_text(out / "config.yaml", dump_config(cfg))
                mngr = ckpt.manager(ckdir, keep=t.keep_checkpoints)
            else:
                out = None
        run_wall = lambda: wall_before + clock()  # what metrics and checkpoints record
        # a run resumed on other machines or commits says so (the top-level commit and device are this session's)
        started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        now = {"from_env_steps": start_step, "started": started, "impl": self.env.impl,
               "commit": provenance.commit(), "device": provenance.device()}  # fmt: skip
        self._sessions = [*earlier_sessions, now]
        log = MetricsLog(out, t.num_timesteps, resume_step=start_step if self.resume else None) if out else None

        # after a resume every env starts over: until each has finished an episode begun after it (2 episode
        # lengths), the episodes that end are the short ones alone, a false dip in the curve; left blank
        envs = t.num_envs * jax.process_count()  # env steps count every process's envs
        settled = start_step + 2 * cfg.env.episode_length * envs if self.resume else start_step
        total_iters = lay.iterations(t.num_timesteps, start_step)
        target = start_step + total_iters * lay.steps_per_iteration
        num_calls = math.ceil(total_iters / lay.iterations_per_call)
        if log is not None:
            log.total = target
        kind = self.devices[0].device_kind
        self._log(
            f"{cfg.name}: {t.num_envs:,} envs on {lay.num_devices} x {kind}, MJX impl={self.env.impl}, "
            f"{lay.steps_per_iteration:,} env steps/iteration, {plural(lay.iterations_per_call, 'iteration')}/call, "
            f"{plural(num_calls, 'call')}"
        )
        if target - start_step != max(t.num_timesteps - start_step, 0):
            self._log(f"train.num_timesteps {t.num_timesteps:,} rounds up to whole iterations: {target:,} env steps "
                      f"({plural(total_iters, 'iteration')} of {lay.steps_per_iteration:,})")  # fmt: skip
        if self.devices[0].platform == "cpu" and total_iters * lay.steps_per_iteration > 50 * CPU_SPS * 60:
            hours = total_iters * lay.steps_per_iteration / CPU_SPS / 3600
            self._log(f"warning: {fmt_steps(total_iters * lay.steps_per_iteration)} env steps with {t.num_envs:,} "
                      f"envs on a CPU take about {hours:.0f} h (about {CPU_SPS:,} env steps/s on 2 cores); "
                      "for a quick run use --config smoke")  # fmt: skip
        if cur.active:
            self._log(f"curriculum: {cur.describe()} (from {cur.stage_start:,} env steps)")
        evaluate = self._build_eval() if t.eval_every_steps > 0 else None
        eval_key = jax.random.PRNGKey(t.seed + 7919)  # fixed: every evaluation sees the same episodes
        # one shared stream; each process folds in its index for its envs
        env_key = jax.random.fold_in(jax.random.fold_in(ts.rng, start_step), jax.process_index())
        ts = ts._replace(rng=jax.random.fold_in(ts.rng, 1))
        replicated = NamedSharding(self.mesh, P())
        rep = jax.device_put(_strong(ts), replicated)
        task = cur.task()
        env_state = self._env_reset(env_key, task)
        host_ts = jax.device_get(rep)  # the last finished call's state: what a stop or a crash checkpoints

        history: list[dict] = list(log.rows) if log is not None else []
        first_step_s, call_times = float("nan"), []
        steps = last_ckpt = last_eval = start_step
        last_ckpt_s = clock()
        metrics: dict[str, float] = {}
        warned: set[str] = set()
        stop = StopFlag(enabled=out is not None)
        done_iters, dropped = 0, False
        try:
            for call in range(num_calls):
                n_iters = min(lay.iterations_per_call, total_iters - done_iters)
                if call == 0:
                    self._log("compiling the training step and running its first call ...")
                t_call = time.monotonic()
                rep, env_state, loss_m, sums = self._chunk(rep, env_state, np.int32(n_iters))
                if not wait_ready(sums["episodes"], stop):
                    self._log(f"{stop.why}: stopping; the call in progress is dropped")
                    dropped = True
                    break
                sums, loss_m = jax.device_get((sums, loss_m))
                host_ts = jax.device_get(rep)
                dt = time.monotonic() - t_call
                call_times.append(dt)
                done_iters += n_iters
                steps += n_iters * lay.steps_per_iteration
                if call == 0:
                    first_step_s = clock()
                    self._log(f"first call done after {first_step_s:.1f} s (compile included)")
                    stop.arm()
                row = ppo_iteration.metrics_row(steps, run_wall(), n_iters * lay.steps_per_iteration / dt, sums, loss_m)
                if steps <= settled:
                    row = _without_episodes(row)
                evaluated = None
                if evaluate is not None and (steps - last_eval >= t.eval_every_steps or call == num_calls - 1):
                    ev = jax.device_get(evaluate(params_of(rep), eval_key, task))
                    row.update({f"eval/{k}_rate" if k in (*OUTCOME_KEYS, "reached") else f"eval/{k}": float(v)
                                for k, v in ev.items()})  # fmt: skip
                    evaluated = float(ev["success"])
                    last_eval = steps
                    for m in SUCCESS_MARKS:
                        if evaluated >= m and str(m) not in marks:
                            marks[str(m)] = {"wall_time_s": run_wall(), "env_steps": steps}
                row.update(cur.row())
                self._warn_physics(row, warned)
                metrics = row
                history.append(row)
                if log is not None:
                    log.write(row)
                    # steady rate: the calls after the first (its compile left out)
                    after_first = (
                        steps - start_step - lay.steps_per_iteration * min(lay.iterations_per_call, total_iters)
                    )
                    rate = after_first / sum(call_times[1:]) if len(call_times) > 1 else None
                    line = log.progress(row, rate, cur.describe())
                    self._log(line + (f" | episode statistics from {settled:,} env steps on (the resume cut every "
                                      "episode short)" if steps <= settled else ""))  # fmt: skip
                if on_progress is not None:
                    on_progress(row)
                if cur.update(steps, evaluated):
                    if out is not None and self.export:
                        # the weights that ended the stage: a later, harder stage may undo what they learned
                        path = run_dir.stage_policy(out, cur.stage)
                        self._export(params_of(host_ts), steps, run_wall(), path, evaluated)
                        self._log(f"curriculum: the policy that ended stage {cur.stage}: {path}")
                    if mngr is not None:  # and the whole state, for --init-from: later stages can be tried again
                        self._save_stage_end(out, host_ts, steps, run_wall(), marks, cur.stage)
                    task = cur.task()
                    env_state = self._set_task(env_state, task)
                    why = f" (evaluation success {evaluated:.2f})" if evaluated is not None else ""
                    self._log(f"curriculum: {cur.describe()} from {steps:,} env steps{why}")
                last = call == num_calls - 1 or stop.flag
                late = 0 < t.checkpoint_every_s <= clock() - last_ckpt_s
                if mngr is not None and (steps - last_ckpt >= t.checkpoint_every_steps or late or last):
                    self._save(mngr, host_ts, steps, run_wall(), marks)
                    last_ckpt, last_ckpt_s = steps, clock()
                if stop.flag:
                    self._log(f"{stop.why}: checkpoint saved, stopping")
                    break
        except KeyboardInterrupt:
            stop.why = "interrupted"
            raise
        finally:
            # a stop, Ctrl-C or a crash keeps the last finished call's state
            if mngr is not None and steps > last_ckpt:
                self._save(mngr, host_ts, steps, run_wall(), marks)
                self._log(f"{stop.why or 'stopped'}: checkpoint saved at {steps:,} env steps")
            stop.restore()
            if log is not None:
                log.close()
        # replicated by construction; a difference between the devices' copies is a bug worth saying
        self.replica_spread = _replica_spread(rep.params) if not dropped else None
        if self.replica_spread:
            self._log(f"warning: the devices' copies of the parameters differ by up to {self.replica_spread:.3g}")
        steady = float(np.median(call_times[1:])) if len(call_times) > 1 else None
        # host arrays: a device op here would queue behind a dropped call and hold the stop for its whole length
        result = TrainResult(
            config=cfg, output=out, env_steps=steps, wall_time_s=clock(), time_to_first_step_s=first_step_s,
            params=params_of(host_ts), metrics=metrics, checkpoint_dir=(out / run_dir.CHECKPOINTS) if out else None,
            history=history, stopped=stop.why,
        )  # fmt: skip
        if out is not None:
            self._finish(result, wall_before, call_times, steady, marks)
        return result

    def _finish(self, result: TrainResult, wall_before: float, call_times: list, steady, marks: dict) -> None:
        """The run directory's plots, summary.json and (unless asked not to) policy.npz."""
        from mjx_biped.plotting import learning_curves

        out, cfg, lay = result.output, self.cfg, self.layout
        learning_curves(out / "metrics.csv", out / "learning_curves.png", title=cfg.name)
        run_wall = wall_before + result.wall_time_s
        summary = {
            "env_steps": result.env_steps,
            "wall_time_s": result.wall_time_s,
            "run_wall_time_s": run_wall,
            "time_to_first_step_s": _finite(result.time_to_first_step_s),
            "compile_estimate_s": _finite(call_times[0] - steady) if steady else None,
            "steady_sps": lay.steps_per_call / steady if steady else None,
            "impl": self.env.impl,
            "num_devices": lay.num_devices,
            "curriculum": self.curriculum.to_meta() if self.curriculum.active else None,
            "eval_success_first_reached": marks,
            **provenance.record(),
            **self._origin,
            "sessions": self._sessions,
            "final": {k: v for k, v in result.metrics.items() if isinstance(v, float) and math.isfinite(v)},
        }
        atomic.write_text(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False))
        if self.export:
            ev = result.metrics.get("eval/success_rate")
            result.policy_path = self._export(result.params, result.env_steps, run_wall, out / "policy.npz", ev)

    def _export(self, params: tuple, steps: int, wall: float, path: Path, eval_success: float | None) -> Path:
        """``path`` (policy.npz) from ``params``, with the env of the stage they trained in and their provenance."""
        from mjx_biped.export import checkpoint_stage_config, export_policy, provenance_of

        meta = self._provenance(steps, wall)
        extra = provenance_of(meta)
        if eval_success is not None and math.isfinite(eval_success):
            extra["eval_success"] = eval_success  # the trainer's MJX evaluation of these weights
        return export_policy(params, checkpoint_stage_config(self.cfg, meta), path, extra)

    def _warn_physics(self, row: dict, warned: set) -> None:
        """Warp's overflows, once each, with how often they happen (never silently)."""
        notes = {
            "physics/buffer_overflow": "contact or constraint buffers overflowed (contacts dropped): raise "
                                       "env.sim.naconmax / env.sim.njmax",
            "physics/solver_limit": f"the solver stopped at its {self.cfg.env.sim.solver_iterations}-iteration "
                                    "budget (env.sim.solver_iterations) before converging",
            "physics/linesearch_limit": f"the line search stopped at its {self.cfg.env.sim.ls_iterations}-iteration "
                                        "budget (env.sim.ls_iterations)",
        }  # fmt: skip
        for key, text in notes.items():
            rate = row.get(key, 0.0)
            if rate > 0 and key not in warned:
                warned.add(key)
                self._log(f"{'warning' if 'buffer' in key else 'note'}: {text} in {rate:.1%} of control steps "
                          "(metrics.csv column " + key + ")")  # fmt: skip

    def _warm_start(self, ts: TrainState) -> tuple[TrainState, int]:
        """``ts`` with the networks, normaliser and optimizer of ``init_from`` (this run's RNG kept)."""
        _, meta = ckpt.read_meta(self.init_from)
        sizes = (meta.get("obs_size"), meta.get("action_size"))
        if sizes != (self.obs_size, self.act_size):
            raise ConfigError(
                "--init-from",
                f"{self.init_from} has observation/action sizes {sizes}, this config {(self.obs_size, self.act_size)}",
            )
        restored, meta = run_dir.restore_train_state(self.init_from, ts)
        self._log(f"initialised from {self.init_from} ({int(meta['env_steps']):,} env steps there); counting from 0")
        return restored._replace(rng=ts.rng), int(meta["env_steps"])

    def _provenance(self, steps: int, wall: float) -> dict:
        """What a checkpoint, and a policy exported from it, record of this training (export.PROVENANCE_KEYS)."""
        return {
            "env_steps": steps,
            "wall_time_s": wall,
            "impl": self.env.impl,
            "curriculum": self.curriculum.to_meta() if self.curriculum.active else None,
            **provenance.record(),
            **self._origin,
            "sessions": self._sessions,
        }

    def _save(self, mngr, host_ts: TrainState, steps: int, wall: float, marks: dict) -> None:
        state = dict(host_ts._asdict(), env_steps=np.asarray(steps, np.int64))
        meta = {
            **self._provenance(steps, wall),
            "config": config_to_dict(self.cfg),
            "obs_size": self.obs_size,
            "action_size": self.act_size,
            "success_marks": marks,
        }
        ckpt.save(mngr, steps, state, meta)
        self._log(f"checkpoint {steps:,}")

    def _save_stage_end(self, out: Path, host_ts: TrainState, steps: int, wall: float, marks: dict, n: int) -> None:
        """``out/stages/stageN``: the state that ended stage N, out of reach of ``keep_checkpoints``."""
        d = run_dir.stage_state(out, n)
        shutil.rmtree(d, ignore_errors=True)  # a resume from before this stage ended passes it again
        mngr = ckpt.manager(d, keep=1)
        try:
            self._save(mngr, host_ts, steps, wall, marks)
        finally:
            mngr.close()
        self._log(f"curriculum: the state that ended stage {n}: {d} (for --init-from)")

    def _log(self, msg: str) -> None:
        if self.verbose and jax.process_index() == 0:
            print(msg, flush=True)


def _without_episodes(row: dict[str, float]) -> dict[str, float]:
    """``row`` with its episode statistics blank (NaN) and no episodes counted."""
    blank = {k: float("nan") for k in row if k.startswith("episode/")}
    return {**row, **blank, "episodes": 0.0}


def _replica_spread(tree) -> float:
    """Largest difference between the devices' copies of a replicated pytree (0 on one device)."""
    spread = 0.0
    for leaf in jax.tree.leaves(tree):
        copies = [np.asarray(s.data) for s in leaf.addressable_shards]
        spread = max([spread, *(float(np.max(np.abs(c - copies[0]), initial=0.0)) for c in copies[1:])])
    return spread


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def train(
    config: Config,
    output: str | Path | None = None,
    resume: bool = False,
    verbose: bool = True,
    init_from: str | Path | None = None,
    export: bool = True,
) -> TrainResult:
    """Train ``config``, as ``train.py`` does (see :class:`Trainer`).

    With ``output``, a new run needs a directory that holds no other run, and the run writes
    checkpoints, logs, plots, summary.json and (``export``) policy.npz there.
    """
    return Trainer(config, output, resume=resume, verbose=verbose, init_from=init_from, export=export).run()
