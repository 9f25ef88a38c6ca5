import warnings

from conftest import csv_rows

from mjx_biped.metrics_log import MetricsLog
from mjx_biped.plotting import learning_curves, learning_figure, read_csv


def test_late_metrics_widen_the_csv_and_resume_trims(tmp_path):
    log = MetricsLog(tmp_path, total_steps=300, tensorboard=False)
    log.write({"env_steps": 100, "sps": 1.0, "episode/return": 2.0})
    log.write({"env_steps": 200, "sps": 1.0, "episode/return": 3.0, "eval/success_rate": 0.5})
    log.write({"env_steps": 300, "sps": 1.0, "episode/return": 4.0})
    rows = csv_rows(tmp_path / "metrics.csv")
    assert [r["eval/success_rate"] for r in rows] == ["", "0.5", ""]
    data = read_csv(tmp_path / "metrics.csv")
    assert data["eval/success_rate"][1] == 0.5
    assert learning_curves(tmp_path / "metrics.csv", tmp_path / "lc.png").stat().st_size > 0
    # a resume from step 200 drops the later row and keeps the header
    resumed = MetricsLog(tmp_path, total_steps=300, resume_step=200, tensorboard=False)
    assert [float(r["env_steps"]) for r in csv_rows(tmp_path / "metrics.csv")] == [100.0, 200.0]
    resumed.write({"env_steps": 300, "sps": 1.0, "episode/return": 5.0})
    assert [r["episode/return"] for r in csv_rows(tmp_path / "metrics.csv")] == ["2.0", "3.0", "5.0"]


def test_curves_of_a_run_shorter_than_an_episode(tmp_path):
    log = MetricsLog(tmp_path, total_steps=100, tensorboard=False)
    log.write({"env_steps": 100, "sps": 1.0, "episode/return": float("nan")})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no outcome to draw: a note on the panel, not an empty legend's warning
        assert learning_curves(tmp_path / "metrics.csv", tmp_path / "lc.png").stat().st_size > 0


def test_progress_line_has_eta_from_the_steady_rate_and_rates(tmp_path):
    log = MetricsLog(tmp_path, total_steps=1000, tensorboard=False)
    row = {"env_steps": 250.0, "sps": 50.0, "episodes": 3.0, "episode/return": 1.5, "episode/length": 20.0,
           "episode/success": 0.25, "episode/collision": 0.25, "episode/fall": 0.5, "episode/timeout": 0.0,
           "episode/reached": 0.5}  # fmt: skip
    first = log.progress(row, None)  # after the first call: no steady rate yet, so no ETA
    assert "25.0%" in first and "ETA --:--:--" in first and "sps after the next call" in first
    line = log.progress(row, 50.0, "stage 1/2 easy")
    assert "ETA 00:00:15" in line and "50 sps" in line and "stage 1/2 easy" in line
    assert "success 0.25 | collision 0.25 | fall 0.50 | timeout 0.00 | reached 0.50" in line
    split = log.progress({**row, "episode/fall/base_low": 0.25, "episode/fall/legs_crossing": 0.25}, 50.0)
    assert "| fall 0.50 (base low 0.25, legs crossing 0.25) | timeout 0.00 |" in split
    done = log.progress({**row, "env_steps": 1000.0}, 50.0)
    assert "100.0%" in done and "ETA 00:00:00" in done
    log.close()


def test_curves_split_falls_by_cause_and_draw_the_final_distance(tmp_path):
    log = MetricsLog(tmp_path, total_steps=300, tensorboard=False)
    for step, low, crossing in ((100, 0.4, 0.0), (200, 0.2, 0.1), (300, 0.1, 0.0)):
        log.write({"env_steps": step, "sps": 1.0, "episode/return": 1.0, "episode/fall": low + crossing,
                   "episode/final_distance": 3.0 - step / 100, "episode/fall/base_low": low,
                   "episode/fall/legs_crossing": crossing, "episode/fall/diverged": 0.0,
                   "episode/reached": step / 1000})  # fmt: skip
    fig = learning_figure(read_csv(tmp_path / "metrics.csv"))
    import matplotlib.pyplot as plt  # after learning_figure: it picks the non-interactive backend

    plt.close(fig)  # read below, drawn nowhere
    outcomes = fig.axes[3].get_legend_handles_labels()[1]
    # a cause that ended some episode gets a line; one that never did stays out of the legend
    assert "fall: base low" in outcomes and "fall: legs crossing" in outcomes
    assert "fall: diverged" not in outcomes and "fall: base high" not in outcomes
    # the first-arrival rate is drawn beside the outcomes; the evaluation's only where the log has it
    reached = fig.axes[3].get_lines()[outcomes.index("reached (training episodes)")]
    assert list(reached.get_ydata()) == [0.1, 0.2, 0.3] and "reached (evaluation)" not in outcomes
    (distance,) = fig.axes[2].get_lines()
    assert list(distance.get_ydata()) == [2.0, 1.0, 0.0]
    assert "distance" in fig.axes[2].get_ylabel()
