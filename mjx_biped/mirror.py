"""Left-right mirror symmetry of the robot and the task, written once for NumPy and jax.numpy.

JVRC-1 is mirror-symmetric about its sagittal (x-z) plane: both legs have the same joint axes and
mirrored ranges, and the clock's left swing is its right swing half a period later. Reflecting
the world in the x-z plane (y -> -y) therefore maps every episode to another valid episode:

- a leg joint angle goes to the same joint of the other leg, negated for the roll and yaw axes
  (hip roll, hip yaw, ankle roll: axes x and z, whose rotation a y-reflection reverses);
- base roll, roll rate and yaw rate change sign, pitch and pitch rate do not;
- every lateral coordinate (obstacles, destination, start, base y) changes sign, and so does yaw;
- the clock moves by half a period, which negates its (sin, cos).

Observations and actions are mirrored by a signed permutation ``x[..., perm] * sign``: each map
is an involution, and it commutes with tanh (odd), so the mirrored mean action of a tanh policy
is the tanh of its mirrored pre-tanh mean. :func:`mirror_state` mirrors a whole MJX env state (for
the equivariance test and for anything that needs the mirrored episode).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjx_biped import shortest_path
from mjx_biped.observation import CLOCK_SIZE, ROBOT_STATE_SIZE, observation_size

# per leg, in the action order hip P, R, Y, knee, ankle R, P: a y-reflection negates roll and yaw angles
LEG_SIGN = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
NUM_JOINTS = 12


@dataclasses.dataclass(frozen=True)
class SignedPermutation:
    """``y = x[..., perm] * sign``; an involution when ``perm`` is one and signs agree along it."""

    perm: np.ndarray
    sign: np.ndarray

    def __call__(self, x, xp=np):
        return x[..., self.perm] * xp.asarray(self.sign, dtype=x.dtype)

    def matrix(self) -> np.ndarray:
        """The map as a matrix M (y = x @ M.T), for tests and linear algebra."""
        n = len(self.perm)
        m = np.zeros((n, n))
        m[np.arange(n), self.perm] = self.sign
        return m


def _joints() -> SignedPermutation:
    """12 leg values (angles, rates, actions, torques): legs swapped, roll and yaw negated."""
    perm = np.concatenate([np.arange(6, 12), np.arange(0, 6)])
    return SignedPermutation(perm, np.tile(LEG_SIGN, 2))


JOINTS = _joints()


def _concat(parts: list[SignedPermutation]) -> SignedPermutation:
    perms, signs, offset = [], [], 0
    for p in parts:
        perms.append(p.perm + offset)
        signs.append(p.sign)
        offset += len(p.perm)
    return SignedPermutation(np.concatenate(perms), np.concatenate(signs))


def _signs(*s: float) -> SignedPermutation:
    return SignedPermutation(np.arange(len(s)), np.asarray(s, dtype=np.float64))


def observation_map(mode: str, num_obstacles: int) -> SignedPermutation:
    """The mirror of an observation of :mod:`mjx_biped.observation`'s layout for ``mode``."""
    parts = [
        _signs(-1.0, 1.0),  # roll, pitch
        _signs(-1.0, 1.0, -1.0),  # body angular velocity: x and z rates reverse
        JOINTS,  # joint positions
        JOINTS,  # joint velocities
        _signs(-1.0, -1.0),  # clock half a period on: (sin, cos) -> (-sin, -cos)
    ]
    if mode == "paper":  # world frame: obstacle (x, y)..., destination (x, y), base (x, y, sin yaw, cos yaw)
        parts += [_signs(1.0, -1.0)] * num_obstacles + [_signs(1.0, -1.0), _signs(1.0, -1.0, -1.0, 1.0)]
    else:  # heading frame: obstacle (dx, dy, radius, active)..., destination (dx, dy), start (dx, dy)
        parts += [_signs(1.0, -1.0, 1.0, 1.0)] * num_obstacles + [_signs(1.0, -1.0)] * 2
    if mode == "guided":  # and the way: direction (dx, dy), length
        parts += [_signs(1.0, -1.0, 1.0)]
    m = _concat(parts)
    assert len(m.perm) == observation_size(mode, num_obstacles)
    assert m.perm[ROBOT_STATE_SIZE : ROBOT_STATE_SIZE + CLOCK_SIZE].tolist() == [29, 30]
    return m


def action_map() -> SignedPermutation:
    """The mirror of a 12-joint action (offsets from the half-sitting pose, which is symmetric)."""
    return JOINTS


def policy_output_map(action_size: int = NUM_JOINTS) -> SignedPermutation:
    """The mirror of a tanh-Gaussian's parameters (loc, scale): loc like an action, scale swapped, unsigned."""
    loc = action_map()
    return SignedPermutation(
        np.concatenate([loc.perm, loc.perm + action_size]), np.concatenate([loc.sign, np.abs(loc.sign)])
    )


def mirror_phase(phase, period: int):
    """The clock phase of the mirrored gait: half a period on (the period is even, SPEC: 88)."""
    return (phase + period // 2) % period


def asymmetry(policy, obs, obs_map: SignedPermutation, xp=np, action=None):
    """mean |pi(mirror(o)) - mirror(pi(o))| over a batch of observations (action units, [-1, 1] each);
    ``action``: pi(o) where the caller has it already."""
    action = policy(obs) if action is None else action
    return xp.mean(xp.abs(policy(obs_map(obs, xp)) - action_map()(action, xp)))


def mirror_scenario(sc, xp=np):
    """A :class:`mjx_biped.scenario.Scenario` reflected in the x-z plane (same slots, same radii)."""
    flip = xp.asarray([1.0, -1.0], dtype=sc.goal_xy.dtype)
    return sc._replace(obstacles_xy=sc.obstacles_xy * flip, goal_xy=sc.goal_xy * flip, start_xy=sc.start_xy * flip,
                       start_yaw=-sc.start_yaw)  # fmt: skip


def coordinate_maps(info) -> tuple[SignedPermutation, SignedPermutation]:
    """Mirrors of ``qpos`` and ``qvel`` (free base, then the leg joints at ``info``'s addresses).

    ``info``: :class:`mjx_biped.robot_model.ModelInfo`. The free joint's linear velocity is in the
    world frame (y reverses) and its angular velocity in the body frame (x and z rates reverse).
    """
    nq, nv = len(info.init_qpos), 6 + NUM_JOINTS
    q_perm, q_sign = np.arange(nq), np.ones(nq)
    q_sign[[1, 4, 6]] = -1.0  # base y, quaternion x and z
    v_perm, v_sign = np.arange(nv), np.ones(nv)
    v_sign[[1, 3, 5]] = -1.0  # base vy, roll rate, yaw rate
    for perm, sign, adr in ((q_perm, q_sign, info.leg_qpos_adr), (v_perm, v_sign, info.leg_qvel_adr)):
        perm[adr] = adr[JOINTS.perm]
        sign[adr] = JOINTS.sign
    return SignedPermutation(q_perm, q_sign), SignedPermutation(v_perm, v_sign)


def mirror_state(env, state):
    """The mirror of a :class:`mjx_biped.env.EnvState`: the same episode in the reflected world.

    Mirrors what ``env.step`` reads (positions, velocities, solver warm start, targets, obstacle and
    destination markers, the clock, previous action and torque, the scenario) and recomputes the
    observation; flags, counters, task values and the key are shared.
    """
    import jax.numpy as jnp

    qmap, vmap = coordinate_maps(env.model_info)
    d = state.pipeline_state
    flip = jnp.asarray([1.0, -1.0, 1.0], dtype=d.mocap_pos.dtype)
    data = d.replace(
        qpos=qmap(d.qpos, jnp), qvel=vmap(d.qvel, jnp), qacc_warmstart=vmap(d.qacc_warmstart, jnp),
        ctrl=JOINTS(d.ctrl, jnp), mocap_pos=d.mocap_pos * flip,
    )  # fmt: skip
    sc = mirror_scenario(state.scenario, jnp)
    phase = mirror_phase(state.phase, env.clock.period).astype(state.phase.dtype)
    way = None if state.way is None else shortest_path.plan(sc, xp=jnp)  # the reflected layout's own way
    return state.replace(
        pipeline_state=data, obs=env.observe(data, phase, sc, way, state.task), phase=phase, scenario=sc, way=way,
        prev_action=JOINTS(state.prev_action, jnp), prev_torque=JOINTS(state.prev_torque, jnp),
    )  # fmt: skip
