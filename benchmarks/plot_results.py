"""Plot benchmark tables already recorded in benchmarks/RESULTS.md.

The GPU is lent in short calls, so a figure is often wanted after the run
that measured it. This reads the Markdown blocks the benchmark scripts
append (``## title``, ``- date:``/``- commit:``/``- device:`` lines, one
table) and plots chosen columns against the first one. Every selected block
is its own series, labelled with its date and commit: numbers of different
runs are shown side by side, never merged into one curve. Tables whose
first column names things (the stages of step_breakdown.py) are drawn as
grouped bars with ``--bars``.

    python benchmarks/plot_results.py --title "Env throughput" --date "2026-12-12 22:38" \\
        --column "env physics" --column "bare mjx.step" --column "C MuJoCo" --out docs/images/env_h100.png
    python benchmarks/plot_results.py --title "Step breakdown" --date "2026-12-13 02:36" --bars \\
        --column "ms per batch" --skip-row "steps/s" --legend "4 / 8 iterations" --legend "2 / 2" --out b.png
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


def bar_series(blocks: list[Block], patterns: list[str], legends: list[str],
               skip_rows: list[str]) -> tuple[list[str], list[tuple[str, list[float]]]]:  # fmt: skip
    """Row names (those of the first block, less ``skip_rows``) and one labelled value list per block and column."""
    keep = lambda name: not any(s.lower() in name.lower() for s in skip_rows)  # noqa: E731
    names = [r[0] for r in blocks[0].rows if keep(r[0])]
    series = []
    for bi, block in enumerate(blocks):
        by_name = {r[0]: r for r in block.rows}
        for pattern in patterns:
            col = block.column(pattern)
            i = block.columns.index(col)
            label = legends[bi] if bi < len(legends) else block.label
            label = label if len(patterns) == 1 else f"{col} ({label})"
            series.append((label, [_number(by_name[n][i]) if n in by_name else float("nan") for n in names]))
    return names, series


def bars(blocks: list[Block], patterns: list[str], out: Path, xlabel: str, legends: list[str],
         skip_rows: list[str]) -> Path:  # fmt: skip
    """Grouped horizontal bars: one group per row name of the first block, one bar per block and column."""
    import numpy as np

    from mjx_biped.plotting import _plt, _save

    names, series = bar_series(blocks, patterns, legends, skip_rows)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 0.3 * len(names) * (1 + 0.5 * (len(series) - 1)) + 1.5))
    height = 0.8 / len(series)
    y = np.arange(len(names))
    for k, (label, vals) in enumerate(series):
        ax.barh(y + (k - (len(series) - 1) / 2) * height, vals, height=height, color=f"C{k}", label=label)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8)
    ax.set_title(f"{blocks[0].title}\n{blocks[0].fields.get('device', '')}", fontsize=9)
    return _save(fig, out, 110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--title", required=True, help="part of the block heading, e.g. 'Env throughput'")
    p.add_argument("--date", action="append", default=[], help="date prefix of a block to plot (repeatable)")
    p.add_argument("--column", action="append", required=True, help="part of a column name to plot (repeatable)")
    p.add_argument("--ylabel", default="steps / s", help="value axis label")
    p.add_argument("--bars", action="store_true", help="grouped bars by the first column's names")
    p.add_argument("--skip-row", action="append", default=[], help="with --bars: leave out rows named like this")
    p.add_argument("--legend", action="append", default=[], help="with --bars: a name per block, in order")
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
    if args.bars:
        path = bars(blocks, args.column, args.out, args.ylabel, args.legend, args.skip_row)
    else:
        path = plot(blocks, args.column, args.out, args.ylabel)
    print(f"{path}: {len(blocks)} block(s): "
          + "; ".join(b.label for b in blocks))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
