"""When an episode ends and whether it succeeded (SPEC section 6).

One definition for the MJX env (jax arrays, inside jit) and the plain-MuJoCo
rollout (NumPy bools), so training, evaluation and the MJX-vs-C comparison
count the same events. Only elementwise operators are used, so the same code
runs on ``np.bool_`` scalars, NumPy arrays and jax arrays.
"""

from __future__ import annotations

from typing import Any, NamedTuple


class Outcome(NamedTuple):
    fall: Any  # base height out of [min_height, max_height] or a non-finite state
    collided: Any  # sticky: an obstacle was touched at this or an earlier step
    reached: Any  # the base is within success_radius of the destination now
    success: Any  # sticky: reached before any obstacle contact, and not while falling or self-colliding
    terminated: Any  # the episode ends now (the time limit is the caller's)


def step_outcome(
    base_z, finite, self_hit, obstacle_hit, distance, collided, success, tcfg, success_radius: float
) -> Outcome:
    """Outcome after one control step.

    ``collided`` and ``success`` are the sticky flags of the previous step;
    ``tcfg`` is a :class:`~mjx_biped.config.TerminationConfig`. Falls and
    non-finite states always end the episode; self-collision, obstacle
    contact and reaching the goal end it when the config says so.
    """
    fall = (base_z < tcfg.min_height) | (base_z > tcfg.max_height) | ~finite
    collided = collided | obstacle_hit
    reached = distance < success_radius
    success = success | (reached & ~collided & ~fall & ~self_hit)
    terminated = fall
    if tcfg.self_collision:
        terminated = terminated | self_hit
    if tcfg.obstacle_contact:
        terminated = terminated | obstacle_hit
    if tcfg.on_success:
        terminated = terminated | reached
    return Outcome(fall, collided, reached, success, terminated)
