"""Scanner calibration files (YAML): what ``twin calibrate`` writes and the localizer loads.

Layout (unknown keys rejected; ``identified`` and ``solver`` optional)::

    scanners:
      - name: scanner_front_left
        mount: [x_m, y_m, yaw_rad]            # T_base_scanner, calibrated
        cov: [[...5 x 5...]]                  # over (x, y, yaw, range_offset, time_offset)
        range_offset_m: 0.02                  # measured range = true + this
        time_offset_s: 0.01                   # scan stamp minus true acquisition time
        identified: [true, true, true, true, true]   # the data, not the prior, fixed each
    solver: {iterations: 5, rms_whitened: 0.98, n_observations: 7000, pattern: ...}

Written atomically (temporary file + rename), floats at full precision.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from twin.core.calibration import N_THETA, ScannerCalibration
from twin.errors import InputError
from twin.tools.scanfile import write_text_atomic
from twin.tools.validate import Node, check_vec, load_yaml

SCANNER_KEYS = ("name", "mount", "cov", "range_offset_m", "time_offset_s", "identified")


def calibration_doc(scanners: Sequence[ScannerCalibration],
                    solver: Mapping[str, Any] | None = None) -> dict[str, Any]:
    doc: dict[str, Any] = {"scanners": [
        {"name": s.name, "mount": [float(v) for v in s.mount],
         "cov": [[float(v) for v in row] for row in np.asarray(s.cov)],
         "range_offset_m": float(s.range_offset_m), "time_offset_s": float(s.time_offset_s),
         "identified": [bool(v) for v in s.identified]} for s in scanners]}
    if solver:
        doc["solver"] = dict(solver)
    return doc


def write_calibration(path: str | Path, scanners: Sequence[ScannerCalibration],
                      solver: Mapping[str, Any] | None = None) -> None:
    write_text_atomic(path, yaml.safe_dump(calibration_doc(scanners, solver), sort_keys=False,
                                           default_flow_style=None, width=100))


def load_calibration(path: str | Path) -> tuple[ScannerCalibration, ...]:
    """The scanners of a calibration file, validated (``InputError`` on bad input)."""
    src = str(path)
    top = Node(src, "", load_yaml(path), ("scanners", "solver"))
    if top.has("solver"):
        top.child("solver", ("iterations", "rms_whitened", "n_observations", "pattern",
                             "world", "map", "seed"))
    out: list[ScannerCalibration] = []
    for key, raw in top.items("scanners"):
        n = Node(src, key, raw, SCANNER_KEYS)
        name = n.text("name")
        if name in {s.name for s in out}:
            raise n.error("name", f"a scanner named once, {name!r} repeats")
        mount = n.vec("mount", 3)
        rows = n.items("cov")
        if len(rows) != N_THETA:
            raise n.error("cov", f"a {N_THETA} x {N_THETA} list of lists")
        cov = np.array([check_vec(src, k, r, N_THETA) for k, r in rows])
        if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15) or np.any(np.diag(cov) < 0):
            raise n.error("cov", "a symmetric covariance with a non-negative diagonal")
        ident: tuple[bool, ...] = (True,) * N_THETA
        if n.has("identified"):
            vals = n.items("identified")
            if len(vals) != N_THETA or not all(isinstance(v, bool) for _, v in vals):
                raise n.error("identified", f"a list of {N_THETA} booleans")
            ident = tuple(bool(v) for _, v in vals)
        out.append(ScannerCalibration(name, (mount[0], mount[1], mount[2]),
                                      n.num("range_offset_m"), n.num("time_offset_s"), cov,
                                      ident))
    if not out:
        raise InputError(src, "scanners", "at least one scanner")
    return tuple(out)


def load_calibration_for(path: str | Path, scanner_names: Sequence[str]
                         ) -> tuple[ScannerCalibration, ...]:
    """:func:`load_calibration`, every scanner also a scanner of the robot."""
    cal = load_calibration(path)
    for i, c in enumerate(cal):
        if c.name not in scanner_names:
            raise InputError(str(path), f"scanners[{i}].name", "a scanner of the robot "
                             f"({', '.join(scanner_names)}), got {c.name!r}")
    return cal
