"""train.py's persistent compilation cache (mjx_biped.compile_cache): where it lives and how it is turned off."""

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.timeout(120)

PROBE = ("import jax; from mjx_biped import compile_cache; path, line = compile_cache.enable(); "
         "print(path); print(jax.config.jax_compilation_cache_dir); print(line)")  # fmt: skip


def _probe(tmp_path, **env):
    clean = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", "MJX_BIPED_COMPILE_CACHE")}
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, cwd=tmp_path,
                       env={**clean, "HOME": str(tmp_path), "XDG_CACHE_HOME": "", **env}, timeout=100)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return r.stdout.strip().splitlines()


def test_the_cache_defaults_to_the_users_cache_dir_and_can_be_moved_or_turned_off(tmp_path):
    path, configured, line = _probe(tmp_path)
    assert path == configured == str(tmp_path / ".cache" / "mjx_biped" / "jax") and "=off turns it off" in line
    path, configured, _ = _probe(tmp_path, MJX_BIPED_COMPILE_CACHE=str(tmp_path / "mine"))
    assert path == configured == str(tmp_path / "mine") and (tmp_path / "mine").is_dir()
    path, configured, line = _probe(tmp_path, MJX_BIPED_COMPILE_CACHE="off")
    assert path == "None" and configured == "None" and "off" in line
    path, _, line = _probe(tmp_path, JAX_COMPILATION_CACHE_DIR=str(tmp_path / "jax"))
    assert path == str(tmp_path / "jax") and "$JAX_COMPILATION_CACHE_DIR" in line  # JAX's own setting wins
    (tmp_path / "file").write_text("x")
    path, _, line = _probe(tmp_path, MJX_BIPED_COMPILE_CACHE=str(tmp_path / "file" / "sub"))
    assert path == "None" and "cannot be made" in line
