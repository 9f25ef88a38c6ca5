"""The trainer's run loop: a shorter last call, success marks kept across a resume, physics notes."""

import json

import numpy as np
import pytest


def _fake_eval(successes):
    """An evaluation that reports the given success rates in turn (the smoke policy never arrives)."""
    it = iter(successes)

    def build(self):
        def evaluate(params, key, task):
            s = next(it)
            return {"success": s, "collision": 0.0, "fall": 1.0 - s, "timeout": 0.0, "reached": s,
                    "return": 1.0, "length": 40.0}  # fmt: skip

        return evaluate

    return build


@pytest.mark.timeout(900)
def test_last_call_is_shorter_and_success_marks_survive_a_resume(tmp_path, monkeypatch):
    from mjx_biped import load_config
    from mjx_biped.training import Trainer

    out = tmp_path / "run"
    # 3 iterations of 640 env steps, 2 per call: the second call runs 1 (a traced count, no second program);
    # calls by env steps alone (call_seconds 0: the first call is not cut to one iteration)
    cfg = load_config("smoke", ["train.num_timesteps=1920", "train.log_every_steps=1280", "train.eval_every_steps=640",
                                "env.episode_length=40", "train.checkpoint_every_steps=640",
                                "env.sim.impl=jax", "train.call_seconds=0"])  # fmt: skip
    monkeypatch.setattr(Trainer, "_build_eval", _fake_eval([0.6, 0.93]))
    result = Trainer(cfg, out, verbose=False, export=False).run()
    assert [r["env_steps"] for r in result.history] == [1280.0, 1920.0] and result.env_steps == 1920
    marks = json.loads((out / "summary.json").read_text())["eval_success_first_reached"]
    assert set(marks) == {"0.5", "0.9"}
    assert marks["0.5"]["env_steps"] == 1280 and marks["0.9"]["env_steps"] == 1920
    # the optimizer took exactly 3 iterations of updates (4 minibatches x 2 epochs each): the last call ran 1
    import orbax.checkpoint as ocp

    def opt_count(step):
        mngr = ocp.CheckpointManager((out / "checkpoints").resolve(),
                                     options=ocp.CheckpointManagerOptions(read_only=True))  # fmt: skip
        tree = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore()))["state"]
        return int(np.max([np.max(x) for x in _counts(tree["optimizer"])]))

    assert opt_count(1920) == 3 * 4 * 2
    # a resume keeps the first times (a later, higher success adds 0.95, moves none of the others)
    cfg2 = load_config("smoke", ["train.num_timesteps=3200", "train.log_every_steps=1280", "train.eval_every_steps=640",
                                 "env.episode_length=40", "env.sim.impl=jax", "train.call_seconds=0"])  # fmt: skip
    monkeypatch.setattr(Trainer, "_build_eval", _fake_eval([0.97, 0.99]))
    Trainer(cfg2, out, resume=True, verbose=False, export=False).run()
    again = json.loads((out / "summary.json").read_text())["eval_success_first_reached"]
    assert {k: again[k] for k in marks} == marks and again["0.95"]["env_steps"] == 3200


@pytest.mark.timeout(600)
def test_calls_sized_by_time_log_after_one_iteration_then_as_many_as_fit(tmp_path):
    """train.call_seconds: the first call runs one iteration, each later one as many as fit the seconds at the
    measured rate (here too few for two: one each), never more than log_every_steps; the same env steps."""
    from mjx_biped import load_config
    from mjx_biped.training import Trainer

    sets = ["train.num_timesteps=1920", "train.log_every_steps=1920", "env.episode_length=40", "env.sim.impl=jax",
            "train.eval_every_steps=0"]  # fmt: skip
    timed = Trainer(load_config("smoke", [*sets, "train.call_seconds=0.001"]), tmp_path / "a", verbose=False,
                    export=False).run()  # fmt: skip
    assert [r["env_steps"] for r in timed.history] == [640.0, 1280.0, 1920.0]
    whole = Trainer(load_config("smoke", [*sets, "train.call_seconds=0"]), tmp_path / "b", verbose=False,
                    export=False).run()  # fmt: skip
    assert [r["env_steps"] for r in whole.history] == [1920.0]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["steady_sps"] > 0 and summary["compile_estimate_s"] is not None


def _counts(opt_state):
    """Every integer leaf of an optax state (the step counts)."""
    import jax

    return [np.asarray(x) for x in jax.tree.leaves(opt_state) if np.issubdtype(np.asarray(x).dtype, np.integer)]


def test_physics_limits_are_said_once_each_with_their_rate():
    from mjx_biped import load_config
    from mjx_biped.training import Trainer

    said = []
    stub = type("T", (), {"cfg": load_config("paper"), "_log": lambda self, m: said.append(m)})()
    warned = set()
    row = {"physics/solver_limit": 0.031, "physics/linesearch_limit": 0.0, "physics/buffer_overflow": 0.002}
    Trainer._warn_physics(stub, row, warned)
    Trainer._warn_physics(stub, {**row, "physics/solver_limit": 0.5}, warned)
    assert len(said) == 2, said
    note = next(m for m in said if "solver" in m)
    assert note.startswith("note: ") and "4-iteration budget" in note and "3.1% of control steps" in note
    warn = next(m for m in said if "buffers" in m)
    assert warn.startswith("warning: ") and "naconmax" in warn and "0.2%" in warn
    Trainer._warn_physics(stub, {"physics/linesearch_limit": 0.01}, warned)
    assert len(said) == 3 and "ls_iterations" in said[-1]
