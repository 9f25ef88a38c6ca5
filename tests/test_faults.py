"""Fault injection: a run killed at each kind of point, and one whose disk fills, resumes to the same end."""

import json

import numpy as np
import pytest
from conftest import JAX, csv_rows, run_train

ARGS = ["--config", "smoke", "--set", "train.num_timesteps=5120", "--set", "train.log_every_steps=640",
        "--set", "train.checkpoint_every_steps=1280", "--set", "train.keep_checkpoints=3",
        "--set", "env.episode_length=40", *JAX]  # fmt: skip
# (fault, what it hits): a call, a checkpoint's file list, a file's rename, the export, a full disk
FAULTS = [("call:3", "a finished call"), ("checkpoint:1", "orbax done, file list not"),
          ("write@policy.npz:1", "the export's rename"), ("write:3:enospc", "a full disk")]  # fmt: skip


def _whole(out):
    """Every file of the run directory reads: config, metrics (unique, sorted), summary, policy."""
    steps = [float(r["env_steps"]) for r in csv_rows(out / "metrics.csv")]
    assert steps == sorted(set(steps)), steps
    assert (out / "config.yaml").read_text().strip()
    if (out / "summary.json").exists():
        json.loads((out / "summary.json").read_text())
    if (out / "policy.npz").exists():
        from mjx_biped.numpy_policy import NumpyPolicy

        NumpyPolicy(out / "policy.npz")
    return steps


@pytest.mark.timeout(1500)
def test_killed_at_every_kind_of_point_and_a_full_disk_then_resumed(tmp_path):
    out = tmp_path / "run"
    reached = []
    for i, (fault, what) in enumerate(FAULTS):
        args = ARGS + ["--output", str(out)] if i == 0 else ["--resume", str(out)]
        r = run_train(args, cwd=tmp_path, env={"MJX_BIPED_FAULT": fault})
        if fault.endswith("enospc"):
            assert r.returncode == 2, (what, r.returncode, r.stderr[-2000:])
            lines = [x for x in r.stderr.strip().splitlines() if x.strip()]
            assert lines[-1].startswith("error: could not write the run's files:") and "No space left" in lines[-1]
            assert "Traceback" not in r.stderr, r.stderr[-3000:]
        else:
            assert r.returncode == -9, (what, r.returncode, r.stdout[-1500:], r.stderr[-2000:])
        reached.append(_whole(out)[-1] if (out / "metrics.csv").exists() else 0.0)
    r = run_train(["--resume", str(out)], cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    steps = _whole(out)
    assert steps[-1] == 5120 and steps == [640.0 * k for k in range(1, 9)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] == 5120 and len(summary["sessions"]) >= 3
    assert not list(out.glob(".*.partial-*")), "a killed writer's temporary file was left behind"
    assert np.all(np.diff(reached) >= 0), reached  # no kill or full disk lost what an earlier session had written
