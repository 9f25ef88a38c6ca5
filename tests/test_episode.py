"""The episode's rules, written once: case by case against a plain-Python statement of them, in NumPy
and jitted JAX; statistics and their summary."""

import itertools

import numpy as np
import pytest

from mjx_biped import episode
from mjx_biped.config import EnvConfig, ScenarioConfig, TerminationConfig

R = 0.3  # success radius
T = 10  # episode length


def _cfg(**term):
    return EnvConfig(episode_length=T, scenario=ScenarioConfig(success_radius=R), termination=TerminationConfig(**term))


def _expected(collided, reached, left, z, finite, self_hit, obstacle_hit, distance, step, tcfg):
    """The rules in words: what one step does to the flags, whether the episode ends, and how."""
    fall = (not finite) or z < tcfg.min_height or z > tcfg.max_height
    if not finite:
        cause = "diverged"
    elif z < tcfg.min_height:
        cause = "base low"
    elif z > tcfg.max_height:
        cause = "base high"
    elif tcfg.self_collision and self_hit:
        cause = "legs crossing"
    else:
        cause = None
    touched = collided or obstacle_hit
    inside = distance < R
    now_reached = reached or inside
    now_left = left or (reached and not inside)
    failed = fall or (tcfg.self_collision and self_hit)
    ends_early = failed or (tcfg.obstacle_contact and obstacle_hit)
    time_up = step >= T and not ends_early
    if not (ends_early or time_up):
        outcome = episode.RUNNING
    elif touched:
        outcome = episode.COLLISION
    elif failed:
        outcome = episode.FALL
    elif now_reached and not now_left:
        outcome = episode.SUCCESS
    else:
        outcome = episode.TIMEOUT
    return touched, now_reached, now_left, fall, ends_early, time_up, outcome, cause


CASES = list(itertools.product([False, True], [False, True], [False, True], [0.3, 0.8, 1.6], [True, False],
                               [False, True], [False, True], [0.1, 1.0], [3, T]))  # fmt: skip
TERMS = [{}, {"self_collision": False, "obstacle_contact": False, "detection": "contacts"}]


@pytest.mark.parametrize("term", TERMS, ids=["default", "touches-do-not-end"])
def test_rules_case_by_case(term):
    cfg = _cfg(**term)
    for c in CASES:
        collided, reached, left, z, finite, self_hit, obstacle_hit, distance, step = c
        if left and not reached:
            continue  # not a state an episode can be in
        flags = episode.Flags(np.bool_(collided), np.bool_(reached), np.bool_(left), np.int32(2 if reached else -1))
        r = episode.step_rules(flags, step, z, np.bool_(finite), np.bool_(self_hit), np.bool_(obstacle_hit),
                               distance, cfg)  # fmt: skip
        got = (bool(r.flags.collided), bool(r.flags.reached), bool(r.flags.left), bool(r.fall), bool(r.terminated),
               bool(r.truncated), int(r.outcome),
               episode.FALL_CAUSES[int(r.fall_cause)] if int(r.fall_cause) != episode.NO_FALL else None)  # fmt: skip
        assert got == _expected(*c, cfg.termination), c
        assert bool(r.done) == (got[4] or got[5])
        # first arrival is stamped with its step, later ones keep it
        want_step = (2 if reached else step) if (reached or distance < R) else -1
        assert int(r.flags.reach_step) == want_step, c


def test_walking_past_the_destination_is_not_a_success():
    cfg = _cfg()
    flags = episode.initial_flags()
    path = [1.0, 0.5, 0.2, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2]  # arrives at step 3, walks on
    for step, d in enumerate(path, 1):
        r = episode.step_rules(flags, step, 0.8, True, False, False, d, cfg)
        flags = r.flags
    assert r.done and int(r.outcome) == episode.TIMEOUT and bool(flags.reached) and int(flags.reach_step) == 3
    stay = [1.0, 0.5, 0.2, 0.1, 0.05, 0.1, 0.2, 0.1, 0.0, 0.1]
    flags = episode.initial_flags()
    for step, d in enumerate(stay, 1):
        r = episode.step_rules(flags, step, 0.8, True, False, False, d, cfg)
        flags = r.flags
    assert int(r.outcome) == episode.SUCCESS


def test_jax_agrees_with_numpy_batched_and_jitted():
    import jax
    import jax.numpy as jnp

    cfg = _cfg()
    cols = [np.asarray(c) for c in zip(*[c for c in CASES if not (c[2] and not c[1])])]
    flags = episode.Flags(cols[0], cols[1], cols[2], np.where(cols[1], 2, -1).astype(np.int32))
    args = (cols[8], cols[3], cols[4], cols[5], cols[6], cols[7])
    want = episode.step_rules(flags, *args, cfg)
    fn = jax.jit(jax.vmap(lambda f, *a: episode.step_rules(f, *a, cfg, jnp)))
    got = fn(jax.tree.map(jnp.asarray, flags), *(jnp.asarray(a) for a in args))
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))


def test_control_target_is_the_smoothed_scaled_action():
    from mjx_biped.config import SimConfig

    sim = SimConfig(action_scale=0.5, target_smoothing=0.5)
    pose = np.linspace(-1, 1, 12)
    a, prev = np.full(12, 3.0), np.full(12, -0.2)  # the action is clipped to 1 first
    np.testing.assert_allclose(episode.control_target(a, prev, pose, sim), pose + 0.5 * (0.5 * 1.0 + 0.5 * -0.2))


def test_statistics_and_summary():
    cfg, dt = _cfg(), 0.025
    st = episode.new_stats(np.float32(3.0), np.float32(1.0))
    flags = episode.initial_flags()
    for step, (d, c) in enumerate([(2.0, 0.5), (0.2, 0.3), (0.1, 0.8)], 1):
        r = episode.step_rules(flags, step, 0.8, True, False, False, d, _cfg())
        flags = r.flags
        st = episode.update_stats(st, r.outcome, r.fall_cause, flags, 1.5, d, c, dt)
    np.testing.assert_allclose([st["return"], st["length"], st["min_clearance"]], [4.5, 3.0, 0.3], rtol=1e-6)
    assert bool(st["reached"]) and float(st["time_to_reach_s"]) == pytest.approx(2 * dt)
    assert int(st["outcome"]) == episode.RUNNING and int(st["fall_cause"]) == episode.NO_FALL  # 3 of T: not over
    with pytest.raises(ValueError, match="not ended"):
        episode.summarize({k: np.asarray([v]) for k, v in st.items()})
    runs = {"outcome": np.array([0, 0, 1, 3]), "fall_cause": np.array([-1, -1, 0, -1]),  # a fall and a touch
            "reached": np.array([True, True, False, True]),
            "time_to_reach_s": np.array([2.0, 4.0, np.nan, 1.0]), "length": np.array([10, 10, 4, 10]),
            "final_distance": np.array([0.1, 0.2, 2.0, 1.0]),
            "min_clearance": np.array([1.0, 1.0, 0.0, 1.0])}  # fmt: skip
    s = episode.summarize(runs)
    assert (s["success_rate"], s["collision_rate"], s["fall_rate"], s["timeout_rate"]) == (0.5, 0.25, 0.0, 0.25)
    assert s["reached_rate"] == 0.75 and s["mean_time_to_reach_s"] == pytest.approx(7 / 3)
    assert s["fall_causes"] == dict.fromkeys(episode.FALL_CAUSES, 0.0)  # the collision's fall is not a fall
    assert "mean_return" not in s and cfg.episode_length == T
    line = episode.outcome_line(s)
    assert line.startswith("success 0.50 | collision 0.25 | fall 0.00 | timeout 0.25 | reached 0.75")
    runs["outcome"] = np.array([2, 2, 2, 3])
    runs["fall_cause"] = np.array([0, 3, 0, -1])
    s = episode.summarize(runs)
    assert s["fall_causes"] == {"base low": 0.5, "base high": 0.0, "diverged": 0.0, "legs crossing": 0.25}
    assert "| fall 0.75 (base low 0.50, legs crossing 0.25) | timeout 0.25 |" in episode.outcome_line(s)
