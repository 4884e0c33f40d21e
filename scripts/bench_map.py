"""Benchmark the reflector-map pipeline (survey -> initial map -> graph optimization).

Random sites of 10..5000 reflectors, uniform in a square at ~1 reflector per 37.5 m^2 (at least
1.5 m apart), distances measured between reflectors within 30 m of each other (sigma 0.01 m),
gauge = the reflector nearest the centre and the one nearest 10 m from it. Prints, per size:
the median wall time of each stage over a few repeats, peak traced memory (tracemalloc, one
extra run), iterations and the mean error of both maps against the truth.

    .venv/bin/python scripts/bench_map.py [--sizes 10 100 1000 5000] [--repeats 5]

On a shared machine run it with ``OPENBLAS_NUM_THREADS=1``: oversubscribed BLAS threads make
the dense covariance blocks 3-10x slower and the timings erratic.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from scipy.spatial import cKDTree

from twin.core.initial_map import initial_map
from twin.core.mapping import SolverConfig, optimize_map
from twin.core.survey import Survey, simulate_survey

DENSITY_M2 = 37.5
RANGE_M = 30.0
MIN_GAP_M = 1.5


def random_site(n: int, rng: np.random.Generator) -> tuple[list[str], np.ndarray, dict[str, int],
                                                          tuple[str, str]]:
    """n reflectors uniform in a square of side sqrt(n * DENSITY_M2), >= MIN_GAP_M apart."""
    side_m = float(np.sqrt(n * DENSITY_M2))
    xy = np.zeros((0, 2))
    while len(xy) < n:
        xy = np.vstack([xy, rng.uniform(0.0, side_m, size=(n - len(xy), 2))])
        close = cKDTree(xy).query_pairs(MIN_GAP_M, output_type="ndarray")
        xy = np.delete(xy, np.unique(close[:, 1]), axis=0) if len(close) else xy
    ids = [f"r{i:04d}" for i in range(n)]
    g1 = int(np.argmin(np.hypot(*(xy - side_m / 2).T)))
    d1 = np.hypot(*(xy - xy[g1]).T)
    d1[g1] = np.inf
    g2 = int(np.argmin(np.abs(d1 - 10.0)))
    u = xy[g2] - xy[g1]
    cross = u[0] * (xy[:, 1] - xy[g1, 1]) - u[1] * (xy[:, 0] - xy[g1, 0])
    sides = {ids[i]: (1 if cross[i] > 0 else -1) for i in range(n) if i not in (g1, g2)}
    return ids, xy, sides, (ids[g1], ids[g2])


def one_run(n: int, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    ids, xy, sides, gauge = random_site(n, rng)
    t0 = time.perf_counter()
    survey: Survey = simulate_survey(ids, xy, rng, gauge=gauge, sigma_m=0.01, max_range_m=RANGE_M)
    t1 = time.perf_counter()
    init = initial_map(survey, sides)
    t2 = time.perf_counter()
    res = optimize_map(survey, init, SolverConfig())
    t3 = time.perf_counter()
    free = [i for i, r in enumerate(ids) if r not in gauge]
    e0 = np.hypot(*(res.initial_xy_m - xy).T)[free]
    e1 = np.hypot(*(res.optimized_xy_m - xy).T)[free]
    return {"edges": len(survey.measurements), "survey_s": t1 - t0, "initial_s": t2 - t1,
            "optimize_s": t3 - t2, "total_s": t3 - t1, "iterations": res.iterations,
            "err0_mm": 1e3 * e0.mean(), "err1_mm": 1e3 * e1.mean(), "method": res.method}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 5000])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'n':>6}{'edges':>9}{'method':>11}{'initial s':>11}{'optimize s':>12}{'total s':>9}"
          f"{'peak MB':>9}{'iters':>7}{'err init mm':>13}{'err opt mm':>12}")
    for n in args.sizes:
        reps = max(1, args.repeats if n < 5000 else min(args.repeats, 3))
        runs = [one_run(n, seed) for seed in range(reps)]
        tracemalloc.start()
        one_run(n, 0)
        peak_mb = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()

        def med(k: str, runs: list[dict[str, float]] = runs) -> float:
            return float(np.median([r[k] for r in runs]))

        print(f"{n:>6}{med('edges'):>9.0f}{runs[0]['method']:>11}{med('initial_s'):>11.3f}"
              f"{med('optimize_s'):>12.3f}{med('total_s'):>9.3f}{peak_mb:>9.1f}"
              f"{med('iterations'):>7.0f}{med('err0_mm'):>13.1f}{med('err1_mm'):>12.1f}")
    print(f"times: median over {args.repeats} repeats ({min(args.repeats, 3)} for n >= 5000) of "
          "initial_map and optimize_map (solve + covariances); survey simulation excluded")


if __name__ == "__main__":
    main()
