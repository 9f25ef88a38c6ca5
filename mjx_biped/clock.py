"""Gait clock: periodic foot force / velocity reference signals (SPEC section 5).

The cycle is right swing, double support, left swing, double support. In a
foot's swing its force clock is -1 and its velocity clock +1; in stance the
reverse. Each interval is shrunk by ``shrink`` at both ends and the gaps are
bridged by a monotone cubic (scipy's PCHIP, Fritsch-Carlson), periodic over the cycle.

The phase is an integer count of control steps, so the signals are tabulated
once (NumPy, here) and looked up with an index inside jit (``table[phase]``
works for NumPy and JAX arrays alike). Nothing here imports JAX.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.interpolate import PchipInterpolator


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


def periodic_knots(swing_s: float, stance_s: float, shrink: float, foot: int) -> tuple[np.ndarray, np.ndarray]:
    """One cycle's knots repeated over three cycles, so [0, T) sees periodic slopes."""
    t, v = force_knots(swing_s, stance_s, shrink, foot)
    cycle = 2 * (swing_s + stance_s)
    return np.concatenate([t - cycle, t, t + cycle]), np.tile(v, 3)


def force_clock(t: np.ndarray, swing_s: float, stance_s: float, shrink: float, foot: int) -> np.ndarray:
    """Force clock of ``foot`` at times ``t`` (seconds, any real)."""
    cycle = 2 * (swing_s + stance_s)
    x, y = periodic_knots(swing_s, stance_s, shrink, foot)
    return np.clip(PchipInterpolator(x, y)(np.mod(t, cycle)), -1.0, 1.0)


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
