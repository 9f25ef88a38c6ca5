"""Recipe ablations from training runs: one Markdown row per run, and a time-to-success figure.

Each run is a ``train.py --output`` directory (metrics.csv, summary.json), named on the command line;
``--eval NAME=DIR`` adds the C-MuJoCo columns of ``python -m mjx_biped.evaluate --output DIR`` for it.

    python benchmarks/ablation.py --run "baseline=R0" --run "symmetry=R1" --eval "symmetry=E1" --out fig.png

Columns: env steps and wall-clock at the end, the card, the trainer's last evaluation and the first env
steps / wall-clock at which it reached 50, 90 and 95 % success, the last training window's success,
collision and fall, the policy's asymmetry (``loss/asymmetry``); with an evaluation: C-MuJoCo success on
the paper layout and on random layouts, their collision and fall, the sideways speed either way and the
share of left detours.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from mjx_biped.plotting import read_csv, success_curves

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import named_path  # noqa: E402

MARKS = ("0.5", "0.9", "0.95")


def _last(d: dict, key: str) -> float:
    v = d.get(key)
    if v is None:
        return math.nan
    ok = np.isfinite(v)
    return float(v[ok][-1]) if ok.any() else math.nan


def _fmt(v, digits: int = 2) -> str:
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def run_row(run: Path) -> dict:
    """What one run's metrics.csv and summary.json say, by column name."""
    d = read_csv(run / "metrics.csv")
    s = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() else {}
    marks = s.get("eval_success_first_reached") or {}
    devices = sorted({x.get("device", "?") for x in s.get("sessions") or []}) or [s.get("device", "?")]
    row = {
        "env steps (M)": _fmt(_last(d, "env_steps") / 1e6, 1),
        "wall (s)": _fmt(_last(d, "wall_time_s"), 0),
        "card": ", ".join(devices),
        "eval success": _fmt(_last(d, "eval/success_rate")),
        "success": _fmt(_last(d, "episode/success")),
        "collision": _fmt(_last(d, "episode/collision")),
        "fall": _fmt(_last(d, "episode/fall")),
        "asymmetry": _fmt(_last(d, "loss/asymmetry"), 3),
    }
    for m in MARKS:
        hit = marks.get(m)
        pct = f"{float(m):.0%}"
        row[f"to {pct} (M / s)"] = f"{hit['env_steps'] / 1e6:.0f} / {hit['wall_time_s']:.0f}" if hit else "not reached"
    return row


def eval_row(ev: Path) -> dict:
    """The C-MuJoCo columns of an evaluate summary.json."""
    s = json.loads((ev / "summary.json").read_text())
    pl, rl = s.get("paper_layout") or {}, s.get("random_layouts") or {}
    return {
        "C: paper layout": _fmt(pl.get("success_rate")),
        "C: headings": _fmt(s.get("start_headings_success")),
        "C: random layouts": _fmt(rl.get("success_rate")),
        "C: collision": _fmt(rl.get("collision_rate")),
        "C: fall": _fmt(rl.get("fall_rate")),
        "C: abs sideways (m/s)": _fmt(rl.get("mean_abs_sideways_speed")),
        "C: left detours": _fmt(rl.get("detour_left_fraction")),
        "C: asymmetry": _fmt(rl.get("mean_asymmetry"), 3),
    }


def table(rows: dict[str, dict]) -> str:
    cols = list(dict.fromkeys(k for r in rows.values() for k in r))
    lines = ["| run | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 1)]
    lines += ["| " + " | ".join([name, *(r.get(c, "") for c in cols)]) + " |" for name, r in rows.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, type=lambda t: named_path(t, "--run", "dir"),
                    help="NAME=RUN_DIR (train.py --output)")  # fmt: skip
    ap.add_argument("--eval", action="append", default=[], type=lambda t: named_path(t, "--eval", "dir"),
                    help="NAME=EVAL_DIR (python -m mjx_biped.evaluate --output) for the run NAME")  # fmt: skip
    ap.add_argument("--out", type=Path, help="time-to-success figure (PNG)")
    args = ap.parse_args(argv)
    runs = dict(args.run)
    rows = {name: run_row(path) for name, path in runs.items()}
    for name, ev in args.eval:
        if name not in rows:
            ap.error(f"--eval {name}: no --run of that name")
        rows[name].update(eval_row(ev))
    print(table(rows))
    if args.out:
        print(f"figure: {success_curves({n: r / 'metrics.csv' for n, r in runs.items()}, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
