"""The online map refiner (issue 28, item 3): the SLAM back end fed as the estimator feeds it.

Core only (no MuJoCo): odometry increments as the EKF predicts them, detections as range/bearing
labelled by the association. The site is the paper's (worlds/paper_workshop.yaml), surveyed
with 1 cm sigma; the detections are drawn from the truth with the R2000's 5 mm range noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from conftest import PAPER_WORLD

from twin.core.ekf import EkfConfig, EkfState, flat_state, from_flat, predict_flat
from twin.core.geometry import compose
from twin.core.landmarks import LandmarkMap
from twin.core.mapping import build_map
from twin.core.slam.factors import between
from twin.core.slam.refiner import MapRefiner, RefineConfig
from twin.core.slam.synthetic import EXTRINSICS
from twin.core.survey import Survey, simulate_survey
from twin.core.trilateration import predict

DOC = yaml.safe_load(PAPER_WORLD.read_text())
IDS = tuple(r["id"] for r in DOC["reflectors"])
TRUTH = np.array([r["xy"] for r in DOC["reflectors"]], float)
SIDES = {r["id"]: 1 if r["side"] == "left" else -1 for r in DOC["reflectors"]
         if r["side"] != "gauge"}
EKF = EkfConfig()


def _survey_and_map(seed: int) -> tuple[Survey, LandmarkMap]:
    survey = simulate_survey(list(IDS), TRUTH, np.random.default_rng(seed), sigma_m=0.01)
    m = build_map(survey, SIDES)
    return survey, LandmarkMap(m.ids, m.optimized_xy_m, np.full(len(m.ids), 0.08), m.cov_xy,
                               m.cov_joint)


def _detections(T_map_base: np.ndarray, rng: np.random.Generator, sigma_r: float = 0.005,
                sigma_b: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """Every reflector from both scanners (the synthetic extrinsics), noisy range/bearing."""
    Tbs, z, ids = [], [], []
    for T_b_s in EXTRINSICS:
        for rid, xy in zip(IDS, TRUTH, strict=True):
            zt = predict(T_map_base, T_b_s[None], xy[None])[0]
            Tbs.append(T_b_s)
            z.append(zt + rng.normal(0.0, [sigma_r, sigma_b]))
            ids.append(rid)
    n = len(z)
    cov = np.broadcast_to(np.diag([sigma_r**2, sigma_b**2]), (n, 2, 2)).copy()
    return np.array(Tbs, float), np.array(z, float), cov, tuple(ids)


def test_odometry_since_the_last_scan_is_the_filters_motion_in_that_frame() -> None:
    """The refiner's odometry (the EKF's model from the identity) composed onto any start pose
    gives the EKF's own prediction from that pose: same model, one implementation. Rounding
    only (1e-12 m over 50 steps of ~1 mm)."""
    rng = np.random.default_rng(3)
    T0 = np.array([2.0, 3.0, 0.7])
    absolute = flat_state(EkfState(T0, np.zeros((3, 3))))
    rel = flat_state(EkfState(np.zeros(3), np.zeros((3, 3))))
    for _ in range(50):
        vx, vy, wz = rng.normal(0.0, [0.3, 0.2, 0.3])
        absolute = predict_flat(absolute, vx, vy, wz, 0.02, EKF)
        rel = predict_flat(rel, vx, vy, wz, 0.02, EKF)
    T_abs, T_rel = from_flat(absolute).T_map_base, from_flat(rel).T_map_base
    np.testing.assert_allclose(between(T0, T_abs), T_rel, atol=1e-12)
    # the covariance: the same noise rotated into the start frame (position block)
    c, s = math.cos(T0[2]), math.sin(T0[2])
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(R @ from_flat(rel).cov @ R.T, from_flat(absolute).cov,
                               rtol=1e-9, atol=1e-15)


def test_scans_at_rest_thinned_to_one_per_period() -> None:
    survey, lm = _survey_and_map(0)
    cfg = RefineConfig(rest_period_s=1.0)
    r = MapRefiner(survey, lm, EKF, cfg)
    rng = np.random.default_rng(1)
    T = np.array([3.0, 4.0, 1.57])
    assert not r.observe(*_detections(T, rng))  # not started: nothing
    r.start(T, np.diag([1e-4, 1e-4, 1e-6]), 0.0)
    used = []
    for _ in range(50):  # 50 scans 0.1 s apart standing still
        r.predict(0.0, 0.0, 0.0, 0.1)
        used.append(r.observe(*_detections(T, rng)))
    # 5 s at rest: one update per second (the first, then every 10th scan)
    assert sum(used) == 5, used
    r.predict(0.2, 0.0, 0.0, 0.1)  # moving: the next scan counts at once
    assert r.observe(*_detections(compose(T, np.array([0.02, 0.0, 0.0])), rng))
    r.predict(0.0, 0.0, 0.0, 0.1)
    assert not r.observe(*_detections(compose(T, np.array([0.02, 0.0, 0.0])), rng))


def _drive(r: MapRefiner, rng: np.random.Generator, poses: np.ndarray, dt: float = 0.1) -> None:
    """Drive through ``poses`` (exact odometry between them) observing everything."""
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        d = between(a, b)
        r.predict(d[0] / dt, d[1] / dt, d[2] / dt, dt)  # one step: first-order exact enough
        r.observe(*_detections(b, rng), tag="S1")


def test_refined_map_keeps_the_input_order_and_the_gauge() -> None:
    """Row order of the input map, gauge rows untouched with zero covariance, learned none."""
    survey, lm = _survey_and_map(2)
    r = MapRefiner(survey, lm, EKF)
    assert r.landmark_map() is lm  # before any update: the input map
    rng = np.random.default_rng(2)
    path = np.array([[2.0 + 0.05 * k, 3.0 + 0.1 * k, 1.57] for k in range(40)])
    r.start(path[0], np.diag([1e-4, 1e-4, 1e-6]), 0.0)
    _drive(r, rng, path)
    out = r.landmark_map()
    assert out.ids == lm.ids
    g = [lm.index(n) for n in survey.gauge]
    np.testing.assert_array_equal(out.xy_m[g], lm.xy_m[g])
    assert out.cov_joint is not None and out.cov_xy is not None
    rows = np.ravel([[2 * i, 2 * i + 1] for i in g])
    np.testing.assert_array_equal(out.cov_joint[rows], 0.0)
    for i in range(len(out)):  # marginals are the joint's diagonal blocks
        np.testing.assert_allclose(out.cov_xy[i], out.cov_joint[2 * i:2 * i + 2, 2 * i:2 * i + 2])
    assert not r.learned


@pytest.mark.parametrize("seed", [0, 3])
def test_driving_past_the_reflectors_refines_a_bad_survey(seed: int) -> None:
    """Surveys 0 and 3 are the bad ones of the paper world (map 20-40 mm off). Driving 4 m
    inside the plan seeing all nine reflectors at 5 mm range noise: the map error falls to a
    quarter of the survey's or less (the issue's goal), and the refined map's NEES over its
    free coordinates is not overconfident (chi2 99.9 % bound for 14 dof, 36.1)."""
    survey, lm = _survey_and_map(seed)
    rng = np.random.default_rng(100 + seed)
    path = np.array([[2.0 + 0.06 * k, 3.0 + 0.1 * k, 1.57 + 0.02 * k] for k in range(60)])
    r = MapRefiner(survey, lm, EKF)
    r.start(path[0], np.diag([1e-6, 1e-6, 1e-8]), 0.0)
    _drive(r, rng, path)
    out = r.landmark_map()
    free = [i for i, n in enumerate(IDS) if n not in survey.gauge]
    before = float(np.mean(np.linalg.norm(lm.xy_m[free] - TRUTH[free], axis=1)))
    after = float(np.mean(np.linalg.norm(out.xy_m[free] - TRUTH[free], axis=1)))
    assert after <= 0.25 * before, (before, after)
    rows = np.ravel([[2 * i, 2 * i + 1] for i in free])
    assert out.cov_joint is not None
    e = (out.xy_m[free] - TRUTH[free]).ravel()
    nees = float(e @ np.linalg.solve(out.cov_joint[np.ix_(rows, rows)], e))
    assert nees < 36.1, nees


def test_a_relocalization_jump_does_not_pull_the_map() -> None:
    """After a kidnap the filter is re-initialised far away: the refiner's odometry across the
    jump is unknown, so the jump is no evidence against the map (the map moves less than
    the 5 mm range noise over the jump)."""
    survey, lm = _survey_and_map(1)
    rng = np.random.default_rng(5)
    path = np.array([[2.0 + 0.05 * k, 3.0 + 0.1 * k, 1.57] for k in range(30)])
    r = MapRefiner(survey, lm, EKF)
    r.start(path[0], np.diag([1e-6, 1e-6, 1e-8]), 0.0)
    _drive(r, rng, path)
    before = r.landmark_map().xy_m.copy()
    far = np.array([6.0, 9.0, -1.0])
    r.predict(0.0, 0.0, 0.0, 0.1)  # the odometry saw nothing of the kidnap
    r.jump(far)
    r.observe(*_detections(far, rng))
    after = r.landmark_map().xy_m
    assert float(np.max(np.linalg.norm(after - before, axis=1))) < 0.005


def test_a_map_without_its_surveyed_reflectors_is_refused() -> None:
    survey, lm = _survey_and_map(0)
    short = LandmarkMap(lm.ids[:-1], lm.xy_m[:-1], lm.diameter_m[:-1], lm.cov_xy[:-1])
    with pytest.raises(ValueError, match="no row for surveyed"):
        MapRefiner(survey, short, EKF)


def test_the_smoother_starts_at_the_first_bounded_fix() -> None:
    """The estimator starts the refiner at a reset only from a fix the integrity checks
    bound: an infinite protection level (faults no mode covers) would have it learn the map
    from a wrong pose (issue 27's one campaign miss); NaN (RAIM off) starts it."""
    from twin.core.localizer import PoseEstimate
    from twin.robot.estimator import Estimator, EstimatorConfig, robot_map

    survey, lm = _survey_and_map(0)
    cfg = EstimatorConfig()
    est = Estimator(robot_map(lm, cfg), [], cfg)
    est.refiner = MapRefiner(survey, lm, EKF)
    cov = np.diag([1e-4, 1e-4, 1e-6])

    def fix(pl: float, status: str = "degraded") -> PoseEstimate:
        return PoseEstimate(3.0, 4.0, 0.5, cov, status, IDS[:4], 0.001, 8,  # type: ignore[arg-type]
                            protection_level_m=pl)

    est.reset_to(fix(math.inf), 0.0)
    assert not est.refiner.started
    est.reset_to(fix(0.03, "lost"), 1.0)
    assert not est.refiner.started
    est.reset_to(fix(0.03), 2.0)
    assert est.refiner.started
    est2 = Estimator(robot_map(lm, cfg), [], cfg)
    est2.refiner = MapRefiner(survey, lm, EKF)
    est2.reset_to(fix(math.nan, "ok"), 0.0)
    assert est2.refiner.started
