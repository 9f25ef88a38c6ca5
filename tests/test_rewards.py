"""Each reward term against an independent NumPy evaluation of its formula."""

import math

import jax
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


def test_total_reward_weights():
    cfg = RewardConfig(w_locomotion=2.0, w_distance=0.5, action_rate=0.1)
    terms = {k: RNG.uniform(-1, 1, N) for k in rewards.LOCOMOTION_TERMS + rewards.DISTANCE_TERMS}
    loco = sum(getattr(cfg, k) * terms[k] for k in rewards.LOCOMOTION_TERMS)
    dist = sum(terms[k] for k in rewards.DISTANCE_TERMS)
    close(rewards.total_reward(terms, cfg), 2.0 * loco + 0.5 * dist)
