"""The protection level is not optimistic over surveys (issue 27, item 2): seeded Monte-Carlo
in the core (no MuJoCo). Every draw is a fresh survey of the paper's reflectors (10 mm pair
distances, Eqs. 4-13 with the joint covariance), a station of Table 3 at a random heading,
synthetic scans from the TRUE reflectors, and the fix on the surveyed map with RAIM. The
map's error is shared by every observation of a draw: exactly what made the marginal-covariance
bound optimistic on badly surveyed maps (issue 27).

Checks, each against a binomial quantile (the test fails if the bound is optimistic):
* PL misses (error above the protection level) at most the 99.9 % quantile of Bin(N, 1e-3)
  (the stated integrity risk per fix, twin.core.raim.RaimConfig.integrity_risk);
* the fix's covariance is honest where a sample can tell: the error exceeds the 5 % Rayleigh
  radius k(0.05) sigma_max in at most the 99.9 % quantile of Bin(N, 0.05) draws; the same
  statistic with the covariance halved exceeds it (the check has the power to fail).
"""

from __future__ import annotations

import numpy as np
from scipy import stats
from synthetic import EXTRINSICS, World, paper_map, paper_stations, room_walls, synth_robot_scans

from twin.core.integrity import IntegrityConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.mapping import build_map
from twin.core.raim import RaimConfig, k_of, sigma_max_m
from twin.core.survey import simulate_survey

N_DRAWS = 80
TRUTH = paper_map()


def _draw(i: int) -> tuple[float, float, float]:
    rng = np.random.default_rng(5000 + i)
    ids = TRUTH.ids
    survey = simulate_survey(ids, TRUTH.xy_m, rng, gauge=("l1", "l2"), sigma_m=0.01)
    sides = {r: (1 if TRUTH.xy_m[k, 1] > 0 else -1) for k, r in enumerate(ids)
             if r not in ("l1", "l2")}
    m = build_map(survey, sides)
    lm = LandmarkMap(m.ids, m.optimized_xy_m, TRUTH.diameter_m, m.cov_xy, m.cov_joint)
    loc = Localizer(lm, EXTRINSICS, LocalizerConfig(integrity=IntegrityConfig(raim=True)))
    _, x, y = paper_stations()[i % 15]
    T = np.array([x, y, rng.uniform(-np.pi, np.pi)])
    world = World(TRUTH.xy_m.copy(), float(TRUTH.diameter_m[0]), room_walls(-4, -3, 12, 17))
    scans = synth_robot_scans(world, T, rng, n_beams=1800)
    prior = (T + np.array([0.01, -0.01, 0.002]), np.diag([0.03**2, 0.03**2, 1e-4]))
    est = loc.localize(scans, prior)
    err = float(np.hypot(est.x - T[0], est.y - T[1]))
    return err, est.protection_level_m, sigma_max_m(est.cov)


def test_protection_level_and_covariance_are_not_optimistic_over_surveys() -> None:
    draws = np.array([_draw(i) for i in range(N_DRAWS)])
    err, pl, sig = draws.T
    assert np.isfinite(pl).mean() > 0.5  # the bound is computed on most fixes
    risk = RaimConfig().integrity_risk
    misses = int(np.sum(err > pl))
    assert misses <= stats.binom.ppf(0.999, N_DRAWS, risk), (misses, err, pl)
    q = stats.binom.ppf(0.999, N_DRAWS, 0.05)
    k5 = k_of(0.05)
    assert np.sum(err > k5 * sig) <= q, np.round(err / sig, 2)
    assert np.sum(err > k5 * sig / 2) > q  # halving the covariance would be caught
