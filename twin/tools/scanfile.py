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


def _nullable(a: np.ndarray) -> list[float | None]:
    return [None if not math.isfinite(v) else round(float(v), 6) for v in a]


def scan_to_dict(scan: Scan) -> dict[str, Any]:
    return {
        "name": scan.scanner,
        "pose_world": [round(float(v), 9) for v in scan.pose_world],
        "t_s": scan.t_s,
        "angles_rad": [float(v) for v in scan.angles_rad],
        "ranges_m": _nullable(scan.ranges_m),
        "intensity": _nullable(scan.intensity),
        "flag": [bool(v) for v in scan.flag],
        "self_hit": [bool(v) for v in scan.self_hit],
    }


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
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_scans(path: str | Path, scans: Sequence[Scan]) -> None:
    write_json_atomic(path, {"scanners": [scan_to_dict(s) for s in scans]})


def _numbers(src: str, key: str, v: list[Any]) -> np.ndarray:
    try:
        return np.array([np.nan if x is None else float(x) for x in v])
    except (TypeError, ValueError):
        raise InputError(src, key, "numbers or null") from None


def read_scans(path: str | Path) -> list[Scan]:
    """Read a scan file; any malformed field is an InputError naming it."""
    src = str(path)
    try:
        raw = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError(src, "<file>", f"a readable file ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(src, f"line {exc.lineno}", "valid JSON") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("scanners"), list):
        raise InputError(src, "scanners", "a list of scans")
    out = []
    for i, s in enumerate(raw["scanners"]):
        key = f"scanners[{i}]"
        if not isinstance(s, dict):
            raise InputError(src, key, "a mapping")
        try:
            n = len(s["angles_rad"])
            arrays = {k: s[k] for k in ("angles_rad", "ranges_m", "intensity", "flag")}
        except (KeyError, TypeError) as exc:
            raise InputError(src, f"{key}.{exc}", "a list (required key)") from None
        for k, v in arrays.items():
            if not isinstance(v, list) or len(v) != n:
                raise InputError(src, f"{key}.{k}", f"a list of {n} values like angles_rad")


        self_hit = s.get("self_hit", [False] * n)
        pose = s.get("pose_world") or [math.nan] * 3
        out.append(Scan(
            scanner=str(s.get("name", f"scanner_{i}")), t_s=float(s.get("t_s", 0.0)),
            angles_rad=_numbers(src, f"{key}.angles_rad", arrays["angles_rad"]),
            ranges_m=_numbers(src, f"{key}.ranges_m", arrays["ranges_m"]),
            intensity=_numbers(src, f"{key}.intensity", arrays["intensity"]),
            flag=np.array([bool(x) for x in arrays["flag"]]),
            self_hit=np.array([bool(x) for x in self_hit]),
            pose_world=_numbers(src, f"{key}.pose_world", pose),
        ))
    return out
