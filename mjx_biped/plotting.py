"""Figures: learning curves (paper Fig. 3), time to success, top-view trajectories (Fig. 2), robustness, layouts.

Matplotlib with the non-interactive Agg backend; NumPy inputs only. Axes name
the paper's directions: x is sagittal (forward from the paper's start), y
frontal (sideways). Outcomes have one colour and marker everywhere.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjx_biped import atomic
from mjx_biped.episode import FALL_CAUSE_KEYS, FALL_CAUSES

OUTCOME_STYLE = {  # colour, marker for the end of a path
    "success": ("tab:blue", "o"),
    "collision": ("tab:red", "X"),
    "fall": ("tab:purple", "v"),
    "timeout": ("tab:gray", "s"),
}
X_LABEL = "x (m), sagittal"
Y_LABEL = "y (m), frontal"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out_png: str | Path, dpi: int, layout: bool = True) -> Path:
    """Write the figure whole or not at all (a run killed while plotting keeps the last figure), then close it."""
    out_png = Path(out_png)
    if layout:
        fig.tight_layout()
    atomic.write_with(out_png, lambda f: fig.savefig(f, dpi=dpi, format=out_png.suffix.lstrip(".") or "png"))
    _plt().close(fig)
    return out_png


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    with Path(path).open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


# thin purple lines under the fall rate, one per entry of episode.FALL_CAUSES: which rule ended the falls
FALL_CAUSE_LINES = (":", (0, (1, 3)), "-.", (0, (5, 2, 1, 2, 1, 2)))


def learning_figure(data: dict[str, np.ndarray], title: str = ""):
    """The learning-curve figure of a metrics table (columns of `read_csv`)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(20, 4.2))
    if not data or "env_steps" not in data:
        for ax in axes:
            ax.text(0.5, 0.5, "no data yet", ha="center", va="center", transform=ax.transAxes)
        return fig
    x = data["env_steps"] / 1e6
    panels = (("episode/return", "episode return"), ("episode/length", "episode length (steps)"),
              ("episode/final_distance", "final distance to the destination (m)"))  # fmt: skip
    for ax, (key, label) in zip(axes[:3], panels):
        if key in data:
            ax.plot(x, data[key], lw=1.5, color="tab:blue")
        ax.set_ylabel(label)
    if "episode/final_distance" in data:
        axes[2].set_ylim(bottom=0)
    ax = axes[3]
    # beside the outcomes, first arrival whether or not the robot stayed: its gap to success is walking on
    for name, (color, marker) in {**OUTCOME_STYLE, "reached": ("tab:green", "^")}.items():
        key = f"episode/{name}"
        if key in data and np.isfinite(data[key]).any():
            # success drawn last and thickest: it is the one that matters
            top = name == "success"
            ax.plot(x, data[key], color=color, lw=2.5 if top else 1.2, zorder=3 if top else 2,
                    label=f"{name} (training episodes)")  # fmt: skip
        ekey = f"eval/{name}_rate"
        if ekey in data and np.isfinite(data[ekey]).any():
            ok = np.isfinite(data[ekey])
            ax.plot(x[ok], data[ekey][ok], ls="--", marker=marker, ms=5, color=color, lw=1, zorder=4,
                    label=f"{name} (evaluation)")  # fmt: skip
    for cause, cause_key, ls in zip(FALL_CAUSES, FALL_CAUSE_KEYS, FALL_CAUSE_LINES, strict=True):
        key = f"episode/fall/{cause_key}"
        # causes that never ended an episode stay out of the legend
        if key in data and np.nanmax(data[key], initial=0.0) > 0:
            ax.plot(x, data[key], color=OUTCOME_STYLE["fall"][0], lw=0.9, ls=ls, label=f"fall: {cause}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("share of episodes")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    else:  # a run shorter than one episode
        ax.text(0.5, 0.5, "no finished episode yet", ha="center", va="center", transform=ax.transAxes)
    if "curriculum/stage" in data:
        stage = data["curriculum/stage"]
        changes = np.flatnonzero(np.diff(stage) != 0) + 1
        for a in axes:
            for i in changes:
                a.axvline(x[i], color="k", lw=0.8, ls=":")
        if len(changes):
            axes[0].plot([], [], color="k", lw=0.8, ls=":", label="curriculum stage change")
            axes[0].legend(fontsize=8)
    for a in axes:
        a.set_xlabel("env steps (M)")
        a.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def learning_curves(metrics_csv: str | Path, out_png: str | Path, title: str = "") -> Path:
    """Episode return, episode length, final distance and the outcome rates against env steps.

    The outcome panel also draws the first-arrival (``reached``) rate. Training rates are lines; the
    trainer's evaluation is drawn with markers; falls are split by cause where the log has the columns;
    curriculum stage changes are vertical lines.
    """
    return _save(learning_figure(read_csv(metrics_csv), title), out_png, 110)


def success_curves(runs: dict[str, str | Path], out_png: str | Path, title: str = "",
                   marks: Sequence[float] = (0.5, 0.9, 0.95)) -> Path:  # fmt: skip
    """The trainer's evaluation success against env steps and against wall-clock, one line per run.

    ``runs``: name -> metrics.csv; runs without evaluations are left out. Dotted lines at ``marks``.
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for i, (name, path) in enumerate(runs.items()):
        d = read_csv(path)
        if "eval/success_rate" not in d:
            continue
        ok = np.isfinite(d["eval/success_rate"])
        for ax, x, scale in ((axes[0], "env_steps", 1e6), (axes[1], "wall_time_s", 1.0)):
            ax.plot(d[x][ok] / scale, d["eval/success_rate"][ok], marker=".", color=f"C{i % 10}", label=name)
    for ax, label in zip(axes, ("env steps (M)", "wall-clock (s, compile included)")):
        for m in marks:
            ax.axhline(m, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel(label)
        ax.set_ylabel("evaluation success (MJX, trainer)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, out_png, 110)


def draw_layout(ax, scenario, paths: Sequence[np.ndarray] = (), outcomes: Sequence[str] | None = None,
                success_radius: float = 0.3, title: str = "", legend: bool = True) -> None:  # fmt: skip
    """One top view on ``ax``: obstacles, destination and its success circle, start and heading, paths."""
    plt = _plt()
    for xy, r, on in zip(scenario.obstacles_xy, scenario.obstacle_radius, scenario.obstacle_active):
        if on:
            ax.add_patch(plt.Circle(xy, r, color="tab:red", alpha=0.85))
    ax.add_patch(plt.Circle(scenario.goal_xy, success_radius, color="tab:green", fill=False, lw=1.5, ls="--"))
    ax.plot(*scenario.goal_xy, marker="*", ms=14, color="tab:green", ls="")
    sx, sy = np.asarray(scenario.start_xy, dtype=float)
    yaw = float(scenario.start_yaw)
    ax.annotate("", xy=(sx + 0.35 * np.cos(yaw), sy + 0.35 * np.sin(yaw)), xytext=(sx, sy),
                arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))  # fmt: skip
    ax.plot(sx, sy, marker="o", ms=6, color="k", ls="")
    seen = set()
    for i, p in enumerate(paths):
        p = np.asarray(p)
        if len(p) == 0:
            continue
        name = outcomes[i] if outcomes is not None else "success"
        color, marker = OUTCOME_STYLE.get(name, ("tab:gray", "."))
        ax.plot(p[:, 0], p[:, 1], color=color, lw=1.1, alpha=0.75)
        ax.plot(p[-1, 0], p[-1, 1], marker=marker, color=color, ms=6, ls="", label=None if name in seen else name)
        seen.add(name)
    ax.plot([], [], color="tab:red", marker="o", ls="", label="obstacle")
    ax.plot([], [], color="tab:green", marker="*", ls="", label="destination")
    ax.plot([], [], color="k", marker="o", ls="", label="start (arrow: heading)")
    ax.set_aspect("equal")
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=7)
    if title:
        ax.set_title(title, fontsize=10)


def trajectory_plot(paths: Sequence[np.ndarray], scenario, out_png: str | Path, outcomes: Sequence[str] | None = None,
                    success_radius: float = 0.3, title: str = "") -> Path:  # fmt: skip
    """Top view of one layout with the base path of each episode, coloured by outcome."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    draw_layout(ax, scenario, paths, outcomes, success_radius, title)
    return _save(fig, out_png, 120)


def layouts_grid(cases: Sequence[tuple], out_png: str | Path, success_radius: float = 0.3, title: str = "",
                 cols: int = 4) -> Path:  # fmt: skip
    """Equal panels on a regular grid, one per (scenario, path, outcome, panel title)."""
    plt = _plt()
    n = max(len(cases), 1)
    cols = min(cols, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
    span = 0.0
    for sc, path, _, _ in cases:
        pts = np.concatenate([np.asarray(path).reshape(-1, 2), np.asarray(sc.goal_xy).reshape(1, 2),
                              np.asarray(sc.start_xy).reshape(1, 2)])  # fmt: skip
        span = max(span, float(np.max(pts.max(0) - pts.min(0))))
    half = span / 2 + 0.6
    for ax, (sc, path, outcome, panel) in zip(axes.ravel(), cases):
        draw_layout(ax, sc, [path], [outcome], success_radius, panel, legend=False)
        pts = np.concatenate([np.asarray(path).reshape(-1, 2), np.asarray(sc.goal_xy).reshape(1, 2),
                              np.asarray(sc.start_xy).reshape(1, 2)])  # fmt: skip
        c = (pts.max(0) + pts.min(0)) / 2
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
    for ax in axes.ravel()[len(cases) :]:
        ax.set_visible(False)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    for name, (color, marker) in OUTCOME_STYLE.items():
        if name not in labels:
            handles.append(axes.ravel()[0].plot([], [], color=color, marker=marker, ls="")[0])
            labels.append(name)
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    return _save(fig, out_png, 100, layout=False)


def paths_grid(panels: Sequence[tuple], out_png: str | Path, cols: int, title: str = "",
               xlim: tuple = (-0.8, 4.5), ylim: tuple = (-2.0, 2.0)) -> Path:  # fmt: skip
    """Panels on one scale, ``cols`` a row, each (title, scenario, paths, outcomes): many episodes per layout."""
    plt = _plt()
    rows = -(-max(len(panels), 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for ax, (panel, sc, paths, outcomes) in zip(axes.ravel(), panels):
        draw_layout(ax, sc, [np.asarray(p) for p in paths], outcomes, title=panel, legend=False)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / (3.4 * rows)))  # room for the title above the first row
    return _save(fig, out_png, 80, layout=False)


def robustness_plot(rows: Sequence[dict], out_png: str | Path, title: str = "") -> Path:
    """One panel per displaced target and axis: the share of each outcome against the displacement."""
    plt = _plt()
    targets = sorted({r["target"] for r in rows}, reverse=True)  # obstacles, destination
    axes_names = sorted({r["axis"] for r in rows}, reverse=True)  # sagittal, frontal
    fig, axes = plt.subplots(len(targets), len(axes_names), figsize=(6 * len(axes_names), 3.6 * len(targets)),
                             squeeze=False, sharex=True, sharey=True)  # fmt: skip
    direction = {"sagittal": "along x (sagittal)", "frontal": "along y (frontal)"}
    for i, target in enumerate(targets):
        for j, axis in enumerate(axes_names):
            ax = axes[i, j]
            sel = [r for r in rows if r["target"] == target and r["axis"] == axis]
            sel.sort(key=lambda r: r["magnitude_m"])
            mag = np.array([r["magnitude_m"] for r in sel])
            for k, (name, (color, marker)) in enumerate(OUTCOME_STYLE.items()):
                vals = np.array([r.get(f"{name}_rate") or 0.0 for r in sel])
                # a small horizontal offset per outcome keeps coinciding points apart
                ax.plot(mag + 0.012 * (k - 1.5), vals, marker=marker, color=color, lw=2.2 if name == "success" else 1,
                        label=name)  # fmt: skip
            ax.set_title(f"{target} moved {direction.get(axis, axis)}", fontsize=10)
            ax.set_ylim(-0.04, 1.04)
            ax.grid(alpha=0.3)
            if i == len(targets) - 1:
                ax.set_xlabel("displacement (m), random sign per episode")
            if j == 0:
                ax.set_ylabel("share of episodes")
    axes[0, -1].legend(fontsize=8, loc="center right")
    if title:
        fig.suptitle(title)
    return _save(fig, out_png, 110)


PHYSICS_GROUPS = {"push side": "side push (N s)", "push front/back": "front or back push (N s)",
                  "friction": "friction coefficient", "mass": "mass factor", "gains": "PD gain factor",
                  "delay": "action delay (control steps)",
                  "noise": "observation noise (x navigate_robust's)"}  # fmt: skip


def physics_robustness_plot(rows: Sequence[dict], out_png: str | Path, title: str = "") -> Path:
    """One panel per perturbed quantity: success, collision and fall shares against its value; the nominal
    model's success dashed, the middle settings' (all together) in the panel titles' line."""
    plt = _plt()
    groups = [g for g in PHYSICS_GROUPS if any(r["group"] == g for r in rows)]
    fig, axes = plt.subplots(2, (len(groups) + 1) // 2, figsize=(4.2 * ((len(groups) + 1) // 2), 7), squeeze=False,
                             sharey=True)  # fmt: skip
    nominal = next((r for r in rows if r["group"] == "nominal"), None)
    for ax, g in zip(axes.flat, groups):
        sel = sorted((r for r in rows if r["group"] == g), key=lambda r: r["value"])
        x = np.array([r["value"] for r in sel])
        for name in ("success", "collision", "fall"):
            color, marker = OUTCOME_STYLE[name]
            ax.plot(x, [r.get(f"{name}_rate") or 0.0 for r in sel], marker=marker, color=color,
                    lw=2.2 if name == "success" else 1, label=name)  # fmt: skip
        if nominal is not None:
            ax.axhline(nominal["success_rate"], color=OUTCOME_STYLE["success"][0], ls="--", lw=1, label="nominal")
        ax.set_xlabel(PHYSICS_GROUPS[g], fontsize=9)
        ax.set_ylim(-0.04, 1.04)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(groups) :]:
        ax.axis("off")
    axes[0, 0].set_ylabel("share of episodes")
    axes[1, 0].set_ylabel("share of episodes")
    axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, out_png, 110)


def headings_plot(rows: Sequence[dict], paths: dict, scenario, out_png: str | Path, success_radius: float = 0.3,
                  title: str = "") -> Path:  # fmt: skip
    """Start headings: success per heading (left) and one path from each heading on the layout (right)."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [1, 1.4]})
    deg = [r["heading_deg"] for r in rows]
    bottom = np.zeros(len(rows))
    for name, (color, _) in OUTCOME_STYLE.items():
        vals = np.array([r.get(f"{name}_rate") or 0.0 for r in rows])
        a.bar(range(len(rows)), vals, bottom=bottom, color=color, label=name)
        bottom += vals
    a.set_xticks(range(len(rows)), [f"{d:.0f}" for d in deg])
    a.set_xlabel("start heading from the destination's bearing (deg)")
    a.set_ylabel("share of episodes")
    a.set_ylim(0, 1.0)
    a.legend(fontsize=8, loc="lower right")
    a.set_title(f"{rows[0]['episodes']} episodes per heading" if rows else "", fontsize=10)
    outcomes = [paths[d][1] for d in deg]
    draw_layout(b, scenario, [paths[d][0] for d in deg], outcomes, success_radius, "first episode from each heading")
    if title:
        fig.suptitle(title)
    return _save(fig, out_png, 110)
