"""Training across processes: the same run as 1 process and as a job of N processes on this machine (localhost).

    python benchmarks/multi_process.py --processes 1 2 --num-envs 64 --num-timesteps 40960 --impl c

Each process takes ``--num-envs`` envs (a job of N steps N times as many) and its share of the host's cores
(C MuJoCo threads: cores / N). The rate is the job's env steps per second over its calls after the first
(``metrics.csv``, the compile left out). Appends a table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import csv
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="smoke")
    ap.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--num-envs", type=int, default=64, help="envs per process")
    ap.add_argument("--num-timesteps", type=int, default=40960, help="the job's env steps")
    ap.add_argument("--impl", default="c", help="env.sim.impl")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    return ap.parse_args(argv)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def run_job(args, n: int, out: Path) -> dict:
    """One job of ``n`` processes: its wall time and steady env steps/s (from process 0's metrics)."""
    threads = max(1, (os.cpu_count() or 1) // n)
    sets = [*args.set, f"env.sim.impl={args.impl}", f"env.sim.threads={threads}", "train.eval_every_steps=0"]
    base = [sys.executable, str(ROOT / "train.py"), "--config", args.config, "--num-envs", str(args.num_envs),
            "--num-timesteps", str(args.num_timesteps), "--quiet", "--no-export", "--output", str(out),
            *[a for s in sets for a in ("--set", s)]]  # fmt: skip
    job = [] if n == 1 else ["--coordinator", f"localhost:{_port()}", "--num-processes", str(n)]
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    t0 = time.monotonic()
    ids = [["--process-id", str(i)] if n > 1 else [] for i in range(n)]
    procs = [subprocess.Popen([*base, *job, *pid], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for pid in ids]  # fmt: skip
    texts = [p.communicate()[0] for p in procs]
    wall = time.monotonic() - t0
    if any(p.returncode for p in procs):
        raise SystemExit(f"a job of {n} failed:\n" + "\n".join(t[-2000:] for t in texts))
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    steps = [float(r["env_steps"]) for r in rows]
    times = [float(r["wall_time_s"]) for r in rows]
    sps = (steps[-1] - steps[0]) / (times[-1] - times[0]) if len(rows) > 1 else float("nan")
    return {"processes": n, "envs": n * args.num_envs, "threads": threads, "sps": sps, "wall": wall,
            "steps": steps[-1]}  # fmt: skip


def main(argv=None) -> int:
    args = parse(argv)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.processes:
            r = run_job(args, n, Path(tmp) / f"job{n}")
            results.append(r)
            print(f"{n} process(es): {r['envs']} envs, {r['sps']:,.0f} env steps/s steady, {r['wall']:.0f} s in all")
    base = results[0]["sps"]
    head = ["processes", "envs (job)", "C MuJoCo threads each", "env steps/s (job, steady)", "vs the first row",
            "wall s (start, compile, all)"]  # fmt: skip
    rows = [[r["processes"], r["envs"], r["threads"], f"{r['sps']:,.0f}", f"{r['sps'] / base:.2f}x",
             f"{r['wall']:.0f}"] for r in results]  # fmt: skip
    notes = (
        f"{args.config}, impl={args.impl}, {args.num_envs} envs per process, {args.num_timesteps:,} env steps "
        "per job, jax.distributed on localhost (gloo collectives); steady = the calls after the first"
    )
    append_results("Training across processes (benchmarks/multi_process.py)", markdown_table(head, rows), notes)
    print(markdown_table(head, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
