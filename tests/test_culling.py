"""The culling rule of a population (mjx_biped.culling): who stops, when, and what a replay of it saves."""

import pytest

from mjx_biped.config import ConfigError
from mjx_biped.culling import CullRule, lagging, replay


def test_members_more_than_the_margin_behind_the_leader_stop_and_at_least_keep_stay():
    rule = CullRule(at=(0.5,), margin=0.3)
    assert lagging([0.9, 0.55, 0.61, 0.2], rule) == [1, 3]  # 0.6 is the line: 0.61 stays
    assert lagging([0.5, 0.5, 0.5], rule) == []  # nobody behind: nobody stops
    assert lagging([0.9, 0.1, 0.2, 0.0], CullRule(at=(0.5,), margin=0.3, keep=3)) == [3]  # the worst goes first
    assert CullRule(at=(0.5,)).score(0.9, 0.4) == 0.4  # progress alone, by default
    both = CullRule(at=(0.5,), on="both")
    assert both.score(1.0, 1.0) == 1.0 and both.score(0.0, 0.4) == 0.2


def test_bad_rules_are_one_line():
    bad = (({"at": ()}, "--cull-at"), ({"at": (0.5, 0.4)}, "--cull-at"), ({"at": (1.0,)}, "--cull-at"),
           ({"at": (0.5,), "margin": 0.0}, "--cull-margin"), ({"at": (0.5,), "keep": 0}, "--cull-keep"),
           ({"at": (0.5,), "on": "return"}, "--cull-on"))  # fmt: skip
    for kwargs, field in bad:
        with pytest.raises(ConfigError, match=field):
            CullRule(**kwargs)


def test_replay_stops_each_member_at_the_first_point_it_lags_and_counts_what_that_saved():
    target = 100
    curves = {
        "a": [(20, 0.1), (50, 0.6), (80, 0.9), (100, 1.0)],
        "b": [(20, 0.1), (50, 0.2), (80, 0.3), (100, 0.3)],  # 0.4 behind at 50: stops there
        "c": [(20, 0.1), (50, 0.4), (80, 0.5), (100, 0.9)],  # 0.2 behind at 50, 0.4 at 80: stops at 80
    }
    out = replay(curves, target, CullRule(at=(0.5, 0.8), margin=0.3))
    assert out["stopped_at"] == {"a": None, "b": 50, "c": 80}
    assert out["saved_env_steps"] == 50 + 20 and out["saved_share"] == pytest.approx(70 / 300)
    # a curve that logs no point at 0.5 is judged at its first point past it, once for both points passed
    late = {"a": [(90, 0.9)], "b": [(90, 0.1)]}
    assert replay(late, target, CullRule(at=(0.5, 0.8)))["stopped_at"] == {"a": None, "b": 90}
