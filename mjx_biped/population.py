"""train.py's population: the config trained as several members with other seeds at once, the laggards
stopped, the best kept (``population.members`` > 1).

One seed of a config may settle where the task is not done (standing before the first obstacle, walking
past the destination): of six seeds of the paper config, four held the paper layout (RESULTS.md, screens
3-5), and the seed, not the recipe, decided which. A population makes the one command independent of that
draw: ``population.members`` members (member ``k``'s seed ``train.seed + k * population.seed_stride``;
member 0 is the plain run's) train together in one process on one env batch (:mod:`mjx_biped.seeds`), those
far behind the leader on the run's own evaluation stop at the rule's points (:mod:`mjx_biped.culling`),
and the member whose last evaluation is best (success, then progress) is the run's policy.

The run directory holds ``population/`` (the study: each member's metrics, policy and config, seeds.json,
seeds.png, the checkpoint a ``--resume`` goes on from), and at the top, as a plain run's: ``config.yaml``,
``policy.npz`` (the chosen member's; its metadata names the population and why it was chosen),
``metrics.csv`` (the chosen member's) and ``summary.json`` (every member's last evaluation, the culled).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mjx_biped import atomic, provenance, run_lock, seeds, study_state
from mjx_biped.config import Config, ConfigError, dump_config, load_config
from mjx_biped.metrics_log import finite_or_none
from mjx_biped.training import TrainResult, cpu_time_warning

STUDY = "population"  # the study's directory in the run directory


def member_seeds(cfg: Config) -> list[int]:
    """The members' seeds: ``train.seed``, then ``seed_stride`` apart."""
    p = cfg.population
    return [cfg.train.seed + k * p.seed_stride for k in range(p.members)]


def check(cfg: Config, init_from) -> None:
    """What a population cannot do, in one line naming the field."""
    if cfg.curriculum.stages:
        raise ConfigError("population.members", "a population trains the config's first curriculum stage only: "
                                                "give curriculum.stages=[] or population.members=1")  # fmt: skip
    if init_from is not None:
        raise ConfigError("--init-from", "a population trains its members from scratch (population.members=1 "
                                         "warm-starts one run)")  # fmt: skip
    if cfg.train.eval_every_steps <= 0:
        raise ConfigError("train.eval_every_steps", "a population chooses its member by evaluation: must be > 0")


def choose(finals: dict[str, dict], culled: dict) -> str:
    """The member to keep: of those not culled, the best last evaluation success, then progress, then the first."""
    alive = [n for n in finals if n not in culled]

    def key(name: str) -> tuple:
        row = finals[name]
        return (_number(row.get("eval/success_rate")), _number(row.get("eval/progress")), -alive.index(name))

    return max(alive, key=key)


def _number(x) -> float:
    x = float("nan") if x is None else float(x)
    return x if x == x else -1.0  # NaN (never evaluated) ranks last


class PopulationRun:
    """``train.py`` with ``population.members`` > 1: :meth:`run` as :meth:`mjx_biped.training.Trainer.run`."""

    def __init__(self, cfg: Config, output: Path | None, resume: bool = False, verbose: bool = True,
                 init_from=None, export: bool = True, lock=None):  # fmt: skip
        check(cfg, init_from)
        if output is None:
            raise ConfigError("population.members", "a population writes a run directory: give --output")
        self.cfg, self.out, self.resume, self.verbose, self.export = cfg, Path(output), resume, verbose, export
        # the run directory's, let go at the end (train.py takes it before JAX is imported; the library's train here)
        self._lock = lock if lock is not None else run_lock.for_run(self.out, resume)

    def run(self) -> TrainResult:
        try:
            return self._run()
        finally:
            if self._lock is not None:
                self._lock.release()

    def _run(self) -> TrainResult:
        study_dir = self.out / STUDY
        if self.resume:
            plan = study_state.read_plan(study_dir)
            if dump_config(plan.config) != dump_config(self.cfg):
                raise ConfigError("--resume", "a population resumes as it started: no --set or flag may change it")
            study = seeds.resume_seeds(study_dir, verbose=self.verbose)
        else:
            self._warn_cpu_time()
            self.out.mkdir(parents=True, exist_ok=True)
            atomic.write_text(self.out / "config.yaml", dump_config(self.cfg))
            study = seeds.train_seeds(self.cfg, member_seeds(self.cfg), study_dir, verbose=self.verbose,
                                      cull=self.cfg.population.rule())  # fmt: skip
        return self._keep(study)

    def _warn_cpu_time(self) -> None:
        import jax

        from mjx_biped.physics import resolve_impl

        t = self.cfg.train
        warning = cpu_time_warning(t.num_timesteps, t.num_envs, resolve_impl(self.cfg.env.sim), jax.default_backend(),
                                   self.cfg.population.members)  # fmt: skip
        if warning and self.verbose:
            print(warning, flush=True)

    def _keep(self, study: seeds.SeedStudy) -> TrainResult:
        """The chosen member's policy, log and summary at the top of the run directory."""
        finals = dict(zip(study.members, study.last_eval))  # a stop's last row may hold no evaluation
        name = choose(finals, study.culled)
        k = study.members.index(name)
        why = {n: {"eval_success": _or_none(r.get("eval/success_rate")),
                   "eval_progress": _or_none(r.get("eval/progress")),
                   "at_env_steps": r.get("env_steps")} for n, r in finals.items()}  # fmt: skip
        record = {"members": study.members, "chosen": name, "seed": study.seeds[k], "last_evaluation": why,
                  "culled": study.culled, "member_env_steps": study.env_steps,
                  "study": str(self.out / STUDY)}  # fmt: skip
        if self.verbose:
            print(f"population of {len(study.members)} x {study.env_steps:,} env steps: kept {name} (last evaluation "
                  f"success {why[name]['eval_success']}); "
                  + ", ".join(f"{n} {v['eval_success']}" + (" culled" if n in study.culled else "")
                              for n, v in why.items()), flush=True)  # fmt: skip
        shutil.copyfile(self.out / STUDY / name / "metrics.csv", self.out / "metrics.csv")
        if study.env_steps:
            from mjx_biped.plotting import learning_curves

            title = f"{self.cfg.name}: {name}"
            learning_curves(self.out / "metrics.csv", self.out / "learning_curves.png", title=title)
        policy, params = None, study.params.get(name)  # none: stopped before its first call ended
        if self.export and params is not None:
            from mjx_biped.export import export_policy

            member_cfg = load_config(self.out / STUDY / name / "config.yaml")
            meta = {"env_steps": study.env_steps, "wall_time_s": study.wall_time_s, "impl": study.impl,
                    **provenance.record(), "seed": study.seeds[k], "init_from": None, "init_env_steps": None,
                    "population": record}  # fmt: skip
            policy = export_policy(params, member_cfg, self.out / "policy.npz", meta)
        summary = {"population": record, "eval_success_first_reached": study.marks[k], "stopped": study.stopped,
                   **provenance.record()}  # fmt: skip
        atomic.write_text(self.out / "summary.json", json.dumps(summary, indent=2))
        return TrainResult(self.cfg, self.out, study.env_steps, study.wall_time_s, study.time_to_first_call_s,
                           params, dict(study.final[k]), self.out / STUDY / study_state.CHECKPOINTS,
                           policy, [], study.stopped, len(study.members))  # fmt: skip


def _or_none(x):
    x = finite_or_none(x)
    return None if x is None else round(x, 4)
