"""What culling would have saved on a finished seed study, and whether it kept the winners: the rule of
mjx_biped.culling replayed over the members' logged evaluations, for several margins.

    python benchmarks/cull_replay.py benchmarks/runs/2026-12-24-h200-screen4 --at 0.5 0.75 --margin 0.15 0.2 0.3

Each member's score at each evaluation (``--on``: progress, or both: with the success rate) comes from its
metrics.csv: ``eval/progress`` where the study logged it; in studies from before it existed, the training
episodes' progress share ``1 - episode/final_distance / course`` (course: the config's start-destination
distance), a proxy the live rule does not use, said so in the notes. A member's end is its C-MuJoCo
paper-layout success in the study's report.json where there is one (else its last evaluation success); the
winners are the members that end at ``--winner`` or more. Appends the table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path, help="a benchmarks/seeds.py output directory (RECIPE/seed_S/metrics.csv)")
    ap.add_argument("--at", type=float, nargs="+", default=[0.5, 0.75], help="shares of the budget judged at")
    ap.add_argument("--margin", type=float, nargs="+", default=[0.15, 0.2, 0.3], help="margins to replay")
    ap.add_argument("--on", nargs="+", default=["progress", "both"], help="scores to replay (mjx_biped.culling)")
    ap.add_argument("--winner", type=float, default=0.8, help="an end at least this good is a winner")
    ap.add_argument("--no-results", action="store_true", help="print only; append nothing to RESULTS.md")
    return ap.parse_args(argv)


def curves(study: Path) -> tuple[dict, int, bool]:
    """member -> [(env steps, success, progress)] at each evaluation, the budget per member, whether the
    progress is the proxy."""
    from mjx_biped.plotting import read_csv

    cfg = yaml.safe_load((study / "config.yaml").read_text())
    course = math.hypot(*cfg["env"]["scenario"]["paper_destination"])
    target = int(cfg["train"]["num_timesteps"])
    out, proxy = {}, False
    for csv in sorted(study.glob("**/seed_*/metrics.csv")):
        d = read_csv(csv)
        ev = np.isfinite(d["eval/success_rate"])
        if "eval/progress" in d:
            prog = d["eval/progress"]
        else:
            proxy = True
            prog = np.clip(1.0 - d["episode/final_distance"] / course, 0.0, 1.0)
        pts = zip(d["env_steps"][ev].astype(int), d["eval/success_rate"][ev], prog[ev])
        out[str(csv.parent.relative_to(study))] = list(pts)
    if not out:
        raise SystemExit(f"error: {study}: no member metrics.csv")
    return out, target, proxy


def ends(study: Path, members) -> dict[str, float]:
    """member -> its end: C-MuJoCo paper success from report.json, else the last evaluation success."""
    from mjx_biped.plotting import read_csv

    report = study / "report.json"
    if report.exists():
        rows = json.loads(report.read_text())["members"]
        return {r["member"]: r["sets"]["paper"]["rates"]["success"] for r in rows}
    out = {}
    for m in members:
        d = read_csv(study / m / "metrics.csv")
        ok = np.isfinite(d["eval/success_rate"])
        out[m] = float(d["eval/success_rate"][ok][-1])
    return out


def main(argv=None) -> int:
    from mjx_biped.culling import CullRule, replay

    args = parse(argv)
    data, target, proxy = curves(args.study)
    end = ends(args.study, data)
    winners = sorted(m for m in data if end.get(m, 0.0) >= args.winner)
    rows = []
    for on in args.on:
        for margin in args.margin:
            rule = CullRule(tuple(args.at), margin, on=on)
            scored = {m: [(s, rule.score(a, p)) for s, a, p in pts] for m, pts in data.items()}
            r = replay(scored, target, rule)
            stopped = {m: t for m, t in r["stopped_at"].items() if t is not None}
            lost = sorted(m for m in stopped if m in winners)
            who = ", ".join(f"{m} ({t / 1e6:.0f} M)" for m, t in sorted(stopped.items())) or "-"
            rows.append([on, margin, len(stopped), who, f"{r['saved_share']:.0%}", ", ".join(lost) or "none"])
    head = ["score", "margin", "stopped", "members stopped (at)", "budget saved", "winners stopped"]
    table = markdown_table(head, rows)
    how = "training episodes' progress share (a proxy: no eval/progress logged)" if proxy else "eval/progress"
    src = "C-MuJoCo paper success (report.json)" if (args.study / "report.json").exists() else "last eval success"
    notes = (f"{len(data)} members, {target / 1e6:.0f} M env steps each, judged at {args.at} of the budget; score: "
             f"progress, or both = (eval success + progress) / 2; progress from the {how}; winners ({src} >= "
             f"{args.winner:g}): {', '.join(winners) or 'none'}")  # fmt: skip
    print(table)
    print(notes)
    if not args.no_results:
        append_results(f"Culling replayed (benchmarks/cull_replay.py): {args.study.name}", table, notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
