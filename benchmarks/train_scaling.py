"""Training throughput (PPO included) vs num_envs, next to the env alone, in one run.

For each num_envs: the env-only rate (benchmarks/env_step.py's measurement)
and a short training run (a few PPO calls after the compile), giving the
fraction of the raw env throughput that training keeps, the time to the
first training step, and a scaling plot. ``--time-to-success RUN_DIR``
instead reads a finished run's metrics.csv and reports the wall-clock until
the evaluation success rate first reached the threshold.

    python benchmarks/train_scaling.py --num-envs 2048 8192 32768 --impl jax warp --calls 3 --plot scaling.png
    python benchmarks/train_scaling.py --config paper --num-envs 8 256 --impl c --calls 2   # a CPU: minutes
    python benchmarks/train_scaling.py --time-to-success runs/paper --threshold 0.9
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402


def sized(config: str, num_envs: int, overrides: list[str]) -> list:
    """Overrides for ``num_envs``: the PPO batch grows with it when the config's is too small to split."""
    from mjx_biped.config import load_config

    base = load_config(config, overrides).ppo
    ov = [("train.num_envs", num_envs), *overrides]
    if (base.batch_size * base.num_minibatches) % num_envs:
        ov.append(("ppo.batch_size", max(base.batch_size, num_envs // base.num_minibatches)))
    return ov


def train_config(config: str, calls: int, overrides: list, iterations: int = 1):
    """The config a throughput run trains: ``calls`` compiled calls of ``iterations`` PPO iterations each
    (not the config's log interval, which is millions of env steps: a small batch on a CPU would train for
    an hour), no evaluation and no curriculum (stages change task values, not the cost of a step; a stage
    that ends on evaluation success needs evaluations)."""
    import jax

    from mjx_biped.config import load_config
    from mjx_biped.training import Layout

    ov = [*overrides, ("curriculum.stages", []), ("train.iterations_per_call", iterations)]
    steps = Layout.of(load_config(config, ov), jax.local_device_count()).steps_per_call * calls
    return load_config(config, [*ov, ("train.num_timesteps", steps), ("train.eval_every_steps", 0)])


def train_rate(config: str, num_envs: int, calls: int, overrides: list, iterations: int = 1) -> dict:
    from mjx_biped.training import Trainer

    cfg = train_config(config, calls, overrides, iterations)
    times = []
    trainer = Trainer(cfg, None, verbose=False, export=False)
    result = trainer.run(on_progress=lambda row: times.append(row["sps"]))
    steady = sorted(times[1:])[len(times[1:]) // 2] if len(times) > 1 else float("nan")
    return {"sps": steady, "first_step_s": result.time_to_first_step_s, "steps": result.env_steps,
            "impl": trainer.env.impl, "batch": cfg.ppo.batch_size}  # fmt: skip


def time_to_success(run_dir: Path, threshold: float) -> tuple[float, float] | None:
    """(wall seconds, env steps) at the first row whose eval success rate >= threshold."""
    from mjx_biped.plotting import read_csv

    data = read_csv(run_dir / "metrics.csv")
    if "eval/success_rate" not in data:
        raise SystemExit(f"{run_dir}/metrics.csv has no eval/success_rate (train with train.eval_every_steps > 0)")
    for wall, steps, rate in zip(data["wall_time_s"], data["env_steps"], data["eval/success_rate"]):
        if rate == rate and rate >= threshold:
            return float(wall), float(steps)
    return None


def scaling_plot(rows: list[list], out: Path) -> None:
    from mjx_biped.plotting import _plt, _save

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for impl, ls in (("jax", "--"), ("warp", "-"), ("c", ":")):
        sel = [r for r in rows if r[0] == impl]
        if not sel:
            continue
        n = [r[1] for r in sel]
        ax.plot(n, [r[3] for r in sel], "o" + ls, color="tab:blue", label=f"{impl}: env alone (control steps/s)")
        ax.plot(n, [r[4] for r in sel], "s" + ls, color="tab:orange", label=f"{impl}: training, PPO included")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("num_envs")
    ax.set_ylabel("steps / s")
    ax.grid(alpha=0.3)
    ax.legend()
    _save(fig, out, 110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1024, 2048, 4096, 8192])
    p.add_argument("--impl", nargs="+", default=["auto"], choices=["auto", "jax", "warp", "c"], help="env.sim.impl")
    p.add_argument("--calls", type=int, default=3, help="compiled training calls per size (the first is compile)")
    p.add_argument("--iterations", type=int, default=1, help="PPO iterations per call (train.iterations_per_call)")
    p.add_argument("--env-steps", type=int, default=20, help="control steps per timed env-only call")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    p.add_argument("--plot", type=Path, help="write the scaling curves to this PNG")
    p.add_argument("--time-to-success", type=Path, metavar="RUN_DIR")
    p.add_argument("--threshold", type=float, default=0.9)
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)
    if args.calls < 2 or args.iterations < 1:
        p.error("--calls must be >= 2 (the first is the compile) and --iterations >= 1")

    if args.time_to_success is not None:
        hit = time_to_success(args.time_to_success, args.threshold)
        if hit is None:
            print(f"{args.time_to_success}: eval success never reached {args.threshold:.0%}")
            return 1
        wall, steps = hit
        run, pct = args.time_to_success, f"{args.threshold:.0%}"
        print(f"{run}: eval success >= {pct} after {wall:.0f} s, {steps:,.0f} env steps")
        return 0

    from env_step import bench_env

    from mjx_biped.config import load_config

    rows = []
    for impl in args.impl:
        for n in args.num_envs:
            ov = sized(args.config, n, [*args.set, f"env.sim.impl={impl}"])
            cfg = load_config(args.config, ov)
            env = bench_env(cfg, n, args.env_steps, repeats=3)
            tr = train_rate(args.config, n, args.calls, ov, args.iterations)
            projected = tr["first_step_s"] + 96e6 / tr["sps"]
            rows.append([tr["impl"], n, env["ctrl_sps"], tr["sps"], tr["sps"] / env["ctrl_sps"], tr["first_step_s"],
                         projected, tr["batch"]])  # fmt: skip
            print(" | ".join(f"{v:,.3g}" if isinstance(v, float) else str(v) for v in rows[-1]), flush=True)
    table = markdown_table(
        ["impl", "num_envs", "env alone ctrl steps/s", "training env steps/s", "training / env", "time to first step s",
         "96 M env steps projected s", "ppo.batch_size"], rows,
    )  # fmt: skip
    print(table)
    if args.plot:
        scaling_plot(rows, args.plot)
    if not args.no_record:
        append_results("Training throughput vs num_envs (benchmarks/train_scaling.py)", table,
                       f"config {args.config}; {args.iterations} PPO iteration(s) per call; steady rate = median of "
                       "the calls after the first")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
