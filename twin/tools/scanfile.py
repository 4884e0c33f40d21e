"""Scan files (JSON): what ``twin scan`` writes and ``twin localize`` reads.

``{"scanners": [{"name", "pose_world": [x, y, yaw], "t_s", "angles_rad": [...],
"ranges_m": [...], "intensity": [...], "flag": [...], "self_hit": [...]}]}``, with ``null``
for beams without a return. Angles are in the scanner's frame.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.scan import Scan
from twin.errors import InputError
from twin.tools.validate import MAX_COORD_M, check_float, check_ident, read_text

SCAN_KEYS = ("name", "pose_world", "t_s", "angles_rad", "ranges_m", "intensity", "flag",
             "self_hit")


def _nullable(a: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(v) else round(float(v), 6) for v in a]


def scan_to_dict(scan: Scan) -> dict[str, Any]:
    return {
        "name": scan.scanner,
        "pose_world": [None if not math.isfinite(v) else round(float(v), 9)
                       for v in scan.pose_world],
        "t_s": scan.t_s,
        "angles_rad": [float(v) for v in scan.angles_rad],
        "ranges_m": _nullable(scan.ranges_m),
        "intensity": _nullable(scan.intensity),
        "flag": [bool(v) for v in scan.flag],
        "self_hit": [bool(v) for v in scan.self_hit],
    }


def file_mode() -> int:
    """The mode ``open()`` gives a new file under the current umask (0644 under the usual
    022): what every output file gets, also those written through ``tempfile.mkstemp``."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def write_json_atomic(path: str | Path, payload: Any) -> None:
    """Write JSON through a temporary file and a rename: never a half-written file."""
    write_text_atomic(path, json.dumps(payload))


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write text through a temporary file and a rename: never a half-written file."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            os.fchmod(f.fileno(), file_mode())  # mkstemp made it private (0600)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_scans(path: str | Path, scans: Sequence[Scan]) -> None:
    write_json_atomic(path, {"scanners": [scan_to_dict(s) for s in scans]})


def _reject_constant(name: str) -> float:
    raise ValueError(name)


def _numbers(src: str, key: str, v: Any, n: int, *, nullable: bool,
             lo: float | None = None) -> np.ndarray:
    """A list of ``n`` finite numbers (``null`` for no value where ``nullable``)."""
    if not isinstance(v, list) or len(v) != n:
        raise InputError(src, key, f"a list of {n} numbers" + (" or null" if nullable else ""))
    out = np.full(n, np.nan)
    for i, x in enumerate(v):
        if x is None and nullable:
            continue
        out[i] = check_float(src, f"{key}[{i}]", x, lo=lo, abs_max=MAX_COORD_M)
    return out


def _bools(src: str, key: str, v: Any, n: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, bool) for x in v):
        raise InputError(src, key, f"a list of {n} booleans like angles_rad")
    return np.array(v, dtype=bool)


def read_scans(path: str | Path) -> list[Scan]:
    """Read a scan file; any malformed field is an InputError naming it. NaN and Infinity
    (not JSON) are rejected: a beam without a return is ``null``."""
    src = str(path)
    text = read_text(path)
    try:
        raw = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise InputError(src, f"line {exc.lineno}", "valid JSON") from None
    except ValueError as exc:
        raise InputError(src, "<file>", f"JSON without {exc} (a missing value is null)") from None
    except RecursionError:
        raise InputError(src, "<file>", "JSON of sane nesting depth") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("scanners"), list):
        raise InputError(src, "scanners", "a list of scans")
    out: list[Scan] = []
    for i, s in enumerate(raw["scanners"]):
        key = f"scanners[{i}]"
        if not isinstance(s, dict):
            raise InputError(src, key, "a mapping")
        unknown = sorted(str(k) for k in s if k not in SCAN_KEYS)
        if unknown:
            raise InputError(src, f"{key}.{unknown[0]}", f"a known key (one of "
                             f"{', '.join(SCAN_KEYS)})")
        for k in ("angles_rad", "ranges_m", "intensity", "flag"):
            if k not in s:
                raise InputError(src, f"{key}.{k}", "a list (required key)")
        angles = s["angles_rad"]
        if not isinstance(angles, list) or not angles:
            raise InputError(src, f"{key}.angles_rad", "a non-empty list of beam angles (rad)")
        n = len(angles)
        name = s.get("name", f"scanner_{i}")
        if not isinstance(name, str) or not name:
            raise InputError(src, f"{key}.name", "a scanner name (non-empty string)")
        check_ident(src, f"{key}.name", name)
        if any(o.scanner == name for o in out):
            raise InputError(src, f"{key}.name", f"each scanner once ({name!r} is listed "
                             "twice)")
        pose = s.get("pose_world")
        out.append(Scan(
            scanner=name,
            t_s=check_float(src, f"{key}.t_s", s.get("t_s", 0.0), abs_max=1e9),
            angles_rad=_numbers(src, f"{key}.angles_rad", angles, n, nullable=False),
            ranges_m=_numbers(src, f"{key}.ranges_m", s["ranges_m"], n, nullable=True, lo=0.0),
            intensity=_numbers(src, f"{key}.intensity", s["intensity"], n, nullable=True),
            flag=_bools(src, f"{key}.flag", s["flag"], n),
            self_hit=_bools(src, f"{key}.self_hit", s.get("self_hit", [False] * n), n),
            pose_world=(np.full(3, np.nan) if pose is None else
                        _numbers(src, f"{key}.pose_world", pose, 3, nullable=True)),
        ))
    return out
