"""Plain C-MuJoCo rollout of an exported policy (no JAX needed or imported).

``python -m mjx_biped.rollout --policy policy.npz [--scenario paper|random|FILE]
[--episodes N] [--seed S] [--video out.mp4] [--viewer] [--json]``

The control loop is the env's, step for step: the same MJCF and solver
settings, ``substeps`` physics steps per action, and the same code for the
control law, the episode's end and outcome and its statistics
(:mod:`mjx_biped.episode`), the observation (:mod:`mjx_biped.observation`)
and touches (:mod:`mjx_biped.contacts`). The physics is training's impl=c,
one env wide: the same model (``build_model(readouts=True)``: MuJoCo's
automatic reset of a diverging simulation off, so a blow-up ends the episode
as a fall here too) stepped by the same :class:`mjx_biped.host_sim.HostBatch`,
read by the same sensors (:mod:`mjx_biped.readout`).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import os
import sys
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np

from mjx_biped import contacts, episode, mirror, observation, perturb, readout, shortest_path
from mjx_biped import scenario as scenario_lib
from mjx_biped.cli_common import OneLineParser, closed_stdout_ends_quietly
from mjx_biped.clock import clock_observation, clock_period
from mjx_biped.config import perturbed_env
from mjx_biped.host_sim import HostBatch, collected_warnings
from mjx_biped.metrics_log import plural
from mjx_biped.numpy_policy import NumpyPolicy, PolicyFileError
from mjx_biped.robot_model import PARKED_Z, build_model, set_obstacle_radius


@dataclasses.dataclass
class EpisodeResult:
    """One C-MuJoCo episode: its statistics (:data:`mjx_biped.episode.STAT_KEYS` but return) and path."""

    outcome: str  # success, collision, fall or timeout
    reached: bool  # got inside the success radius at some point
    time_to_reach_s: float | None  # first arrival
    steps: int
    final_distance: float  # m, at the end (the last finite state's)
    min_clearance: float
    path_length: float
    fall_cause: str | None = None  # one of mjx_biped.episode.FALL_CAUSES when the outcome is a fall
    # which way the base leaned as it fell to the ground (fall cause "base low"; :func:`fall_lean`), deg
    fall_lean_deg: float | None = None  # from the base's heading: 0 forward, 90 left, +-180 back
    fall_lean_to_goal_deg: float | None = None  # from the bearing of the destination: 0 towards it
    # mean velocity of the base along its own left axis until first arrival (m/s, + left; about 0 for a robot that
    # walks where it faces; :func:`mjx_biped.observation.sideways_velocity`, as the ``sideways`` reward term)
    sideways_speed: float | None = None
    # mean over the steps of mean |pi(mirror(o)) - mirror(pi(o))| (:func:`mjx_biped.mirror.asymmetry`; 0: symmetric)
    asymmetry: float | None = None
    path_xy: np.ndarray = dataclasses.field(repr=False, default=None)
    sim_warnings: dict[str, int] = dataclasses.field(default_factory=dict)  # C MuJoCo's: message -> count

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    def stats(self) -> dict:
        """This episode as the statistics :func:`mjx_biped.episode.summarize` reads."""
        t = self.time_to_reach_s
        cause = episode.FALL_CAUSES.index(self.fall_cause) if self.fall_cause else episode.NO_FALL
        return {"outcome": episode.OUTCOMES.index(self.outcome), "fall_cause": cause, "reached": self.reached,
                "length": self.steps, "time_to_reach_s": np.nan if t is None else t,
                "final_distance": self.final_distance, "min_clearance": self.min_clearance}  # fmt: skip

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("path_xy")
        return d


class MujocoRunner:
    """Runs episodes of a policy in C MuJoCo with the env's control loop."""

    def __init__(self, env_cfg, policy):
        self.cfg = env_cfg
        self.policy = policy
        self.warnings: Counter = Counter()  # C MuJoCo's warnings over all episodes run here
        self.model, self.info = build_model(env_cfg, readouts=True)
        n_obs = observation.observation_size(env_cfg.obs_mode, self.info.num_obstacles)
        if policy is not None and policy.observation_size != n_obs:
            raise ValueError(
                f"{getattr(policy, 'path', 'policy')} takes {policy.observation_size} observations but this version "
                f"builds {n_obs} for obs_mode={env_cfg.obs_mode!r}: re-export it with the matching mjx_biped version"
            )
        self.data = mujoco.MjData(self.model)
        self.substeps = env_cfg.sim.substeps
        # one env on the calling thread; its model is self.model, which place and perturb_model edit in place
        self.host = HostBatch(self.model, self.info, self.substeps, threads=1, push=env_cfg.perturb.push_on)
        self.reads = readout.of_sensordata(self.data.sensordata, self.host.layout)  # of the last step
        self.obs_map = mirror.observation_map(env_cfg.obs_mode, self.info.num_obstacles)
        clk = env_cfg.clock
        self.period = clock_period(clk.swing_s, clk.stance_s, env_cfg.sim.control_dt)
        self._nominal = perturb.nominal_fields(self.model)
        self._perturb_index = perturb.model_index(self.model, self.info)
        self._noise_scales = perturb.noise_scales(env_cfg.obs_mode, self.info.num_obstacles, env_cfg.perturb)
        self.perturbation = perturb.nominal(self.model.nbody)  # the running episode's (env.perturb)
        self.way = None  # obs_mode guided: the running episode's plan of the shortest way (NumPy, as the env's)

    def place(self, sc: scenario_lib.Scenario) -> None:
        """Move obstacles, resize them and put the destination marker."""
        info, d = self.info, self.data
        if info.num_obstacles:
            d.mocap_pos[info.obstacle_mocap] = scenario_lib.mocap_positions(sc, PARKED_Z)
            for g, r in zip(info.obstacle_geoms, sc.obstacle_radius):
                set_obstacle_radius(self.model, int(g), float(r))
        d.mocap_pos[info.goal_mocap, 0:2] = sc.goal_xy

    def perturb_model(self, p: perturb.Perturbation) -> None:
        """Start an episode under ``p``: its model fields set from the nominal ones (mjx_biped.perturb)."""
        self.perturbation = p
        if self.cfg.perturb.model_on:
            for k, v in perturb.model_fields(self._nominal, p, self._perturb_index).items():
                getattr(self.model, k)[:] = v

    def reset(self, sc: scenario_lib.Scenario, rng: np.random.Generator,
              perturbation: perturb.Perturbation | None = None) -> int:  # fmt: skip
        """Initial state as the env's reset: pose noise, heading noise, random phase, and the episode's
        perturbation (``perturbation``, or drawn from ``rng`` after the rest as ``env.perturb`` asks)."""
        cfg, info, d = self.cfg, self.info, self.data
        mujoco.mj_resetData(self.model, d)
        self.place(sc)
        self.way = shortest_path.plan(sc) if cfg.obs_mode == "guided" else None
        phase = int(rng.integers(0, self.period))
        qpos = info.init_qpos.copy()
        qpos[info.leg_qpos_adr] += rng.uniform(-1.0, 1.0, 12) * cfg.init_joint_noise
        yaw = float(sc.start_yaw) + rng.uniform(-1.0, 1.0) * cfg.init_yaw_noise
        qpos[0:2] = sc.start_xy
        qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        d.ctrl[:] = info.default_pose
        if perturbation is None and cfg.perturb.on:
            u = {k: rng.random(shape) for k, shape in perturb.uniform_shapes(self.model.nbody).items()}
            perturbation = perturb.draw(u, cfg.perturb, cfg.sim.control_dt)
        self.perturb_model(perturb.nominal(self.model.nbody) if perturbation is None else perturbation)
        return phase

    def disturb(self, action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The action the motors get (delayed as the episode's perturbation says) and the push on the base
        during the next control step (``xfrc_applied``), as the env's ``_disturb``."""
        pcfg = self.cfg.perturb
        u_push = rng.random(4) if pcfg.push_on else None
        yaw = observation.heading(self.data.qpos[3:7])
        action, push, self.perturbation = perturb.disturb(self.perturbation, action, yaw, u_push, pcfg,
                                                          self.cfg.sim.control_dt)  # fmt: skip
        if push is not None:
            self.data.xfrc_applied[self.info.pelvis_body, 0:3] = push
        return action

    def noisy(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``obs`` with the episode's observation noise (none when ``env.perturb`` asks for none)."""
        if not self.cfg.perturb.noise_on:
            return obs
        return perturb.noisy(obs, self._noise_scales, rng.random(obs.shape))

    def observe(self, phase: int, sc: scenario_lib.Scenario) -> np.ndarray:
        info, d = self.info, self.data
        clock_obs = clock_observation(phase, self.period)
        cfg = self.cfg
        return observation.build_observation(cfg.obs_mode, d.qpos, d.qvel, clock_obs, sc, info.leg_qpos_adr,
                                             info.leg_qvel_adr, plan=self.way, way_input=cfg.way_input,
                                             way_carrot=cfg.way_carrot)  # fmt: skip

    def touches(self) -> tuple[np.bool_, np.bool_]:
        """(self-collision, obstacle contact) after the last step (the model holds the episode's radii)."""
        g, info, r = self.info.touch_geoms, self.info, self.reads
        size = self.model.geom_size[g]
        hits = contacts.touches(r.geom_pos, r.geom_axis, size[:, 0], size[:, 1], info.self_touch_pairs,
                                info.obstacle_touch_pairs)  # fmt: skip
        return np.bool_(hits[0]), np.bool_(hits[1])

    def apply(self, action: np.ndarray, prev_action: np.ndarray) -> None:
        """One control step: PD targets from the action (episode.control_target), ``substeps`` physics steps
        (impl=c's :meth:`HostBatch.step <mjx_biped.host_sim.HostBatch.step>`), the state and reads back in
        ``self.data`` and ``self.reads``."""
        d = self.data
        d.ctrl[:] = episode.control_target(action, prev_action, self.info.default_pose, self.cfg.sim)
        qpos, qvel, qacc, self.reads = self.host.step(d.qpos, d.qvel, d.qacc_warmstart, d.ctrl, d.mocap_pos,
                                                      d.xfrc_applied, {})  # fmt: skip
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:], d.qacc[:] = qpos, qvel, qacc, qacc
        d.time += self.substeps * self.model.opt.timestep

    def episode(self, sc: scenario_lib.Scenario, rng: np.random.Generator, frame_fn=None) -> EpisodeResult:
        """One episode of the policy from ``sc``, until it ends (episode.step_rules)."""
        cfg, d = self.cfg, self.data
        phase = self.reset(sc, rng)
        prev = np.zeros(12)
        path = [d.qpos[0:2].copy()]
        flags = episode.initial_flags()
        stats = episode.new_stats(np.linalg.norm(d.qpos[0:2] - sc.goal_xy), scenario_lib.clearance(d.qpos[0:2], sc))
        sideways, asym = [], []
        with collected_warnings() as warned:  # a diverging simulation warns in each solver call
            for step in range(1, cfg.episode_length + 1):
                obs = self.noisy(self.observe(phase, sc), rng)
                raw = self.policy(obs)
                action = self.disturb(np.clip(raw, -1.0, 1.0), rng)
                asym.append(float(mirror.asymmetry(self.policy, obs, self.obs_map, action=raw)))
                self.apply(action, prev)
                prev = action
                phase = (phase + 1) % self.period
                self_hit, obstacle_hit = self.touches()
                finite = np.all(np.isfinite(d.qpos)) & np.all(np.isfinite(d.qvel))
                # a diverged state keeps the last finite distance and clearance for the statistics
                distance = np.linalg.norm(d.qpos[0:2] - sc.goal_xy) if finite else stats["final_distance"]
                res = episode.step_rules(flags, step, d.qpos[2], finite, self_hit, obstacle_hit, distance, cfg)
                flags = res.flags
                clear = scenario_lib.clearance(d.qpos[0:2], sc) if finite else stats["min_clearance"]
                if finite and not flags.reached:  # the walk only: standing at the destination would dilute it
                    sideways.append(float(observation.sideways_velocity(d.qvel[0:2], d.qpos[3:7])))
                stats = episode.update_stats(stats, res.outcome, res.fall_cause, flags, 0.0, distance, clear,
                                             cfg.sim.control_dt)  # fmt: skip
                path.append(d.qpos[0:2].copy())
                if frame_fn is not None:
                    frame_fn(self.model, d)
                if res.done:
                    break
        path = np.array(path)
        ok = np.all(np.isfinite(path), axis=-1)
        t = float(stats["time_to_reach_s"])
        outcome = int(stats["outcome"])
        lean = (None, None)
        if outcome == episode.FALL and int(stats["fall_cause"]) == episode.BASE_LOW:
            lean = fall_lean(d.qpos[3:7], d.qpos[0:2], sc.goal_xy)  # the base's free joint
        result = EpisodeResult(
            outcome=episode.OUTCOMES[outcome],
            reached=bool(stats["reached"]),
            time_to_reach_s=None if np.isnan(t) else t,
            steps=int(stats["length"]),
            final_distance=float(stats["final_distance"]),
            min_clearance=float(stats["min_clearance"]),
            path_length=float(np.sum(np.linalg.norm(np.diff(path[ok], axis=0), axis=-1))),
            fall_cause=episode.FALL_CAUSES[int(stats["fall_cause"])] if outcome == episode.FALL else None,
            fall_lean_deg=lean[0],
            fall_lean_to_goal_deg=lean[1],
            sideways_speed=float(np.mean(sideways)) if sideways else None,
            asymmetry=float(np.mean(asym)) if asym else None,
            path_xy=path[ok],
            sim_warnings=dict(warned),
        )
        self.warnings.update(warned)
        return result


LEAN_SECTORS = ("forward", "left", "backward", "right")  # 90 deg each, centred on 0, 90, 180, -90 deg


def fall_lean(base_quat: np.ndarray, base_xy: np.ndarray, goal_xy: np.ndarray) -> tuple[float, float]:
    """Which way the base leans: the horizontal part of its up axis as an angle (deg, in (-180, 180]) from
    the base's heading (:func:`mjx_biped.observation.heading`; 0 forward, 90 left) and from the bearing of
    the destination (0: it leans towards the destination, as a dive for the progress term would)."""
    quat = np.asarray(base_quat, dtype=float)
    up = np.zeros(3)
    mujoco.mju_rotVecQuat(up, np.array([0.0, 0.0, 1.0]), quat)
    to_goal = np.asarray(goal_xy, dtype=float) - np.asarray(base_xy, dtype=float)

    def lean_from(yaw: float) -> float:
        forward, left = observation.to_heading_frame(up[:2], yaw)
        deg = math.degrees(math.atan2(left, forward))
        return 180.0 if deg == -180.0 else deg

    return lean_from(float(observation.heading(quat))), lean_from(math.atan2(to_goal[1], to_goal[0]))


def lean_shares(results: list[EpisodeResult]) -> dict | None:
    """Over the falls with a lean: the share in each of :data:`LEAN_SECTORS` (they add up to 1) and the share
    leaning within 45 deg of the destination's bearing; None when no episode fell to the ground."""
    leans = np.array([(r.fall_lean_deg, r.fall_lean_to_goal_deg) for r in results if r.fall_lean_deg is not None])
    if not len(leans):
        return None
    sector = np.round(leans[:, 0] / 90.0).astype(int) % 4  # 0 forward, 1 left, 2 backward, 3 right
    out = {"falls": len(leans), **{k: float(np.mean(sector == i)) for i, k in enumerate(LEAN_SECTORS)}}
    out["towards_destination"] = float(np.mean(np.abs(leans[:, 1]) <= 45.0))
    return out


def lean_line(shares: dict) -> str:
    """``falls leaning forward 0.10, left 0.80, backward 0.05, right 0.05; towards the destination 0.85``"""
    sectors = ", ".join(f"{k} {shares[k]:.2f}" for k in LEAN_SECTORS)
    return f"falls leaning {sectors}; towards the destination {shares['towards_destination']:.2f}"


def gait_lines(rates: dict) -> list[str]:
    """What :func:`rates` says about the gait beyond the outcomes, one line each: the mean sideways speed,
    and which way the falls leaned (none for what it does not have)."""
    lines = []
    if rates.get("mean_sideways_speed") is not None:
        side = rates["mean_sideways_speed"]
        lines.append(
            f"sideways speed {side:+.2f} m/s on average (+: to the left of its heading), "
            f"{rates['mean_abs_sideways_speed']:.2f} m/s either way"
        )
    if rates.get("mean_asymmetry") is not None:
        lines.append(f"asymmetry {rates['mean_asymmetry']:.3f} (mean |pi(mirror(o)) - mirror(pi(o)))|, action units)")
    if rates.get("fall_lean"):
        lines.append(lean_line(rates["fall_lean"]))
    return lines


def make_scenario(kind: str, env_cfg, rng: np.random.Generator) -> scenario_lib.Scenario:
    """'paper', 'random' (NumPy sampler) or a JSON scenario file (see configs/scenarios/README.md)."""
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
    if not path.is_file():
        raise ValueError(f"--scenario must be paper, random or a JSON scenario file; {kind!r} is none of these")
    return scenario_lib.load_scenario_file(path, env_cfg.scenario.max_obstacles)


def rates(results: list[EpisodeResult]) -> dict:
    """Rates over C-MuJoCo episodes (:func:`mjx_biped.episode.summarize`), the mean of the episodes' sideways
    speeds (``mean_sideways_speed``) and which way the falls leaned (``fall_lean``: :func:`lean_shares`)."""
    if not results:
        return {"episodes": 0}
    stats = [r.stats() for r in results]
    out = episode.summarize({k: np.array([s[k] for s in stats]) for k in stats[0]})
    side = [r.sideways_speed for r in results if r.sideways_speed is not None]
    out["mean_sideways_speed"] = float(np.mean(side)) if side else None
    # crabbing either way: a symmetric policy's left and right sidesteps cancel in the signed mean
    out["mean_abs_sideways_speed"] = float(np.mean(np.abs(side))) if side else None
    asym = [r.asymmetry for r in results if r.asymmetry is not None]
    out["mean_asymmetry"] = float(np.mean(asym)) if asym else None
    out["fall_lean"] = lean_shares(results)
    return out


def summarize(results: list[EpisodeResult]) -> dict:
    """:func:`rates` and each episode's record (the rollout's JSON)."""
    return {**rates(results), "per_episode": [r.to_json() for r in results]}


def warnings_text(counts: dict[str, int]) -> str:
    """C MuJoCo's warnings and their counts, on one line."""
    return "; ".join(f"'{m}' x{n}" for m, n in counts.items())


def warnings_note(results: list[EpisodeResult]) -> str | None:
    """One line for all the episodes' C MuJoCo warnings, or None when there were none."""
    warned = [r.sim_warnings for r in results if r.sim_warnings]
    if not warned:
        return None
    total: Counter = sum((Counter(w) for w in warned), Counter())
    return f"note: C MuJoCo warned in {len(warned)} of {plural(len(results), 'episode')}: {warnings_text(total)}"


# ---------------------------------------------------------------- CLI


EPILOG = """inputs:
  --policy FILE     an exported policy.npz (python -m mjx_biped.export, or assets/policies/)
  --scenario S      paper | random (the policy's own layout distribution) | FILE.json
                    (fields: configs/scenarios/README.md; example: configs/scenarios/wall.json)
  --episodes N      N >= 1 episodes, each with a new initial phase and pose noise
  --seed S          S >= 0: the noise (and random layouts) of the episodes
  --video FILE.mp4  the first episode, rendered offscreen (needs '.[video]' and EGL or OSMesa)
  --json            one JSON object: rates, and per episode its outcome, arrival, path, C MuJoCo warnings
  --perturb-set K=V the world unlike the model, drawn per episode (env.perturb: friction, mass_scale, kp_scale,
                    action_delay, push_impulse, noise_joint_pos, ...; docs/configs.md); 'training' starts
                    from the training's own randomization; without it, the nominal model"""


def _parser() -> OneLineParser:
    p = OneLineParser(prog="python -m mjx_biped.rollout", description=__doc__.split("\n\n")[0],
                                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--policy", type=Path, required=True, help="exported policy.npz")
    p.add_argument("--scenario", default="paper", help="paper, random, or a JSON scenario file")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--video", type=Path, help="write an MP4 of the first episode")
    p.add_argument("--viewer", action="store_true", help="watch in mujoco.viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--perturb-set", action="append", default=[], metavar="KEY=VALUE",
                   help="physics unlike the model (env.perturb, e.g. push_impulse=[10,10]; repeatable; 'training': "
                        "the training's own randomization; none: the nominal model)")  # fmt: skip
    return p


@closed_stdout_ends_quietly
def main(argv: list[str] | None = None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    try:
        if args.video is not None:
            check_video_path(args.video)
        policy = NumpyPolicy(args.policy)
        cfg = perturbed_env(policy.config().env, args.perturb_set)
        runner = MujocoRunner(cfg, policy)
        # a scenario file is read and checked once, before any episode
        fixed = None if args.scenario in ("paper", "random") else make_scenario(args.scenario, cfg, None)
    except (PolicyFileError, ValueError, OSError) as e:  # ConfigError is a ValueError
        print(f"error: {e}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(args.seed)
    if args.viewer:
        return _viewer(runner, args.scenario, rng)
    results = []
    video = None  # (model, qpos per control step, markers) of the first episode
    for ep in range(args.episodes):
        sc = fixed if fixed is not None else make_scenario(args.scenario, cfg, rng)
        frames = [] if ep == 0 and args.video is not None else None
        frame_fn = (lambda m, d, frames=frames: frames.append(d.qpos.copy())) if frames is not None else None
        r = runner.episode(sc, rng, frame_fn)
        if frames is not None:
            video = (copy.copy(runner.model), np.array(frames), runner.data.mocap_pos.copy())
        results.append(r)
        if not args.json:
            print(episode_line(ep, r))
    if video is not None:
        from mjx_biped.video import render_episode

        try:
            out = render_episode(*video, args.video, fps=1.0 / cfg.sim.control_dt)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        if not args.json:
            print(f"video: {out}")
    note = warnings_note(results)
    if note:
        print(note, file=sys.stderr)
    summary = summarize(results)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(f"{episode.outcome_line(summary)} over {plural(summary['episodes'], 'episode')}")
        for line in gait_lines(summary):
            print(line)
    return 0


def episode_line(ep: int, r: EpisodeResult) -> str:
    """``episode 3: fall: base low, leaning ... (reached: -, final distance ..., ...)``"""
    ttr = f"{r.time_to_reach_s:.2f} s" if r.time_to_reach_s is not None else "-"
    why = f": {r.fall_cause}" if r.fall_cause else ""
    if r.fall_lean_deg is not None:
        why += (f", leaning {r.fall_lean_deg:+.0f} deg from its heading, "
                f"{r.fall_lean_to_goal_deg:+.0f} from the destination")  # fmt: skip
    return (f"episode {ep}: {r.outcome}{why} (reached: {ttr}, final distance {r.final_distance:.2f} m, "
            f"min clearance {r.min_clearance:.2f} m, path {r.path_length:.2f} m, {r.steps} steps)")  # fmt: skip


def check_video_path(out: Path) -> None:
    """The video's folder must exist and be writable, and rendering possible: said before any episode."""
    if out.suffix.lower() != ".mp4":
        raise ValueError(f"--video {out}: the file must end in .mp4")
    if out.is_dir():
        raise ValueError(f"--video {out} is a directory; give a file name ending in .mp4")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"--video {out}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--video {out}: folder {parent} is not writable")
    from importlib.util import find_spec

    if find_spec("imageio") is None:
        raise ValueError("--video needs imageio with ffmpeg: pip install -e '.[video]'")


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
            # the state comes back as qpos/qvel: the poses the viewer draws are computed here
            runner.episode(sc, rng, frame_fn=lambda m, d: (mujoco.mj_kinematics(m, d), v.sync(),
                                                            time.sleep(runner.cfg.sim.control_dt)))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
