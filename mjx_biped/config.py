"""Typed, frozen configuration loaded from YAML and validated.

A config is data: nested frozen dataclasses built from a YAML mapping, with
dotted overrides (``ppo.learning_rate=1e-4``) applied before construction.
A field's own rule (bounds, length, order) is declared beside it with
:func:`mjx_biped.config_rules.field`; a class's ``validate`` holds only the rules
that tie fields together. Every problem (unknown key, wrong type, impossible
value) raises :class:`ConfigError` naming the field, in one line.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import yaml

from mjx_biped.config_rules import ConfigError, check_rules, field
from mjx_biped.config_rules import require as _require
from mjx_biped.culling import CullRule
from mjx_biped.perturb import MAX_DELAY
from mjx_biped.scenario import START_CLEARANCE

# the pace (m/s) a destination must be reachable at within one episode: what the progress term pays at most
REACH_SPEED = 0.5

__all__ = ["ConfigError", "Config", "load_config", "config_from_dict", "config_to_dict", "dump_config"]

_POSITIVE = {"gt": 0}
_NONNEG = {"ge": 0}
_AT_LEAST_1 = {"ge": 1}
_SHARE = {"ge": 0, "le": 1}


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Physics and control timing, PD law (SPEC section 2)."""

    physics_dt: float = field(0.005, **_POSITIVE)
    control_dt: float = field(0.025, **_POSITIVE)
    solver_iterations: int = field(4, **_AT_LEAST_1)
    ls_iterations: int = field(8, **_AT_LEAST_1)
    integrator: Literal["implicitfast", "euler"] = "implicitfast"
    # per leg: hip pitch, roll, yaw, knee, ankle roll, ankle pitch
    kp: tuple[float, ...] = field((200.0, 200.0, 200.0, 250.0, 80.0, 80.0), length=6, ge=0)
    kd: tuple[float, ...] = field((20.0, 20.0, 20.0, 25.0, 8.0, 8.0), length=6, ge=0)
    action_scale: float = field(0.5, **_POSITIVE)
    # target = smoothing * action + (1 - smoothing) * previous action
    target_smoothing: float = field(0.5, gt=0, le=1)
    # the simulator: MJX's "jax" or "warp", or C MuJoCo ("c", on the host's cores); "auto" takes warp on a
    # CUDA GPU when warp-lang is installed (jax there otherwise), c on a CPU (training ~4x faster than MJX there)
    impl: Literal["auto", "jax", "warp", "c"] = "auto"
    # impl=c's threads (0: every core this process may use)
    threads: int = field(0, **_NONNEG)
    # Warp contact / constraint buffers per env (0: the most the model can produce, robot_model.buffer_sizes)
    naconmax: int = field(0, **_NONNEG)
    njmax: int = field(0, **_NONNEG)
    # Warp's CUDA graph capture (warp: recapture when buffers move; warp_staged: capture once)
    graph_mode: Literal["warp", "warp_staged", "jax", "none"] = "warp"

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.physics_dt))

    def validate(self) -> None:
        ratio = self.control_dt / self.physics_dt
        _require(
            abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1,
            "control_dt",
            f"must be a whole multiple of physics_dt ({self.control_dt} / {self.physics_dt} = {ratio:g})",
        )
        if self.impl == "c":  # Warp's own options: C MuJoCo has no such buffers or graphs
            for name, default in (("graph_mode", "warp"), ("naconmax", 0), ("njmax", 0)):
                _require(getattr(self, name) == default, name, f"is Warp's; impl=c cannot honour "
                         f"{name}={getattr(self, name)!r} (leave it at {default!r} or use impl=warp)")  # fmt: skip


@dataclasses.dataclass(frozen=True)
class ClockConfig:
    """Gait clock (SPEC section 5)."""

    swing_s: float = field(0.75, **_POSITIVE)
    stance_s: float = field(0.35, **_POSITIVE)
    # each interval shrinks by this fraction at both ends before interpolation
    shrink: float = field(0.1, ge=0, lt=0.5)


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Weights and constants of r = W1 r_locomotion + W2 r_distance (SPEC section 4)."""

    w_locomotion: float = 1.0
    w_distance: float = 1.0
    foot_force: float = 0.15
    foot_velocity: float = 0.15
    orientation: float = 0.05
    height: float = 0.05
    upper_body: float = 0.05
    # optional smoothing terms (Singh et al. offer them; off in the paper config)
    action_rate: float = 0.0
    torque: float = 0.0
    base_acceleration: float = 0.0
    # walking where the base faces: exp(-(v_side / sideways_speed)^2) (0 = off, as in the paper)
    sideways: float = 0.0
    sideways_speed: float = field(0.25, **_POSITIVE)
    # distance terms: w * exp(-k * |p_base - p|)
    goal_weight: float = 0.95
    obstacle_weight: float = -0.2
    start_weight: float = -0.5
    goal_k: float = field(0.25, **_NONNEG)
    obstacle_k: float = field(4.0, **_NONNEG)
    start_k: float = field(1.5, **_NONNEG)
    # a second, sharp destination term: arriving and staying pays (0 = off, as in the paper)
    arrival_weight: float = 0.0
    arrival_k: float = field(5.0, **_NONNEG)
    # penalty added once when the episode ends early (fall, collision)
    termination_penalty: float = 0.0
    # weight of the closing speed on the destination (m/s, clipped at progress_max_speed; 0 = off, as in the paper)
    progress_weight: float = 0.0
    progress_max_speed: float = field(0.5, **_POSITIVE)
    # the distance to the destination the goal, arrival and progress terms read: the straight line (0), the
    # shortest way round the obstacles (1; needs obs_mode guided, which plans it) or a blend of the two
    way_distance: float = field(0.0, **_SHARE)
    # share of the progress paid in an episode that a fall or collision takes back (0: none; 1: all, so that
    # falling forward or walking into an obstacle pays nothing for the ground it covered)
    progress_forfeit: float = field(0.0, **_SHARE)
    # standing still far from the destination: stall_weight (<= 0) per step with the base slower than stall_speed
    # (m/s) and farther than the success radius from it (0 = off, as in the paper)
    stall_weight: float = field(0.0, le=0)
    stall_speed: float = field(0.1, **_POSITIVE)
    # standing at the destination: stop_weight per step within stop_radius (m) of it, times
    # exp(-(|v_base| / stop_speed)^2) (0 = off, as in the paper)
    stop_weight: float = field(0.0, **_NONNEG)
    stop_speed: float = field(0.15, **_POSITIVE)
    stop_radius: float = field(0.3, **_POSITIVE)
    # where the episode ends: late_weight / (1 + d^2) per step of its last late_window_s seconds (0 = off)
    late_weight: float = field(0.0, **_NONNEG)
    late_window_s: float = field(1.0, **_POSITIVE)
    target_height: float = field(0.80, **_POSITIVE)
    # commanded speed for the height dead zone (0.01 + 0.05 * speed)
    nominal_speed: float = field(0.3, **_NONNEG)
    max_foot_speed: float = field(0.2, **_POSITIVE)


@dataclasses.dataclass(frozen=True)
class ScenarioConfig:
    """Obstacle layout, destination and start (SPEC section 6)."""

    kind: Literal["paper", "random"] = "paper"
    # obstacle slots in the model (the observation's size); a layout uses some of them
    max_obstacles: int = field(4, **_NONNEG)
    # random layouts: fewest and most active obstacles (uniform, inclusive; the most capped at the slots)
    obstacle_count: tuple[int, int] = field((0, 4), ge=0, ordered=True)
    # paper layout (x, y) per obstacle, destination, obstacle radius
    paper_obstacles: tuple[tuple[float, float], ...] = ((1.5, 0.0), (1.0, -0.7), (2.3, 0.5), (2.3, -0.6))
    paper_destination: tuple[float, float] = (3.0, 0.0)
    obstacle_radius: float = field(0.1, **_POSITIVE)
    # training-time jitter (+- m, uniform) of the paper layout's obstacles and goal; 0 = the paper
    paper_jitter: float = field(0.0, **_NONNEG)
    # paper layout: the destination moved on its own per episode, along the start-destination line by
    # goal_along (m, uniform in [low, high]) and across it by +-goal_side (m), so that only reading it pays
    goal_along: tuple[float, float] = field((0.0, 0.0), ordered=True)
    goal_side: float = field(0.0, **_NONNEG)
    # random layouts: destination distance (m) and bearing (+- deg) from the start
    goal_distance: tuple[float, float] = field((2.5, 3.5), gt=0, ordered=True)
    goal_bearing_deg: float = field(25.0, ge=0, le=180)
    # start heading: the destination's bearing +- this (deg, uniform); 0 faces the destination
    start_heading_deg: float = field(0.0, ge=0, le=180)
    radius_range: tuple[float, float] = field((0.08, 0.14), gt=0, ordered=True)
    # obstacles lie within lateral_range of the start-destination line, the first within first_lateral
    # (it blocks the straight way), along the line between clearance_start and distance - clearance_goal
    lateral_range: float = field(0.8, **_NONNEG)
    first_lateral: float = field(0.2, **_NONNEG)
    clearance_start: float = field(0.8, **_NONNEG)
    clearance_goal: float = field(0.5, **_NONNEG)
    # the other obstacles' band reaches this far behind the start and beyond the destination
    spread: float = field(0.0, **_NONNEG)
    # no obstacle surface within this distance (m) of the start or the destination
    keep_clear: float = field(0.0, **_NONNEG)
    min_gap: float = field(0.55, **_NONNEG)
    # share of random layouts whose obstacles stand in a wall beside the first one, closing one side
    wall_probability: float = field(0.0, **_SHARE)
    # free space between neighbours in such a wall (m): too narrow to walk through
    wall_gap: tuple[float, float] = field((0.03, 0.2), ge=0, ordered=True)
    success_radius: float = field(0.3, **_POSITIVE)

    def validate(self) -> None:
        _require(
            self.obstacle_count[0] <= self.max_obstacles,
            "obstacle_count",
            f"low must be <= max_obstacles={self.max_obstacles}, got {list(self.obstacle_count)}",
        )
        if self.kind == "paper":
            _require(
                len(self.paper_obstacles) == self.max_obstacles,
                "paper_obstacles",
                f"paper layout has {len(self.paper_obstacles)} obstacles but max_obstacles={self.max_obstacles}",
            )

    def check_reach(self, episode_s: float | None = None) -> None:
        """Refuse a paper jitter or destination move that can put an obstacle over the destination or over the
        robot at its start, the destination on the start, or a moved one (given the episode's length
        ``episode_s``) farther than the robot can walk in it.

        A training check (:func:`check_trainable`), not part of :meth:`validate`: configs stored with policies
        trained before it existed (``paper_jitter_252M``: +-0.5 m) still load for rollouts and evaluations.

        Each coordinate of every obstacle and of the destination moves by up to +-paper_jitter; the destination
        also by goal_along along the course and +-goal_side across it; the start (origin) does not move.
        """
        j, r = self.paper_jitter, self.obstacle_radius
        shifted = self.goal_along != (0.0, 0.0) or self.goal_side > 0
        moved = f"+-{j:g} m" + (f" with the destination moved by goal_along {list(self.goal_along)} and goal_side "
                                f"{self.goal_side:g}" if shifted else "")  # fmt: skip
        name = "goal_along" if shifted else "paper_jitter"
        lo, hi = self._destination_reach((0.0, 0.0), 1)
        _require(lo > self.success_radius + START_CLEARANCE, name,
                 f"{moved} can put the destination {lo:.2f} m from the start, where the robot already stands: it "
                 f"needs more than success_radius + {START_CLEARANCE:g} = "
                 f"{self.success_radius + START_CLEARANCE:.2f} m")  # fmt: skip
        if episode_s is not None and shifted:  # a moved destination only: tests train 1 s episodes of the paper
            far = REACH_SPEED * episode_s
            _require(hi <= far, name, f"{moved} can put the destination {hi:.2f} m from the start, "
                     f"beyond the {far:.2f} m a {episode_s:g} s episode walks at {REACH_SPEED:g} m/s")  # fmt: skip
        if self.keep_clear >= START_CLEARANCE:  # the sampler pushes every obstacle that far from both
            return
        for i, ob in enumerate(self.paper_obstacles):
            start_gap = math.hypot(*(max(0.0, abs(a) - j) for a in ob))
            for what, gap, need in (
                ("the destination", self._destination_reach(ob, 2)[0], r),
                ("the start (0, 0)", start_gap, r + START_CLEARANCE),
            ):
                _require(gap > need, name,
                         f"{moved} can put obstacle {i} ({ob[0]:g}, {ob[1]:g}) on {what}: its centre may come "
                         f"{gap:.2f} m from it, and needs more than {need:.2f} m (a smaller jitter or move, move "
                         f"the obstacle, or keep_clear >= {START_CLEARANCE:g}: obstacles pushed clear of "
                         "both)")  # fmt: skip

    def _destination_reach(self, point, moves: int) -> tuple[float, float]:
        """(nearest, farthest) the destination can come to ``point`` (m), the point's own jitter counted when
        ``moves`` is 2: in the course's frame the destination lies in goal_along x [-goal_side, goal_side] about
        paper_destination, each grown by the jitter (exact on an axis-aligned course, wider otherwise)."""
        gx, gy = self.paper_destination
        length = math.hypot(gx, gy) or 1.0
        ux, uy = gx / length, gy / length
        grow = moves * self.paper_jitter * (abs(ux) + abs(uy))
        dx, dy = point[0] - gx, point[1] - gy
        along, side = dx * ux + dy * uy, -dx * uy + dy * ux  # the point in the course frame, from the destination
        box = ((self.goal_along[0] - grow, self.goal_along[1] + grow), (-self.goal_side - grow, self.goal_side + grow))
        near = math.hypot(*(max(0.0, b_lo - x, x - b_hi) for x, (b_lo, b_hi) in zip((along, side), box)))
        far = math.hypot(*(max(abs(x - b_lo), abs(x - b_hi)) for x, (b_lo, b_hi) in zip((along, side), box)))
        return near, far


@dataclasses.dataclass(frozen=True)
class TerminationConfig:
    """When an episode ends early (SPEC section 6)."""

    min_height: float = field(0.6, **_POSITIVE)
    max_height: float = 1.4
    self_collision: bool = True
    # obstacle contact ends a training episode: a collision is a failure in
    # evaluation, and ending it makes the lost future reward the penalty
    obstacle_contact: bool = True
    # how leg-leg and leg-obstacle touches are found: "contacts" (MuJoCo contact pairs, also solved
    # for) or "distance" (capsule distances; the pairs leave the physics, which steps faster in MJX)
    detection: Literal["contacts", "distance"] = "contacts"

    def validate(self) -> None:
        _require(
            self.min_height < self.max_height,
            "min_height",
            f"need 0 < min_height < max_height, got {self.min_height}, {self.max_height}",
        )
        _require(
            self.detection == "contacts" or (self.self_collision and self.obstacle_contact),
            "detection",
            "'distance' leaves the legs' pairs out of the physics, so the episode must end at the first "
            "touch: it needs self_collision and obstacle_contact true",
        )


_SCALE = {"gt": 0, "ordered": True}


@dataclasses.dataclass(frozen=True)
class PerturbConfig:
    """The real world's departures from the model (mjx_biped.perturb), drawn per env and per episode in MJX
    and C MuJoCo alike; the defaults are none (the paper has none). A (low, high) factor is uniform."""

    # sliding friction of every geom times this factor (the feet's and the floor's are 1: it is the coefficient)
    friction: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    # each body's mass and inertia times its own factor
    mass_scale: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    # the base's centre of mass moved by up to +- this (m) along each axis
    com_offset: float = field(0.0, ge=0, le=0.1)
    # each leg joint's PD gains (kp, kd), damping and armature times its own factor
    kp_scale: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    kd_scale: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    damping_scale: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    armature_scale: tuple[float, float] = field((1.0, 1.0), **_SCALE)
    # the policy's action reaches the motors this many control steps late (an integer, uniform in [low, high])
    action_delay: tuple[int, int] = field((0, 0), ge=0, le=MAX_DELAY, ordered=True)
    # observation noise, uniform +- this on each value: base roll and pitch (rad), base angular velocity
    # (rad/s), joint angles (rad), joint velocities (rad/s), and the positions the policy is told (m: the
    # obstacles', the destination's, the start's and, in paper mode, the base's own)
    noise_orientation: float = field(0.0, **_NONNEG)
    noise_angular_velocity: float = field(0.0, **_NONNEG)
    noise_joint_pos: float = field(0.0, **_NONNEG)
    noise_joint_vel: float = field(0.0, **_NONNEG)
    noise_positions: float = field(0.0, **_NONNEG)
    # pushes: an impulse on the base (N s, uniform in [low, high]; 0: none) spread over one control step,
    # every push_interval_s (uniform) from the episode's start, horizontal: any way, from a side, or
    # from the front or back of the robot's heading
    push_impulse: tuple[float, float] = field((0.0, 0.0), ge=0, ordered=True)
    push_interval_s: tuple[float, float] = field((3.0, 5.0), gt=0, ordered=True)
    push_direction: Literal["any", "side", "front_back"] = "any"

    @property
    def model_on(self) -> bool:
        """Whether any model field (friction, masses, gains, damping, armature) is drawn."""
        ranges = (self.friction, self.mass_scale, self.kp_scale, self.kd_scale, self.damping_scale,
                  self.armature_scale)  # fmt: skip
        return self.com_offset > 0 or any(tuple(r) != (1.0, 1.0) for r in ranges)

    @property
    def noise_on(self) -> bool:
        return any(v > 0 for v in (self.noise_orientation, self.noise_angular_velocity, self.noise_joint_pos,
                                   self.noise_joint_vel, self.noise_positions))  # fmt: skip

    @property
    def push_on(self) -> bool:
        return self.push_impulse[1] > 0

    @property
    def delay_on(self) -> bool:
        return self.action_delay[1] > 0

    @property
    def on(self) -> bool:
        return self.model_on or self.noise_on or self.push_on or self.delay_on


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    episode_length: int = field(400, **_AT_LEAST_1)
    # "guided": relative, plus the shortest way round the obstacles (planned at each episode's start): its
    # first leg's direction in the base's frame and its length (mjx_biped.observation)
    obs_mode: Literal["paper", "relative", "guided"] = "paper"
    # the guided observation's way values as planned (1) or zeros (0: a population member without the input)
    way_input: float = field(1.0, **_SHARE)
    # guided mode: the destination the policy is shown is the point this far (m) along the shortest way, the
    # destination itself within that distance of it (0: the destination always): a walker under the planner
    way_carrot: float = field(0.0, **_NONNEG)
    # uniform noise on the initial joint angles (rad) and base yaw (rad)
    init_joint_noise: float = field(0.02, **_NONNEG)
    init_yaw_noise: float = field(0.0, **_NONNEG)
    sim: SimConfig = SimConfig()
    clock: ClockConfig = ClockConfig()
    reward: RewardConfig = RewardConfig()
    scenario: ScenarioConfig = ScenarioConfig()
    termination: TerminationConfig = TerminationConfig()
    perturb: PerturbConfig = PerturbConfig()

    def validate(self) -> None:
        _require(
            self.reward.way_distance == 0 or self.obs_mode == "guided",
            "reward.way_distance",
            f"measures the distance along the shortest way, which only obs_mode guided plans (got {self.obs_mode!r})",
        )
        _require(
            self.way_carrot == 0 or self.obs_mode == "guided",
            "way_carrot",
            f"shows a point along the shortest way, which only obs_mode guided plans (got {self.obs_mode!r})",
        )


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Brax PPO hyper-parameters (SPEC section 7: 2 x 256 ReLU, tanh actions)."""

    policy_hidden: tuple[int, ...] = field((256, 256), gt=0)
    value_hidden: tuple[int, ...] = field((256, 256), gt=0)
    activation: Literal["relu", "swish", "tanh", "elu"] = "relu"
    learning_rate: float = field(3e-4, **_POSITIVE)
    entropy_cost: float = field(1e-3, **_NONNEG)
    discounting: float = field(0.99, gt=0, le=1)
    gae_lambda: float = field(0.95, **_SHARE)
    clipping_epsilon: float = field(0.2, **_POSITIVE)
    unroll_length: int = field(20, **_AT_LEAST_1)
    batch_size: int = field(256, **_AT_LEAST_1)
    num_minibatches: int = field(32, **_AT_LEAST_1)
    num_updates_per_batch: int = field(4, **_AT_LEAST_1)
    reward_scaling: float = 1.0
    # Brax's advantage normalisation: over each device's minibatch, so a run on D devices differs
    # slightly from one on 1 (off: identical up to float rounding)
    normalize_advantage: bool = True
    normalize_observations: bool = True
    # added to the running variance: constant inputs (a fixed layout) keep std >= sqrt(eps)
    obs_std_eps: float = field(0.01, **_NONNEG)
    max_grad_norm: float = field(1.0, **_POSITIVE)
    # multiplies the std of the policy's Gaussian (before tanh), softplus(net output) + 0.001, all through
    # training (Brax's var_scale); 1 is Brax's default, an initial std of about 0.69
    policy_std_scale: float = field(1.0, **_POSITIVE)
    # left-right mirror symmetry (mjx_biped.symmetry): "loss" adds symmetry_coef * the mean squared
    # difference between the policy's mean on mirrored observations and its mirrored mean (Yu et al. 2018);
    # "augment" trains on every transition and its mirror; "none" as Brax
    symmetry: Literal["none", "loss", "augment"] = "none"
    symmetry_coef: float = field(1.0, **_POSITIVE)

    def validate(self) -> None:
        _require(len(self.policy_hidden) >= 1, "policy_hidden", "needs at least one layer")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    num_envs: int = field(2048, **_AT_LEAST_1)
    num_timesteps: int = field(96_000_000, **_NONNEG)
    seed: int = field(0, **_NONNEG)
    # how often (env steps) to log, evaluate-by-training-metrics and checkpoint
    log_every_steps: int = field(1_000_000, **_AT_LEAST_1)
    checkpoint_every_steps: int = field(5_000_000, **_AT_LEAST_1)
    # and after a call that ends this long (s) after the last checkpoint (0: by steps only): a killed CPU run
    # of the paper config (a call of 2 M env steps takes 15-20 min there) loses at most one call
    checkpoint_every_s: float = field(600.0, ge=0, why="(0: by steps only)")
    keep_checkpoints: int = field(3, **_AT_LEAST_1)
    # on a CPU: the XLA devices the env batch and the update split over (0: 4 on 8 cores or more, else 1;
    # mjx_biped.cpu_devices); an accelerator's devices are what they are
    cpu_devices: int = field(0, **_NONNEG)
    # training iterations fused into one compiled call (fewer host round trips)
    iterations_per_call: int = field(0, **_NONNEG)  # 0: chosen from log_every_steps
    # with iterations_per_call 0: a call after the first (one iteration) runs about this long at most, so that
    # progress shows every so often on a CPU too, where one iteration of the paper config is 20-30 s (0: calls
    # of log_every_steps env steps only; a job of several processes always uses those)
    call_seconds: float = field(30.0, ge=0)
    # deterministic-policy evaluation in MJX on fixed episodes (0: off)
    eval_every_steps: int = field(0, **_NONNEG)
    eval_episodes: int = field(64, **_AT_LEAST_1)
    # first episodes start at random steps so envs do not run in lockstep
    stagger_episodes: bool = True


# Env fields a curriculum may move during a run: traced inputs of the env (EnvState.task), so a new
# value needs no recompile. Everything else (physics, observation, slot count) is static.
TASK_FIELDS = (
    "init_joint_noise", "init_yaw_noise", "way_input", "way_carrot",
    *[f"reward.{f.name}" for f in dataclasses.fields(RewardConfig)],
    *[f"scenario.{n}" for n in (
        "obstacle_count", "obstacle_radius", "paper_jitter", "goal_along", "goal_side", "goal_distance",
        "goal_bearing_deg", "start_heading_deg", "radius_range", "lateral_range", "first_lateral", "clearance_start",
        "clearance_goal", "spread", "keep_clear", "min_gap", "wall_probability", "wall_gap",
    )],
)  # fmt: skip

# a mapping of TASK_FIELDS names to values, stored as sorted (name, value) pairs
Overrides = typing.NewType("Overrides", tuple)


@dataclasses.dataclass(frozen=True)
class StageConfig:
    """One curriculum stage: task values, and when the next stage takes over."""

    name: str = ""
    # env task values from this stage on (names from TASK_FIELDS, e.g. reward.goal_k); later stages keep them
    set: Overrides = Overrides(())
    # the stage ends after max_steps env steps in it (0: no limit), or as soon as the trainer's
    # evaluation success reaches `success` (0: not used) once it has run min_steps env steps
    min_steps: int = field(0, **_NONNEG)
    max_steps: int = field(0, **_NONNEG)
    success: float = field(0.0, **_SHARE)

    def validate(self) -> None:
        _require(self.max_steps == 0 or self.min_steps <= self.max_steps, "min_steps", "must be <= max_steps")


@dataclasses.dataclass(frozen=True)
class CurriculumConfig:
    """Stages that move task values during one run (mjx_biped.curriculum); none = the env config as is."""

    stages: tuple[StageConfig, ...] = ()
    # the stage a fresh run begins in, numbered as the progress line numbers them (1: the first); for
    # a warm start (--init-from) whose weights passed the early stages already. A resume continues
    # in the stage its checkpoint records.
    start_stage: int = 1

    def validate(self) -> None:
        n = len(self.stages)
        _require(
            1 <= self.start_stage <= max(n, 1),
            "start_stage",
            f"must be in 1..{n} (the stages), got {self.start_stage}" if n else "needs stages (there are none)",
        )
        for i, st in enumerate(self.stages[:-1]):
            _require(
                st.max_steps > 0 or st.success > 0,
                f"stages[{i}]",
                "a stage before the last needs max_steps or success to end",
            )


@dataclasses.dataclass(frozen=True)
class PopulationConfig:
    """train.py trains ``members`` copies of the config with other seeds together, stops those that lag, and
    keeps the best by its evaluation (mjx_biped.population); 1: one run, as before."""

    # seeds trained together in one run, the best-evaluated kept (1: one run, as before)
    members: int = field(1, ge=1)
    # member k's seed: train.seed + k * seed_stride (member 0 is train.seed itself: --seed 8 with 4 members
    # trains 8, 1008, 2008 and 3008)
    seed_stride: int = field(1000, ge=1)
    # members more than cull_margin below the leader's score (cull_on: progress or both) stop at these shares
    # of the budget (mjx_biped.culling); () culls nobody
    cull_at: tuple[float, ...] = (0.5, 0.75)
    cull_margin: float = field(0.3, gt=0, le=1)  # how far below the leader's score a member may fall
    cull_on: Literal["progress", "both"] = "progress"  # the score: mean progress share, or its mean with success

    def rule(self) -> CullRule | None:
        """The culling rule these fields make (None: cull nobody); the rule checks its own values."""
        return CullRule(self.cull_at, self.cull_margin, 1, self.cull_on) if self.cull_at else None

    def validate(self) -> None:
        try:
            self.rule()
        except ConfigError as e:  # named as the rule's flags; here they are this section's fields
            raise ConfigError(e.field.removeprefix("--").replace("-", "_"), e.message) from None


@dataclasses.dataclass(frozen=True)
class Config:
    env: EnvConfig = EnvConfig()
    ppo: PPOConfig = PPOConfig()
    train: TrainConfig = TrainConfig()
    curriculum: CurriculumConfig = CurriculumConfig()
    population: PopulationConfig = PopulationConfig()
    name: str = "custom"

    def validate(self) -> None:
        p, t = self.ppo, self.train
        _require(
            (p.batch_size * p.num_minibatches) % t.num_envs == 0,
            "train.num_envs",
            f"ppo.batch_size * ppo.num_minibatches = {p.batch_size * p.num_minibatches} "
            f"must be a multiple of num_envs = {t.num_envs}",
        )
        for i, st in enumerate(self.curriculum.stages):
            _require(
                st.success == 0 or t.eval_every_steps > 0,
                f"curriculum.stages[{i}].success",
                "needs the trainer's evaluation: set train.eval_every_steps > 0",
            )
            try:
                stage_env(self.env, self.curriculum, i)
            except ConfigError as e:
                raise ConfigError(f"curriculum.stages[{i}].set.{e.field}", e.message) from None
        _require(
            self.env.sim.impl != "warp" or self.env.termination.detection == "distance",
            "env.sim.impl",
            "warp needs env.termination.detection=distance (the obstacles take no part in its physics)",
        )


def check_trainable(cfg: Config) -> None:
    """What a training run needs beyond :meth:`Config.validate`: the base config's and every stage's layouts keep
    the destination and the start clear of obstacles and leave a way between them (ConfigError naming the field
    and the stage)."""
    envs = [("env.scenario", cfg.env)]
    envs += [(f"curriculum.stages[{i}].set.scenario", stage_env(cfg.env, cfg.curriculum, i))
             for i in range(len(cfg.curriculum.stages))]  # fmt: skip
    for where, env in envs:
        if env.scenario.kind == "paper":
            try:
                env.scenario.check_reach(env.episode_length * env.sim.control_dt)
            except ConfigError as e:
                raise ConfigError(f"{where}.{e.field}", e.message) from None
        _check_layouts_reachable(env.scenario, where)


REACH_DRAWS = 200  # layouts a training check draws of each stage


@functools.lru_cache(maxsize=64)  # the members of a population share their layouts' config
def _check_layouts_reachable(scenario: ScenarioConfig, where: str) -> None:
    """ConfigError when one of :data:`REACH_DRAWS` layouts the config draws (NumPy, fixed seeds) leaves no way to the
    destination for the robot (an enclosed destination, a gap narrower than the robot)."""
    import numpy as np

    from mjx_biped import scenario as scenario_lib
    from mjx_biped import shortest_path

    draw = scenario_lib.sample_paper_numpy if scenario.kind == "paper" else scenario_lib.sample_random_numpy
    for seed in range(REACH_DRAWS):
        sc = draw(np.random.default_rng([seed, 0x5A7]), scenario)
        if not shortest_path.reachable(sc):
            xy = lambda a: np.round(np.asarray(a, np.float64), 2).tolist()  # noqa: E731
            fix = "move the obstacles apart" if scenario.kind == "paper" else "widen min_gap or wall_gap, or fewer " \
                "obstacles (obstacle_count)"  # fmt: skip
            raise ConfigError(where, f"layout {seed} of the {REACH_DRAWS} it draws leaves no way to the destination "
                              f"{xy(sc.goal_xy)} for a robot {2 * shortest_path.INFLATE:g} m wide (obstacles "
                              f"{xy(sc.obstacles_xy[sc.obstacle_active])}): {fix}")  # fmt: skip


def stage_env(env: EnvConfig, curriculum: CurriculumConfig, stage: int) -> EnvConfig:
    """The env config in effect during ``stage``: the base env with every stage's ``set`` up to it."""
    pairs = [kv for st in curriculum.stages[: stage + 1] for kv in st.set]
    return apply_env_overrides(env, pairs) if pairs else env


def apply_env_overrides(env: EnvConfig, pairs) -> EnvConfig:
    """``env`` with dotted (name, value) pairs set, validated like a YAML config (errors name the field)."""
    data = config_to_dict(env)
    for key, value in pairs:
        _set_dotted(data, key, value)
    return _build(EnvConfig, data)


def perturbed_env(env: EnvConfig, overrides: Sequence[str | tuple[str, Any]]) -> EnvConfig:
    """``env`` under the perturbation ``overrides`` (``KEY=VALUE`` texts or (key, value) pairs of ``env.perturb``)
    on no perturbation at all, or on the training's own when ``training`` is one of them (what ``rollout`` and
    ``evaluate`` judge under, and the robustness sweep's settings); validated like a YAML config."""
    base = env if "training" in overrides else dataclasses.replace(env, perturb=PerturbConfig())
    pairs = [parse_override(f"perturb.{o}") if isinstance(o, str) else (f"perturb.{o[0]}", o[1])
             for o in overrides if o != "training"]  # fmt: skip
    return apply_env_overrides(base, pairs) if pairs else base


# ---------------------------------------------------------------- building


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(value: Any, tp: Any, field: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert YAML lists to tuples."""
    origin = typing.get_origin(tp)
    if tp is Overrides:
        if not isinstance(value, Mapping):
            raise ConfigError(field, f"expected a mapping of task fields to values, got {type(value).__name__}")
        for key in value:
            if key not in TASK_FIELDS:
                raise ConfigError(f"{field}.{key}", f"not a task field a curriculum can move (known: "
                                                    f"{', '.join(TASK_FIELDS)})")  # fmt: skip
        return Overrides(tuple(sorted((str(k), _freeze(v)) for k, v in value.items())))
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(field, f"expected a mapping, got {type(value).__name__}")
        return _build(tp, value, field)
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise ConfigError(field, f"must be one of {list(choices)}, got {value!r}")
        return value
    if origin in (tuple, Sequence):
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(field, f"expected a list, got {type(value).__name__} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{field}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(field, f"expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{field}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin in (typing.Union, types.UnionType):
        raise ConfigError(field, "union types are not supported in configs")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(field, f"expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(field, f"expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(field, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(field, f"must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(field, f"expected a string, got {value!r}")
        return value
    raise ConfigError(field, f"unsupported field type {_type_name(tp)}")


def _freeze(value: Any) -> Any:
    return tuple(_freeze(v) for v in value) if isinstance(value, (list, tuple)) else value


def _migrate(cls: type, data: Mapping[str, Any], prefix: str) -> dict:
    """Keys of earlier versions (configs stored in checkpoints and shipped policies) in today's form."""
    data = dict(data)
    if cls is ScenarioConfig and "min_obstacles" in data:
        if "obstacle_count" in data:
            raise ConfigError(f"{prefix}.min_obstacles", "give obstacle_count only (min_obstacles is its old form)")
        data["obstacle_count"] = [data.pop("min_obstacles"), data.get("max_obstacles", ScenarioConfig.max_obstacles)]
    if cls is TerminationConfig and "on_success" in data:
        if data.pop("on_success"):
            raise ConfigError(f"{prefix}.on_success", "is gone: an episode runs to its end, success means arriving "
                                                      "and staying")  # fmt: skip
    return data


def _build(cls: type, data: Mapping[str, Any], prefix: str = "") -> Any:
    data = _migrate(cls, data, prefix)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if key not in names:
            raise ConfigError(path, f"unknown key (known: {', '.join(sorted(names))})")
        kwargs[key] = _coerce(value, hints[key], path)
    obj = cls(**kwargs)
    try:
        check_rules(obj)
        if hasattr(obj, "validate"):
            obj.validate()
    except ConfigError as e:
        if prefix:
            raise ConfigError(f"{prefix}.{e.field}", e.message) from None
        raise
    return obj


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        child = node.setdefault(k, {})
        if not isinstance(child, dict):
            raise ConfigError(dotted, f"'{k}' is not a section")
        node = child
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``a.b=value`` and parse the value as YAML (``1e-4`` -> float)."""
    if "=" not in text:
        raise ConfigError(text, "override must look like section.field=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(text, "override has an empty field name")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as e:
        raise ConfigError(key, f"cannot parse value {raw!r}: {e}") from None
    # YAML 1.1 reads 1e-4 as a string; numbers are what people mean
    if isinstance(value, str):
        try:
            value = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            pass
    return key, value


def resolve_config_path(path_or_name: str | Path) -> Path:
    p = Path(path_or_name)
    if p.suffix in (".yaml", ".yml") or p.is_file():  # a folder named like a config (a run's) is not one
        if not p.is_file():
            raise ConfigError("", f"config file not found: {p}" + (" (it is a folder)" if p.is_dir() else ""))
        return p
    from mjx_biped.resources import data_dir

    configs = data_dir("configs")
    candidate = configs / f"{path_or_name}.yaml"
    if not candidate.exists():
        known = sorted(f.stem for f in configs.glob("*.yaml"))
        raise ConfigError("", f"no config named {path_or_name!r} (known: {', '.join(known)})")
    return candidate


def config_from_dict(data: Mapping[str, Any], overrides: Sequence[str | tuple[str, Any]] = ()) -> Config:
    """Build a validated :class:`Config` from a mapping plus dotted overrides."""
    import copy

    data = copy.deepcopy(dict(data))
    for ov in overrides:
        key, value = parse_override(ov) if isinstance(ov, str) else ov
        _set_dotted(data, key, value)
    return _build(Config, data)


def _read_yaml(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    """A config file's mapping; one that names ``base: OTHER`` is OTHER's mapping with its own keys merged in
    (sections key by key, lists and values replaced), so a variant states only what differs."""
    if path.resolve() in seen:
        raise ConfigError("base", f"{path}: configs extend each other in a circle")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ConfigError("", f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise ConfigError("", f"{path}: top level must be a mapping")
    if "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str):
        raise ConfigError("base", f"{path}: must name a config, got {base!r}")
    inherited = _read_yaml(resolve_config_path(base), (*seen, path.resolve()))
    inherited.pop("name", None)  # a variant is named for its own file
    return _merge(inherited, data)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config(path_or_name: str | Path = "paper", overrides: Sequence[str | tuple[str, Any]] = ()) -> Config:
    """Load ``configs/NAME.yaml`` (or a path; ``base: OTHER`` in it extends OTHER), apply overrides, validate."""
    path = resolve_config_path(path_or_name)
    data = _read_yaml(path)
    data.setdefault("name", path.stem)
    return config_from_dict(data, overrides)


def config_to_dict(cfg: Any) -> Any:
    """Plain nested dict/list form (YAML/JSON friendly)."""
    if isinstance(cfg, StageConfig):  # its task values are stored as pairs, written as a mapping
        return {**{f.name: config_to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)},
                "set": {k: config_to_dict(v) for k, v in cfg.set}}  # fmt: skip
    if dataclasses.is_dataclass(cfg):
        return {f.name: config_to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, tuple):
        return [config_to_dict(v) for v in cfg]
    return cfg


def dump_config(cfg: Config) -> str:
    return yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
