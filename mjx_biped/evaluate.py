"""Evaluation of an exported policy in C MuJoCo, as the paper reports it and beyond.

``python -m mjx_biped.evaluate --policy policy.npz --output DIR``

Writes to DIR:
  trajectory.png              top view of base paths on the paper layout (paper Fig. 2)
  paper_layout.{md,csv}       success / collision / fall over N episodes (random initial phase)
  robustness.{md,csv,png}     obstacles or destination displaced along the frontal (y) or
                              sagittal (x) axis by 0 .. 1.5 m (SPEC section 8)
  random_layouts.{md,csv}     unseen randomized layouts (fixed evaluation seeds; ``--layouts-set
                              lateral_range=1.4`` and the like draw them unlike the training ones),
                              with the side and size of each path's largest detour, and
  random_trajectories.png     a few of them drawn
  random_layouts_seeds.{md,csv}  the same layouts again with other episode-noise seeds (--noise-seeds)
  mjx_vs_mujoco.md            success rate of the same policy and layouts in MJX and in C MuJoCo (--mjx)
  summary.json                everything above as numbers

Success: the base gets within ``success_radius`` (0.3 m) of the destination
before touching an obstacle, colliding with itself or falling. Every episode
uses the training config's physics unless ``--sim-set`` changes it (e.g. a
policy trained with a small solver budget, evaluated with a larger one).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjx_biped import scenario as scenario_lib
from mjx_biped.config import Config, ConfigError, config_from_dict, config_to_dict
from mjx_biped.numpy_policy import NumpyPolicy, PolicyFileError
from mjx_biped.rollout import MujocoRunner, summarize

AXES = {"frontal": np.array([0.0, 1.0]), "sagittal": np.array([1.0, 0.0])}
TARGETS = ("obstacles", "destination")
DEFAULT_MAGNITUDES = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
RANDOM_SEED_BASE = 10_000  # evaluation layouts: never the training stream (JAX keys)


def _rates(results) -> dict:
    s = summarize(results)
    s.pop("per_episode")
    return s


def displaced_layout(base, target: str, axis: str, magnitude: float, rng: np.random.Generator):
    """Move each obstacle (or the destination) by +-magnitude along the axis, random sign each."""
    direction = AXES[axis]
    if target == "obstacles":
        signs = rng.choice([-1.0, 1.0], size=len(base.obstacle_radius))
        return scenario_lib.displaced(base, obstacle_offset=signs[:, None] * magnitude * direction)
    sign = rng.choice([-1.0, 1.0])
    return scenario_lib.displaced(base, goal_offset=sign * magnitude * direction)


def evaluation_layouts(scenario_cfg, count: int, num_obstacles: int) -> list[scenario_lib.Scenario]:
    """``count`` random layouts with exactly ``num_obstacles`` obstacles (capped at the slot count).

    Fixed seeds from RANDOM_SEED_BASE on, so every evaluation sees the same layouts; draws where the
    sampler could not place every obstacle (``min_gap``) are skipped rather than counted as easier layouts.
    """
    want = min(num_obstacles, scenario_cfg.max_obstacles)
    rcfg = dataclasses.replace(scenario_cfg, min_obstacles=want)
    layouts, seed = [], RANDOM_SEED_BASE
    while len(layouts) < count:
        if seed - RANDOM_SEED_BASE > 100 * (count + 1):
            raise ValueError(f"the random scenario settings rarely fit {want} obstacles: increase "
                             "scenario.lateral_range or lower scenario.min_gap")  # fmt: skip
        sc = scenario_lib.sample_random_numpy(np.random.default_rng(seed), rcfg)
        seed += 1
        if int(np.sum(sc.obstacle_active)) == want:
            layouts.append(sc)
    return layouts


def lateral_excursion(path_xy: np.ndarray, start_xy: np.ndarray, goal_xy: np.ndarray) -> float:
    """Signed largest distance of a path from the start-goal line, positive on its left.

    ``e_t = u x (p_t - s)`` (2-D cross product) with ``u = (g - s) / |g - s|``; returns the ``e_t`` of
    largest magnitude: which way round the obstacles the policy went, and how far.
    """
    start = np.asarray(start_xy, dtype=np.float64)
    u = np.asarray(goal_xy, dtype=np.float64) - start
    u /= np.linalg.norm(u)
    rel = np.asarray(path_xy, dtype=np.float64) - start
    e = u[0] * rel[:, 1] - u[1] * rel[:, 0]
    return float(e[np.argmax(np.abs(e))])


def detour_stats(layouts, results) -> dict:
    """How the paths went round the obstacles: share on the left, median and smallest size (m)."""
    e = np.array([lateral_excursion(r.path_xy, sc.start_xy, sc.goal_xy) for sc, r in zip(layouts, results)])
    return {"detour_left_fraction": float(np.mean(e > 0)), "detour_median_m": float(np.median(np.abs(e))),
            "detour_min_m": float(np.min(np.abs(e)))}  # fmt: skip


def _run_layouts(runner: MujocoRunner, layouts, noise_seed: int) -> tuple[list, dict]:
    """One episode per layout, initial phase and pose noise from ``noise_seed``: results and rates."""
    rng = np.random.default_rng(noise_seed)
    res = [runner.episode(sc, rng) for sc in layouts]
    return res, {**_rates(res), **detour_stats(layouts, res)}


def write_table(rows: list[dict], stem: Path, columns: list[str]) -> None:
    with stem.with_suffix(".csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.2f}"
        return "-" if v is None else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")


RATE_COLUMNS = ["episodes", "success_rate", "collision_rate", "fall_rate", "mean_time_to_goal_s"]
DETOUR_COLUMNS = ["detour_left_fraction", "detour_median_m", "detour_min_m"]


def evaluate(policy_path: Path, output: Path, episodes: int = 100, sweep_episodes: int = 20,
             magnitudes=DEFAULT_MAGNITUDES, random_layouts: int = 100, random_obstacles: int = 4,
             seed: int = 0, mjx: bool = False, log=print, layout_overrides: Sequence[str] = (),
             noise_seeds: Sequence[int] = (), sim_overrides: Sequence[str] = ()) -> dict:  # fmt: skip
    from mjx_biped.plotting import robustness_plot, trajectory_plot

    policy = NumpyPolicy(policy_path)
    trained = policy.config()
    # both checked before any output or episode
    layout_cfg = _override(trained, "scenario", layout_overrides)
    sim_cfg = _override(trained, "sim", sim_overrides)
    output.mkdir(parents=True, exist_ok=True)
    # one protocol for every policy: the paper's start, facing +x (training may randomise the heading)
    cfg = dataclasses.replace(trained.env, init_yaw_noise=0.0, sim=sim_cfg)
    runner = MujocoRunner(cfg, policy)
    summary: dict = {
        "policy": str(policy_path),
        "obs_mode": cfg.obs_mode,
        "success_radius": cfg.scenario.success_radius,
        "layout_overrides": list(layout_overrides),
        "sim_overrides": list(sim_overrides),
        "solver": {"iterations": sim_cfg.solver_iterations, "ls_iterations": sim_cfg.ls_iterations},
    }
    t0 = time.monotonic()

    # 1. the paper layout
    base = scenario_lib.paper_scenario(cfg.scenario)
    rng = np.random.default_rng(seed)
    results = [runner.episode(base, rng) for _ in range(episodes)]
    rates = _rates(results)
    summary["paper_layout"] = rates
    write_table([rates], output / "paper_layout", RATE_COLUMNS)
    trajectory_plot([r.path_xy for r in results[:20]], base, output / "trajectory.png",
                    success=[r.success for r in results[:20]], success_radius=cfg.scenario.success_radius,
                    title=f"paper layout: {rates['success_rate']:.0%} success over {episodes} episodes")  # fmt: skip
    log(f"paper layout: success {rates['success_rate']:.2f} collision {rates['collision_rate']:.2f} "
        f"fall {rates['fall_rate']:.2f} ({episodes} episodes, {time.monotonic() - t0:.0f} s)")  # fmt: skip

    # 2. robustness sweep
    rows = []
    for target in TARGETS:
        for axis in AXES:
            for mag in magnitudes:
                rng = np.random.default_rng([seed, TARGETS.index(target), list(AXES).index(axis), int(mag * 1000)])
                res = [
                    runner.episode(displaced_layout(base, target, axis, mag, rng), rng) for _ in range(sweep_episodes)
                ]
                row = {"target": target, "axis": axis, "magnitude_m": float(mag), **_rates(res)}
                rows.append(row)
                log(f"  {target:11s} {axis:8s} {mag:4.2f} m: success {row['success_rate']:.2f} "
                    f"collision {row['collision_rate']:.2f} fall {row['fall_rate']:.2f}")  # fmt: skip
    summary["robustness"] = rows
    write_table(rows, output / "robustness", ["target", "axis", "magnitude_m", *RATE_COLUMNS])
    robustness_plot(rows, output / "robustness.png", title="displacements of the paper layout")

    # 3. randomized layouts never seen in training
    layouts = evaluation_layouts(layout_cfg, random_layouts, random_obstacles)
    res, rrates = _run_layouts(runner, layouts, seed + 1)
    rrates["obstacles_per_layout"] = float(np.mean([np.sum(sc.obstacle_active) for sc in layouts]))
    summary["random_layouts"] = rrates
    write_table([rrates], output / "random_layouts", [*RATE_COLUMNS, "obstacles_per_layout", *DETOUR_COLUMNS])
    _random_grid(layouts[:6], res[:6], cfg.scenario.success_radius, output / "random_trajectories.png")
    log(f"random layouts: success {rrates['success_rate']:.2f} collision {rrates['collision_rate']:.2f} "
        f"fall {rrates['fall_rate']:.2f} ({random_layouts} layouts); largest detour on the left in "
        f"{rrates['detour_left_fraction']:.0%}, median {rrates['detour_median_m']:.2f} m")  # fmt: skip
    if noise_seeds:
        # the same layouts with other initial phases and pose noise: how much of the rate is luck
        seed_rows = [{"noise_seed": seed + 1, **rrates}]
        for s in noise_seeds:
            seed_rows.append({"noise_seed": s, **_run_layouts(runner, layouts, s)[1]})
            log(f"  noise seed {s}: success {seed_rows[-1]['success_rate']:.2f} collision "
                f"{seed_rows[-1]['collision_rate']:.2f} fall {seed_rows[-1]['fall_rate']:.2f}")  # fmt: skip
        summary["random_layouts_noise_seeds"] = seed_rows
        write_table(seed_rows, output / "random_layouts_seeds", ["noise_seed", *RATE_COLUMNS, *DETOUR_COLUMNS])

    # 4. the same policy and layouts in MJX
    if mjx:
        summary["mjx_vs_mujoco"] = compare_mjx(policy, cfg, base, layouts, episodes, seed, output, rates, rrates)
    summary["wall_time_s"] = time.monotonic() - t0
    (output / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _random_grid(layouts, results, success_radius, out_png) -> None:
    import tempfile

    from mjx_biped.plotting import _plt, trajectory_plot

    plt = _plt()
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (sc, r) in enumerate(zip(layouts, results)):
            p = Path(tmp) / f"{i}.png"
            trajectory_plot([r.path_xy], sc, p, success=[r.success], success_radius=success_radius,
                            title=f"layout {i}: {'success' if r.success else 'failure'}")  # fmt: skip
            tiles.append(plt.imread(p))
    if not tiles:
        return
    cols = min(3, len(tiles))
    rows = (len(tiles) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.8 * rows))
    for ax in np.atleast_1d(axes).ravel():
        ax.axis("off")
    for ax, img in zip(np.atleast_1d(axes).ravel(), tiles):
        ax.imshow(img)
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)


def compare_mjx(policy, cfg, base, layouts, episodes, seed, output, rates, rrates) -> dict:
    """Success rate of the same policy in MJX (JAX copy of the NumPy MLP) on the same layouts."""
    import jax
    import jax.numpy as jnp

    from mjx_biped.env import BipedEnv
    from mjx_biped.mjx_rollout import run_episodes
    from mjx_biped.mjx_rollout import summarize as mjx_summary

    env = BipedEnv(cfg)

    def pi(obs):
        return policy.forward(obs, jnp, jnp.float32)

    def stack(scs):
        return jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *scs)

    run = jax.jit(lambda keys, scs: run_episodes(env, pi, keys, scs))
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    paper = mjx_summary(run(keys, stack([base] * episodes)))
    rand = mjx_summary(run(jax.random.split(jax.random.PRNGKey(seed + 1), len(layouts)), stack(layouts)))
    rows = []
    for name, c, m in (("paper", rates, paper), ("random (unseen)", rrates, rand)):
        row = {"layouts": name}
        for k in ("success", "collision", "fall"):
            row[f"mujoco_{k}"], row[f"mjx_{k}"] = c[f"{k}_rate"], m[f"{k}_rate"]
        rows.append(row)
    write_table(rows, output / "mjx_vs_mujoco", list(rows[0]))
    return {"paper": paper, "random": rand, "rows": rows}


def _override(trained: Config, section: str, overrides: Sequence[str]):
    """The training config's ``env.<section>`` with ``KEY=VALUE`` overrides (validated as a whole config)."""
    if not overrides:
        return getattr(trained.env, section)
    dotted = [f"env.{section}.{o}" for o in overrides]
    return getattr(config_from_dict(config_to_dict(trained), dotted).env, section)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjx_biped.evaluate", description="Evaluate an exported policy")
    p.add_argument("--policy", type=Path, required=True)
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--episodes", type=int, default=100, help="episodes on the paper layout")
    p.add_argument("--sweep-episodes", type=int, default=20, help="episodes per robustness setting")
    p.add_argument("--magnitudes", type=str, default=",".join(str(m) for m in DEFAULT_MAGNITUDES))
    p.add_argument("--random-layouts", type=int, default=100)
    p.add_argument("--random-obstacles", type=int, default=4, help="obstacles per random layout")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise-seeds", type=int, nargs="+", default=[], metavar="N",
                   help="run the random layouts again with these episode-noise seeds")  # fmt: skip
    p.add_argument("--mjx", action="store_true", help="also run the same layouts in MJX (needs JAX)")
    p.add_argument("--layouts-set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario setting of the random layouts, e.g. lateral_range=1.4 (repeatable)")  # fmt: skip
    p.add_argument("--sim-set", action="append", default=[], metavar="KEY=VALUE",
                   help="physics setting unlike the training one, e.g. ls_iterations=8 (repeatable; "
                        "C MuJoCo and --mjx both)")  # fmt: skip
    args = p.parse_args(argv)
    try:
        mags = tuple(float(m) for m in args.magnitudes.split(",") if m.strip())
    except ValueError:
        p.error(f"--magnitudes must be comma-separated numbers, got {args.magnitudes!r}")
    for name in ("episodes", "sweep_episodes", "random_layouts"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if any(n < 0 for n in args.noise_seeds):
        p.error(f"--noise-seeds must be >= 0, got {args.noise_seeds}")
    try:
        summary = evaluate(args.policy, args.output, args.episodes, args.sweep_episodes, mags, args.random_layouts,
                           args.random_obstacles, args.seed, args.mjx, layout_overrides=args.layouts_set,
                           noise_seeds=args.noise_seeds, sim_overrides=args.sim_set)  # fmt: skip
    except (PolicyFileError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.output} in {summary['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
