"""A planner over a walker not trained for it: a relative-observation policy whose destination input is moved onto the
shortest way (mjx_biped.shortest_path), against the same policy as trained, in C MuJoCo on the same episodes.

    python benchmarks/carrot_navigation.py --policy assets/policies/random_relative_wide_324M.npz --episodes 3

The "carrot" puts the destination the policy sees along the way's first leg, as far as the whole way is long (the
true destination once it is in sight), so the policy walks the planned way and still sees how far it has to go;
success is judged on the true destination. Sets: the held-out layouts (``--episodes`` each), 24 layouts of the
policy's own distribution, the paper layout from 8 start headings (2 each). Appends a table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402


def carrot_runner(base):
    """A subclass of ``base`` (MujocoRunner) that observes the carrot in place of the destination."""
    from mjx_biped import observation, shortest_path

    class Carrot(base):
        def reset(self, sc, rng, perturbation=None):
            self.carrot_plan = shortest_path.plan(sc)
            return super().reset(sc, rng, perturbation)

        def observe(self, phase, sc):
            obs = super().observe(phase, sc)
            xy = self.data.qpos[0:2].astype(np.float64)
            length, direction = shortest_path.guide(xy, sc, self.carrot_plan)
            at = observation.ROBOT_STATE_SIZE + observation.CLOCK_SIZE + 4 * self.info.num_obstacles
            yaw = observation.heading(self.data.qpos[3:7])
            obs[at : at + 2] = observation.to_heading_frame(direction * length, yaw)
            return obs

    return Carrot


def episodes(runner, cfg, per_layout: int) -> dict[str, float]:
    """Success rates of ``runner`` on the three sets (the same episode noise for every runner)."""
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.evaluate import heldout_layouts, turned
    from mjx_biped.rollout import rates

    held = [runner.episode(sc, np.random.default_rng([0, 13, i, k]))
            for i, sc in enumerate(heldout_layouts(4).values()) for k in range(per_layout)]  # fmt: skip
    own = [runner.episode(scenario_lib.sample_random_numpy(np.random.default_rng([20_000, k]), cfg.scenario),
                          np.random.default_rng(k)) for k in range(24)]  # fmt: skip
    paper = scenario_lib.paper_scenario(cfg.scenario)
    heads = [runner.episode(turned(paper, h), np.random.default_rng([h, k])) for h in range(0, 360, 45) for k in (0, 1)]
    return {name: rates(res)["success_rate"] for name, res in (("heldout", held), ("own", own), ("headings", heads))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, nargs="+", required=True, help="relative-observation policy.npz files")
    p.add_argument("--episodes", type=int, default=3, help="episodes per held-out layout (>= 1)")
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    rows = []
    for path in args.policy:
        policy = NumpyPolicy(path)
        cfg = dataclasses.replace(policy.config().env, init_yaw_noise=0.0)
        if cfg.obs_mode != "relative":
            p.error(f"{path}: the carrot replaces a relative observation's destination; this one is {cfg.obs_mode!r}")
        for name, cls in (("as trained", MujocoRunner), ("carrot on the way", carrot_runner(MujocoRunner))):
            r = episodes(cls(cfg, policy), cfg, args.episodes)
            label = path.parent.name if path.stem == "policy" else path.stem  # a run's policy.npz: its run
            rows.append([label, name, f"{r['heldout']:.2f}", f"{r['own']:.2f}", f"{r['headings']:.2f}"])
            print(rows[-1], flush=True)
    text = markdown_table(["policy", "destination input", "held-out", "own layouts", "8 headings"], rows)
    print(text)
    if not args.no_record:
        notes = f"C MuJoCo success; held-out: 12 layouts x {args.episodes}; own: 24; headings: 8 x 2"
        append_results("A planner over a walker not trained for it (benchmarks/carrot_navigation.py)", text, notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
