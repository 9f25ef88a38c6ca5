"""Plot benchmark tables already recorded in benchmarks/RESULTS.md.

The GPU is lent in short calls, so a figure is often wanted after the run
that measured it. This reads the Markdown blocks the benchmark scripts
append (``## title``, ``- date:``/``- commit:``/``- device:`` lines, one
table) and plots chosen columns against the first one. Every selected block
is its own series, labelled with its date and commit: numbers of different
runs are shown side by side, never merged into one curve.

    python benchmarks/plot_results.py --title "Env throughput" --date "2026-12-12 22:38" \\
        --column "env physics" --column "bare mjx.step" --column "C MuJoCo" --out docs/images/env_h100.png
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from common import RESULTS


@dataclasses.dataclass
class Block:
    title: str
    fields: dict[str, str]
    columns: list[str]
    rows: list[list[str]]

    def column(self, pattern: str) -> str:
        """The one column whose name contains ``pattern`` (case-insensitive)."""
        hits = [c for c in self.columns if pattern.lower() in c.lower()]
        if len(hits) != 1:
            raise ValueError(f"column {pattern!r} matches {hits or 'nothing'} in {self.columns}")
        return hits[0]

    def values(self, column: str) -> list[float]:
        i = self.columns.index(column)
        return [_number(r[i]) for r in self.rows]

    @property
    def label(self) -> str:
        return f"{self.fields.get('date', '?')[:16]}, {self.fields.get('commit', '?').split()[0]}"


def _number(cell: str) -> float:
    try:
        return float(cell.replace(",", "").strip())
    except ValueError:
        return float("nan")  # "-" and other non-numbers


def read_blocks(text: str) -> list[Block]:
    """Every ``## title`` section that holds a table (its first table only)."""
    blocks: list[Block] = []
    cur, closed = None, True
    for line in text.splitlines():
        if line.startswith("## "):
            cur, closed = Block(line[3:].strip(), {}, [], []), False
            blocks.append(cur)
        elif cur is None or closed:
            continue
        elif line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not cur.columns:
                cur.columns = cells
            elif len(cells) == len(cur.columns) and not set("".join(cells)) <= set("-: "):
                cur.rows.append(cells)
        elif cur.columns:
            closed = True  # later tables of the section are not benchmark rows
        elif line.startswith("- ") and ":" in line:
            key, value = line[2:].split(":", 1)
            cur.fields.setdefault(key.strip(), value.strip())
    return [b for b in blocks if b.columns and b.rows]


def select(blocks: list[Block], title: str, dates: list[str]) -> list[Block]:
    """Blocks whose title contains ``title`` and whose date starts with one of ``dates`` (all if empty)."""
    out = [b for b in blocks if title.lower() in b.title.lower()]
    if dates:
        out = [b for b in out if any(b.fields.get("date", "").startswith(d) for d in dates)]
    return out


def plot(blocks: list[Block], patterns: list[str], out: Path, ylabel: str = "steps / s") -> Path:
    from mjx_biped.plotting import _plt, _save

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    markers = "osd^v<>"
    for bi, block in enumerate(blocks):
        x = block.values(block.columns[0])
        for ci, pattern in enumerate(patterns):
            col = block.column(pattern)
            label = col if len(blocks) == 1 else f"{col} ({block.label})"
            ax.plot(x, block.values(col), marker=markers[ci % len(markers)], linestyle="-" if bi == 0 else "--",
                    color=f"C{ci}", label=label)  # fmt: skip
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel(blocks[0].columns[0])
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if len(blocks) == 1:
        ax.set_title(f"{blocks[0].title}\n{blocks[0].fields.get('device', '')}, {blocks[0].label}", fontsize=9)
    return _save(fig, out, 110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--title", required=True, help="part of the block heading, e.g. 'Env throughput'")
    p.add_argument("--date", action="append", default=[], help="date prefix of a block to plot (repeatable)")
    p.add_argument("--column", action="append", required=True, help="part of a column name to plot (repeatable)")
    p.add_argument("--ylabel", default="steps / s")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not args.results.is_file():
        print(f"error: {args.results} not found", file=sys.stderr)
        return 2
    blocks = select(read_blocks(args.results.read_text()), args.title, args.date)
    if not blocks:
        print(f"error: no block titled like {args.title!r} with dates {args.date or 'any'} in {args.results}",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        for b in blocks:
            for pattern in args.column:
                b.column(pattern)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{plot(blocks, args.column, args.out, args.ylabel)}: {len(blocks)} block(s): "
          + "; ".join(b.label for b in blocks))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
