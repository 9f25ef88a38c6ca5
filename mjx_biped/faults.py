"""Fault injection for the reliability tests: a named point of a run kills the process or fails its write.

``MJX_BIPED_FAULT=POINT:N`` kills the process (SIGKILL) the N-th time it passes POINT;
``MJX_BIPED_FAULT=POINT:N:enospc`` makes the N-th and every later pass raise ``OSError(ENOSPC)``, a full
disk. Points: ``call`` (a training call has finished, nothing of it logged or saved yet), ``checkpoint``
(orbax has written a step, its file list not yet), ``write`` (a file written whole: its temporary copy is
on disk, the rename not done), or ``write@NAME`` for the file NAME only (``write@policy.npz``: the export).
Unset, as always outside the tests, a pass costs one environment lookup.
"""

from __future__ import annotations

import errno
import os
import signal

ENV = "MJX_BIPED_FAULT"
_passes: dict[str, int] = {}


def point(name: str, detail: str = "") -> None:
    """Pass the point ``name`` (``detail``: what it is about, e.g. a file name)."""
    spec = os.environ.get(ENV)
    if not spec:
        return
    where, _, rest = spec.partition(":")
    if where not in (name, f"{name}@{detail}"):
        return
    count, _, what = rest.partition(":")
    _passes[where] = _passes.get(where, 0) + 1
    if _passes[where] < int(count):
        return
    if what == "enospc":
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), detail or name)
    if _passes[where] == int(count):
        os.kill(os.getpid(), signal.SIGKILL)
