"""How many PPO iterations the trainer's next compiled call runs, so that progress shows at a steady pace.

The call's iteration count is a traced input of the compiled program (any count, no recompile), and a
progress line follows each call. Sized by env steps alone (``train.log_every_steps``), a call is seconds on
a GPU and minutes on a CPU, where one iteration of the paper config is 20-30 s on 2 cores. With
``train.call_seconds`` > 0 the first call runs one iteration (its compile is the wait before the first line)
and each later one as many as fit that many seconds at the rate the last call measured: at least one, at
most the env-step count's. In a job of several processes every call must run the same count on each, so
there the count stays the env-step one (:meth:`CallSizer.fixed`).
"""

from __future__ import annotations

import math


class CallSizer:
    """The iteration count of each call: ``most`` (from log_every_steps), or fewer to keep calls under ``seconds``."""

    def __init__(self, most: int, seconds: float = 0.0):
        self.most, self.seconds = max(1, int(most)), float(seconds)
        self.per_iteration: float | None = None  # seconds, from the last call that compiled nothing

    @classmethod
    def fixed(cls, most: int) -> CallSizer:
        return cls(most, 0.0)

    def next(self, left: int) -> int:
        """Iterations for the next call, ``left`` still to run (>= 1)."""
        if self.seconds <= 0:
            n = self.most
        elif self.per_iteration is None:
            n = 1  # the first call compiles: one iteration, so that the first line comes as soon as it can
        else:
            n = min(self.most, max(1, math.floor(self.seconds / self.per_iteration)))
        return max(1, min(n, left))

    def took(self, iterations: int, seconds: float, compiled: bool = False) -> None:
        """A call of ``iterations`` ended after ``seconds``; ``compiled``: its time includes a compile."""
        if not compiled and iterations > 0 and seconds > 0:
            self.per_iteration = seconds / iterations
