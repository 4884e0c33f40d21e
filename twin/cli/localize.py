"""``twin localize``: pose of the robot from a scan file against a reflector map (Sec. 3.2).

Parses and prints; the localization itself: :func:`twin.experiment.localize.localize_scans`.
"""

from __future__ import annotations

import argparse
import math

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
    from twin.experiment.localize import localize_scans, pose_document, pose_line
    from twin.tools.mapfile import load_map
    from twin.tools.scanfile import read_scans, write_json_atomic
    from twin.world import load_world

    check_out_file(args.out)
    prior = _prior(args)
    if args.repeat < 1:
        raise InputError("--repeat", str(args.repeat), "a positive count")
    world = load_world(args.world)
    lmap = load_map(args.map, args.map_source)
    scans = read_scans(args.scan)
    est = localize_scans(world, lmap, scans, repeat=args.repeat, prior=prior,
                         calibration=args.calibration, map_file=args.map, scan_file=args.scan)
    write_json_atomic(args.out, pose_document(est, args.map, args.map_source, args.scan))
    print(f"{pose_line(est)} -> {args.out}")
    return 0
