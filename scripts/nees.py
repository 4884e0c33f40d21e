"""Mean NEES of the static station estimates per imperfection preset (issue 11 item 2).

    .venv/bin/python scripts/nees.py [--world worlds/paper_workshop.yaml] [--seeds 30]
        [--presets ideal,datasheet,paper] [--robot class|preset]

Each seed is one surveyed map (and, with ``--robot class``, one robot drawn from the preset's
tolerance class); the stations of a seed share its map error, so the interval is over seeds
(``twin.budget.nees``). Target: 0.5x to 2x the dimension 3.
"""

from __future__ import annotations

import argparse
import time

from twin.budget.nees import DIM, chi2_mean_bounds, station_nees
from twin.world.loader import load_world


def main() -> None:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="worlds/paper_workshop.yaml")
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--presets", default="ideal,datasheet,paper")
    p.add_argument("--robot", choices=("class", "preset"), default="class")
    a = p.parse_args()
    seeds = range(1, a.seeds + 1)
    lo, hi = chi2_mean_bounds(a.seeds)
    print(f"seeds 1-{a.seeds}, robot {a.robot}; dimension {DIM}, target {DIM / 2:g}-{2 * DIM:g};"
          f" consistent covariances give {lo:.2f}-{hi:.2f} (p = 0.001)")
    print(f"{'preset':10s} {'mean NEES':>9s}  {'95 % interval':>15s}  {'stations':>8s}  {'s':>5s}")
    for preset in a.presets.split(","):
        t0 = time.perf_counter()
        r = station_nees(load_world(a.world, preset=preset), seeds, a.robot)
        i0, i1 = r.interval95()
        print(f"{preset:10s} {r.mean:9.2f}  [{i0:6.2f}, {i1:6.2f}]  {r.n_stations:8d}  "
              f"{time.perf_counter() - t0:5.0f}", flush=True)


if __name__ == "__main__":
    main()
