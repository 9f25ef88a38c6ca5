"""Calls sized by time (mjx_biped.call_size): the first of one iteration, then as many as fit the seconds."""

from mjx_biped.call_size import CallSizer


def test_the_first_call_is_one_iteration_then_calls_fill_the_seconds_within_their_bounds():
    s = CallSizer(most=12, seconds=30.0)
    assert s.next(100) == 1
    s.took(1, 50.0, compiled=True)  # a compile says nothing of the rate
    assert s.next(100) == 1
    s.took(1, 27.0)  # a CPU: 27 s per iteration, so one per call
    assert s.next(100) == 1
    s.took(1, 5.0)
    assert s.next(100) == 6
    s.took(6, 3.0)  # fast: the env-step count's bound holds
    assert s.next(100) == 12 and s.next(3) == 3
    s.took(1, 600.0)  # one iteration longer than the seconds: still one
    assert s.next(100) == 1


def test_fixed_calls_run_the_env_step_count():
    f = CallSizer.fixed(12)
    f.took(12, 1000.0)
    assert f.next(100) == 12 and f.next(5) == 5 and CallSizer(0, 30.0).next(10) == 1
