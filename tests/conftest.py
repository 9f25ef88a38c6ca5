"""Session fixtures: one env and its compiled functions, shared by all tests."""

from __future__ import annotations

import os

# Tests run on the CPU wherever they are started (CI has no accelerator).
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TINY = [
    "--set", "train.num_timesteps=2560", "--set", "train.log_every_steps=640",
    "--set", "train.checkpoint_every_steps=1280", "--set", "env.episode_length=40",
]  # fmt: skip


def run_train(args, cwd, env=None, timeout=600):
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args], capture_output=True, text=True, timeout=timeout, cwd=cwd,
        env={**os.environ, **(env or {})},
    )  # fmt: skip


@pytest.fixture(scope="session")
def paper_cfg():
    from mjx_biped import load_config

    return load_config("paper")


@pytest.fixture(scope="session")
def env(paper_cfg):
    from mjx_biped import make_env

    return make_env(paper_cfg)


@pytest.fixture(scope="session")
def jit_reset(env):
    import jax

    return jax.jit(env.reset)


@pytest.fixture(scope="session")
def jit_step(env):
    import jax

    return jax.jit(env.step)


@pytest.fixture(scope="session")
def vmap_step(env):
    import jax

    return jax.jit(jax.vmap(env.step))


@pytest.fixture(scope="session")
def stiff_cfg():
    """Paper config with the JVRC-1 description's stiff servo gains (holds the pose alone)."""
    from mjx_biped import load_config

    return load_config(
        "paper", [("env.sim.kp", [5000, 5000, 5000, 6000, 3000, 3000]), ("env.sim.kd", [30, 30, 30, 50, 20, 20])]
    )


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """One short CPU run of configs/smoke.yaml through the CLI, shared by the checks below."""
    out = tmp_path_factory.mktemp("runs") / "smoke"
    r = run_train(["--config", "smoke", "--output", str(out), *TINY], cwd=out.parent)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return out, r.stdout
