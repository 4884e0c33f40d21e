"""``twin calibrate``: scanner self-calibration from a short pattern driven in the simulation.

Parses and prints; the calibration itself: :func:`twin.experiment.calibrate.calibrate_world`.
Writes CAL.yaml (:mod:`twin.tools.calfile`), which ``twin localize / run / compare
--calibration`` load.
The world's injected imperfections are printed beside the estimate for checking only; the
calibration never reads them.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from twin.errors import InputError

if TYPE_CHECKING:
    from twin.core.calibration import CalibrationResult
    from twin.world import World

HELP = "calibrate the scanners' mounts, range and time offsets on a pattern past the reflectors"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", required=True, help="world YAML file")
    p.add_argument("--map", required=True, help="map file written by twin map/compare")
    p.add_argument("--map-source", choices=("initial", "optimized"), default="optimized")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--samples", type=int, default=None, help="beams per scan (default: world's)")
    p.add_argument("--scan-rate", type=float, default=10.0,
                   help="scans used per second of the pattern (default 10)")
    p.add_argument("--out", required=True, help="calibration file to write (CAL.yaml)")


def run(args: argparse.Namespace) -> int:
    from twin.experiment.calibrate import calibrate_world
    from twin.tools.calfile import write_calibration
    from twin.tools.mapfile import load_map
    from twin.world import load_world

    if args.samples is not None and args.samples < 8:
        raise InputError("--samples", "N", f"at least 8 beams, got {args.samples}")
    if not (math.isfinite(args.scan_rate) and 0.5 <= args.scan_rate <= 50.0):
        raise InputError("--scan-rate", "HZ", f"0.5..50 Hz, got {args.scan_rate}")
    world = load_world(args.world)
    if args.samples is not None:
        world = replace(world, scanner=replace(world.scanner, samples=int(args.samples)))
    lmap = load_map(args.map, args.map_source)
    cal = calibrate_world(world, lmap, args.seed, args.scan_rate, map_file=args.map)
    res = cal.result
    solver = {"iterations": res.iterations, "rms_whitened": res.rms_whitened,
              "n_observations": res.n_observations, "world": str(Path(args.world)),
              "map": f"{args.map}:{args.map_source}", "seed": args.seed,
              "pattern": cal.pattern}
    write_calibration(args.out, res.scanners, solver)
    print(report(res, cal.nominal, world))
    print(f"wrote {args.out}")
    return 0


def report(res: CalibrationResult, nominal: np.ndarray, world: World) -> str:
    """Estimated minus nominal mount and the offsets, each with its 1-sigma, and (checking only)
    what the world injected."""
    imp = world.imperfections
    head = ("dx mm", "dy mm", "dyaw deg", "range mm", "time ms")
    lines = [f"{'scanner':<22}" + "".join(f"{h:>18}" for h in head) + "  identified"]
    scale = np.array([1e3, 1e3, math.degrees(1.0), 1e3, 1e3])
    for i, sc in enumerate(res.scanners):
        est = np.array([*(np.asarray(sc.mount) - nominal[i]), sc.range_offset_m,
                        sc.time_offset_s])
        est[2] = math.remainder(est[2], 2 * math.pi)
        est, sd = est * scale, np.sqrt(np.diag(sc.cov)) * scale
        cells = "".join(f"{f'{v:+.3f} ({s:.3f})':>18}" for v, s in zip(est, sd, strict=True))
        flags = "".join("y" if f else "n" for f in sc.identified)
        lines.append(f"{sc.name:<22}{cells}  {flags}")
        t = imp.terms(sc.name)
        inj = np.array([*t.mount_error, t.range_offset_m, t.time_offset_s]) * scale
        lines.append(f"{'  injected (truth)':<22}" + "".join(f"{v:>+18.3f}" for v in inj))
    lines.append(f"{res.n_observations} detections ({res.n_rejected} rejected), rms whitened "
                 f"{res.rms_whitened:.2f}, odometry scale "
                 f"{np.round(np.asarray(res.odometry_scale), 4).tolist()}")
    return "\n".join(lines)
