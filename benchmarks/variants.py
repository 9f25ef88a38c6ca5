"""Config variants side by side: what a physics or detection setting costs.

Each ``--variant`` is a comma-separated list of config overrides; the first
one is the reference. For every num_envs and variant, in one run on one
machine: the full env (as env_step.py), bare ``mjx.step`` of the standing
robot, and C MuJoCo's multithreaded rollout of the same model.

    # touches as simulated contacts or as capsule distances
    python benchmarks/variants.py --num-envs 64 \\
        --variant env.termination.detection=contacts --variant env.termination.detection=distance
    # constraint solver budget (GPU machine)
    python benchmarks/variants.py --num-envs 32768 --threads 16 \\
        --variant env.sim.ls_iterations=8 --variant env.sim.ls_iterations=2 \\
        --variant env.sim.solver_iterations=2,env.sim.ls_iterations=2

Under ``vmap`` MJX runs every env for the most solver and line-search
iterations any env needs (the line search always for all ``ls_iterations``),
where C MuJoCo stops each env as soon as it converges: those budgets cost
MJX more than C MuJoCo.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402
from env_step import bench_env, bench_mujoco_cpu, bench_physics  # noqa: E402


def contact_slots(cfg) -> int:
    """The most contacts one env of this config's model can have (MJX-jax allocates as many slots)."""
    from mjx_biped.robot_model import buffer_sizes, build_model

    model, _ = build_model(cfg.env)
    return buffer_sizes(model)[0]


def parse_variant(text: str) -> list[str]:
    """'a.b=1,c.d=x' -> ['a.b=1', 'c.d=x'] (each checked when the config is built)."""
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items or any("=" not in s for s in items):
        raise argparse.ArgumentTypeError(f"a variant is KEY=VALUE[,KEY=VALUE...], got {text!r}")
    return items


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--variant", type=parse_variant, action="append", required=True, metavar="KEY=VALUE[,...]",
                   help="config overrides of one variant (repeat; the first is the reference)")  # fmt: skip
    p.add_argument("--num-envs", type=int, nargs="+", default=[64])
    p.add_argument("--steps", type=int, default=10, help="control steps per timed call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--cpu-repeats", type=int, default=5, help="C MuJoCo samples (median and best reported)")
    p.add_argument("--threads", type=int, default=os.cpu_count(), help="C MuJoCo rollout threads")
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)

    from mjx_biped.config import ConfigError, load_config

    try:  # every variant is validated before the first (slow) measurement
        cfgs = [load_config(args.config, v) for v in args.variant]
    except ConfigError as e:
        p.error(str(e))
    names = [",".join(s.rsplit(".", 1)[-1] for s in v) for v in args.variant]
    slots = [contact_slots(c) for c in cfgs]
    substeps = cfgs[0].env.sim.substeps
    rows = []
    for n in args.num_envs:
        base = None
        for name, cfg, slot in zip(names, cfgs, slots):
            env = bench_env(cfg, n, args.steps, args.repeats)
            ph = bench_physics(cfg, n, args.steps, args.repeats)
            cpu = bench_mujoco_cpu(cfg, n, args.steps, args.threads, repeats=args.cpu_repeats)
            base = base or env["ctrl_sps"]
            rows.append([n, name, slot, env["ctrl_sps"], env["ctrl_sps"] / base, ph["phys_sps"],
                         cpu["phys_sps"], cpu["best_phys_sps"], ph["phys_sps"] / cpu["best_phys_sps"]])  # fmt: skip
            print(" | ".join(f"{v:,.3g}" if isinstance(v, float) else str(v) for v in rows[-1]), flush=True)
    headers = ["num_envs", "variant", "MJX contact slots", "env ctrl steps/s", "env vs first",
               "bare mjx.step physics steps/s", f"C MuJoCo rollout physics steps/s ({args.threads} threads), median",
               "C MuJoCo, best", "MJX / C MuJoCo best"]  # fmt: skip
    table = markdown_table(headers, rows)
    print(table)
    if not args.no_record:
        append_results("Config variants (benchmarks/variants.py)", table,
                       f"{args.steps} control steps x {substeps} substeps per timed call, median of {args.repeats}; "
                       "env = training wrapper, random actions; bare mjx.step, C MuJoCo: standing robot; "
                       f"C MuJoCo median and best of {args.cpu_repeats}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
