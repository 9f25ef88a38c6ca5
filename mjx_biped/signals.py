"""A clean stop on SIGTERM or Ctrl-C for long runs, and waiting on a device result while watching for it."""

from __future__ import annotations

import signal
import time

import jax


class StopFlag:
    """SIGTERM and Ctrl-C, turned into a clean stop (checkpoint, export) once there is something to save.

    Until the first call has finished (the compile: a blocking call no handler can interrupt) nothing new
    has been trained, so both signals keep their default, immediate effect; :meth:`arm` then installs
    the handlers, which the training loop polls. Outside the main thread signals are left alone.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self, enabled: bool):
        self.flag = False
        self.why = ""
        self._old = {}
        if enabled:
            try:
                self._old = {s: signal.signal(s, signal.SIG_DFL) for s in self.SIGNALS}
            except ValueError:  # not the main thread
                self._old = {}

    def arm(self) -> None:
        if self._old:
            signal.signal(signal.SIGTERM, self._handle)
            signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame) -> None:
        self.flag = True
        self.why = "SIGTERM" if signum == signal.SIGTERM else "interrupted"

    def restore(self) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


def wait_ready(x: jax.Array, stop: StopFlag) -> bool:
    """Wait for ``x`` to be computed, watching for a stop; False when the stop came first (after a grace)."""
    grace = None
    while not x.is_ready():
        if stop.flag and grace is None:
            grace = time.monotonic() + 5.0  # a GPU call ends in seconds: keep it if it does
        if grace is not None and time.monotonic() > grace:
            return False
        time.sleep(0.05)
    return True
