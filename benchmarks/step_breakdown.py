"""Where an ``mjx.step`` goes: each stage of the pipeline timed on its own.

The stages of MJX's ``step`` (kinematics ... constraint solver, integrator)
are jitted and vmapped one by one over the same batch of varied robot states
(the standing robot pushed by random targets for a few steps, so the solver
sees diverse contacts), and timed like env_step.py. Stages compiled apart
lose the fusion between them, so their sum exceeds the full step; the
shares still say what to cut. Uses MJX's internal stage functions
(``mujoco.mjx._src``): a benchmark, not library code.

    python benchmarks/step_breakdown.py --num-envs 256
    python benchmarks/step_breakdown.py --config random_relative --num-envs 32768 \\
        --set env.sim.solver_iterations=2   # GPU machine
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from common import append_results, markdown_table  # noqa: E402


def stages():
    """(name, fn(m, d) -> d) in the order ``mjx.step`` runs them for this model (no tendons, sensors, cameras)."""
    from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver
    from mujoco.mjx._src.types import IntegratorType

    def integrate(m, d):
        return forward.implicit(m, d) if m.opt.integrator == IntegratorType.IMPLICITFAST else forward.euler(m, d)

    return [
        ("kinematics", smooth.kinematics),
        ("com_pos", smooth.com_pos),
        ("crb (mass matrix)", smooth.crb),
        ("factor_m", smooth.factor_m),
        ("collision", collision_driver.collision),
        ("make_constraint", constraint.make_constraint),
        ("transmission", smooth.transmission),
        ("fwd_velocity (com_vel, passive, rne)", forward.fwd_velocity),
        ("fwd_actuation", forward.fwd_actuation),
        ("fwd_acceleration", forward.fwd_acceleration),
        ("solver", solver.solve),
        ("integrator", integrate),
    ]


def _time(fn, x, repeats: int, inner: int):
    """(median seconds of one call, ``fn(x)``); ``inner`` calls per timed sample."""
    import jax

    out = jax.block_until_ready(fn(x))
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            out = fn(x)
        jax.block_until_ready(out)
        samples.append((time.perf_counter() - t0) / inner)
    return float(np.median(samples)), out


def varied_states(cfg, num_envs: int, warm_steps: int, seed: int = 0):
    """The MJX model, its batched step (jitted) and a batch of standing robots after ``warm_steps`` of it
    towards random joint targets (varied contacts). The step is the one :func:`breakdown` times: one compile."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from mjx_biped.batching import vmap_chunked  # plain vmap on GPUs; bounded chunks on the CPU (hangs)
    from mjx_biped.robot_model import build_model

    model, info = build_model(cfg.env)
    m = mjx.put_model(model)
    key = jax.random.PRNGKey(seed)
    ctrl = jnp.asarray(info.default_pose) + 0.3 * jax.random.uniform(key, (num_envs, 12), minval=-1, maxval=1)
    d0 = mjx.make_data(model).replace(qpos=jnp.asarray(info.init_qpos))
    d = jax.vmap(lambda c: d0.replace(ctrl=c))(ctrl)
    step = jax.jit(vmap_chunked(lambda x: mjx.step(m, x)))
    for _ in range(warm_steps):
        d = step(d)
    return m, step, d


def breakdown(cfg, num_envs: int, repeats: int, inner: int, warm_steps: int) -> list[list]:
    import jax

    from mjx_biped.batching import vmap_chunked

    m, step, d = varied_states(cfg, num_envs, warm_steps)
    rows = []
    full, _ = _time(step, d, repeats, inner)
    x = d
    for name, fn in stages():
        t, x = _time(jax.jit(vmap_chunked(lambda one, fn=fn: fn(m, one))), x, repeats, inner)  # x: the next input
        rows.append([name, t * 1e3, None])
    total = sum(r[1] for r in rows)
    for r in rows:
        r[2] = r[1] / total
    rows.append(["sum of stages", total, 1.0])
    rows.append(["full mjx.step (fused)", full * 1e3, full * 1e3 / total])
    rows.append(["-> physics steps/s", num_envs / full, None])
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--inner", type=int, default=10, help="calls per timed sample")
    p.add_argument("--warm-steps", type=int, default=40, help="physics steps before timing (varied contacts)")
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)

    from mjx_biped.config import ConfigError, load_config

    try:
        cfg = load_config(args.config, args.set)
    except ConfigError as e:
        p.error(str(e))
    rows = breakdown(cfg, args.num_envs, args.repeats, args.inner, args.warm_steps)
    for r in rows:
        r[2] = "" if r[2] is None else f"{r[2]:.0%}"
    table = markdown_table(["stage", f"ms per batch of {args.num_envs}", "share"], rows)
    print(table)
    if not args.no_record:
        sim = cfg.env.sim
        notes = (f"{args.num_envs} envs, solver iterations {sim.solver_iterations}, ls_iterations {sim.ls_iterations}, "
                 f"{sim.integrator}; median of {args.repeats} x {args.inner} calls")  # fmt: skip
        append_results("Step breakdown (benchmarks/step_breakdown.py)", table, notes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
