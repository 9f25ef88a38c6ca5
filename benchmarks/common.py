"""Shared helpers for the benchmarks: device name, commit, RESULTS.md appends, NAME=PATH arguments."""

from __future__ import annotations

import argparse
import datetime
import os
import shlex
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def device_name() -> str:
    import jax

    from mjx_biped.provenance import device

    return f"{device()} (jax {jax.__version__})"


def commit() -> str:
    # $MJX_BIPED_COMMIT is set by scripts/gpu_session.sh from the carried .commit (the GPU tree has no .git)
    from mjx_biped.provenance import commit as source_commit

    return source_commit()


def command_line() -> str:
    return "python " + " ".join(shlex.quote(a) for a in sys.argv)


def markdown_table(headers: list[str], rows: list[list]) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def append_results(title: str, table: str, notes: str = "", results: Path | None = None) -> None:
    path = Path(os.environ.get("MJX_BIPED_RESULTS", results or RESULTS))
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    block = [f"\n## {title}\n", f"- date: {stamp}", f"- commit: {commit()}", f"- device: {device_name()}",
             f"- command: `{command_line()}`"]  # fmt: skip
    if notes:
        block.append(f"- notes: {notes}")
    block += ["", table, ""]
    with path.open("a") as f:
        f.write("\n".join(block))


def named_path(text: str, flag: str, kind: str = "file") -> tuple[str, Path]:
    """``NAME=PATH`` of a command-line flag, PATH an existing file (``kind`` "file") or directory ("dir")."""
    name, sep, path = text.partition("=")
    if not sep or not name or not path:
        raise argparse.ArgumentTypeError(f"{flag} takes NAME=PATH, got {text!r}")
    ok = Path(path).is_file() if kind == "file" else Path(path).is_dir()
    if not ok:
        raise argparse.ArgumentTypeError(f"{flag} {name}: no {'file' if kind == 'file' else 'directory'} {path}")
    return name, Path(path)
