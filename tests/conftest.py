"""Session fixtures: one env and its compiled functions, shared by all tests."""

from __future__ import annotations

import os

# Tests run on the CPU wherever they are started (CI has no accelerator).
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import pytest  # noqa: E402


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
