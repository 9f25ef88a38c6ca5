"""What each member of a seed study does in C MuJoCo: its paths on the evaluation layouts, and how it fails.

    python -m mjx_biped.study_report runs/STUDY [--episodes 20] [--displacement 0.5] [--workers 2]

A study's own number (the trainer's MJX evaluation on each member's training task) says how often a
member succeeds, not what the robot does when it does not. This runs every member's exported policy
in plain C MuJoCo on sets of episodes, the same for every member. A paper-task study (``scenario.kind:
paper``) gets:

- ``paper``: the config's paper layout, as the evaluation runs it (start heading noise only);
- ``moved``: the same with every obstacle moved +-``displacement`` m along x (sagittal, a random sign
  each: the paper's own failure case);
- ``dest``: the destination moved on its own, up to +-:data:`DEST_SIDE` m sideways and +-:data:`DEST_ALONG`
  m along the course (uniform; obstacles kept :data:`DEST_CLEAR` m clear of it, as training keeps them);
- ``turned``: the start turned up to +-:data:`TURN_DEG` deg from the destination's bearing (uniform).

The last two are the every-seed issue's targets; they are drawn by the training sampler's own rule
(:func:`mjx_biped.scenario.paper_episode`), so a layout is the same here and in an env.

A navigator study (random layouts) gets :data:`NAV_SETS` instead:

- ``own``: layouts of its own training distribution (the config's sampler, report seeds);
- ``heldout``: the hand-made layouts of ``configs/scenarios/heldout/`` (never trained on: walls with one
  gap, destinations behind the start or tucked behind an obstacle, clutter at either end, long detours),
  each as often, ``paths.png`` then draws every member on every one of them;
- ``headings``: the paper layout from :data:`HEADINGS` start headings round the compass.

and writes, in the study directory, ``report.json`` (per member and set: the outcome rates and a
:func:`failure_line`), ``report.md`` (the table) and ``paths.png`` (one panel per member and set, every
episode's path coloured by its outcome). NumPy and MuJoCo only: no JAX.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import sys
from pathlib import Path

import numpy as np

from mjx_biped import atomic
from mjx_biped import scenario as scenario_lib
from mjx_biped.cli_common import OneLineParser
from mjx_biped.plotting import paths_grid

SETS = ("paper", "moved", "dest", "turned")  # a paper-task study's
NAV_SETS = ("own", "heldout", "headings")  # a navigator's (random layouts)
HEADINGS = 8
REPORT_SEED = 20_000  # episode noise: never a training stream
DEST_SIDE, DEST_ALONG, DEST_CLEAR = 0.75, 1.5, 0.3  # m: the paper's own destination test reaches 1.5 m sagittal
TURN_DEG = 45.0


def members_of(study: Path) -> list[Path]:
    """Every member directory (``seed_S`` or ``RECIPE/seed_S``) that holds an exported ``policy.npz``."""
    found = sorted(p.parent for p in study.glob("**/policy.npz") if p.parent.name.startswith("seed_"))
    if not found:
        raise FileNotFoundError(f"{study}: no member policy (seed_S/policy.npz or RECIPE/seed_S/policy.npz)")
    return found


def sets_for(env_cfg) -> tuple[str, ...]:
    """The sets a study of this env config is reported on: :data:`SETS` (paper task) or :data:`NAV_SETS`."""
    return SETS if env_cfg.scenario.kind == "paper" else NAV_SETS


def _heldout(env_cfg) -> dict:
    from mjx_biped.evaluate import heldout_layouts

    return heldout_layouts(env_cfg.scenario.max_obstacles)


def _nav_layouts(env_cfg, which: str, episodes: int) -> list:
    """``own``: ``episodes`` of the config's layouts; ``heldout`` and ``headings``: each of their layouts as
    often, at least ``episodes`` in all (rounded up to a whole round)."""
    from mjx_biped.evaluate import turned

    if which == "own":
        return [scenario_lib.sample_random_numpy(np.random.default_rng([REPORT_SEED, i]), env_cfg.scenario)
                for i in range(episodes)]  # fmt: skip
    if which == "heldout":
        pool = list(_heldout(env_cfg).values())
    else:
        paper = scenario_lib.paper_scenario(env_cfg.scenario)
        pool = [turned(paper, -180.0 + 360.0 * k / HEADINGS) for k in range(HEADINGS)]
    return pool * -(-episodes // len(pool))


def layouts(env_cfg, which: str, episodes: int, displacement: float) -> list:
    """The episodes' layouts of set ``which`` (:func:`sets_for`), the same for every policy of this config."""
    from mjx_biped.evaluate import displaced_layout

    if which in NAV_SETS:
        return _nav_layouts(env_cfg, which, episodes)
    base = scenario_lib.paper_scenario(env_cfg.scenario)
    if which == "paper":
        return [base] * episodes
    rng = np.random.default_rng(REPORT_SEED + SETS.index(which))  # moved: +1, as before the other sets
    if which == "moved":
        return [displaced_layout(base, "obstacles", "sagittal", displacement, rng) for _ in range(episodes)]
    still = dict(paper_jitter=0.0, goal_along=(0.0, 0.0), goal_side=0.0, keep_clear=0.0, start_heading_deg=0.0)
    if which == "dest":
        still.update(goal_along=(-DEST_ALONG, DEST_ALONG), goal_side=DEST_SIDE, keep_clear=DEST_CLEAR)
    else:
        still.update(start_heading_deg=TURN_DEG)
    cfg = dataclasses.replace(env_cfg.scenario, **still)
    n = base.obstacles_xy.shape
    return [scenario_lib.paper_episode(base, rng.random(n), rng.random(2), rng.random(), cfg, np, rng.random(2))
            for _ in range(episodes)]  # fmt: skip


def failure_line(results) -> str:
    """How the failed episodes fail, in words: falls and collisions with where they happened, timeouts
    split into those that never reached the destination (where they ended) and those that reached it and
    left again."""
    parts = []
    for outcome in ("fall", "collision"):
        eps = [r for r in results if r.outcome == outcome]
        if eps:
            along = np.median([r.path_length for r in eps])
            parts.append(f"{outcome} {len(eps)} (median {along:.1f} m along its path)")
    timeouts = [r for r in results if r.outcome == "timeout"]
    left = [r for r in timeouts if r.reached]
    never = [r for r in timeouts if not r.reached]
    if never:
        end = np.median([r.path_xy[-1] for r in never], axis=0)
        dist = np.median([r.final_distance for r in never])
        moved = np.median([r.path_length for r in never])
        what = "stands" if moved < 1.0 else "walks"
        parts.append(f"timeout {len(never)} never reached ({what}: {moved:.1f} m walked, ends {dist:.2f} m "
                     f"from it at x {end[0]:.2f}, y {end[1]:.2f})")  # fmt: skip
    if left:
        parts.append(
            f"timeout {len(left)} reached and left (ends {np.median([r.final_distance for r in left]):.2f} m from it)"
        )
    return "; ".join(parts) or "no failure"


def _sets_of(member: Path) -> tuple[str, ...]:
    from mjx_biped.numpy_policy import NumpyPolicy

    return sets_for(NumpyPolicy(member / "policy.npz").config().env)


def run_set(job: tuple) -> tuple[str, str, dict]:
    """One member's episodes of one set (a worker's job: ``(member_dir, set, episodes, displacement)``)."""
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner, rates

    member, which, episodes, displacement = job
    policy = NumpyPolicy(member / "policy.npz")
    env_cfg = policy.config().env
    runner = MujocoRunner(env_cfg, policy)
    rng = np.random.default_rng(REPORT_SEED)
    scenes = layouts(env_cfg, which, episodes, displacement)
    results = [runner.episode(sc, rng) for sc in scenes]
    r = rates(results)
    names = list(_heldout(env_cfg)) if which == "heldout" else ["first"]
    drawn = len(names)
    row = {
        "rates": {k: r[f"{k}_rate"] for k in ("success", "collision", "fall", "timeout", "reached")},
        "failures": failure_line(results),
        "layouts": [scenario_lib.to_json(sc) for sc in scenes[:drawn]],  # episode i ran layouts[i % drawn]
        "names": names,
        "paths": [np.asarray(x.path_xy).round(3).tolist() for x in results],
        "outcomes": [x.outcome for x in results],
    }
    return str(member), which, row


def report(study: str | Path, episodes: int = 20, displacement: float = 0.5, workers: int = 2,
           say=print) -> dict:  # fmt: skip
    """Run every member's sets (``workers`` processes, a job each), write report.json, report.md and paths.png;
    return the report."""
    study = Path(study)
    found = members_of(study)
    jobs = [(m, which, episodes, displacement) for m in found for which in _sets_of(m)]
    say(f"study report: {len(found)} members x {episodes}+ C-MuJoCo episodes per set, {len(jobs)} jobs on "
        f"{workers} workers")  # fmt: skip
    # spawn: the caller may hold a GPU context (the seed study), which a forked child must not inherit
    with multiprocessing.get_context("spawn").Pool(max(1, min(workers, len(jobs)))) as pool:
        done = pool.map(run_set, jobs)
    rows = [{"member": str(m.relative_to(study)), "sets": {w: r for k, w, r in done if k == str(m)}} for m in found]
    result = {"episodes": episodes, "displacement_m": displacement, "members": rows}
    atomic.write_text(study / "report.json", json.dumps(_without_paths(result), indent=1))
    atomic.write_text(study / "report.md", table(result))
    _draw(rows, study / "paths.png", displacement)
    say(table(result))
    return result


def _draw(rows: list[dict], png: Path, displacement: float) -> None:
    """paths.png: a paper-task study's members x sets, each set's first layout; a navigator's members x
    held-out layouts, each with its own episodes."""
    if "heldout" not in rows[0]["sets"]:
        paths_grid([_panel(r, w) for r in rows for w in SETS], png, len(SETS),
                   f"C-MuJoCo paths per member (moved: obstacles +-{displacement:g} m along x; dest: the destination "
                   "moved; turned: the start turned; each set's first layout drawn)")  # fmt: skip
        return
    panels = [p for r in rows for p in _heldout_panels(r)]
    cols = min(6, len(rows[0]["sets"]["heldout"]["layouts"]))
    paths_grid(panels, png, cols, "C-MuJoCo paths per member on the held-out layouts (configs/scenarios/heldout)",
               xlim=(-3.0, 4.0), ylim=(-2.0, 2.5))  # fmt: skip


def _panel(row: dict, which: str) -> tuple:
    s = row["sets"][which]
    title = f"{row['member']}: {which} ({s['rates']['success']:.0%})"
    return title, scenario_lib.from_json(s["layouts"][0]), s["paths"], s["outcomes"]


def _heldout_panels(row: dict) -> list[tuple]:
    s = row["sets"]["heldout"]
    n, out = len(s["layouts"]), []
    for i, (name, layout) in enumerate(zip(s["names"], s["layouts"])):
        outcomes = s["outcomes"][i::n]
        title = f"{row['member']}: {name} ({sum(o == 'success' for o in outcomes)}/{len(outcomes)})"
        out.append((title, scenario_lib.from_json(layout), s["paths"][i::n], outcomes))
    return out


def _without_paths(result: dict) -> dict:
    rows = [{**r, "sets": {k: {kk: vv for kk, vv in v.items() if kk != "paths"} for k, v in r["sets"].items()}}
            for r in result["members"]]  # fmt: skip
    return {**result, "members": rows}


def table(result: dict) -> str:
    """The markdown table: per member and set, success / collision / fall / timeout and how it fails."""
    d = result["displacement_m"]
    head = (f"C MuJoCo, {result['episodes']} episodes per set (paper: the paper layout; moved: every obstacle "
            f"+-{d:g} m along x; dest: the destination moved up to +-{DEST_SIDE:g} m sideways and +-{DEST_ALONG:g} m "
            f"along; turned: the start turned up to +-{TURN_DEG:g} deg)")  # fmt: skip
    if result["members"] and "heldout" in result["members"][0]["sets"]:
        head = (f"C MuJoCo (own: {result['episodes']} layouts of the member's own distribution; heldout: each "
                f"hand-made layout of configs/scenarios/heldout as often, {result['episodes']}+ episodes; headings: "
                f"the paper layout from {HEADINGS} start headings)")  # fmt: skip
    lines = [head, "", "| member | set | success | collision | fall | timeout | how it fails |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for row in result["members"]:
        for which, s in row["sets"].items():
            r = s["rates"]
            lines.append(f"| {row['member']} | {which} | {r['success']:.2f} | {r['collision']:.2f} | {r['fall']:.2f} "
                         f"| {r['timeout']:.2f} | {s['failures']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _parser() -> OneLineParser:
    ap = OneLineParser(description="C-MuJoCo paths and failure modes of every member of a seed study")
    ap.add_argument("study", type=Path, help="a benchmarks/seeds.py output directory")
    ap.add_argument("--episodes", type=int, default=20, help="episodes per member and set (>= 1)")
    ap.add_argument("--displacement", type=float, default=0.5, help="obstacle move of the 'moved' set (m, >= 0)")
    ap.add_argument("--workers", type=int, default=2, help="processes (>= 1)")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.workers < 1 or args.displacement < 0:
        ap.error("--episodes and --workers must be >= 1 and --displacement >= 0")
    try:
        report(args.study, args.episodes, args.displacement, args.workers)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
