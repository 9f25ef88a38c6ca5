"""Every bad input a user can give the four commands: one line on stderr naming it, exit code 2, and
nothing written or run first."""

import json
import subprocess
import sys

import pytest
from conftest import ROOT

POLICY = ROOT / "assets" / "policies" / "paper_scratch_83M.npz"


def _run(args, tmp_path, timeout=120):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=tmp_path)
    lines = [line for line in r.stderr.strip().splitlines() if line.strip()]
    return r, lines


def _one_line(r, lines, *needles):
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr[-2000:]
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _scenario(tmp_path, text):
    f = tmp_path / "s.json"
    f.write_text(text)
    return str(f)


@pytest.mark.parametrize(
    "content, needles",
    [
        ("[1, 2]", ["s.json", "top level must be a JSON object"]),
        ('{"obstacles_xy": [[1, 0]]}', ["s.json", "'goal_xy' is missing"]),
        ('{"goal_xy": [1, 2, 3]}', ["s.json", "'goal_xy' must be [x, y]", "got shape [3]"]),
        ('{"goal_xy": [1, 2], "obstacles_xy": [[1, 0]], "obstacle_radius": [0.1, 0.2]}', ["'obstacle_radius'"]),
        ('{"goal_xy": [1, 2], "obstacle_radius": [-1]', ["s.json", "not valid JSON", "line 1"]),
        ('{"goal_xy": [1, 2], "speed": 3}', ["unknown field 'speed'"]),
        ('{"goal_xy": [1, 2], "obstacles_xy": [[0, 1], [1, 1], [2, 1], [3, 1], [4, 1]]}',
         ["5 obstacles", "4 obstacle slots"]),
        ('{"goal_xy": [1.05, 0], "obstacles_xy": [[1, 0]]}',
         ["s.json", "the destination [1.05, 0.0] is 0.05 m from the centre of obstacle 0", "cannot reach it"]),
        ('{"goal_xy": [3, 0], "obstacles_xy": [[0.25, 0]]}', ["the start [0.0, 0.0] is 0.25 m", "cannot stand there"]),
    ],
)  # fmt: skip
def test_rollout_scenario_files(tmp_path, content, needles):
    r, lines = _run(["-m", "mjx_biped.rollout", "--policy", str(POLICY), "--scenario", _scenario(tmp_path, content)],
                    tmp_path)  # fmt: skip
    _one_line(r, lines, *needles)
    assert "episode 0" not in r.stdout


def test_documented_scenario_examples_load():
    from mjx_biped import scenario as scenario_lib

    readme = (ROOT / "configs" / "scenarios" / "README.md").read_text()
    for field in scenario_lib.SCENARIO_FIELDS:
        assert f"`{field}`" in readme, field
    files = sorted((ROOT / "configs" / "scenarios").glob("*.json"))
    assert len(files) >= 3
    for f in files:
        sc = scenario_lib.load_scenario_file(f, 4)
        assert sc.obstacles_xy.shape == (4, 2) and f.name in readme


@pytest.mark.parametrize(
    "args, needles",
    [
        (["--seed", "-1"], ["--seed must be >= 0"]),
        (["--episodes", "0"], ["--episodes must be >= 1"]),
        (["--episodes", "two"], ["--episodes", "invalid int value"]),
        (["--scenario", "nowhere"], ["--scenario must be paper, random or a JSON scenario file"]),
        (["--video", "missing/ep.mp4"], ["folder missing does not exist"]),
        (["--video", "ep.avi"], ["must end in .mp4"]),
        (["--perturb-set", "friction=[1.2,0.5]"], ["perturb.friction: must be (low, high) with low <= high"]),
        (["--perturb-set", "wind=3"], ["perturb.wind: unknown key"]),
    ],
)
def test_rollout_arguments(tmp_path, args, needles):
    r, lines = _run(["-m", "mjx_biped.rollout", "--policy", str(POLICY), *args], tmp_path)
    _one_line(r, lines, *needles)


def test_not_a_policy_file(tmp_path):
    import numpy as np

    np.savez(tmp_path / "other.npz", x=np.array([object()], dtype=object))
    (tmp_path / "text.npz").write_text("hello")
    for f in ("other.npz", "text.npz"):
        r, lines = _run(["-m", "mjx_biped.rollout", "--policy", str(tmp_path / f)], tmp_path)
        _one_line(r, lines, f, "is not a policy file")
        assert "allow_pickle" not in r.stderr


@pytest.mark.parametrize(
    "args, needles",
    [
        (["--seed", "-3"], ["--seed and --noise-seeds must be >= 0"]),
        (["--noise-seeds", "5", "-1"], ["--seed and --noise-seeds must be >= 0"]),
        (["--random-obstacles", "lots"], ["--random-obstacles must be a number >= 0 or 'training'"]),
        (["--magnitudes", "0,-1"], ["--magnitudes must be numbers >= 0"]),
        (["--layouts-set", "lateral_rang=1"], ["lateral_rang", "unknown key"]),
    ],
)
def test_evaluate_arguments(tmp_path, args, needles):
    r, lines = _run(["-m", "mjx_biped.evaluate", "--policy", str(POLICY), "--output", "ev", *args], tmp_path)
    _one_line(r, lines, *needles)
    assert not (tmp_path / "ev").exists()


def test_outputs_that_are_files(tmp_path):
    (tmp_path / "afile").write_text("x")
    r, lines = _run(["-m", "mjx_biped.evaluate", "--policy", str(POLICY), "--output", "afile"], tmp_path)
    _one_line(r, lines, "--output", "afile is a file")
    r, lines = _run([str(ROOT / "train.py"), "--config", "smoke", "--output", "afile/run"], tmp_path)
    _one_line(r, lines, "--output", "not a writable directory")
    r, lines = _run([str(ROOT / "train.py"), "--config", "smoke", "--output", "afile"], tmp_path)
    _one_line(r, lines, "--output", "is a file")
    r, lines = _run(["-m", "mjx_biped.export", str(tmp_path), "-o", "afile/p.npz"], tmp_path)
    _one_line(r, lines, "--output", "is a file")
    r, lines = _run(["-m", "mjx_biped.export", str(tmp_path), "-o", "."], tmp_path)
    _one_line(r, lines, "--output", "is a directory")


@pytest.mark.timeout(120)
def test_a_reader_that_stops_early_ends_the_command_without_a_traceback(tmp_path):
    """`rollout ... | head -1`: the closed pipe ends the command with 141 (as SIGPIPE would), stderr empty."""
    proc = subprocess.Popen([sys.executable, "-m", "mjx_biped.rollout", "--policy", str(POLICY), "--episodes", "3"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout.readline().startswith("episode 0:")
        proc.stdout.close()
        err = proc.stderr.read()
        assert proc.wait(timeout=60) == 141, err[-2000:]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert err == ""


def test_train_arguments(tmp_path):
    (tmp_path / "empty").mkdir()
    for args, needle in ((["--seed", "-1"], "train.seed: must be >= 0"), (["--num-envs", "x"], "--num-envs"),
                         (["--resume", "nowhere"], "not a run directory"),
                         (["--init-from", str(POLICY)], "is a file; it takes a run directory"),
                         (["--init-from", "nowhere"], "nowhere does not exist"),
                         (["--init-from", "empty", "--output", "run"], "no checkpoint found in")):  # fmt: skip
        r, lines = _run([str(ROOT / "train.py"), "--config", "smoke", *args], tmp_path)
        _one_line(r, lines, needle)
    assert not (tmp_path / "run").exists()


def test_step_counts_round_to_whole_iterations_and_json_has_no_nan(smoke_run, tmp_path):
    out, stdout = smoke_run
    assert "train.num_timesteps 2,500 rounds up to whole iterations: 2,560 env steps (4 iterations of 640)" in stdout
    assert "[100.0%] 2.56k/2.56k steps" in stdout and "4 calls" in stdout and "1 iteration/call" in stdout
    json.loads((out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config", "smoke", "--output", "zero",
                        "--num-timesteps", "0"], capture_output=True, text=True, timeout=600, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert "0 iterations in all" in r.stdout
    json.loads((tmp_path / "zero" / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(c))


def test_gpu_sized_config_on_a_cpu_says_so_first(tmp_path):
    """The paper config on a CPU (a population of 4): an estimate from the measured CPU rate and the smoke config,
    before the compile."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--output", "paper"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if "compiling" in line:
                break
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        proc.wait(timeout=120)
        assert time.monotonic() - t0 < 60
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines)
    assert "warning: 4 members x 130.00M env steps with 2,048 envs on a CPU take about" in text, text
    assert "--config smoke" in text
    assert text.index("warning:") < text.index("compiling")
