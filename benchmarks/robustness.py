"""The robustness table of several policies, from their evaluations' summary.json (evaluate --physics-episodes).

    python benchmarks/robustness.py --eval NAME=EVAL_DIR [--eval ...] [--no-append]

One row per policy: success (and falls) on the paper layout at the nominal model and under the settings
people ask about first, the middle settings all together, and the side / front-back push that half the
episodes survive; appended to benchmarks/RESULTS.md with the command and commit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import append_results, named_path  # noqa: E402

COLUMNS = (("nominal", 0.0), ("push side", 10.0), ("push side", 20.0), ("push front/back", 20.0), ("friction", 0.5),
           ("friction", 0.3), ("mass", 1.2), ("gains", 0.8), ("gains", 1.2), ("delay", 1.0), ("delay", 2.0),
           ("noise", 2.0), ("middle", 1.0))  # fmt: skip


def header(group: str, value: float) -> str:
    return group if group in ("nominal", "middle") else f"{group} {value:g}"


def table(evals: list[tuple[str, Path]]) -> str:
    """The markdown table: cells are 'success (fall)'; a setting an evaluation lacks is '-'."""
    lines = ["| policy | episodes | " + " | ".join(header(*c) for c in COLUMNS) + " | push survived by half, side / "
             "front-back (N s) |", "|---|---|" + "---|" * len(COLUMNS) + "---|"]  # fmt: skip
    for name, d in evals:
        physics = json.loads((d / "summary.json").read_text()).get("physics")
        if physics is None:
            raise SystemExit(f"{d}: no physics section (evaluate it with --physics-episodes N)")
        rows = {(r["group"], r["value"]): r for r in physics["rows"]}
        cells = [f"{rows[c]['success_rate']:.2f} ({rows[c]['fall_rate']:.2f})" if c in rows else "-" for c in COLUMNS]
        half = physics["push_survived_half_N_s"]
        said = " / ".join("beyond" if half[g] is None else f"{half[g]:.0f}" for g in ("push side", "push front/back"))
        episodes = physics["rows"][0]["episodes"]
        lines.append(f"| {name} | {episodes} | " + " | ".join(cells) + f" | {said} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eval", action="append", required=True, metavar="NAME=DIR", help="an evaluate --output dir")
    ap.add_argument("--no-append", action="store_true", help="print only, do not append to RESULTS.md")
    args = ap.parse_args(argv)
    try:
        evals = [named_path(e, "--eval", kind="dir") for e in args.eval]
    except argparse.ArgumentTypeError as e:
        ap.error(str(e))
    text = table(evals)
    print(text)
    if not args.no_append:
        append_results("Robustness under physics (evaluate --physics-episodes)", text,
                       "cells: success (fall) on the paper layout, C MuJoCo; mjx_biped.robustness")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
