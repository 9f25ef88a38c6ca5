"""One writer per run directory (mjx_biped.run_lock): a second one is refused in one line, the lock goes with
its holder, and an unfinished first checkpoint says what it is."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from conftest import JAX, OPTIMISED, ROOT, csv_rows, run_train

pytestmark = pytest.mark.timeout(600)

HOLD = (
    "import sys, time; from mjx_biped import run_lock; run_lock.acquire(sys.argv[1]); print('held', flush=True); "
    "time.sleep(120)"
)


def test_a_second_writer_is_refused_naming_the_holder_and_a_killed_holder_leaves_no_lock(tmp_path):
    from mjx_biped import run_lock

    run = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(run_lock.RunInUse) as e:
            run_lock.acquire(run)
        msg = str(e.value)
        assert f"pid {holder.pid} on " in msg and "since" in msg and "\n" not in msg and msg.startswith("--output: ")
        holder.send_signal(signal.SIGKILL)  # no clean-up: the kernel drops the lock with the process
        holder.wait(timeout=30)
    finally:
        if holder.poll() is None:
            holder.kill()
    lock = run_lock.acquire(run)  # the file is still there; the lock is not
    assert (run / run_lock.LOCK_FILE).is_file()
    with pytest.raises(run_lock.RunInUse):
        run_lock.acquire(run)  # in one process too: a lock per open file
    lock.release()
    run_lock.acquire(run).release()


def test_a_failed_start_leaves_no_directory_it_made(tmp_path):
    from mjx_biped import run_lock

    lock = run_lock.acquire(tmp_path / "new")
    lock.release(remove_new=True)
    assert not (tmp_path / "new").exists()
    (tmp_path / "kept").mkdir()
    run_lock.acquire(tmp_path / "kept").release(remove_new=True)
    assert (tmp_path / "kept").is_dir()


@pytest.mark.timeout(900)
def test_a_concurrent_resume_is_refused_while_the_run_goes_on_and_ends_whole(tmp_path):
    out = tmp_path / "run"
    sets = ["train.num_timesteps=40000", "train.log_every_steps=640", "env.episode_length=40", *JAX[1::2]]
    args = ["--config", "smoke", "--output", str(out), *[a for s in sets for a in ("--set", s)]]
    first = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             env={**os.environ, **OPTIMISED})  # fmt: skip
    lines = []
    try:
        for line in first.stdout:
            lines.append(line)
            if "first call done" in line:
                break
        again = run_train(["--resume", str(out)], cwd=tmp_path, timeout=300)
        fresh = run_train(["--config", "smoke", "--output", str(out)], cwd=tmp_path, timeout=300)
        running = first.poll() is None
        rest, _ = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert running, "the first run ended before the second writer came: nothing was tested"
    assert again.returncode == 2 and again.stdout == ""
    err = again.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: --resume: {out} is being written by pid {first.pid} on ")
    assert fresh.returncode == 2 and len(fresh.stderr.strip().splitlines()) == 1
    assert first.returncode == 0, "".join(lines) + rest
    steps = [float(r["env_steps"]) for r in csv_rows(out / "metrics.csv")]
    assert steps == sorted(set(steps)) and steps[-1] >= 40000  # one writer: no row twice


def test_a_run_stopped_in_its_first_checkpoint_says_so_on_resume(tmp_path, smoke_run):
    import shutil

    run, _ = smoke_run
    out = tmp_path / "run"
    (out / "checkpoints" / "3840.orbax-checkpoint-tmp-1797862011").mkdir(parents=True)
    shutil.copy(run / "config.yaml", out / "config.yaml")
    r = run_train(["--resume", str(out)], cwd=tmp_path)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert "3840.orbax-checkpoint-tmp-1797862011, unfinished" in err[0] and "not resumable" in err[0]


def test_a_seed_study_takes_the_lock_too(tmp_path, paper_cfg):
    from mjx_biped import run_lock
    from mjx_biped.seeds import train_seeds

    lock = run_lock.acquire(tmp_path / "study")
    try:
        with pytest.raises(run_lock.RunInUse, match=f"pid {os.getpid()} "):
            train_seeds(paper_cfg, [0, 1], tmp_path / "study", verbose=False)
    finally:
        lock.release()


def test_readers_work_on_a_run_that_is_being_written(tmp_path, smoke_run):
    """The lock is the writers': exporting a live run's latest checkpoint (or evaluating it) is not refused."""
    import shutil

    from mjx_biped import export, run_lock

    run = tmp_path / "live"
    shutil.copytree(smoke_run[0], run)
    lock = run_lock.acquire(run)  # a writer holds it (a second acquire, even in this process, is refused)
    try:
        assert export.main([str(run), "-o", str(tmp_path / "policy.npz")]) == 0
        assert (tmp_path / "policy.npz").is_file()
    finally:
        lock.release()
