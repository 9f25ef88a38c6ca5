"""The real world's departures from the model, written once for MJX (jax.numpy) and C MuJoCo (NumPy).

An episode draws its :class:`Perturbation` (:func:`draw`) from uniforms the backend supplies (jax.random
or a NumPy generator), so both map the same numbers to the same physics:

- model fields (:func:`model_fields`): sliding friction, each body's mass and inertia, the base's centre
  of mass, each leg joint's PD gains, damping and armature, all as factors of the nominal model;
- an action delay of 0-2 control steps (:func:`delayed_action`, a queue of the last actions);
- pushes (:func:`push_step`): an impulse on the base spread over one control step, every few seconds;
- observation noise (:func:`noise_scales`, :func:`noisy`), uniform per value and per step.

All of it is off in a config that asks for none (:class:`~mjx_biped.config.PerturbConfig`), and a
backend then draws nothing, so its episodes are those of a model without this module.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from mjx_biped.observation import CLOCK_SIZE, ROBOT_STATE_SIZE, WAY_SIZE

MAX_DELAY = 2
NUM_JOINTS = 12
# the model fields a perturbation changes (MJX-Warp keeps each per world)
MODEL_FIELDS = ("geom_friction", "body_mass", "body_inertia", "body_ipos", "actuator_gainprm", "actuator_biasprm",
                "dof_damping", "dof_armature")  # fmt: skip


class Perturbation(NamedTuple):
    """One episode's draws (factors of the nominal model) and the running state of its pushes and delay."""

    friction: Any  # () factor of every geom's sliding friction
    mass_scale: Any  # (nbody,) factor of each body's mass and inertia
    com_offset: Any  # (3,) m, added to the base's centre of mass
    kp_scale: Any  # (12,) per leg joint
    kd_scale: Any  # (12,)
    damping_scale: Any  # (12,)
    armature_scale: Any  # (12,)
    delay: Any  # () int32 control steps between the policy's action and the motors
    queue: Any  # (MAX_DELAY + 1, 12) the last actions, newest first
    countdown: Any  # () int32 control steps until the next push


def uniform_shapes(nbody: int) -> dict[str, tuple[int, ...]]:
    """The uniforms in [0, 1) :func:`draw` takes, by name and shape."""
    return {"friction": (), "mass_scale": (nbody,), "com_offset": (3,), "kp_scale": (NUM_JOINTS,),
            "kd_scale": (NUM_JOINTS,), "damping_scale": (NUM_JOINTS,), "armature_scale": (NUM_JOINTS,), "delay": (),
            "countdown": ()}  # fmt: skip


def _between(low_high, u):
    lo, hi = low_high
    return lo + (hi - lo) * u


def interval_steps(u, pcfg, control_dt: float, xp=np):
    """Control steps to the next push: push_interval_s (uniform by ``u``) in steps, at least 1."""
    return xp.maximum(xp.round(_between(pcfg.push_interval_s, u) / control_dt), 1).astype(np.int32)


def draw(u: dict, pcfg, control_dt: float, xp=np) -> Perturbation:
    """An episode's perturbation from uniforms in [0, 1) (:func:`uniform_shapes`) and ``pcfg``
    (:class:`~mjx_biped.config.PerturbConfig`): factor = low + (high - low) u, offset = (2u - 1) * bound,
    delay = the integer of low + (high - low + 1) u; the first push comes after one interval."""
    lo, hi = pcfg.action_delay
    delay = xp.minimum(xp.floor(lo + (hi - lo + 1) * u["delay"]), hi).astype(np.int32)
    return Perturbation(
        friction=_between(pcfg.friction, u["friction"]),
        mass_scale=_between(pcfg.mass_scale, u["mass_scale"]),
        com_offset=(2.0 * u["com_offset"] - 1.0) * pcfg.com_offset,
        kp_scale=_between(pcfg.kp_scale, u["kp_scale"]),
        kd_scale=_between(pcfg.kd_scale, u["kd_scale"]),
        damping_scale=_between(pcfg.damping_scale, u["damping_scale"]),
        armature_scale=_between(pcfg.armature_scale, u["armature_scale"]),
        delay=delay,
        queue=xp.zeros((MAX_DELAY + 1, NUM_JOINTS)),
        countdown=interval_steps(u["countdown"], pcfg, control_dt, xp),
    )


def nominal(nbody: int, xp=np) -> Perturbation:
    """No perturbation: every factor 1, no offset, no delay, no push due."""
    one = xp.ones(NUM_JOINTS)
    return Perturbation(xp.ones(()), xp.ones(nbody), xp.zeros(3), one, one, one, one, xp.zeros((), np.int32),
                        xp.zeros((MAX_DELAY + 1, NUM_JOINTS)), xp.full((), 2**30, np.int32))  # fmt: skip


class ModelIndex(NamedTuple):
    """Where the perturbed quantities sit in the model (static NumPy arrays)."""

    base_onehot: np.ndarray  # (nbody,) 1 at the base (pelvis) body
    leg_dofs: np.ndarray  # (nv, 12) 1 where a dof is the j-th leg joint (the j-th actuator's)


def model_index(model, info) -> ModelIndex:
    onehot = np.zeros(model.nbody)
    onehot[info.pelvis_body] = 1.0
    legs = np.zeros((model.nv, NUM_JOINTS))
    legs[np.asarray(info.leg_qvel_adr), np.arange(NUM_JOINTS)] = 1.0
    return ModelIndex(onehot, legs)


def nominal_fields(model) -> dict[str, np.ndarray]:
    """Copies of the nominal model's :data:`MODEL_FIELDS`."""
    return {k: np.array(getattr(model, k), copy=True) for k in MODEL_FIELDS}


def model_fields(nominal_values: dict, p: Perturbation, index: ModelIndex, xp=np) -> dict[str, Any]:
    """The :data:`MODEL_FIELDS` under ``p``: friction column 0 times ``p.friction``; body mass times its factor
    and inertia times the same; base ``body_ipos`` plus ``p.com_offset``; actuator gain and position bias
    times ``kp_scale``, velocity bias times ``kd_scale``; leg dofs' damping and armature times their factors."""
    n = nominal_values
    nu = n["actuator_gainprm"].shape[0]
    ones = xp.ones((nu, 1))
    gain = xp.concatenate([p.kp_scale[:, None], xp.ones((nu, n["actuator_gainprm"].shape[1] - 1))], axis=1)
    bias = xp.concatenate([ones, p.kp_scale[:, None], p.kd_scale[:, None],
                           xp.ones((nu, n["actuator_biasprm"].shape[1] - 3))], axis=1)  # fmt: skip
    per_dof = lambda s: 1.0 + index.leg_dofs @ (s - 1.0)  # noqa: E731
    return {
        "geom_friction": n["geom_friction"] * xp.stack([p.friction, xp.ones(()), xp.ones(())]),
        "body_mass": n["body_mass"] * p.mass_scale,
        "body_inertia": n["body_inertia"] * p.mass_scale[:, None],
        "body_ipos": n["body_ipos"] + index.base_onehot[:, None] * p.com_offset[None, :],
        "actuator_gainprm": n["actuator_gainprm"] * gain,
        "actuator_biasprm": n["actuator_biasprm"] * bias,
        "dof_damping": n["dof_damping"] * per_dof(p.damping_scale),
        "dof_armature": n["dof_armature"] * per_dof(p.armature_scale),
    }


def delayed_action(p: Perturbation, action, xp=np) -> tuple[Any, Perturbation]:
    """(the action the motors get now, ``p`` with it queued): the one ``p.delay`` control steps old."""
    queue = xp.concatenate([action[None, :], p.queue[:-1]], axis=0)
    return queue[p.delay], p._replace(queue=queue)


def push_direction(u_dir, u_side, yaw, pcfg, xp=np):
    """The push's horizontal angle (rad, world): any (2 pi u_dir), from a side (heading +- 90 deg), or from
    the front or back (heading + 0 or 180 deg); ``u_side`` < 0.5 picks the first of the two."""
    if pcfg.push_direction == "any":
        return 2.0 * math.pi * u_dir
    flip = xp.where(u_side < 0.5, 0.0, math.pi)
    return yaw + (math.pi / 2 if pcfg.push_direction == "side" else 0.0) + flip


def push_step(p: Perturbation, u: Any, yaw, pcfg, control_dt: float, xp=np) -> tuple[Any, Perturbation]:
    """(the force (3,) on the base during this control step, ``p`` counted down). When the countdown is
    at 0 the force is impulse / control_dt (impulse uniform by ``u[0]``, direction by ``u[1]``, ``u[2]``)
    and the next push comes a new interval (``u[3]``) after this one; otherwise it is 0."""
    now = p.countdown <= 0
    force = _between(pcfg.push_impulse, u[0]) / control_dt
    angle = push_direction(u[1], u[2], yaw, pcfg, xp)
    vec = xp.where(now, force, 0.0) * xp.stack([xp.cos(angle), xp.sin(angle), xp.zeros(())])
    # counted from this step: the next push comes interval steps after this one
    countdown = xp.where(now, interval_steps(u[3], pcfg, control_dt, xp), p.countdown) - 1
    countdown = countdown.astype(np.int32)
    return vec, p._replace(countdown=countdown)


def disturb(p: Perturbation, action, yaw, u_push, pcfg, control_dt: float, xp=np) -> tuple[Any, Any, Perturbation]:
    """One control step's disturbances, in order: the action delayed (:func:`delayed_action`), then the push
    (:func:`push_step`, from the 4 uniforms ``u_push``; the backend draws them only when pushes are on).
    Returns (the action the motors get, the force on the base or None without pushes, ``p`` after the step)."""
    push = None
    if pcfg.delay_on:
        action, p = delayed_action(p, action, xp)
    if pcfg.push_on:
        push, p = push_step(p, u_push, yaw, pcfg, control_dt, xp)
    return action, push, p


def noise_scales(mode: str, num_obstacles: int, pcfg) -> np.ndarray:
    """Per observation value, the half-width of its uniform noise (:mod:`mjx_biped.observation`'s layout):
    attitude, angular velocity, joint angles and velocities, no noise on the clock, and noise_positions on
    the task's positions (not on the obstacles' radii and flags, nor on the base's sin / cos yaw, which
    get noise_orientation)."""
    robot = np.r_[np.full(2, pcfg.noise_orientation), np.full(3, pcfg.noise_angular_velocity),
                  np.full(12, pcfg.noise_joint_pos), np.full(12, pcfg.noise_joint_vel)]  # fmt: skip
    pos, yaw = pcfg.noise_positions, pcfg.noise_orientation
    if mode == "paper":
        task = np.r_[np.full(2 * num_obstacles + 2 + 2, pos), yaw, yaw]
    else:  # relative; guided adds the way's direction and length (its positions' noise, as a planner would err)
        way = np.full(WAY_SIZE if mode == "guided" else 0, pos)
        task = np.r_[np.tile([pos, pos, 0.0, 0.0], num_obstacles), np.full(4, pos), way]
    assert robot.size == ROBOT_STATE_SIZE
    return np.r_[robot, np.zeros(CLOCK_SIZE), task].astype(np.float32)


def noisy(obs, scales, u):
    """``obs`` + scales * (2u - 1), ``u`` uniform in [0, 1) per value."""
    return obs + scales * (2.0 * u - 1.0)
