"""Integrity under faults (issue 16, item 1): decoys beside reflectors, moved reflectors,
singular geometry, the protection level and the per-reflector monitor.

The bound under test: a fix is never "ok" with a position error above the print tolerance
(IntegrityConfig.print_tolerance_m, 50 mm), and an "ok" fix's error is within its protection
level. Synthetic scans (tests/synthetic.py, exact ray casting, 5 mm range noise).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import EXTRINSICS, World, paper_map, paper_stations, synth_robot_scans

from twin.core.consistency import ReflectorMonitor, doubled_reflectors
from twin.core.integrity import IntegrityConfig
from twin.core.localizer import Localizer, LocalizerConfig, PoseEstimate
from twin.core.raim import RaimConfig, solution_separation
from twin.core.trilateration import Observations, refine_pose

LMAP = paper_map()
RAIM = IntegrityConfig(raim=True)
LOC = Localizer(LMAP, EXTRINSICS, LocalizerConfig(integrity=RAIM))
TOL = RAIM.print_tolerance_m
STATIONS = paper_stations()
PRIOR_COV = np.diag([0.05**2, 0.05**2, np.deg2rad(1.0) ** 2])


def _err(est: PoseEstimate, T: np.ndarray) -> float:
    return float(np.hypot(est.x - T[0], est.y - T[1]))


def _prior(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return T + np.array([0.02, -0.015, 0.004]), PRIOR_COV


def _unit(a: float) -> np.ndarray:
    return np.array([np.cos(a), np.sin(a)])


def _check_bound(est: PoseEstimate, T: np.ndarray) -> None:
    e = _err(est, T)
    if est.status == "ok":
        assert e <= TOL, (e, est.reasons)
        # the protection level bounds the error (margin: 1e-4 m, the GN stop tolerance)
        assert e <= est.protection_level_m + 1e-4, (e, est.protection_level_m)


@pytest.mark.parametrize("n_visible", [3, 4, 6, 9])
@pytest.mark.parametrize("kind", ["beside", "moved"])
def test_decoys_never_ok_above_tolerance(n_visible: int, kind: str) -> None:
    """A decoy 0.03-0.3 m beside a visible reflector ("beside": both seen) or in place of it
    ("moved": the reflector knocked over, the tape pole left): never ok above tolerance."""
    rng = np.random.default_rng(1000 * n_visible + len(kind))
    n_ok = 0
    for _, x, y in STATIONS[::2]:
        T = np.array([x, y, rng.uniform(-np.pi, np.pi)])
        vis = rng.choice(len(LMAP.ids), n_visible, replace=False)
        xy = LMAP.xy_m[vis].copy()
        decoy = xy[0] + rng.choice([0.03, 0.06, 0.12, 0.3]) * _unit(rng.uniform(-np.pi, np.pi))
        xy = np.vstack([xy, decoy]) if kind == "beside" else np.vstack([xy[1:], decoy])
        scans = synth_robot_scans(World(xy), T, rng)
        for prior in (None, _prior(T)):
            est = LOC.localize(scans, prior)
            _check_bound(est, T)
            n_ok += est.status == "ok"
    if n_visible >= 6:  # enough redundancy: the fault is excluded and the fix stays usable
        assert n_ok >= 10


@pytest.mark.parametrize("j", [2, 4, 7])
@pytest.mark.parametrize("shift_m", [0.3, 0.6, 1.0])
def test_moved_reflector_is_named_and_excluded(j: int, shift_m: float) -> None:
    rng = np.random.default_rng(int(100 * shift_m) + j)
    _, x, y = STATIONS[6]
    T = np.array([x, y, 0.3])
    xy = LMAP.xy_m.copy()
    xy[j] += shift_m * _unit(rng.uniform(-np.pi, np.pi))
    est = LOC.localize(synth_robot_scans(World(xy), T, rng), _prior(T))
    rid = LMAP.ids[j]
    assert rid not in est.used
    assert rid in est.excluded, (est.excluded, est.used)
    _check_bound(est, T)


def test_decoy_beside_reflector_is_flagged() -> None:
    """A second target 0.25 m beside l4 (both resolved by the detector): l4 is named as having
    a decoy and left out; the fix from the others is ok."""
    rng = np.random.default_rng(5)
    _, x, y = STATIONS[6]
    T = np.array([x, y, 0.3])
    j = LMAP.ids.index("l4")
    xy = np.vstack([LMAP.xy_m, LMAP.xy_m[j] + 0.25 * _unit(0.4)])
    est = LOC.localize(synth_robot_scans(World(xy), T, rng), _prior(T))
    assert est.decoys == ("l4",) and "l4" not in est.used
    assert est.status == "ok" and _err(est, T) < 0.01


def test_protection_level_grows_as_reflectors_go() -> None:
    rng = np.random.default_rng(9)
    _, x, y = STATIONS[3]
    T = np.array([x, y, 1.0])
    pl = []
    for n in (9, 5, 3):
        est = LOC.localize(synth_robot_scans(World(LMAP.xy_m[:n]), T, rng), _prior(T))
        pl.append(est.protection_level_m)
    assert pl[0] < pl[1] < pl[2]


def test_status_not_ok_when_protection_level_exceeds_tolerance() -> None:
    cfg = dataclasses.replace(LocalizerConfig(), integrity=IntegrityConfig(
        raim=True, print_tolerance_m=0.001))
    loc = Localizer(LMAP, EXTRINSICS, cfg)
    _, x, y = STATIONS[0]
    T = np.array([x, y, 0.0])
    est = loc.localize(synth_robot_scans(World(LMAP.xy_m), T, np.random.default_rng(2)))
    assert est.protection_level_m > 0.001
    assert est.status == "degraded"
    assert any("protection level" in r for r in est.reasons)


def test_separation_test_finds_the_biased_reflector() -> None:
    """Observations from the truth with 25 mm added to the range of one reflector."""
    rng = np.random.default_rng(3)
    T = np.array([3.0, 6.0, 0.2])
    Tbs = np.array([EXTRINSICS[0].T_base_scanner] * len(LMAP.ids))
    from twin.core.trilateration import predict

    z = predict(T, Tbs, LMAP.xy_m)
    cov = np.tile(np.diag([0.005**2, np.deg2rad(0.05) ** 2]), (len(z), 1, 1))
    z = z + rng.normal(0.0, 1.0, z.shape) * np.array([0.005, np.deg2rad(0.05)])
    z[5, 0] += 0.025
    obs = Observations(Tbs, LMAP.xy_m, z, cov, np.arange(len(z)),
                       tuple("scanner_front_left" for _ in z))

    def solve(o: Observations, T0: np.ndarray):  # type: ignore[no-untyped-def]
        return refine_pose(o, T0, iterations=10, tol=1e-9)

    full = solve(obs, T)
    rr = solution_separation(obs, full, solve, RaimConfig())
    assert rr.worst is not None and rr.worst.landmark == 5
    assert np.isfinite(rr.protection_level_m)


def test_singular_geometry_is_a_degraded_estimate() -> None:
    """One reflector seen twice (the crash: LinAlgError singular 3x3 in core/smallmat.py)."""
    T = np.array([3.0, 6.0, 0.2])
    from twin.core.trilateration import predict

    Tbs = np.array([EXTRINSICS[0].T_base_scanner] * 2)
    L = np.array([LMAP.xy_m[3], LMAP.xy_m[3]])
    z = predict(T, Tbs, L)
    cov = np.tile(np.diag([0.005**2, 1e-6]), (2, 1, 1))
    obs = Observations(Tbs, L, z, cov, np.array([3, 3]), ("a", "a"))
    res = refine_pose(obs, T + 0.01)
    assert res.singular and np.all(np.isfinite(res.T_map_base))
    # a prior with zero covariance, and NaN in it, do not raise either
    for P in (np.zeros((3, 3)), np.full((3, 3), np.nan)):
        assert np.all(np.isfinite(refine_pose(obs, T, prior=(T, P)).T_map_base))


@pytest.mark.parametrize("n", [0, 1, 2])
def test_too_few_reflectors_never_raise(n: int) -> None:
    rng = np.random.default_rng(n)
    _, x, y = STATIONS[5]
    T = np.array([x, y, 0.0])
    w = World(np.vstack([LMAP.xy_m[:n], LMAP.xy_m[:n] + [0.0, 1e-4]]) if n else
              np.zeros((0, 2)))
    for prior in (None, _prior(T)):
        est = LOC.localize(synth_robot_scans(w, T, rng), prior)
        assert est.status != "ok"


def test_doubled_reflectors() -> None:
    lm = np.array([[0.0, 0.0], [5.0, 0.0]])
    pts = np.array([[0.01, 0.0], [0.3, 0.1], [5.0, 0.01], [5.0, 0.02]])
    scan = np.array([0, 0, 0, 1])  # the two near reflector 1 are from different scans
    assert doubled_reflectors(pts, scan, lm) == (0,)
    assert doubled_reflectors(pts, np.zeros(4, dtype=np.intp), lm) == (0, 1)


def test_monitor_names_moved_missing_and_unmapped() -> None:
    mon = ReflectorMonitor(("l1", "l2", "l3", "l4"))
    for k in range(5):
        mon.update({"l1": 1.5, "l2": 40.0 if k else 1.0, "l3": 2.0},
                   expected_visible=("l1", "l2", "l3", "l4"),
                   unexplained_map_m=np.array([[7.0 + 0.01 * k, 1.0]]))
    assert mon.moved() == ("l2",)
    assert mon.missing() == ("l4",)
    assert mon.unmapped() == ((pytest.approx(7.02), pytest.approx(1.0)),)
    assert len(mon.faults()) == 3
    mon.update({"l4": 1.0}, expected_visible=("l4",))
    assert mon.missing() == ()


@pytest.mark.parametrize(("early_exclusions", "named"), [(1, False), (2, False), (3, True)])
def test_monitor_names_moved_on_a_majority_of_the_window(early_exclusions: int,
                                                         named: bool) -> None:
    """A good reflector excluded at the first fixes (a biased map there) and consistent after
    is not 'moved' (it was, by the median of a 3-fix window, on map seed 3 of the adversarial
    missions); one excluded in a majority of the window (3 of 5) is, whatever follows."""
    mon = ReflectorMonitor(("l1", "l2"))
    for _ in range(early_exclusions):
        mon.update({"l2": 1.0}, expected_visible=("l1", "l2"), excluded=("l1",))
    for _ in range(5 - early_exclusions):
        mon.update({"l1": 2.0, "l2": 1.0}, expected_visible=("l1", "l2"))
        assert ("l1" in mon.moved()) == named


@pytest.mark.parametrize("station", [2, 6, 10])
def test_more_faults_than_the_modes_cover_leave_no_bound(station: int) -> None:
    """Three reflectors moved 0.06 m at once (inside the tracking gate, so associated, then
    left out entirely by the residual test): more faults than ``max_exclusions`` (2), so the
    kept reflectors may be the faulty group; no finite protection level, never ok, the three
    named (issue 27 item 2: the miss of the campaign's paper/survey-8/decoys case)."""
    rng = np.random.default_rng(station)
    _, x, y = STATIONS[station]
    T = np.array([x, y, 0.3])
    xy = LMAP.xy_m.copy()
    moved = (3, 5, 7)
    for j in moved:
        xy[j] += 0.06 * _unit(rng.uniform(-np.pi, np.pi))
    est = LOC.localize(synth_robot_scans(World(xy), T, rng), _prior(T))
    assert RAIM.max_exclusions == 2
    assert est.protection_level_m == np.inf and est.status != "ok"
    assert {LMAP.ids[j] for j in moved} <= set(est.excluded)
    assert any("residual test left out 3" in r for r in est.reasons), est.reasons
