"""Fault injection at random moments: six sessions of a run killed with SIGKILL, each resumed, ending whole.

A file of its own, so that the suite's workers run it beside tests/test_faults.py.
"""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import JAX, OPTIMISED, ROOT, run_train
from test_faults import _whole


@pytest.mark.timeout(1500)
def test_six_kills_at_random_moments_then_resumed_to_the_same_end(tmp_path):
    """SIGKILL at a random moment of 6 sessions (inside calls, checkpoints, logs, the export), each resumed."""
    out, total = tmp_path / "run", 25600
    args = ["--config", "smoke", "--set", f"train.num_timesteps={total}", "--set", "train.log_every_steps=640",
            "--set", "train.checkpoint_every_steps=1280", "--set", "env.episode_length=40", *JAX,
            "--output", str(out)]  # fmt: skip
    rng = np.random.default_rng(7)
    kills = 0
    for _ in range(6):  # each session is a start (~15 s on 2 cores): six cover calls, checkpoints and logs
        cmd = [sys.executable, str(ROOT / "train.py"), *(args if not out.exists() else ["--resume", str(out)])]
        proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                env={**os.environ, **OPTIMISED})  # fmt: skip
        # the compile is over (the first session: its first checkpoint is written): kill while it works
        ready = "first call done" if out.joinpath("checkpoints").is_dir() else "checkpoint 1,280"
        for line in proc.stdout:
            if ready in line:
                break
        time.sleep(float(rng.uniform(0.0, 0.8)))
        proc.kill()
        kills += proc.wait(timeout=60) == -9
        proc.stdout.close()
        _whole(out)  # whatever the moment, every file that exists reads whole
    assert kills >= 5  # most sessions were still working when killed
    r = run_train(["--resume", str(out)], cwd=tmp_path, env=OPTIMISED)  # most of the run's steps: optimised
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    steps = _whole(out)
    assert steps == [640.0 * k for k in range(1, total // 640 + 1)]
    assert json.loads((out / "summary.json").read_text())["env_steps"] == total
