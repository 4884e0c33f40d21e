"""The scanner-noise fault mode (issue 27): a scanner's range noise measured on its own wall
beams (twin.core.range_noise) and used in the fix's covariance and protection level.

Seeded, in the core (no MuJoCo): synthetic scans of the paper's reflectors in a room from a
robot whose chassis the scanners see. Checks, each with a reason:
* the 95 % upper bound covers the true noise ratio in at least 95 % of scans (a binomial
  99.9 % quantile of the misses), nominal and 4.2x nominal (the campaign's degraded scanner);
* a degraded scanner: the fix's covariance is honest (the error exceeds the 5 % Rayleigh radius
  in at most the 99.9 % quantile of Bin(N, 0.05) draws) and no protection level is below the
  error, while with the check off the same statistic exceeds that quantile (power to fail);
* a nominal scanner: the protection level never shrinks and grows by at most the bound's
  margin over the truth, ``1 + 4.05 * 1.166 / sqrt(n)`` for a scan of ``n`` wall triples
  (1.2-1.5x for one 720-beam scan of this room; the mission's station fix pools 5 scans).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats
from synthetic import (
    EXTRINSICS,
    World,
    chassis_segments,
    paper_map,
    paper_stations,
    room_walls,
    synth_robot_scans,
    synth_scan,
)

from twin.core.geometry import compose
from twin.core.integrity import IntegrityConfig
from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.raim import k_of, sigma_max_m
from twin.core.range_noise import range_noise

TRUTH = paper_map()
WORLD = World(TRUTH.xy_m.copy(), float(TRUTH.diameter_m[0]), room_walls(-4, -3, 12, 17))
NOMINAL = 0.005
DEGRADED = 0.021  # the campaign's case: rear scanner at 2.1 cm (4.2x nominal)


def _scans(T: np.ndarray, rng: np.random.Generator, sigma_rear: float) -> list:  # type: ignore[type-arg]
    scans = synth_robot_scans(WORLD, T, rng, n_beams=720)
    rear = EXTRINSICS[1]
    scans[1] = synth_scan(WORLD, compose(T, rear.T_base_scanner), rng, name=rear.name,
                          occluders=chassis_segments(T), n_beams=720, range_sigma_m=sigma_rear)
    return scans


def _pose(i: int, rng: np.random.Generator) -> np.ndarray:
    _, x, y = paper_stations()[i % 15]
    return np.array([x, y, rng.uniform(-np.pi, np.pi)])


def test_the_upper_bound_covers_the_true_noise() -> None:
    n = 120
    for sigma in (NOMINAL, DEGRADED):
        below = 0
        for i in range(n):
            rng = np.random.default_rng(100 + i)
            s = _scans(_pose(i, rng), rng, sigma)[1]
            e = range_noise([s], NOMINAL)
            assert e.n_samples >= 30  # walls and chassis give the scan enough triples
            below += e.upper < sigma / NOMINAL
        assert below <= stats.binom.ppf(0.999, n, 0.05), (sigma, below)


def _fixes(sigma_rear: float, check: bool, n: int) -> np.ndarray:
    cfg = LocalizerConfig(integrity=IntegrityConfig(raim=True))
    cfg = dataclasses.replace(cfg, detection=dataclasses.replace(cfg.detection,
                                                                 noise_check=check))
    loc = Localizer(TRUTH, EXTRINSICS, cfg)
    out = []
    for i in range(n):
        rng = np.random.default_rng(7000 + i)
        T = _pose(i, rng)
        prior = (T + np.array([0.01, -0.01, 0.002]), np.diag([0.03**2, 0.03**2, 1e-4]))
        scans = _scans(T, rng, sigma_rear)
        est = loc.localize(scans, prior)
        n_tri = min(range_noise([s], NOMINAL).n_samples for s in scans)
        out.append((float(np.hypot(est.x - T[0], est.y - T[1])), est.protection_level_m,
                    sigma_max_m(est.cov), n_tri))
    return np.array(out)


def test_a_degraded_scanner_is_in_the_covariance_and_the_protection_level() -> None:
    n = 60
    q = stats.binom.ppf(0.999, n, 0.05)
    k5 = k_of(0.05)
    err, pl, sig, _ = _fixes(DEGRADED, True, n).T
    assert int(np.sum(err > k5 * sig)) <= q
    assert int(np.sum(err > pl)) == 0, (err, pl)
    err0, _, sig0, _ = _fixes(DEGRADED, False, n).T  # the nominal noise assumed: optimistic
    assert int(np.sum(err0 > k5 * sig0)) > q


def test_a_nominal_scanner_protection_level_grows_little() -> None:
    n = 30
    _, pl_on, _, n_tri = _fixes(NOMINAL, True, n).T
    _, pl_off, _, _ = _fixes(NOMINAL, False, n).T
    ok = np.isfinite(pl_on) & np.isfinite(pl_off)
    assert ok.mean() > 0.5
    ratio = pl_on[ok] / pl_off[ok]
    assert float(ratio.min()) >= 1.0 - 1e-9  # never below the nominal model
    # the bound's excess over the true ratio: its 95 % margin (1.645 standard errors of the
    # median estimator, 1.166 / sqrt(n)) plus the estimate's own spread over 30 draws (at
    # most ~2.4 standard errors): a single 720-beam scan with n triples
    limit = 1.0 + (1.645 + 2.4) * 1.166 / np.sqrt(n_tri[ok])
    assert np.all(ratio <= limit), (ratio, limit)
