"""A seed study's host loop (:mod:`mjx_biped.seeds`): its calls, evaluations, marks, logs, exports,
checkpoints (:mod:`mjx_biped.study_state`) and the culling of lagging members (:mod:`mjx_biped.culling`), and
what it returns (:class:`SeedStudy`)."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjx_biped import atomic, faults, ppo_iteration, provenance, recipes, study_state
from mjx_biped.config import Config
from mjx_biped.culling import CullRule, checkpoint_due, lagging, points_passed
from mjx_biped.curriculum import Curriculum
from mjx_biped.metrics_log import MetricsLog, Stopwatch, eval_columns, finite_or_none, fmt_steps, record_marks
from mjx_biped.signals import StopFlag, call_watching


@dataclasses.dataclass
class SeedStudy:
    """What :func:`train_seeds` ran and measured."""

    config: Config
    seeds: list[int]  # per member
    env_steps: int  # per member
    wall_time_s: float
    time_to_first_call_s: float
    steady_sps: float  # env steps/s of all members together, compile left out
    impl: str
    marks: list[dict]  # per member: {"0.5": {"env_steps", "wall_time_s"}, ...}
    final: list[dict]  # per member: its last log row
    stopped: str = ""
    members: list[str] = dataclasses.field(default_factory=list)  # per member: RECIPE/seed_S or seed_S
    # per member stopped for lagging (mjx_biped.culling): its env steps, score and the leader's then
    culled: dict = dataclasses.field(default_factory=dict)
    saved_env_steps: int = 0  # member env steps the culled members did not train
    cull: CullRule | None = None  # the rule it culled by
    # per member still training at the end: its last weights (normalizer, policy, value), NumPy
    params: dict = dataclasses.field(default_factory=dict, repr=False)
    # per member: its last evaluation's columns (env_steps, eval/...), which a stop's last row may not hold
    last_eval: list = dataclasses.field(default_factory=list)


def members_envs(env_state, num_members: int, keep: list[int]):
    """The envs of members ``keep`` (their order kept) out of a population's flat, member-fastest env batch (env
    ``g`` is member ``g % num_members``), on the host; None when some leaf is not one row per env (a backend's
    buffers shared by all worlds), and then the kept members start fresh episodes."""
    host = jax.device_get(env_state)
    leaves = jax.tree.leaves(host)
    n = leaves[0].shape[0] if leaves and np.ndim(leaves[0]) else 0
    if n == 0 or n % num_members or any(np.ndim(x) == 0 or x.shape[0] != n for x in leaves):
        return None
    idx = np.arange(n).reshape(n // num_members, num_members)[:, keep].reshape(-1)
    return jax.tree.map(lambda x: x[idx], host)


def _seed_tree(tree, s: int):
    return jax.tree.map(lambda x: x[s], tree)


class StudyLoop:
    """The study's host loop: calls, evaluations, marks, logs, exports, checkpoints, and the culling of lagging
    members.

    Per-member records are indexed by the member's place in the study (``self.members``); the population
    in training (``self.b``) holds the members still active, ``self.active[k]`` being its ``k``-th."""

    def __init__(self, cfg: Config, b, out: Path, logs: list[MetricsLog | None], clock, say,
                 cull: CullRule | None, members: list[recipes.Member], rebuild: Callable):  # fmt: skip
        # b: the compiled population of the active members (seeds._Batched); rebuild(cfg, members): a smaller one
        self.cfg, self.b, self.members, self.out, self.logs = cfg, b, members, out, logs
        self.rebuild = rebuild
        self.clock, self.say = clock, say
        self.session = Stopwatch()  # this session's time (the time limit's), from the study's start like clock
        self.session.t0 = clock.t0
        n = len(self.members)
        self.active = [members.index(m) for m in b.members]
        self.cull, self.culled, self.judged = cull, {}, 0
        self.marks: list[dict] = [{} for _ in range(n)]
        self.final: list[dict] = [{} for _ in range(n)]
        self.evaluated: list[dict] = [{} for _ in range(n)]  # per member: its last evaluation's columns
        self.passed = [False] * n  # first stage's threshold passed (policy_stage1.npz written)
        self.steps, self.first_call_s, self.steady_rates, self.stopped = 0, float("nan"), [], ""
        self.host_ts, self.calls_since_build, self.last_eval, self.saved_at = None, 0, 0, -1
        self.target = b.target
        cur = Curriculum(b.cfg)  # the first stage's end, as train.py would see it (0.9 without a curriculum)
        self.threshold = cur.stages[0].success if cur.active and cur.stages[0].success > 0 else 0.9

    # what a checkpoint keeps of the loop (study_state): each a JSON value
    BOOK = ("active", "culled", "judged", "marks", "final", "evaluated", "passed", "steps", "first_call_s",
            "steady_rates", "last_eval")  # fmt: skip

    def _book(self) -> dict:
        book = {k: getattr(self, k) for k in self.BOOK}
        book["active"] = [self.members[i].name for i in self.active]
        for key in ("final", "evaluated"):
            book[key] = [{k: finite_or_none(v) for k, v in row.items()} for row in getattr(self, key)]
        return {**book, "first_call_s": finite_or_none(self.first_call_s), "wall_time_s": self.clock()}

    def resume(self, book: dict) -> None:
        """The loop as the checkpoint left it, with its members' training states (on the host)."""
        names = [m.name for m in self.members]
        for k in self.BOOK:
            setattr(self, k, book[k])
        self.active = [names.index(n) for n in book["active"]]
        for key in ("final", "evaluated"):
            setattr(self, key, [{k: float("nan") if v is None else v for k, v in row.items()} for row in book[key]])
        self.first_call_s = float("nan") if book["first_call_s"] is None else book["first_call_s"]
        self.clock.t0 -= book["wall_time_s"]  # the study's wall-clock goes on from where it stopped
        self.host_ts, self.saved_at = self._restored(), self.steps
        self.say(f"resumed at {fmt_steps(self.steps)} env steps/member ({book['wall_time_s']:.0f} s before), "
                 f"{len(self.active)} of {len(self.members)} members active")  # fmt: skip

    def _restored(self):
        target = jax.device_get(self.b.init(jnp.stack([jax.random.PRNGKey(m.seed) for m in self.b.members])))
        return study_state.restore(self.out, target, self.say)

    def _save(self, mngr) -> None:
        if self.host_ts is not None and self.steps != self.saved_at:
            study_state.save(mngr, self.host_ts, self.steps, self._book())
            self.saved_at = self.steps

    def run(self, time_limit_s: float | None) -> None:
        mngr = study_state.manager(self.out)
        try:
            self._calls(time_limit_s, mngr)
        finally:
            self._save(mngr)  # a stop, a time limit or an error keeps the last finished call
            mngr.close()

    def _calls(self, time_limit_s: float | None, mngr) -> None:
        lay, t, session = self.b.layout, self.b.cfg.train, self.session
        total_iters, done = lay.iterations(t.num_timesteps), self.steps // lay.steps_per_iteration
        resumed = self.host_ts is not None  # new draws for a resume's envs: its own salt
        rep, env_state = self.b.carry_on(self.host_ts, 1000 + done) if resumed else self.b.start()
        eval_key = jax.random.PRNGKey(t.seed + 7919)
        stop, calls = StopFlag(enabled=True), 0
        if done < total_iters:
            self.say("compiling the members' training step and running its first call ...")
        try:
            while done < total_iters:
                n = min(lay.iterations_per_call, total_iters - done)
                t0 = time.monotonic()
                out, finished = call_watching(self.b.chunk, stop, rep, env_state, np.int32(n))
                if not finished:
                    self.stopped = stop.why
                    break
                rep, env_state, loss_m, sums = out
                self.host_ts, sums, loss_m = jax.device_get((rep, sums, loss_m))
                faults.point("call", str(self.steps))  # the reliability tests' kill: nothing of this call kept yet
                took = time.monotonic() - t0
                sps = n * lay.steps_per_iteration * len(self.active) / took
                self.calls_since_build += 1
                if self.calls_since_build > 1:  # a population's first call compiles
                    self.steady_rates.append(sps)
                calls += 1
                if calls == 1:
                    self.first_call_s = self.first_call_s if resumed else session()
                    self.say(f"first call done after {session():.1f} s (compile included)")
                    stop.arm()
                done += n
                self.steps += n * lay.steps_per_iteration
                ev = None
                if self.steps - self.last_eval >= t.eval_every_steps or done == total_iters:
                    ev = jax.device_get(self.b.evaluate(ppo_iteration.params_of(rep), eval_key))
                    self.last_eval = self.steps
                self._record(sps, sums, loss_m, ev)
                if ev is not None and done < total_iters:
                    rep, env_state = self._judge(ev, rep, env_state)
                    self._save(mngr)
                if stop.flag or (time_limit_s and session() + 1.5 * took > time_limit_s):
                    self.stopped = stop.why or f"time limit {time_limit_s:.0f} s"
                    break
        finally:
            stop.restore()

    def _judge(self, ev: dict, rep, env_state):
        """At a culling point: stop the members that lag (export, summary line) and rebuild the population of the
        others, which carry on with their own training states and envs; (training state, envs) to go on with."""
        if self.cull is None or not checkpoint_due(self.cull, self.judged, self.steps, self.target):
            return rep, env_state
        self.judged = points_passed(self.cull, self.steps, self.target)
        scores = [self.cull.score(ev["success"][k], ev["progress"][k]) for k in range(len(self.active))]
        drop = lagging(scores, self.cull)
        leader = max(scores)
        self.say(
            f"culling at {fmt_steps(self.steps)} env steps/member: scores "
            + ", ".join(f"{self.members[i].name} {sc:.2f}" for i, sc in zip(self.active, scores))
            + (f"; stop {', '.join(self.members[self.active[k]].name for k in drop)}" if drop else "; none stops")
        )
        if not drop:
            return rep, env_state
        for k in drop:
            i = self.active[k]
            self._export(k, self.out / self.members[i].name / "policy.npz", self._last_success(i))
            self.culled[self.members[i].name] = {"env_steps": self.steps, "score": scores[k], "leader": leader,
                                                 "saved_env_steps": self.target - self.steps}  # fmt: skip
            self.logs[i].close()
        keep = [k for k in range(len(self.active)) if k not in drop]
        self.host_ts = jax.tree.map(lambda x: x[np.asarray(keep)], self.host_ts)
        envs = members_envs(env_state, len(self.active), keep)
        self.active = [self.active[k] for k in keep]
        self.b = None  # let the larger population's buffers go before the smaller one is built
        self.b = self.rebuild(self.cfg, [self.members[i] for i in self.active])
        self.calls_since_build = 0
        if envs is None:
            self.say("culling: the backend's env state is not one row per env; the kept members start new episodes")
        return self.b.carry_on(self.host_ts, 1 + self.judged, envs)

    def _record(self, sps: float, sums: dict, loss_m: dict, ev: dict | None) -> None:
        """Each active member's row, marks and first-stage export; one progress line for all."""
        wall, parts = self.clock(), []
        for k, i in enumerate(self.active):
            m = self.members[i]
            row = ppo_iteration.metrics_row(self.steps, wall, sps, _seed_tree(sums, k), _seed_tree(loss_m, k))
            if ev is not None:
                self.evaluated[i] = {"env_steps": self.steps, **eval_columns(_seed_tree(ev, k))}
                row.update(self.evaluated[i])
                success = row["eval/success_rate"]
                record_marks(self.marks[i], success, self.steps, wall)
                if success >= self.threshold and not self.passed[i]:
                    self.passed[i] = True
                    self._export(k, self.out / m.name / "policy_stage1.npz", success)
            self.logs[i].write(row)
            self.final[i] = row
            ev_txt = f" eval {row['eval/success_rate']:.2f}" if ev is not None else ""
            parts.append(f"{m.name}: success {row['episode/success']:.2f} fall {row['episode/fall']:.2f}{ev_txt}")
        self.say(f"{fmt_steps(self.steps)} env steps/member, {fmt_steps(sps)} sps, {wall:.0f} s | " + " | ".join(parts))

    def _export(self, k: int, path: Path, eval_success: float | None) -> None:
        """The ``k``-th active member's policy from the last call's weights."""
        from mjx_biped.export import export_policy

        m = self.members[self.active[k]]
        meta = {"env_steps": self.steps, "wall_time_s": self.clock(), "impl": self.b.env.impl, **provenance.record(),
                "seed": m.seed, "recipe": m.recipe, "init_from": None, "init_env_steps": None,  # from scratch
                "trained_with": f"population of {', '.join(x.name for x in self.members)}"}  # fmt: skip
        if eval_success is not None and math.isfinite(eval_success):
            meta["eval_success"] = eval_success
        export_policy(ppo_iteration.params_of(_seed_tree(self.host_ts, k)), m.config, path, meta)

    def finish(self, cfg: Config) -> SeedStudy:
        """Every active member's policy and summary, the study's seeds.json and seeds.png."""
        from mjx_biped.plotting import success_curves

        if self.host_ts is not None:
            for k, i in enumerate(self.active):
                self._export(k, self.out / self.members[i].name / "policy.npz", self._last_success(i))
        names = [m.name for m in self.members]
        steady = float(np.median(self.steady_rates)) if self.steady_rates else float("nan")
        saved = sum(c["saved_env_steps"] for c in self.culled.values())
        impl = self.b.env.impl
        study = SeedStudy(cfg, [m.seed for m in self.members], self.steps, self.clock(), self.first_call_s, steady,
                          impl, self.marks, self.final, self.stopped, names, self.culled, saved,
                          self.cull, self._last_params(), self.evaluated)  # fmt: skip
        for i, m in enumerate(self.members):  # what benchmarks/ablation.py reads of a run directory
            one = {
                "seed": m.seed,
                "recipe": m.recipe,
                "eval_success_first_reached": self.marks[i],
                **({"culled": self.culled[m.name]} if m.name in self.culled else {}),
                **provenance.record(),
            }
            atomic.write_text(self.out / m.name / "summary.json", json.dumps(one, indent=2))
        summary = {k: v for k, v in dataclasses.asdict(study).items() if k not in ("config", "params")}
        summary.update(provenance.record(), config=cfg.name, num_envs_per_seed=cfg.train.num_envs,
                       recipes={m.recipe: recipes.describe(m) for m in self.members},
                       saved_share=saved / max(1, self.target * len(self.members)))  # fmt: skip
        atomic.write_text(self.out / "seeds.json", json.dumps(summary, indent=2, default=finite_or_none))
        if self.steps:
            success_curves({n: self.out / n / "metrics.csv" for n in names}, self.out / "seeds.png",
                           title=f"{cfg.name}: {cfg.train.num_envs:,} envs per member")  # fmt: skip
        if self.culled:
            self.say(f"culling: {len(self.culled)} members stopped early, {fmt_steps(saved)} member env steps "
                     f"({summary['saved_share']:.0%} of the budget) not trained")  # fmt: skip
        self.say(f"seed study: {self.out}/seeds.json" + (f" (stopped: {self.stopped})" if self.stopped else ""))
        return study

    def _last_success(self, i: int) -> float | None:
        return self.evaluated[i].get("eval/success_rate")

    def _last_params(self) -> dict:
        if self.host_ts is None:
            return {}
        return {self.members[i].name: ppo_iteration.params_of(_seed_tree(self.host_ts, k))
                for k, i in enumerate(self.active)}  # fmt: skip
