"""Plain C-MuJoCo rollout of an exported policy (no JAX needed or imported).

``python -m mjx_biped.rollout --policy policy.npz [--scenario paper|random|FILE]
[--episodes N] [--seed S] [--video out.mp4] [--viewer] [--json]``

The control loop is the env's, step for step: the same MJCF and solver
settings, ``substeps`` physics steps per action, PD servos on the smoothed
target, the same observation (shared code in :mod:`mjx_biped.observation`)
and the same contact rule (:mod:`mjx_biped.contacts`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import mujoco
import numpy as np

from mjx_biped import contacts, observation, termination
from mjx_biped import scenario as scenario_lib
from mjx_biped.clock import clock_observation, clock_period
from mjx_biped.numpy_policy import NumpyPolicy, PolicyFileError
from mjx_biped.robot_model import PARKED_Z, build_model, set_obstacle_radius


@dataclasses.dataclass
class EpisodeResult:
    success: bool
    time_to_goal_s: float | None
    collision: bool
    self_collision: bool
    fall: bool
    min_clearance: float
    path_length: float
    final_distance: float
    steps: int
    path_xy: np.ndarray = dataclasses.field(repr=False, default=None)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("path_xy")
        return d


class MujocoRunner:
    """Runs episodes of a policy in C MuJoCo with the env's control loop."""

    def __init__(self, env_cfg, policy):
        self.cfg = env_cfg
        self.policy = policy
        self.model, self.info = build_model(env_cfg)
        n_obs = observation.observation_size(env_cfg.obs_mode, self.info.num_obstacles)
        if policy is not None and policy.observation_size != n_obs:
            raise ValueError(
                f"{getattr(policy, 'path', 'policy')} takes {policy.observation_size} observations but this version "
                f"builds {n_obs} for obs_mode={env_cfg.obs_mode!r}: re-export it with the matching mjx_biped version"
            )
        self.data = mujoco.MjData(self.model)
        self.substeps = env_cfg.sim.substeps
        clk = env_cfg.clock
        self.period = clock_period(clk.swing_s, clk.stance_s, env_cfg.sim.control_dt)
        ngeom = self.model.ngeom
        self.self_table = contacts.pair_table(ngeom, self.info.self_pairs)
        self.obstacle_table = contacts.pair_table(ngeom, self.info.obstacle_pairs)

    def place(self, sc: scenario_lib.Scenario) -> None:
        """Move obstacles, resize them and put the destination marker."""
        info, d = self.info, self.data
        if info.num_obstacles:
            d.mocap_pos[info.obstacle_mocap] = scenario_lib.mocap_positions(sc, PARKED_Z)
            for g, r in zip(info.obstacle_geoms, sc.obstacle_radius):
                set_obstacle_radius(self.model, int(g), float(r))
        d.mocap_pos[info.goal_mocap, 0:2] = sc.goal_xy

    def reset(self, sc: scenario_lib.Scenario, rng: np.random.Generator) -> int:
        """Initial state as the env's reset: pose noise, heading noise, random phase."""
        cfg, info, d = self.cfg, self.info, self.data
        mujoco.mj_resetData(self.model, d)
        self.place(sc)
        phase = int(rng.integers(0, self.period))
        qpos = info.init_qpos.copy()
        qpos[info.leg_qpos_adr] += rng.uniform(-1.0, 1.0, 12) * cfg.init_joint_noise
        yaw = float(sc.start_yaw) + rng.uniform(-1.0, 1.0) * cfg.init_yaw_noise
        qpos[0:2] = sc.start_xy
        qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        d.ctrl[:] = info.default_pose
        return phase

    def observe(self, phase: int, sc: scenario_lib.Scenario) -> np.ndarray:
        info, d = self.info, self.data
        clock_obs = clock_observation(phase, self.period)
        return observation.build_observation(
            self.cfg.obs_mode, d.qpos, d.qvel, clock_obs, sc, info.leg_qpos_adr, info.leg_qvel_adr
        )

    def touches(self) -> tuple[np.bool_, np.bool_]:
        """(self-collision, obstacle contact) after the last ``mj_step``, by the config's detection."""
        m, d, info = self.model, self.data, self.info
        if self.cfg.termination.detection == "distance":
            hits = contacts.hits_by_distance(d.geom_xpos, d.geom_xmat, m.geom_size[:, 0], m.geom_size[:, 1],
                                             info.self_pairs, info.obstacle_pairs)  # fmt: skip
        else:
            hits = contacts.hits_by_contacts(*contacts.mujoco_contacts(d), self.self_table, self.obstacle_table)
        return np.bool_(hits[0]), np.bool_(hits[1])

    def apply(self, action: np.ndarray, prev_action: np.ndarray) -> None:
        sim = self.cfg.sim
        target = sim.target_smoothing * action + (1.0 - sim.target_smoothing) * prev_action
        self.data.ctrl[:] = self.info.default_pose + sim.action_scale * target
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)

    def episode(self, sc: scenario_lib.Scenario, rng: np.random.Generator, frame_fn=None) -> EpisodeResult:
        cfg, d = self.cfg, self.data
        phase = self.reset(sc, rng)
        prev = np.zeros(12)
        path = [d.qpos[0:2].copy()]
        success, t_goal = False, None
        collided = self_hit_any = fell = False
        min_clear = float(scenario_lib.clearance(d.qpos[0:2], sc))
        steps = 0
        for step in range(cfg.episode_length):
            action = np.clip(self.policy(self.observe(phase, sc)), -1.0, 1.0)
            self.apply(action, prev)
            prev = action
            phase = (phase + 1) % self.period
            steps = step + 1
            self_hit, obstacle_hit = self.touches()
            finite = np.all(np.isfinite(d.qpos)) & np.all(np.isfinite(d.qvel))
            distance = np.linalg.norm(d.qpos[0:2] - sc.goal_xy)
            out = termination.step_outcome(d.qpos[2], finite, self_hit, obstacle_hit, distance, np.bool_(collided),
                                           np.bool_(success), cfg.termination, cfg.scenario.success_radius)  # fmt: skip
            if out.success and not success:
                t_goal = steps * cfg.sim.control_dt
            collided, success = bool(out.collided), bool(out.success)
            self_hit_any |= bool(self_hit)
            fell |= bool(out.fall)
            path.append(d.qpos[0:2].copy())
            min_clear = min(min_clear, float(scenario_lib.clearance(d.qpos[0:2], sc)))
            if frame_fn is not None:
                frame_fn(self.model, d)
            if out.terminated:
                break
        path = np.array(path)
        return EpisodeResult(
            success=success,
            time_to_goal_s=t_goal,
            collision=collided,
            self_collision=self_hit_any,
            fall=fell,
            min_clearance=float(min_clear),
            path_length=float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=-1))),
            final_distance=float(np.linalg.norm(d.qpos[0:2] - sc.goal_xy)),
            steps=steps,
            path_xy=path,
        )


def make_scenario(kind: str, env_cfg, rng: np.random.Generator) -> scenario_lib.Scenario:
    """'paper', 'random' (NumPy sampler) or a JSON file path."""
    if kind == "paper":
        cfg = env_cfg.scenario
        if cfg.kind != "paper" and len(cfg.paper_obstacles) != cfg.max_obstacles:
            raise ValueError(
                f"the paper layout has {len(cfg.paper_obstacles)} obstacles, the policy's model {cfg.max_obstacles}"
            )
        return scenario_lib.paper_scenario(cfg)
    if kind == "random":
        return scenario_lib.sample_random_numpy(rng, env_cfg.scenario)
    path = Path(kind)
    if not path.exists():
        raise ValueError(f"--scenario must be paper, random or a JSON file; {kind!r} is none of these")
    return scenario_lib.load_scenario_file(path, env_cfg.scenario.max_obstacles)


def summarize(results: list[EpisodeResult]) -> dict:
    n = len(results)
    times = [r.time_to_goal_s for r in results if r.time_to_goal_s is not None]
    return {
        "episodes": n,
        "success_rate": sum(r.success for r in results) / n if n else float("nan"),
        "collision_rate": sum(r.collision for r in results) / n if n else float("nan"),
        "fall_rate": sum(r.fall for r in results) / n if n else float("nan"),
        "mean_time_to_goal_s": float(np.mean(times)) if times else None,
        "per_episode": [r.to_json() for r in results],
    }


# ---------------------------------------------------------------- CLI


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjx_biped.rollout", description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", type=Path, required=True, help="exported policy.npz")
    p.add_argument("--scenario", default="paper", help="paper, random, or a JSON scenario file")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--video", type=Path, help="write an MP4 of the first episode")
    p.add_argument("--viewer", action="store_true", help="watch in mujoco.viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    try:
        policy = NumpyPolicy(args.policy)
        cfg = policy.config().env
        runner = MujocoRunner(cfg, policy)
    except (PolicyFileError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(args.seed)
    if args.viewer:
        return _viewer(runner, args.scenario, rng)
    results = []
    video = None  # (qpos per control step, scenario) of the first episode
    for ep in range(args.episodes):
        try:
            sc = make_scenario(args.scenario, cfg, rng)
        except (ValueError, OSError, KeyError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        frames = [] if ep == 0 and args.video is not None else None
        frame_fn = (lambda m, d, frames=frames: frames.append(d.qpos.copy())) if frames is not None else None
        r = runner.episode(sc, rng, frame_fn)
        if frames is not None:
            video = (np.array(frames), scenario_lib.to_json(sc))
        results.append(r)
        if not args.json:
            ttg = f"{r.time_to_goal_s:.2f} s" if r.time_to_goal_s is not None else "-"
            print(f"episode {ep}: success={r.success} time_to_goal={ttg} collision={r.collision} "
                  f"fall={r.fall} min_clearance={r.min_clearance:.2f} m path={r.path_length:.2f} m")  # fmt: skip
    if video is not None:
        from mjx_biped.video import render_episode

        try:
            out = render_episode(args.policy, video[0], video[1], args.video, fps=1.0 / cfg.sim.control_dt)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        if not args.json:
            print(f"video: {out}")
    summary = summarize(results)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"success {summary['success_rate']:.2f}, collision {summary['collision_rate']:.2f}, "
              f"fall {summary['fall_rate']:.2f} over {summary['episodes']} episodes")  # fmt: skip
    return 0


def _viewer(runner: MujocoRunner, kind: str, rng) -> int:
    try:
        import mujoco.viewer
    except Exception as e:  # pragma: no cover - depends on a display
        print(f"error: mujoco.viewer unavailable ({e})", file=sys.stderr)
        return 2
    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        print("error: --viewer needs a display (DISPLAY is not set); use --video instead", file=sys.stderr)
        return 2
    with mujoco.viewer.launch_passive(runner.model, runner.data) as v:  # pragma: no cover - interactive
        import time

        while v.is_running():
            sc = make_scenario(kind, runner.cfg, rng)
            runner.episode(sc, rng, frame_fn=lambda m, d: (v.sync(), time.sleep(runner.cfg.sim.control_dt)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
