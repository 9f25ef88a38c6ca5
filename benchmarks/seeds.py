"""Seeds and recipes of one config trained together in one process: time to 50 / 90 / 95 % evaluation success
per member.

    python benchmarks/seeds.py --config paper --seeds 0 1 2 3 --num-envs 2048 --output runs/seeds_paper
    python benchmarks/seeds.py --config paper --seeds 0 1 2 --set ppo.policy_std_scale=0.4 --time-limit 560
    python benchmarks/seeds.py --config paper --seeds 0 1 2 --output runs/pop --recipe base \
        --recipe std0.4:ppo.policy_std_scale=0.4 --recipe std0.4+sym:ppo.policy_std_scale=0.4,ppo.symmetry=loss
    python benchmarks/seeds.py --resume runs/pop --time-limit 560   # on from its newest checkpoint

Trains with :func:`mjx_biped.seeds.train_seeds` (the config's first curriculum stage, every member on one
flat env batch: each ``--recipe`` with each seed), then appends a table to benchmarks/RESULTS.md: per
member, the env steps and wall-clock to each evaluation mark, the last evaluation and training window,
and the aggregate env steps/s. A recipe may change what the training step takes as traced inputs
(mjx_biped.recipes: PPO's learning rate, entropy cost, clipping, initial std scale, symmetry; the env's
task values); anything else is refused in one line. Each ``OUTPUT/[RECIPE/]seed_S`` directory is also a
run that benchmarks/ablation.py reads.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402

MARKS = ("0.5", "0.9", "0.95")


def parse(argv: list[str] | None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="paper")
    ap.add_argument("--seeds", type=int, nargs="+", help="default: 0 1 2")
    ap.add_argument("--num-envs", type=int, help="envs per seed (default: the config's)")
    ap.add_argument("--num-timesteps", type=float, help="env steps per seed (default: the config's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config field")
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--output", type=Path, help="the study's directory (new)")
    where.add_argument("--resume", type=Path, metavar="DIR",
                       help="carry a stopped study on from its newest checkpoint (its own config, seeds, "
                            "recipes and culling; only --time-limit, --name and --report-episodes apply)")  # fmt: skip
    ap.add_argument("--time-limit", type=float, help="stop (and write everything) before this many seconds")
    ap.add_argument(
        "--recipe",
        action="append",
        default=[],
        metavar="NAME[:KEY=VALUE,...]",
        help="a member recipe (repeatable; each with every seed); default: the config alone",
    )
    ap.add_argument(
        "--cull-at",
        type=float,
        nargs="+",
        metavar="SHARE",
        help="stop lagging members at these shares of the budget (mjx_biped.culling), e.g. 0.5 0.75",
    )
    ap.add_argument(
        "--cull-margin",
        type=float,
        default=0.3,
        help="a member stops when its score is more than this below the leader's (default 0.3)",
    )
    ap.add_argument("--cull-keep", type=int, default=1, help="at least this many members train on (default 1)")
    ap.add_argument("--cull-on", default="progress", help="the score: progress (default) or both (with success)")
    ap.add_argument("--name", default="", help="what the RESULTS.md block calls this study")
    ap.add_argument("--report-episodes", type=int, default=20,
                    help="then each member's C-MuJoCo paths and failures (mjx_biped.study_report), this many "
                         "episodes per set on every CPU core (0: none)")  # fmt: skip
    return ap.parse_args(argv)


def rows(study) -> list[list]:
    out = []
    for name, marks, last in zip(study.members, study.marks, study.final):
        to = [f"{marks[m]['env_steps'] / 1e6:.1f} M / {marks[m]['wall_time_s']:.0f} s" if m in marks else "not reached"
              for m in MARKS]  # fmt: skip
        culled = study.culled.get(name)
        trained = f"{culled['env_steps'] / 1e6:.1f} M (culled: {culled['score']:.2f} vs {culled['leader']:.2f})" \
            if culled else f"{study.env_steps / 1e6:.1f} M"  # fmt: skip
        out.append([name, trained, *to, last.get("eval/success_rate"),
                    last.get("episode/success"), last.get("episode/collision"), last.get("episode/fall")])  # fmt: skip
    return out


def _train(args):
    """The study the flags ask for: a new one, or one carried on (``--resume``)."""
    from mjx_biped.config import ConfigError, load_config
    from mjx_biped.culling import CullRule
    from mjx_biped.recipes import parse_recipe
    from mjx_biped.seeds import resume_seeds, train_seeds

    if args.resume is not None:
        given = [f for f, v in (("--seeds", args.seeds), ("--set", args.set), ("--recipe", args.recipe),
                                ("--cull-at", args.cull_at), ("--num-envs", args.num_envs),
                                ("--num-timesteps", args.num_timesteps)) if v]  # fmt: skip
        if given:
            raise ConfigError("--resume", f"a resumed study trains as it started: {', '.join(given)} cannot change")
        return resume_seeds(args.resume, args.time_limit)
    ov = list(args.set)
    if args.num_envs is not None:
        ov.append(("train.num_envs", args.num_envs))
    if args.num_timesteps is not None:
        ov.append(("train.num_timesteps", int(args.num_timesteps)))
    cfg = load_config(args.config, ov)
    if cfg.population.members > 1:  # configs/paper.yaml's: train.py's, a study's members are its seeds x recipes
        print(f"note: {cfg.name}'s population.members {cfg.population.members} is train.py's; here each seed x recipe "
              "is one member, trained alone", flush=True)  # fmt: skip
    recipe_list = [parse_recipe(r) for r in args.recipe] or None
    cull = CullRule(tuple(args.cull_at), args.cull_margin, args.cull_keep, args.cull_on) if args.cull_at else None
    return train_seeds(cfg, args.seeds or [0, 1, 2], args.output, args.time_limit, recipe_list=recipe_list, cull=cull)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    if args.report_episodes < 0:
        print("error: --report-episodes must be >= 0", file=sys.stderr)
        return 2
    from mjx_biped.config import ConfigError

    try:
        study = _train(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    cfg, args.output = study.config, args.output or args.resume
    head = ["member", "env steps", "to 50 %", "to 90 %", "to 95 %", "last eval success", "training success",
            "collision", "fall"]  # fmt: skip
    recipe = args.name or ", ".join([*args.set, *args.recipe]) or (f"resumed {args.resume}" if args.resume else
                                                                    "as configured")  # fmt: skip
    c = study.cull
    notes = (f"{cfg.name} ({recipe}); {cfg.train.num_envs:,} envs per member, {len(study.members)} members in one "
             "process "
             f"(impl={study.impl}): {study.steady_sps:,.0f} env steps/s together, first call "
             f"{study.time_to_first_call_s:.0f} s, {study.wall_time_s:.0f} s in all; evaluation: the trainer's, "
             f"{cfg.train.eval_episodes} MJX episodes of the first stage every {cfg.train.eval_every_steps:,} env steps"
             + (f"; stopped: {study.stopped}" if study.stopped else "")
             + (f"; culled at {list(c.at)} (margin {c.margin:g} on {c.on}): {len(study.culled)} members, "
                f"{study.saved_env_steps / 1e6:.0f} M member env steps saved" if c else ""))  # fmt: skip
    append_results(f"Seeds trained together (benchmarks/seeds.py): {cfg.name}, {recipe}",
                   markdown_table(head, rows(study)), notes)  # fmt: skip
    print(markdown_table(head, rows(study)))
    if args.report_episodes > 0:
        import os

        from mjx_biped import study_report

        report = study_report.report(args.output, args.report_episodes, workers=os.cpu_count() or 1)
        append_results(f"Seed study's members in C MuJoCo (mjx_biped.study_report): {args.output}",
                       study_report.table(report), f"{args.report_episodes} episodes per member and set")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
