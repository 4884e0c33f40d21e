"""Scanner self-calibration (twin.core.calibration) on synthetic numpy data with known errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.core.calibration import (
    N_THETA,
    CalibrationConfig,
    CalibrationData,
    CalibrationResult,
    calibrate,
    predict_ranges_bearings,
    residuals,
)
from twin.core.geometry import compose, inverse
from twin.core.odometry import OdometryNoise, integrate_poses, odometry_sigma

# the paper world's reflectors, roughly (Table 2), around a 10 x 5 m plan
LANDMARKS = np.array([[0.0, 0.0], [10.2, 0.0], [6.2, 1.2], [2.1, 4.9], [10.0, 4.9],
                      [-1.0, 2.5], [11.5, 2.4], [4.9, -1.2], [5.1, 6.3]])
NOMINAL = np.array([[1.2, 0.7, np.deg2rad(45.0)], [-1.2, -0.7, np.deg2rad(-135.0)]])
SIGMA_R, SIGMA_B = 0.003, 0.001  # assumption: circle-fit centre noise of an R2000-like scanner
DT_S = 0.1
# segments of constant body twist (vx, vy, wz), 4 s each: forward/back, left/right, turns
SEGMENTS = [(0.3, 0, 0), (-0.3, 0, 0), (0, 0.3, 0), (0, -0.3, 0), (0, 0, 0.3), (0, 0, -0.3),
            (0.2, 0.1, 0.2), (-0.2, -0.1, -0.2), (0, 0, 0)]
ODOM_DT_S = 0.01  # odometry sampled at 100 Hz (the mission's control rate)


def odometry_cov(twist: np.ndarray) -> np.ndarray:
    """(K-1, 3, 3) covariance of the dead-reckoned increments over one epoch: white per-sample
    velocity noise of ``odometry.simulate_wheel_odometry`` summed over DT_S / ODOM_DT_S samples."""
    noise = OdometryNoise()
    sig = odometry_sigma(twist[:-1], noise.sigma_frac, noise.sigma_floor) * np.sqrt(
        ODOM_DT_S * DT_S)
    return np.asarray([np.diag(v) for v in sig**2])


def synthetic(injected: np.ndarray, offsets: np.ndarray, seed: int, *,
              segments: list[tuple[float, float, float]] = SEGMENTS,
              odometry_scale: tuple[float, float, float] = (0.005, -0.005, 0.01)
              ) -> tuple[CalibrationData, np.ndarray, np.ndarray]:
    """Observations of LANDMARKS by two scanners mounted at NOMINAL + ``injected`` (S, 3) with
    ``offsets`` (S, 2) = (range offset, time offset) and wheels reading ``1 + odometry_scale``
    times the true motion (the datasheet preset's scale errors); returns data, true poses, true
    mounts."""
    rng = np.random.default_rng(seed)
    twist = np.repeat(np.asarray(segments, float), int(4.0 / DT_S), axis=0)
    poses = integrate_poses([5.0, 2.4, 0.3], twist, DT_S)[:-1]
    true_mounts = NOMINAL + injected
    K = poses.shape[0]
    k_idx, s_idx, lm = [], [], []
    for k in range(K):
        for s in range(2):
            T = compose(poses[k], true_mounts[s])
            d = LANDMARKS - T[:2]
            rel = np.arctan2(d[:, 1], d[:, 0]) - T[2]
            seen = np.cos(rel) > np.cos(np.deg2rad(135.0))  # 270 degree field of view
            for j in np.flatnonzero(seen):
                k_idx.append(k)
                s_idx.append(s)
                lm.append(j)
    n = len(k_idx)
    cov = np.broadcast_to(np.diag([SIGMA_R**2, SIGMA_B**2]), (n, 2, 2)).copy()
    delta = np.array([compose(inverse(poses[k]), poses[k + 1]) for k in range(K - 1)])
    odom_cov = odometry_cov(twist)
    data = CalibrationData(("front", "rear"), NOMINAL.copy(), np.array(s_idx, np.intp),
                           np.array(k_idx, np.intp), np.zeros(n), np.zeros((n, 2)), cov,
                           LANDMARKS[lm], twist, poses, delta, odom_cov)
    z = predict_ranges_bearings(poses, true_mounts, data, offsets)
    z += rng.normal(0.0, 1.0, z.shape) * np.array([SIGMA_R, SIGMA_B])
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(odom_cov), rng.normal(0.0, 1.0, delta.shape))
    delta = delta * (1.0 + np.asarray(odometry_scale)) + noise
    poses0 = poses + rng.normal(0.0, 1.0, poses.shape) * np.array([0.03, 0.03, 0.01])
    data = dataclasses.replace(data, z=z, odom_delta=delta, poses0=poses0)
    return data, poses, true_mounts


# assumption: a bracket bolted a few cm and about a degree off, a driver's range offset of a
# couple of cm (the R2000's systematic error is +-25 mm), a stamp some 10 ms late or early
INJECTED = np.array([[0.04, -0.03, np.deg2rad(1.0)], [-0.035, 0.03, np.deg2rad(-0.8)]])
OFFSETS = np.array([[0.02, 0.03], [-0.015, -0.02]])  # range offset m, time offset s


def test_jacobian_matches_finite_differences() -> None:
    data, poses, mounts = synthetic(INJECTED, OFFSETS, seed=3,
                                    segments=SEGMENTS[:3] + [SEGMENTS[6]])
    rng = np.random.default_rng(4)
    theta = np.zeros((2, N_THETA))
    theta[:, :3] = mounts
    theta[:, 3:] = OFFSETS
    x = np.concatenate([(poses + rng.normal(0, 0.01, poses.shape)).ravel(), theta.ravel(),
                        [0.01, -0.02, 0.03]])
    cfg = CalibrationConfig()
    _, J = residuals(x, data, cfg)
    J = J.toarray()
    h = 1e-6
    cols = np.r_[rng.choice(3 * data.n_epochs, 40, replace=False), 3 * data.n_epochs
                 + np.arange(2 * N_THETA + 3)]
    for c in cols:
        xp, xm = x.copy(), x.copy()
        xp[c] += h
        xm[c] -= h
        num = (residuals(xp, data, cfg)[0] - residuals(xm, data, cfg)[0]) / (2 * h)
        # central differences: truncation O(h^2 f''') and rounding O(eps |f| / h) ~ 1e-6 of
        # whitened residuals of order 1e3 (metres over millimetre sigmas)
        np.testing.assert_allclose(J[:, c], num, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("seed", [1, 2])
def test_recovers_injected_mounts_and_offsets(seed: int) -> None:
    data, _, true_mounts = synthetic(INJECTED, OFFSETS, seed)
    res = calibrate(data)
    for i, sc in enumerate(res.scanners):
        got = np.array([*sc.mount, sc.range_offset_m, sc.time_offset_s])
        want = np.r_[true_mounts[i], OFFSETS[i]]
        err = got - want
        injected = np.r_[INJECTED[i, :2], OFFSETS[i]]
        # the acceptance: within 10 % of each injected error, 0.05 degree for yaw
        assert np.all(np.abs(err[[0, 1, 3, 4]]) <= 0.1 * np.abs(injected)), (sc.name, err)
        assert abs(np.rad2deg(err[2])) <= 0.05, (sc.name, np.rad2deg(err[2]))
        # and consistent with its own covariance (4 sigma: 5 parameters, two seeds)
        assert np.all(np.abs(err) <= 4.0 * np.sqrt(np.diag(sc.cov))), (sc.name, err)
        assert all(sc.identified)
    assert 0.8 < res.rms_whitened < 1.2  # residuals match the noise that was put in


def _worst_mount_error(res: CalibrationResult, true_mounts: np.ndarray) -> float:
    """Largest |recovered - true| / |injected| over the mounts' x and y."""
    return max(float(np.max(np.abs((np.array(sc.mount[:2]) - true_mounts[i, :2])
                                   / INJECTED[i, :2]))) for i, sc in enumerate(res.scanners))


def test_bumped_reflector_absorbed_when_the_map_is_refined() -> None:
    """One pole moved 3 cm after the survey (the map does not know): held fixed, the map pulls
    the mounts; refined within 2 cm (1.5 sigma of the move), the mounts are recovered again."""
    data, poses, true_mounts = synthetic(INJECTED, OFFSETS, seed=6)
    moved = data.landmark_xy_m.copy()
    moved[np.all(moved == LANDMARKS[2], axis=1)] += (0.03, 0.0)
    shift = (predict_ranges_bearings(poses, true_mounts,
                                     dataclasses.replace(data, landmark_xy_m=moved), OFFSETS)
             - predict_ranges_bearings(poses, true_mounts, data, OFFSETS))
    data = dataclasses.replace(data, z=data.z + shift)  # seen where it stands, mapped where not
    index = np.array([int(np.flatnonzero(np.all(LANDMARKS == xy, axis=1))[0])
                      for xy in data.landmark_xy_m])
    cfg = CalibrationConfig(outlier_chi2=np.inf)  # no rejection: the map refinement alone
    fixed = calibrate(data, cfg)
    refined = calibrate(dataclasses.replace(data, landmark_index=index,
                                            landmark_count=len(LANDMARKS)), cfg)
    assert _worst_mount_error(refined, true_mounts) <= 0.1  # the 10 %
    assert _worst_mount_error(refined, true_mounts) < _worst_mount_error(fixed, true_mounts)


def test_time_offset_not_identified_without_motion() -> None:
    data, _, _ = synthetic(INJECTED, np.array([[0.02, 0.0], [-0.015, 0.0]]), seed=5,
                           segments=[(0.0, 0.0, 0.0)] * 3)
    res = calibrate(data)
    for sc in res.scanners:
        assert not sc.identified[4]  # the time offset stays at its prior
        assert not sc.identified[2]  # nor the yaw: no translation relates scanners to the base
