"""Core: the consider covariance keeps the NEES honest under scanner biases; de-skew inverts
a constant-twist motion exactly (no mujoco)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.core.bias import BiasModel, bias_jacobian, consider_cov
from twin.core.deskew import deskew
from twin.core.scan import Scan
from twin.core.trilateration import Observations, predict, refine_pose

EXT = np.array([[1.2, 0.7, math.radians(45.0)], [-1.2, -0.7, math.radians(-135.0)]])
LANDMARKS = np.array([[0.0, 0.0], [2.7, 0.0], [6.2, 1.1], [6.6, 8.0], [4.3, 14.0],
                      [0.4, 12.2], [-0.9, 6.8], [-1.2, 2.8]])
BIAS = BiasModel(range_offset_sigma_m=0.01, range_scale_sigma=3e-4, mount_xy_sigma_m=0.01,
                 mount_yaw_sigma_rad=math.radians(0.3), common_range_sigma_m=0.005)


def observations(T: np.ndarray) -> Observations:
    n = len(LANDMARKS)
    Tbs = np.repeat(EXT, n, axis=0)
    L = np.tile(LANDMARKS, (2, 1))
    z = predict(T, Tbs, L)
    cov = np.broadcast_to(np.diag([0.005**2, 2e-4**2]), (2 * n, 2, 2)).copy()
    return Observations(Tbs, L, z, cov, np.tile(np.arange(n), 2),
                        ("scanner_front_left",) * n + ("scanner_rear_right",) * n)


@pytest.mark.parametrize("use_bias", [True, False])
def test_consider_covariance_gives_chi2_nees(use_bias: bool) -> None:
    """Biases drawn from the model's sigmas, noise from cov_rb: with the consider term the mean
    NEES of (x, y, yaw) is 3 (chi2, 3 dof; 400 trials: sigma of the mean 0.12, tolerance 4
    sigma); without it, it is several times larger (the biases dominate the noise here)."""
    rng = np.random.default_rng(5)
    T = np.array([3.4, 5.0, 1.57])
    obs = observations(T)
    G, names = bias_jacobian(obs, T)
    sig = np.array([BIAS.common_range_sigma_m] + [BIAS.range_offset_sigma_m,
                   BIAS.range_scale_sigma, BIAS.mount_xy_sigma_m, BIAS.mount_xy_sigma_m,
                   BIAS.mount_yaw_sigma_rad] * len(names))
    nees = []
    for _ in range(400):
        b = rng.normal(0.0, sig)
        noise = rng.normal(0.0, [0.005, 2e-4], obs.z.shape)
        o = Observations(obs.T_base_scanner, obs.landmark_xy_m,
                         obs.z + (G @ b).reshape(-1, 2) + noise, obs.cov_rb,
                         obs.landmark_index, obs.scanner)
        res = refine_pose(o, T, iterations=10, tol=1e-9)
        P = consider_cov(o, res.T_map_base, res.cov, None, BIAS if use_bias else BiasModel())
        nees.append(_nees(res.T_map_base - T, P))
    _assert_mean_nees(nees, use_bias)


def _nees(e: np.ndarray, P: np.ndarray) -> float:
    e[2] = math.remainder(e[2], 2 * math.pi)
    return float(e @ np.linalg.solve(P, e))


def _assert_mean_nees(nees: list[float], considered: bool) -> None:
    """chi2(3) mean 3 with the considered covariance (400 trials: sigma of the mean 0.12,
    tolerance 4 sigma); several times that without it."""
    m = float(np.mean(nees))
    if considered:
        assert m == pytest.approx(3.0, abs=0.5)
    else:
        assert m > 6.0


def test_deskew_inverts_constant_twist_motion() -> None:
    """Synthesize a scan of points fixed in the stamp's scanner frame as a moving scanner sees
    them (beam i at tau_i), de-skew with the same twist: the points come back exactly."""
    n = 720
    rate = 50.0
    tau = (np.arange(n) - (n - 1)) / (n * rate)
    Tbs = (1.2, 0.7, math.radians(45.0))
    twist = (0.8, -0.3, 0.4)  # base frame, m/s and rad/s
    angles = np.arange(n) * 2 * np.pi / n
    pts0 = 5.0 * np.stack([np.cos(angles), np.sin(angles)], 1)  # stamp scanner frame
    # base pose at tau (exact SE(2) exponential of the twist), scanner pose at tau
    ranges, meas = np.empty(n), np.empty(n)
    for i, t in enumerate(tau):
        th = twist[2] * t
        if abs(th) < 1e-12:
            tx, ty = twist[0] * t, twist[1] * t
        else:
            tx = (math.sin(th) * twist[0] - (1 - math.cos(th)) * twist[1]) / twist[2]
            ty = ((1 - math.cos(th)) * twist[0] + math.sin(th) * twist[1]) / twist[2]
        # point in base-at-stamp frame, then into the base-at-tau frame, then scanner-at-tau
        c, s = math.cos(Tbs[2]), math.sin(Tbs[2])
        pb = np.array([Tbs[0] + c * pts0[i, 0] - s * pts0[i, 1],
                       Tbs[1] + s * pts0[i, 0] + c * pts0[i, 1]])
        ct, st = math.cos(th), math.sin(th)
        d = pb - [tx, ty]
        pbt = np.array([ct * d[0] + st * d[1], -st * d[0] + ct * d[1]])
        q = pbt - Tbs[:2]
        ps = np.array([c * q[0] + s * q[1], -s * q[0] + c * q[1]])
        ranges[i], meas[i] = np.hypot(*ps), math.atan2(ps[1], ps[0])
    scan = Scan("s", 0.0, meas, ranges, np.full(n, 3000.0), np.ones(n, bool), np.zeros(n, bool),
                np.full(3, np.nan), beam_time_s=tau)
    out = deskew(scan, twist, Tbs)
    back = out.ranges_m[:, None] * np.stack([np.cos(out.angles_rad), np.sin(out.angles_rad)], 1)
    np.testing.assert_allclose(back, pts0, atol=1e-9)
    assert out.beam_time_s is None
    # a mask corrects just those beams, exactly as the whole-scan de-skew, and keeps the rest
    mask = np.zeros(n, bool)
    mask[100:140] = True
    part = deskew(scan, twist, Tbs, beams=mask)
    # (equal up to rounding: numpy's SIMD loops may round a short array's tail otherwise)
    np.testing.assert_allclose(part.ranges_m[mask], out.ranges_m[mask], rtol=0, atol=1e-12)
    np.testing.assert_allclose(part.angles_rad[mask], out.angles_rad[mask], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(part.ranges_m[~mask], scan.ranges_m[~mask])
    np.testing.assert_array_equal(part.angles_rad[~mask], scan.angles_rad[~mask])
    # without motion the scan is returned as it is
    assert deskew(scan, (0.0, 0.0, 0.0), Tbs) is scan


@pytest.mark.parametrize("use_full", [True, False])
def test_map_cross_covariance_is_considered(use_full: bool) -> None:
    """A map whose reflectors move together (a common shift and turn about the first, as a
    short gauge baseline gives) drawn from its joint covariance, the localizer weighting with
    each reflector's own block only: with the cross terms considered the mean NEES is 3
    (chi2, 3 dof; 400 trials: sigma of the mean 0.12, tolerance 4 sigma); with the marginal
    blocks alone it is several times larger (the common mode does not average over reflectors)."""
    rng = np.random.default_rng(7)
    T = np.array([3.4, 5.0, 1.57])
    obs = observations(T)
    k = len(LANDMARKS)
    # joint covariance: 2 mm independent + a common 10 mm shift + a 0.2 deg turn about l0
    A = np.zeros((2 * k, 3))
    A[0::2, 0] = A[1::2, 1] = 1.0
    A[0::2, 2], A[1::2, 2] = -LANDMARKS[:, 1], LANDMARKS[:, 0]
    full = 0.002**2 * np.eye(2 * k) + A @ np.diag([0.01**2, 0.01**2, math.radians(0.2)**2]) @ A.T
    blocks = np.array([full[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(k)])
    chol = np.linalg.cholesky(full)
    nees = []
    for _ in range(400):
        dm = (chol @ rng.standard_normal(2 * k)).reshape(k, 2)  # map error: map = truth + dm
        noise = rng.normal(0.0, [0.005, 2e-4], obs.z.shape)
        o = Observations(obs.T_base_scanner, obs.landmark_xy_m + dm[obs.landmark_index],
                         obs.z + noise, obs.cov_rb, obs.landmark_index, obs.scanner)
        res = refine_pose(o, T, map_cov=blocks, iterations=10, tol=1e-9)
        P = consider_cov(o, res.T_map_base, res.cov, blocks, BiasModel(),
                         full if use_full else None)
        nees.append(_nees(res.T_map_base - T, P))
    _assert_mean_nees(nees, use_full)
