"""Session fixtures: one env and its compiled functions, shared by all tests."""

from __future__ import annotations

import os

# Tests run on the CPU wherever they are started (CI has no accelerator).
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# The many train.py subprocesses compile the same programs (a run, then its resume): a compilation
# cache of this session only lets the later ones load them. It starts empty, so nothing stale is read.
# Every program goes in, however small: a start's ~50 tiny eager ones (network init, key splits) then
# load instead of compiling (a warm smoke start 17.2 -> 14.4 s on 2 cores; the big ones load either way).
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="mjx_biped_tests_jax_cache_")
    atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], True)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

# The suite is compile-bound (tiny batches, many programs): XLA's CPU backend optimising less compiles them
# faster (the whole suite 23.3 -> 15.9 min on 2 cores). The few runs that train for long instead run with
# OPTIMISED (their programs ~3x slower otherwise: a 40 k-step smoke run 53 -> 173 s)
OPTIMISED = {"XLA_FLAGS": os.environ.get("XLA_FLAGS", "")}
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true")

import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
# MJX's jax impl for the trainer's runs: their programs go to the session's compilation cache, so that a
# resume or a second run loads them (impl=c's steps call the host, and JAX caches no such program)
JAX = ["--set", "env.sim.impl=jax"]
# the paper layout with the destination where the paper puts it (configs/paper.yaml moves it every episode)
FIXED_DEST = ["env.scenario.goal_along=[0,0]", "env.scenario.goal_side=0", "env.scenario.keep_clear=0"]
TINY = [  # 2500 env steps round up to 4 whole iterations of 640: the smoke run also shows the rounding
    "--set", "train.num_timesteps=2500", "--set", "train.log_every_steps=640",
    "--set", "train.checkpoint_every_steps=1280", "--set", "env.episode_length=40", *JAX,
]  # fmt: skip


# xdist's --dist loadfile hands the files to its workers in collection order (--no-loadscope-reorder in
# pyproject.toml: by default it sorts them by their number of tests): the slowest first, by their measured
# shares of a run on 2 cores, so that no worker is left alone with a long file at the end. The second worker
# starts on a file that needs none of the smoke run's programs (no wait on its lock while the first worker
# compiles them on one core) and is handed the third at once: by the time it starts, the smoke run is there
SLOWEST_FIRST = [
    "test_training.py", "test_multi_process.py", "test_multi_device.py", "test_faults_random.py", "test_inputs.py",
    "test_rollout.py",
    "test_curriculum.py", "test_seeds.py", "test_benchmarks.py", "test_host_sim.py", "test_run_lock.py",
    "test_env.py", "test_perturb.py",
    "test_faults.py", "test_contacts.py", "test_package.py", "test_atomic.py", "test_run_loop.py",
]  # fmt: skip


def pytest_collection_modifyitems(items) -> None:
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: within a file, its own order


def csv_rows(path) -> list[dict]:
    """A CSV file's rows (metrics.csv), each a dict of strings."""
    import csv

    with open(path) as f:
        return list(csv.DictReader(f))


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
def env():
    """The paper env in MJX (impl=jax: the MJX env's own tests; tests/test_host_sim.py holds impl=c's)."""
    from mjx_biped import load_config, make_env

    return make_env(load_config("paper", ["env.sim.impl=jax"]))


@pytest.fixture(scope="session")
def jit_reset(env):
    import jax

    return jax.jit(env.reset)


@pytest.fixture(scope="session")
def jit_step(env):
    import jax

    return jax.jit(env.step)


@pytest.fixture(scope="session")
def stiff_cfg():
    """Paper config with the JVRC-1 description's stiff servo gains (holds the pose alone)."""
    from mjx_biped import load_config

    return load_config("paper", [("env.sim.kp", [5000, 5000, 5000, 6000, 3000, 3000]),
                                 ("env.sim.kd", [30, 30, 30, 50, 20, 20]), "env.sim.impl=jax"])  # fmt: skip


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """One short CPU run of configs/smoke.yaml through the CLI, shared by the checks below and by every
    worker of the session (the first to ask trains it, under a lock; the others read it)."""
    import fcntl

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # the session's, not a worker's
    out, log = shared / "smoke_run" / "smoke", shared / "smoke_run" / "stdout.txt"
    out.parent.mkdir(exist_ok=True)
    with open(shared / "smoke_run.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not log.exists():
            r = run_train(["--config", "smoke", "--output", str(out), *TINY], cwd=out.parent)
            assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
            log.write_text(r.stdout)
    return out, log.read_text()


def check_touch_detection(env, reset, step) -> None:
    """Crossed legs end the episode as self-collision; an obstacle at the right shin as a collision,
    with the radius of the episode's scenario (a thin one a little further away is no touch)."""
    import jax
    import jax.numpy as jnp

    from mjx_biped.robot_model import LEG_JOINTS

    info = env.model_info
    s = reset(jax.random.PRNGKey(0))
    free = step(s, jnp.zeros(12))
    assert float(free.done) == 0.0 and float(free.metrics["collision"]) == 0.0
    q = s.pipeline_state.qpos
    q = q.at[info.leg_qpos_adr[LEG_JOINTS.index("R_HIP_R")]].set(0.349)
    q = q.at[info.leg_qpos_adr[LEG_JOINTS.index("L_HIP_R")]].set(-0.349)
    out = step(s.replace(pipeline_state=s.pipeline_state.replace(qpos=q)), jnp.zeros(12))
    assert float(out.metrics["self_collision"]) == 1.0 and float(out.done) == 1.0
    assert int(out.metrics["fall_cause"]) == 3  # episode.FALL_CAUSES: legs crossing
    sc = s.scenario._replace(obstacles_xy=s.scenario.obstacles_xy.at[0].set(jnp.array([0.05, -0.096])))
    out2 = step(reset(jax.random.PRNGKey(0), sc), jnp.zeros(12))
    assert float(out2.metrics["collision"]) == 1.0 and float(out2.done) == 1.0
    assert float(out2.metrics["self_collision"]) == 0.0
    thin = sc._replace(obstacle_radius=sc.obstacle_radius.at[0].set(0.01),
                       obstacles_xy=sc.obstacles_xy.at[0].set(jnp.array([0.05, -0.25])))  # fmt: skip
    out3 = step(reset(jax.random.PRNGKey(0), thin), jnp.zeros(12))
    assert float(out3.metrics["collision"]) == 0.0
