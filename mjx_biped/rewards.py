"""Reward terms (SPEC section 4), one small pure JAX function each.

r = W1 * sum_i w_i term_i (locomotion) + W2 * (sum_j w_j exp(-k_j d_j) + w_p progress) (distance).

Every function is elementwise over leading batch axes, jit/vmap friendly, and
tested against an independent NumPy evaluation in tests/test_rewards.py.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp

from mjx_biped.observation import heading, sideways_velocity

# Locomotion terms that are weighted sums inside W1, in reporting order.
LOCOMOTION_TERMS = (
    "foot_force", "foot_velocity", "orientation", "height", "upper_body",
    "action_rate", "torque", "base_acceleration", "sideways",
)  # fmt: skip
DISTANCE_TERMS = ("goal", "arrival", "obstacles", "start", "progress", "stall", "late", "stop")


def _clock_score(clock: jnp.ndarray, normalized: jnp.ndarray) -> jnp.ndarray:
    """mean over feet (last axis) of tan(pi/4 * clock * normalized)."""
    return jnp.mean(jnp.tan(jnp.pi / 4 * clock * normalized), axis=-1)


def foot_force_score(force: jnp.ndarray, clock: jnp.ndarray, max_force: float) -> jnp.ndarray:
    """mean_feet tan(pi/4 * c_frc * f_norm), f_norm = 2 min(F, F_max) / F_max - 1.

    ``force``: (..., 2) ground contact force magnitude per foot (N);
    ``clock``: (..., 2) force clock in [-1, 1]; ``max_force`` = m g / 2.
    """
    f_norm = 2.0 * jnp.minimum(force, max_force) / max_force - 1.0
    return _clock_score(clock, f_norm)


def foot_velocity_score(speed: jnp.ndarray, clock: jnp.ndarray, max_speed: float = 0.2) -> jnp.ndarray:
    """mean_feet tan(pi/4 * c_vel * v_norm), v_norm = 2 min(|v|, v_max) / v_max - 1."""
    v_norm = 2.0 * jnp.minimum(speed, max_speed) / max_speed - 1.0
    return _clock_score(clock, v_norm)


def orientation_score(quat: jnp.ndarray) -> jnp.ndarray:
    """exp(-10 (1 - <q_ref, q>^2)), q_ref = upright at the base's own heading.

    Only roll and pitch are penalised: the robot must turn to avoid obstacles.
    """
    half = 0.5 * heading(quat, jnp)
    dot = quat[..., 0] * jnp.cos(half) + quat[..., 3] * jnp.sin(half)
    return jnp.exp(-10.0 * (1.0 - dot**2))


def sideways_score(base_vel_xy: jnp.ndarray, quat: jnp.ndarray, scale: float) -> jnp.ndarray:
    """exp(-(v_side / v_s)^2), v_side = the base's horizontal velocity along its own left axis (m/s).

    Pays for walking where the robot faces (not in the paper): every policy trained without it moves
    0.2-0.34 m/s to the left of its heading on the paper layout, the ones that arrive too (RESULTS.md).
    ``base_vel_xy``: (..., 2) world velocity of the free joint; ``quat``: (..., 4) base orientation.
    """
    return jnp.exp(-((sideways_velocity(base_vel_xy, quat, jnp) / scale) ** 2))


def height_score(
    base_z: jnp.ndarray,
    foot_z: jnp.ndarray,
    foot_contact: jnp.ndarray,
    target: float = 0.80,
    speed: float = 0.0,
) -> jnp.ndarray:
    """exp(-40 e^2), e = |h - target| with a dead zone of 0.01 + 0.05 * speed.

    h = base height above the lowest foot in contact (above 0 when none is).
    """
    ground = jnp.where(foot_contact, foot_z, jnp.inf).min(axis=-1)
    ground = jnp.where(jnp.isfinite(ground), ground, 0.0)
    err = jnp.abs(base_z - ground - target)
    err = jnp.where(err < 0.01 + 0.05 * speed, 0.0, err)
    return jnp.exp(-40.0 * err**2)


def upper_body_score(head_xy: jnp.ndarray, pelvis_xy: jnp.ndarray) -> jnp.ndarray:
    """exp(-10 |head_xy - pelvis_xy|^2): keep the head over the pelvis."""
    return jnp.exp(-10.0 * jnp.sum((head_xy - pelvis_xy) ** 2, axis=-1))


def action_rate_score(action: jnp.ndarray, prev_action: jnp.ndarray) -> jnp.ndarray:
    """exp(-5 |a - a_prev|^2): smooth actions."""
    return jnp.exp(-5.0 * jnp.sum((action - prev_action) ** 2, axis=-1))


def torque_change_score(torque: jnp.ndarray, prev_torque: jnp.ndarray) -> jnp.ndarray:
    """exp(-1e-4 |tau - tau_prev|^2): smooth torques between control steps."""
    return jnp.exp(-1e-4 * jnp.sum((torque - prev_torque) ** 2, axis=-1))


def base_acceleration_score(lin_acc: jnp.ndarray) -> jnp.ndarray:
    """exp(-0.01 |a_base|^2) with a_base the pelvis linear acceleration."""
    return jnp.exp(-0.01 * jnp.sum(lin_acc**2, axis=-1))


def distance_score(base_xy: jnp.ndarray, target_xy: jnp.ndarray, k: float) -> jnp.ndarray:
    """exp(-k |p_base_xy - p_target_xy|): the paper's distance reward shape."""
    return jnp.exp(-k * jnp.linalg.norm(base_xy - target_xy, axis=-1))


def distance_terms(
    base_xy: jnp.ndarray,
    goal_xy: jnp.ndarray,
    start_xy: jnp.ndarray,
    obstacles_xy: jnp.ndarray,
    obstacle_active: jnp.ndarray,
    cfg,
    goal_distance: jnp.ndarray | None = None,
) -> dict[str, jnp.ndarray]:
    """Weighted distance terms: goal (+0.95), arrival, each active obstacle (-0.2), start (-0.5).

    ``arrival`` is a second destination term, ``arrival_weight * exp(-arrival_k d)``, sharp where
    the goal term is broad: it pays for getting to the destination and staying there (0 in the paper).
    ``goal_distance``: the d of both destination terms (default |p_base - p_goal|; the env gives a
    :func:`course_distance`). ``obstacles_xy``: (..., N, 2); ``obstacle_active``: (..., N) bool; ``cfg``:
    RewardConfig (or its traced view).
    """
    obs = distance_score(base_xy[..., None, :], obstacles_xy, cfg.obstacle_k)
    d = jnp.linalg.norm(base_xy - goal_xy, axis=-1) if goal_distance is None else goal_distance
    return {
        "goal": cfg.goal_weight * jnp.exp(-cfg.goal_k * d),
        "arrival": cfg.arrival_weight * jnp.exp(-cfg.arrival_k * d),
        "obstacles": cfg.obstacle_weight * jnp.sum(jnp.where(obstacle_active, obs, 0.0), axis=-1),
        "start": cfg.start_weight * distance_score(base_xy, start_xy, cfg.start_k),
    }


def course_distance(straight: jnp.ndarray, along_way: jnp.ndarray, share) -> jnp.ndarray:
    """(1 - s) * |p - p_goal| + s * L_way(p): the distance to the destination the goal, arrival and progress
    terms read, the straight line (s = 0) or the length of the shortest way round the obstacles (s = 1,
    ``way_distance``; :func:`mjx_biped.shortest_path.guide`). Along the way, walking round an obstacle is
    progress too, and standing behind one no nearer the destination than the way round it."""
    return (1.0 - share) * straight + share * along_way


def progress_score(prev_distance: jnp.ndarray, distance: jnp.ndarray, dt: float, max_speed: float) -> jnp.ndarray:
    """clip((d_prev - d) / dt, -v_max, v_max): closing speed on the destination (m/s), ``d`` a
    :func:`course_distance` before and after the step.

    Shaping with the distance as potential: over an episode it sums to about (d_0 - d_T) / dt, so it
    pays for getting closer on every step rather than for where the robot stands (not in the paper).
    The clip keeps a lunge or a fall forward from paying more than walking at ``max_speed``.
    """
    return jnp.clip(progress_paid(prev_distance, distance, dt), -max_speed, max_speed)


def progress_paid(start_distance: jnp.ndarray, distance: jnp.ndarray, dt: float) -> jnp.ndarray:
    """(d_start - d) / dt: what :func:`progress_score` sums to from the start (distance ``d_start``) to ``d``.

    Exact while no step hit the clip (one that did was paid less, so taking this back costs a lunge).
    Taken back when an episode ends early (``progress_forfeit``), it makes the progress term shaping
    with the start's potential at a fall or collision: progress counts only for a robot that stays up.
    """
    return (start_distance - distance) / dt


def stall_score(base_vel_xy: jnp.ndarray, distance: jnp.ndarray, radius: float, min_speed: float) -> jnp.ndarray:
    """1 where the base is slower than ``min_speed`` (m/s) and farther than ``radius`` from the destination, else 0.

    Weighted below 0 (``stall_weight``), a stand anywhere but at the destination costs, so standing before
    obstacles no longer keeps the gait terms' pay for free (Rudin et al. 2022's stall penalty; not in the paper).
    ``base_vel_xy``: (..., 2) horizontal base velocity; ``distance``: (...) to the destination (m).
    """
    slow = jnp.linalg.norm(base_vel_xy, axis=-1) < min_speed
    return jnp.where(slow & (distance > radius), 1.0, 0.0)


def stop_score(base_vel_xy: jnp.ndarray, distance: jnp.ndarray, radius, speed) -> jnp.ndarray:
    """exp(-(|v_xy| / speed)^2) where the base is within ``radius`` of the destination, else 0.

    Weighted above 0 (``stop_weight``), it pays for a slow base at the destination, so that a robot that
    arrives stops there instead of walking on through the circle (the clock keeps it stepping, and the
    arrival term alone left seeds "reached and left", RESULTS.md; not in the paper).
    """
    v = jnp.linalg.norm(base_vel_xy, axis=-1)
    return jnp.where(distance <= radius, jnp.exp(-((v / speed) ** 2)), 0.0)


def late_position_score(time_s: jnp.ndarray, episode_s: float, window_s: float, distance: jnp.ndarray) -> jnp.ndarray:
    """1 / (1 + d^2) in the episode's last ``window_s`` seconds (``time_s > episode_s - window_s``), else 0.

    Pays for where the robot stands when the episode ends, not for how it got there (Rudin et al. 2022's
    task reward), so a route is free to leave the straight line; an episode that ends early never earns it.
    """
    return jnp.where(time_s > episode_s - window_s, 1.0 / (1.0 + distance**2), 0.0)


def total_reward(terms: Mapping[str, jnp.ndarray], cfg) -> jnp.ndarray:
    """W1 * sum_i w_i term_i + W2 * sum of the (already weighted) distance terms."""
    loco = sum(getattr(cfg, name) * terms[name] for name in LOCOMOTION_TERMS)
    dist = sum(terms[name] for name in DISTANCE_TERMS)
    return cfg.w_locomotion * loco + cfg.w_distance * dist
