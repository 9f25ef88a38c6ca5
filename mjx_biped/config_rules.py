"""Field rules of the config dataclasses as data: bounds, lengths and (low, high) order per field.

A field declared with :func:`field` carries its rule in the dataclass metadata; :func:`check_rules`
checks every such field of an instance, so each config class's ``validate`` keeps only the rules that
tie several fields together. The config reference page prints the same rules (:func:`describe`).
"""

from __future__ import annotations

import dataclasses
from typing import Any


class ConfigError(ValueError):
    """A config problem, reported as ``field.path: message``."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


def require(cond: bool, field: str, message: str) -> None:
    """Raise :class:`ConfigError` for ``field`` unless ``cond``."""
    if not cond:
        raise ConfigError(field, message)


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a value (or every number in a tuple value) must satisfy."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    length: int | None = None
    # a (low, high) pair with low <= high
    ordered: bool = False
    why: str = ""

    def bounds(self) -> str:
        """The bounds in words (``> 0``, ``in [0, 1]``), empty when there are none."""
        lo = ("(", ">", self.gt) if self.gt is not None else ("[", ">=", self.ge) if self.ge is not None else None
        hi = (")", "<", self.lt) if self.lt is not None else ("]", "<=", self.le) if self.le is not None else None
        if lo and hi:
            return f"in {lo[0]}{lo[2]:g}, {hi[2]:g}{hi[0]}"
        return next((f"{b[1]} {b[2]:g}" for b in (lo, hi) if b), "")

    def describe(self) -> str:
        """The whole rule in words, as the config reference prints it."""
        parts = [f"{self.length} values"] if self.length is not None else []
        parts += ["low <= high"] if self.ordered else []
        parts += [("each " if self.length or self.ordered else "") + self.bounds()] if self.bounds() else []
        return ", ".join(parts) + (f" {self.why}" if self.why else "")

    def check(self, name: str, value: Any) -> None:
        if self.length is not None:
            require(len(value) == self.length, name, f"needs {self.length} values, got {len(value)}")
        if self.ordered:
            require(value[0] <= value[1], name, f"must be (low, high) with low <= high, got {list(value)}")
        for v in _numbers(value):
            ok = ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                  and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))  # fmt: skip
            each = " (every value)" if isinstance(value, tuple) else ""
            why = f" {self.why}" if self.why else ""
            require(ok, name, f"must be {self.bounds()}{each}{why}, got {_shown(value)}")


def _numbers(value: Any) -> list[float]:
    if isinstance(value, (tuple, list)):
        return [n for v in value for n in _numbers(v)]
    return [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else []


def _shown(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def field(default: Any, **rule: Any) -> Any:
    """A dataclass field with ``default`` and a :class:`Rule` (``gt``, ``ge``, ``lt``, ``le``, ``length``, ...)."""
    return dataclasses.field(default=default, metadata={"rule": Rule(**rule)} if rule else {})


def rule_of(f: dataclasses.Field) -> Rule | None:
    return f.metadata.get("rule")


def check_rules(obj: Any) -> None:
    """Check every field of the dataclass ``obj`` that carries a rule; errors name the field."""
    for f in dataclasses.fields(obj):
        r = rule_of(f)
        if r is not None:
            r.check(f.name, getattr(obj, f.name))
