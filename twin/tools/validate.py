"""Strict reading of YAML mappings: unknown keys, missing keys and wrong types become one
:class:`~twin.errors.InputError` naming the file, the dotted key path and what was expected.

Used by every config reader (worlds, maps, sweep specs) so the rules are the same everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from twin.errors import InputError

_MISSING = object()


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file; unreadable or malformed files raise InputError."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError(str(p), "<file>", f"a readable file ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "<file>"
        raise InputError(str(p), where, "valid YAML") from None


class Node:
    """A mapping being read, with its location for error messages."""

    def __init__(self, source: str, key: str, value: Any, allowed: Iterable[str]) -> None:
        if not isinstance(value, Mapping):
            raise InputError(source, key or "<top>", f"a mapping, got {_kind(value)}")
        self.source = source
        self.key = key
        self.value = value
        allowed_set = set(allowed)
        for k in value:
            if k not in allowed_set:
                known = ", ".join(sorted(allowed_set))
                raise InputError(source, self.sub(str(k)), f"a known key (one of {known})")

    def sub(self, k: str | int) -> str:
        if isinstance(k, int):
            return f"{self.key}[{k}]"
        return f"{self.key}.{k}" if self.key else k

    def error(self, k: str, expected: str) -> InputError:
        return InputError(self.source, self.sub(k), expected)

    def has(self, k: str) -> bool:
        return k in self.value

    def raw(self, k: str, default: Any = _MISSING) -> Any:
        if k not in self.value:
            if default is _MISSING:
                raise self.error(k, "a value (required key is missing)")
            return default
        return self.value[k]

    def child(self, k: str, allowed: Iterable[str], default: Any = _MISSING) -> Node:
        v = self.raw(k, default)
        return Node(self.source, self.sub(k), {} if v is None else v, allowed)

    def items(self, k: str, default: Any = _MISSING) -> list[tuple[str, Any]]:
        """A list value, as (dotted key, element) pairs."""
        v = self.raw(k, default)
        if v is None:
            return []
        if not isinstance(v, list):
            raise self.error(k, f"a list, got {_kind(v)}")
        return [(self.sub(k) + f"[{i}]", e) for i, e in enumerate(v)]

    def num(self, k: str, default: Any = _MISSING, *, lo: float | None = None,
              hi: float | None = None, lo_open: bool = False) -> float:
        v = self.raw(k, default)
        return check_float(self.source, self.sub(k), v, lo=lo, hi=hi, lo_open=lo_open)

    def opt_num(self, k: str, *, lo: float | None = None, lo_open: bool = False) -> float | None:
        v = self.raw(k, None)
        if v is None:
            return None
        return check_float(self.source, self.sub(k), v, lo=lo, lo_open=lo_open)

    def integer(self, k: str, default: Any = _MISSING, *, lo: int | None = None,
            hi: int | None = None) -> int:
        v = self.raw(k, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(k, f"an integer, got {_kind(v)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise self.error(k, f"an integer in [{lo}, {hi}], got {v}")
        return v

    def text(self, k: str, default: Any = _MISSING, *, choices: Iterable[str] | None = None) -> str:
        v = self.raw(k, default)
        if not isinstance(v, str) or not v:
            raise self.error(k, f"a non-empty string, got {_kind(v)}")
        if choices is not None and v not in set(choices):
            raise self.error(k, f"one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, k: str, default: Any = _MISSING) -> bool:
        v = self.raw(k, default)
        if not isinstance(v, bool):
            raise self.error(k, f"true or false, got {_kind(v)}")
        return v

    def vec(self, k: str, n: int, default: Any = _MISSING) -> tuple[float, ...]:
        return check_vec(self.source, self.sub(k), self.raw(k, default), n)


def check_float(source: str, key: str, v: Any, *, lo: float | None = None,
                hi: float | None = None, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(source, key, f"a finite number, got {_kind(v)}")
    f = float(v)
    if lo is not None and (f < lo or (lo_open and f == lo)):
        raise InputError(source, key, f"a number {'>' if lo_open else '>='} {lo}, got {f}")
    if hi is not None and f > hi:
        raise InputError(source, key, f"a number <= {hi}, got {f}")
    return f


def check_vec(source: str, key: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise InputError(source, key, f"a list of {n} numbers, got {_kind(v)}")
    return tuple(check_float(source, f"{key}[{i}]", e) for i, e in enumerate(v))


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    if isinstance(v, bool):
        return f"boolean {v}"
    if isinstance(v, (int, float)):
        return f"number {v}"
    if isinstance(v, str):
        return f"string {v!r}" if len(v) < 40 else "a string"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, Mapping):
        return "a mapping"
    return type(v).__name__
