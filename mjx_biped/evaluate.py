"""Evaluation of an exported policy in C MuJoCo, as the paper reports it and beyond.

``python -m mjx_biped.evaluate --policy policy.npz --output DIR``

Writes to DIR (tables as .md and .csv; summary.json holds every number):
  paper_layout        the paper's layout from its start facing the destination, N episodes
  start_headings      the paper's layout from 8 start headings 45 deg apart (start_headings.png)
  robustness          obstacles or destination displaced along x (sagittal) or y (frontal) by
                      0 .. 1.5 m (SPEC section 8; robustness.png)
  random_layouts      unseen random layouts (fixed seeds from 10 000, never the training stream):
                      by default drawn from the policy's own training distribution (for a policy
                      of the paper layout: that layout jittered as it trained); with
                      ``--random-obstacles N`` exactly N obstacles each; ``--layouts-set KEY=VALUE``
                      draws them unlike the training ones. With the side and size of each path's
                      largest detour; random_layouts.png shows failures first.
  random_layouts_seeds  the same layouts again with other episode-noise seeds (--noise-seeds)
  cases.png           three cases a user tries first: starting turned away, no obstacle at all,
                      one side of the way closed by a wall of obstacles
  heldout             the hand-made layouts of configs/scenarios/heldout (never trained on: walls with
                      one gap, destinations behind the start or tucked behind an obstacle, clutter at
                      either end, long detours), --heldout-episodes each (heldout.png: every path)
  mjx_vs_mujoco       the same policy and layouts in MJX and in C MuJoCo (--mjx)
  trajectory.png      top view of the paper-layout paths (paper Fig. 2)
  fall_lean           (in summary.json and the log) which way the falls to the ground leaned: from the
                      base's heading (forward, left, backward, right) and towards the destination
  mean_sideways_speed (in summary.json and the log) the base's mean velocity along its own left axis
                      until first arrival (m/s, + left): about 0 for a robot that walks where it faces;
                      mean_abs_sideways_speed the same either way (left and right sidesteps do not cancel)
  physics             (--physics-episodes N) the paper layout under side and front/back pushes by impulse,
                      friction, added mass, gain scale, action delay, observation noise, and the middle
                      settings all together (mjx_biped.robustness; physics.png), and the push half the
                      episodes survive
  mean_asymmetry      (in summary.json and the log) mean |pi(mirror(o)) - mirror(pi(o))| of the policy's
                      action on the episodes' observations (mjx_biped.mirror): 0 for a mirror-symmetric policy

Every episode ends as one of success / collision / fall / timeout (mjx_biped.episode): success is
being inside ``success_radius`` of the destination from first arrival to the end of the episode;
``reached`` counts first arrivals whatever came after. Episodes use the training config's physics
unless ``--sim-set`` changes it, on the nominal model unless ``--perturb-set`` perturbs it (the physics
section, ``--physics-episodes``, sweeps pushes, friction, mass, gains, delay and noise one at a time:
physics.md, physics.png); every start is the layout's own, with no heading noise.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjx_biped import atomic, episode
from mjx_biped import scenario as scenario_lib
from mjx_biped.cli_common import OneLineParser, closed_stdout_ends_quietly
from mjx_biped.config import Config, ConfigError, config_from_dict, config_to_dict, perturbed_env
from mjx_biped.export import POLICY_PROVENANCE_KEYS
from mjx_biped.metrics_log import plural
from mjx_biped.numpy_policy import NumpyPolicy, PolicyFileError
from mjx_biped.rollout import MujocoRunner, gait_lines, warnings_text
from mjx_biped.rollout import rates as outcome_rates

AXES = {"frontal": np.array([0.0, 1.0]), "sagittal": np.array([1.0, 0.0])}
TARGETS = ("obstacles", "destination")
DEFAULT_MAGNITUDES = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
HEADINGS_DEG = tuple(range(0, 360, 45))
RANDOM_SEED_BASE = 10_000  # evaluation layouts: never the training stream (JAX keys)
RATE_COLUMNS = ["episodes", *[f"{k}_rate" for k in episode.OUTCOMES], "reached_rate", "mean_time_to_reach_s"]
DETOUR_COLUMNS = ["detour_left_fraction", "detour_median_m", "detour_min_m"]


def displaced_layout(base, target: str, axis: str, magnitude: float, rng: np.random.Generator):
    """Move each obstacle (or the destination) by +-magnitude along the axis, random sign each."""
    direction = AXES[axis]
    if target == "obstacles":
        signs = rng.choice([-1.0, 1.0], size=len(base.obstacle_radius))
        return scenario_lib.displaced(base, obstacle_offset=signs[:, None] * magnitude * direction)
    sign = rng.choice([-1.0, 1.0])
    return scenario_lib.displaced(base, goal_offset=sign * magnitude * direction)


def turned(base, heading_deg: float):
    """``base`` with the start turned ``heading_deg`` from the destination's bearing."""
    to_goal = np.asarray(base.goal_xy) - np.asarray(base.start_xy)
    return base._replace(start_yaw=np.float32(math.atan2(to_goal[1], to_goal[0]) + math.radians(heading_deg)))


def evaluation_layouts(scenario_cfg, count: int, num_obstacles: int | None = None) -> list[scenario_lib.Scenario]:
    """``count`` random layouts from fixed seeds (RANDOM_SEED_BASE on): every evaluation sees the same.

    ``num_obstacles=None`` draws them as training does: the paper layout jittered and turned as the config
    says (``kind: paper``), or random ones in its obstacle_count range; a number asks for random layouts
    of exactly that many (capped at the slot count), and draws where the sampler could not place every
    obstacle (``min_gap``) are skipped rather than counted as easier layouts.
    """
    if num_obstacles is None and scenario_cfg.kind == "paper":
        return [scenario_lib.sample_paper_numpy(np.random.default_rng(RANDOM_SEED_BASE + i), scenario_cfg)
                for i in range(count)]  # fmt: skip
    rcfg, want = scenario_cfg, None
    if num_obstacles is not None:
        want = min(num_obstacles, scenario_cfg.max_obstacles)
        rcfg = dataclasses.replace(scenario_cfg, obstacle_count=(want, want))
    layouts, seed = [], RANDOM_SEED_BASE
    while len(layouts) < count:
        if seed - RANDOM_SEED_BASE > 100 * (count + 1):
            raise ValueError(f"the random scenario settings rarely fit {want} obstacles: increase "
                             "scenario.lateral_range or lower scenario.min_gap")  # fmt: skip
        sc = scenario_lib.sample_random_numpy(np.random.default_rng(seed), rcfg)
        seed += 1
        if want is None or int(np.sum(sc.obstacle_active)) == want:
            layouts.append(sc)
    return layouts


def heldout_layouts(num_obstacles: int) -> dict[str, scenario_lib.Scenario]:
    """The hand-made held-out layouts (``configs/scenarios/heldout/*.json``) by file stem, in name order; none
    for a policy of fewer obstacle slots than they use (4)."""
    from mjx_biped.resources import data_dir

    if num_obstacles < 4:
        return {}
    files = sorted((data_dir("configs") / "scenarios" / "heldout").glob("*.json"))
    return {f.stem: scenario_lib.load_scenario_file(f, num_obstacles) for f in files}


def showcase_layouts(scenario_cfg) -> dict[str, scenario_lib.Scenario]:
    """Three fixed cases: the paper layout from a start facing away, an empty floor, a one-side wall."""
    from mjx_biped.resources import data_dir

    n = scenario_cfg.max_obstacles
    paper = scenario_lib.paper_scenario(scenario_cfg)
    empty = paper._replace(obstacle_active=np.zeros(n, bool))
    cases = {"turned away (180 deg)": turned(paper, 180.0), "no obstacle": empty}
    if n >= 4:  # configs/scenarios/wall.json: the straight way closed on the left by four obstacles
        cases["wall on the left"] = scenario_lib.load_scenario_file(data_dir("configs") / "scenarios" / "wall.json", n)
    return cases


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
    return res, {**outcome_rates(res), **detour_stats(layouts, res)}


def write_table(rows: list[dict], stem: Path, columns: list[str]) -> None:
    with atomic.open_for_replace(stem.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.2f}"
        return "-" if v is None else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    atomic.write_text(stem.with_suffix(".md"), "\n".join(lines) + "\n")


@dataclasses.dataclass
class _Run:
    """What every section of an evaluation reads: the policy, its env config, the C-MuJoCo runner, the paper
    layout, where to write, and the summary the sections fill."""

    policy: NumpyPolicy
    cfg: Any
    runner: MujocoRunner
    base: scenario_lib.Scenario
    output: Path
    name: str
    summary: dict
    seed: int
    log: Callable

    @property
    def radius(self) -> float:
        return self.cfg.scenario.success_radius


def evaluate(policy_path: Path, output: Path, episodes: int = 100, sweep_episodes: int = 20,
             magnitudes=DEFAULT_MAGNITUDES, random_layouts: int = 100, random_obstacles: int | None = None,
             seed: int = 0, mjx: bool = False, log=print, layout_overrides: Sequence[str] = (),
             noise_seeds: Sequence[int] = (), sim_overrides: Sequence[str] = (),
             heading_episodes: int = 10, physics_episodes: int = 0,
             perturb_overrides: Sequence[str] = (), heldout_episodes: int = 5) -> dict:  # fmt: skip
    """Every section of the module docstring, in order; returns summary.json's contents."""
    policy = NumpyPolicy(policy_path)
    trained = policy.config()
    # both checked before any output or episode
    layout_cfg = _override(trained, "scenario", layout_overrides)
    check_paper_layout_overrides(trained.env.scenario, layout_cfg, random_obstacles)
    sim_cfg = _override(trained, "sim", sim_overrides)
    # the nominal model unless asked (the physics section perturbs it on purpose, one setting at a time)
    env_cfg = perturbed_env(dataclasses.replace(trained.env, init_yaw_noise=0.0, sim=sim_cfg), perturb_overrides)
    check_output_dir(output)
    output.mkdir(parents=True, exist_ok=True)
    cfg = env_cfg  # one protocol for every policy: each layout's own start, no heading noise
    summary: dict = {
        "policy": str(policy_path),
        # which training made it, so a summary copied away from its policy still says so
        "policy_provenance": {k: policy.meta.get(k) for k in POLICY_PROVENANCE_KEYS},
        "obs_mode": cfg.obs_mode,
        "success_radius": cfg.scenario.success_radius,
        "layout_overrides": list(layout_overrides),
        "sim_overrides": list(sim_overrides),
        "perturb_overrides": list(perturb_overrides),
        "solver": {"iterations": sim_cfg.solver_iterations, "ls_iterations": sim_cfg.ls_iterations},
    }
    if layout_overrides or sim_overrides or perturb_overrides:
        log(
            f"overrides: layouts {list(layout_overrides) or '-'}, physics {list(sim_overrides) or '-'}, "
            f"perturbations {list(perturb_overrides) or '-'}"
        )
    t0 = time.monotonic()
    run = _Run(policy, cfg, MujocoRunner(cfg, policy), scenario_lib.paper_scenario(cfg.scenario), output,
               policy_path.stem, summary, seed, log)  # fmt: skip
    rates = _paper_layout(run, episodes)
    _start_headings(run, heading_episodes)
    _layout_sweep(run, magnitudes, sweep_episodes)
    layouts, rrates = _random_layouts(run, layout_cfg, random_layouts, random_obstacles, layout_overrides,
                                      noise_seeds)  # fmt: skip
    _cases(run)
    if heldout_episodes:
        _held_out(run, heldout_episodes)
    if physics_episodes:
        _physics(run, physics_episodes)
    if mjx:
        cmp = compare_mjx(policy, cfg, run.base, layouts, episodes, seed, output, rates, rrates)
        summary["mjx_vs_mujoco"] = cmp
        for row in cmp["rows"]:
            log(f"MJX vs C MuJoCo, {row['layouts']}: success {row['mjx_success']:.2f} vs {row['mujoco_success']:.2f} "
                f"(difference {row['success_difference']:+.2f}, {row['verdict']})")  # fmt: skip
    summary["c_mujoco_warnings"] = dict(run.runner.warnings)  # collected, not printed (diverging episodes)
    if run.runner.warnings:
        log(f"C MuJoCo warned: {warnings_text(run.runner.warnings)}")
    summary["wall_time_s"] = time.monotonic() - t0
    atomic.write_text(output / "summary.json", json.dumps(summary, indent=2, allow_nan=False))
    return summary


def _paper_layout(run: _Run, episodes: int) -> dict:
    """1. The paper layout from its start, facing the destination."""
    from mjx_biped.plotting import trajectory_plot

    rng = np.random.default_rng(run.seed)
    results = [run.runner.episode(run.base, rng) for _ in range(episodes)]
    rates = outcome_rates(results)
    run.summary["paper_layout"] = rates
    write_table([rates], run.output / "paper_layout", RATE_COLUMNS)
    trajectory_plot([r.path_xy for r in results[:20]], run.base, run.output / "trajectory.png",
                    outcomes=[r.outcome for r in results[:20]], success_radius=run.radius,
                    title=f"{run.name}: paper layout, {rates['success_rate']:.0%} success over "
                          f"{plural(episodes, 'episode')} (first 20 drawn)")  # fmt: skip
    run.log(f"paper layout ({plural(episodes, 'episode')}): {episode.outcome_line(rates)}")
    for line in gait_lines(rates):
        run.log(f"  {line}")
    return rates


def _start_headings(run: _Run, heading_episodes: int) -> None:
    """2. The paper layout from start headings all round."""
    from mjx_biped.plotting import headings_plot

    rows, paths = [], {}
    for h in HEADINGS_DEG:
        rng = np.random.default_rng([run.seed, 7, h])
        res = [run.runner.episode(turned(run.base, h), rng) for _ in range(heading_episodes)]
        rows.append({"heading_deg": float(h), **outcome_rates(res)})
        paths[float(h)] = (res[0].path_xy, res[0].outcome)
    run.summary["start_headings"] = rows
    write_table(rows, run.output / "start_headings", ["heading_deg", *RATE_COLUMNS])
    headings_plot(rows, paths, run.base, run.output / "start_headings.png", run.radius,
                  title=f"{run.name}: paper layout from 8 start headings")  # fmt: skip
    overall = float(np.mean([r["success_rate"] for r in rows]))
    run.summary["start_headings_success"] = overall
    run.log(f"start headings ({len(rows)} x {plural(heading_episodes, 'episode')}): success {overall:.2f}, per "
            "heading " + " ".join(f"{r['heading_deg']:.0f}:{r['success_rate']:.2f}" for r in rows))  # fmt: skip


def _layout_sweep(run: _Run, magnitudes, sweep_episodes: int) -> None:
    """3. The paper layout's obstacles or destination displaced (SPEC section 8)."""
    from mjx_biped.plotting import robustness_plot

    rows = []
    for target in TARGETS:
        for axis in AXES:
            for mag in magnitudes:
                rng = np.random.default_rng([run.seed, TARGETS.index(target), list(AXES).index(axis), int(mag * 1000)])
                res = [run.runner.episode(displaced_layout(run.base, target, axis, mag, rng), rng)
                       for _ in range(sweep_episodes)]  # fmt: skip
                rows.append({"target": target, "axis": axis, "magnitude_m": float(mag), **outcome_rates(res)})
    run.summary["robustness"] = rows
    write_table(rows, run.output / "robustness", ["target", "axis", "magnitude_m", *RATE_COLUMNS])
    per_point = plural(sweep_episodes, "episode")
    robustness_plot(rows, run.output / "robustness.png",
                    title=f"{run.name}: the paper layout displaced, {per_point} per point")  # fmt: skip
    for target in TARGETS:
        for axis in AXES:
            line = " ".join(f"{r['magnitude_m']:.2f}:{r['success_rate']:.2f}" for r in rows
                            if r["target"] == target and r["axis"] == axis)  # fmt: skip
            run.log(f"  {target} moved along {'x' if axis == 'sagittal' else 'y'} ({axis}), success by metres: {line}")


def _random_layouts(run: _Run, layout_cfg, count: int, random_obstacles: int | None, layout_overrides,
                    noise_seeds) -> tuple[list, dict]:  # fmt: skip
    """4. Random layouts never seen in training (and again with other noise seeds)."""
    from mjx_biped.plotting import layouts_grid

    layouts = evaluation_layouts(layout_cfg, count, random_obstacles)
    res, rrates = _run_layouts(run.runner, layouts, run.seed + 1)
    rrates["obstacles_per_layout"] = float(np.mean([np.sum(sc.obstacle_active) for sc in layouts]))
    run.summary["random_layouts"] = rrates
    write_table([rrates], run.output / "random_layouts", [*RATE_COLUMNS, "obstacles_per_layout", *DETOUR_COLUMNS])
    order = sorted(range(len(layouts)), key=lambda i: (res[i].success, i))[:12]  # failures first
    cases = [(layouts[i], res[i].path_xy, res[i].outcome, f"layout {i}: {res[i].outcome}") for i in order]
    layouts_grid(cases, run.output / "random_layouts.png", run.radius,
                 title=f"{run.name}: {len(cases)} of {len(layouts)} unseen layouts, failures first "
                       f"({rrates['success_rate']:.0%} success)")  # fmt: skip
    what = "the training distribution" if random_obstacles is None else f"{random_obstacles} obstacles each"
    if random_obstacles is None and layout_cfg.kind == "paper":
        what += f": the paper layout, each point moved by up to +-{layout_cfg.paper_jitter:.2f} m"
    if layout_overrides:  # not the training distribution any more: say how
        what += ", with " + " ".join(layout_overrides)
    run.log(f"random layouts ({len(layouts)}, {what}): {episode.outcome_line(rrates)}; largest detour on the left "
            f"in {rrates['detour_left_fraction']:.0%}, median {rrates['detour_median_m']:.2f} m")  # fmt: skip
    for line in gait_lines(rrates):
        run.log(f"  {line}")
    if noise_seeds:
        # the same layouts with other initial phases and pose noise: how much of the rate is luck
        seed_rows = [{"noise_seed": run.seed + 1, **rrates}]
        for s in noise_seeds:
            seed_rows.append({"noise_seed": s, **_run_layouts(run.runner, layouts, s)[1]})
            run.log(f"  noise seed {s}: {episode.outcome_line(seed_rows[-1])}")
        run.summary["random_layouts_noise_seeds"] = seed_rows
        write_table(seed_rows, run.output / "random_layouts_seeds", ["noise_seed", *RATE_COLUMNS, *DETOUR_COLUMNS])
    return layouts, rrates


def _cases(run: _Run) -> None:
    """5. The cases a user tries first."""
    from mjx_biped.plotting import layouts_grid

    rng = np.random.default_rng([run.seed, 11])
    shows = showcase_layouts(run.cfg.scenario)
    shown = [(sc, run.runner.episode(sc, rng)) for sc in shows.values()]
    layouts_grid([(sc, r.path_xy, r.outcome, f"{title}: {r.outcome}") for title, (sc, r) in zip(shows, shown)],
                 run.output / "cases.png", run.radius, title=f"{run.name}: first tries", cols=3)  # fmt: skip
    run.summary["cases"] = {title: r.to_json() for title, (_, r) in zip(shows, shown)}
    run.log("cases: " + ", ".join(f"{t} -> {r.outcome}" for t, (_, r) in zip(shows, shown)))


def _held_out(run: _Run, episodes: int) -> None:
    """6. The hand-made held-out layouts, ``episodes`` each."""
    from mjx_biped.plotting import paths_grid

    held = heldout_layouts(run.cfg.scenario.max_obstacles)
    if not held:
        run.log("held-out layouts: none for a policy of fewer than 4 obstacle slots")
        return
    rows, panels, everything = [], [], []
    for i, (name, sc) in enumerate(held.items()):
        res = [run.runner.episode(sc, np.random.default_rng([run.seed, 13, i])) for _ in range(episodes)]
        everything += res
        rows.append({"layout": name, **outcome_rates(res)})
        title = f"{name}: {rows[-1]['success_rate']:.0%}"
        panels.append((title, sc, [r.path_xy for r in res], [r.outcome for r in res]))
    overall = outcome_rates(everything)
    run.summary["heldout"] = rows
    run.summary["heldout_success"] = overall["success_rate"]
    write_table([*rows, {"layout": "all", **overall}], run.output / "heldout", ["layout", *RATE_COLUMNS])
    paths_grid(panels, run.output / "heldout.png", 4, f"{run.name}: held-out layouts, {plural(episodes, 'episode')} "
               "each", xlim=(-3.0, 4.0), ylim=(-2.0, 2.5))  # fmt: skip
    run.log(f"held-out layouts ({len(rows)} x {plural(episodes, 'episode')}): {episode.outcome_line(overall)}; "
            "per layout " + " ".join(f"{r['layout']}:{r['success_rate']:.2f}" for r in rows))  # fmt: skip


def _physics(run: _Run, episodes: int) -> None:
    """6. The paper layout under pushes, friction, mass, gains, delay and noise (mjx_biped.robustness)."""
    from mjx_biped import robustness
    from mjx_biped.plotting import physics_robustness_plot

    run.log(f"physics ({plural(episodes, 'episode')} per setting, the paper layout):")
    rows = robustness.sweep(run.cfg, run.policy, run.base, episodes, run.seed, run.log)
    half = {g: robustness.push_survived_half(rows, g) for g in ("push side", "push front/back")}
    middle = next(r for r in rows if r["group"] == "middle")
    run.summary["physics"] = {"rows": rows, "push_survived_half_N_s": half, "middle_success": middle["success_rate"]}
    write_table(rows, run.output / "physics", ["group", "value", *RATE_COLUMNS, "survival_rate"])
    said = ", ".join(f"{g} {'beyond the largest' if v is None else f'{v:.0f} N s'}" for g, v in half.items())
    title = (f"{run.name}: the paper layout, {plural(episodes, 'episode')} per point; half survive a push of: "
             f"{said}; middle settings: {middle['success_rate']:.0%} success")  # fmt: skip
    physics_robustness_plot(rows, run.output / "physics.png", title=title)
    run.log(f"  half the episodes survive pushes of: {said}; middle settings together: "
            f"{episode.outcome_line(middle)}")  # fmt: skip


def agreement(p1: float, n1: int, p2: float, n2: int) -> tuple[float, str]:
    """Two success rates: within noise when they differ by at most 3 binomial standard errors."""
    pooled = (p1 * n1 + p2 * n2) / (n1 + n2)
    se = math.sqrt(max(pooled * (1 - pooled), 1e-12) * (1 / n1 + 1 / n2))
    z = abs(p1 - p2) / se
    return z, "agree within noise" if z <= 3 or abs(p1 - p2) < 1e-9 else "DIFFER beyond noise"


def compare_mjx(policy, cfg, base, layouts, episodes, seed, output, rates, rrates) -> dict:
    """Outcome rates of the same policy in MJX (JAX copy of the NumPy MLP) on the same layouts."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import physics
    from mjx_biped.env import BipedEnv
    from mjx_biped.mjx_rollout import run_episodes

    # MJX's (auto takes C MuJoCo on a CPU: the other side of the comparison)
    impl = physics.mjx_impl(cfg.sim, physics.warp_can_step(cfg))
    env = BipedEnv(dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, impl=impl)),
                   max_worlds=max(episodes, len(layouts)))  # fmt: skip

    def pi(obs):
        return policy.forward(obs, jnp, jnp.float32)

    def stack(scs):
        return jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *scs)

    run = jax.jit(lambda keys, scs: run_episodes(env, pi, keys, scs))
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    paper = episode.summarize(jax.device_get(run(keys, stack([base] * episodes))))
    rand = episode.summarize(jax.device_get(run(jax.random.split(jax.random.PRNGKey(seed + 1), len(layouts)),
                                                stack(layouts))))  # fmt: skip
    rows = []
    for name, c, m in (("paper", rates, paper), ("random (unseen)", rrates, rand)):
        row = {"layouts": name, "episodes": c["episodes"]}
        for k in (*episode.OUTCOMES, "reached"):
            row[f"mujoco_{k}"], row[f"mjx_{k}"] = c[f"{k}_rate"], m[f"{k}_rate"]
        row["success_difference"] = m["success_rate"] - c["success_rate"]
        row["z"], row["verdict"] = agreement(m["success_rate"], m["episodes"], c["success_rate"], c["episodes"])
        rows.append(row)
    write_table(rows, output / "mjx_vs_mujoco", list(rows[0]))
    return {"impl": env.impl, "paper": paper, "random": rand, "rows": rows}


def _override(trained: Config, section: str, overrides: Sequence[str]):
    """The training config's ``env.<section>`` with ``KEY=VALUE`` overrides (validated as a whole config)."""
    if not overrides:
        return getattr(trained.env, section)
    dotted = [f"env.{section}.{o}" for o in overrides]
    return getattr(config_from_dict(config_to_dict(trained), dotted).env, section)


# what a paper-layout draw reads (scenario.paper_episode); the other settings shape random layouts only
PAPER_DRAW_KEYS = frozenset({"kind", "max_obstacles", "paper_obstacles", "paper_destination", "obstacle_radius",
                             "paper_jitter", "goal_along", "goal_side", "keep_clear", "start_heading_deg",
                             "success_radius"})  # fmt: skip


def check_paper_layout_overrides(trained, layout_cfg, random_obstacles: int | None) -> None:
    """A random-layout setting on a paper-layout draw would change nothing: say so instead of ignoring it.

    ``trained`` and ``layout_cfg``: the policy's scenario config and the one its layouts are drawn from.
    """
    if random_obstacles is not None or layout_cfg.kind != "paper":
        return
    names = [f.name for f in dataclasses.fields(layout_cfg) if f.name not in PAPER_DRAW_KEYS]
    ignored = [n for n in names if getattr(layout_cfg, n) != getattr(trained, n)]
    if ignored:
        raise ConfigError("--layouts-set", f"{', '.join(ignored)} shape(s) random layouts, and this policy's "
                          "layouts are the paper layout jittered (kind paper): add kind=random, or "
                          "--random-obstacles N")  # fmt: skip


def check_output_dir(output: Path) -> None:
    """An output directory that exists as a file or cannot be written is one line, before any work."""
    if output.exists() and not output.is_dir():
        raise ConfigError("--output", f"{output} is a file, not a directory")
    parent = output if output.exists() else next((p for p in output.parents if p.exists()), Path("."))
    if not os.access(parent, os.W_OK):
        raise ConfigError("--output", f"{output} cannot be written ({parent} is not writable)")


def _parser() -> OneLineParser:
    p = OneLineParser(prog="python -m mjx_biped.evaluate", description="Evaluate an exported policy",
                      epilog=__doc__.split("\n\n")[1],
                      formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--policy", type=Path, required=True, help="an exported policy.npz")
    p.add_argument("--output", type=Path, required=True, help="directory for tables, figures and summary.json")
    p.add_argument("--episodes", type=int, default=100, help="episodes on the paper layout (>= 1)")
    p.add_argument("--heading-episodes", type=int, default=10, help="episodes per start heading (>= 1)")
    p.add_argument("--sweep-episodes", type=int, default=20, help="episodes per robustness setting (>= 1)")
    p.add_argument("--magnitudes", type=str, default=",".join(str(m) for m in DEFAULT_MAGNITUDES),
                   help="comma-separated displacements (m, >= 0)")  # fmt: skip
    p.add_argument("--random-layouts", type=int, default=100, help="unseen random layouts (>= 1)")
    p.add_argument("--heldout-episodes", type=int, default=5, help="episodes per held-out layout (0: none)")
    p.add_argument("--random-obstacles", default="training", metavar="N|training",
                   help="obstacles per random layout: a number, or 'training' (the policy's own mix)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="episode-noise seed (>= 0)")
    p.add_argument("--noise-seeds", type=int, nargs="+", default=[], metavar="N",
                   help="run the random layouts again with these episode-noise seeds (>= 0)")  # fmt: skip
    p.add_argument("--perturb-set", action="append", default=[], metavar="KEY=VALUE",
                   help="judge every section but the physics sweep under this perturbation (env.perturb, e.g. "
                        "friction=[0.5,1.2]; repeatable; 'training': the training's own; none: the nominal "
                        "model)")  # fmt: skip
    p.add_argument("--physics-episodes", type=int, default=0, metavar="N",
                   help="episodes per physics setting (pushes, friction, mass, gains, delay, noise; "
                        "0: skip)")  # fmt: skip
    p.add_argument("--mjx", action="store_true", help="also run the same layouts in MJX (needs JAX)")
    p.add_argument("--layouts-set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario setting of the random layouts, e.g. lateral_range=1.4 (repeatable)")  # fmt: skip
    p.add_argument("--sim-set", action="append", default=[], metavar="KEY=VALUE",
                   help="physics setting unlike the training one, e.g. ls_iterations=8 (repeatable; "
                        "C MuJoCo and --mjx both)")  # fmt: skip
    return p


def _checked(p: OneLineParser, args) -> tuple[tuple[float, ...], int | None]:
    """(the displacements, the obstacles per random layout or None) once every number is checked."""
    try:
        mags = tuple(float(m) for m in args.magnitudes.split(",") if m.strip())
    except ValueError:
        p.error(f"--magnitudes must be comma-separated numbers, got {args.magnitudes!r}")
    if not mags or any(m < 0 for m in mags):
        p.error(f"--magnitudes must be numbers >= 0, got {args.magnitudes!r}")
    for name in ("episodes", "heading_episodes", "sweep_episodes", "random_layouts"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    for name in ("physics_episodes", "heldout_episodes"):
        if getattr(args, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    if args.seed < 0 or any(n < 0 for n in args.noise_seeds):
        p.error(f"--seed and --noise-seeds must be >= 0, got {args.seed} and {args.noise_seeds}")
    if args.random_obstacles == "training":
        return mags, None
    try:
        obstacles = int(args.random_obstacles)
    except ValueError:
        obstacles = -1
    if obstacles < 0:
        p.error(f"--random-obstacles must be a number >= 0 or 'training', got {args.random_obstacles!r}")
    return mags, obstacles


@closed_stdout_ends_quietly
def main(argv: list[str] | None = None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    mags, obstacles = _checked(p, args)
    try:
        summary = evaluate(args.policy, args.output, args.episodes, args.sweep_episodes, mags, args.random_layouts,
                           obstacles, args.seed, args.mjx, layout_overrides=args.layouts_set,
                           noise_seeds=args.noise_seeds, sim_overrides=args.sim_set,
                           heading_episodes=args.heading_episodes, physics_episodes=args.physics_episodes,
                           perturb_overrides=args.perturb_set, heldout_episodes=args.heldout_episodes)  # fmt: skip
    except (PolicyFileError, ConfigError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.output} in {summary['wall_time_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
