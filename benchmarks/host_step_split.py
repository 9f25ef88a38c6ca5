"""Where impl=c's env step goes: C MuJoCo's rollout, the Python around it, and the env's XLA work.

    python benchmarks/host_step_split.py --config paper --num-envs 2048 8192 --threads 2

The training env (auto-reset, rewards, observation) steps random actions under jit, T steps in one scan, as
benchmarks/env_step.py times it; the host step (mjx_biped.host_sim.HostBatch.step, called from XLA as an FFI
target) and the C rollout inside it are timed from the inside. Beside it, C MuJoCo's bare rollout of the standing
robot on the same threads (env_step.py's baseline), and the physics steps/s of the env's own rollouts (random
actions: robots that fall and lie on the floor touch more). Appends the table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from common import append_results, markdown_table  # noqa: E402


class _Timed:
    """``host.step`` and ``host._pool.rollout`` wrapped to add up their seconds (the FFI target looks them up on
    every call)."""

    def __init__(self, host):
        self.step_s = self.rollout_s = 0.0
        self.calls = 0
        step, pool = host.step, host._pool
        timed = self

        class Pool:
            def rollout(self, *a, **k):
                t0 = time.perf_counter()
                out = pool.rollout(*a, **k)
                timed.rollout_s += time.perf_counter() - t0
                return out

        def stepped(*a):
            t0 = time.perf_counter()
            out = step(*a)
            timed.step_s += time.perf_counter() - t0
            timed.calls += 1
            return out

        host.step, host._pool = stepped, Pool()

    def reset(self) -> None:
        self.step_s = self.rollout_s = 0.0
        self.calls = 0


def split(cfg, num_envs: int, steps: int, repeats: int) -> dict:
    """Per control step (ms, median of ``repeats``): the whole env step, the host step, its C rollout."""
    import jax

    from mjx_biped.brax_adapter import TrainingWrapper
    from mjx_biped.env import BipedEnv

    base = BipedEnv(cfg.env, max_worlds=num_envs)
    env, timed = TrainingWrapper(base), _Timed(base.physics.host)

    def run(state, key):
        def body(s, k):
            return env.step(s, jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)), ()

        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    run = jax.jit(run)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    rows = []
    for r in range(repeats + 2):  # the first two compile and settle
        timed.reset()
        t0 = time.perf_counter()
        state = run(state, jax.random.PRNGKey(1 + r))
        jax.block_until_ready(state.obs)
        rows.append((time.perf_counter() - t0, timed.step_s, timed.rollout_s))
    whole, host, roll = (float(np.median([x[i] for x in rows[2:]])) * 1e3 / steps for i in range(3))
    phys = num_envs * cfg.env.sim.substeps / (roll / 1e3)
    return {"whole_ms": whole, "host_ms": host, "rollout_ms": roll, "env_phys_sps": phys,
            "ctrl_sps": num_envs / (whole / 1e3)}  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--num-envs", type=int, nargs="+", default=[2048])
    p.add_argument("--threads", type=int, default=0, help="C MuJoCo's threads (0: every core)")
    p.add_argument("--steps", type=int, default=20, help="control steps per timed call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-record", action="store_true", help="do not append to benchmarks/RESULTS.md")
    args = p.parse_args(argv)
    import env_step

    from mjx_biped import load_config
    from mjx_biped.host_sim import all_cores

    threads = args.threads or all_cores()
    cfg = load_config(args.config, [("env.sim.impl", "c"), ("env.sim.threads", threads)])
    head = ["num_envs", "env ctrl steps/s", "env step ms", "C rollout ms", "Python round it ms", "XLA rest ms",
            "C rollout share", "env's physics steps/s", "bare standing rollout physics steps/s"]  # fmt: skip
    body = []
    for n in args.num_envs:
        s = split(cfg, n, args.steps, args.repeats)
        bare = env_step.bench_mujoco_cpu(cfg, n, args.steps, threads, repeats=args.repeats)["phys_sps"]
        share = f"{s['rollout_ms'] / s['whole_ms']:.0%}"
        body.append([n, s["ctrl_sps"], s["whole_ms"], s["rollout_ms"], s["host_ms"] - s["rollout_ms"],
                     s["whole_ms"] - s["host_ms"], share, s["env_phys_sps"], bare])  # fmt: skip
        print(markdown_table(head, body[-1:]), flush=True)
    if not args.no_record:
        append_results(f"impl=c's env step split (benchmarks/host_step_split.py): {cfg.name}, {threads} threads",
                       markdown_table(head, body), f"{args.steps} control steps per call, median of {args.repeats}; "
                       "random actions")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
