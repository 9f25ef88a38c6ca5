"""Benchmark helpers: RESULTS.md blocks read back and plotted per block; config variants; the step breakdown."""

import argparse
import json
import sys

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import ablation  # noqa: E402
import compare_runs  # noqa: E402
import env_step  # noqa: E402
import plot_results  # noqa: E402
import robustness as robustness_table  # noqa: E402
import solver_budget  # noqa: E402
import step_breakdown  # noqa: E402
import train_breakdown  # noqa: E402
import variants  # noqa: E402

TEXT = """# Benchmark results

Some prose | with a pipe.

## Env throughput (benchmarks/env_step.py)

- date: 2026-12-12 17:15 UTC
- commit: 9b4d504 (note)
- device: GPU A

| num_envs | env ctrl steps/s | MJX / C MuJoCo |
|---|---|---|
| 4096 | 224,824 | 1.64 |
| 16384 | 406,989 | - |

Reading: prose.

| another | table |
|---|---|
| 1 | 2 |

## Training throughput vs num_envs (benchmarks/train_scaling.py)

- date: 2026-12-12 22:40 UTC
- commit: e157432

| num_envs | training env steps/s |
|---|---|
| 1024 | 73,131 |

## Env throughput (benchmarks/env_step.py)

- date: 2026-12-12 22:38 UTC
- commit: e157432

| num_envs | env ctrl steps/s | MJX / C MuJoCo |
|---|---|---|
| 256 | 26,967 | 0.218 |
"""


def test_blocks_are_read_with_fields_and_first_table_only():
    blocks = plot_results.read_blocks(TEXT)
    assert [b.title.split()[0] for b in blocks] == ["Env", "Training", "Env"]
    first = blocks[0]
    assert first.fields["commit"] == "9b4d504 (note)" and first.label == "2026-12-12 17:15, 9b4d504"
    assert first.rows == [["4096", "224,824", "1.64"], ["16384", "406,989", "-"]]  # not the prose table
    assert first.values("env ctrl steps/s") == [224824.0, 406989.0]
    ratio = first.values(first.column("mjx /"))
    assert ratio[0] == 1.64 and ratio[1] != ratio[1]  # "-" is NaN, not an error


def test_select_by_title_and_date_and_ambiguous_columns():
    blocks = plot_results.read_blocks(TEXT)
    env = plot_results.select(blocks, "env throughput", [])
    assert len(env) == 2
    late = plot_results.select(blocks, "env throughput", ["2026-12-12 22"])
    assert [b.fields["commit"] for b in late] == ["e157432"]
    with pytest.raises(ValueError, match="matches"):
        env[0].column("env")  # num_envs and env ctrl steps/s


def test_cli_plots_each_block_and_reports_bad_input(tmp_path, capsys):
    results = tmp_path / "RESULTS.md"
    results.write_text(TEXT)
    out = tmp_path / "env.png"
    rc = plot_results.main(["--results", str(results), "--title", "Env throughput", "--column", "env ctrl",
                            "--out", str(out)])  # fmt: skip
    assert rc == 0 and out.stat().st_size > 1000
    assert "2 block(s)" in capsys.readouterr().out
    rc = plot_results.main(["--results", str(results), "--title", "Nothing", "--column", "x", "--out", str(out)])
    assert rc == 2 and "no block" in capsys.readouterr().err
    rc = plot_results.main(["--results", str(results), "--title", "Env", "--column", "gone", "--out", str(out)])
    assert rc == 2 and "matches nothing" in capsys.readouterr().err


BREAKDOWN = """
## Step breakdown (benchmarks/step_breakdown.py)

- date: 2026-12-13 02:36 UTC
- commit: d84a63b

| stage | ms per batch of 32768 | share |
|---|---|---|
| kinematics | 1.36 | 6% |
| solver | 8.03 | 36% |
| -> physics steps/s | 2,746,868 |  |

## Step breakdown (benchmarks/step_breakdown.py)

- date: 2026-12-13 02:37 UTC
- commit: d84a63b

| stage | ms per batch of 32768 | share |
|---|---|---|
| solver | 5.21 | 25% |
| kinematics | 1.79 | 9% |
"""


def test_bars_group_rows_by_name_across_blocks(tmp_path, capsys):
    blocks = plot_results.read_blocks(BREAKDOWN)
    names, series = plot_results.bar_series(blocks, ["ms per"], ["4 / 8", "2 / 2"], ["steps/s"])
    assert names == ["kinematics", "solver"]  # the skipped row is gone, the order is the first block's
    assert series == [("4 / 8", [1.36, 8.03]), ("2 / 2", [1.79, 5.21])]  # matched by name, not position
    results, out = tmp_path / "RESULTS.md", tmp_path / "b.png"
    results.write_text(BREAKDOWN)
    rc = plot_results.main(["--results", str(results), "--title", "Step breakdown", "--bars", "--column", "ms per",
                            "--skip-row", "steps/s", "--out", str(out)])  # fmt: skip
    assert rc == 0 and out.stat().st_size > 1000 and "2 block(s)" in capsys.readouterr().out


def test_distance_detection_leaves_only_the_floor_pairs():
    import mujoco

    from mjx_biped import load_config
    from mjx_biped.robot_model import build_model

    cfg = load_config("paper", [("env.termination.detection", "contacts")])
    far = load_config("paper")
    assert far.env.termination.detection == "distance"  # the shipped configs' choice
    assert variants.contact_slots(cfg) == 8 + 2 * (9 + 24)  # foot-floor 4 a foot; capsule pairs up to 2 each
    assert variants.contact_slots(far) == 8
    model, _ = build_model(far.env)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert model.geom_contype[floor] == 1  # the feet still stand on the floor


def test_variants_are_checked_before_any_measurement(capsys):
    assert variants.parse_variant("env.sim.ls_iterations=2, env.sim.solver_iterations=3") == [
        "env.sim.ls_iterations=2",
        "env.sim.solver_iterations=3",
    ]
    for bad in (["--variant", "ls_iterations"], ["--variant", "env.sim.ls_iterations=8", "--variant",
                                                  "env.sim.ls_iterations=0"]):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            variants.main([*bad, "--no-record"])
        assert e.value.code == 2
    assert "ls_iterations: must be >= 1" in capsys.readouterr().err


def test_step_breakdown_times_every_stage_of_the_step():
    from mjx_biped import load_config

    rows = step_breakdown.breakdown(load_config("paper"), num_envs=2, repeats=1, inner=1, warm_steps=2)
    names = [r[0] for r in rows]
    assert names[: len(step_breakdown.stages())] == [n for n, _ in step_breakdown.stages()]
    stage_rows = rows[: len(step_breakdown.stages())]
    assert all(r[1] > 0 for r in stage_rows) and sum(r[2] for r in stage_rows) == pytest.approx(1.0)
    assert names[-3:] == ["sum of stages", "full mjx.step (fused)", "-> physics steps/s"] and rows[-1][1] > 0


@pytest.mark.timeout(600)
def test_train_breakdown_times_every_stage_of_an_iteration(tmp_path):
    from mjx_biped import load_config

    cfg = load_config("smoke", ["env.sim.impl=jax", "train.num_envs=8", "ppo.batch_size=8", "ppo.num_minibatches=2",
                                "ppo.unroll_length=4", "ppo.symmetry=loss", "train.eval_every_steps=640",
                                "train.eval_episodes=4", "env.episode_length=20"])  # fmt: skip
    ms = train_breakdown.breakdown(cfg, repeats=1)
    assert set(train_breakdown.STAGES) <= set(ms) and ms["env_steps"] == 8 * 2 * 4
    # the stages that are whole programs cost time; the differences may come out below 0 within noise
    assert ms["physics"] > 0 and ms["update"] > 0 and ms["eval"] > 0 and ms["iteration"] > 0
    rows = [{**ms, "num_envs": 8, "total": sum(max(ms[k], 0.0) for k in train_breakdown.STAGES)}]
    train_breakdown.plot(rows, tmp_path / "bars.png")
    assert (tmp_path / "bars.png").stat().st_size > 0


def test_cpu_baseline_of_one_sample_is_its_own_best():
    from mjx_biped import load_config

    c = env_step.bench_mujoco_cpu(load_config("paper"), num_envs=4, steps=2, threads=2, repeats=1)
    assert c["best_phys_sps"] == c["phys_sps"] > 0 and c["threads"] == 2


def test_solver_budget_errors_are_per_state_norm_ratios():
    rng = np.random.default_rng(3)
    ref, x = rng.normal(size=(50, 4)), rng.normal(size=(50, 4))
    ref[7] = 0.0  # a state without constraint force is compared absolutely, not divided by zero
    ratios = [np.sqrt(np.sum((x[i] - ref[i]) ** 2)) / max(np.sqrt(np.sum(ref[i] ** 2)), 1e-6) for i in range(50)]
    med, p99 = solver_budget.relative_error(x, ref)
    assert med == pytest.approx(np.median(ratios)) and p99 == pytest.approx(np.percentile(ratios, 99))
    assert solver_budget.parse_budget("4/8") == (4, 8)
    for bad in ("4", "4/0", "a/b"):
        with pytest.raises(argparse.ArgumentTypeError):
            solver_budget.parse_budget(bad)


def test_solver_budget_table_on_policy_states(capsys):
    common = ["--every", "60", "--repeats", "1", "--batch", "40", "--no-record"]
    # MJX at the reference budget only: each budget is a compile of its own (minutes of the suite on 2 cores)
    assert solver_budget.main(["--impl", "c", "--budget", "1/1", "20/50", *common]) == 0
    assert solver_budget.main(["--impl", "jax", "--budget", "20/50", *common]) == 0
    out = capsys.readouterr().out
    rows = {tuple(r.split(" | ")[:2]): r.split(" | ") for r in out.splitlines() if " | " in r and "|" != r[0]}
    # 20/50 is C MuJoCo's own converged answer, and it converges there (from the warm starts impl=c's stepping
    # leaves, the last substep's change of velocity: a few states end 1e-5 from the 100-iteration answer)
    c20 = rows[("C MuJoCo", "20/50")]
    assert c20[5:7] == ["0.0%", "-"]
    for cell in c20[2:5]:
        median, p99 = (float(v) for v in cell.split(" / "))
        assert median == 0.0 and p99 < 1e-4, cell
    one = rows[("C MuJoCo", "1/1")]
    assert 0.0 <= float(one[5].rstrip("%")) <= 100.0 and float(one[3].split(" / ")[1]) > 0  # one iteration is short
    jax_row = rows[("MJX jax", "20/50")]
    assert jax_row[5] == "-" and float(jax_row[4].split(" / ")[0]) < 1e-2  # float32 against the float64 reference


def test_solver_budget_random_actions_and_bad_inputs(capsys):
    rc = solver_budget.main(["--policy", "random", "--impl", "c", "--budget", "2/2", "--every", "40", "--no-record"])
    assert rc == 0 and "states from 8 C MuJoCo episodes" in capsys.readouterr().out
    for bad in (
        ["--policy", "nowhere.npz"],
        ["--policy", "random", "--config", "nope"],
        ["--every", "0"],
        ["--batch", "-1"],
    ):
        with pytest.raises(SystemExit) as e:
            solver_budget.main([*bad, "--impl", "c", "--no-record"])
        assert e.value.code == 2
    err = capsys.readouterr().err
    assert "nowhere.npz: no such file" in err and "nope" in err and "must be >= 1" in err


def test_compare_runs_lines_up_the_env_steps_both_runs_logged(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("env_steps,episode/length,episode/fall\n1000000,20,1.0\n2000000,35.5,0.5\n")
    b.write_text("env_steps,episode/length\n2000000,50\n3000000,70\n")
    assert compare_runs.main(["--run", f"A={a}", "--run", f"B={b}", "--metric", "episode/length",
                              "--metric", "episode/fall", "--out", str(tmp_path / "c.png")]) == 0  # fmt: skip
    out = capsys.readouterr().out
    # only 2 M is in both; a column a run lacks stays blank
    assert "| 2.00 M | 35.5 | 50.0 | 0.50 |  |" in out and "1.00 M" not in out and "3.00 M" not in out
    assert (tmp_path / "c.png").stat().st_size > 0
    with pytest.raises(SystemExit):
        compare_runs.main(["--run", f"A={a}", "--run", f"A={b}"])
    with pytest.raises(SystemExit):
        compare_runs.main(["--run", f"A={a}", "--metric", "episode/nothing"])
    with pytest.raises(SystemExit):
        compare_runs.main(["--run", f"A={tmp_path / 'missing.csv'}"])


def test_compare_runs_keeps_a_runs_colour_in_every_panel(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    figs = []
    monkeypatch.setattr(plt, "close", figs.append)  # keep the figure to look at its lines
    runs = {
        "A": {"env_steps": np.array([1e6, 2e6]), "episode/length": np.array([20.0, 30.0])},
        "B": {"env_steps": np.array([1e6, 2e6]), "episode/length": np.array([25.0, 35.0]),
              "episode/term/progress": np.array([1.0, 2.0])},
    }  # fmt: skip
    compare_runs.figure(runs, ["episode/length", "episode/term/progress"], tmp_path / "c.png")
    colour = [{line.get_label(): line.get_color() for line in ax.get_lines()} for ax in figs[0].axes]
    assert colour[0]["B"] == colour[1]["B"] != colour[0]["A"] and "A" not in colour[1]


def _fake_run(path, success, marks):
    path.mkdir()
    rows = ["env_steps,wall_time_s,episode/success,episode/collision,episode/fall,eval/success_rate,loss/asymmetry"]
    rows += [f"{s * 1e6},{s * 2.0},{v},0.1,0.05,{v if s % 2 == 0 else ''},0.25" for s, v in success]
    (path / "metrics.csv").write_text("\n".join(rows) + "\n")
    sessions = [{"device": "GPU A"}, {"device": "GPU B"}]
    (path / "summary.json").write_text(json.dumps({"eval_success_first_reached": marks, "sessions": sessions}))
    return path


def test_ablation_rows_from_run_files(tmp_path, capsys):
    """One row per run: last values, the cards, first success marks; evaluate's numbers beside them."""
    a = _fake_run(tmp_path / "a", [(2, 0.2), (4, 0.6), (5, 0.7)], {"0.5": {"env_steps": 4e6, "wall_time_s": 8.0}})
    b = _fake_run(tmp_path / "b", [(2, 0.0), (4, 0.1)], {})
    ev = tmp_path / "ev"
    ev.mkdir()
    (ev / "summary.json").write_text(json.dumps({
        "paper_layout": {"success_rate": 0.5}, "start_headings_success": 0.25,
        "random_layouts": {"success_rate": 0.75, "collision_rate": 0.2, "fall_rate": 0.05,
                           "mean_abs_sideways_speed": 0.14, "detour_left_fraction": 0.54, "mean_asymmetry": 0.042},
    }))  # fmt: skip
    row = ablation.run_row(a)
    assert row["env steps (M)"] == "5.0" and row["wall (s)"] == "10" and row["card"] == "GPU A, GPU B"
    assert row["eval success"] == "0.60" and row["success"] == "0.70" and row["asymmetry"] == "0.250"
    assert row["to 50% (M / s)"] == "4 / 8" and row["to 90% (M / s)"] == "not reached"
    out = tmp_path / "fig.png"
    assert ablation.main(["--run", f"a={a}", "--run", f"b={b}", "--eval", f"a={ev}", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| a | 5.0 | 10 |" in text and "| b | 4.0 | 8 |" in text and out.is_file()
    assert "0.54" in text.splitlines()[2] and "0.042" in text.splitlines()[2]
    with pytest.raises(SystemExit):
        ablation.main(["--run", f"a={a}", "--eval", f"zzz={ev}"])
    with pytest.raises(SystemExit):
        ablation.main(["--run", f"a={tmp_path / 'missing'}"])


@pytest.mark.parametrize("config", ["paper", "navigate", "smoke", "random_relative"])
def test_train_scaling_builds_a_run_for_every_shipped_config(config):
    """The paper config's evaluation-ended stages made train_scaling.py stop at once; none may now."""
    import train_scaling

    for n in (1024, 8192):
        cfg = train_scaling.train_config(config, 2, train_scaling.sized(config, n, []))
        assert cfg.train.num_envs == n and cfg.train.eval_every_steps == 0 and not cfg.curriculum.stages
        # a call is one PPO iteration whatever the config's log interval: a small CPU run takes minutes, not hours
        assert cfg.train.iterations_per_call == 1
        per_iteration = cfg.ppo.batch_size * cfg.ppo.num_minibatches * cfg.ppo.unroll_length
        assert cfg.train.num_timesteps == 2 * per_iteration


def test_robustness_table_reads_each_evaluations_physics_section(tmp_path, capsys):
    from mjx_biped.robustness import physics_settings

    for name, success in (("a", 0.9), ("b", 0.4)):
        rows = [{"group": st.group, "value": st.value, "episodes": 20, "success_rate": success, "fall_rate": 0.1}
                for st in physics_settings()]  # fmt: skip
        (tmp_path / name).mkdir()
        physics = {"rows": rows, "push_survived_half_N_s": {"push side": 12.5, "push front/back": None}}
        (tmp_path / name / "summary.json").write_text(json.dumps({"physics": physics}))
    assert robustness_table.main(["--eval", f"a={tmp_path / 'a'}", "--eval", f"b={tmp_path / 'b'}",
                                  "--no-append"]) == 0  # fmt: skip
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[2].startswith("| a | 20 | 0.90 (0.10) |") and lines[2].endswith("| 12 / beyond |")
    assert lines[3].count("0.40 (0.10)") == len(robustness_table.COLUMNS)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "summary.json").write_text("{}")
    with pytest.raises(SystemExit, match="no physics section"):
        robustness_table.main(["--eval", f"c={tmp_path / 'c'}", "--no-append"])
