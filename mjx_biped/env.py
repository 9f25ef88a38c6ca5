"""The pure-functional MJX obstacle-walking environment.

``env.reset(rng) -> EnvState`` and ``env.step(state, action) -> EnvState``
are pure functions of their inputs: the env object holds only static config,
the compiled MuJoCo/MJX models and precomputed tables. Everything that
changes lives in :class:`EnvState`, a pytree, so ``jax.jit``, ``jax.vmap``
and ``jax.lax.scan`` apply directly. The state has Brax's ``State`` fields
(``pipeline_state``, ``obs``, ``reward``, ``done``, ``metrics``, ``info``), so
Brax's acting and training code can drive it.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints a line when its optional warp backend is absent
    from mujoco import mjx

from mjx_biped import contacts, observation, rewards, termination
from mjx_biped import scenario as scenario_lib
from mjx_biped.clock import build_clock_tables, clock_observation
from mjx_biped.config import Config, EnvConfig
from mjx_biped.robot_model import PARKED_Z, build_model

GRAVITY = 9.81
# a foot counts as grounded above this touch force (N)
CONTACT_FORCE_THRESHOLD = 1.0

METRIC_KEYS = (
    *rewards.LOCOMOTION_TERMS,
    *rewards.DISTANCE_TERMS,
    "distance_to_goal", "min_clearance", "collision", "self_collision", "fall", "success",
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
    collided: jax.Array  # bool, sticky: touched an obstacle this episode
    success: jax.Array  # bool, sticky: reached the goal before any collision or fall
    rng: jax.Array


class BipedEnv:
    """JVRC-1 walking to a destination among obstacles, in MJX."""

    def __init__(self, config: EnvConfig | Config):
        if isinstance(config, Config):
            config = config.env
        self.config = config
        self.mj_model, self.model_info = build_model(config)
        self.mjx_model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mj_model)
        sim, clk, info = config.sim, config.clock, self.model_info
        self.substeps = sim.substeps
        self.clock = build_clock_tables(clk.swing_s, clk.stance_s, clk.shrink, sim.control_dt)
        self._force_clock = jnp.asarray(self.clock.force)
        self._velocity_clock = jnp.asarray(self.clock.velocity)
        ngeom = self.mj_model.ngeom
        self._self_table = jnp.asarray(contacts.pair_table(ngeom, info.self_pairs))
        self._obstacle_table = jnp.asarray(contacts.pair_table(ngeom, info.obstacle_pairs))
        self._by_distance = config.termination.detection == "distance"
        self._geom_radius = jnp.asarray(self.mj_model.geom_size[:, 0], jnp.float32)
        self._geom_half = jnp.asarray(self.mj_model.geom_size[:, 1], jnp.float32)
        self._default_pose = jnp.asarray(info.default_pose, dtype=jnp.float32)
        self._init_qpos = jnp.asarray(info.init_qpos, dtype=jnp.float32)
        self._max_force = info.robot_mass * GRAVITY / 2.0
        self._paper = scenario_lib.paper_scenario(config.scenario) if config.scenario.kind == "paper" else None
        self._obs_size = observation.observation_size(config.obs_mode, info.num_obstacles)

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
    def unwrapped(self) -> BipedEnv:
        return self

    # ------------------------------------------------------------ scenario
    def sample_scenario(self, rng: jax.Array) -> scenario_lib.Scenario:
        """The scenario of a new episode (fixed paper layout or a random one)."""
        cfg = self.config.scenario
        if self._paper is None:
            return scenario_lib.sample_random(rng, cfg)
        sc = jax.tree.map(jnp.asarray, self._paper)
        if cfg.paper_jitter > 0:
            k_o, k_g = jax.random.split(rng)
            sc = scenario_lib.jitter_paper(
                sc, jax.random.uniform(k_o, sc.obstacles_xy.shape), jax.random.uniform(k_g, (2,)), cfg.paper_jitter
            )
        return sc

    def _model_for(self, sc: scenario_lib.Scenario) -> mjx.Model:
        """The MJX model with this scenario's obstacle radii (as C MuJoCo's ``MujocoRunner.place``)."""
        if self.model_info.num_obstacles == 0 or self._by_distance:
            return self.mjx_model  # with distance checks the obstacles take no part in the physics
        g = jnp.asarray(self.model_info.obstacle_geoms)
        size = self.mjx_model.geom_size.at[g, 0].set(sc.obstacle_radius)
        rbound = self.mjx_model.geom_rbound.at[g].set(sc.obstacle_radius + size[g, 1])
        return self.mjx_model.replace(geom_size=size, geom_rbound=rbound)

    # ------------------------------------------------------------ reset
    def reset(self, rng: jax.Array, scenario: scenario_lib.Scenario | None = None) -> EnvState:
        """A new episode: scenario, random clock phase, slightly perturbed half-sitting pose."""
        cfg, info = self.config, self.model_info
        rng, k_sc, k_phase, k_q, k_yaw = jax.random.split(rng, 5)
        sc = self.sample_scenario(k_sc) if scenario is None else jax.tree.map(jnp.asarray, scenario)
        phase = jax.random.randint(k_phase, (), 0, self.clock.period)

        qpos = self._init_qpos
        noise = jax.random.uniform(k_q, (12,), minval=-1.0, maxval=1.0) * cfg.init_joint_noise
        qpos = qpos.at[info.leg_qpos_adr].add(noise)
        yaw = sc.start_yaw + jax.random.uniform(k_yaw, (), minval=-1.0, maxval=1.0) * cfg.init_yaw_noise
        qpos = qpos.at[0:2].set(sc.start_xy)
        qpos = qpos.at[3:7].set(jnp.stack([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        mocap = self._data0.mocap_pos
        if info.num_obstacles:
            mocap = mocap.at[info.obstacle_mocap].set(scenario_lib.mocap_positions(sc, PARKED_Z, jnp))
        mocap = mocap.at[info.goal_mocap, 0:2].set(sc.goal_xy)
        data = self._data0.replace(
            qpos=qpos,
            qvel=jnp.zeros_like(self._data0.qvel),
            ctrl=self._default_pose,
            mocap_pos=mocap,
        )
        obs = self._observe(data, phase, sc)
        zero = jnp.zeros(())
        metrics = {k: zero for k in METRIC_KEYS}
        metrics["distance_to_goal"] = jnp.linalg.norm(qpos[0:2] - sc.goal_xy)
        metrics["min_clearance"] = scenario_lib.clearance(qpos[0:2], sc, jnp)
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
            collided=jnp.zeros((), bool),
            success=jnp.zeros((), bool),
            rng=rng,
        )

    # ------------------------------------------------------------ step
    def physics_step(self, state: EnvState, action: jax.Array) -> mjx.Data:
        """Apply one action for one control step (``substeps`` MJX steps)."""
        sim = self.config.sim
        action = jnp.clip(action, -1.0, 1.0)
        target = sim.target_smoothing * action + (1.0 - sim.target_smoothing) * state.prev_action
        data = state.pipeline_state.replace(ctrl=self._default_pose + sim.action_scale * target)
        model = self._model_for(state.scenario)
        return jax.lax.fori_loop(0, self.substeps, lambda _, d: mjx.step(model, d), data)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        cfg, info = self.config, self.model_info
        rcfg = cfg.reward
        action = jnp.clip(action, -1.0, 1.0)
        data = self.physics_step(state, action)
        sc = state.scenario

        qpos, qvel = data.qpos, data.qvel
        base_xy, base_z = qpos[0:2], qpos[2]
        force = data.sensordata[info.touch_adr]
        foot_pos = data.site_xpos[info.foot_sites]
        grounded = force > CONTACT_FORCE_THRESHOLD
        terms = {
            "foot_force": rewards.foot_force_score(force, self._force_clock[state.phase], self._max_force),
            "foot_velocity": rewards.foot_velocity_score(
                jnp.linalg.norm(self._foot_velocity(data, foot_pos), axis=-1),
                self._velocity_clock[state.phase],
                rcfg.max_foot_speed,
            ),
            "orientation": rewards.orientation_score(qpos[3:7]),
            "height": rewards.height_score(base_z, foot_pos[:, 2], grounded, rcfg.target_height, rcfg.nominal_speed),
            "upper_body": rewards.upper_body_score(data.site_xpos[info.head_site, 0:2], base_xy),
            "action_rate": rewards.action_rate_score(action, state.prev_action),
            "torque": rewards.torque_change_score(data.actuator_force, state.prev_torque),
            "base_acceleration": rewards.base_acceleration_score(data.qacc[0:3]),
        }
        terms.update(
            rewards.distance_terms(base_xy, sc.goal_xy, sc.start_xy, sc.obstacles_xy, sc.obstacle_active, rcfg)
        )
        reward = rewards.total_reward(terms, rcfg)

        self_hit, obstacle_hit = self._touches(data, sc)
        finite = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel))
        distance = jnp.linalg.norm(base_xy - sc.goal_xy)
        out = termination.step_outcome(base_z, finite, self_hit, obstacle_hit, distance, state.collided,
                                       state.success, cfg.termination, cfg.scenario.success_radius)  # fmt: skip
        terminated = out.terminated
        step_count = state.step_count + 1
        truncated = (step_count >= cfg.episode_length) & ~terminated
        reward = reward + rcfg.termination_penalty * terminated.astype(reward.dtype)

        phase = (state.phase + 1) % self.clock.period
        obs = self._observe(data, phase, sc)
        obs = jnp.where(finite & jnp.all(jnp.isfinite(obs)), obs, 0.0)
        reward = jnp.where(jnp.isfinite(reward) & finite, reward, 0.0)

        metrics = {k: jnp.where(finite, v, 0.0) for k, v in terms.items()}
        metrics.update(
            distance_to_goal=jnp.where(finite, distance, 0.0),
            min_clearance=jnp.where(finite, scenario_lib.clearance(base_xy, sc, jnp), 0.0),
            collision=obstacle_hit.astype(jnp.float32),
            self_collision=self_hit.astype(jnp.float32),
            fall=out.fall.astype(jnp.float32),
            success=out.success.astype(jnp.float32),
        )
        info_out = dict(state.info)
        info_out["truncation"] = truncated.astype(jnp.float32)
        return state.replace(
            pipeline_state=data,
            obs=obs,
            reward=reward,
            done=(terminated | truncated).astype(jnp.float32),
            metrics=metrics,
            info=info_out,
            phase=phase,
            step_count=step_count,
            prev_action=action,
            prev_torque=data.actuator_force,
            collided=out.collided,
            success=out.success,
        )

    # ------------------------------------------------------------ helpers
    def _touches(self, data: mjx.Data, sc: scenario_lib.Scenario) -> tuple[jax.Array, jax.Array]:
        """(self-collision, obstacle contact) at the last substep's collision pass."""
        info = self.model_info
        if not self._by_distance:
            c = data._impl.contact
            return contacts.hits_by_contacts(c.geom, c.dist, self._self_table, self._obstacle_table, jnp)
        radius = self._geom_radius
        if info.num_obstacles:
            radius = radius.at[info.obstacle_geoms].set(sc.obstacle_radius)
        # geom poses are those of the last substep's kinematics, the pass its contacts would come from
        return contacts.hits_by_distance(data.geom_xpos, data.geom_xmat, radius, self._geom_half, info.self_pairs,
                                         info.obstacle_pairs, jnp)  # fmt: skip

    def _observe(self, data: mjx.Data, phase: jax.Array, sc: scenario_lib.Scenario) -> jax.Array:
        info = self.model_info
        clock_obs = clock_observation(phase, self.clock.period, jnp)
        obs = observation.build_observation(
            self.config.obs_mode, data.qpos, data.qvel, clock_obs, sc, info.leg_qpos_adr, info.leg_qvel_adr, jnp
        )
        return obs.astype(jnp.float32)

    def _foot_velocity(self, data: mjx.Data, foot_pos: jax.Array) -> jax.Array:
        """World linear velocity of the foot sites from the bodies' com-based velocity."""
        b = self.model_info.foot_bodies
        cvel = data.cvel[b]
        offset = foot_pos - data.subtree_com[self.model_info.pelvis_body]
        return cvel[:, 3:] + jnp.cross(cvel[:, :3], offset)


def make_env(config: Config | EnvConfig | str = "paper") -> BipedEnv:
    """Build the environment for a config (object or name/path of a YAML file)."""
    if isinstance(config, str):
        from mjx_biped.config import load_config

        config = load_config(config)
    return BipedEnv(config)
