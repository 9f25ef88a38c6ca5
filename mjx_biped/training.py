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

A compiled call runs up to ``iterations_per_call`` PPO iterations (a traced count,
so a shorter call needs no second compile; :mod:`mjx_biped.call_size` sizes them
by time too). The host waits for it by
polling, so SIGTERM and Ctrl-C are seen within a fraction of a second even
when a call takes minutes on a CPU: the run then checkpoints the state of the
last finished call and stops.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
import time
from pathlib import Path

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

# before brax, which imports MJX too: physics imports it without its "Failed to import warp" prints
from mjx_biped import physics  # noqa: F401

# isort: split
from brax.training.agents.ppo import networks as ppo_networks

from mjx_biped import atomic, distributed, faults, ppo_iteration, process_role, provenance, run_dir, run_lock, symmetry
from mjx_biped import checkpoint as ckpt
from mjx_biped.brax_adapter import TrainingWrapper
from mjx_biped.call_size import CallSizer
from mjx_biped.config import Config, ConfigError, config_to_dict, dump_config
from mjx_biped.curriculum import Curriculum
from mjx_biped.env import BipedEnv
from mjx_biped.metrics_log import (
    MetricsLog,
    Stopwatch,
    eval_columns,
    finite_or_none,
    fmt_steps,
    plural,
    record_marks,
)
from mjx_biped.ppo_iteration import AXIS, TrainState, init_train_state, make_networks, make_optimizer, params_of
from mjx_biped.signals import StopFlag, call_watching

# env steps/s of the paper config on a 2-core CPU per simulator (RESULTS.md): for the size warning
CPU_SPS = {"jax": 1_600, "c": 4_700}


def cpu_time_warning(env_steps: int, num_envs: int, impl: str, platform: str, members: int = 1) -> str | None:
    """The line a long run on a CPU starts with (from the measured 2-core rate, :data:`CPU_SPS`), or None: a run of
    under about 50 minutes there, or one on an accelerator. ``members``: a population's, each of ``env_steps``."""
    sps = CPU_SPS.get(impl, CPU_SPS["jax"])
    todo = env_steps * members
    if platform != "cpu" or todo <= 50 * sps * 60:
        return None
    each = f"{members} members x " if members > 1 else ""
    return (
        f"warning: {each}{fmt_steps(env_steps)} env steps with {num_envs:,} envs on a CPU take about "
        f"{todo / sps / 3600:.0f} h (about {sps:,} env steps/s on 2 cores, impl={impl}); for a quick run use "
        "--config smoke"
    )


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
    members: int = 1  # a population's (mjx_biped.population): env_steps is each member's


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
    def of(cfg: Config, num_devices: int, processes: int = 1) -> Layout:
        """``num_devices``: this process's; ``processes``: how many such processes each take ``train.num_envs`` envs
        and the whole batch into one update (a multi-process job: its env steps count every process's)."""
        p, t = cfg.ppo, cfg.train
        if t.num_envs % num_devices:
            raise ConfigError("train.num_envs", f"{t.num_envs} envs cannot be split over {num_devices} devices")
        if p.batch_size % num_devices:
            raise ConfigError("ppo.batch_size", f"{p.batch_size} cannot be split over {num_devices} devices")
        unrolls = p.batch_size * p.num_minibatches // t.num_envs
        steps = p.batch_size * p.num_minibatches * p.unroll_length * processes
        k = t.iterations_per_call or max(1, t.log_every_steps // steps)
        return Layout(num_devices, t.num_envs // num_devices, p.batch_size // num_devices, unrolls, steps, k)


def _strong(tree):
    """Strong dtypes as NumPy arrays: a weak-typed leaf would make the second call recompile."""
    return jax.tree.map(lambda x: np.asarray(x, dtype=np.asarray(x).dtype), tree)


@dataclasses.dataclass
class _RunState:
    """What a run carries from one compiled call to the next (host side)."""

    out: Path | None
    mngr: object
    log: MetricsLog | None
    clock: Stopwatch
    start_step: int
    wall_before: float  # wall-clock of earlier sessions of this run (resume)
    marks: dict  # first time evaluation success reached each of SUCCESS_MARKS
    total_iters: int
    sizer: CallSizer
    settled: int  # episode statistics are left blank up to here (after a resume)
    task: object
    rep: object = None  # the training state on the devices
    env_state: object = None
    host_ts: object = None  # the last finished call's state: what a stop or a crash checkpoints
    history: list = dataclasses.field(default_factory=list)
    steps: int = 0
    last_ckpt: int = 0
    last_eval: int = 0
    last_ckpt_s: float = 0.0
    done_iters: int = 0
    first_step_s: float = float("nan")
    call_times: list = dataclasses.field(default_factory=list)
    call_iters: list = dataclasses.field(default_factory=list)  # iterations of each call

    @property
    def finished(self) -> bool:
        """Every iteration of the run has run."""
        return self.done_iters >= self.total_iters

    def steady_per_iteration(self) -> float | None:
        """Median seconds per iteration of the calls after the first (its compile left out)."""
        per = [s / n for s, n in zip(self.call_times[1:], self.call_iters[1:]) if n]
        return float(np.median(per)) if per else None

    metrics: dict = dataclasses.field(default_factory=dict)
    warned: set = dataclasses.field(default_factory=set)
    dropped: bool = False

    def wall(self) -> float:
        """What metrics and checkpoints record: every session's training time."""
        return self.wall_before + self.clock()

    def target(self, lay: Layout) -> int:
        return self.start_step + self.total_iters * lay.steps_per_iteration

    @staticmethod
    def eval_key(seed: int) -> jax.Array:
        return jax.random.PRNGKey(seed + 7919)  # fixed: every evaluation sees the same episodes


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
        lock: run_lock.RunLock | None = None,
    ):
        """``lock``: ``output``'s lock when the caller took it already (train.py does, before the heavy imports);
        else :meth:`run` takes it."""
        self._clock = Stopwatch()  # time to first step counts env build and compile
        self._lock = lock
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
        self.role = process_role.of_this_process()  # alone, or process 0 or another process of a job
        self.cfg = cfg = self.role.run_config(cfg, self.output, resume)
        devices = jax.devices()
        self.devices = devices
        self.mesh = Mesh(np.array(devices), (AXIS,))
        self.layout = Layout.of(cfg, jax.local_device_count(), self.role.processes)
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
        # the whole job's envs, the same keys on every process: each process makes its own devices' shards
        n = self.role.envs(self.cfg.train.num_envs)
        keys = np.asarray(jax.random.split(key, n))
        batched = jax.tree.map(lambda v: np.broadcast_to(v, (n,) + np.shape(v)), task)
        return self._reset(*distributed.put((keys, batched), NamedSharding(self.mesh, P(AXIS))))

    def _set_task(self, env_state, task):
        """Every env's task values set to ``task`` (same shapes and shardings: nothing recompiles)."""
        new = jax.tree.map(
            lambda old, v: distributed.put(np.broadcast_to(v, old.shape).astype(old.dtype), old.sharding),
            env_state.task, task,
        )  # fmt: skip
        return env_state.replace(task=new)

    # ---------------------------------------------------------- evaluation
    def _sizer(self) -> CallSizer:
        """Calls sized by time (train.call_seconds) unless the config fixes their size or a job's processes must
        all run the same count."""
        t = self.cfg.train
        return self.role.sizer(self.layout.iterations_per_call, t.call_seconds, fixed=bool(t.iterations_per_call))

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
        """Train to ``train.num_timesteps``: compiled calls, each followed by the host's bookkeeping; the run
        directory is this process's alone meanwhile (mjx_biped.run_lock)."""
        rs = self._open()
        try:
            return self._train(rs, on_progress)
        finally:
            self._release()

    def _train(self, rs: _RunState, on_progress) -> TrainResult:
        self._announce(rs)
        evaluate = self._build_eval() if self.cfg.train.eval_every_steps > 0 else None
        # in a job every process takes SIGTERM as a stop of the job (the processes agree on it after each call)
        stop = StopFlag(enabled=self.role.takes_stop(rs.out is not None))
        try:
            call = 0
            while not rs.finished:
                got = self._call(rs, call, stop)
                if got is None:
                    break
                row, evaluated = self._bookkeep(rs, call, *got, evaluate)
                if on_progress is not None:
                    on_progress(row)
                if self.curriculum.update(rs.steps, evaluated):
                    self._next_stage(rs, evaluated)
                if self.role.stopped_elsewhere(stop.flag):
                    stop.flag, stop.why = True, "another process of the job stopped"
                self._checkpoint_if_due(rs, last=rs.finished or stop.flag)
                if stop.flag:
                    self._log(f"{stop.why}: checkpoint saved, stopping")
                    break
                call += 1
        except KeyboardInterrupt:
            stop.why = "interrupted"
            raise
        finally:
            # a stop, Ctrl-C or a crash keeps the last finished call's state
            if rs.mngr is not None and rs.steps > rs.last_ckpt:
                self._save(rs.mngr, rs.host_ts, rs.steps, rs.wall(), rs.marks)
                self._log(f"{stop.why or 'stopped'}: checkpoint saved at {rs.steps:,} env steps")
            stop.restore()
            if rs.log is not None:
                rs.log.close()
        return self._result(rs, stop.why)

    def _open(self) -> _RunState:
        """The run directory locked (run_lock), then the starting state and the env batch; a failure lets the lock
        go and leaves no directory the run made."""
        self._lock = self.role.lock(self.output, self.resume, self._lock)
        try:
            self.role.recheck(self.output, self.resume)
            return self._open_locked()
        except BaseException:
            self._release(remove_new=True)
            raise

    def _release(self, remove_new: bool = False) -> None:
        if self._lock is not None:
            self._lock.release(remove_new)
            self._lock = None

    def _open_locked(self) -> _RunState:
        cfg, t = self.cfg, self.cfg.train
        ts = init_train_state(cfg, self.networks, self.obs_size, self.optimizer, jax.random.PRNGKey(t.seed))
        where = {"start_step": 0, "wall_before": 0.0, "marks": {}, "earlier": [], "curriculum": None,
                 "origin": self._origin}  # fmt: skip
        ts, where = self.role.starting(self._starting_state, ts, where)  # a job: process 0's, on every process
        self._origin = where.pop("origin")
        out, mngr = self.role.run_dir(self.output), None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            atomic.write_text(out / "config.yaml", dump_config(cfg))
            mngr = ckpt.manager(out / run_dir.CHECKPOINTS, keep=t.keep_checkpoints)
        if where["curriculum"] is not None:
            self.curriculum.restore(where["curriculum"])
        return self._run_state(ts, out, mngr, where)

    def _starting_state(self, ts: TrainState, where: dict) -> tuple[TrainState, dict]:
        """The run's first state: fresh, warm-started (--init-from) or restored (--resume), and where it stands."""
        out = self.output
        # before the run's directory is made: a source that cannot be read leaves nothing behind
        if self.init_from is not None and not self.resume:
            ts, init_steps = self._warm_start(ts)
            where = {**where, "origin": {"init_from": str(self.init_from), "init_env_steps": init_steps}}
        if out is not None and self.resume:
            ckdir = out / run_dir.CHECKPOINTS
            ts, meta = run_dir.restore_newest_intact(ckdir, ts, out / run_dir.DAMAGED, self._log)
            where = {"start_step": int(meta["env_steps"]), "wall_before": float(meta.get("wall_time_s", 0.0)),
                     "marks": dict(meta.get("success_marks") or {}), "earlier": list(meta.get("sessions") or []),
                     "curriculum": meta.get("curriculum"),
                     # a resumed warm start still names the run it started from
                     "origin": {k: meta.get(k) for k in ("init_from", "init_env_steps")}}  # fmt: skip
            self._log(f"resumed {ckdir} at {where['start_step']:,} env steps ({where['wall_before']:.0f} s of "
                      "training before)")  # fmt: skip
        return ts, where

    def _run_state(self, ts: TrainState, out: Path | None, mngr, where: dict) -> _RunState:
        cfg, lay, t = self.cfg, self.layout, self.cfg.train
        start_step, wall_before, marks = where["start_step"], where["wall_before"], where["marks"]
        earlier = where["earlier"]
        # a run resumed on other machines or commits says so (the top-level commit and device are this session's)
        started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self._sessions = [*earlier, {"from_env_steps": start_step, "started": started, "impl": self.env.impl,
                                     "commit": provenance.commit(), "device": provenance.device()}]  # fmt: skip
        log = MetricsLog(out, t.num_timesteps, resume_step=start_step if self.resume else None) if out else None
        total_iters = lay.iterations(t.num_timesteps, start_step)
        # after a resume every env starts over: until each has finished an episode begun after it (2 episode
        # lengths), the episodes that end are the short ones alone, a false dip in the curve; left blank
        envs = self.role.envs(t.num_envs)  # env steps count every process's envs
        rs = _RunState(out=out, mngr=mngr, log=log, clock=self._clock, start_step=start_step, wall_before=wall_before,
                       marks=marks, total_iters=total_iters, sizer=self._sizer(),
                       settled=start_step + 2 * cfg.env.episode_length * envs if self.resume else start_step,
                       task=self.curriculum.task())  # fmt: skip
        rs.steps = rs.last_ckpt = rs.last_eval = start_step
        rs.last_ckpt_s = self._clock()
        rs.history = list(log.rows) if log is not None else []
        if log is not None:
            log.total = rs.target(lay)
        # one stream for the whole job's envs (each env's draws from its global index): a single process's
        # stream as it was before jobs (the 0 once was the process index), so runs and resumes draw alike
        env_key = jax.random.fold_in(jax.random.fold_in(ts.rng, start_step), 0)
        rs.rep = distributed.put(_strong(ts._replace(rng=jax.random.fold_in(ts.rng, 1))), NamedSharding(self.mesh, P()))
        rs.env_state = self._env_reset(env_key, rs.task)
        rs.host_ts = distributed.fetch(rs.rep)  # the last finished call's state: what a stop or a crash checkpoints
        return rs

    def _announce(self, rs: _RunState) -> None:
        """What the run is about to do, and what is worth knowing before it starts."""
        cfg, lay, t = self.cfg, self.layout, self.cfg.train
        target = rs.target(lay)
        self._log(
            f"{cfg.name}: {t.num_envs:,} envs on {lay.num_devices} x {self.devices[0].device_kind}"
            + self.role.describe()
            + f", {self.env.simulator}, {lay.steps_per_iteration:,} env steps/iteration, "
            + (f"up to {plural(lay.iterations_per_call, 'iteration')}/call (about {rs.sizer.seconds:g} s each, the "
               f"first one iteration), {plural(rs.total_iters, 'iteration')} in all"
               if rs.sizer.seconds > 0 and lay.iterations_per_call > 1 else
               f"{plural(lay.iterations_per_call, 'iteration')}/call, "
               f"{plural(math.ceil(rs.total_iters / lay.iterations_per_call), 'call')}")
        )  # fmt: skip
        if target - rs.start_step != max(t.num_timesteps - rs.start_step, 0):
            self._log(f"train.num_timesteps {t.num_timesteps:,} rounds up to whole iterations: {target:,} env steps "
                      f"({plural(rs.total_iters, 'iteration')} of {lay.steps_per_iteration:,})")  # fmt: skip
        warning = cpu_time_warning(rs.total_iters * lay.steps_per_iteration, t.num_envs, self.env.impl,
                                   self.devices[0].platform)  # fmt: skip
        if warning:
            self._log(warning)
        if self.curriculum.active:
            self._log(f"curriculum: {self.curriculum.describe()} (from {self.curriculum.stage_start:,} env steps)")

    def _call(self, rs: _RunState, call: int, stop: StopFlag):
        """One compiled call: (sums, loss metrics, its env steps, seconds), or None when a stop dropped it."""
        lay = self.layout
        n_iters = rs.sizer.next(rs.total_iters - rs.done_iters)
        if call == 0:
            self._log("compiling the training step and running its first call ...")
        t_call = time.monotonic()
        # several processes finish every call together (a call one of them dropped would hold the others), and a
        # call that waits on a process that died ends the job in one line
        limit = distributed.call_limit(max(rs.call_times, default=None))
        with distributed.Watchdog(limit, distributed.lost(f"training call {call + 1} did not end within {limit} s")):
            out, done = call_watching(self._chunk, stop, rs.rep, rs.env_state, np.int32(n_iters),
                                      drop=self.role.drop_calls)  # fmt: skip
        if not done:
            self._log(f"{stop.why}: stopping; the call in progress is dropped")
            rs.dropped = True
            return None
        rs.rep, rs.env_state, loss_m, sums = out
        sums, loss_m = distributed.fetch((sums, loss_m))
        rs.host_ts = distributed.fetch(rs.rep)
        dt = time.monotonic() - t_call
        rs.call_times.append(dt)
        rs.call_iters.append(n_iters)
        rs.sizer.took(n_iters, dt, compiled=call == 0)
        rs.done_iters += n_iters
        rs.steps += n_iters * lay.steps_per_iteration
        faults.point("call", str(rs.steps))
        if call == 0:
            rs.first_step_s = self._clock()
            self._log(f"first call done after {rs.first_step_s:.1f} s (compile included)")
            stop.arm()
        return sums, loss_m, n_iters * lay.steps_per_iteration, dt

    def _bookkeep(self, rs: _RunState, call: int, sums, loss_m, call_steps: int, dt: float, evaluate):
        """The call's log row (with an evaluation when one is due) and progress line: (row, eval success)."""
        t, lay = self.cfg.train, self.layout
        row = ppo_iteration.metrics_row(rs.steps, rs.wall(), call_steps / dt, sums, loss_m)
        if rs.steps <= rs.settled:
            row = _without_episodes(row)
        evaluated = None
        if evaluate is not None and (rs.steps - rs.last_eval >= t.eval_every_steps or rs.finished):
            key_task = distributed.put((rs.eval_key(t.seed), rs.task), NamedSharding(self.mesh, P()))
            ev = distributed.fetch(evaluate(params_of(rs.rep), *key_task))
            row.update(eval_columns(ev))
            evaluated, rs.last_eval = float(ev["success"]), rs.steps
            record_marks(rs.marks, evaluated, rs.steps, rs.wall())
        row.update(self.curriculum.row())
        self._warn_physics(row, rs.warned)
        self._note_host_warnings(rs.warned)
        rs.metrics = row
        rs.history.append(row)
        if rs.log is not None:
            rs.log.write(row)
            # steady rate: the calls after the first (its compile left out)
            first = lay.steps_per_iteration * rs.call_iters[0]
            rate = (rs.steps - rs.start_step - first) / sum(rs.call_times[1:]) if len(rs.call_times) > 1 else None
            line = rs.log.progress(row, rate, self.curriculum.describe())
            self._log(line + (f" | episode statistics from {rs.settled:,} env steps on (the resume cut every "
                              "episode short)" if rs.steps <= rs.settled else ""))  # fmt: skip
        return row, evaluated

    def _next_stage(self, rs: _RunState, evaluated: float | None) -> None:
        """The curriculum moved on: keep what ended the stage, and give the running envs the new task."""
        cur = self.curriculum
        if rs.out is not None and self.export:
            # the weights that ended the stage: a later, harder stage may undo what they learned
            path = run_dir.stage_policy(rs.out, cur.stage)
            self._export(params_of(rs.host_ts), rs.steps, rs.wall(), path, evaluated)
            self._log(f"curriculum: the policy that ended stage {cur.stage}: {path}")
        if rs.mngr is not None:  # and the whole state, for --init-from: later stages can be tried again
            self._save_stage_end(rs.out, rs.host_ts, rs.steps, rs.wall(), rs.marks, cur.stage)
        rs.task = cur.task()
        rs.env_state = self._set_task(rs.env_state, rs.task)
        why = f" (evaluation success {evaluated:.2f})" if evaluated is not None else ""
        self._log(f"curriculum: {cur.describe()} from {rs.steps:,} env steps{why}")

    def _checkpoint_if_due(self, rs: _RunState, last: bool) -> None:
        """Every ``checkpoint_every_steps``, after a call that ends ``checkpoint_every_s`` late, and at the end."""
        t = self.cfg.train
        late = 0 < t.checkpoint_every_s <= self._clock() - rs.last_ckpt_s
        if rs.mngr is not None and (rs.steps - rs.last_ckpt >= t.checkpoint_every_steps or late or last):
            self._save(rs.mngr, rs.host_ts, rs.steps, rs.wall(), rs.marks)
            rs.last_ckpt, rs.last_ckpt_s = rs.steps, self._clock()

    def _result(self, rs: _RunState, stopped: str) -> TrainResult:
        # replicated by construction; a difference between the devices' copies is a bug worth saying
        self.replica_spread = _replica_spread(rs.rep.params) if not rs.dropped else None
        if self.replica_spread:
            self._log(f"warning: the devices' copies of the parameters differ by up to {self.replica_spread:.3g}")
        out = rs.out
        # host arrays: a device op here would queue behind a dropped call and hold the stop for its whole length
        result = TrainResult(
            config=self.cfg, output=out, env_steps=rs.steps, wall_time_s=self._clock(),
            time_to_first_step_s=rs.first_step_s, params=params_of(rs.host_ts), metrics=rs.metrics,
            checkpoint_dir=(out / run_dir.CHECKPOINTS) if out else None, history=rs.history, stopped=stopped,
        )  # fmt: skip
        if out is not None:
            self._finish(result, rs)
        return result

    def _finish(self, result: TrainResult, rs: _RunState) -> None:
        """The run directory's plots, summary.json and (unless asked not to) policy.npz."""
        from mjx_biped.plotting import learning_curves

        out, cfg, lay, marks = result.output, self.cfg, self.layout, rs.marks
        learning_curves(out / "metrics.csv", out / "learning_curves.png", title=cfg.name)
        run_wall = rs.wall_before + result.wall_time_s
        per_iter = rs.steady_per_iteration()
        summary = {
            "env_steps": result.env_steps,
            "wall_time_s": result.wall_time_s,
            "run_wall_time_s": run_wall,
            "time_to_first_step_s": finite_or_none(result.time_to_first_step_s),
            "compile_estimate_s": finite_or_none(rs.call_times[0] - per_iter * rs.call_iters[0]) if per_iter else None,
            "steady_sps": lay.steps_per_iteration / per_iter if per_iter else None,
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

    def _note_host_warnings(self, warned: set) -> None:
        """impl=c: C MuJoCo's warnings (counted, not printed), one note per kind (not per DOF and time)."""
        host = self.env.physics.host
        kinds: dict[str, int] = {}
        for msg, n in host.warnings.items() if host is not None else ():
            kind = re.sub(r" at DOF \d+|\s*Time = .*$", "", msg)
            kinds[kind] = kinds.get(kind, 0) + n
        for kind, n in kinds.items():
            if kind not in warned:
                warned.add(kind)
                self._log(f"note: C MuJoCo warned '{kind}' ({n} so far): a diverging env, whose episode ends as a "
                          "fall (cause diverged)")  # fmt: skip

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
        if self.verbose and self.role.prints:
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
