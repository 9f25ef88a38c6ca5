import csv

from mjx_biped.metrics_log import MetricsLog
from mjx_biped.plotting import learning_curves, read_csv


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_late_metrics_widen_the_csv_and_resume_trims(tmp_path):
    log = MetricsLog(tmp_path, total_steps=300, tensorboard=False)
    log.write({"env_steps": 100, "sps": 1.0, "episode/return": 2.0})
    log.write({"env_steps": 200, "sps": 1.0, "episode/return": 3.0, "eval/success_rate": 0.5})
    log.write({"env_steps": 300, "sps": 1.0, "episode/return": 4.0})
    rows = _rows(tmp_path / "metrics.csv")
    assert [r["eval/success_rate"] for r in rows] == ["", "0.5", ""]
    data = read_csv(tmp_path / "metrics.csv")
    assert data["eval/success_rate"][1] == 0.5
    assert learning_curves(tmp_path / "metrics.csv", tmp_path / "lc.png").stat().st_size > 0
    # a resume from step 200 drops the later row and keeps the header
    resumed = MetricsLog(tmp_path, total_steps=300, resume_step=200, tensorboard=False)
    assert [float(r["env_steps"]) for r in _rows(tmp_path / "metrics.csv")] == [100.0, 200.0]
    resumed.write({"env_steps": 300, "sps": 1.0, "episode/return": 5.0})
    assert [r["episode/return"] for r in _rows(tmp_path / "metrics.csv")] == ["2.0", "3.0", "5.0"]


def test_progress_line_has_eta_and_rates(tmp_path):
    log = MetricsLog(tmp_path, total_steps=1000, tensorboard=False)
    row = {"env_steps": 250.0, "sps": 50.0, "episodes": 3.0, "episode/return": 1.5, "episode/length": 20.0,
           "episode/success": 0.0, "episode/collision": 0.25, "episode/fall": 0.5}  # fmt: skip
    line = log.progress(row, elapsed_s=5.0, start_step=0)
    assert "25.0%" in line and "ETA 00:00:15" in line and "collision 0.25" in line
    # the last call may run past the target: the ETA stays at zero, never negative
    over = log.progress({**row, "env_steps": 1014.0}, elapsed_s=20.0, start_step=0)
    assert "101.4%" in over and "ETA 00:00:00" in over
    log.close()
