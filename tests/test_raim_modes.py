"""Fault modes of several reflectors (issue 27, item 2): the enumeration, a protection level
that bounds a two-reflector fault it does not detect, a datum reflector that is tested but never
excluded, and a second target inside a reflector's gate flagged (never silently the nearest)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import EXTRINSICS, World, paper_map, paper_stations, synth_robot_scans

from twin.core.integrity import IntegrityConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.raim import RaimConfig, fault_modes, k_of, solution_separation
from twin.core.trilateration import Observations, predict, refine_pose

LMAP = paper_map()
CFG = RaimConfig()


def test_fault_modes_monitor_pairs_and_state_the_remainder() -> None:
    """With 1e-2 per reflector and 1e-3 for a pair, pairs are monitored (their prior is above
    the unmonitored budget 1e-4) and what is left fits the budget."""
    for n in range(3, 10):
        n_max, priors = fault_modes(n, CFG)
        assert n_max == 2 and len(priors) == 2
        p = CFG.p_reflector
        tail = sum(math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(3, n + 1))
        assert tail + CFG.p_group_large <= CFG.p_not_monitored
    # rare faults: singles only
    assert fault_modes(5, RaimConfig(p_reflector=1e-4, p_group=1e-6))[0] == 1


def test_k_of_is_the_rayleigh_bound() -> None:
    rng = np.random.default_rng(0)
    e = rng.normal(size=(200_000, 2))
    for p in (0.1, 0.01):
        frac = float(np.mean(np.hypot(e[:, 0], e[:, 1]) > k_of(p)))
        assert frac == pytest.approx(p, rel=0.1)


def _obs(T: np.ndarray, rng: np.random.Generator, bias_m: dict[int, float]) -> Observations:
    Tbs = np.array([EXTRINSICS[0].T_base_scanner] * len(LMAP.ids))
    z = predict(T, Tbs, LMAP.xy_m)
    z = z + rng.normal(0.0, 1.0, z.shape) * np.array([0.005, np.deg2rad(0.05)])
    for j, b in bias_m.items():
        z[j, 0] += b
    cov = np.tile(np.diag([0.005**2, np.deg2rad(0.05) ** 2]), (len(z), 1, 1))
    return Observations(Tbs, LMAP.xy_m, z, cov, np.arange(len(z)),
                        tuple("scanner_front_left" for _ in z))


def _solve(o: Observations, T0: np.ndarray):  # type: ignore[no-untyped-def]
    return refine_pose(o, T0, iterations=10, tol=1e-9)


@pytest.mark.parametrize("pair", [(2, 3), (4, 7), (5, 6)])
def test_pl_bounds_an_undetected_two_reflector_fault(pair: tuple[int, int]) -> None:
    """Two neighbouring reflectors biased together (a shifted pair) by 0-150 mm: the fix is
    either flagged (a mode suspect) or its error is within the protection level. The
    fault-free bound alone (no fault modes) misses on the same draws, so the test can fail."""
    T = np.array([3.0, 6.0, 0.2])
    misses_ff = 0
    for k, b in enumerate(np.linspace(0.0, 0.15, 31)):
        obs = _obs(T, np.random.default_rng(k), {pair[0]: b, pair[1]: b})
        full = _solve(obs, T)
        err = float(np.hypot(*(full.T_map_base[:2] - T[:2])))
        rr = solution_separation(obs, full, _solve, CFG)
        assert rr.worst is not None or err <= rr.protection_level_m, (b, err)
        sig0 = math.sqrt(float(np.linalg.eigvalsh(full.cov[:2, :2])[1]))
        misses_ff += err > k_of(CFG.integrity_risk) * sig0
    assert misses_ff > 0


def test_datum_reflector_is_tested_not_excluded_and_not_in_the_pl() -> None:
    """A 40 mm range error on a datum reflector: the datum mode is suspect, nothing is
    excluded for it; without the datum flag the same reflector would be a monitored mode."""
    T = np.array([3.0, 6.0, 0.2])
    obs = _obs(T, np.random.default_rng(4), {0: 0.04})
    full = _solve(obs, T)
    rr = solution_separation(obs, full, _solve, CFG, datum=frozenset({0, 1}))
    assert rr.datum_suspect and 0 in rr.datum_suspect[0].landmarks
    assert all(0 not in h.landmarks and 1 not in h.landmarks for h in rr.hypotheses)
    plain = solution_separation(obs, full, _solve, CFG)
    assert any(h.landmarks == (0,) for h in plain.hypotheses)


def test_second_target_inside_the_gate_is_flagged() -> None:
    """A reflective pole 0.10 m beside l5 (inside the tracking gate of a 5 cm prior): l5 is a
    decoy fault (the merged cluster is too wide for one cylinder) or an outlier of the fix,
    named and left out either way; it is never associated as the nearest."""
    loc = Localizer(LMAP, EXTRINSICS, LocalizerConfig(integrity=IntegrityConfig(raim=True)))
    _, x, y = paper_stations()[4]
    T = np.array([x, y, 0.7])
    j = LMAP.ids.index("l5")
    xy = np.vstack([LMAP.xy_m, LMAP.xy_m[j] + 0.10 * np.array([0.6, 0.8])])
    rng = np.random.default_rng(8)
    est = loc.localize(synth_robot_scans(World(xy), T, rng),
                       (T + np.array([0.02, -0.01, 0.003]),
                        np.diag([0.05**2, 0.05**2, np.deg2rad(1.0) ** 2])))
    assert "l5" not in est.used
    assert "l5" in est.decoys or "l5" in est.excluded


@pytest.mark.parametrize(("n_beams", "offset_m"), [(3600, 0.10), (3600, 0.13), (720, 0.2)])
def test_merged_cluster_is_too_wide_for_one_cylinder(n_beams: int, offset_m: float) -> None:
    """A pole merged with l5 into one cluster is flagged; the lone reflectors are not."""
    from twin.core.consistency import merged_clusters
    from twin.core.geometry import transform_points

    loc = Localizer(LMAP, EXTRINSICS, LocalizerConfig())
    _, x, y = paper_stations()[4]
    T = np.array([x, y, 0.7])
    j = LMAP.ids.index("l5")
    xy = np.vstack([LMAP.xy_m, LMAP.xy_m[j] + offset_m * np.array([0.6, 0.8])])
    dets, _ = loc.detections(synth_robot_scans(World(xy), T, np.random.default_rng(8),
                                               n_beams=n_beams))
    assert dets.spacing_rad is not None
    wide = merged_clusters(dets.batch.width_rad, dets.batch.range_m, dets.spacing_rad, 0.08)
    near = np.hypot(*(transform_points(T, dets.points_base) - LMAP.xy_m[j]).T) < 0.3
    assert near.sum() == 1 and wide[near].all()
    assert not wide[~near].any()


def test_localizer_never_drops_a_datum_reflector_it_disagrees_with() -> None:
    """The map's l1 (a datum reflector: zero map covariance) is 40 mm off where the scans see
    it, the other reflectors' map positions carry 10 mm: the outlier test drops no l1
    observation and nothing excludes it; the datum test makes the fix not ok."""
    cov = np.tile(np.eye(2) * 0.01**2, (len(LMAP.ids), 1, 1))
    cov[:2] = 0.0
    xy_map = LMAP.xy_m.copy()
    xy_map[0] += np.array([0.04, 0.0])
    lm = type(LMAP)(LMAP.ids, xy_map, LMAP.diameter_m, cov)
    loc = Localizer(lm, EXTRINSICS, LocalizerConfig(integrity=IntegrityConfig(raim=True)))
    _, x, y = paper_stations()[0]
    T = np.array([x, y, 0.3])
    est = loc.localize(synth_robot_scans(World(LMAP.xy_m.copy()), T, np.random.default_rng(3)),
                       (T, np.diag([0.03**2, 0.03**2, 1e-4])))
    assert "l1" in est.used and "l1" not in est.excluded
    assert est.status != "ok"


def _datum_map() -> LandmarkMap:
    """The paper's map with the gauge pair as its datum (zero map covariance), 5 mm on the
    others."""
    cov = np.tile(np.eye(2) * 0.005**2, (len(LMAP.ids), 1, 1))
    cov[:2] = 0.0
    return LandmarkMap(LMAP.ids, LMAP.xy_m.copy(), LMAP.diameter_m, cov)


@pytest.mark.parametrize("which", [(0,), (1,), (0, 1)])
def test_a_decoy_beside_a_datum_reflector_has_no_finite_bound_it_breaks(which: tuple[int, ...]
                                                                         ) -> None:
    """Retro-reflective poles 0.1-0.25 m beside the gauge reflectors l1/l2 (the campaign's
    case, issue 27): the global fix (no prior) and the tracking fix are each either bounded by
    a finite protection level or have none (PL infinite, status not ok); never a finite PL
    below the error. Fewer than three reflectors never have a finite PL."""
    loc = Localizer(_datum_map(), EXTRINSICS, LocalizerConfig(integrity=IntegrityConfig(
        raim=True)))
    rng = np.random.default_rng(27 + sum(which))
    n_finite = 0
    for _, x, y in paper_stations()[:8]:
        T = np.array([x, y, rng.uniform(-np.pi, np.pi)])
        decoys = [LMAP.xy_m[j] + rng.uniform(0.1, 0.25)
                  * np.array([np.cos(a), np.sin(a)]) for j in which
                  for a in [rng.uniform(-np.pi, np.pi)]]
        world = World(np.vstack([LMAP.xy_m, *decoys]))
        scans = synth_robot_scans(world, T, rng, n_beams=720)
        for prior in (None, (T + np.array([0.02, -0.01, 0.003]),
                             np.diag([0.05**2, 0.05**2, np.deg2rad(1.0) ** 2]))):
            est = loc.localize(scans, prior)
            if est.status in ("lost", "ambiguous"):
                continue
            err = float(np.hypot(est.x - T[0], est.y - T[1]))
            if len(est.used) < 3:
                assert not np.isfinite(est.protection_level_m)
            if np.isfinite(est.protection_level_m):
                n_finite += 1
                assert err <= est.protection_level_m + 1e-4, (err, est.protection_level_m,
                                                             est.used, est.decoys)
            else:
                assert est.status != "ok"
    assert n_finite >= 4  # the decoys are left out where enough others stand: still bounded
