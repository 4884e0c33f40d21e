"""The localization stack on simulated R2000 scans of the paper world (MuJoCo ray casts).

Global relocalization (no prior) against the true map at all 15 stations, several headings and
seeds; bounds from the Cramer-Rao lower bound of the scanner noise model (per-detection effective
noise of all beams of a cluster, ``twin.core.crlb``). Robustness: spurious retro-reflective
targets, a moved reflector, printed walls hiding reflectors; tracking after a small motion.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.core.crlb import crlb
from twin.core.geometry import wrap_angle
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, PoseEstimate
from twin.world.localization import localizer_config
from twin.world.schema import World, WorldObject

HEADINGS_DEG = (0.0, 37.0, 180.0)
SEEDS = (1, 2)
N_SIGMA = 5.0  # position error bound: N_SIGMA * sqrt(trace of the CRLB position block)
YAW_TOL_RAD = float(np.deg2rad(0.2))
WRONG_M = 0.10  # an "ok" pose further off than this is confidently wrong


def true_map(world: World) -> LandmarkMap:
    return LandmarkMap(tuple(r.id for r in world.reflectors),
                       np.array([r.xy for r in world.reflectors], float),
                       np.array([r.diameter_m for r in world.reflectors], float))


def make_localizer(world: World, extrinsics: list, lmap: LandmarkMap) -> Localizer:
    return Localizer(lmap, extrinsics, localizer_config(world, lmap))


def station_pose(world: World, sid: str, dyaw_deg: float) -> np.ndarray:
    st = world.station(sid)
    return np.array([st.xy[0], st.xy[1], float(wrap_angle(st.yaw_rad + np.deg2rad(dyaw_deg)))])


def errors(est: PoseEstimate, T: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(est.x - T[0], est.y - T[1])), abs(float(wrap_angle(est.yaw - T[2])))


def scan_at(sim, T: np.ndarray, seed: int) -> list:
    sim.set_base_pose(T)
    return sim.scan(np.random.default_rng(seed))


STATION_IDS = [f"S{i}" for i in range(1, 16)]


@pytest.fixture(scope="module")
def loc(paper_world, paper_sim) -> Localizer:
    return make_localizer(paper_world, paper_sim.extrinsics(), true_map(paper_world))


@pytest.mark.parametrize("sid", STATION_IDS)
def test_global_at_stations_within_crlb(paper_world, paper_sim, loc, sid: str) -> None:
    """Measured on this world: error / sqrt(trace CRLB_xy) at most ~2 over 90 cases."""
    for dyaw in HEADINGS_DEG:
        T = station_pose(paper_world, sid, dyaw)
        for seed in SEEDS:
            scans = scan_at(paper_sim, T, seed)
            est = loc.localize(scans)
            assert est.status == "ok" and est.method == "global", (sid, dyaw, seed, est.reasons)
            obs = loc.observations(scans, T)
            bound = crlb(T, obs.T_base_scanner, obs.landmark_xy_m, np.sqrt(obs.cov_rb[:, 0, 0]),
                         np.sqrt(obs.cov_rb[:, 1, 1]))
            tol_m = N_SIGMA * float(np.sqrt(np.trace(bound[:2, :2])))
            assert 0.0 < tol_m < 0.01  # a few mm: the bound itself is meaningful
            np.testing.assert_allclose([est.x, est.y], T[:2], rtol=0, atol=tol_m)
            assert errors(est, T)[1] < YAW_TOL_RAD
            visible = {loc.landmarks.ids[m] for m in obs.landmark_index.tolist()}
            # all visible reflectors are used; the outlier test (NIS > 13.8, chi2 99.9 %) may
            # drop one honest observation in a thousand (measured: l7 at S2, NIS 14.3)
            assert set(est.used) <= visible and len(est.used) >= len(visible) - 1 >= 7


def test_tracking_after_small_motion(paper_world, paper_sim, loc) -> None:
    for k, sid in enumerate(STATION_IDS):
        T0 = station_pose(paper_world, sid, 0.0)
        T1 = T0 + np.array([0.04, -0.03, np.deg2rad(1.5)])  # one small step of the base
        prior = (T0, np.diag([0.1**2, 0.1**2, np.deg2rad(2.0) ** 2]))  # last pose as prior
        scans = scan_at(paper_sim, T1, 100 + k)
        est = loc.localize(scans, prior=prior)
        assert est.status == "ok" and est.method == "tracking", sid
        obs = loc.observations(scans, T1)
        bound = crlb(T1, obs.T_base_scanner, obs.landmark_xy_m, np.sqrt(obs.cov_rb[:, 0, 0]),
                     np.sqrt(obs.cov_rb[:, 1, 1]))
        np.testing.assert_allclose([est.x, est.y], T1[:2], rtol=0,
                                   atol=N_SIGMA * float(np.sqrt(np.trace(bound[:2, :2]))))
        assert errors(est, T1)[1] < YAW_TOL_RAD


SPURIOUS_XY = ((-2.2, 9.6), (8.2, 4.1), (7.6, 13.2), (1.2, 0.9), (-2.8, 0.5))


@pytest.fixture(scope="module")
def spurious_sim(paper_world):
    from twin.sim.simulation import Simulation

    objs = [WorldObject(f"fake{i}", "cylinder", (x, y, 0.6), (0.04, 0.6), 0.0, 1.0)
            for i, (x, y) in enumerate(SPURIOUS_XY)]
    objs.append(WorldObject("shiny_panel", "box", (8.0, 8.0, 0.6), (0.02, 0.6, 0.6), 0.0, 1.0))
    world = dataclasses.replace(paper_world, objects=tuple(objs))
    sim = Simulation(world)
    yield sim
    sim.close()


def test_spurious_targets_never_confidently_wrong(paper_world, spurious_sim, loc) -> None:
    n_ok = 0
    for k, sid in enumerate(STATION_IDS):
        for dyaw in (0.0, 180.0):
            T = station_pose(paper_world, sid, dyaw)
            scans = scan_at(spurious_sim, T, 200 + k)
            est = loc.localize(scans)
            assert est.n_detections > 14  # the fake cylinders are detected as reflectors
            dp, dyaw_err = errors(est, T)
            assert not (est.status == "ok" and dp > WRONG_M), (sid, dyaw, dp)
            if est.status == "ok":
                n_ok += 1
                assert dp < 0.03 and dyaw_err < YAW_TOL_RAD, (sid, dyaw)
    assert n_ok >= 25  # of 30: the spurious targets are outvoted, not merely refused


@pytest.fixture(scope="module")
def moved_sim(paper_world):
    from twin.sim.simulation import Simulation

    refl = list(paper_world.reflectors)
    i = [r.id for r in refl].index("l5")
    x, y = refl[i].xy
    refl[i] = dataclasses.replace(refl[i], xy=(x + 0.3, y + 0.4))  # 0.5 m, not in the map
    sim = Simulation(dataclasses.replace(paper_world, reflectors=tuple(refl)))
    yield sim
    sim.close()


def test_moved_reflector_never_confidently_wrong(paper_world, moved_sim, loc) -> None:
    n_ok = 0
    for k, sid in enumerate(STATION_IDS):
        T = station_pose(paper_world, sid, 0.0)
        for prior in (None, (T + [0.03, -0.02, 0.005], np.diag([0.05**2, 0.05**2, 0.02**2]))):
            est = loc.localize(scan_at(moved_sim, T, 300 + k), prior=prior)
            dp, dyaw_err = errors(est, T)
            assert not (est.status == "ok" and dp > WRONG_M), (sid, dp)
            if est.status == "ok":
                n_ok += 1
                assert dp < 0.03 and dyaw_err < YAW_TOL_RAD, sid
                assert "l5" not in est.used, sid
    assert n_ok >= 20  # of 30: the moved reflector is dropped, the other 8 carry the pose


@pytest.fixture(scope="module")
def walled_sim(paper_world):
    from twin.sim.simulation import Simulation

    sim = Simulation(paper_world)
    sim.walls.set_all(None)  # every unit printed to full height
    yield sim
    sim.close()


def test_printed_walls_hide_reflectors_never_ok(paper_world, walled_sim, loc) -> None:
    few = []
    for k, sid in enumerate(STATION_IDS):
        for dyaw in HEADINGS_DEG:
            T = station_pose(paper_world, sid, dyaw)
            scans = scan_at(walled_sim, T, 400 + k)
            visible = len(set(loc.observations(scans, T).landmark_index.tolist()))
            est = loc.localize(scans)
            if visible < 3:
                few.append((sid, dyaw))
                assert est.status != "ok", (sid, dyaw)
            elif est.status == "ok":
                assert errors(est, T)[0] < 0.03, (sid, dyaw)
    # the case must occur: S15 at its station heading sees only 2 reflectors (measured)
    assert ("S15", 0.0) in set(few)
