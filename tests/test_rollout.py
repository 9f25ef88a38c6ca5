"""NumPy-only policy and plain-MuJoCo rollout, MJX <-> MuJoCo parity, evaluation outputs."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import ROOT

BLOCK_JAX = textwrap.dedent(
    """
    import sys
    class _NoJax:
        def find_spec(self, name, path=None, target=None):
            if name == "jax" or name.startswith(("jax.", "jaxlib", "flax", "brax", "optax", "orbax")):
                raise ImportError(f"{name} is blocked for this test")
            return None
    sys.meta_path.insert(0, _NoJax())
    """
)


def _no_jax_python(code: str, tmp_path, timeout=300):
    (tmp_path / "sitecustomize.py").write_text(BLOCK_JAX)
    import os

    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=tmp_path)  # fmt: skip


def test_blocker_really_blocks(tmp_path):
    r = _no_jax_python("import jax", tmp_path)
    assert r.returncode != 0 and "blocked" in r.stderr


def test_numpy_policy_and_rollout_without_jax(smoke_run, tmp_path):
    run, _ = smoke_run
    code = textwrap.dedent(
        f"""
        import sys, json
        from mjx_biped.numpy_policy import NumpyPolicy
        from mjx_biped import rollout
        p = NumpyPolicy({str(run / "policy.npz")!r})
        import numpy as np
        a = p(np.zeros(p.observation_size))
        assert a.shape == (12,) and np.all(np.abs(a) <= 1)
        code = rollout.main(["--policy", {str(run / "policy.npz")!r}, "--episodes", "2", "--json",
                             "--scenario", "random"])
        assert not any(m == "jax" or m.startswith("jax.") for m in sys.modules), "jax got imported"
        sys.exit(code)
        """
    )
    r = _no_jax_python(code, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["episodes"] == 2 and len(out["per_episode"]) == 2
    rates = [out[f"{k}_rate"] for k in ("success", "collision", "fall", "timeout")]
    assert sum(rates) == pytest.approx(1.0) and "reached_rate" in out and "mean_time_to_reach_s" in out
    for ep in out["per_episode"]:
        assert ep["outcome"] in ("success", "collision", "fall", "timeout")
        assert (ep["fall_cause"] in ("base low", "base high", "diverged", "legs crossing")) == (ep["outcome"] == "fall")
        assert (ep["fall_lean_deg"] is not None) == (ep["fall_cause"] == "base low")
        for key in ("reached", "time_to_reach_s", "min_clearance", "final_distance", "path_length", "steps"):
            assert key in ep


def test_rollout_cli_paper_and_file_scenarios(smoke_run, tmp_path):
    run, _ = smoke_run
    sc = {"obstacles_xy": [[1.0, 0.0]], "obstacle_radius": [0.12], "goal_xy": [2.0, 0.5]}
    (tmp_path / "layout.json").write_text(json.dumps(sc))
    final = {}
    for scenario in ("paper", str(tmp_path / "layout.json")):
        r = subprocess.run([sys.executable, "-m", "mjx_biped.rollout", "--policy", str(run / "policy.npz"),
                            "--scenario", scenario, "--episodes", "1", "--seed", "3"],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        assert "episode 0:" in r.stdout and "success" in r.stdout and "timeout" in r.stdout
        j = subprocess.run([sys.executable, "-m", "mjx_biped.rollout", "--policy", str(run / "policy.npz"),
                            "--scenario", scenario, "--episodes", "1", "--seed", "3", "--json"],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
        final[scenario] = json.loads(j.stdout)["per_episode"][0]["final_distance"]
    # the smoke policy falls near the start (0, 0): the file's destination (2, 0.5) is 2.06 m away, the paper's 3 m
    assert 1.6 < final[str(tmp_path / "layout.json")] < 2.5 and final["paper"] > 2.55
    bad = subprocess.run([sys.executable, "-m", "mjx_biped.rollout", "--policy", str(tmp_path / "missing.npz")],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "policy file not found" in bad.stderr


def _video(run, out, env=None):
    cmd = [sys.executable, "-m", "mjx_biped.rollout", "--policy", str(run / "policy.npz"), "--episodes", "1",
           "--video", str(out)]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, **(env or {})})


def test_video_without_a_renderer_explains_what_it_needs(smoke_run, tmp_path):
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner
    from mjx_biped.video import render_episode

    policy = NumpyPolicy(smoke_run[0] / "policy.npz")
    runner = MujocoRunner(policy.config().env, policy)
    qpos = np.tile(runner.data.qpos, (3, 1))
    with pytest.raises(RuntimeError) as e:
        render_episode(runner.model, qpos, runner.data.mocap_pos, tmp_path / "ep.mp4", 40.0,
                       backends=["no-such-backend"])  # fmt: skip
    msg = str(e.value)
    assert "could not render the video (no-such-backend:" in msg and "EGL" in msg and "OSMesa" in msg
    assert not (tmp_path / "ep.mp4").exists()


def test_video_into_a_missing_folder_is_refused_before_any_episode(smoke_run, tmp_path):
    r = _video(smoke_run[0], tmp_path / "nope" / "ep.mp4")
    assert r.returncode == 2 and "folder" in r.stderr and "does not exist" in r.stderr and "episode 0" not in r.stdout


@pytest.mark.skipif(os.environ.get("MJX_BIPED_TEST_VIDEO") != "1", reason="rendering needs offscreen OpenGL with a "
                    "working driver: set MJX_BIPED_TEST_VIDEO=1 where EGL or OSMesa works")  # fmt: skip
def test_video_renders(smoke_run, tmp_path):
    r = _video(smoke_run[0], tmp_path / "ep.mp4")
    assert r.returncode == 0 and (tmp_path / "ep.mp4").stat().st_size > 1000, r.stderr[-2000:]


@pytest.mark.timeout(900)
def test_mjx_and_mujoco_agree_over_one_second(stiff_cfg):
    """Same state, same action sequence: base position stays within a few cm over 1 s."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import scenario as scenario_lib
    from mjx_biped.env import BipedEnv
    from mjx_biped.rollout import MujocoRunner

    env = BipedEnv(stiff_cfg)
    runner = MujocoRunner(stiff_cfg.env, policy=None)
    sc = scenario_lib.paper_scenario(stiff_cfg.env.scenario)
    state = env.reset(jax.random.PRNGKey(0), scenario=sc)
    runner.place(sc)
    d = runner.data
    d.qpos[:] = np.asarray(state.pipeline_state.qpos)
    d.qvel[:] = 0.0
    t = np.arange(40) * stiff_cfg.env.sim.control_dt
    actions = 0.2 * np.sin(2 * np.pi * 0.8 * t[:, None] + np.linspace(0, np.pi, 12)[None, :])

    def rollout(state, acts):
        def body(s, a):
            s = env.step(s, a)
            return s, (s.pipeline_state.qpos, s.obs, s.pipeline_state.sensordata)

        return jax.lax.scan(body, state, acts)

    _, (qpos_mjx, obs_mjx, touch_mjx) = jax.jit(rollout)(state, jnp.asarray(actions, jnp.float32))
    qpos_c, prev = [], np.zeros(12)
    for a in actions:
        runner.apply(a, prev)
        prev = a
        qpos_c.append(d.qpos.copy())
    qpos_c = np.array(qpos_c)
    qpos_mjx = np.asarray(qpos_mjx)
    assert np.all(qpos_c[:, 2] > 0.7), "the robot must stay up for the comparison to mean something"
    drift = np.linalg.norm(qpos_mjx[:, 0:3] - qpos_c[:, 0:3], axis=-1)
    # measured 2026-12-12: 3.6 cm after 1 s (float32 MJX vs float64 C, feet sliding on contact)
    assert drift.max() < 0.05, f"base position diverged by {drift.max():.4f} m"
    joint_err = np.abs(qpos_mjx[:, 7:] - qpos_c[:, 7:]).max()
    assert joint_err < 0.05
    # observation built by the shared code from the C state matches the env's
    obs_c = runner.observe(int(state.phase + len(actions)) % runner.period, sc)
    last = np.asarray(obs_mjx[-1])
    # attitude, joint angles, clock and obstacle/goal references (velocities and heading drift more)
    pos = np.r_[0:2, 5:17, 29 : len(obs_c) - 4]
    np.testing.assert_allclose(last[pos], obs_c[pos], atol=0.05)


@pytest.mark.timeout(1200)
def test_evaluate_writes_tables_and_plots(smoke_run, tmp_path):
    run, _ = smoke_run
    out = tmp_path / "eval"
    r = subprocess.run([sys.executable, "-m", "mjx_biped.evaluate", "--policy", str(run / "policy.npz"),
                        "--output", str(out), "--episodes", "2", "--sweep-episodes", "1", "--magnitudes", "0,1.5",
                        "--random-layouts", "2", "--mjx", "--noise-seeds", "7", "--sim-set", "ls_iterations=3",
                        "--heading-episodes", "1", "--layouts-set", "kind=random",
                        "--layouts-set", "lateral_range=1.0", "--physics-episodes", "1", "--heldout-episodes", "1"],
                       capture_output=True, text=True, timeout=1100)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    for name in ("trajectory.png", "paper_layout.md", "paper_layout.csv", "start_headings.md", "start_headings.png",
                 "robustness.csv", "robustness.md", "robustness.png", "random_layouts.md", "random_layouts.png",
                 "random_layouts_seeds.md", "cases.png", "mjx_vs_mujoco.md", "physics.md", "physics.png",
                 "heldout.md", "heldout.png", "summary.json"):  # fmt: skip
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert [r["heading_deg"] for r in summary["start_headings"]] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert set(summary["cases"]) == {"turned away (180 deg)", "no obstacle", "wall on the left"}
    from mjx_biped.evaluate import heldout_layouts

    assert [row["layout"] for row in summary["heldout"]] == list(heldout_layouts(4))
    assert all(row["episodes"] == 1 for row in summary["heldout"]) and 0 <= summary["heldout_success"] <= 1
    assert "held-out layouts (12 x 1 episode)" in r.stdout
    assert isinstance(summary["c_mujoco_warnings"], dict)
    from mjx_biped.numpy_policy import NumpyPolicy

    meta = NumpyPolicy(run / "policy.npz").meta
    made_by = summary["policy_provenance"]
    assert made_by["env_steps"] == meta["env_steps"] > 0
    assert made_by["commit"] == meta["commit"] and made_by["init_from"] is None
    # the same episodes in MJX and C MuJoCo: outcome rates agree within noise (the report says which)
    for row in summary["mjx_vs_mujoco"]["rows"]:
        assert row["verdict"] == "agree within noise", row
    for line in ("paper layout (2 episodes): success", "start headings (8 x 1 episode)", "MJX vs C MuJoCo, paper:",
                 "random layouts (2, the training distribution, with kind=random lateral_range=1.0)"):  # fmt: skip
        assert line in r.stdout, r.stdout[-3000:]
    assert len(summary["robustness"]) == 2 * 2 * 2
    assert {row["axis"] for row in summary["robustness"]} == {"frontal", "sagittal"}
    assert summary["paper_layout"]["episodes"] == 2
    lean = summary["paper_layout"]["fall_lean"]  # None when neither smoke episode fell to the ground
    assert lean is None or ("falls leaning forward" in r.stdout and lean["falls"] <= 2)
    assert "mjx_vs_mujoco" in summary
    assert [row["noise_seed"] for row in summary["random_layouts_noise_seeds"]] == [1, 7]
    assert summary["sim_overrides"] == ["ls_iterations=3"] and summary["solver"]["ls_iterations"] == 3
    assert all(row["episodes"] == 2 for row in summary["random_layouts_noise_seeds"])
    assert summary["random_layouts"]["detour_left_fraction"] in (0.0, 0.5, 1.0)  # 2 layouts
    assert summary["random_layouts"]["detour_median_m"] >= summary["random_layouts"]["detour_min_m"] >= 0.0
    from mjx_biped.robustness import physics_settings

    physics = summary["physics"]
    assert [(r["group"], r["value"]) for r in physics["rows"]] == [(s.group, s.value) for s in physics_settings()]
    assert all(r["episodes"] == 1 for r in physics["rows"]) and "middle settings together" in r.stdout
    assert set(physics["push_survived_half_N_s"]) == {"push side", "push front/back"}


def test_lateral_excursion_sign_and_size():
    from mjx_biped.evaluate import lateral_excursion

    rng = np.random.default_rng(3)
    for _ in range(20):
        start, goal = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        path = start + rng.normal(size=(50, 2)).cumsum(axis=0) * 0.1
        # independent: complex numbers, Im((p - s) conj(u)) is the offset left of the line
        u = complex(*(goal - start)) / abs(complex(*(goal - start)))
        e = np.array([((complex(*p) - complex(*start)) * u.conjugate()).imag for p in path])
        want = e[np.argmax(np.abs(e))]
        assert lateral_excursion(path, start, goal) == pytest.approx(want, abs=1e-12)
    line = np.array([[0.0, 0.0], [1.0, 0.3], [2.0, -0.1], [3.0, 0.0]])
    assert lateral_excursion(line, [0, 0], [3, 0]) == pytest.approx(0.3)  # left of +x is +y
    assert lateral_excursion(line, [3, 0], [0, 0]) == pytest.approx(-0.3)  # walking the other way


def test_fall_lean_is_measured_from_the_heading_and_from_the_destination():
    import mujoco

    from mjx_biped.rollout import fall_lean

    def rot(axis, a):  # independent: Rodrigues' formula
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]], dtype=float)
        return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k

    def quat(xmat):  # the orientation as the base's free joint holds it
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, xmat.ravel())
        return q

    yaw = np.radians(100.0)
    # tipped 0.4 rad about the base's own y axis (nose down: forward), -x axis (left), and so on
    for axis, want in (((0, 1, 0), 0.0), ((-1, 0, 0), 90.0), ((0, -1, 0), 180.0), ((1, 0, 0), -90.0)):
        xmat = rot((0, 0, 1), yaw) @ rot(axis, 0.4)
        # the destination straight ahead of the base: the lean from it is the lean from the heading
        ahead = 2.0 * np.array([np.cos(yaw), np.sin(yaw)])
        lean, to_goal = fall_lean(quat(xmat), [1.0, -1.0], np.array([1.0, -1.0]) + ahead)
        assert lean == pytest.approx(want, abs=1e-9) and to_goal == pytest.approx(want, abs=1e-9)
    # the same forward lean with the destination on the base's left: 90 deg to its right
    lean, to_goal = fall_lean(quat(rot((0, 0, 1), yaw) @ rot((0, 1, 0), 0.4)), [0.0, 0.0],
                              [np.cos(yaw + 1.5708), np.sin(yaw + 1.5708)])  # fmt: skip
    assert lean == pytest.approx(0.0, abs=1e-9) and to_goal == pytest.approx(-90.0, abs=1e-3)


def _pushed(gravity_xy, goal_xy=None) -> list:
    """Paper-layout episodes of a robot holding its default pose under gravity tilted by ``gravity_xy``
    (m/s^2), started facing +x and turned round; ``goal_xy`` moves the destination."""
    import math

    from mjx_biped import load_config
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.rollout import MujocoRunner

    class Hold:
        observation_size = 45

        def __call__(self, obs):
            return np.zeros(12)

    cfg = load_config("paper")
    runner = MujocoRunner(cfg.env, Hold())
    runner.model.opt.gravity[:] = (*gravity_xy, -9.81)
    sc = scenario_lib.paper_scenario(cfg.env.scenario)
    if goal_xy is not None:
        sc = sc._replace(goal_xy=np.asarray(goal_xy, dtype=np.float32))
    return [runner.episode(sc._replace(start_yaw=np.float32(math.radians(h))), np.random.default_rng(0))
            for h in (0, 180)]  # fmt: skip


def test_a_robot_pushed_over_leans_the_way_it_fell():
    """Gravity tilted towards +x (the paper's destination): facing it the robot falls forward, turned round
    it falls backward, and both lean towards the destination."""
    from mjx_biped.rollout import lean_line, lean_shares, rates

    res = _pushed((4.0, 0.0))
    assert [(r.outcome, r.fall_cause) for r in res] == [("fall", "base low")] * 2
    assert abs(res[0].fall_lean_deg) < 20 and abs(res[1].fall_lean_deg) > 160
    assert all(abs(r.fall_lean_to_goal_deg) < 20 for r in res)
    standing = dataclasses.replace(res[0], outcome="timeout", fall_cause=None, fall_lean_deg=None,
                                   fall_lean_to_goal_deg=None)  # fmt: skip
    shares = lean_shares([*res, standing])
    assert shares == {"falls": 2, "forward": 0.5, "left": 0.0, "backward": 0.5, "right": 0.0,
                      "towards_destination": 1.0}  # fmt: skip
    assert rates([*res, standing])["fall_lean"] == shares and lean_shares([standing]) is None
    assert lean_line(shares) == ("falls leaning forward 0.50, left 0.00, backward 0.50, right 0.00; "
                                 "towards the destination 1.00")  # fmt: skip


def test_a_robot_pushed_sideways_moves_to_the_side_of_its_heading_it_is_pushed_to():
    """Gravity tilted towards +y: facing +x the base moves to its left, turned round to its right; the
    velocity is read in the base's heading frame (:func:`mjx_biped.observation.sideways_velocity`)."""
    import math

    from mjx_biped.observation import sideways_velocity
    from mjx_biped.rollout import gait_lines, rates

    for yaw in (0.3, 2.0, -2.5):
        quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        assert sideways_velocity(np.array([-math.sin(yaw), math.cos(yaw)]), quat) == pytest.approx(1.0)
        assert sideways_velocity(np.array([math.cos(yaw), math.sin(yaw)]), quat) == pytest.approx(0.0, abs=1e-12)
    res = _pushed((0.0, 3.0))
    assert res[0].sideways_speed > 0.05 and res[1].sideways_speed < -0.05
    summary = rates(res)
    assert summary["mean_sideways_speed"] == pytest.approx((res[0].sideways_speed + res[1].sideways_speed) / 2)
    assert summary["mean_abs_sideways_speed"] == pytest.approx((res[0].sideways_speed - res[1].sideways_speed) / 2)
    side, either = f"{summary['mean_sideways_speed']:+.2f}", f"{summary['mean_abs_sideways_speed']:.2f}"
    assert gait_lines(summary)[0] == (f"sideways speed {side} m/s on average (+: to the left of its heading), "
                                      f"{either} m/s either way")  # fmt: skip
    assert gait_lines({"episodes": 0}) == []


def test_rollout_asymmetry_is_zero_for_a_mirror_symmetric_policy_only():
    """The C-MuJoCo episode's asymmetry statistic: 0 for a policy that commutes with the mirror, the
    independently computed mean |pi(M o) - M pi(o)| for one that does not."""
    from mjx_biped import load_config, mirror
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.rollout import MujocoRunner, gait_lines, rates

    cfg = load_config("paper")
    om, am = mirror.observation_map("paper", 4), mirror.action_map()
    w = np.random.default_rng(0).normal(scale=0.02, size=(45, 12))
    w_sym = (w + om.matrix() @ w @ am.matrix().T) / 2

    class Linear:
        observation_size = 45

        def __init__(self, weights):
            self.w, self.seen = weights, []

        def __call__(self, obs):
            self.seen.append(obs)
            return np.tanh(obs @ self.w)

    sc = scenario_lib.paper_scenario(cfg.env.scenario)
    for weights, symmetric in ((w_sym, True), (w, False)):
        pol = Linear(weights)
        res = MujocoRunner(_short(cfg.env), pol).episode(sc, np.random.default_rng(1))
        own = np.array(pol.seen[0::2])  # every step: the observation, then the mirrored one
        expect = np.mean([np.mean(np.abs(np.tanh(om(o) @ weights) - am(np.tanh(o @ weights)))) for o in own])
        assert res.asymmetry == pytest.approx(expect, rel=1e-9, abs=1e-12)
        assert (res.asymmetry < 1e-12) if symmetric else (res.asymmetry > 1e-3)
    assert rates([res])["mean_asymmetry"] == res.asymmetry
    assert gait_lines(rates([res]))[-1].startswith(f"asymmetry {res.asymmetry:.3f} ")


def _short(env_cfg, steps=20):
    import dataclasses

    return dataclasses.replace(env_cfg, episode_length=steps)


def test_the_sideways_speed_counts_the_walk_to_the_destination_only():
    """Started on its destination the robot has arrived at once: the push after it is no walk."""
    from mjx_biped.rollout import rates

    res = _pushed((0.0, 3.0), goal_xy=(0.0, 0.0))
    assert all(r.reached and r.sideways_speed is None for r in res)
    assert rates(res)["mean_sideways_speed"] is None


def test_evaluation_layouts_are_fixed_and_full():
    from mjx_biped import load_config
    from mjx_biped.evaluate import evaluation_layouts

    sc_cfg = load_config("random_relative").env.scenario
    a = evaluation_layouts(sc_cfg, 30, 4)
    b = evaluation_layouts(sc_cfg, 30, 4)
    assert len(a) == 30 and all(int(np.sum(sc.obstacle_active)) == 4 for sc in a)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.obstacles_xy, y.obstacles_xy)
    assert len({tuple(np.round(sc.goal_xy, 4)) for sc in a}) == 30
    two = evaluation_layouts(sc_cfg, 5, 2)
    assert all(int(np.sum(sc.obstacle_active)) == 2 for sc in two)


def test_layout_overrides_widen_the_random_layouts_and_reject_bad_keys(tmp_path):
    from mjx_biped.config import ConfigError
    from mjx_biped.evaluate import _override, evaluation_layouts
    from mjx_biped.numpy_policy import NumpyPolicy

    trained = NumpyPolicy(SHIPPED[0]).config()
    own = _override(trained, "scenario", [])
    wide = _override(trained, "scenario", ["lateral_range=1.4", "goal_distance=[3.0, 4.0]"])
    assert own == trained.env.scenario and wide.lateral_range == 1.4 and wide.goal_distance == (3.0, 4.0)
    lays = evaluation_layouts(wide, 40, 4)
    lateral = np.concatenate([np.abs(sc.obstacles_xy[1:] @ np.array([-sc.goal_xy[1], sc.goal_xy[0]]))
                              / np.linalg.norm(sc.goal_xy) for sc in lays])  # fmt: skip
    assert lateral.max() > 0.8 + 0.1 and all(np.linalg.norm(sc.goal_xy) >= 3.0 - 1e-5 for sc in lays)
    with pytest.raises(ConfigError, match="lateral_rang"):
        _override(trained, "scenario", ["lateral_rang=1.4"])
    # a paper-layout policy draws jittered paper layouts, which a random-layout setting would not change
    from mjx_biped.evaluate import check_paper_layout_overrides

    paper = NumpyPolicy(ROOT / "assets/policies/paper_scratch_83M.npz").config()
    with pytest.raises(ConfigError, match="lateral_range shape.*kind=random"):
        check_paper_layout_overrides(paper.env.scenario, _override(paper, "scenario", ["lateral_range=1.4"]), None)
    for ok, n in (
        (["paper_jitter=0.1"], None),
        (["kind=random", "lateral_range=1.4"], None),
        (["lateral_range=1.4"], 4),
    ):
        check_paper_layout_overrides(paper.env.scenario, _override(paper, "scenario", ok), n)
    sim = _override(trained, "sim", ["ls_iterations=2", "solver_iterations=3"])
    assert (sim.ls_iterations, sim.solver_iterations) == (2, 3) and sim.kp == trained.env.sim.kp
    from mjx_biped.rollout import MujocoRunner

    opt = MujocoRunner(dataclasses.replace(trained.env, sim=sim), None).model.opt  # what C MuJoCo then runs
    assert (opt.iterations, opt.ls_iterations) == (3, 2)
    with pytest.raises(ConfigError, match="ls_iterations"):
        _override(trained, "sim", ["ls_iterations=0"])
    r = subprocess.run([sys.executable, "-m", "mjx_biped.evaluate", "--policy", str(SHIPPED[0]), "--output",
                        str(tmp_path / "e"), "--layouts-set", "goal_distance=[4, 3]"],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and "goal_distance" in r.stderr and not (tmp_path / "e" / "paper_layout.md").exists()
    from mjx_biped.evaluate import main

    with pytest.raises(SystemExit) as e:
        main(["--policy", str(SHIPPED[0]), "--output", str(tmp_path / "f"), "--noise-seeds", "5", "-1"])
    assert e.value.code == 2 and not (tmp_path / "f").exists()


SHIPPED = sorted((ROOT / "assets" / "policies").glob("*.npz"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_policy_still_walks_to_the_goal(path):
    """A change to the model, observation or control loop that breaks a shipped policy fails here."""
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    policy = NumpyPolicy(path)
    cfg = policy.config().env
    runner = MujocoRunner(cfg, policy)
    rng = np.random.default_rng(0)
    results = [runner.episode(scenario_lib.paper_scenario(cfg.scenario), rng) for _ in range(5)]
    # measured: every shipped policy reaches the destination in 100 of 100 paper-layout episodes (RESULTS.md)
    assert sum(r.reached for r in results) >= 4, [(r.outcome, r.final_distance) for r in results]


@pytest.mark.timeout(600)
def test_a_diverging_simulation_is_a_fall_in_both_backends(capfd):
    """Servo gains of 1e9 blow the simulation up in the first control step: both backends end the episode
    there as a fall. C MuJoCo would otherwise reset the state behind our back and carry on."""
    import jax
    import jax.numpy as jnp
    import mujoco

    from mjx_biped import load_config
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.env import BipedEnv
    from mjx_biped.rollout import MujocoRunner

    cfg = load_config("paper", [("env.sim.kp", [1e9] * 6), "env.sim.impl=jax"])

    class Push:
        observation_size = 45

        def __call__(self, obs):
            return np.ones(12)

    sc = scenario_lib.paper_scenario(cfg.env.scenario)
    runner = MujocoRunner(cfg.env, Push())
    handler = mujoco.get_mju_user_warning()
    res = runner.episode(sc, np.random.default_rng(0))
    assert (res.outcome, res.fall_cause, res.steps) == ("fall", "diverged", 1)
    assert res.fall_lean_deg is None  # no state to lean: it diverged
    # the solver's warnings while it diverged are counted in the result, not printed, and the handler is back
    assert sum(res.sim_warnings.values()) >= 1 and "WARNING" not in capfd.readouterr().out
    assert mujoco.get_mju_user_warning() is handler and runner.warnings == res.sim_warnings
    from mjx_biped.rollout import warnings_note

    note = warnings_note([res, dataclasses.replace(res, sim_warnings={})])
    assert note.startswith("note: C MuJoCo warned in 1 of 2 episodes: '") and warnings_note([]) is None
    assert np.all(np.isfinite(res.path_xy)) and np.isfinite(res.final_distance)
    env = BipedEnv(cfg)
    out = jax.jit(env.step)(jax.jit(env.reset)(jax.random.PRNGKey(0)), jnp.ones(12))
    assert float(out.done) == 1.0 and int(out.metrics["outcome"]) == 2  # episode.FALL
    assert int(out.metrics["fall_cause"]) == 2  # episode.FALL_CAUSES: diverged, as in C MuJoCo
    # MuJoCo's auto-reset would have hidden it (a finite state, nothing to see): the runner's model has it off
    assert runner.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET


@pytest.mark.timeout(900)
def test_mjx_replays_a_c_mujoco_episode_at_the_configs_gains():
    """A shipped policy walks into an obstacle in C MuJoCo; its actions replayed in MJX from the same
    state give the same observations step by step (within drift) and the touch at the same step."""
    import jax
    import jax.numpy as jnp

    from mjx_biped import episode
    from mjx_biped import scenario as scenario_lib
    from mjx_biped.env import BipedEnv
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner

    policy = NumpyPolicy(ROOT / "assets" / "policies" / "random_relative_wide_324M.npz")
    cfg = dataclasses.replace(policy.config().env, init_yaw_noise=0.0)
    base = scenario_lib.paper_scenario(cfg.scenario)
    # an obstacle just ahead of the start, in the way of the first steps
    sc = base._replace(obstacles_xy=base.obstacles_xy.copy())
    sc.obstacles_xy[1] = [0.3, 0.0]
    runner = MujocoRunner(cfg, policy)
    phase = runner.reset(sc, np.random.default_rng(3))
    q0 = runner.data.qpos.copy()
    actions, obs_c, prev = [], [], np.zeros(12)
    for _ in range(cfg.episode_length):
        a = np.clip(policy(runner.observe(phase, sc)), -1, 1)
        runner.apply(a, prev)
        prev, phase = a, (phase + 1) % runner.period
        actions.append(a)
        obs_c.append(runner.observe(phase, sc))
        self_hit, hit = runner.touches()
        if hit or self_hit:
            break
    touch_c = len(actions)
    assert hit and touch_c < 80, "the policy should walk into the obstacle"
    env = BipedEnv(dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, impl="jax")))  # MJX replays it
    s = env.reset(jax.random.PRNGKey(0), scenario=sc)
    s = s.replace(pipeline_state=s.pipeline_state.replace(qpos=jnp.asarray(q0, jnp.float32)),
                  phase=jnp.asarray(runner.period + phase - touch_c, jnp.int32) % runner.period)  # fmt: skip

    def body(s, a):
        s = env.step(s, a)
        return s, (s.obs, s.metrics["collision"], s.metrics["outcome"])

    _, (obs_m, col, outcome) = jax.jit(lambda s, a: jax.lax.scan(body, s, a))(s, jnp.asarray(actions, jnp.float32))
    obs_m, col, outcome = np.asarray(obs_m), np.asarray(col), np.asarray(outcome)
    angles = np.r_[0:2, 5:17, 29:31]  # attitude, joint angles, clock: what drifts least
    err = np.abs(obs_m[:, angles] - np.asarray(obs_c)[:, angles]).max(axis=1)
    assert err[: min(20, touch_c)].max() < 0.05, err[:20]
    touch_m = int(np.argmax(col > 0)) + 1 if col.any() else None
    assert touch_m is not None and abs(touch_m - touch_c) <= 2, (touch_m, touch_c)
    assert int(outcome[touch_m - 1]) == episode.COLLISION


def test_agreement_says_differ_only_beyond_three_standard_errors():
    """Two-proportion z against a hand computation; with 2 episodes a side even 100 % vs 0 % agrees
    (z = 2), which is why an MJX-vs-C comparison needs more episodes than that to mean anything."""
    import math

    from mjx_biped.evaluate import agreement

    z, verdict = agreement(1.0, 2, 0.0, 2)
    assert z == pytest.approx(2.0) and verdict == "agree within noise"
    z, verdict = agreement(0.9, 100, 0.7, 100)
    pooled = 0.8
    assert z == pytest.approx(0.2 / math.sqrt(pooled * (1 - pooled) * (2 / 100))) and z > 3
    assert verdict == "DIFFER beyond noise"
    assert agreement(0.80, 100, 0.75, 100)[1] == "agree within noise"
    assert agreement(1.0, 48, 1.0, 48) == (0.0, "agree within noise")  # identical, no division by zero


def test_video_child_draws_the_frames_it_is_given(tmp_path, monkeypatch):
    """The renderer sees each recorded qpos and the recorded markers, from the saved model alone."""
    import types

    import mujoco

    from mjx_biped import video
    from mjx_biped.numpy_policy import NumpyPolicy
    from mjx_biped.rollout import MujocoRunner, make_scenario

    policy = NumpyPolicy(ROOT / "assets" / "policies" / "paper_scratch_83M.npz")
    runner = MujocoRunner(policy.config().env, policy)
    runner.place(make_scenario("paper", policy.config().env, None))
    qpos = np.tile(runner.data.qpos, (4, 1))
    qpos[:, 0] = [0.0, 0.5, 1.0, 1.5]
    mujoco.mj_saveModel(runner.model, str(tmp_path / "m.mjb"), None)
    np.savez(tmp_path / "ep.npz", qpos=qpos, mocap_pos=runner.data.mocap_pos, fps=40.0)
    seen = []

    class FakeRenderer:
        def __init__(self, model, height, width):
            pass

        def update_scene(self, data, camera):
            seen.append((data.qpos[0], data.mocap_pos.copy(), data.xpos[1, 0]))

        def render(self):
            return np.zeros((2, 2, 3), np.uint8)

    written = {}
    monkeypatch.setattr(mujoco, "Renderer", FakeRenderer)
    fake_io = types.SimpleNamespace(
        mimwrite=lambda out, frames, fps, macro_block_size: written.update(n=len(frames), fps=fps)
    )
    monkeypatch.setitem(sys.modules, "imageio.v2", fake_io)
    monkeypatch.setitem(sys.modules, "imageio", types.SimpleNamespace(v2=fake_io))
    assert video._child(tmp_path / "m.mjb", tmp_path / "ep.npz", tmp_path / "ep.mp4") == 0
    assert written == {"n": 4, "fps": 40.0}
    assert [q for q, _, _ in seen] == [0.0, 0.5, 1.0, 1.5]
    assert all(np.array_equal(m, runner.data.mocap_pos) for _, m, _ in seen)
    assert [x for _, _, x in seen] == pytest.approx([0.0, 0.5, 1.0, 1.5], abs=0.2)  # the forward pass moved the body
