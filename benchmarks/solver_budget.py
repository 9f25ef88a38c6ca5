"""The constraint solver budget: how far each (Newton, line-search) budget stops from convergence.

The configs give the solver 4 Newton and 8 line-search iterations; Warp reports
"iterations limit reached" whenever a world stops there unconverged. This
measures what that costs in the physics, on states the policy actually visits:

* states: C MuJoCo episodes of an exported policy on the paper layout from
  8 start headings (walking, turning and falling), every ``--every``-th
  control step, each with its warm start (the previous step's accelerations;
  ``--cold``: zero, as on the first step after a reset);
* reference: C MuJoCo iterated to convergence on each state (float64,
  100 Newton / 50 line-search iterations, tolerance 1e-10);
* for every budget and backend (C MuJoCo, MJX impl=jax, MJX impl=warp where
  it runs), one forward pass per state gives the accelerations ``qacc`` and
  the constraint forces ``qfrc_constraint`` (J^T f: ground contact and joint
  limits), compared as ``|x - x*| / |x*|`` (median and 99th percentile over
  states) with the same backend at 100/50 (what the budget alone costs) and
  with the C reference (budget, float32 and the backend's own contacts);
* "stopped unconverged": the share of states whose solve used every Newton
  iteration without meeting the tolerance (C MuJoCo: its solver statistics;
  warp: its iteration-limit overflow bit; impl=jax reports none, so "-"), and
  for warp the share whose line search used all its iterations;
* ms per forward pass of the whole batch (a speed only on the GPU, where
  ``--batch`` repeats the states to a training-sized batch; a control step is
  ``substeps`` of these, see variants.py for the env's rate).

    python benchmarks/solver_budget.py --budget 1/1 2/2 4/8 8/16 20/50
    python benchmarks/solver_budget.py --policy random     # the states at the start of training
    MJX_BIPED_WARP_ON_CPU=1 python benchmarks/solver_budget.py --impl jax warp   # warp's CPU kernels
    python benchmarks/solver_budget.py --impl jax warp --batch 8192 --budget 2/2 4/8 8/16   # GPU: speed too
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from common import append_results, markdown_table  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_POLICY = ROOT / "assets" / "policies" / "random_relative_wide_324M.npz"
REFERENCE = (100, 50, 1e-10)  # Newton iterations, line-search iterations, tolerance


def parse_budget(text: str) -> tuple[int, int]:
    try:
        newton, ls = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a budget is NEWTON/LINESEARCH, e.g. 4/8, got {text!r}") from None
    if newton < 1 or ls < 1:
        raise argparse.ArgumentTypeError(f"iterations must be >= 1, got {text!r}")
    return newton, ls


class RandomActions:
    """Uniform random actions: the states of a policy at the start of training."""

    def __init__(self, observation_size: int, seed: int):
        self.observation_size, self.rng = observation_size, np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 12)


def collect_states(policy: str, config: str, every: int, episodes: int, seed: int) -> tuple[dict, object, object, list]:
    """States of C MuJoCo episodes (arrays qpos, qvel, ctrl, qacc_warmstart, mocap_pos), the C model that made
    them, the env config and the episodes' outcomes.

    ``policy``: an exported policy.npz (its own config), or "random" (uniform actions, config ``config``).
    """
    import dataclasses

    from mjx_biped import load_config, observation
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.evaluate import HEADINGS_DEG, turned
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    if policy == "random":
        env_cfg = load_config(config).env
        actor = RandomActions(observation.observation_size(env_cfg.obs_mode, env_cfg.scenario.max_obstacles), seed)
    else:
        actor = NumpyPolicy(policy)
        env_cfg = actor.config().env
    cfg = dataclasses.replace(env_cfg, init_yaw_noise=0.0)
    runner = MujocoRunner(cfg, actor)
    base = scenario_lib.paper_scenario(cfg.scenario)
    fields = ("qpos", "qvel", "ctrl", "qacc_warmstart", "mocap_pos")
    states: dict[str, list] = {f: [] for f in fields}
    count = 0

    def record(_model, d):
        nonlocal count
        count += 1
        if count % every == 0 and np.all(np.isfinite(d.qacc_warmstart)):
            for f in fields:
                states[f].append(np.array(getattr(d, f)))

    rng = np.random.default_rng(seed)
    outcomes = []
    for h in HEADINGS_DEG:
        for _ in range(episodes):
            outcomes.append(runner.episode(turned(base, h), rng, frame_fn=record).outcome)
    return {f: np.stack(v) for f, v in states.items()}, runner.model, cfg, outcomes


def c_forward(model, states: dict, newton: int, ls: int, tolerance: float | None = None) -> dict:
    """C MuJoCo's forward pass of every state at a budget (``tolerance`` None: the model's own): qacc,
    qfrc_constraint, share stopped unconverged."""
    import mujoco

    saved = model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance
    tolerance = model.opt.tolerance if tolerance is None else tolerance
    model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance = newton, ls, tolerance
    d = mujoco.MjData(model)
    n = len(states["qpos"])
    qacc, qfrc, stopped = np.zeros((n, model.nv)), np.zeros((n, model.nv)), np.zeros(n, bool)
    t0 = time.perf_counter()
    try:
        for i in range(n):
            for f in states:
                getattr(d, f)[:] = states[f][i]
            mujoco.mj_forward(model, d)
            qacc[i], qfrc[i] = d.qacc, d.qfrc_constraint
            # as Warp's iteration-limit flag: every Newton iteration used and neither criterion met
            # (the statistics of island 0, the robot; mjNSOLVER entries per island)
            it = int(d.solver_niter[0])
            last = d.solver[it - 1] if it else None
            stopped[i] = it >= newton and min(last.improvement, last.gradient) >= tolerance
    finally:
        model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance = saved
    ms = (time.perf_counter() - t0) * 1e3
    return {"qacc": qacc, "qfrc": qfrc, "at_limit": float(np.mean(stopped)), "ls_limit": None, "ms": ms}


def mjx_forward(env_cfg, states: dict, impl: str, newton: int, ls: int, repeats: int, batch: int = 0) -> dict:
    """MJX's forward pass of every state (one batch) at a budget, for impl jax or warp.

    ``batch`` > the number of states times a batch of that many worlds (the states repeated), as
    training steps thousands at once; the errors are of the states themselves.
    """
    import dataclasses

    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from mjx_biped import physics
    from mjx_biped.batching import vmap_chunked
    from mjx_biped.robot_model import build_model

    sim = dataclasses.replace(env_cfg.sim, impl=impl, solver_iterations=newton, ls_iterations=ls)
    mj_model, _ = build_model(dataclasses.replace(env_cfg, sim=sim))
    n = len(states["qpos"])
    size = max(n, batch)
    phys = physics.build(mj_model, sim, max_worlds=size)

    def one(s):
        d = phys.data0.replace(**{f: jnp.asarray(v, jnp.float32) for f, v in s.items()})
        d = mjx.forward(phys.model, d)
        return d.qacc, d.qfrc_constraint, physics.overflow_bits(d)

    run = jax.jit(vmap_chunked(one, phys.batch_limit))
    args = {f: jnp.asarray(np.resize(v, (size, *v.shape[1:]))) for f, v in states.items()}
    jax.block_until_ready(run(args))  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        qacc, qfrc, bits = jax.block_until_ready(run(args))
        times.append(time.perf_counter() - t0)
    qacc, qfrc, bits = (np.asarray(x)[:n] for x in (qacc, qfrc, bits))

    def share(bit):
        return float(np.mean((bits & bit) != 0)) if impl == "warp" else None

    return {"qacc": np.asarray(qacc, float), "qfrc": np.asarray(qfrc, float), "at_limit": share(physics.ITERATIONS),
            "ls_limit": share(physics.LS_ITERATIONS), "ms": float(np.median(times)) * 1e3}  # fmt: skip


def relative_error(x: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Median and 99th percentile over states of |x - ref| / |ref| (rows with |ref| ~ 0 compared absolutely)."""
    err = np.linalg.norm(x - ref, axis=1) / np.maximum(np.linalg.norm(ref, axis=1), 1e-6)
    return float(np.median(err)), float(np.percentile(err, 99))


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--policy",
        default=str(DEFAULT_POLICY),
        help="exported policy whose states are measured, or 'random' (uniform actions)",
    )
    p.add_argument("--config", default="paper", help="the env of --policy random")
    p.add_argument("--budget", type=parse_budget, nargs="+", default=[(1, 1), (2, 2), (4, 8), (8, 16), (20, 50)],
                   metavar="NEWTON/LS")  # fmt: skip
    p.add_argument("--impl", nargs="+", default=["c", "jax"], choices=["c", "jax", "warp"],
                   help="backends: c (C MuJoCo), jax, warp (MJX)")  # fmt: skip
    p.add_argument("--every", type=int, default=10, help="keep every N-th control step's state")
    p.add_argument("--episodes", type=int, default=1, help="episodes per start heading")
    p.add_argument("--repeats", type=int, default=3, help="timed MJX calls (median)")
    p.add_argument("--batch", type=int, default=0, help="MJX worlds per timed call (the states repeated; GPU speed)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cold", action="store_true", help="solve from zero accelerations (a step after a reset)")
    p.add_argument("--no-record", action="store_true", help="print only; do not append to RESULTS.md")
    args = p.parse_args(argv)
    if args.every < 1 or args.episodes < 1 or args.repeats < 1 or args.batch < 0:
        p.error("--every, --episodes and --repeats must be >= 1, --batch >= 0")
    if args.policy != "random" and not Path(args.policy).is_file():
        p.error(f"--policy {args.policy}: no such file (an exported policy.npz, or 'random')")
    if "warp" in args.impl:
        from mjx_biped import physics

        ok, why = physics.warp_status()
        if not ok:
            p.error(f"--impl warp cannot run here: {why}")
    return p, args


def budget_rows(args, model, env_cfg, states, ref) -> list[list]:
    """Each backend at each budget: its errors against its own converged answer and C MuJoCo's, and its cost."""
    rows = []
    for impl in args.impl:
        # the reference budget is usually in the list too: one solve (for MJX, one compile) serves both
        @functools.cache
        def solve(newton, ls, impl=impl):
            if impl == "c":
                return c_forward(model, states, newton, ls)
            return mjx_forward(env_cfg, states, impl, newton, ls, args.repeats, args.batch)

        own = solve(*REFERENCE[:2])  # the backend's own answer at the reference budget (its float precision)
        for newton, ls in args.budget:
            r = solve(newton, ls)
            cells = [relative_error(r["qacc"], own["qacc"]), relative_error(r["qfrc"], own["qfrc"]),
                     relative_error(r["qfrc"], ref["qfrc"])]  # fmt: skip
            limit, ls_limit = ("-" if v is None else f"{v:.1%}" for v in (r["at_limit"], r["ls_limit"]))
            rows.append([{"c": "C MuJoCo"}.get(impl, f"MJX {impl}"), f"{newton}/{ls}",
                         *(f"{m:.1e} / {q:.1e}" for m, q in cells), limit, ls_limit, f"{r['ms']:.1f}"])  # fmt: skip
            print(" | ".join(rows[-1]), flush=True)
    return rows


def main(argv=None) -> int:
    p, args = parse(argv)
    t0 = time.monotonic()
    try:
        states, model, env_cfg, outcomes = collect_states(args.policy, args.config, args.every, args.episodes,
                                                          args.seed)  # fmt: skip
    except (ValueError, FileNotFoundError) as e:  # a bad policy file or config name: one line
        p.error(str(e))
    if args.cold:
        states["qacc_warmstart"] = np.zeros_like(states["qacc_warmstart"])
    n = len(states["qpos"])
    kinds = {o: outcomes.count(o) for o in sorted(set(outcomes))}
    print(f"{n} states from {len(outcomes)} C MuJoCo episodes ({kinds}) in {time.monotonic() - t0:.0f} s", flush=True)
    ref = c_forward(model, states, *REFERENCE)
    print(f"reference: C MuJoCo {REFERENCE[0]}/{REFERENCE[1]}, tolerance {REFERENCE[2]:g}: "
          f"{ref['at_limit']:.1%} of states still at the limit", flush=True)  # fmt: skip

    headers = ["backend", "budget", "qacc error vs own converged (median / p99)",
               "constraint force error vs own converged (median / p99)",
               "constraint force error vs C converged (median / p99)", "stopped unconverged", "line search at budget",
               f"ms per forward (C: {n} states; MJX: batch of {max(n, args.batch)})"]  # fmt: skip
    table = markdown_table(headers, budget_rows(args, model, env_cfg, states, ref))
    steps = "every control step" if args.every == 1 else f"every {args.every}th control step"
    print(table)
    if not args.no_record:
        append_results("Solver budget against convergence (benchmarks/solver_budget.py)", table,
                       f"policy {Path(args.policy).name}; {n} states ({steps} of "
                       f"{len(outcomes)} episodes on the paper layout from 8 start headings: {kinds}), "
                       f"{'cold (zero warm start)' if args.cold else 'warm-started from the previous step'}; "
                       f"reference C MuJoCo {REFERENCE[0]}/{REFERENCE[1]} at tolerance {REFERENCE[2]:g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
