"""A clean stop on SIGTERM or Ctrl-C for long runs, and waiting on a compiled call while watching for it."""

from __future__ import annotations

import signal
import threading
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


def call_watching(fn, stop: StopFlag, *args, drop: bool = True):
    """``(fn(*args), True)`` once its result is computed, watching for a stop meanwhile; ``(None, False)`` when
    the stop came first (after a grace) and ``drop`` allows it (a multi-process job's calls always end whole).

    The call is made on a thread of its own: a program that calls the host (impl=c's physics) is run by
    JAX within the call itself, not dispatched, so the caller's thread would not see a signal until it
    ends. A dropped call runs on in its (daemon) thread; its result is not used.
    """
    box: dict = {}

    def work():
        try:
            box["out"] = jax.block_until_ready(fn(*args))
        except BaseException as e:  # re-raised on the caller's thread
            box["error"] = e

    worker = threading.Thread(target=work, name="mjx_biped-call", daemon=True)
    worker.start()
    grace = None
    while worker.is_alive():
        if stop.flag and grace is None:
            grace = time.monotonic() + 5.0  # a GPU call ends in seconds: keep it if it does
        if drop and grace is not None and time.monotonic() > grace:
            return None, False
        worker.join(0.05)
    if "error" in box:
        raise box["error"]
    return box["out"], True
