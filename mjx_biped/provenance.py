"""Where a result came from: library versions, commit, device (recorded in checkpoints and policies)."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import warnings
from importlib import metadata
from pathlib import Path

PACKAGES = ("mjx_biped", "jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "orbax-checkpoint",
            "warp-lang", "numpy")  # fmt: skip
# the ones whose pytrees or file formats a checkpoint depends on
FORMAT_PACKAGES = ("jax", "brax", "flax", "optax", "orbax-checkpoint")


def versions() -> dict[str, str | None]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def commit() -> str:
    """The source commit: $MJX_BIPED_COMMIT (set where the tree has no .git), else git, else 'unknown'.

    Git is asked once per process (a trainer asks as it starts): a long run whose tree moves on under it
    (an edit, a new commit) must not record a commit newer than the code it runs.
    """
    if os.environ.get("MJX_BIPED_COMMIT"):
        return os.environ["MJX_BIPED_COMMIT"]
    return _git_commit()


@functools.cache
def _git_commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=here, timeout=10).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=here, timeout=10).stdout.strip()  # fmt: skip
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def device() -> str:
    """The accelerator JAX uses, e.g. 'NVIDIA H100 80GB HBM3 x1', or the CPU."""
    import jax

    d = jax.devices()[0]
    if d.platform == "cpu":
        return f"CPU ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)"
    return f"{d.device_kind} x{jax.device_count()}"


def record() -> dict:
    """Everything above, for a checkpoint's or a policy's metadata."""
    return {"versions": versions(), "commit": commit(), "device": device(), "host": platform.node()}


def check_versions(saved: dict | None, what: str) -> None:
    """Warn when a checkpoint was written by other versions of the libraries its format depends on."""
    if not saved:
        return
    now = versions()
    diff = [f"{k} {saved[k]} -> {now.get(k)}" for k in FORMAT_PACKAGES if saved.get(k) and saved[k] != now.get(k)]
    if diff:
        warnings.warn(f"{what} was written with other library versions ({', '.join(diff)}); reading it anyway",
                      stacklevel=3)  # fmt: skip
