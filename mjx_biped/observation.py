"""Policy observation (SPEC section 3), written once for NumPy and jax.numpy.

Layout (paper mode, N obstacles):
    [0:2]    base roll, pitch
    [2:5]    base angular velocity (body frame)
    [5:17]   12 leg joint positions
    [17:29]  12 leg joint velocities
    [29:31]  clock sin, cos
    then     N x (obstacle x, y), destination (x, y), and the base pose
             (x, y, sin yaw, cos yaw), all in the world frame
Relative mode replaces the task part by, in the base heading frame,
N x (dx, dy, radius, active), destination (dx, dy) and start (dx, dy).
Guided mode is relative mode and then the shortest way round the obstacles
(:mod:`mjx_biped.shortest_path`, planned at the episode's start): its first
leg's unit direction in the heading frame and its length (m), times
``way_input`` (0: the same layout, the way left out). With ``way_carrot``
L > 0 the destination it shows is the planner's point L m along that way
(the destination itself within L of it): the policy walks to a place in
sight round the obstacles, the planner chooses the way.

The base pose in paper mode is our addition: the paper lists only the
obstacle and destination coordinates, which are constants on a fixed layout,
so without the robot's own pose a memoryless policy cannot close the loop on
where it is (an 87 M-step run without it walked but never reached the goal;
benchmarks/RESULTS.md).
"""

from __future__ import annotations

import numpy as np

from mjx_biped import shortest_path

ROBOT_STATE_SIZE = 29
CLOCK_SIZE = 2
WAY_SIZE = 3  # guided mode: the way's direction (dx, dy) and length
OBS_MODES = ("paper", "relative", "guided")


def observation_size(mode: str, num_obstacles: int) -> int:
    if mode == "paper":
        task = 2 * num_obstacles + 2 + 4
    elif mode in ("relative", "guided"):
        task = 4 * num_obstacles + 4 + (WAY_SIZE if mode == "guided" else 0)
    else:
        raise ValueError(f"unknown observation mode {mode!r} (known: {OBS_MODES})")
    return ROBOT_STATE_SIZE + CLOCK_SIZE + task


def roll_pitch(quat, xp=np):
    """Roll and pitch of a (w, x, y, z) quaternion."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = xp.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = xp.arcsin(xp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return xp.stack([roll, pitch], axis=-1)


def heading(quat, xp=np):
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return xp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def to_heading_frame(vec_xy, yaw, xp=np):
    """Rotate world x-y vectors (..., 2) into the frame of heading ``yaw``."""
    c, s = xp.cos(yaw), xp.sin(yaw)
    x, y = vec_xy[..., 0], vec_xy[..., 1]
    return xp.stack([c * x + s * y, -s * x + c * y], axis=-1)


def sideways_velocity(vel_xy, quat, xp=np):
    """World x-y velocities (..., 2) along the left axis of heading ``heading(quat)`` (m/s, + left)."""
    return to_heading_frame(vel_xy, heading(quat, xp), xp)[..., 1]


def robot_state(qpos, qvel, leg_qpos_adr, leg_qvel_adr, xp=np):
    """29 values: roll, pitch, base angular velocity, joint positions, joint velocities."""
    return xp.concatenate(
        [
            roll_pitch(qpos[3:7], xp),
            qvel[3:6],
            qpos[leg_qpos_adr],
            qvel[leg_qvel_adr],
        ]
    )


def task_observation(mode: str, scenario, base_xy, base_yaw, xp=np, plan=None, way_input=1.0, way_carrot=0.0):
    """Obstacle and destination references in world (paper) or heading (relative, guided) frame; guided mode
    reads the episode's ``plan`` (:func:`mjx_biped.shortest_path.plan`), see :func:`guided_task`."""
    active = scenario.obstacle_active
    if mode == "paper":
        obs = xp.where(active[:, None], scenario.obstacles_xy, 0.0)
        pose = xp.stack([base_xy[0], base_xy[1], xp.sin(base_yaw), xp.cos(base_yaw)])
        return xp.concatenate([obs.reshape(-1), scenario.goal_xy, pose])
    if mode == "guided":
        return guided_task(scenario, base_xy, base_yaw, plan, way_input, way_carrot, xp)
    if mode != "relative":
        raise ValueError(f"unknown observation mode {mode!r} (known: {OBS_MODES})")
    rel = to_heading_frame(scenario.obstacles_xy - base_xy, base_yaw, xp)
    per = xp.concatenate(
        [rel, scenario.obstacle_radius[:, None], xp.ones_like(scenario.obstacle_radius)[:, None]], axis=-1
    )
    per = xp.where(active[:, None], per, 0.0)
    goal = to_heading_frame(scenario.goal_xy - base_xy, base_yaw, xp)
    start = to_heading_frame(scenario.start_xy - base_xy, base_yaw, xp)
    return xp.concatenate([per.reshape(-1), goal, start])


def guided_task(scenario, base_xy, base_yaw, plan, way_input=1.0, way_carrot=0.0, xp=np):
    """Guided mode's task values: relative mode's, with the destination shown as the planner's point ``way_carrot``
    m along the shortest way (:func:`mjx_biped.shortest_path.carrot`; 0: the destination itself), then the way's
    first leg (unit, heading frame) and its length from the episode's ``plan`` (the straight line where it gives
    none), times ``way_input``."""
    if plan is None:
        raise ValueError("obs_mode 'guided' needs the episode's plan of the shortest way (shortest_path.plan)")
    length, direction = shortest_path.guide(base_xy, scenario, plan, xp=xp)
    point = shortest_path.carrot(base_xy, scenario.goal_xy, length, direction, way_carrot, xp)
    shown = scenario._replace(goal_xy=point)
    way = xp.concatenate([to_heading_frame(direction, base_yaw, xp), length[None]]) * way_input
    return xp.concatenate([task_observation("relative", shown, base_xy, base_yaw, xp), way])


def build_observation(mode, qpos, qvel, clock_obs, scenario, leg_qpos_adr, leg_qvel_adr, xp=np, plan=None,
                      way_input=1.0, way_carrot=0.0):  # fmt: skip
    """The full policy observation vector (``plan``, ``way_input``, ``way_carrot``: guided mode's, see
    :func:`guided_task`)."""
    base_xy = qpos[0:2]
    yaw = heading(qpos[3:7], xp)
    return xp.concatenate(
        [
            robot_state(qpos, qvel, leg_qpos_adr, leg_qvel_adr, xp),
            clock_obs,
            task_observation(mode, scenario, base_xy, yaw, xp, plan, way_input, way_carrot),
        ]
    )
