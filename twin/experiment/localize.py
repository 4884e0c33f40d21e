"""One pose from a scan file against a reflector map (``twin localize``) as a library call.

Without a prior it relocalizes globally (triangle matching, Eqs. 14-18); with one it tracks
(gated nearest neighbour around the prior) and falls back to global matching. Scanner extrinsics
come from the world's robot model (:func:`robot_extrinsics`, read in the simulation), or with a
calibration from CAL.yaml (``twin calibrate``), which also corrects the scans' ranges and stamps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.pose_estimate import PoseEstimate
from twin.core.scan import Scan, ScannerExtrinsics
from twin.errors import InputError
from twin.world import World

Prior = tuple[NDArray[np.float64], NDArray[np.float64]]  # (x, y, yaw), its 3x3 covariance


def robot_extrinsics(world: World) -> list[ScannerExtrinsics]:
    """``T_base_scanner`` of each of the robot's scanners, from its model at rest."""
    from twin.sim.simulation import Simulation

    with Simulation(world, threads=False) as sim:
        return sim.extrinsics()


def localize_scans(world: World, lmap: LandmarkMap, scans: Sequence[Scan], *, repeat: int = 1,
                   prior: Prior | None = None, calibration: str | None = None,
                   map_file: str = "map", scan_file: str = "scan") -> PoseEstimate:
    """The robot's pose from ``scans`` against ``lmap`` with integrity (RAIM) on; ``map_file``
    and ``scan_file`` name the sources in input errors."""
    from twin.core.integrity import IntegrityConfig
    from twin.core.localizer import Localizer
    from twin.world.localization import localizer_config

    if not scans:
        raise InputError(scan_file, "scanners", "at least one scan")
    diam = np.unique(np.round(lmap.diameter_m, 6))
    if diam.size != 1:
        raise InputError(map_file, "reflectors[].diameter_m", "one reflector diameter for all")
    extrinsics = robot_extrinsics(world)
    known = {e.name for e in extrinsics}
    for i, s in enumerate(scans):
        if s.scanner not in known:
            raise InputError(scan_file, f"scanners[{i}].name",
                             f"a scanner of the robot ({', '.join(sorted(known))}), "
                             f"got {s.scanner!r}")
    cal = None
    if calibration is not None:
        from twin.core.calibrated import (
            by_name,
            calibrated_bias,
            calibrated_extrinsics,
            correct_scans,
        )
        from twin.tools.calfile import load_calibration_for

        cal = by_name(load_calibration_for(calibration, sorted(known)))
        extrinsics = calibrated_extrinsics(extrinsics, cal)
        scans = correct_scans(scans, cal)
    # one-shot fixes report their protection level (RAIM, twin/core/raim.py)
    cfg = dataclasses.replace(localizer_config(world, lmap, repeat),
                              integrity=IntegrityConfig(raim=True))
    if cal is not None:
        cfg = dataclasses.replace(cfg, bias=calibrated_bias(cfg.bias, cal))
    return Localizer(lmap, extrinsics, cfg).localize(scans, prior=prior)


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def pose_document(est: PoseEstimate, map_file: str, map_source: str, scan_file: str
                  ) -> dict[str, Any]:
    """pose.json of an estimate: the pose and what it rests on (nan written as null)."""
    doc: dict[str, Any] = est.to_dict()
    doc.update({
        "n_detections": est.n_detections, "method": est.method, "gdop": _finite(est.gdop),
        "mean_nis": _finite(est.mean_nis), "reasons": list(est.reasons),
        "protection_level_m": _finite(est.protection_level_m),
        "excluded": list(est.excluded), "decoys": list(est.decoys),
        "scanners": [{"name": r.scanner, "n_detections": r.n_detections, "n_used": r.n_used}
                     for r in est.scanners],
        "map": str(Path(map_file)), "map_source": map_source, "scan": str(Path(scan_file)),
    })
    return doc


def pose_line(est: PoseEstimate) -> str:
    """The one-line account of an estimate ``twin localize`` prints."""
    if math.isfinite(est.x):
        sd = math.sqrt(max(float(np.linalg.eigvalsh(est.cov[:2, :2]).max()), 0.0))
        pose = (f"x={est.x:.4f} m y={est.y:.4f} m yaw={math.degrees(est.yaw):.3f} deg "
                f"(sd {sd * 1e3:.1f} mm)")
    else:
        pose = "no pose"
    return (f"{est.status}: {pose}, {len(est.used)} reflectors used of {est.n_detections} "
            "detections, residual "
            + (f"{est.residual_m * 1e3:.1f} mm" if math.isfinite(est.residual_m) else "n/a")
            + f", {est.method}")

