"""Figures: learning curves (paper Fig. 3), top-view trajectories (Fig. 2), robustness.

Matplotlib with the non-interactive Agg backend; NumPy inputs only.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out_png: str | Path, dpi: int) -> Path:
    out_png = Path(out_png)
    fig.tight_layout()
    fig.savefig(out_png, dpi=dpi)
    _plt().close(fig)
    return out_png


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    with Path(path).open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def learning_curves(metrics_csv: str | Path, out_png: str | Path, title: str = "") -> Path:
    """Episode return and episode length against env steps."""
    plt = _plt()
    data = read_csv(metrics_csv)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    if data and "env_steps" in data:
        x = data["env_steps"] / 1e6
        panels = [
            ("episode/return", "episode return"),
            ("episode/length", "episode length (steps)"),
        ]
        for ax, (key, label) in zip(axes[:2], panels):
            if key in data:
                ax.plot(x, data[key], lw=1.5)
            ax.set_xlabel("env steps (M)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        ax = axes[2]
        for key, label in (("episode/success", "success"), ("episode/collision", "collision"),
                           ("episode/fall", "fall"), ("eval/success_rate", "eval success")):  # fmt: skip
            if key in data and np.isfinite(data[key]).any():
                ok = np.isfinite(data[key])  # evaluation rows are sparse: join the points that exist
                ax.plot(x[ok], data[key][ok], "o-" if key.startswith("eval/") else "-", lw=1.5, ms=3, label=label)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("env steps (M)")
        ax.set_ylabel("rate")
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    else:
        for ax in axes:
            ax.text(0.5, 0.5, "no data yet", ha="center", va="center", transform=ax.transAxes)
    if title:
        fig.suptitle(title)
    return _save(fig, out_png, 110)


def trajectory_plot(
    paths: Sequence[np.ndarray],
    scenario,
    out_png: str | Path,
    success: Sequence[bool] | None = None,
    success_radius: float = 0.3,
    title: str = "",
) -> Path:
    """Top view: base paths, obstacles (red discs) and the destination."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    for i, (xy, r, on) in enumerate(zip(scenario.obstacles_xy, scenario.obstacle_radius, scenario.obstacle_active)):
        if on:
            ax.add_patch(plt.Circle(xy, r, color="tab:red", alpha=0.85, label="obstacle" if i == 0 else None))
    ax.add_patch(plt.Circle(scenario.goal_xy, success_radius, color="red", fill=False, lw=2, ls="--"))
    ax.plot(*scenario.goal_xy, marker="*", ms=16, color="red", ls="", label="destination")
    ax.plot(*scenario.start_xy, marker="o", ms=8, color="k", ls="", label="start")
    for i, p in enumerate(paths):
        p = np.asarray(p)
        ok = True if success is None else bool(success[i])
        ax.plot(p[:, 0], p[:, 1], color="tab:blue" if ok else "tab:orange", lw=1.2, alpha=0.7)
    ax.plot([], [], color="tab:blue", label="base path (success)")
    if success is not None and not all(success):
        ax.plot([], [], color="tab:orange", label="base path (failure)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return _save(fig, out_png, 120)


def robustness_plot(rows: Sequence[dict], out_png: str | Path, title: str = "") -> Path:
    """Success, collision and fall rate against displacement magnitude, one line per (target, axis)."""
    plt = _plt()
    names = ("success_rate", "collision_rate", "fall_rate")
    fig, axes = plt.subplots(1, len(names), figsize=(16, 4), sharex=True)
    groups = sorted({(r["target"], r["axis"]) for r in rows})
    for target, axis in groups:
        sel = sorted((r for r in rows if r["target"] == target and r["axis"] == axis), key=lambda r: r["magnitude_m"])
        mag = [r["magnitude_m"] for r in sel]
        ls = "-" if target == "obstacles" else "--"
        label = f"{target}, {axis}"
        for ax, name in zip(axes, names):
            ax.plot(mag, [r[name] for r in sel], ls, marker="o", label=label)
    for ax, name in zip(axes, names):
        ax.set_xlabel("displacement magnitude (m)")
        ax.set_ylabel(name.replace("_", " "))
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, out_png, 110)
