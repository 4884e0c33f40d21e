"""Reflector detections of a set of scans in the robot's base frame: the latest
``repeat_count`` scans per scanner, de-skewed when they carry per-beam times, detected
(:func:`twin.core.detection.detect_batch`) and put through each scanner's mount."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from twin.core.deskew import deskew
from twin.core.detection import detect_batch
from twin.core.pose_estimate import Detections, LocalizerConfig
from twin.core.range_noise import range_noise
from twin.core.scan import Scan

FloatArray = NDArray[np.float64]


def base_detections(scans: Sequence[Scan], extrinsics: Mapping[str, FloatArray],
                    config: LocalizerConfig, twist_base: Sequence[float] | None = None
                    ) -> tuple[Detections, dict[str, int]]:
    """Detections of the latest ``config.repeat_count`` scans per scanner, with their
    base-frame centres and covariances; and the number of detections per scanner.
    ``extrinsics``: ``T_base_scanner`` (x, y, yaw) by scanner name. ``twist_base`` (odometry
    vx, vy, wz during the scans) de-skews scans that carry per-beam times
    (:func:`twin.core.deskew.deskew`)."""
    by_scanner: dict[str, list[Scan]] = {}
    for s in scans:
        if s.scanner not in extrinsics:
            raise KeyError(f"no extrinsics for scanner {s.scanner!r}")
        by_scanner.setdefault(s.scanner, []).append(s)
    chosen: list[Scan] = []
    is_latest: list[bool] = []
    rc = config.repeat_count
    dc = config.detection
    scale: dict[str, float] = {}
    for name, group in sorted(by_scanner.items()):
        if len(group) > 1:
            group = sorted(group, key=lambda s: s.t_s)[-rc:]
        chosen += group
        is_latest += [False] * (len(group) - 1) + [True]
        if dc.noise_check:  # the scanner's noise as its own scans show it (raw, not de-skewed)
            scale[name] = range_noise(group, dc.range_sigma_m, dc.range_sigma_per_m,
                                      confidence=dc.noise_confidence).scale
    if twist_base is not None:
        # only the beams detect_batch reads (flagged, not the robot's own body)
        chosen = [deskew(s, twist_base, tuple(extrinsics[s.scanner]),
                         beams=s.flag > s.self_hit) for s in chosen]
    b = detect_batch(chosen, dc)
    if any(v > 1.0 for v in scale.values()):  # sigma s times nominal: covariance s^2 times
        f = np.array([scale.get(s.scanner, 1.0) ** 2 for s in chosen])[b.scan_index]
        b = replace(b, cov_rb=b.cov_rb * f[:, None, None])
    Tbs_scan = np.array([extrinsics[s.scanner] for s in chosen], float).reshape(-1, 3)
    k = b.scan_index
    Tbs = Tbs_scan[k]
    phi = Tbs[:, 2] + b.bearing_rad  # bearing of each centre in the base frame
    cph, sph = np.cos(phi), np.sin(phi)
    n = len(b)
    pts = np.empty((n, 2))
    pts[:, 0] = Tbs[:, 0] + b.range_m * cph
    pts[:, 1] = Tbs[:, 1] + b.range_m * sph
    M = np.empty((n, 2, 2))  # d(point_base)/d(range, bearing)
    M[:, 0, 0], M[:, 0, 1] = cph, -b.range_m * sph
    M[:, 1, 0], M[:, 1, 1] = sph, b.range_m * cph
    cov = M @ b.cov_rb @ M.transpose(0, 2, 1)
    z = np.empty((n, 2))
    z[:, 0], z[:, 1] = b.range_m, b.bearing_rad
    scan_names = [s.scanner for s in chosen]
    names = tuple(scan_names[i] for i in k.tolist())
    counts = {name: names.count(name) for name in by_scanner}
    spacing = np.array([abs(float(s.angles_rad[1] - s.angles_rad[0]))
                        if len(s.angles_rad) > 1 else 0.0 for s in chosen])
    return Detections(b, names, Tbs, pts, cov, np.array(is_latest, bool)[k], k.astype(np.intp),
                      z, spacing[k], tuple(sorted(scale.items()))), counts
