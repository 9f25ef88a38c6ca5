import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from mjx_biped.clock import build_clock_tables, clock_period, force_clock, periodic_knots

SWING, STANCE, SHRINK, DT = 0.75, 0.35, 0.1, 0.025


def test_period_is_88_steps():
    assert clock_period(SWING, STANCE, DT) == 88


@pytest.mark.parametrize("foot", [0, 1])
def test_matches_scipy_pchip(foot):
    x, y = periodic_knots(SWING, STANCE, SHRINK, foot)
    ref = PchipInterpolator(x, y)
    t = np.random.default_rng(foot).uniform(0.0, 2 * (SWING + STANCE), 2000)
    np.testing.assert_allclose(force_clock(t, SWING, STANCE, SHRINK, foot), np.clip(ref(t), -1, 1), atol=1e-12)


def test_tables_match_independent_evaluation():
    tables = build_clock_tables(SWING, STANCE, SHRINK, DT)
    assert tables.force.shape == (88, 2)
    for foot in (0, 1):
        x, y = periodic_knots(SWING, STANCE, SHRINK, foot)
        ref = np.clip(PchipInterpolator(x, y)(np.arange(88) * DT), -1, 1)
        np.testing.assert_allclose(tables.force[:, foot], ref, atol=1e-6)
    np.testing.assert_array_equal(tables.velocity, -tables.force)
    assert np.all(np.abs(tables.force) <= 1.0)


def test_gait_semantics():
    tables = build_clock_tables(SWING, STANCE, SHRINK, DT)
    mid_right_swing = int(0.375 / DT)
    mid_left_swing = int((1.1 + 0.375) / DT)
    mid_double = int((0.75 + 0.175) / DT)
    assert tables.force[mid_right_swing, 0] == pytest.approx(-1.0)  # right swings: force penalised
    assert tables.force[mid_right_swing, 1] == pytest.approx(1.0)  # left stands
    assert tables.velocity[mid_right_swing, 0] == pytest.approx(1.0)
    assert tables.force[mid_left_swing, 1] == pytest.approx(-1.0)
    assert tables.force[mid_left_swing, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(tables.force[mid_double], [1.0, 1.0])  # double support: both grounded


def test_periodic_and_smooth():
    t = np.linspace(-0.05, 0.05, 101)
    v = force_clock(t, SWING, STANCE, SHRINK, 0)
    assert np.max(np.abs(np.diff(v))) < 0.2  # no jump across the wrap
    x, y = periodic_knots(SWING, STANCE, SHRINK, 0)
    fine = np.linspace(0, 2.2, 4001)
    vals = force_clock(fine, SWING, STANCE, SHRINK, 0)
    assert np.max(np.abs(np.diff(vals))) < 0.02  # continuous
