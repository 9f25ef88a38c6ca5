"""A persistent compilation cache for users' runs: a resume, or a second run of the same config, loads its
compiled programs instead of compiling them again.

Where: ``$MJX_BIPED_COMPILE_CACHE``, else ``$XDG_CACHE_HOME/mjx_biped/jax`` (``~/.cache/mjx_biped/jax``);
``MJX_BIPED_COMPILE_CACHE=off`` turns it off, and JAX's own ``JAX_COMPILATION_CACHE_DIR``, when set, is
used as it is. Programs that compile in under a second stay out (JAX's default threshold). impl=c's
programs are kept too: C MuJoCo is a named FFI target in them (:mod:`mjx_biped.host_call`), not a
Python callback, which JAX would not cache.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "MJX_BIPED_COMPILE_CACHE"
OFF = ("off", "0", "none", "false")


def default_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mjx_biped" / "jax"


def enable() -> tuple[Path | None, str]:
    """Turn the cache on (before the first compile); (its directory or None, one line saying which and why)."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        path = Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
        return path, f"compilation cache: {path} ($JAX_COMPILATION_CACHE_DIR)"
    where = os.environ.get(ENV, "")
    if where.strip().lower() in OFF:
        return None, f"compilation cache: off (${ENV}={where})"
    path = Path(where).expanduser() if where else default_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return None, f"compilation cache: off ({path} cannot be made: {e.strerror})"
    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    return path, f"compilation cache: {path} (${ENV}=off turns it off)"
