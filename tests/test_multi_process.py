"""Training as a job of several processes (jax.distributed on localhost, the CPU's gloo collectives): one PPO
update over every process's envs, one writer, resume, and the errors of a job that cannot start.

A file of its own: each test starts processes that compile their own programs.
"""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, csv_rows

# the multi-device test's tiny run (C MuJoCo: no MJX graph to compile), with plain SGD: Adam turns the rounding
# noise of a near-zero gradient entry into a full step, and the comparison below is of the weights
SETS = ["train.log_every_steps=160", "ppo.num_minibatches=1", "ppo.normalize_advantage=false",
        "env.episode_length=40", "ppo.unroll_length=10", "env.obs_mode=relative", "env.scenario.kind=random",
        "env.sim.impl=c", "train.eval_every_steps=320", "train.eval_episodes=4"]  # fmt: skip
JOB = """
import sys, numpy as np, jax, optax
import mjx_biped.training as tr
from mjx_biped import distributed, load_config
tr.make_optimizer = lambda cfg: optax.chain(optax.clip_by_global_norm(1.0), optax.sgd(1e-3))
out, port, pid, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
if n > 1:
    distributed.initialize(f"localhost:{port}", n, pid, timeout_s=60)
# a job's update takes each process's batch: one process of 2 devices takes both processes' envs and batches
cfg = load_config("smoke", SETS + ["train.num_timesteps=320", f"train.num_envs={16 // n}", f"ppo.batch_size={32 // n}"])
run = f"{out}/run{n}" if pid == 0 else None  # the others write nothing
r = tr.Trainer(cfg, run, export=False).run()
np.savez(f"{out}/params_{n}_{pid}.npz", *[np.asarray(x) for x in jax.tree.leaves(r.params)],
         devices=jax.device_count(), steps=r.env_steps)
"""


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _env(devices: int) -> dict:
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}"
    return {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags, "PYTHONPATH": str(ROOT)}


def _start(args: list[str], env: dict, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=cwd, start_new_session=True)  # fmt: skip


def _wait_all(procs, timeout=600) -> list[tuple[int, str]]:
    out = []
    for p in procs:
        try:
            text, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            text, _ = p.communicate()
            text += "\n[killed: timeout]"
        out.append((p.returncode, text))
    return out


@pytest.mark.timeout(900)
def test_two_processes_are_one_job_the_same_as_two_devices_of_one(tmp_path):
    """2 processes x 8 envs train the weights that 1 process x 2 devices x 8 envs trains (up to float rounding):
    one update over both processes' data, not two runs side by side; process 0 alone writes the run."""
    from mjx_biped import run_lock

    script = tmp_path / "job.py"
    script.write_text(f"SETS = {SETS!r}\n{JOB}")
    port = _port()
    one = _wait_all([_start([str(script), str(tmp_path), "0", "0", "1"], _env(2), tmp_path)])
    job = _wait_all([_start([str(script), str(tmp_path), str(port), str(i), "2"], _env(1), tmp_path) for i in (0, 1)])
    for rc, text in one + job:
        assert rc == 0, text[-3000:]
    ref, a, b = (np.load(tmp_path / f"params_{k}.npz") for k in ("1_0", "2_0", "2_1"))
    assert int(ref["devices"]) == 2 and int(a["devices"]) == 2 and int(a["steps"]) == int(ref["steps"]) == 320
    weights = [k for k in ref.files if k.startswith("arr_")]
    for k in weights:
        np.testing.assert_array_equal(a[k], b[k])  # the processes hold one replicated state
        np.testing.assert_allclose(a[k], ref[k], rtol=1e-4, atol=1e-5, err_msg=k)
    moved = max(float(np.max(np.abs(a[k] - ref[k]))) for k in weights)
    assert moved < 1e-4
    rows = csv_rows(tmp_path / "run2" / "metrics.csv")
    assert [int(float(r["env_steps"])) for r in rows] == [320]  # logged once, in job-wide env steps
    run_lock.acquire(tmp_path / "run2").release()  # process 0 let its lock go


def _cli(tmp_path, port, pid, *extra) -> list[str]:
    sets = [a for s in SETS + ["train.num_timesteps=640", "train.checkpoint_every_steps=160"] for a in ("--set", s)]
    return [str(ROOT / "train.py"), "--config", "smoke", "--num-envs", "8", *sets, "--quiet", "--no-export",
            "--coordinator", f"localhost:{port}", "--num-processes", "2", "--process-id", str(pid), *extra]  # fmt: skip


def _finished_checkpoints(run) -> list:
    """Checkpoints written whole (the manifest is written last; orbax's temporary directory holds a meta too)."""
    return list((run / "checkpoints").glob("[0-9]*/files.sha256.json"))


@pytest.mark.timeout(900)
def test_a_killed_job_resumes_from_its_checkpoint_on_both_processes(tmp_path):
    """train.py on 2 processes, one run directory; every process killed after the first checkpoint; both
    started again with --resume: the job goes on from the checkpoint to its end, no row written twice."""
    run = tmp_path / "mh"
    port = _port()
    procs = [_start(_cli(tmp_path, port, i, "--output", str(run)), _env(1), tmp_path) for i in (0, 1)]
    deadline = time.monotonic() + 600
    while not _finished_checkpoints(run) and time.monotonic() < deadline:
        if any(p.poll() is not None for p in procs):
            break
        time.sleep(0.5)
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    first = _wait_all(procs)
    assert _finished_checkpoints(run), first[0][1][-3000:]
    port = _port()
    again = _wait_all([_start(_cli(tmp_path, port, i, "--resume", str(run)), _env(1), tmp_path) for i in (0, 1)])
    for i, (rc, text) in enumerate(again):
        assert rc == 0, f"process {i}: {text[-3000:]}"
    # each process says where the job's files are: process 1 writes none of them, but names them
    assert f"outputs in {run}\n" in again[0][1] and f"outputs in {run} (written by process 0" in again[1][1]
    steps = [int(float(r["env_steps"])) for r in csv_rows(run / "metrics.csv")]
    # a job's iteration counts both processes' env steps: 2 x 8 envs x 10 steps x 2 unrolls = 320
    assert steps == [320, 640], steps  # continued from the checkpoint (320), each row once
    # a run holding only a checkpoint orbax was still writing: process 0 cannot resume it, and says so on every
    # process at once (the others once waited for its state until the runtime's shutdown barrier gave up, 300 s)
    broken = tmp_path / "broken"
    shutil.copytree(run, broken, ignore=shutil.ignore_patterns("*.lock"))
    for d in (broken / "checkpoints").iterdir():
        d.rename(d.with_name(f"{d.name}.orbax-checkpoint-tmp-1"))
    t0, port = time.monotonic(), _port()
    (rc0, text0), (rc1, text1) = _wait_all([_start(_cli(tmp_path, port, i, "--resume", str(broken)), _env(1), tmp_path)
                                            for i in (0, 1)], timeout=240)  # fmt: skip
    assert rc0 == 2 and "unfinished" in text0 and "Traceback" not in text0, text0[-2000:]
    assert rc1 == 2 and "process 0 stopped: no checkpoint found" in text1, text1[-2000:]
    assert time.monotonic() - t0 < 120


@pytest.mark.timeout(300)
def test_a_locked_run_stops_the_whole_job_and_an_absent_coordinator_is_one_line(tmp_path):
    from mjx_biped import run_lock

    run = tmp_path / "busy"
    lock = run_lock.acquire(run, "--output")  # a live writer of that directory (another job)
    try:
        port = _port()
        got = _wait_all([_start(_cli(tmp_path, port, i, "--output", str(run)), _env(1), tmp_path) for i in (0, 1)],
                        timeout=240)  # fmt: skip
    finally:
        lock.release()
    (rc0, text0), (rc1, text1) = got
    assert rc0 == 2 and "is being written by" in text0 and "Traceback" not in text0, text0[-2000:]
    assert rc1 == 2 and "process 0 stopped: " in text1 and "Traceback" not in text1, text1[-2000:]
    # nobody at the coordinator's port: one line naming it, within the stated time
    t0 = time.monotonic()
    [(rc, text)] = _wait_all([_start(_cli(tmp_path, _port(), 1, "--output", str(tmp_path / "x"), "--join-timeout",
                                          "5"), _env(1), tmp_path)], timeout=120)  # fmt: skip
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert rc == 2 and lines[-1].startswith("error: process 1 of 2 could not join the job at the coordinator "
                                            "localhost:"), text[-2000:]  # fmt: skip
    assert time.monotonic() - t0 < 60


@pytest.mark.timeout(600)
def test_a_process_that_dies_ends_the_job_in_one_line(tmp_path):
    """One process SIGKILLed mid-run: the other ends at once (exit 3) with one line naming its place in the job
    and the coordinator, not a hang or the runtime's C++ abort trace."""
    run, port = tmp_path / "r", _port()

    def cli(i):  # a long run: it is still going when one process dies
        return [a if a != "train.num_timesteps=640" else "train.num_timesteps=64000" for a in
                _cli(tmp_path, port, i, "--output", str(run), "--join-timeout", "20")]  # fmt: skip

    procs = [_start(cli(i), _env(1), tmp_path) for i in (0, 1)]
    deadline = time.monotonic() + 400
    while time.monotonic() < deadline and len(csv_rows(run / "metrics.csv") if (run / "metrics.csv").exists() else
                                              []) < 1:  # fmt: skip
        assert all(p.poll() is None for p in procs), _wait_all(procs)[0][1][-2000:]
        time.sleep(0.5)
    os.killpg(procs[1].pid, signal.SIGKILL)
    t0 = time.monotonic()
    (rc, text), _ = _wait_all(procs, timeout=300)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert rc == 3 and lines[-1].startswith("error: process 0 of 2, coordinator localhost:"), text[-2000:]
    assert "another process of the job has died" in lines[-1] and "stack trace" not in text
    assert time.monotonic() - t0 < 240
