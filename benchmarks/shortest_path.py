"""What the shortest way costs: mjx_biped.shortest_path's plan (once per layout, at reset) and way (per step),
jitted and vmapped over a batch of the config's layouts, on this machine's default JAX device.

    python benchmarks/shortest_path.py --config navigate --batch 2048 8192

Layouts are the config's own (NumPy draws, fixed seeds); each timing is the median of ``--repeats`` calls after
a compile. Appends a table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="navigate")
    ap.add_argument("--batch", type=int, nargs="+", default=[2048, 8192])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp

    from mjx_biped import load_config
    from mjx_biped import scenario as scenario_lib
    from mjx_biped import shortest_path as sp

    cfg = load_config(args.config).env.scenario
    draw = scenario_lib.sample_paper_numpy if cfg.kind == "paper" else scenario_lib.sample_random_numpy
    pool = [draw(np.random.default_rng(s), cfg) for s in range(256)]
    plan = jax.jit(jax.vmap(lambda sc: sp.plan(sc, xp=jnp)))
    way = jax.jit(jax.vmap(lambda p, sc, pl: sp.way(p, sc, pl, xp=jnp)))

    def timed(fn, *a):
        jax.block_until_ready(fn(*a))  # compile
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*a))
            times.append(time.perf_counter() - t0)
        return float(np.median(times))

    rows = []
    for b in args.batch:
        batch = jax.tree.map(lambda *x: jnp.asarray(np.stack(x)), *[pool[i % len(pool)] for i in range(b)])
        plans = plan(batch)
        t_plan, t_way = timed(plan, batch), timed(way, batch.start_xy, batch, plans)
        nodes = int(plans.nodes.shape[1])
        rows.append([b, nodes, f"{t_plan * 1e3:.2f}", f"{t_plan / b * 1e6:.2f}", f"{t_way * 1e3:.2f}",
                     f"{t_way / b * 1e6:.3f}"])  # fmt: skip
        print(rows[-1], flush=True)
    head = ["layouts", "graph nodes", "plan ms (batch)", "plan us / layout", "way ms (batch)", "way us / layout"]
    notes = f"{args.config} layouts, median of {args.repeats} calls after a compile"
    append_results(f"The shortest way's cost (benchmarks/shortest_path.py): {args.config}",
                   markdown_table(head, rows), notes)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
