"""GTSAM reference for ``bench_map.py --gtsam``: the same map solved by GTSAM 4.3.

Every measured distance is a ``gtsam.RangeFactor2`` (range between two ``Point2`` values, the
templated ``RangeFactor<Point2, Point2>``; ``RangeFactor2D`` is Pose2-Point2) with an isotropic
1-D noise of the measurement's sigma, so GTSAM minimizes the same whitened distance residuals as
:mod:`twin.core.mapping` (Eqs. 4-13). The gauge l1, l2 is held by ``PriorFactorPoint2`` of sigma
``GAUGE_SIGMA_M`` (assumption: 1e-9 m moves the gauge, and so the optimum, by ~1e-9 m, below the
1e-8 m at which the two optima are compared). Both start from our initial map (Eqs. 2-3).

Timed: ``LevenbergMarquardtOptimizer.optimize()`` and ``gtsam.Marginals`` with
``marginalCovariance`` of every free reflector; building the factor graph is not timed (it
favours GTSAM). Marginals cost 18-57 ms per reflector at 1000 reflectors here, so above
``all_max`` reflectors a uniform random sample of ``sample`` reflectors is timed and the time
extrapolated linearly to all of them (each key's cost depends on its place in the Bayes tree;
a uniform sample estimates the sum without bias); the caller prints that it did.

Install: ``pip install -e .[gtsam]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.survey import Survey

GAUGE_SIGMA_M = 1e-9
LM_TOL = 1e-12  # relative and absolute error tolerance: the optimum to ~1e-10 m (measured)


@dataclass(frozen=True)
class GtsamResult:
    xy_m: NDArray[np.float64]  # optimized positions, rows follow survey.ids
    lm_s: float
    marginals_s: float  # all free reflectors (extrapolated when ``sampled``)
    sampled: int  # 0 when every marginal was computed, else the sample size
    iterations: int


def solve_gtsam(survey: Survey, xy0_m: NDArray[np.float64], rng: np.random.Generator,
                all_max: int = 1000, sample: int = 50) -> GtsamResult:
    import gtsam  # optional extra: only this benchmark needs it

    index = {r: i for i, r in enumerate(survey.ids)}
    graph = gtsam.NonlinearFactorGraph()
    for m in survey.measurements:
        noise = gtsam.noiseModel.Isotropic.Sigma(1, m.sigma_m)
        graph.add(gtsam.RangeFactor2(index[m.a], index[m.b], m.distance_m, noise))
    prior = gtsam.noiseModel.Isotropic.Sigma(2, GAUGE_SIGMA_M)
    for g, gxy in zip(survey.gauge, survey.gauge_xy, strict=True):
        graph.add(gtsam.PriorFactorPoint2(index[g], np.asarray(gxy, dtype=float), prior))
    values = gtsam.Values()
    for i, p in enumerate(np.asarray(xy0_m, dtype=float)):
        values.insert(i, p)
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(LM_TOL)
    params.setAbsoluteErrorTol(LM_TOL)
    params.setMaxIterations(100)
    opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
    t0 = time.perf_counter()
    result = opt.optimize()
    t1 = time.perf_counter()
    free = [i for i, r in enumerate(survey.ids) if r not in survey.gauge]
    keys = free if len(free) <= all_max else sorted(rng.choice(free, sample, replace=False))
    t2 = time.perf_counter()
    marginals = gtsam.Marginals(graph, result)
    t3 = time.perf_counter()
    for k in keys:
        marginals.marginalCovariance(int(k))
    t4 = time.perf_counter()
    marg_s = (t3 - t2) + (t4 - t3) * len(free) / len(keys)
    xy = np.array([result.atPoint2(i) for i in range(len(survey.ids))])
    return GtsamResult(xy_m=xy, lm_s=t1 - t0, marginals_s=marg_s,
                       sampled=0 if len(keys) == len(free) else len(keys),
                       iterations=int(opt.iterations()))
