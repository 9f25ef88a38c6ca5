"""One writer per run directory: an exclusive kernel lock, taken before anything is built and held to the end.

``RUN/.lock`` names its holder (pid, host, since when) for the message a second writer gets; the lock
itself is the kernel's (``flock`` on that open file), so it goes with the process that holds it: after a
SIGKILL, a power cut or a lost machine the file stays but no lock does, and the next writer takes it with
no manual step. Readers (export, evaluate, rollout, TensorBoard) never take it. And a new run's
directory must hold no other run (:func:`check_new_run_dir`), checked again under the lock.

No JAX here: ``train.py`` takes the lock before it imports the trainer, so a second writer stops at once.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import socket
import time
from pathlib import Path

from mjx_biped.config_rules import ConfigError

LOCK_FILE = ".lock"
RUN_FILES = ("checkpoints", "metrics.csv", "policy.npz", "config.yaml")  # any of them: the directory holds a run


class RunInUse(ConfigError):
    """Another process writes this run directory."""


class RunLock:
    """The held lock of one run directory; :meth:`release` (or the holder's exit) lets it go."""

    def __init__(self, run: Path, fd: int, created: bool):
        self.run, self._fd, self.created = run, fd, created

    def release(self, remove_new: bool = False) -> None:
        """Let the lock go; ``remove_new``: also remove the directory if this lock made it and it holds nothing
        else (a run that failed before writing anything leaves nothing behind)."""
        if self._fd is None:
            return
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None
        if remove_new and self.created and [p.name for p in self.run.iterdir()] == [LOCK_FILE]:
            shutil.rmtree(self.run, ignore_errors=True)


def acquire(run: Path, flag: str = "--output") -> RunLock:
    """The lock of ``run`` (made if missing), or :class:`RunInUse` in one line naming its holder."""
    run = Path(run)
    created = not run.exists()
    run.mkdir(parents=True, exist_ok=True)
    fd = os.open(run / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _read(fd)
        os.close(fd)
        raise RunInUse(flag, f"{run} is being written by {holder}: one writer per run directory; wait for it "
                             "to end (or stop it) and try again") from None  # fmt: skip
    since = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    text = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": since}).encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, text, 0)
    return RunLock(run, fd, created)


def _read(fd: int) -> str:
    """``pid 123 on host since 2026-12-21 10:00:00 UTC`` from the holder's record (it may be half-written)."""
    try:
        who = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        return f"pid {who['pid']} on {who['host']} since {who['since']}"
    except (ValueError, KeyError, OSError):
        return "another process (its record is being written)"


def check_new_run_dir(output: Path) -> None:
    """A new run's directory must not hold another run (checkpoints, logs or a policy)."""
    if output.exists() and not output.is_dir():
        raise ConfigError("--output", f"{output} is a file, not a directory")
    if output.is_dir():
        taken = [n for n in RUN_FILES if (output / n).exists()]
        if taken:
            raise ConfigError("--output", f"{output} already holds a run ({', '.join(taken)}): "
                                          f"use --resume {output} or another --output")  # fmt: skip
    parent = next((p for p in (output, *output.parents) if p.exists()), Path("."))
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ConfigError("--output", f"{output} cannot be created: {parent} is not a writable directory")


def for_run(output: Path, resume: bool) -> RunLock:
    """The run directory's lock (one writer: a second stops here), then, for a new run, the check that it holds
    no other (again under the lock: one that ended meanwhile counts)."""
    if not resume:
        check_new_run_dir(output)  # before the directory is made: a bad --output leaves nothing
    lock = acquire(output, "--resume" if resume else "--output")
    try:
        if not resume:
            check_new_run_dir(output)
    except ConfigError:
        lock.release(remove_new=True)
        raise
    return lock
