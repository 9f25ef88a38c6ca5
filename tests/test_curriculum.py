"""Curriculum: stages by steps and by evaluation success, traced task values, logs, resume."""

import json

import numpy as np
import pytest
from conftest import csv_rows, run_train

from mjx_biped import load_config
from mjx_biped.config import config_from_dict
from mjx_biped.curriculum import Curriculum

STAGES = [
    {"name": "near", "set": {"reward.goal_k": 0.3, "scenario.obstacle_count": [0, 1]}, "max_steps": 1280},
    {"name": "far", "set": {"scenario.obstacle_count": [2, 4], "scenario.start_heading_deg": 90,
                            "reward.termination_penalty": -500.0}, "success": 0.5,
     "min_steps": 640, "max_steps": 100000},
    {"name": "all", "set": {"reward.goal_k": 0.9}},
]  # fmt: skip


def _cfg(**train):
    env = {"obs_mode": "relative", "scenario": {"kind": "random"}}
    return config_from_dict({"env": env, "train": {"eval_every_steps": 640, **train}, "curriculum": {"stages": STAGES}})


def test_stages_end_by_steps_or_by_evaluation_after_min_steps():
    cur = Curriculum(_cfg())
    assert cur.describe() == "stage 1/3 near" and float(cur.task()["reward"]["goal_k"]) == pytest.approx(0.3)
    assert not cur.update(640, None) and cur.update(1280, None)  # max_steps of stage 1
    assert cur.stage_start == 1280
    assert not cur.update(1600, 0.9)  # success, but min_steps not yet spent
    assert not cur.update(2560, 0.4)  # spent, success too low
    assert not cur.update(2560, None)  # no evaluation this call
    assert cur.update(2560, 0.6)
    task = cur.task()
    # later stages keep what earlier ones set
    np.testing.assert_allclose(task["scenario"]["obstacle_count"], [2, 4])
    assert float(task["reward"]["goal_k"]) == pytest.approx(0.9)
    assert float(task["scenario"]["start_heading_deg"]) == 90.0
    assert not cur.update(10**9, 1.0)  # the last stage lasts
    row = cur.row()
    assert row["curriculum/stage"] == 2.0 and row["curriculum/scenario.obstacle_count[1]"] == 4.0
    again = Curriculum(_cfg())
    again.restore(cur.to_meta())
    assert (again.stage, again.stage_start) == (2, 2560)


def test_a_run_may_start_at_a_later_stage_and_a_resume_keeps_its_own():
    from mjx_biped.config import ConfigError

    late = config_from_dict({"train": {"eval_every_steps": 640}, "curriculum": {"stages": STAGES, "start_stage": 2}})
    cur = Curriculum(late)
    assert cur.describe() == "stage 2/3 far" and cur.stage_start == 0
    np.testing.assert_allclose(cur.task()["scenario"]["obstacle_count"], [2, 4])
    assert float(cur.task()["reward"]["goal_k"]) == pytest.approx(0.3)  # from stage 1
    cur.restore({"stage": 0, "stage_start": 0})  # a resume: its checkpoint's stage wins
    assert cur.stage == 0
    for bad, message in ((0, "must be in 1..3"), (4, "must be in 1..3")):
        with pytest.raises(ConfigError, match=message) as e:
            config_from_dict({"curriculum": {"stages": STAGES, "start_stage": bad}})
        assert e.value.field == "curriculum.start_stage"
    with pytest.raises(ConfigError, match="needs stages"):
        config_from_dict({"curriculum": {"start_stage": 2}})


def test_a_checkpoint_written_as_its_stage_begins_exports_the_stage_it_trained_in():
    """The stage change is saved with the call's checkpoint, before any training in the new stage."""
    from mjx_biped.curriculum import trained_stage
    from mjx_biped.export import checkpoint_stage_config, provenance_of

    cfg = _cfg()
    cur = Curriculum(cfg)
    assert cur.update(1280, None)
    at_change = {"env_steps": 1280, "curriculum": cur.to_meta()}
    later = {"env_steps": 1920, "curriculum": cur.to_meta()}
    assert (trained_stage(at_change), trained_stage(later), trained_stage({"env_steps": 5})) == (0, 1, None)
    assert checkpoint_stage_config(cfg, at_change).env.scenario.obstacle_count == (0, 1)
    assert checkpoint_stage_config(cfg, later).env.scenario.obstacle_count == (2, 4)
    assert provenance_of(at_change)["curriculum_stage"] == {"stage": 1, "stage_start": 1280, "name": "far",
                                                            "trained_stage": 0}  # fmt: skip
    # the first stage begins at 0 env steps: its checkpoints are of that stage
    assert trained_stage({"env_steps": 0, "curriculum": {"stage": 0, "stage_start": 0}}) == 0


def test_task_values_reach_the_env_without_recompiling():
    """The env reads reward and layout values from its state: changing them changes episodes, not code."""
    import jax
    import jax.numpy as jnp

    from mjx_biped.env import BipedEnv

    cfg = load_config("navigate")
    env = BipedEnv(cfg)
    traces = []

    def reset(key, task):
        traces.append(1)
        return env.reset(key, task=task)

    reset = jax.jit(jax.vmap(reset, in_axes=(0, None)))
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    cur = Curriculum(cfg)
    counts, headings = [], []
    for stage in range(3):
        cur.stage = stage
        s = reset(keys, jax.tree.map(jnp.asarray, cur.task()))
        counts.append(np.asarray(s.scenario.obstacle_active).sum(-1).max())
        goal = np.asarray(s.scenario.goal_xy)
        off = np.asarray(s.scenario.start_yaw) - np.arctan2(goal[:, 1], goal[:, 0])
        headings.append(np.abs(np.angle(np.exp(1j * off))).max())
    assert len(traces) == 1  # one trace for all three stages
    assert counts[0] <= 2 < counts[1] and headings[0] <= np.deg2rad(30) + 1e-4 < headings[2]
    # the reward reads its shaping from the state too: one compiled step serves both values
    s = jax.jit(env.reset)(jax.random.PRNGKey(1))
    sharp = jax.tree.map(lambda x: x, s.task)  # new dicts, the same leaves
    sharp["reward"]["goal_k"] = jnp.asarray(3.0, jnp.float32)
    step_traces = []

    def step(state, action):
        step_traces.append(1)
        return env.step(state, action)

    step = jax.jit(step)
    a = step(s, jnp.zeros(12))
    b = step(s.replace(task=sharp), jnp.zeros(12))
    assert len(step_traces) == 1
    d = float(a.metrics["distance_to_goal"])
    assert float(a.metrics["goal"]) == pytest.approx(0.95 * np.exp(-cfg.env.reward.goal_k * d), rel=1e-5)
    assert float(b.metrics["goal"]) == pytest.approx(0.95 * np.exp(-3.0 * d), rel=1e-5)


@pytest.mark.timeout(1500)
def test_curriculum_run_logs_stages_evaluates_and_resumes_in_its_stage(smoke_run, tmp_path):
    import yaml

    # the smoke run's env and networks (conftest's TINY): after it, its training step loads from the cache
    far = {**STAGES[1], "set": {**STAGES[1]["set"], "reward.start_weight": -50.0}}  # pays every step near the start
    cfg_path = tmp_path / "cur.yaml"
    cfg_path.write_text(yaml.safe_dump({
        "base": "smoke", "env": {"episode_length": 40, "sim": {"impl": "jax"}},
        "curriculum": {"stages": [STAGES[0], far, STAGES[2]]},
        "train": {"num_timesteps": 1920, "log_every_steps": 640, "checkpoint_every_steps": 640,
                  "eval_every_steps": 640, "eval_episodes": 4},
    }))  # fmt: skip
    out = tmp_path / "run"
    r = run_train(["--config", str(cfg_path), "--output", str(out)], cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "curriculum: stage 1/3 near" in r.stdout and "curriculum: stage 2/3 far from 1,280 env steps" in r.stdout
    rows = csv_rows(out / "metrics.csv")
    assert [float(x["curriculum/stage"]) for x in rows] == [0.0, 0.0, 1.0]
    assert [float(x["curriculum/scenario.start_heading_deg"]) for x in rows] == [0.0, 0.0, 90.0]
    # the running envs got the new task: stage 2's start term (up to -50 a step) is in the episodes after the
    # change (the first call's 40-step episodes end as it does: its row has none)
    returns = [float(x["episode/return"]) for x in rows]
    assert np.isnan(returns[0]) and returns[1] > -50 and returns[2] < -500, returns
    assert all(x["eval/success_rate"] != "" for x in rows)  # the trainer's evaluation ran each call
    rates = [float(rows[-1][f"eval/{k}_rate"]) for k in ("success", "collision", "fall", "timeout")]
    assert sum(rates) == pytest.approx(1.0)
    from mjx_biped.episode import FALL_CAUSE_KEYS

    assert sum(float(rows[-1][f"eval/fall/{k}"]) for k in FALL_CAUSE_KEYS) == pytest.approx(rates[2])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["curriculum"]["stage"] == 1 and summary["curriculum"]["name"] == "far"
    # the exported policy describes the stage it trained on last
    from mjx_biped.numpy_policy import NumpyPolicy

    pol = NumpyPolicy(out / "policy.npz")
    assert pol.config().env.scenario.obstacle_count == (2, 4) and pol.meta["curriculum_stage"]["stage"] == 1
    for key in ("versions", "commit", "device", "env_steps", "wall_time_s", "init_from", "eval_success", "sessions"):
        assert key in pol.meta
    assert pol.meta["eval_success"] == pytest.approx(rates[0])
    # the weights that ended stage 1 are kept as they were, with stage 1's task
    first = NumpyPolicy(out / "policy_stage1.npz")
    assert first.meta["env_steps"] == 1280 and first.meta["curriculum_stage"]["trained_stage"] == 0
    assert first.config().env.scenario.obstacle_count == (0, 1) and first.config().env.reward.goal_k == 0.3
    assert "curriculum: the policy that ended stage 1: " in r.stdout and not (out / "policy_stage2.npz").exists()
    # ... and the whole state that ended it, for --init-from, whatever keep_checkpoints prunes
    from mjx_biped import checkpoint as ckpt
    from mjx_biped.curriculum import trained_stage

    step, meta = ckpt.read_meta(out / "stages" / "stage1")
    assert step == 1280 and trained_stage(meta) == 0 and meta["curriculum"]["stage"] == 1
    assert not (out / "stages" / "stage2").exists()
    r = run_train(["--resume", str(out), "--num-timesteps", "2560"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "curriculum: stage 2/3 far (from 1,280 env steps)" in r.stdout
