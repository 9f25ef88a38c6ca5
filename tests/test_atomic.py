"""Files written whole or not at all, and a resume that survives a damaged newest checkpoint (and logs honestly)."""

import math
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, csv_rows
from conftest import run_train as _train

from mjx_biped import atomic

pytestmark = pytest.mark.timeout(900)

# writes 'new' into the target in chunks, slowly, so that it can be killed halfway
SLOW_WRITER = """
import sys, time
from mjx_biped import atomic
with atomic.open_for_replace(sys.argv[1], "w") as f:
    for i in range(400):
        f.write("new " * 1000)
        f.flush()
        time.sleep(0.01)
"""


def test_a_writer_killed_halfway_leaves_the_last_good_file(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")
    proc = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(target)], cwd=ROOT)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(p.stat().st_size > 20_000 for p in tmp_path.glob(".summary*")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert target.read_text() == "old"  # not a truncated 'new new ne'
    partial = list(tmp_path.glob(".summary.json.partial-*"))
    assert len(partial) == 1 and partial[0].stat().st_size > 20_000  # it was killed while writing
    atomic.write_text(target, "next")
    assert target.read_text() == "next" and not list(tmp_path.glob(".summary*"))  # the leftover is gone


def test_an_error_while_writing_changes_nothing(tmp_path):
    target = tmp_path / "policy.npz"
    atomic.write_with(target, lambda f: np.savez_compressed(f, a=np.arange(3)))
    with pytest.raises(RuntimeError):
        atomic.write_with(target, lambda f: (f.write(b"PK\x03\x04half"), (_ for _ in ()).throw(RuntimeError("full"))))
    with np.load(target) as z:
        np.testing.assert_array_equal(z["a"], np.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["policy.npz"]


def _damage(ckpt_dir):
    """Truncate the largest data file of one checkpoint (the arrays), as a full disk or a torn copy would."""
    data = max((p for p in (ckpt_dir / "state").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    with open(data, "r+b") as f:
        f.truncate(data.stat().st_size // 10)


def test_resume_skips_a_damaged_newest_checkpoint_and_continues(smoke_run, tmp_path):
    origin, _ = smoke_run
    run = tmp_path / "run"
    shutil.copytree(origin, run)
    ckdir = run / "checkpoints"
    steps = sorted(int(p.name) for p in ckdir.iterdir() if p.name.isdigit())
    assert len(steps) >= 2, steps
    _damage(ckdir / str(steps[-1]))
    total = steps[-1] + 640
    r = _train(["--resume", str(run), "--no-export", "--num-timesteps", str(total)], cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert f"warning: skipping checkpoint {steps[-1]:,}: " in r.stdout
    assert f"resumed {ckdir} at {steps[-2]:,} env steps" in r.stdout
    assert (run / "damaged_checkpoints" / str(steps[-1])).is_dir()  # kept for a look, out of the way
    final = sorted(int(p.name) for p in ckdir.iterdir() if p.name.isdigit())
    assert final[-1] == total and "Traceback" not in r.stderr
    rows = csv_rows(run / "metrics.csv")
    steps_logged = [float(row["env_steps"]) for row in rows]
    assert steps_logged == sorted(set(steps_logged)) and steps_logged[-1] == total  # on from the intact one
    # and honestly: until every env has finished an episode begun after the resume (2 x 40 steps x 16 envs),
    # the episode columns are blank, not the false dip of the short episodes alone
    settled = steps[-2] + 2 * 40 * 16
    after = [row for row in rows if float(row["env_steps"]) > steps[-2]]
    blank = [math.isnan(float(row["episode/return"])) for row in after]
    assert after and blank == [float(row["env_steps"]) <= settled for row in after] and not blank[-1]
    assert f"episode statistics from {settled:,} env steps on" in r.stdout

    # nothing intact: one line and exit 2, nothing moved
    for s in final:
        _damage(ckdir / str(s))
    r = _train(["--resume", str(run), "--no-export", "--num-timesteps", str(total + 640)], cwd=tmp_path)
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-3000:]
    errors = [line for line in (r.stdout + r.stderr).splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(
        f"error: no intact checkpoint in {ckdir}: none of {len(final)} checkpoints restores (the newest: checkpoint "
    )
    assert "Traceback" not in r.stderr and sorted(int(p.name) for p in ckdir.iterdir()) == final


def test_checkpoint_manifest_names_the_damaged_file(smoke_run, tmp_path):
    from mjx_biped import checkpoint as ckpt

    origin, _ = smoke_run
    step_dir = max((p for p in (origin / "checkpoints").iterdir() if p.name.isdigit()), key=lambda p: int(p.name))
    copy = tmp_path / step_dir.name
    shutil.copytree(step_dir, copy)
    ckpt.verify(copy)  # intact
    data = max((p for p in (copy / "state").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    data.write_bytes(data.read_bytes()[:-1] + b"x")  # same size, other contents
    with pytest.raises(ckpt.CheckpointError, match=f"{data.relative_to(copy)} has other contents"):
        ckpt.verify(copy)
    data.unlink()
    with pytest.raises(ckpt.CheckpointError, match="is missing"):
        ckpt.verify(copy)
    (copy / ckpt.MANIFEST).unlink()
    ckpt.verify(copy)  # a checkpoint from before manifests: orbax's reading is the check
