"""Motion de-skew of a scan: every beam re-expressed in the scanner frame at the scan's stamp.

A scanner head sweeps 360 deg in 1 / rate s (R2000: 20 ms at 50 Hz) while the base moves, so
beam i is taken from the pose at ``t_s + beam_time_s[i]`` (minus the scanner's known time
offset to the odometry clock). With the base twist ``(vx, vy, wz)`` from odometry, constant over
the scan, the base pose at tau relative to the stamp is the SE(2) exponential

    theta = wz tau,   t(tau) = V(theta) (vx, vy) tau,   V = [[sin th / th, -(1 - cos th) / th],
                                                             [(1 - cos th) / th, sin th / th]]

and a hit ``p_s`` (scanner frame at tau) maps to the scanner frame at the stamp by
``T_bs^-1 T_b0_b(tau) T_bs``. Beam order is kept (clusters stay contiguous); the angles become
the corrected ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan


def _v_coefficients(th: NDArray[np.float64], c: NDArray[np.float64], s: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``sin th / th`` and ``(1 - cos th) / th`` (1 and 0 where th is ~0); the masked form only
    when some th is that small (rare: no turn, or the beam at the stamp)."""
    small = np.abs(th) < 1e-9
    if not small.any():
        return s / th, (1.0 - c) / th
    ths = np.where(small, 1.0, th)
    return np.where(small, 1.0, s / ths), np.where(small, 0.0, (1.0 - c) / ths)


def deskew(scan: Scan, twist_base: Sequence[float], T_base_scanner: Sequence[float],
           time_offset_s: float = 0.0, beams: NDArray[np.bool_] | None = None) -> Scan:
    """The scan as if every beam had been taken at ``t_s`` (see the module docstring).

    ``beams`` (a mask): correct only these and leave the others as measured, for a caller
    that reads no other beam (the reflector detection reads the flagged ones: ~50 of 3600).
    """
    vx, vy, wz = (float(v) for v in twist_base)
    if (scan.beam_time_s is None and time_offset_s == 0.0) or not (vx or vy or wz):
        return scan
    sel = np.flatnonzero(beams) if beams is not None else slice(None)
    r = scan.ranges_m[sel]
    tau = (np.zeros_like(r) if scan.beam_time_s is None
           else np.asarray(scan.beam_time_s, float)[sel]) - time_offset_s
    th = wz * tau
    c, s = np.cos(th), np.sin(th)
    a, b = _v_coefficients(th, c, s)
    tx = (a * vx - b * vy) * tau
    ty = (b * vx + a * vy) * tau
    bx, by, byaw = (float(v) for v in T_base_scanner)
    ang = scan.angles_rad[sel] + byaw
    px = bx + r * np.cos(ang)  # base frame at tau
    py = by + r * np.sin(ang)
    qx = tx + c * px - s * py - bx  # base frame at the stamp, relative to the scanner
    qy = ty + s * px + c * py - by
    ranges = np.hypot(qx, qy)
    # the bearing in the scanner frame: (qx, qy) turned by -byaw, whose atan2 is already in
    # (-pi, pi] (no wrap of a 3600-beam array: np.mod is the slow part of a de-skew)
    cb, sb = np.cos(byaw), np.sin(byaw)
    ok = np.isfinite(ranges)
    angles_rad = scan.angles_rad.copy()
    ranges_m = scan.ranges_m.copy()
    angles_rad[sel] = np.where(ok, np.arctan2(cb * qy - sb * qx, cb * qx + sb * qy),
                               scan.angles_rad[sel])
    ranges_m[sel] = np.where(np.isfinite(r), ranges, np.nan)
    return replace(scan, angles_rad=angles_rad, ranges_m=ranges_m, beam_time_s=None)
