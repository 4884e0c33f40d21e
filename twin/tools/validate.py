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
from twin.tools.yamlerror import yaml_error

_MISSING = object()


#: Largest input file read (bytes). Assumption: a world, map, spec or scan file of the
#: project is at most a few MB (two 25200-beam scans in JSON are about 3 MB); beyond this
#: it is not one of ours and reading it would only exhaust memory.
MAX_FILE_BYTES = 64 * 1024 * 1024
#: Largest magnitude of a coordinate or length in any input (metres). Assumption: a building
#: site fits in a 10 km square (the R2000 sees 30 m); 1e300 would overflow the geometry.
MAX_COORD_M = 1.0e4
#: Largest reflector diameter (m). Assumption: reflector posts are 0.03-0.3 m; 1 m is a drum.
MAX_REFLECTOR_M = 1.0
#: Deepest nesting of a YAML/JSON document. Assumption: our formats nest at most 5 levels.
MAX_DEPTH = 64
#: Longest id (reflector, station, unit, object, scanner, region). Assumption: ids are short
#: labels (``l1``, ``S12``, ``scanner_front_left``: 18 characters); 64 leaves room for
#: generated ones (an IFC GlobalId is 22) and keeps tables and messages one line.
MAX_ID_CHARS = 64
#: Longest other string value (a file path: Linux's PATH_MAX is 4096 bytes).
MAX_TEXT_CHARS = 4096


def read_text(path: str | Path) -> str:
    """The text of a UTF-8 file; missing, unreadable, huge or undecodable files raise
    InputError. The one place input files are opened."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if p.is_dir():
            raise InputError(str(p), "<file>", "a file (this is a directory)")
        if size > MAX_FILE_BYTES:
            raise InputError(str(p), "<file>", f"a file of at most {MAX_FILE_BYTES} bytes "
                             f"(this one has {size})")
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(str(p), "<file>", f"a readable file ({exc.strerror})") from None
    except ValueError as exc:  # an embedded NUL in the path
        raise InputError(str(p), "<file>", f"a valid path ({exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(str(p), f"byte {exc.start}", "UTF-8 text (the file is binary or in "
                         "another encoding, e.g. UTF-16)") from None
    if "\x00" in text:
        raise InputError(str(p), f"character {text.index(chr(0))}", "text without NUL "
                         "characters (the file is binary)")
    return text.removeprefix("\ufeff")


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses anchors/aliases (alias bombs) and duplicate mapping keys."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            ev = self.peek_event()
            raise _Reject(ev.start_mark, "no YAML aliases (*name); write the values out")
        ev = self.peek_event()
        if getattr(ev, "anchor", None) is not None:
            raise _Reject(ev.start_mark, "no YAML anchors (&name); write the values out")
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Reject(ev.start_mark, f"a document nested at most {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                except TypeError:
                    raise _Reject(key_node.start_mark, "a plain key (string or number)"
                                  ) from None
                if dup:
                    raise _Reject(key_node.start_mark, f"a key given once ({key!r} repeats)")
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


class _Reject(yaml.YAMLError):
    def __init__(self, mark: Any, expected: str) -> None:
        super().__init__(expected)
        self.problem_mark = mark
        self.expected = expected


class _NoAliasDumper(yaml.SafeDumper):
    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump_yaml(doc: Any, **kwargs: Any) -> str:
    """YAML text of ``doc`` that :func:`load_yaml` reads back: shared objects are written out
    in full, never as anchors/aliases."""
    return yaml.dump(doc, Dumper=_NoAliasDumper, **kwargs)


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file strictly (UTF-8, no aliases, no duplicate keys); any problem raises
    InputError naming the file and the line."""
    p = Path(path)
    text = read_text(p)
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise yaml_error(str(p), text, exc) from None
    except RecursionError:
        raise InputError(str(p), "<file>", f"a document nested at most {MAX_DEPTH} levels"
                         ) from None
    except (ValueError, OverflowError):  # e.g. an integer of more than 4300 digits
        raise InputError(str(p), "<file>", "valid YAML with numbers of sane size") from None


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
            hi: float | None = None, lo_open: bool = False,
            abs_max: float | None = None) -> float:
        v = self.raw(k, default)
        return check_float(self.source, self.sub(k), v, lo=lo, hi=hi, lo_open=lo_open,
                           abs_max=abs_max)

    def opt_num(self, k: str, *, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False) -> float | None:
        v = self.raw(k, None)
        if v is None:
            return None
        return check_float(self.source, self.sub(k), v, lo=lo, hi=hi, lo_open=lo_open)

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
        if len(v) > MAX_TEXT_CHARS:
            raise self.error(k, f"a string of at most {MAX_TEXT_CHARS} characters, got "
                             f"{len(v)}")
        if choices is not None and v not in set(choices):
            raise self.error(k, f"one of {', '.join(choices)}, got {v!r}")
        return v

    def ident(self, k: str, default: Any = _MISSING) -> str:
        """An id: a non-empty string of at most MAX_ID_CHARS characters."""
        v = self.raw(k, default)
        if isinstance(v, str) and v:
            check_ident(self.source, self.sub(k), v)
        return self.text(k, default)

    def boolean(self, k: str, default: Any = _MISSING) -> bool:
        v = self.raw(k, default)
        if not isinstance(v, bool):
            raise self.error(k, f"true or false, got {_kind(v)}")
        return v

    def vec(self, k: str, n: int, default: Any = _MISSING,
            abs_max: float | None = MAX_COORD_M) -> tuple[float, ...]:
        return check_vec(self.source, self.sub(k), self.raw(k, default), n, abs_max)


def spec_header(root: Node, path: Path) -> tuple[str, Path]:
    """The header every spec that builds on a world shares (sweep specs, plan specs): its
    ``name`` (default: the file's stem), an optional ``description`` and the ``base_world``
    file, relative to the spec. Returns (name, resolved world path)."""
    name = root.text("name", path.stem)
    if root.has("description") and not isinstance(root.raw("description"), str):
        raise root.error("description", "a string")
    world_path = (path.parent / root.text("base_world")).resolve()
    if not world_path.is_file():
        raise root.error("base_world", f"an existing world file (no file at {world_path})")
    return name, world_path


def check_ident(source: str, key: str, v: str) -> None:
    if len(v) > MAX_ID_CHARS:
        raise InputError(source, key, f"an id of at most {MAX_ID_CHARS} characters, got "
                         f"{len(v)}")


def check_float(source: str, key: str, v: Any, *, lo: float | None = None,
                hi: float | None = None, lo_open: bool = False,
                abs_max: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(source, key, f"a finite number, got {_kind(v)}")
    try:
        f = float(v)
    except OverflowError:
        f = math.inf
    if not math.isfinite(f):
        raise InputError(source, key, f"a finite number, got {_kind(v)}")
    if lo is not None and (f < lo or (lo_open and f == lo)):
        raise InputError(source, key, f"a number {'>' if lo_open else '>='} {lo}, got {f}")
    if hi is not None and f > hi:
        raise InputError(source, key, f"a number <= {hi}, got {f}")
    if abs_max is not None and abs(f) > abs_max:
        raise InputError(source, key, f"a number of magnitude at most {abs_max:g}, got {f:g}")
    return f


def check_vec(source: str, key: str, v: Any, n: int,
              abs_max: float | None = MAX_COORD_M) -> tuple[float, ...]:
    """A list of ``n`` finite numbers, each at most ``abs_max`` in magnitude (coordinates)."""
    if not isinstance(v, list) or len(v) != n:
        raise InputError(source, key, f"a list of {n} numbers, got {_kind(v)}")
    return tuple(check_float(source, f"{key}[{i}]", e, abs_max=abs_max) for i, e in enumerate(v))


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    if isinstance(v, bool):
        return f"boolean {v}"
    if isinstance(v, float):
        return f"number {v}"
    if isinstance(v, int):
        return f"number {v}" if abs(v) < 10**15 else "a huge integer"
    if isinstance(v, str):
        return f"string {v!r}" if len(v) < 40 else "a string"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, Mapping):
        return "a mapping"
    return type(v).__name__
