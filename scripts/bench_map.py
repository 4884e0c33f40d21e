"""Benchmark the reflector-map pipeline (survey -> initial map -> graph optimization).

Random sites of 10..5000 reflectors, uniform in a square at ~1 reflector per 37.5 m^2 (at least
1.5 m apart), distances measured between reflectors within 30 m of each other (sigma 0.01 m),
gauge = the reflector nearest the centre and the one nearest 10 m from it. Prints, per size:
the median wall time of each stage over a few repeats, peak traced memory (tracemalloc, one
extra run), iterations and the mean error of both maps against the truth.

    .venv/bin/python scripts/bench_map.py [--sizes 10 100 1000 2000 5000] [--repeats 5] [--gtsam]

``--gtsam`` (needs ``pip install -e .[gtsam]``) also solves every instance with GTSAM's
Levenberg-Marquardt and Marginals (scripts/map_gtsam.py says what is timed) in the same run and
prints, per size, our solve + covariances time, GTSAM's LM + marginals time, their ratio
(> 1: ours faster), the solve-only ratio and the largest position difference of the two optima.

On a shared machine run it with ``OPENBLAS_NUM_THREADS=1``: oversubscribed BLAS threads make
the dense covariance blocks 3-10x slower and the timings erratic.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from twin.core.distance_graph import DistanceGraph
from twin.core.initial_map import initial_map
from twin.core.map_covariance import marginal_covariances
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


SMALL_CALLS = 20  # assumption: 20 warm calls make a sub-millisecond median stable


def median_call(f: Callable[[], object], calls: int) -> float:
    ts = []
    for _ in range(calls):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def one_run(n: int, seed: int, gtsam: bool = False) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    ids, xy, sides, gauge = random_site(n, rng)
    t0 = time.perf_counter()
    survey: Survey = simulate_survey(ids, xy, rng, gauge=gauge, sigma_m=0.01, max_range_m=RANGE_M)
    t1 = time.perf_counter()
    init = initial_map(survey, sides)
    t2 = time.perf_counter()
    res = optimize_map(survey, init, SolverConfig())
    t3 = time.perf_counter()
    calls = SMALL_CALLS if gtsam and n <= 100 else 1  # sub-ms: median of warm calls, both sides
    if calls > 1:
        t3 = t2 + median_call(lambda: optimize_map(survey, init, SolverConfig()), calls)
    graph = DistanceGraph(survey)  # the covariances alone, again: solve = optimize - this
    x = graph.pack(res.optimized_xy_m)
    small = 2 * graph.n_free <= SolverConfig().dense_max_unknowns  # as optimize_map does
    cov_s = median_call(lambda: marginal_covariances(
        graph.jacobian_dense(x) if small else graph.jacobian(x)), calls)
    free = [i for i, r in enumerate(ids) if r not in gauge]
    e0 = np.hypot(*(res.initial_xy_m - xy).T)[free]
    e1 = np.hypot(*(res.optimized_xy_m - xy).T)[free]
    out = {"edges": len(survey.measurements), "survey_s": t1 - t0, "initial_s": t2 - t1,
           "optimize_s": t3 - t2, "total_s": t3 - t1, "iterations": res.iterations,
           "err0_mm": 1e3 * e0.mean(), "err1_mm": 1e3 * e1.mean(), "method": res.method,
           "solve_s": max(t3 - t2 - cov_s, 1e-9), "cov_s": cov_s}
    if gtsam:
        from map_gtsam import solve_gtsam  # noqa: PLC0415 - optional: needs the gtsam extra

        refs = [solve_gtsam(survey, init.xy_m, np.random.default_rng(seed)) for _ in range(calls)]
        ref = refs[0]
        out.update(gt_lm_s=float(np.median([r.lm_s for r in refs])),
                   gt_marg_s=float(np.median([r.marginals_s for r in refs])),
                   gt_sampled=ref.sampled, gt_iters=ref.iterations,
                   gt_dxy_m=float(np.abs(ref.xy_m - res.optimized_xy_m).max()))
    return out


def print_gtsam(n: int, runs: list[dict[str, float]]) -> None:
    """One row of the GTSAM comparison: medians over the repeats."""
    ours = np.median([r["optimize_s"] for r in runs])
    theirs = np.median([r["gt_lm_s"] + r["gt_marg_s"] for r in runs])
    solve_ratio = np.median([r["gt_lm_s"] / r["solve_s"] for r in runs])
    sampled = int(runs[0]["gt_sampled"])
    note = f"marginals of {sampled} sampled, extrapolated" if sampled else "all marginals"
    print(f"{n:>6}{ours * 1e3:>12.2f}{np.median([r['solve_s'] for r in runs]) * 1e3:>10.2f}"
          f"{np.median([r['gt_lm_s'] for r in runs]) * 1e3:>10.2f}{theirs * 1e3:>14.1f}"
          f"{theirs / ours:>8.2f}{solve_ratio:>8.2f}"
          f"{np.median([r['iterations'] for r in runs]):>5.0f}"
          f"{np.median([r['gt_iters'] for r in runs]):>4.0f}"
          f"{max(r['gt_dxy_m'] for r in runs):>11.1e}  {note}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 2000, 5000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--gtsam", action="store_true", help="also solve with GTSAM (extra gtsam)")
    args = ap.parse_args()
    if args.gtsam:
        try:
            import gtsam  # noqa: F401
        except ImportError:
            print("--gtsam: gtsam is not installed: pip install -e .[gtsam]", file=sys.stderr)
            raise SystemExit(2) from None
    compare: list[tuple[int, list[dict[str, float]]]] = []
    print(f"{'n':>6}{'edges':>9}{'method':>11}{'initial s':>11}{'optimize s':>12}{'total s':>9}"
          f"{'peak MB':>9}{'iters':>7}{'err init mm':>13}{'err opt mm':>12}")
    for n in args.sizes:
        reps = max(1, args.repeats if n < 5000 else min(args.repeats, 3))
        runs = [one_run(n, seed, args.gtsam) for seed in range(reps)]
        compare.append((n, runs))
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
    if args.gtsam:
        print(f"\n{'n':>6}{'ours ms':>12}{'solve ms':>10}{'LM ms':>10}{'LM+marg ms':>14}"
              f"{'ratio':>8}{'solve':>8}{'it':>5}{'LM':>4}{'max dxy m':>11}")
        for n, runs in compare:
            print_gtsam(n, runs)
        print("ours = optimize_map (solve + all covariances); LM+marg = GTSAM LM + Marginals "
              "of every free reflector (graph building not timed); ratio = LM+marg / ours, solve = "
              "LM / our solve (medians; > 1: ours faster); max dxy = largest position difference "
              "of the two optima over the repeats")


if __name__ == "__main__":
    main()
