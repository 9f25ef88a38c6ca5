"""Gait clock: periodic foot force / velocity reference signals (SPEC section 5).

The cycle is right swing, double support, left swing, double support. In a
foot's swing its force clock is -1 and its velocity clock +1; in stance the
reverse. Each interval is shrunk by ``shrink`` at both ends and the gaps are
bridged by a monotone cubic (PCHIP, Fritsch-Carlson), periodic over the cycle.

The phase is an integer count of control steps, so the signals are tabulated
once (NumPy, here) and looked up with an index inside jit (``table[phase]``
works for NumPy and JAX arrays alike). Nothing here imports JAX.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class ClockTables:
    """Per-phase tables, shape (period, 2) with columns (right, left)."""

    period: int
    force: np.ndarray
    velocity: np.ndarray


def clock_period(swing_s: float, stance_s: float, control_dt: float) -> int:
    """Control steps in a full left + right cycle: floor(2 (swing + stance) / dt)."""
    return int(math.floor(2.0 * (swing_s + stance_s) / control_dt + 1e-9))


def force_knots(swing_s: float, stance_s: float, shrink: float, foot: int) -> tuple[np.ndarray, np.ndarray]:
    """Knots (t, value) of one foot's force clock over one cycle.

    ``foot`` 0 is the right foot (swings first), 1 the left foot.
    """
    step = swing_s + stance_s
    intervals = []  # (start, end, value) for the right foot
    intervals.append((0.0, swing_s, -1.0))
    intervals.append((swing_s, step, 1.0))
    intervals.append((step, step + swing_s, 1.0))
    intervals.append((step + swing_s, 2 * step, 1.0))
    if foot == 1:  # left foot: swing in the second half of the cycle
        intervals = [(a, b, -v if i in (0, 2) else v) for i, (a, b, v) in enumerate(intervals)]
    ts, vs = [], []
    for a, b, v in intervals:
        pad = shrink * (b - a)
        ts += [a + pad, b - pad]
        vs += [v, v]
    return np.array(ts), np.array(vs)


def _pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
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


def pchip_eval(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate the PCHIP interpolant of knots (x, y) at ``t`` (inside [x0, xn])."""
    d = _pchip_slopes(x, y)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
    h = x[k + 1] - x[k]
    s = (t - x[k]) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s**2 * (3 - 2 * s)
    h11 = s**2 * (s - 1)
    return h00 * y[k] + h10 * h * d[k] + h01 * y[k + 1] + h11 * h * d[k + 1]


def periodic_knots(swing_s: float, stance_s: float, shrink: float, foot: int) -> tuple[np.ndarray, np.ndarray]:
    """One cycle's knots repeated over three cycles, so [0, T) sees periodic slopes."""
    t, v = force_knots(swing_s, stance_s, shrink, foot)
    cycle = 2 * (swing_s + stance_s)
    return np.concatenate([t - cycle, t, t + cycle]), np.tile(v, 3)


def force_clock(t: np.ndarray, swing_s: float, stance_s: float, shrink: float, foot: int) -> np.ndarray:
    """Force clock of ``foot`` at times ``t`` (seconds, any real)."""
    cycle = 2 * (swing_s + stance_s)
    x, y = periodic_knots(swing_s, stance_s, shrink, foot)
    return np.clip(pchip_eval(x, y, np.mod(t, cycle)), -1.0, 1.0)


def build_clock_tables(swing_s: float, stance_s: float, shrink: float, control_dt: float) -> ClockTables:
    """Tabulate force and velocity clocks for every integer phase."""
    period = clock_period(swing_s, stance_s, control_dt)
    t = np.arange(period) * control_dt
    force = np.stack([force_clock(t, swing_s, stance_s, shrink, f) for f in (0, 1)], axis=-1)
    return ClockTables(period=period, force=force.astype(np.float32), velocity=(-force).astype(np.float32))


def clock_observation(phase, period: int, xp=np):
    """(sin, cos) of 2 pi phase / period, for NumPy or jax.numpy as ``xp``."""
    angle = 2.0 * np.pi * phase / period
    return xp.stack([xp.sin(angle), xp.cos(angle)], axis=-1)
