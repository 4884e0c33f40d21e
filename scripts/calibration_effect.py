"""Station errors before and after the scanner calibration (issue 11 item 5).

Static evaluation (``twin.budget.station_errors``: the robot placed at every station when it
arrives, walls of the earlier stations standing) of one world, once with the nominal mounts
(what the localizer believes without calibration) and once with CAL.yaml applied
(``CalibratedSimulation``). Same seed, same scans' noise streams. ``twin budget --calibration``
adds the same two cases to the error budget (on the surveyed map of the seed).

    .venv/bin/python scripts/calibration_effect.py --world W --map M --calibration CAL.yaml
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np

from twin.budget.evaluate import station_errors
from twin.errors import InputError
from twin.tools.calfile import load_calibration_for
from twin.tools.mapfile import load_map
from twin.world import load_world


def main(argv: list[str] | None = None) -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", required=True)
    p.add_argument("--map", required=True)
    p.add_argument("--map-source", default="optimized", choices=("initial", "optimized"))
    p.add_argument("--calibration", required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--samples", type=int, default=None, help="beams per scan (default: world's)")
    args = p.parse_args(argv)
    try:
        world = load_world(args.world)
        if args.samples is not None:
            world = replace(world, scanner=replace(world.scanner, samples=args.samples))
        lmap = load_map(args.map, args.map_source)
        cal = load_calibration_for(args.calibration, world.robot.scanners)
    except InputError as err:
        print(f"calibration_effect: error: {err}", file=sys.stderr)
        return 2
    errs = {}
    for name, c in (("nominal mounts", None), ("calibrated", cal)):
        se = station_errors(world, args.seed, landmarks=lmap, calibration=c)
        errs[name] = [None if not ok else float(e) for e, ok in zip(se.pos_error_m, se.estimated,
                                                                     strict=True)]
        ids = list(se.station)
    print(f"{'station':<8}" + "".join(f"{n:>16}" for n in errs) + "   [mm]")
    for i, sid in enumerate(ids):
        print(f"{sid:<8}" + "".join(f"{_mm(e[i]):>16}" for e in errs.values()))
    for stat, fn in (("mean", np.mean), ("max", np.max)):
        vals = [f"{fn(np.array([v for v in e if v is not None])) * 1e3:.1f}" for e in errs.values()]
        print(f"{stat:<8}" + "".join(f"{v:>16}" for v in vals))
    n_loc = [sum(v is not None for v in e) for e in errs.values()]
    print("localized" + "".join(f"{f'{n} / {len(ids)}':>15}" for n in n_loc)
          + "   (mean and max over the localized stations)")
    return 0


def _mm(v: float | None) -> str:
    return "lost" if v is None or not math.isfinite(v) else f"{v * 1e3:.1f}"


if __name__ == "__main__":
    sys.exit(main())
