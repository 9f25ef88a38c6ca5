"""Each reward term against an independent NumPy evaluation of its formula."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from mjx_biped import rewards
from mjx_biped.config import RewardConfig

RNG = np.random.default_rng(42)
N = 256


def close(a, b, tol=1e-5):
    np.testing.assert_allclose(np.asarray(a), b, rtol=tol, atol=tol)


def test_foot_force_score():
    fmax = 62.4 * 9.81 / 2
    force = RNG.uniform(0, 1.5 * fmax, (N, 2))
    clock = RNG.uniform(-1, 1, (N, 2))
    ref = np.mean(np.tan(np.pi / 4 * clock * (2 * np.minimum(force, fmax) / fmax - 1)), axis=-1)
    close(jax.jit(rewards.foot_force_score, static_argnums=2)(force, clock, fmax), ref)


def test_foot_velocity_score():
    speed = RNG.uniform(0, 0.5, (N, 2))
    clock = RNG.uniform(-1, 1, (N, 2))
    ref = np.mean(np.tan(np.pi / 4 * clock * (2 * np.minimum(speed, 0.2) / 0.2 - 1)), axis=-1)
    close(jax.jit(rewards.foot_velocity_score)(speed, clock), ref)


def _random_quats(n):
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_orientation_score():
    q = _random_quats(N)
    ref = []
    for w, x, y, z in q:
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        qref = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
        ref.append(math.exp(-10 * (1 - float(np.dot(qref, [w, x, y, z])) ** 2)))
    close(jax.jit(rewards.orientation_score)(q), np.array(ref))


def test_orientation_ignores_heading_and_penalises_tilt():
    yaw = RNG.uniform(-np.pi, np.pi, N)
    upright = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)
    close(rewards.orientation_score(upright), np.ones(N))
    tilted = np.array([[np.cos(0.2), np.sin(0.2), 0, 0]])
    assert float(rewards.orientation_score(tilted)[0]) < 0.7


def test_height_score():
    base = RNG.uniform(0.5, 1.1, N)
    feet = RNG.uniform(-0.05, 0.2, (N, 2))
    contact = RNG.random((N, 2)) < 0.6
    speed = 0.3
    ref = []
    for b, f, c in zip(base, feet, contact):
        ground = f[c].min() if c.any() else 0.0
        e = abs(b - ground - 0.8)
        if e < 0.01 + 0.05 * speed:
            e = 0.0
        ref.append(math.exp(-40 * e * e))
    close(jax.jit(rewards.height_score, static_argnums=(3, 4))(base, feet, contact, 0.8, speed), np.array(ref))


def test_sideways_score():
    q = _random_quats(N)
    vel = RNG.normal(size=(N, 2)) * 0.4
    ref = []
    for (w, x, y, z), (vx, vy) in zip(q, vel):
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        side = -math.sin(yaw) * vx + math.cos(yaw) * vy
        ref.append(math.exp(-((side / 0.25) ** 2)))
    close(jax.jit(rewards.sideways_score, static_argnums=2)(vel, q, 0.25), np.array(ref))


def test_sideways_pays_for_walking_where_the_base_faces():
    yaw = RNG.uniform(-np.pi, np.pi, N)
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1)
    forward = 0.5 * np.stack([np.cos(yaw), np.sin(yaw)], -1)
    left = 0.25 * np.stack([-np.sin(yaw), np.cos(yaw)], -1)
    close(rewards.sideways_score(forward, quat, 0.25), np.ones(N))
    close(rewards.sideways_score(left, quat, 0.25), np.full(N, math.exp(-1)))
    close(rewards.sideways_score(forward - left, quat, 0.25), np.full(N, math.exp(-1)))  # right is the same


def test_upper_body_score():
    head, pelvis = RNG.normal(size=(N, 2)) * 0.2, RNG.normal(size=(N, 2)) * 0.2
    close(jax.jit(rewards.upper_body_score)(head, pelvis), np.exp(-10 * np.sum((head - pelvis) ** 2, -1)))


def test_smoothing_scores():
    a, b = RNG.uniform(-1, 1, (N, 12)), RNG.uniform(-1, 1, (N, 12))
    close(rewards.action_rate_score(a, b), np.exp(-5 * np.sum((a - b) ** 2, -1)))
    t, u = RNG.normal(size=(N, 12)) * 50, RNG.normal(size=(N, 12)) * 50
    close(rewards.torque_change_score(t, u), np.exp(-1e-4 * np.sum((t - u) ** 2, -1)))
    acc = RNG.normal(size=(N, 3)) * 5
    close(rewards.base_acceleration_score(acc), np.exp(-0.01 * np.sum(acc**2, -1)))


def test_course_distance():
    straight, way, share = RNG.uniform(0, 4, N), RNG.uniform(0, 6, N), RNG.uniform(0, 1, N)
    close(rewards.course_distance(straight, way, share), straight + share * (way - straight))
    close(rewards.course_distance(straight, way, 0.0), straight)
    close(rewards.course_distance(straight, way, 1.0), way)


def test_progress_score():
    prev, base, goal = (RNG.uniform(-1, 4, (N, 2)) for _ in range(3))
    base = prev + RNG.normal(size=(N, 2)) * 0.01  # a control step's worth of motion, some beyond the clip
    dt, vmax = 0.025, 0.5
    closing = np.linalg.norm(prev - goal, axis=-1) - np.linalg.norm(base - goal, axis=-1)
    ref = np.minimum(np.maximum(closing / dt, -vmax), vmax)
    assert (np.abs(closing / dt) > vmax).any() and (np.abs(closing / dt) < vmax).any()
    dist = lambda p: jnp.linalg.norm(p - goal, axis=-1)  # noqa: E731
    score = jax.jit(lambda a, b: rewards.progress_score(dist(a), dist(b), dt, vmax))
    # float32 distances of a few metres differ by ~1e-6 m, and the closing speed divides that by dt
    close(score(prev, base), ref, tol=2e-4)


def test_progress_paid_is_what_progress_score_sums_to():
    start, goal = RNG.uniform(-1, 4, (2, N, 2))
    path = start + np.cumsum(RNG.normal(size=(50, N, 2)) * 0.003, axis=0)  # a random walk of 50 steps
    dt = 0.025
    d = lambda p: np.linalg.norm(p - goal, axis=-1)  # noqa: E731
    ref = (d(start) - d(path[-1])) / dt
    close(jax.jit(rewards.progress_paid, static_argnums=2)(d(start), d(path[-1]), dt), ref, tol=2e-3)
    prev = np.concatenate([start[None], path[:-1]])
    # its steps summed, with a clip (10 m/s) that never binds
    steps = np.asarray(jax.vmap(rewards.progress_score, (0, 0, None, None))(d(prev), d(path), dt, 10.0))
    close(steps.sum(0), ref, tol=2e-3)


def test_stall_score():
    vel = RNG.normal(size=(N, 2)) * 0.15
    dist = RNG.uniform(0, 1, N)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    ref = np.where((speed < 0.1) & (dist > 0.3), 1.0, 0.0)
    assert 0 < ref.sum() < N and ((speed < 0.1) & (dist <= 0.3)).any()  # both sides of both limits drawn
    close(jax.jit(rewards.stall_score, static_argnums=(2, 3))(vel, dist, 0.3, 0.1), ref)


def test_stop_score():
    vel = RNG.normal(size=(N, 2)) * 0.15
    dist = RNG.uniform(0, 1, N)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    ref = np.array([math.exp(-((v / 0.15) ** 2)) if d <= 0.3 else 0.0 for v, d in zip(speed, dist)])
    assert 0 < (ref > 0).sum() < N and (ref > 0.5).any() and ((ref > 0) & (ref < 0.1)).any()
    close(jax.jit(rewards.stop_score)(vel, dist, 0.3, 0.15), ref)


def test_late_position_score():
    time_s = RNG.uniform(0, 10, N)
    dist = RNG.uniform(0, 4, N)
    ref = np.array([1 / (1 + d * d) if t > 10 - 1.5 else 0.0 for t, d in zip(time_s, dist)])
    assert 0 < (ref > 0).sum() < N
    close(jax.jit(rewards.late_position_score, static_argnums=(1, 2))(time_s, 10.0, 1.5, dist), ref)


def test_distance_terms():
    cfg = RewardConfig()
    base = RNG.uniform(-1, 4, (N, 2))
    goal = RNG.uniform(0, 4, (N, 2))
    start = np.zeros((N, 2))
    obs = RNG.uniform(0, 3, (N, 4, 2))
    active = RNG.random((N, 4)) < 0.7
    out = jax.jit(rewards.distance_terms, static_argnums=5)(base, goal, start, obs, active, cfg)
    d = lambda p: np.linalg.norm(base - p, axis=-1)
    close(out["goal"], 0.95 * np.exp(-cfg.goal_k * d(goal)))
    close(out["start"], -0.5 * np.exp(-cfg.start_k * d(start)))
    od = np.linalg.norm(base[:, None] - obs, axis=-1)
    close(out["obstacles"], -0.2 * np.sum(np.where(active, np.exp(-cfg.obstacle_k * od), 0), -1))
    # a distance of their own for the two destination terms (the way round the obstacles): the rest unchanged
    cfg = dataclasses.replace(cfg, arrival_weight=0.5)
    way = d(goal) + RNG.uniform(0, 2, N)
    out = jax.jit(rewards.distance_terms, static_argnums=5)(base, goal, start, obs, active, cfg, way)
    close(out["goal"], 0.95 * np.exp(-cfg.goal_k * way))
    close(out["arrival"], 0.5 * np.exp(-cfg.arrival_k * way))
    close(out["start"], -0.5 * np.exp(-cfg.start_k * d(start)))


def test_total_reward_weights():
    """Every term by name with its own distinct weight, written out here (not from the module's term list):
    a dropped, renamed or mis-weighted term changes the sum."""
    weights = {"foot_force": 0.11, "foot_velocity": 0.13, "orientation": 0.17, "height": 0.19, "upper_body": 0.23,
               "action_rate": 0.29, "torque": 0.31, "base_acceleration": 0.37, "sideways": 0.41}  # fmt: skip
    cfg = RewardConfig(w_locomotion=2.0, w_distance=0.5, **weights)
    names = [*weights, "goal", "arrival", "obstacles", "start", "progress", "stall", "late", "stop"]
    assert sorted(names) == sorted(rewards.LOCOMOTION_TERMS + rewards.DISTANCE_TERMS)
    terms = {k: RNG.uniform(-1, 1, N) for k in names}
    expect = 2.0 * sum(w * terms[k] for k, w in weights.items())
    dist = ("goal", "arrival", "obstacles", "start", "progress", "stall", "late", "stop")
    expect += 0.5 * sum(terms[k] for k in dist)
    close(rewards.total_reward(terms, cfg), expect)


def test_env_step_reward_terms_recomputed_from_the_mjx_state(env, jit_reset, jit_step):
    """Each term of one env.step from its MJX state, by NumPy and C MuJoCo's own functions: which clock
    column goes with which foot, the feet's velocity, grounding, the distance terms, the weighted sum."""
    import jax.numpy as jnp
    import mujoco
    from mujoco import mjx

    cfg, info = env.config, env.model_info
    s = jit_reset(jax.random.PRNGKey(5))
    for k in range(6):  # a few steps in, so both feet carry weight and move
        s = jit_step(s, jax.random.uniform(jax.random.PRNGKey(k), (12,), minval=-0.3, maxval=0.3))
    action = jax.random.uniform(jax.random.PRNGKey(9), (12,), minval=-0.5, maxval=0.5)
    # the stall and late terms on (off in the paper config), through the traced task values: a stall speed
    # no step reaches and a window over the whole episode make both non-zero here
    extra = {
        "stall_weight": -0.3,
        "stall_speed": 50.0,
        "late_weight": 2.0,
        "late_window_s": 20.0,
        "stop_weight": 0.7,
        "stop_speed": 0.2,
        "stop_radius": 50.0,
    }
    s = s.replace(task=dict(s.task, reward=dict(s.task["reward"], **{k: jnp.float32(v) for k, v in extra.items()})))
    out = jit_step(s, action)
    m = env.mj_model
    d = mjx.get_data(m, out.pipeline_state)  # the step's MJX state as a C MjData
    rc = dataclasses.replace(cfg.reward, **extra)
    phase = int(s.phase)  # the clock value the step was rewarded with
    force = [d.sensordata[m.sensor_adr[m.sensor(n).id]] for n in ("rf_touch", "lf_touch")]
    fmax = info.robot_mass * 9.81 / 2
    c_frc, c_vel = env.clock.force[phase], env.clock.velocity[phase]  # columns: right foot, left foot
    want = {}
    want["foot_force"] = np.mean(
        [np.tan(np.pi / 4 * c_frc[i] * (2 * min(force[i], fmax) / fmax - 1)) for i in range(2)]
    )
    speeds = []
    for name in ("rf_force", "lf_force"):
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, m.site(name).id, vel, 0)  # [angular, linear]
        speeds.append(np.linalg.norm(vel[3:]))
    want["foot_velocity"] = np.mean(
        [np.tan(np.pi / 4 * c_vel[i] * (2 * min(speeds[i], 0.2) / 0.2 - 1)) for i in range(2)]
    )
    w, x, y, z = d.qpos[3:7]
    tilt = 1 - (w * w + z * z)  # 1 - <q, q_upright at the same heading>^2 for a unit quaternion
    want["orientation"] = np.exp(-10 * tilt)
    grounded = [f > 1.0 for f in force]
    feet_z = [d.site_xpos[m.site(n).id][2] for n in ("rf_force", "lf_force")]
    ground = min([zf for zf, g in zip(feet_z, grounded) if g], default=0.0)
    e = abs(d.qpos[2] - ground - rc.target_height)
    e = 0.0 if e < 0.01 + 0.05 * rc.nominal_speed else e
    want["height"] = np.exp(-40 * e * e)
    head = d.site_xpos[m.site("head").id][:2]
    want["upper_body"] = np.exp(-10 * np.sum((head - d.qpos[:2]) ** 2))
    sc = jax.tree.map(np.asarray, out.scenario)
    base = d.qpos[:2]
    want["goal"] = rc.goal_weight * np.exp(-rc.goal_k * np.linalg.norm(base - sc.goal_xy))
    want["arrival"] = rc.arrival_weight * np.exp(-rc.arrival_k * np.linalg.norm(base - sc.goal_xy))
    want["obstacles"] = rc.obstacle_weight * sum(np.exp(-rc.obstacle_k * np.linalg.norm(base - o))
                                                 for o, a in zip(sc.obstacles_xy, sc.obstacle_active) if a)  # fmt: skip
    want["start"] = rc.start_weight * np.exp(-rc.start_k * np.linalg.norm(base - sc.start_xy))
    before = mjx.get_data(m, s.pipeline_state).qpos[:2]  # the base before the step
    closing = (np.linalg.norm(before - sc.goal_xy) - np.linalg.norm(base - sc.goal_xy)) / cfg.sim.control_dt
    want["progress"] = rc.progress_weight * min(max(closing, -rc.progress_max_speed), rc.progress_max_speed)
    to_goal = np.linalg.norm(base - sc.goal_xy)
    assert to_goal > cfg.scenario.success_radius  # so the stall term is on
    want["stall"] = rc.stall_weight
    want["late"] = rc.late_weight / (1 + to_goal**2)
    base_speed = np.linalg.norm(d.qvel[:2])
    want["stop"] = rc.stop_weight * np.exp(-((base_speed / rc.stop_speed) ** 2))
    assert want["stop"] > 1e-3  # the stop term was not trivially 0
    for k, v in want.items():
        np.testing.assert_allclose(float(out.metrics[k]), v, rtol=2e-3, atol=2e-4, err_msg=k)
    assert max(force) > 1.0 and max(speeds) > 1e-3  # the terms were not trivially 0
    loco = sum(getattr(rc, k) * want[k] for k in ("foot_force", "foot_velocity", "orientation", "height", "upper_body"))
    dist = sum(want[k] for k in ("goal", "arrival", "obstacles", "start", "progress", "stall", "late", "stop"))
    total = rc.w_locomotion * loco + rc.w_distance * dist
    np.testing.assert_allclose(float(out.reward), total, rtol=2e-3, atol=2e-4)
    assert jnp.isfinite(out.reward)
