"""Files written whole or not at all: a temporary file beside the target, flushed to disk, then renamed.

``os.replace`` is atomic on one filesystem, so a run killed while writing leaves either the last good
file or the new one, never a truncated mix. A writer killed before the rename leaves its temporary file
(``.NAME.partial-PID.SUFFIX``, hidden); the next write of the same target removes such leftovers.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from mjx_biped import faults

PARTIAL = ".partial-"


def _leftovers(path: Path) -> list[Path]:
    return list(path.parent.glob(f".{path.name}{PARTIAL}*"))


@contextlib.contextmanager
def open_for_replace(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """``open(path, mode)`` as a temporary file that replaces ``path`` when the block ends without error."""
    path = Path(path)
    for stale in _leftovers(path):
        stale.unlink(missing_ok=True)
    tmp = path.with_name(f".{path.name}{PARTIAL}{os.getpid()}{path.suffix}")
    try:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        faults.point("write", path.name)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> Path:
    """``Path(path).write_text(text)``, whole or not at all."""
    with open_for_replace(path, "w") as f:
        f.write(text)
    return Path(path)


def write_with(path: str | Path, save: Callable[[IO], None], mode: str = "wb") -> Path:
    """``save(file)`` into a temporary file that then replaces ``path`` (NumPy's savez, matplotlib's savefig)."""
    with open_for_replace(path, mode) as f:
        save(f)
    return Path(path)
