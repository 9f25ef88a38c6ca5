import numpy as np
import pytest

from mjx_biped.clock import build_clock_tables, clock_period, force_clock, periodic_knots

SWING, STANCE, SHRINK, DT = 0.75, 0.35, 0.1, 0.025


def _slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson slopes (weighted harmonic mean, zero at extrema)."""
    h = np.diff(x)
    delta = np.diff(y) / h
    d = np.zeros_like(y)
    for k in range(1, len(x) - 1):
        d0, d1 = delta[k - 1], delta[k]
        if d0 == 0.0 or d1 == 0.0 or np.sign(d0) != np.sign(d1):
            d[k] = 0.0
        else:
            w1 = 2 * h[k] + h[k - 1]
            w2 = h[k] + 2 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / d0 + w2 / d1)
    for k, (h0, h1, d0, d1) in ((0, (h[0], h[1], delta[0], delta[1])), (-1, (h[-1], h[-2], delta[-1], delta[-2]))):
        e = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
        if np.sign(e) != np.sign(d0):
            e = 0.0
        elif np.sign(d0) != np.sign(d1) and abs(e) > abs(3 * d0):
            e = 3 * d0
        d[k] = e
    return d


def _hermite(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The PCHIP interpolant of knots (x, y) at ``t``, written out (Fritsch-Carlson slopes, cubic Hermite)."""
    d = _slopes(x, y)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
    h = x[k + 1] - x[k]
    s = (t - x[k]) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s**2 * (3 - 2 * s)
    h11 = s**2 * (s - 1)
    return h00 * y[k] + h10 * h * d[k] + h01 * y[k + 1] + h11 * h * d[k + 1]


def test_period_is_88_steps():
    assert clock_period(SWING, STANCE, DT) == 88


@pytest.mark.parametrize("foot", [0, 1])
def test_matches_fritsch_carlson_written_out(foot):
    x, y = periodic_knots(SWING, STANCE, SHRINK, foot)
    t = np.random.default_rng(foot).uniform(0.0, 2 * (SWING + STANCE), 2000)
    ref = np.clip(_hermite(x, y, t), -1, 1)
    np.testing.assert_allclose(force_clock(t, SWING, STANCE, SHRINK, foot), ref, atol=1e-12)


def test_tables_match_independent_evaluation():
    tables = build_clock_tables(SWING, STANCE, SHRINK, DT)
    assert tables.force.shape == (88, 2)
    for foot in (0, 1):
        x, y = periodic_knots(SWING, STANCE, SHRINK, foot)
        ref = np.clip(_hermite(x, y, np.arange(88) * DT), -1, 1)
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
