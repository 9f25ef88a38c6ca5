"""What a second start of the same run pays before its first progress: train.py from a cold compile cache, from
the cache the first start wrote, and with the cache off, each as its own process, several times in turn.

    python benchmarks/restart_compile.py --config paper --num-envs 2048 --set env.sim.impl=c --repeats 3

Each start trains one iteration (evaluation off) into a fresh output directory; the figures are the trainer's
own "first call done after" (compile and one iteration) and the process's wall time. The cold start's cache is
a fresh directory, the warm start's the one it left. ``--baseline DIR``: also start ``DIR/train.py`` (an older
checkout) warm, the same way, for a before/after pair. Appends a table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIRST_CALL = re.compile(r"first call done after ([0-9.]+) s")


def start(tree: Path, args, cache: str) -> tuple[float, float]:
    """(first call s, wall s) of one train.py start in ``tree`` with the compile cache ``cache`` ("off": none)."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, str(tree / "train.py"), "--config", args.config, "--num-envs", str(args.num_envs),
               "--output", str(Path(out) / "run")]  # fmt: skip
        for s in ["train.num_timesteps=1", "train.eval_every_steps=0", *args.set]:
            cmd += ["--set", s]
        env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        env["MJX_BIPED_COMPILE_CACHE"] = cache
        t0 = time.monotonic()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree, timeout=args.timeout)
        wall = time.monotonic() - t0
    m = FIRST_CALL.search(r.stdout)
    if r.returncode != 0 or not m:
        raise SystemExit(f"train.py in {tree} failed (exit {r.returncode}):\n{(r.stdout + r.stderr)[-3000:]}")
    return float(m.group(1)), wall


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="paper")
    ap.add_argument("--num-envs", type=int, default=2048)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override of train.py")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of cold, warm (and baseline), off")
    ap.add_argument("--baseline", type=Path, help="an older checkout to start warm too (its train.py)")
    ap.add_argument("--timeout", type=int, default=900, help="seconds one start may take")
    ap.add_argument("--no-results", action="store_true", help="print only; append nothing to RESULTS.md")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse(argv)
    kinds = ["cold", "warm"] + (["baseline warm"] if args.baseline else []) + ["off"]
    times: dict[str, list] = {k: [] for k in kinds}
    for i in range(args.repeats):
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as old_cache:
            for kind in kinds:
                tree = args.baseline if kind == "baseline warm" else ROOT
                where = {"off": "off", "baseline warm": old_cache}.get(kind, cache)
                if kind == "baseline warm":
                    start(tree, args, where)  # fills its cache: the warm start is the next one
                times[kind].append(start(tree, args, where))
                print(f"round {i + 1}: {kind}: first call {times[kind][-1][0]:.1f} s, wall {times[kind][-1][1]:.1f} s",
                      flush=True)  # fmt: skip
    med = lambda xs: statistics.median(xs)  # noqa: E731
    rows = [[k, f"{med([t[0] for t in v]):.1f} s ({min(t[0] for t in v):.1f}-{max(t[0] for t in v):.1f})",
             f"{med([t[1] for t in v]):.1f} s"] for k, v in times.items()]  # fmt: skip
    table = markdown_table(["start", "first call (compile + 1 iteration): median (min-max)", "process wall, median"],
                           rows)  # fmt: skip
    print(table)
    if not args.no_results:
        note = f"{args.repeats} rounds, one iteration each, evaluation off; warm: the cache its round's cold run wrote"
        if args.baseline:
            note += f"; baseline: {args.baseline}"
        append_results(f"A second start's compile: train.py cold / warm / off ({args.config}, {args.num_envs} envs)",
                       table, note)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
