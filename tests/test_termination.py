"""The one outcome rule: the same events end an episode in NumPy and in jax, as configured."""

import itertools

import numpy as np
import pytest

from mjx_biped.config import TerminationConfig
from mjx_biped.termination import step_outcome

R = 0.3  # success radius


def _case(z, finite, self_hit, obstacle_hit, distance, collided, success, tcfg, xp):
    b = lambda v: xp.asarray(v, dtype=bool)  # noqa: E731
    return step_outcome(xp.asarray(z), b(finite), b(self_hit), b(obstacle_hit), xp.asarray(distance), b(collided),
                        b(success), tcfg, R)  # fmt: skip


def _expected(z, finite, self_hit, obstacle_hit, distance, collided, success, tcfg):
    """Written out case by case, independent of the implementation's operator form."""
    fall = not finite or z < tcfg.min_height or z > tcfg.max_height
    hit_ever = collided or obstacle_hit
    reached = distance < R
    won = success or (reached and not hit_ever and not fall and not self_hit)
    ends = fall
    ends = ends or (tcfg.self_collision and self_hit)
    ends = ends or (tcfg.obstacle_contact and obstacle_hit)
    ends = ends or (tcfg.on_success and reached)
    return fall, hit_ever, reached, won, ends


CONFIGS = [TerminationConfig(), TerminationConfig(self_collision=False, obstacle_contact=False, on_success=True)]
CASES = list(itertools.product([0.3, 0.8, 1.6], [True, False], [False, True], [False, True], [0.1, 1.0],
                               [False, True], [False, True]))  # fmt: skip


@pytest.mark.parametrize("tcfg", CONFIGS, ids=["default", "no-contact-ends"])
def test_outcome_matches_the_rule_case_by_case(tcfg):
    for case in CASES:
        got = _case(*case, tcfg, np)
        assert tuple(bool(v) for v in got) == _expected(*case, tcfg), case


def test_jax_agrees_with_numpy_batched_and_jitted():
    import jax
    import jax.numpy as jnp

    cols = [np.asarray(c) for c in zip(*CASES)]
    tcfg = CONFIGS[0]
    fn = jax.jit(jax.vmap(lambda *a: step_outcome(*a, tcfg, R)))
    got = fn(*(jnp.asarray(c) for c in cols))
    want = step_outcome(*cols, tcfg, R)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(np.asarray(g), w)
