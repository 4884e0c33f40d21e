"""How far a closed-loop mission's figures move when nothing physical changes.

    .venv/bin/python scripts/mission_spread.py [--map initial|optimized] [--samples 3]
        [--perturb-m 1e-9] [--stations S1,S2,...] [--seed 1] [--world worlds/paper_workshop.yaml]

Runs the demo's mission (full fidelity, map from survey ``--seed``) once on the map as surveyed
and ``--samples - 1`` more times with every reflector of the map moved by ``--perturb-m`` (a
normal draw per coordinate, seeded 1, 2, ...; 1 nm by default, a millionth of the map's own
error). The robot drives on its estimate, so any last-bit difference changes where it stops,
which walls stand when it scans and which reflectors a fix uses; a figure that moves between
these runs is one sample of a spread, not a property of the code. Prints each run's station
errors (``*`` = skipped, not printed) and the spread of the mean, max and printed count.
Each run takes the demo mission's time (5-10 min on 2 cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "paper_workshop.yaml"))
    ap.add_argument("--map", choices=("initial", "optimized"), default="initial")
    ap.add_argument("--samples", type=int, default=3, help="runs, the first unperturbed")
    ap.add_argument("--perturb-m", type=float, default=1e-9)
    ap.add_argument("--stations", default="", help="comma-separated ids (default: all)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    if args.samples < 1 or not args.perturb_m > 0:
        print("mission_spread: --samples must be >= 1 and --perturb-m > 0", file=sys.stderr)
        return 2
    from twin.mission.config import MissionConfig
    from twin.mission.loop import run_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.world import load_world

    world = load_world(args.world)
    order = (tuple(s.strip() for s in args.stations.split(",") if s.strip())
             or tuple(s.id for s in world.stations))
    unknown = sorted(set(order) - {s.id for s in world.stations})
    if unknown:
        print(f"mission_spread: --stations: no station {', '.join(unknown)} in {args.world}",
              file=sys.stderr)
        return 2
    base = landmark_maps(world, survey_map(world, args.seed))[args.map]
    means, maxes, printed = [], [], []
    for k in range(args.samples):
        lmap = base
        if k:
            moved = base.xy_m + args.perturb_m * np.random.default_rng(k).standard_normal(
                base.xy_m.shape)
            lmap = dataclasses.replace(base, xy_m=moved)
        t0 = time.perf_counter()
        r = run_mission(world, lmap, MissionConfig(station_order=order), args.seed,
                        progress=False)
        err = [s.pos_error_m * 1e3 for s in r.stations]
        means.append(float(np.mean(err)))
        maxes.append(float(np.max(err)))
        printed.append(sum(s.printed for s in r.stations))
        label = "as surveyed" if k == 0 else f"moved {args.perturb_m:g} m (draw {k})"
        print(f"{args.map} map, {label}: "
              + " ".join(f"{s.id} {s.pos_error_m * 1e3:.1f}{'' if s.printed else '*'}"
                         for s in r.stations)
              + f" | mean {means[-1]:.1f} mm, max {maxes[-1]:.1f} mm, printed {printed[-1]}/"
              f"{len(r.stations)} ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"spread over {args.samples} runs: mean {min(means):.1f}-{max(means):.1f} mm "
          f"(median {statistics.median(means):.1f}), max {min(maxes):.1f}-{max(maxes):.1f} mm, "
          f"printed {min(printed)}-{max(printed)} of {len(order)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
