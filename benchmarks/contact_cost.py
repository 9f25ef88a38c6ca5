"""What the leg contact pairs cost: ``env.termination.detection`` contacts vs distance.

Every env carries static contact slots for 8 foot-floor, 9 leg-leg and 24
leg-obstacle pairs; MJX solves for all of them every step, C MuJoCo only for
those that touch. Training ends an episode at the first leg-leg or obstacle
touch, so ``detection: distance`` measures those 33 pairs as capsule
distances and leaves them out of the physics. This times both settings side
by side in one run: the full env (as env_step.py), bare ``mjx.step`` of the
standing robot and C MuJoCo's multithreaded rollout of the same model.

    python benchmarks/contact_cost.py --num-envs 64
    python benchmarks/contact_cost.py --num-envs 8192 32768 --threads 16   # GPU machine
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402
from env_step import bench_env, bench_mujoco_cpu, bench_physics  # noqa: E402

MODES = ("contacts", "distance")


def contact_slots(cfg) -> int:
    """Contact slots per env in MJX for this config's model."""
    from mujoco import mjx

    from mjx_biped.robot_model import build_model

    model, _ = build_model(cfg.env)
    return int(mjx.make_data(model)._impl.contact.dist.shape[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--num-envs", type=int, nargs="+", default=[64])
    p.add_argument("--steps", type=int, default=10, help="control steps per timed call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=os.cpu_count(), help="C MuJoCo rollout threads")
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)

    from mjx_biped.config import load_config

    substeps = load_config(args.config).env.sim.substeps
    rows = []
    for n in args.num_envs:
        base = None
        for mode in MODES:
            cfg = load_config(args.config, [("env.termination.detection", mode)])
            env = bench_env(cfg, n, args.steps, args.repeats)
            ph = bench_physics(cfg, n, args.steps, args.repeats)
            cpu = bench_mujoco_cpu(cfg, n, args.steps, args.threads, repeats=args.repeats)
            base = base or env["ctrl_sps"]
            rows.append([n, mode, contact_slots(cfg), env["ctrl_sps"], env["ctrl_sps"] / base, ph["phys_sps"],
                         cpu["phys_sps"], ph["phys_sps"] / cpu["phys_sps"]])  # fmt: skip
            print(" | ".join(f"{v:,.3g}" if isinstance(v, float) else str(v) for v in rows[-1]), flush=True)
    headers = ["num_envs", "detection", "MJX contact slots", "env ctrl steps/s", "env vs contacts",
               "bare mjx.step physics steps/s", f"C MuJoCo rollout physics steps/s ({args.threads} threads)",
               "MJX / C MuJoCo"]  # fmt: skip
    table = markdown_table(headers, rows)
    print(table)
    if not args.no_record:
        append_results("Contact cost (benchmarks/contact_cost.py)", table,
                       f"{args.steps} control steps x {substeps} substeps per timed call, median of {args.repeats}; "
                       "env = training wrapper, random actions; bare mjx.step, C MuJoCo: standing robot")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
