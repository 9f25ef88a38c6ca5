"""Which member a population would have kept, on finished seed studies: train.py's choice (the best last
evaluation, mjx_biped.population.choose) made within each recipe's seeds, against those members' C-MuJoCo
success in the study's report.

    python benchmarks/population_replay.py benchmarks/runs/2026-12-23-h200-screen1 \
        benchmarks/runs/2026-12-24-h200-screen4

Each recipe of a study is read as a population of its seeds. Per recipe: every member's last MJX evaluation and
C-MuJoCo success per report set, the member kept, and what a single run of that recipe gets on average (the
members' mean) and at worst; then the population's default culling (``population.cull_at``, ``cull_margin``,
``cull_on``) replayed within the recipe on the members' logged evaluations (mjx_biped.culling.replay, the
scores as benchmarks/cull_replay.py reads them), who it stops, the budget it saves and whether the member kept
is the same. Appends the table to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, markdown_table  # noqa: E402


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("studies", type=Path, nargs="+", help="benchmarks/seeds.py outputs with report.json")
    ap.add_argument("--no-results", action="store_true", help="print only; append nothing to RESULTS.md")
    return ap.parse_args(argv)


def groups(study: Path) -> dict[str, dict]:
    """Per recipe: {member: {"eval": last evaluation row, "c": {set: success}}} of a study with a report."""
    seeds = json.loads((study / "seeds.json").read_text())
    report = {m["member"]: m["sets"] for m in json.loads((study / "report.json").read_text())["members"]}
    out: dict[str, dict] = {}
    for name, final in zip(seeds["members"], seeds["final"]):
        if name not in report:
            continue
        recipe = name.rpartition("/")[0] or "(config)"
        c = {s: v["rates"]["success"] for s, v in report[name].items()}
        out.setdefault(recipe, {})[name] = {"eval": final, "c": c}
    return out


def culled(study: Path, names: list[str]) -> tuple[dict, float]:
    """(member -> env steps it would stop at, share of the budget saved) under the population's default rule."""
    import cull_replay

    from mjx_biped.config import PopulationConfig
    from mjx_biped.culling import replay as replay_rule

    rule = PopulationConfig().rule()
    data, target, _ = cull_replay.curves(study)
    scored = {m: [(s, rule.score(a, pr)) for s, a, pr in data[m]] for m in names}
    got = replay_rule(scored, target, rule)
    return {m: t for m, t in got["stopped_at"].items() if t is not None}, got["saved_share"]


def replay(study: Path) -> list[dict]:
    from mjx_biped.population import choose

    rows = []
    for recipe, members in groups(study).items():
        kept = choose({n: m["eval"] for n, m in members.items()}, {})
        stopped, saved = culled(study, list(members))
        kept_culling = choose({n: m["eval"] for n, m in members.items()}, stopped)
        sets = list(next(iter(members.values()))["c"])
        mean = {s: sum(m["c"][s] for m in members.values()) / len(members) for s in sets}
        worst = {s: min(m["c"][s] for m in members.values()) for s in sets}
        rows.append({"study": study.name, "recipe": recipe, "members": members, "kept": kept, "sets": sets,
                     "kept_c": members[kept]["c"], "mean": mean, "worst": worst, "stopped": stopped, "saved": saved,
                     "kept_culling": kept_culling})  # fmt: skip
    return rows


def _rates(d: dict, sets: list[str]) -> str:
    return " / ".join(f"{d[s]:.2f}" for s in sets)


def table(rows: list[dict]) -> str:
    head = ["study", "recipe", "members: last MJX eval -> C paper", "kept", "kept: C sets", "one run, mean",
            "one run, worst", "culled (at)", "budget saved", "kept with culling"]  # fmt: skip
    body = []
    for r in rows:
        who = ", ".join(f"{n.rpartition('/')[2]} {_fmt(m['eval'].get('eval/success_rate'))} -> {m['c']['paper']:.2f}"
                        for n, m in r["members"].items())  # fmt: skip
        cut = ", ".join(f"{n.rpartition('/')[2]} ({t / 1e6:.0f} M)" for n, t in r["stopped"].items()) or "-"
        same = "same" if r["kept_culling"] == r["kept"] else r["kept_culling"].rpartition("/")[2]
        sets = [_rates(r[k], r["sets"]) for k in ("kept_c", "mean", "worst")]
        body.append([r["study"], r["recipe"], who, r["kept"].rpartition("/")[2], *sets, cut, f"{r['saved']:.0%}", same])
    return markdown_table(head, body)


def _fmt(x) -> str:
    return "-" if x is None or x != x else f"{x:.2f}"


def main(argv=None) -> int:
    args = parse(argv)
    rows = [r for s in args.studies for r in replay(s)]
    text = table(rows)
    paper = [(r["kept_c"]["paper"], r["mean"]["paper"], r["worst"]["paper"]) for r in rows]
    n = len(paper)
    near = sum(r["kept_c"]["paper"] >= max(m["c"]["paper"] for m in r["members"].values()) - 0.1 for r in rows)
    summary = (f"{n} recipes as populations of their seeds: C-MuJoCo paper-layout success of the member kept "
               f"{sum(p[0] for p in paper) / n:.2f} on average, of a single run {sum(p[1] for p in paper) / n:.2f}, "
               f"of the worst seed {sum(p[2] for p in paper) / n:.2f}; the kept member is its recipe's best in "
               f"C MuJoCo, or within 0.1 of it, in {near} of {n}; with the default culling "
               f"{sum(r['saved'] for r in rows) / n:.0%} of the budget saved on average and the same member kept in "
               f"{sum(r['kept_culling'] == r['kept'] for r in rows)} of {n}")  # fmt: skip
    print(text + "\n\n" + summary)
    if not args.no_results:
        append_results("A population's choice replayed on finished studies (benchmarks/population_replay.py)", text,
                       "sets: the study report's (20 C-MuJoCo episodes each: paper layout, obstacles moved, and on "
                       "screen 4 the destination moved and the start turned), in the order the kept column gives "
                       f"them; {summary}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
