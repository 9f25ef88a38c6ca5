"""The pure-functional MJX obstacle-walking environment.

``env.reset(rng) -> EnvState`` and ``env.step(state, action) -> EnvState``
are pure functions of their inputs: the env object holds only static config,
the compiled MuJoCo/MJX models and precomputed tables. Everything that
changes lives in :class:`EnvState`, a pytree, so ``jax.jit``, ``jax.vmap``
and ``jax.lax.scan`` apply directly. That includes the task values a
curriculum moves (``state.task``, :mod:`mjx_biped.task`): reward shaping and
layout difficulty are traced inputs, not constants. The state has Brax's
``State`` fields (``pipeline_state``, ``obs``, ``reward``, ``done``,
``metrics``, ``info``), so Brax's acting and training code can drive it.
The episode's rules (control law, termination, outcome) are
:mod:`mjx_biped.episode`'s, shared with the C-MuJoCo rollout.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_biped import contacts, episode, observation, perturb, physics, rewards, shortest_path
from mjx_biped import scenario as scenario_lib
from mjx_biped.batching import vmap_chunked
from mjx_biped.clock import build_clock_tables, clock_observation
from mjx_biped.config import Config, EnvConfig
from mjx_biped.physics import mjx
from mjx_biped.robot_model import PARKED_Z
from mjx_biped.task import Task, task_values, view

GRAVITY = 9.81
# a foot counts as grounded above this touch force (N)
CONTACT_FORCE_THRESHOLD = 1.0

# per-step physics reports (Warp's overflow bits; always 0 with impl=jax)
PHYSICS_KEYS = ("buffer_overflow", "solver_limit", "linesearch_limit")
METRIC_KEYS = (
    *rewards.LOCOMOTION_TERMS,
    *rewards.DISTANCE_TERMS,
    "distance_to_goal", "min_clearance", "outcome", "fall_cause", "reached", "collision", "self_collision", "fall",
    *PHYSICS_KEYS,
)  # fmt: skip


@struct.dataclass
class EnvState:
    """Everything that changes during an episode (a JAX pytree)."""

    pipeline_state: mjx.Data
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict[str, jax.Array]
    info: dict[str, Any]  # Brax bookkeeping: truncation, wrapper fields
    phase: jax.Array  # int32 control-step count modulo the clock period
    step_count: jax.Array  # int32 control steps since reset
    prev_action: jax.Array  # (12,) raw action of the previous step
    prev_torque: jax.Array  # (12,)
    scenario: scenario_lib.Scenario
    flags: episode.Flags  # collided, reached, left, reach_step: what decides the outcome
    task: Task  # traced task values (reward shaping, layout ranges): what a curriculum moves
    rng: jax.Array
    perturb: perturb.Perturbation  # this episode's physics draws, action queue and push countdown
    way: shortest_path.Plan | None  # obs_mode guided: the episode's plan of the shortest way (None otherwise)


class BipedEnv:
    """JVRC-1 walking to a destination among obstacles, in MJX."""

    def __init__(self, config: EnvConfig | Config, max_worlds: int = 1):
        """``max_worlds``: the largest batch this env will be vmapped over (sizes Warp's shared buffers)."""
        if isinstance(config, Config):
            config = config.env
        self.config = config
        self.physics, self.mj_model, self.model_info = physics.for_env(config, max_worlds)
        self.mjx_model = self.physics.model  # None for impl=c
        self._data0 = self.physics.data0
        sim, clk, info = config.sim, config.clock, self.model_info
        self.substeps = sim.substeps
        self.clock = build_clock_tables(clk.swing_s, clk.stance_s, clk.shrink, sim.control_dt)
        self._force_clock = jnp.asarray(self.clock.force)
        self._velocity_clock = jnp.asarray(self.clock.velocity)
        # the capsules touch detection checks (ModelInfo.touch_geoms), and where the obstacles are among them
        touched = info.touch_geoms
        self._touch_radius = jnp.asarray(self.mj_model.geom_size[touched, 0], jnp.float32)
        self._touch_half = jnp.asarray(self.mj_model.geom_size[touched, 1], jnp.float32)
        self._touch_obstacles = np.searchsorted(touched, info.obstacle_geoms)
        self._default_pose = jnp.asarray(info.default_pose, dtype=jnp.float32)
        self._init_qpos = jnp.asarray(info.init_qpos, dtype=jnp.float32)
        self._max_force = info.robot_mass * GRAVITY / 2.0
        self._paper = scenario_lib.paper_scenario(config.scenario) if config.scenario.kind == "paper" else None
        self._obs_size = observation.observation_size(config.obs_mode, info.num_obstacles)
        self.guided = config.obs_mode == "guided"
        self.task_defaults = task_values(config)
        self._perturb_nominal = {k: jnp.asarray(v) for k, v in perturb.nominal_fields(self.mj_model).items()}
        self._perturb_index = perturb.model_index(self.mj_model, info)
        self._noise_scales = jnp.asarray(perturb.noise_scales(config.obs_mode, info.num_obstacles, config.perturb))

    # ------------------------------------------------------------ properties
    @property
    def observation_size(self) -> int:
        return self._obs_size

    @property
    def action_size(self) -> int:
        return 12

    @property
    def dt(self) -> float:
        return self.config.sim.control_dt

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def impl(self) -> str:
        """The simulator in use: MJX's ``jax`` or ``warp``, or C MuJoCo's ``c``."""
        return self.physics.impl

    @property
    def simulator(self) -> str:
        """What steps the env and why, in words (the trainer's first line)."""
        return self.physics.describe()

    @property
    def max_worlds(self) -> int:
        return self.physics.max_worlds

    def batched(self, fn):
        """``fn`` vmapped over a leading batch axis, in chunks where the backend needs them (batching.py)."""
        return vmap_chunked(fn, self.physics.batch_limit)

    def default_task(self) -> Task:
        """The config's task values as arrays (what :meth:`reset` uses when given none)."""
        return jax.tree.map(jnp.asarray, self.task_defaults)

    @property
    def unwrapped(self) -> BipedEnv:
        return self

    # ------------------------------------------------------------ scenario
    def sample_scenario(self, rng: jax.Array, task: Task | None = None) -> scenario_lib.Scenario:
        """The scenario of a new episode: the paper layout (jittered, turned) or a random one."""
        cfg = view(self.config.scenario, task, "scenario")
        if self._paper is None:
            return scenario_lib.sample_random(rng, cfg)
        k_o, k_g, k_h = jax.random.split(rng, 3)
        sc = jax.tree.map(jnp.asarray, self._paper)
        u_o, u_g, u_h = (
            jax.random.uniform(k_o, sc.obstacles_xy.shape),
            jax.random.uniform(k_g, (2,)),
            jax.random.uniform(k_h),
        )
        u_s = jax.random.uniform(jax.random.fold_in(rng, 5), (2,))  # a key of its own: the draws above as before
        return scenario_lib.paper_episode(sc, u_o, u_g, u_h, cfg, jnp, u_s)

    def _model_fields(self, sc: scenario_lib.Scenario, p: perturb.Perturbation) -> dict[str, jax.Array]:
        """The model fields of this episode that differ from the nominal model: its perturbed fields and this
        scenario's obstacle radii (as C MuJoCo's ``MujocoRunner.place`` and ``perturb_model``); empty if none."""
        fields = {}
        if self.config.perturb.model_on:
            fields = perturb.model_fields(self._perturb_nominal, p, self._perturb_index, jnp)
        if self.model_info.num_obstacles == 0 or self.config.termination.detection == "distance":
            return fields  # with distance checks the obstacles take no part in the physics
        g = jnp.asarray(self.model_info.obstacle_geoms)
        size = jnp.asarray(self.mj_model.geom_size, jnp.float32).at[g, 0].set(sc.obstacle_radius)
        rbound = jnp.asarray(self.mj_model.geom_rbound, jnp.float32).at[g].set(sc.obstacle_radius + size[g, 1])
        return {**fields, "geom_size": size, "geom_rbound": rbound}

    def draw_perturbation(self, rng: jax.Array) -> perturb.Perturbation:
        """An episode's perturbation (mjx_biped.perturb) from ``rng``; the nominal model when the config has none."""
        pcfg = self.config.perturb
        if not pcfg.on:
            return perturb.nominal(self.mj_model.nbody, jnp)
        shapes = perturb.uniform_shapes(self.mj_model.nbody)
        keys = jax.random.split(rng, len(shapes))
        u = {k: jax.random.uniform(key, shape) for key, (k, shape) in zip(keys, shapes.items())}
        return perturb.draw(u, pcfg, self.dt, jnp)

    def _noisy(self, obs: jax.Array, rng: jax.Array) -> jax.Array:
        if not self.config.perturb.noise_on:
            return obs
        return perturb.noisy(obs, self._noise_scales, jax.random.uniform(rng, obs.shape)).astype(obs.dtype)

    # ------------------------------------------------------------ reset
    def reset(
        self,
        rng: jax.Array,
        scenario: scenario_lib.Scenario | None = None,
        task: Task | None = None,
        perturbation: perturb.Perturbation | None = None,
        plan_way: bool = True,
    ) -> EnvState:
        """A new episode: scenario, random clock phase, slightly perturbed half-sitting pose.

        ``task``: the task values to draw the episode from and reward it with (default: the config's);
        ``perturbation``: its physics draws (default: drawn from ``rng`` as ``env.perturb`` asks);
        ``plan_way``: obs_mode guided plans the shortest way here, or (False) leaves it to :meth:`plan_way`
        (a batch that resets every env at every step plans only those that start an episode).
        """
        # a key of its own, so that a config without perturbations draws everything else as before
        k_perturb = jax.random.fold_in(rng, 0x9E7)
        if perturbation is None:
            perturbation = self.draw_perturbation(k_perturb)
        task = self.default_task() if task is None else task
        rng, k_sc, k_phase, k_q, k_yaw = jax.random.split(rng, 5)
        sc = self.sample_scenario(k_sc, task) if scenario is None else jax.tree.map(jnp.asarray, scenario)
        phase = jax.random.randint(k_phase, (), 0, self.clock.period)

        data = self._start_data(sc, k_q, k_yaw, task)
        qpos = data.qpos
        way = None
        if self.guided:
            way = shortest_path.plan(sc, xp=jnp) if plan_way else shortest_path.blank(len(sc.obstacle_radius), xp=jnp)
        obs = self._noisy(self.observe(data, phase, sc, way, task), jax.random.fold_in(k_perturb, 1))
        zero = jnp.zeros(())
        metrics = {k: zero for k in METRIC_KEYS}
        metrics["distance_to_goal"] = jnp.linalg.norm(qpos[0:2] - sc.goal_xy)
        metrics["min_clearance"] = scenario_lib.clearance(qpos[0:2], sc, jnp)
        metrics["outcome"] = jnp.asarray(episode.RUNNING, jnp.float32)
        metrics["fall_cause"] = jnp.asarray(episode.NO_FALL, jnp.float32)
        return EnvState(
            pipeline_state=data,
            obs=obs,
            reward=zero,
            done=zero,
            metrics=metrics,
            info={"truncation": zero},
            phase=phase.astype(jnp.int32),
            step_count=jnp.zeros((), jnp.int32),
            prev_action=jnp.zeros((12,)),
            prev_torque=jnp.zeros((12,)),
            scenario=sc,
            flags=episode.initial_flags(jnp),
            task=task,
            rng=rng,
            perturb=jax.tree.map(jnp.asarray, perturbation),
            way=way,
        )

    def plan_way(self, sc: scenario_lib.Scenario, qpos: jax.Array, obs: jax.Array, task: Task):
        """(plan, obs) of an episode reset with ``plan_way=False``: its shortest way planned, and the task values
        of its current observation ``obs`` from that plan (without their observation noise, for this one step)."""
        way = shortest_path.plan(sc, xp=jnp)
        values = observation.guided_task(sc, qpos[0:2], observation.heading(qpos[3:7], jnp), way, task["way_input"],
                                         task["way_carrot"], jnp)  # fmt: skip
        return way, obs.at[-values.shape[0] :].set(values.astype(obs.dtype))

    def _start_data(self, sc: scenario_lib.Scenario, k_q: jax.Array, k_yaw: jax.Array, task: Task) -> mjx.Data:
        """The physics state an episode starts from: the half-sitting pose with joint noise at the scenario's
        start, turned to its heading (with heading noise), obstacles and destination marker in place."""
        info = self.model_info
        noise = jax.random.uniform(k_q, (12,), minval=-1.0, maxval=1.0) * task["init_joint_noise"]
        qpos = self._init_qpos.at[info.leg_qpos_adr].add(noise)
        yaw = sc.start_yaw + jax.random.uniform(k_yaw, (), minval=-1.0, maxval=1.0) * task["init_yaw_noise"]
        qpos = qpos.at[0:2].set(sc.start_xy)
        qpos = qpos.at[3:7].set(jnp.stack([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        mocap = self._data0.mocap_pos
        if info.num_obstacles:
            mocap = mocap.at[info.obstacle_mocap].set(scenario_lib.mocap_positions(sc, PARKED_Z, jnp))
        mocap = mocap.at[info.goal_mocap, 0:2].set(sc.goal_xy)
        return self._data0.replace(qpos=qpos, qvel=jnp.zeros_like(self._data0.qvel), ctrl=self._default_pose,
                                   mocap_pos=mocap)  # fmt: skip

    # ------------------------------------------------------------ step
    def physics_step(self, state: EnvState, action: jax.Array, push: jax.Array | None = None) -> mjx.Data:
        """Apply one (clipped) action for one control step (``substeps`` MJX steps), with ``push`` (a force on
        the base, N) throughout it, in the episode's perturbed model."""
        ctrl = episode.control_target(action, state.prev_action, self._default_pose, self.config.sim, jnp)
        data = physics.clear_overflow(state.pipeline_state).replace(ctrl=ctrl)
        if push is not None:
            data = data.replace(xfrc_applied=data.xfrc_applied.at[self.model_info.pelvis_body, 0:3].set(push))
        return physics.step(self.physics, data, self._model_fields(state.scenario, state.perturb), self.substeps)

    def _disturb(self, state: EnvState, action: jax.Array):
        """(the action the motors get, the push on the base or None, the perturbation after this step, rng)."""
        pcfg, rng, u_push = self.config.perturb, state.rng, None
        if pcfg.push_on:
            rng, k = jax.random.split(rng)
            u_push = jax.random.uniform(k, (4,))
        yaw = observation.heading(state.pipeline_state.qpos[3:7], jnp)
        action, push, p = perturb.disturb(state.perturb, action, yaw, u_push, pcfg, self.dt, jnp)
        return action, push, p, rng

    def _terms(self, state: EnvState, data: mjx.Data, action: jax.Array, rcfg, prev: jax.Array) -> dict[str, jax.Array]:
        """Every reward term of the step that took ``state`` to ``data`` (rewards.py), unweighted but progress;
        ``prev``: the state's own :meth:`_course` (after an auto-reset, from the new episode's start)."""
        sc, reads = state.scenario, physics.readout(data, self.model_info)
        qpos, qvel = data.qpos, data.qvel
        force, foot_pos = reads.touch, reads.foot_pos
        grounded = force > CONTACT_FORCE_THRESHOLD
        foot_speed = jnp.linalg.norm(reads.foot_vel, axis=-1)
        terms = {
            "foot_force": rewards.foot_force_score(force, self._force_clock[state.phase], self._max_force),
            "foot_velocity": rewards.foot_velocity_score(
                foot_speed, self._velocity_clock[state.phase], rcfg.max_foot_speed
            ),  # fmt: skip
            "orientation": rewards.orientation_score(qpos[3:7]),
            "height": rewards.height_score(qpos[2], foot_pos[:, 2], grounded, rcfg.target_height, rcfg.nominal_speed),
            "upper_body": rewards.upper_body_score(reads.head_xy, qpos[0:2]),
            "action_rate": rewards.action_rate_score(action, state.prev_action),
            "torque": rewards.torque_change_score(reads.actuator_force, state.prev_torque),
            "base_acceleration": rewards.base_acceleration_score(reads.base_acc),
            "sideways": rewards.sideways_score(qvel[0:2], qpos[3:7], rcfg.sideways_speed),
        }
        course = self._course(qpos[0:2], state, rcfg)  # the straight line, or the way round (way_distance)
        terms.update(rewards.distance_terms(qpos[0:2], sc.goal_xy, sc.start_xy, sc.obstacles_xy, sc.obstacle_active,
                                            rcfg, course))  # fmt: skip
        progress = rewards.progress_score(prev, course, self.dt, rcfg.progress_max_speed)
        terms["progress"] = rcfg.progress_weight * progress
        distance = jnp.linalg.norm(qpos[0:2] - sc.goal_xy)
        radius = self.config.scenario.success_radius
        terms["stall"] = rcfg.stall_weight * rewards.stall_score(qvel[0:2], distance, radius, rcfg.stall_speed)
        terms["stop"] = rcfg.stop_weight * rewards.stop_score(qvel[0:2], distance, rcfg.stop_radius, rcfg.stop_speed)
        episode_s = self.config.episode_length * self.dt
        time_s = (state.step_count + 1) * self.dt  # this step's end
        terms["late"] = rcfg.late_weight * rewards.late_position_score(time_s, episode_s, rcfg.late_window_s, distance)
        return terms

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        cfg = self.config
        rcfg = view(cfg.reward, state.task, "reward")
        # a strong float32: a weakly typed action (from a Python float) stored in the state would give the
        # next step another signature, and so another compile
        action = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        action, push, p, rng = self._disturb(state, action)
        data = self.physics_step(state, action, push)
        sc, qpos, qvel = state.scenario, data.qpos, data.qvel
        prev = self._course(state.pipeline_state.qpos[0:2], state, rcfg)
        terms = self._terms(state, data, action, rcfg, prev)
        reward = rewards.total_reward(terms, rcfg)

        self_hit, obstacle_hit = self._touches(data, sc)
        finite = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel))
        distance = jnp.linalg.norm(qpos[0:2] - sc.goal_xy)
        step_count = state.step_count + 1
        res = episode.step_rules(state.flags, step_count, qpos[2], finite, self_hit, obstacle_hit, distance, cfg, jnp)

        phase = (state.phase + 1) % self.clock.period
        obs = self.observe(data, phase, sc, state.way, state.task)
        obs = jnp.where(finite & jnp.all(jnp.isfinite(obs)), obs, 0.0)
        if cfg.perturb.noise_on:
            rng, k_noise = jax.random.split(rng)
            obs = self._noisy(obs, k_noise)
        # a diverged step ends the episode like a fall: its own terms are unknown (0), but it pays the penalty
        # (not 0, which could pay) and gives back the progress, both known from the state before it
        ended = res.terminated.astype(reward.dtype)
        paid = rewards.progress_paid(self._course(sc.start_xy, state, rcfg), prev, self.dt)
        forfeit = ended * rcfg.progress_forfeit * rcfg.progress_weight * paid
        reward = jnp.where(jnp.isfinite(reward) & finite, reward, 0.0)
        reward = reward + rcfg.termination_penalty * ended - rcfg.w_distance * forfeit

        metrics = self._step_metrics(state, data, terms, res, finite, distance, forfeit, self_hit, obstacle_hit)
        info_out = dict(state.info)
        info_out["truncation"] = res.truncated.astype(jnp.float32)
        return state.replace(
            pipeline_state=data,
            obs=obs,
            reward=reward,
            done=res.done.astype(jnp.float32),
            metrics=metrics,
            info=info_out,
            phase=phase,
            step_count=step_count,
            prev_action=action,
            prev_torque=physics.readout(data, self.model_info).actuator_force,
            flags=res.flags,
            perturb=p,
            rng=rng,
        )

    def _step_metrics(self, state, data, terms, res, finite, distance, forfeit, self_hit, obstacle_hit) -> dict:
        """The step's metrics: its reward terms, where the episode stands and the physics' reports."""
        bits = physics.overflow_bits(data)
        metrics = {k: jnp.where(finite, v, 0.0) for k, v in terms.items()}
        metrics["progress"] = metrics["progress"] - forfeit
        clearance = scenario_lib.clearance(data.qpos[0:2], state.scenario, jnp)
        metrics.update(  # a diverged state keeps the last finite distance and clearance
            distance_to_goal=jnp.where(finite, distance, state.metrics["distance_to_goal"]),
            min_clearance=jnp.where(finite, clearance, state.metrics["min_clearance"]),
            outcome=res.outcome.astype(jnp.float32),
            fall_cause=res.fall_cause.astype(jnp.float32),
            reached=res.flags.reached.astype(jnp.float32),
            collision=obstacle_hit.astype(jnp.float32),
            self_collision=self_hit.astype(jnp.float32),
            fall=res.fall.astype(jnp.float32),
            buffer_overflow=((bits & physics.BUFFERS) != 0).astype(jnp.float32),
            solver_limit=((bits & physics.ITERATIONS) != 0).astype(jnp.float32),
            linesearch_limit=((bits & physics.LS_ITERATIONS) != 0).astype(jnp.float32),
        )
        return metrics

    # ------------------------------------------------------------ helpers
    def _course(self, xy: jax.Array, state: EnvState, rcfg) -> jax.Array:
        """The distance from ``xy`` to the destination the goal, arrival and progress terms read
        (rewards.course_distance)."""
        sc = state.scenario
        straight = jnp.linalg.norm(xy - sc.goal_xy)
        if state.way is None:
            return straight
        return rewards.course_distance(straight, shortest_path.guide(xy, sc, state.way, xp=jnp)[0], rcfg.way_distance)

    def _touches(self, data, sc: scenario_lib.Scenario) -> tuple[jax.Array, jax.Array]:
        """(self-collision, obstacle contact) at the last substep's geom poses, the episode's obstacle radii."""
        info, reads = self.model_info, physics.readout(data, self.model_info)
        radius = self._touch_radius
        if info.num_obstacles:
            radius = radius.at[self._touch_obstacles].set(sc.obstacle_radius)
        return contacts.touches(reads.geom_pos, reads.geom_axis, radius, self._touch_half, info.self_touch_pairs,
                                info.obstacle_touch_pairs, jnp)  # fmt: skip

    def observe(self, data: mjx.Data, phase: jax.Array, sc: scenario_lib.Scenario,
                way: shortest_path.Plan | None = None, task: Task | None = None) -> jax.Array:  # fmt: skip
        """The policy observation of physics state ``data`` at clock ``phase`` in scenario ``sc`` (guided mode:
        with the episode's plan ``way`` and ``task``'s way_input and way_carrot)."""
        info = self.model_info
        clock_obs = clock_observation(phase, self.clock.period, jnp)
        cfg = self.config
        guide = (cfg.way_input, cfg.way_carrot) if task is None else (task["way_input"], task["way_carrot"])
        obs = observation.build_observation(self.config.obs_mode, data.qpos, data.qvel, clock_obs, sc,
                                            info.leg_qpos_adr, info.leg_qvel_adr, jnp, way, *guide)  # fmt: skip
        return obs.astype(jnp.float32)


def make_env(config: Config | EnvConfig | str = "paper", max_worlds: int = 1) -> BipedEnv:
    """Build the environment for a config (object or name/path of a YAML file); see :class:`BipedEnv`."""
    if isinstance(config, str):
        from mjx_biped.config import load_config

        config = load_config(config)
    return BipedEnv(config, max_worlds=max_worlds)
