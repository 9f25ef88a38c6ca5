"""Training logs a person can follow: progress line, metrics.csv, TensorBoard.

Rows are flushed as they are written, so a killed run keeps its curve. On
resume, rows past the checkpoint's step are dropped (and TensorBoard events
purged past it), so the learning curve continues without a restart or a
duplicate segment.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

from mjx_biped import atomic
from mjx_biped.episode import FALL_CAUSE_KEYS, FALL_CAUSES, OUTCOMES, outcome_line

# columns in a stable order; any other metric is appended after these
CORE_COLUMNS = (
    "env_steps", "wall_time_s", "sps", "episodes", "episode/return", "episode/length",
    "episode/success", "episode/collision", "episode/fall", "episode/timeout", "episode/reached",
    "episode/time_to_reach_s", "episode/final_distance", "episode/min_clearance",
)  # fmt: skip


def plural(n: int, word: str) -> str:
    """``1 call``, ``3 calls``."""
    return f"{n:,} {word}{'' if n == 1 else 's'}"


def finite_or_none(x) -> float | None:
    """``x`` as a float, or None where it is None, NaN or infinite (what JSON files and summaries hold)."""
    return float(x) if x is not None and math.isfinite(float(x)) else None


def fmt_steps(n: float) -> str:
    for unit, div in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(n) >= div:
            return f"{n / div:.2f}{unit}"
    return f"{n:.0f}"


def fmt_time(s: float) -> str:
    if not math.isfinite(s):
        return "--:--:--"
    s = int(s)
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


SUCCESS_MARKS = (0.5, 0.9, 0.95)  # evaluation success levels whose first env steps and wall-clock a run records


def eval_columns(ev: dict) -> dict[str, float]:
    """An evaluation's log columns: ``eval/<outcome>_rate``, ``eval/reached_rate``, ``eval/<other>``."""
    return {f"eval/{k}_rate" if k in (*OUTCOMES, "reached") else f"eval/{k}": float(v) for k, v in ev.items()}


def record_marks(marks: dict, success: float, env_steps: int, wall_time_s: float) -> None:
    """Add to ``marks`` each of :data:`SUCCESS_MARKS` that ``success`` reaches for the first time."""
    for m in SUCCESS_MARKS:
        if success >= m and str(m) not in marks:
            marks[str(m)] = {"env_steps": env_steps, "wall_time_s": wall_time_s}


class MetricsLog:
    def __init__(self, output: Path, total_steps: int, resume_step: int | None = None, tensorboard: bool = True):
        self.output = Path(output)
        self.output.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.output / "metrics.csv"
        self.total = total_steps
        self.columns: list[str] | None = None
        self.rows: list[dict] = []
        if resume_step is not None and self.csv_path.exists():
            with self.csv_path.open() as f:
                # a row cut short by a kill mid-append (missing fields) is dropped with what followed it
                rows = [r for r in csv.DictReader(f) if None not in r.values() and None not in r]
                self.rows = [r for r in rows if float(r["env_steps"]) <= resume_step]
            if self.rows:
                self.columns = list(self.rows[0].keys())
        self._rewrite()
        self.tb = None
        if tensorboard:
            try:
                from tensorboardX import SummaryWriter

                self.tb = SummaryWriter(str(self.output / "tb"), purge_step=resume_step)
            except ImportError:  # pragma: no cover - tensorboardX is a dependency
                print("tensorboardX not installed: no TensorBoard logs", file=sys.stderr)

    def _rewrite(self) -> None:
        with atomic.open_for_replace(self.csv_path, "w", newline="") as f:  # the history survives a kill here
            if self.columns:
                w = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
                w.writeheader()
                w.writerows(self.rows)

    def write(self, row: dict[str, float]) -> None:
        row = {k: float(v) for k, v in row.items()}
        if self.columns is None:
            self.columns = [c for c in CORE_COLUMNS if c in row] + sorted(k for k in row if k not in CORE_COLUMNS)
            self._rewrite()
        new = sorted(k for k in row if k not in self.columns)
        self.rows.append(row)
        if new:  # a metric first seen now (evaluations): widen the header, earlier rows get blanks
            self.columns += new
            self._rewrite()
            return self._to_tensorboard(row)
        with self.csv_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore").writerow(row)
        self._to_tensorboard(row)

    def _to_tensorboard(self, row: dict[str, float]) -> None:
        if self.tb is not None:
            step = int(row["env_steps"])
            for k, v in row.items():
                if k != "env_steps" and math.isfinite(v):
                    self.tb.add_scalar(k, v, step)
            self.tb.flush()

    def progress(self, row: dict[str, float], rate: float | None, stage: str = "") -> str:
        """One progress line; ``rate`` is the steady env steps/s (compile left out; None: not known yet)."""
        steps = row["env_steps"]
        frac = min(steps / self.total, 1.0) if self.total else 1.0
        eta = max(self.total - steps, 0) / rate if rate else float("nan")
        parts = [
            f"[{100 * frac:5.1f}%] {fmt_steps(steps)}/{fmt_steps(self.total)} steps",
            f"{fmt_steps(rate)} sps" if rate else "sps after the next call",
            f"ETA {fmt_time(eta)}",
        ]
        if stage:
            parts.append(stage)
        if row.get("episodes", 0) > 0:
            parts += [f"return {row['episode/return']:.1f}", f"len {row['episode/length']:.0f}"]
            rates = {f"{k}_rate": row[f"episode/{k}"] for k in (*OUTCOMES, "reached") if f"episode/{k}" in row}
            causes = {c: row.get(f"episode/fall/{k}", 0.0) for c, k in zip(FALL_CAUSES, FALL_CAUSE_KEYS)}
            parts.append(outcome_line({**rates, "fall_causes": causes}))
        if "eval/success_rate" in row:
            parts.append(f"eval success {row['eval/success_rate']:.2f}")
        return " | ".join(parts)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


class Stopwatch:
    def __init__(self):
        self.t0 = time.monotonic()

    def __call__(self) -> float:
        return time.monotonic() - self.t0
