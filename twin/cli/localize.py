"""``twin localize``: pose of the robot from a scan file against a reflector map (Sec. 3.2).

Without ``--prior`` it relocalizes globally (triangle matching, Eqs. 14-18); with one it tracks
(gated nearest neighbour around the prior) and falls back to global matching. Scanner extrinsics
come from the world's robot model (``Simulation(world).extrinsics()``), or with ``--calibration``
from CAL.yaml (``twin calibrate``), which also corrects the scans' ranges and stamps.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.cli.common import check_out_file
from twin.errors import InputError

HELP = "localize a scan file against a reflector map and write pose.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", required=True, help="world YAML file (robot model, scanner)")
    p.add_argument("--map", required=True, help="reflector map YAML (written by `twin map`)")
    p.add_argument("--map-source", default="optimized",
                   help="which map coordinates: optimized (default) | initial")
    p.add_argument("--scan", required=True, help="scan JSON (written by `twin scan`)")
    p.add_argument("--prior", nargs="+", default=None, metavar="X Y YAW",
                   help="prior base pose in the map frame (m, m, rad): tracking mode")
    p.add_argument("--prior-sigma", nargs=2, type=float, default=(0.1, 2.0),
                   metavar=("SXY_M", "SYAW_DEG"),
                   help="prior standard deviations (default 0.1 m, 2 deg)")
    p.add_argument("--repeat", type=int, default=1, metavar="N",
                   help="solve the latest N scans of each scanner jointly (default 1)")
    p.add_argument("--calibration", default=None, metavar="CAL.yaml",
                   help="scanner calibration from `twin calibrate` (default: nominal mounts)")
    p.add_argument("--out", required=True, help="pose JSON to write")


def _prior(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray] | None:
    if args.prior is None:
        return None
    try:
        vals = [float(v) for v in args.prior]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError("--prior", " ".join(args.prior), "three numbers X Y YAW (m, m, rad)")
    sxy, syaw_deg = args.prior_sigma
    if not (sxy > 0 and syaw_deg > 0 and math.isfinite(sxy) and math.isfinite(syaw_deg)):
        raise InputError("--prior-sigma", f"{sxy} {syaw_deg}", "two positive numbers")
    cov = np.diag([sxy**2, sxy**2, math.radians(syaw_deg) ** 2])
    return np.array(vals), cov


def run(args: argparse.Namespace) -> int:
    from twin.core.integrity import IntegrityConfig
    from twin.core.localizer import Localizer
    from twin.tools.mapfile import load_map
    from twin.tools.scanfile import read_scans, write_json_atomic
    from twin.world import load_world
    from twin.world.localization import localizer_config

    check_out_file(args.out)
    prior = _prior(args)
    if args.repeat < 1:
        raise InputError("--repeat", str(args.repeat), "a positive count")
    world = load_world(args.world)
    lmap = load_map(args.map, args.map_source)
    scans = read_scans(args.scan)
    if not scans:
        raise InputError(args.scan, "scanners", "at least one scan")
    diam = np.unique(np.round(lmap.diameter_m, 6))
    if diam.size != 1:
        raise InputError(args.map, "reflectors[].diameter_m", "one reflector diameter for all")

    from twin.sim.simulation import Simulation  # MuJoCo only for the robot's extrinsics

    with Simulation(world, threads=False) as sim:
        extrinsics = sim.extrinsics()
    known = {e.name for e in extrinsics}
    for i, s in enumerate(scans):
        if s.scanner not in known:
            raise InputError(args.scan, f"scanners[{i}].name",
                             f"a scanner of the robot ({', '.join(sorted(known))}), "
                             f"got {s.scanner!r}")
    if args.calibration is not None:
        from twin.core.calibrated import (
            by_name,
            calibrated_bias,
            calibrated_extrinsics,
            correct_scans,
        )
        from twin.tools.calfile import load_calibration_for

        cal = by_name(load_calibration_for(args.calibration, sorted(known)))
        extrinsics = calibrated_extrinsics(extrinsics, cal)
        scans = correct_scans(scans, cal)
    # one-shot fixes report their protection level (RAIM, twin/core/raim.py)
    cfg = dataclasses.replace(localizer_config(world, lmap, args.repeat),
                              integrity=IntegrityConfig(raim=True))
    if args.calibration is not None:
        cfg = dataclasses.replace(cfg, bias=calibrated_bias(cfg.bias, cal))
    est = Localizer(lmap, extrinsics, cfg).localize(scans, prior=prior)
    payload: dict[str, Any] = est.to_dict()
    payload.update({
        "n_detections": est.n_detections, "method": est.method,
        "gdop": est.gdop if math.isfinite(est.gdop) else None,
        "mean_nis": est.mean_nis if math.isfinite(est.mean_nis) else None,
        "reasons": list(est.reasons),
        "protection_level_m": (est.protection_level_m
                               if math.isfinite(est.protection_level_m) else None),
        "excluded": list(est.excluded), "decoys": list(est.decoys),
        "scanners": [{"name": r.scanner, "n_detections": r.n_detections, "n_used": r.n_used}
                     for r in est.scanners],
        "map": str(Path(args.map)), "map_source": args.map_source, "scan": str(Path(args.scan)),
    })
    write_json_atomic(args.out, payload)
    if math.isfinite(est.x):
        sd = math.sqrt(max(float(np.linalg.eigvalsh(est.cov[:2, :2]).max()), 0.0))
        pose = (f"x={est.x:.4f} m y={est.y:.4f} m yaw={math.degrees(est.yaw):.3f} deg "
                f"(sd {sd * 1e3:.1f} mm)")
    else:
        pose = "no pose"
    print(f"{est.status}: {pose}, {len(est.used)} reflectors used of {est.n_detections} "
          f"detections, residual "
          + (f"{est.residual_m * 1e3:.1f} mm" if math.isfinite(est.residual_m) else "n/a")
          + f", {est.method} -> {args.out}")
    return 0
