"""``twin scan``: place the robot at a pose, optionally print units, write both scans."""

from __future__ import annotations

import argparse
import math

import numpy as np

from twin.cli.common import add_world, check_out_file, parse_printed, seed, world_from
from twin.experiment.scene import scan_at
from twin.tools.scanfile import write_scans
from twin.tools.validate import MAX_COORD_M, check_float

HELP = "scan with both scanners at a pose and write scan.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_world(p)
    p.add_argument("--x", type=float, required=True, help="base x in the world (m)")
    p.add_argument("--y", type=float, required=True, help="base y in the world (m)")
    p.add_argument("--yaw", type=float, default=0.0, help="base heading (rad)")
    p.add_argument("--yaw-deg", action="store_true", help="read --yaw in degrees")
    p.add_argument("--printed", default="none",
                   help="fully print these units first: none | all | S1,S2,... | U1,...")
    p.add_argument("--seed", type=seed, default=0, help="noise seed (non-negative integer)")
    p.add_argument("--out", required=True, help="output scan JSON")


def run(args: argparse.Namespace) -> int:
    check_out_file(args.out)
    world = world_from(args)
    units = parse_printed(world, args.printed)
    for name in ("x", "y", "yaw"):
        check_float("--" + name, str(getattr(args, name)), getattr(args, name),
                    abs_max=MAX_COORD_M)
    yaw = math.radians(args.yaw) if args.yaw_deg else args.yaw
    scans = scan_at(world, units, (args.x, args.y, yaw), args.seed)
    write_scans(args.out, scans)
    for s in scans:
        n_ret = int(np.isfinite(s.ranges_m).sum())
        print(f"{s.scanner}: {n_ret}/{len(s.ranges_m)} returns, {int(s.flag.sum())} flagged, "
              f"{int(s.self_hit.sum())} on the robot itself")
    print(f"wrote {args.out}")
    return 0
