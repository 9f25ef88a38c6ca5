"""docs/configs.md from the config dataclasses: every field, its type, default, the shipped configs' values.

    python scripts/config_reference.py            # rewrite docs/configs.md
    python scripts/config_reference.py --check    # exit 1 if docs/configs.md is not what the code says (CI)

A field's description is the comment written above it (or beside it) in mjx_biped/config.py.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import sys
import typing
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mjx_biped import config as config_mod  # noqa: E402
from mjx_biped.config_rules import rule_of  # noqa: E402

OUT = ROOT / "docs" / "configs.md"
SHIPPED = ("paper", "navigate", "navigate_robust", "smoke", "random_relative")


def field_comments() -> dict[tuple[str, str], str]:
    """(class, field) -> the comment lines above the field, or its inline comment."""
    src = Path(config_mod.__file__).read_text().splitlines()
    out = {}
    for node in ast.walk(ast.parse("\n".join(src))):
        if not isinstance(node, ast.ClassDef):
            continue
        for item in node.body:
            if not (isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)):
                continue
            above, i = [], item.lineno - 2
            while i >= 0 and src[i].strip().startswith("#"):
                above.insert(0, src[i].strip().lstrip("#").strip())
                i -= 1
            line = src[item.lineno - 1]
            inline = line.split("#", 1)[1].strip() if "#" in line and not line.strip().startswith("#") else ""
            out[(node.name, item.target.id)] = " ".join(above + ([inline] if inline else []))
    return out


def _type_name(tp) -> str:
    text = str(tp).replace("typing.", "")
    return getattr(tp, "__name__", text) if not typing.get_args(tp) else text


def _cell(v) -> str:
    if dataclasses.is_dataclass(v):
        return ""
    text = str(list(v) if isinstance(v, tuple) else v)
    return text.replace("|", "\\|") if len(text) <= 40 else text[:37].replace("|", "\\|") + "..."


def _rows(cls, prefix: str, values: dict, comments: dict) -> list[str]:
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        sub = hints[f.name]
        if dataclasses.is_dataclass(sub):
            rows += _rows(sub, f"{prefix}{f.name}.", {k: getattr(v, f.name) for k, v in values.items()}, comments)
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        shipped = [_cell(getattr(values[n], f.name)) if values[n] is not None else "" for n in SHIPPED]
        desc = comments.get((cls.__name__, f.name), "").replace("|", "\\|")
        rule = rule_of(f)
        valid = (rule.describe() if rule else "").replace("|", "\\|")
        rows.append(f"| `{prefix}{f.name}` | {_type_name(sub)} | {_cell(default)} | {valid} | "
                    + " | ".join(shipped) + f" | {desc} |")  # fmt: skip
    return rows


def render() -> str:
    comments = field_comments()
    configs = {n: config_mod.load_config(n) for n in SHIPPED}
    lines = ["# Config reference", "",
             "Generated from the dataclasses of `mjx_biped/config.py` by `python scripts/config_reference.py`",
             "(a test fails when this page and the code disagree). Every field can be set in a YAML file of",
             "`configs/` or with `train.py --set SECTION.FIELD=VALUE`; the shipped configs' values are shown",
             "beside the default. Curriculum stages (`curriculum.stages`) are listed in each config file.", "",
             "[Back to the README](../README.md)", ""]  # fmt: skip
    for section in ("env", "ppo", "train", "population"):
        cls = typing.get_type_hints(config_mod.Config)[section]
        header = "| field | type | default | valid | " + " | ".join(SHIPPED) + " | what it is |"
        lines += [f"## `{section}`", "", header, "|---|---|---|---|" + "---|" * len(SHIPPED) + "---|"]
        lines += _rows(cls, f"{section}.", {n: getattr(c, section) for n, c in configs.items()}, comments)
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        if not OUT.is_file() or OUT.read_text() != text:
            print(f"{OUT} is out of date: run python scripts/config_reference.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
