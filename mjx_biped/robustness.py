"""How far a policy holds when the world is not its model: one perturbation at a time, then all at once.

:func:`physics_settings` lists the settings (pushes from a side and from the front or back by impulse,
friction, added mass, gain scale, action delay, observation noise, and the middle settings together),
each a set of ``env.perturb`` values (:class:`~mjx_biped.config.PerturbConfig`); :func:`sweep` runs a
policy's episodes under each in C MuJoCo; :func:`push_survived_half` reads off the push the policy
survives (no fall) in half of its episodes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

PUSH_IMPULSES = (0.0, 5.0, 10.0, 20.0, 30.0, 45.0)  # N s; 62.4 kg: 10 N s is 0.16 m/s of the whole robot
PUSH_INTERVAL_S = (2.0, 3.0)  # a push every 2-3 s: 3-5 in a 10 s episode
FRICTIONS = (0.3, 0.5, 0.8, 1.2)
MASS_SCALES = (0.8, 0.9, 1.1, 1.2)
GAIN_SCALES = (0.7, 0.8, 1.2, 1.3)
DELAYS = (1, 2)
# one noise level: half-widths of the uniform noise per group (navigate_robust.yaml trains at these)
NOISE_UNIT = {"noise_orientation": 0.02, "noise_angular_velocity": 0.1, "noise_joint_pos": 0.01,
              "noise_joint_vel": 0.5, "noise_positions": 0.02}  # fmt: skip
NOISE_LEVELS = (1.0, 2.0, 4.0)
# the middle settings of the robust navigator's target (issue: >= 90 % success under them)
MIDDLE = {"friction": (0.5, 1.2), "mass_scale": (0.9, 1.1), "kp_scale": (0.8, 1.2), "kd_scale": (0.8, 1.2),
          "action_delay": (1, 1), **NOISE_UNIT, "push_impulse": (10.0, 10.0), "push_direction": "side",
          "push_interval_s": PUSH_INTERVAL_S}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Setting:
    group: str  # push side, push front/back, friction, mass, gains, delay, noise, middle, nominal
    value: float  # the x of the group's curve (impulse N s, friction, factor, steps, noise level)
    perturb: dict  # env.perturb values


def physics_settings(impulses: Sequence[float] = PUSH_IMPULSES) -> list[Setting]:
    """Every setting of the sweep, nominal first."""
    out = [Setting("nominal", 0.0, {})]
    for direction, group in (("side", "push side"), ("front_back", "push front/back")):
        out += [Setting(group, j, {"push_impulse": (j, j), "push_direction": direction,
                                   "push_interval_s": PUSH_INTERVAL_S}) for j in impulses if j > 0]  # fmt: skip
    out += [Setting("friction", f, {"friction": (f, f)}) for f in FRICTIONS]
    out += [Setting("mass", m, {"mass_scale": (m, m)}) for m in MASS_SCALES]
    out += [Setting("gains", g, {"kp_scale": (g, g), "kd_scale": (g, g)}) for g in GAIN_SCALES]
    out += [Setting("delay", float(d), {"action_delay": (d, d)}) for d in DELAYS]
    out += [Setting("noise", n, {k: v * n for k, v in NOISE_UNIT.items()}) for n in NOISE_LEVELS]
    out.append(Setting("middle", 1.0, dict(MIDDLE)))
    return out


def perturbed(env_cfg, setting: Setting):
    """``env_cfg`` with the setting's perturbation (and nothing else of the training's, if it had one)."""
    from mjx_biped.config import perturbed_env

    return perturbed_env(env_cfg, list(setting.perturb.items()))


def sweep(env_cfg, policy, scenario, episodes: int, seed: int, log: Callable = print) -> list[dict]:
    """One row per setting: its group, value, and the outcome rates of ``episodes`` C-MuJoCo episodes of
    ``policy`` from ``scenario`` under it (:func:`mjx_biped.rollout.rates`)."""
    from mjx_biped.rollout import MujocoRunner, rates

    rows = []
    for i, s in enumerate(physics_settings()):
        runner = MujocoRunner(perturbed(env_cfg, s), policy)
        rng = np.random.default_rng([seed, 13, i])
        r = rates([runner.episode(scenario, rng) for _ in range(episodes)])
        rows.append({"group": s.group, "value": float(s.value), **r, "survival_rate": 1.0 - r["fall_rate"]})
        log(f"  {s.group} {s.value:g}: success {r['success_rate']:.2f}, fall {r['fall_rate']:.2f}, "
            f"collision {r['collision_rate']:.2f}")  # fmt: skip
    return rows


def push_survived_half(rows: Sequence[dict], group: str) -> float | None:
    """The impulse (N s) at which the share of episodes without a fall crosses 0.5, from the nominal row
    (0 N s) and the group's rows by linear interpolation; None if it never falls below 0.5 (beyond the
    largest push tried), 0.0 if already the nominal row is below."""
    pts = [(0.0, r["survival_rate"]) for r in rows if r["group"] == "nominal"]
    pts += sorted((r["value"], r["survival_rate"]) for r in rows if r["group"] == group)
    for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
        if y0 >= 0.5 > y1:
            return float(x0 + (y0 - 0.5) / (y0 - y1) * (x1 - x0))
    if pts and pts[0][1] < 0.5:
        return 0.0
    return None
