"""Compare training runs side by side: a table at the env steps they share, and one figure.

Each run is its ``metrics.csv`` (``train.py --output R`` writes ``R/metrics.csv``), named on the
command line. Rows are matched by env steps (to 0.01 M), so only runs logged at the same
``train.log_every_steps`` line up; the table has one column per run and metric.

    python benchmarks/compare_runs.py --run "penalty=RUN_A/metrics.csv" --run "penalty + progress=RUN_B/metrics.csv" \\
        --metric episode/length --metric episode/final_distance --out cmp.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mjx_biped.plotting import read_csv

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import named_path  # noqa: E402

DEFAULT_METRICS = ("episode/length", "episode/final_distance", "episode/fall", "episode/reached", "episode/success")


def parse_run(text: str) -> tuple[str, Path]:
    return named_path(text, "--run")


def table(runs: dict[str, dict[str, np.ndarray]], metrics: list[str]) -> str:
    """Markdown: one row per env-steps value every run logged, one column per metric and run."""
    keyed = {name: {round(float(s) / 1e6, 2): i for i, s in enumerate(d["env_steps"])} for name, d in runs.items()}
    shared = sorted(set.intersection(*(set(k) for k in keyed.values())))
    head = ["env steps"] + [f"{m.removeprefix('episode/')}: {name}" for m in metrics for name in runs]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for steps in shared:
        cells = [f"{steps:.2f} M"]
        for m in metrics:
            for name, d in runs.items():
                v = d[m][keyed[name][steps]] if m in d else np.nan
                cells.append("" if not np.isfinite(v) else f"{v:.1f}" if abs(v) >= 10 else f"{v:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(runs: dict[str, dict[str, np.ndarray]], metrics: list[str], out: Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics), 3.8), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        for i, (name, d) in enumerate(runs.items()):
            if m in d:  # a run's colour is the same in every panel, also where an earlier run lacks the metric
                ok = np.isfinite(d[m])
                ax.plot(d["env_steps"][ok] / 1e6, d[m][ok], marker=".", lw=1.5, label=name, color=f"C{i}")
        ax.set_xlabel("env steps (M)")
        ax.set_ylabel(m)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=parse_run, action="append", required=True, help="NAME=PATH/metrics.csv")
    p.add_argument("--metric", action="append", default=[], help=f"a metrics.csv column (default: {DEFAULT_METRICS})")
    p.add_argument("--out", type=Path, help="also write the figure to this PNG")
    p.add_argument("--title", default="")
    args = p.parse_args(argv)
    names = [n for n, _ in args.run]
    if len(set(names)) != len(names):
        p.error(f"--run names must differ, got {names}")
    runs = {name: read_csv(path) for name, path in args.run}
    empty = [name for name, d in runs.items() if "env_steps" not in d]
    if empty:
        p.error(f"no logged rows yet in {empty}")
    metrics = args.metric or list(DEFAULT_METRICS)
    missing = [m for m in metrics if not any(m in d for d in runs.values())]
    if missing:
        p.error(f"no run has the column(s) {missing}; columns: {sorted(next(iter(runs.values())))}")
    print(table(runs, metrics))
    if args.out:
        print(f"figure: {figure(runs, metrics, args.out, args.title)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
