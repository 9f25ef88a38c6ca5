"""Env throughput: control steps/s and physics steps/s vs number of envs.

Measures, in one run on one machine:
  * ``env``: the training env (auto-reset wrapper, rewards, observation) under
    jit(vmap), random actions, T steps fused in one lax.scan; for ``--impl c``
    its physics is C MuJoCo on ``env.sim.threads`` (``--threads``) host threads;
  * ``physics``: bare ``mjx.step`` on the same model (robot standing on stiff
    PD servos so contacts stay active), T x substeps steps per call (MJX only);
  * ``mujoco-cpu``: C MuJoCo's multithreaded ``mujoco.rollout`` of the same
    standing robot on all CPU cores (``--cpu-baseline``).

    python benchmarks/env_step.py --num-envs 64 256 --steps 20
    python benchmarks/env_step.py --num-envs 1024 4096 8192 16384 --cpu-baseline
    python benchmarks/env_step.py --num-envs 64 256 --impl c jax --threads 1 2 --cpu-baseline
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from common import append_results, markdown_table  # noqa: E402

STIFF_KP = [5000, 5000, 5000, 6000, 3000, 3000]  # the JVRC-1 description's simulation gains
STIFF_KD = [30, 30, 30, 50, 20, 20]


def bench_env(cfg, num_envs: int, steps: int, repeats: int) -> dict:
    import jax

    from mjx_biped.brax_adapter import TrainingWrapper
    from mjx_biped.env import BipedEnv

    env = TrainingWrapper(BipedEnv(cfg.env, max_worlds=num_envs))

    def run(state, key):
        def body(s, k):
            a = jax.random.uniform(k, (num_envs, 12), minval=-1.0, maxval=1.0)
            return env.step(s, a), ()

        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state

    run = jax.jit(run, donate_argnums=0)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    t0 = time.perf_counter()
    state = run(state, jax.random.PRNGKey(1))
    jax.block_until_ready(state.obs)
    compile_s = time.perf_counter() - t0
    state = run(state, jax.random.PRNGKey(1))
    jax.block_until_ready(state.obs)
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        state = run(state, jax.random.PRNGKey(2 + r))
        jax.block_until_ready(state.obs)
        times.append(time.perf_counter() - t0)
    dt = float(np.median(times))
    ctrl = num_envs * steps / dt
    return {"compile_s": compile_s, "ctrl_sps": ctrl, "phys_sps": ctrl * cfg.env.sim.substeps}


def _standing(cfg):
    from mjx_biped.config import config_from_dict, config_to_dict

    d = config_to_dict(cfg)
    d["env"]["sim"]["kp"], d["env"]["sim"]["kd"] = STIFF_KP, STIFF_KD
    return config_from_dict(d)


def bench_physics(cfg, num_envs: int, steps: int, repeats: int) -> dict:
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from mjx_biped import physics
    from mjx_biped.batching import vmap_chunked
    from mjx_biped.robot_model import build_model

    env_cfg = _standing(cfg).env
    model, info = build_model(env_cfg)
    ph = physics.build(model, env_cfg.sim, max_worlds=num_envs)
    m = ph.model
    qpos, ctrl = jnp.asarray(info.init_qpos, jnp.float32), jnp.asarray(info.default_pose, jnp.float32)
    batch = jax.vmap(lambda _: ph.data0.replace(qpos=qpos, ctrl=ctrl))(jnp.arange(num_envs))
    n = steps * cfg.env.sim.substeps

    def run(d):
        return jax.lax.fori_loop(0, n, lambda _, x: vmap_chunked(lambda one: mjx.step(m, one), ph.batch_limit)(x), d)

    run = jax.jit(run)
    t0 = time.perf_counter()
    out = run(batch)
    jax.block_until_ready(out.qpos)
    compile_s = time.perf_counter() - t0
    out = run(out)  # the output's dtypes are the steady-state input's: compile that too
    jax.block_until_ready(out.qpos)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run(out)
        jax.block_until_ready(out.qpos)
        times.append(time.perf_counter() - t0)
    phys = num_envs * n / float(np.median(times))
    ok = bool(np.all(np.asarray(out.qpos[:, 2]) > 0.6))
    return {"compile_s": compile_s, "phys_sps": phys, "standing": ok}


def bench_mujoco_cpu(cfg, num_envs: int, steps: int, threads: int, repeats: int = 1) -> dict:
    import mujoco
    from mujoco import rollout

    from mjx_biped.robot_model import build_model

    model, info = build_model(_standing(cfg).env)
    data = [mujoco.MjData(model) for _ in range(threads)]
    d = data[0]
    d.qpos[:] = info.init_qpos
    d.ctrl[:] = info.default_pose
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, d, state0, spec)
    n = steps * cfg.env.sim.substeps
    init = np.tile(state0, (num_envs, 1))
    ctrl = np.tile(info.default_pose, (num_envs, n, 1))
    rollout.rollout(model, data, init[:2], ctrl[:2, :10])  # warm the pool
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rollout.rollout(model, data, init, ctrl)
        times.append(time.perf_counter() - t0)
    # the host may be shared: the best sample is the conservative baseline for an MJX / C ratio
    return {"phys_sps": num_envs * n / float(np.median(times)), "best_phys_sps": num_envs * n / min(times),
            "threads": threads}  # fmt: skip


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="paper")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="config override, e.g. env.termination.detection=distance")  # fmt: skip
    p.add_argument("--num-envs", type=int, nargs="+", default=[64, 256])
    p.add_argument("--impl", nargs="+", default=["auto"], choices=["auto", "jax", "warp", "c"],
                   help="simulators to measure, each at every --num-envs (env.sim.impl)")  # fmt: skip
    p.add_argument("--steps", type=int, default=20, help="control steps per timed call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--cpu-baseline", action="store_true", help="also time C MuJoCo's multithreaded rollout")
    p.add_argument("--threads", type=int, nargs="+", default=[os.cpu_count()],
                   help="host threads of impl=c (each a row) and of the C MuJoCo baseline")  # fmt: skip
    p.add_argument("--no-physics", action="store_true", help="skip the bare mjx.step measurement")
    p.add_argument("--no-record", action="store_true", help="do not append to benchmarks/RESULTS.md")
    p.add_argument("--timeout", type=int, default=600, help="seconds per num_envs before giving up (0: none)")
    return p.parse_args(argv)


def measure_row(cfg, impl: str, n: int, threads: int, args) -> list:
    """One table row: the env (and the bare physics, the C MuJoCo baseline as asked) at ``n`` envs."""
    e = bench_env(cfg, n, args.steps, args.repeats)
    row = [impl, threads if impl == "c" else "-", n, e["ctrl_sps"], e["phys_sps"], e["compile_s"]]
    ph = None if args.no_physics or impl == "c" else bench_physics(cfg, n, args.steps, args.repeats)
    if not args.no_physics:
        row += [ph["phys_sps"], ph["compile_s"]] if ph else ["-", "-"]
    if args.cpu_baseline:
        c = bench_mujoco_cpu(cfg, n, args.steps, threads, repeats=args.repeats)
        row += [c["best_phys_sps"]]
        if not args.no_physics:
            row += [ph["phys_sps"] / c["best_phys_sps"] if ph else e["phys_sps"] / c["best_phys_sps"]]
    return row


def headers_of(args) -> list[str]:
    headers = ["impl", "threads", "num_envs", "env ctrl steps/s", "env physics steps/s", "env compile s"]
    if not args.no_physics:
        headers += ["bare mjx.step physics steps/s", "mjx compile s"]
    if args.cpu_baseline:
        headers += [f"C MuJoCo rollout physics steps/s (same threads, best of {args.repeats})"]
        if not args.no_physics:
            headers += ["MJX (impl=c: env) / C MuJoCo"]
    return headers


def main(argv=None) -> int:
    args = parse(argv)
    rows = []

    def hung(signum, frame):
        # a safety net: CPU runs stalled here before mjx_biped/batching.py chunked large batches; fail fast, say so
        print(f"error: no result within {args.timeout} s (stalled XLA run?); rows so far: {rows}", file=sys.stderr)
        os._exit(3)

    alarm = bool(args.timeout) and hasattr(signal, "SIGALRM")
    if alarm:
        signal.signal(signal.SIGALRM, hung)

    from mjx_biped.config import load_config
    from mjx_biped.physics import resolve_impl

    base = load_config(args.config, args.set)
    for impl, n, threads in [(i, n, t) for i in args.impl for n in args.num_envs for t in args.threads]:
        cfg = load_config(args.config, [*args.set, f"env.sim.impl={impl}", f"env.sim.threads={threads}"])
        impl = resolve_impl(cfg.env.sim)
        if impl != "c" and threads != args.threads[0]:
            continue  # MJX takes no thread count: one row per size
        if alarm:
            signal.alarm(args.timeout)
        rows.append(measure_row(cfg, impl, n, threads, args))
        print(" ".join(f"{v:,.0f}" if isinstance(v, float) and v > 100 else str(v) for v in rows[-1]), flush=True)
    if alarm:
        signal.alarm(0)
    table = markdown_table(headers_of(args), rows)
    print(table)
    if not args.no_record:
        append_results(
            "Env throughput (benchmarks/env_step.py)",
            table,
            f"{args.steps} control steps x {base.env.sim.substeps} substeps per timed call, median of {args.repeats}; "
            "env = training wrapper with auto-reset and random actions",
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
