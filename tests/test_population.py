"""train.py's population (mjx_biped.population): members of other seeds trained together, the best kept; a
killed population resumes from its checkpoint; what a population cannot do is refused in one line."""

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT, csv_rows

SETS = ["population.members=2", "train.num_envs=8", "train.num_timesteps=2560", "train.eval_every_steps=1280",
        "train.eval_episodes=4", "env.episode_length=40", "train.log_every_steps=1280"]  # fmt: skip


def _train(*args, fault: str | None = None):
    env = {**os.environ, **({"MJX_BIPED_FAULT": fault} if fault else {})}
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], capture_output=True, text=True, env=env,
                          timeout=600)  # fmt: skip


def test_the_kept_member_is_the_best_evaluated_of_those_not_culled():
    from mjx_biped import load_config
    from mjx_biped.population import choose, member_seeds

    ev = lambda s, p=None: {"eval/success_rate": s, "eval/progress": p}  # noqa: E731
    finals = {"a": ev(0.9, 0.5), "b": ev(1.0), "c": ev(0.9, 0.8), "d": ev(float("nan"))}
    assert choose(finals, {}) == "b"
    assert choose(finals, {"b": {}}) == "c"  # success ties: progress decides
    assert choose({"x": {}, "y": {}}, {}) == "x"  # never evaluated: the first
    cfg = load_config("paper", [("train.seed", 8), ("population.members", 4)])
    assert member_seeds(cfg) == [8, 1008, 2008, 3008]
    assert member_seeds(load_config("paper", [("population.members", 1)])) == [0]  # one member: the run's seed
    assert member_seeds(load_config("paper")) == [0, 1000, 2000, 3000]  # the one command trains 4


@pytest.mark.timeout(900)
def test_a_population_killed_after_its_first_checkpoint_resumes_and_keeps_its_best(tmp_path):
    run = tmp_path / "pop"
    sets = [a for s in SETS for a in ("--set", s)]
    killed = _train("--config", "smoke", "--output", str(run), *sets, fault="call:2")
    assert killed.returncode == -9, killed.stdout[-2000:] + killed.stderr[-2000:]
    assert list((run / "population" / "checkpoints").glob("1280/files.sha256.json")), killed.stdout[-2000:]
    done = _train("--resume", str(run))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "resumed at 1.28k env steps/member" in done.stdout and "population of 2 x 2,560 env steps" in done.stdout
    assert "done: 2 members x 2,560 env steps in" in done.stdout
    summary = json.loads((run / "summary.json").read_text())["population"]
    assert summary["members"] == ["seed_0", "seed_1000"] and summary["chosen"] in summary["members"]
    chosen = run / "population" / summary["chosen"]
    for m in summary["members"]:  # each row once: the killed call's row was never written
        assert [int(float(r["env_steps"])) for r in csv_rows(run / "population" / m / "metrics.csv")] == [1280, 2560]
    assert (run / "metrics.csv").read_text() == (chosen / "metrics.csv").read_text()
    from mjx_biped.numpy_policy import NumpyPolicy

    kept, member = NumpyPolicy(run / "policy.npz"), NumpyPolicy(chosen / "policy.npz")
    assert kept.meta["population"]["chosen"] == summary["chosen"] and kept.meta["seed"] == summary["seed"]
    assert kept.meta["env_steps"] == 2560 and (run / "learning_curves.png").stat().st_size > 0
    for a, b in zip(kept.weights, member.weights):
        assert (a == b).all()
    # a resume may not change what the population trains
    again = _train("--resume", str(run), "--set", "population.members=3")
    assert again.returncode == 2 and "a population resumes as it started" in again.stderr


def test_what_a_population_cannot_do_is_refused_in_one_line(tmp_path):
    from mjx_biped import load_config
    from mjx_biped.config import ConfigError
    from mjx_biped.population import PopulationRun

    with pytest.raises(ConfigError, match="population.cull_at: shares of the budget"):
        load_config("smoke", [("population.cull_at", [0.75, 0.5])])
    cfg = load_config("navigate", [("population.members", 2)])
    with pytest.raises(ConfigError, match="first curriculum stage only"):
        PopulationRun(cfg, tmp_path / "a")
    cfg = load_config("paper", [("population.members", 2)])
    with pytest.raises(ConfigError, match="--init-from"):
        PopulationRun(cfg, tmp_path / "a", init_from=tmp_path)
    with pytest.raises(ConfigError, match="eval_every_steps"):
        PopulationRun(load_config("paper", [("population.members", 2), ("train.eval_every_steps", 0)]), tmp_path)
    import socket

    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    got = _train("--config", "paper", "--set", "population.members=2", "--output", str(tmp_path / "b"),
                 "--coordinator", f"localhost:{port}", "--num-processes", "1", "--process-id", "0")  # fmt: skip
    assert got.returncode == 2 and "a population trains in one process" in got.stderr, got.stderr[-2000:]


def test_the_replay_keeps_each_recipes_best_evaluated_seed_and_compares_it_with_one_run(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import population_replay

    study = tmp_path / "screen"
    study.mkdir()
    names = ["a/seed_0", "a/seed_1", "b/seed_0", "b/seed_1"]
    evals, paper = [0.2, 0.9, 0.5, 0.4], [0.0, 1.0, 0.6, 0.8]
    finals = [{"eval/success_rate": e} for e in evals]
    (study / "seeds.json").write_text(json.dumps({"members": names, "final": finals}))
    sets = lambda p: {"paper": {"rates": {"success": p}}, "moved": {"rates": {"success": p / 2}}}  # noqa: E731
    (study / "report.json").write_text(json.dumps({"members": [{"member": n, "sets": sets(p)} for n, p in
                                                               zip(names, paper)]}))  # fmt: skip
    (study / "config.yaml").write_text(
        "env: {scenario: {paper_destination: [3.0, 0.0]}}\ntrain: {num_timesteps: 100}\n"
    )
    # the logged evaluations: a/seed_0 far behind on progress at half the budget (the default rule stops it there)
    progress = {"a/seed_0": (0.1, 0.1), "a/seed_1": (0.8, 0.9), "b/seed_0": (0.5, 0.6), "b/seed_1": (0.4, 0.6)}
    for name, (half, end) in progress.items():
        (study / name).mkdir(parents=True)
        lines = ["env_steps,eval/success_rate,eval/progress", f"50,0.0,{half}", f"100,0.0,{end}"]
        (study / name / "metrics.csv").write_text("\n".join(lines) + "\n")
    rows = population_replay.replay(study)
    assert [(r["recipe"], r["kept"]) for r in rows] == [("a", "a/seed_1"), ("b", "b/seed_0")]
    assert rows[0]["mean"] == {"paper": 0.5, "moved": 0.25} and rows[1]["worst"]["paper"] == 0.6
    assert rows[0]["stopped"] == {"a/seed_0": 50} and rows[0]["saved"] == 0.25 and rows[1]["stopped"] == {}
    assert rows[0]["kept_culling"] == "a/seed_1"
    assert population_replay.main([str(study), "--no-results"]) == 0
    out = capsys.readouterr().out
    assert "kept 0.80 on average, of a single run 0.60" in out and "within 0.1 of it, in 1 of 2" in out
    assert "12% of the budget saved on average and the same member kept in 2 of 2" in out


@pytest.mark.timeout(600)
def test_the_librarys_train_runs_a_population_by_the_same_rules(tmp_path):
    from mjx_biped import load_config, train
    from mjx_biped.config import ConfigError
    from mjx_biped.numpy_policy import NumpyPolicy

    cfg = load_config("smoke", [*SETS, "train.num_timesteps=1280"])
    got = train(cfg, output=tmp_path / "lib", verbose=False)
    assert got.env_steps == 1280 and got.policy_path == tmp_path / "lib" / "policy.npz"
    assert NumpyPolicy(got.policy_path).meta["population"]["members"] == ["seed_0", "seed_1000"]
    with pytest.raises(ConfigError, match="already holds a run"):
        train(cfg, output=tmp_path / "lib", verbose=False)


@pytest.mark.timeout(600)
def test_a_stopped_population_keeps_its_member_by_the_last_evaluation_not_the_last_row(tmp_path, monkeypatch):
    """SIGTERM inside the third call (evaluations at 2560 and at the end only): the run stops at 3840 with a last
    row that holds no evaluation, and the member is chosen, and its choice recorded, by the evaluation at 2560."""
    import signal

    from mjx_biped import faults, load_config
    from mjx_biped.population import PopulationRun

    def point(name, detail=""):  # after the third call's device work, before its row
        if name == "call" and detail == "2560":
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(faults, "point", point)
    cfg = load_config("smoke", [*SETS, "train.num_timesteps=5120", "train.eval_every_steps=2560"])
    got = PopulationRun(cfg, tmp_path / "p", verbose=False).run()
    assert got.stopped == "SIGTERM" and got.env_steps == 3840 and got.members == 2
    record = json.loads((tmp_path / "p" / "summary.json").read_text())["population"]
    assert all(v["at_env_steps"] == 2560 and v["eval_success"] is not None for v in record["last_evaluation"].values())
    assert (
        "eval/success_rate" not in got.metrics or got.metrics["eval/success_rate"] != got.metrics["eval/success_rate"]
    )
