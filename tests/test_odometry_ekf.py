"""Odometry/gyro emulation and the EKF: Jacobians, NEES consistency, kidnap recovery."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import EXTRINSICS, fd_pose_jacobian, paper_map, paper_world, synth_robot_scans

from twin.core.ekf import (
    EkfConfig,
    EkfState,
    motion_jacobians,
    motion_model,
    predict_step,
    reset,
    update_reflectors,
)
from twin.core.geometry import compose, wrap_angle
from twin.core.localizer import Localizer, LocalizerConfig
from twin.core.odometry import (
    GyroNoise,
    OdometryNoise,
    integrate_poses,
    simulate_gyro,
    simulate_wheel_odometry,
)
from twin.core.trilateration import Observations, predict

LMAP = paper_map()
SIG_R, SIG_B = 0.003, 0.0005


def test_wheel_odometry_noise_slip_and_drift() -> None:
    rng = np.random.default_rng(0)
    v = np.tile([0.5, -0.2, 0.1], (20000, 1))
    noise = OdometryNoise(sigma_frac=(0.02, 0.02, 0.03), sigma_floor=(0.001, 0.001, 0.001))
    m = simulate_wheel_odometry(v, noise, rng)
    np.testing.assert_allclose(m.mean(axis=0), v[0], atol=5e-4)
    np.testing.assert_allclose(m.std(axis=0), [0.011, 0.005, 0.004], rtol=0.05)
    slip = OdometryNoise(scale_error=(-0.05, 0.0, 0.02), drift=(0.0, 0.01, 0.0))
    m = simulate_wheel_odometry(v, slip, rng)
    np.testing.assert_allclose(m.mean(axis=0), [0.475, -0.19, 0.102], atol=5e-4)
    a = simulate_wheel_odometry(v[:10], noise, np.random.default_rng(3))
    b = simulate_wheel_odometry(v[:10], noise, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


def test_wheel_slip_is_one_model_per_tick_and_per_batch() -> None:
    """The batch odometry (calibration) and the per-tick sensor (mission) read the same slip:
    noise off, the same accelerating velocities give the same readings."""
    from twin.mission.sensors import OdometrySensor

    dt = 0.02
    t = np.arange(200) * dt
    v = np.stack([0.4 * np.sin(2.0 * t), 0.1 * t, 0.05 * np.cos(t)], axis=1)
    noise = OdometryNoise(sigma_frac=(0.0, 0.0, 0.0), sigma_floor=(0.0, 0.0, 0.0),
                          scale_error=(0.01, -0.02, 0.0), slip_per_m_s2=0.05)
    batch = simulate_wheel_odometry(v, noise, np.random.default_rng(0), dt)
    sensor = OdometrySensor(noise, GyroNoise(), np.random.default_rng(1),
                            np.random.default_rng(2))
    tick = np.array([sensor.measure(row, dt)[0] for row in v])
    # same arithmetic in the same order: equal to the last bit (a missing slip term moves the
    # readings by slip * |a| * v, 1e-4 m/s here)
    np.testing.assert_array_equal(batch[:, :2], tick)
    assert np.abs(batch[1:, 0] - 1.01 * v[1:, 0]).max() > 1e-5  # the slip acts


def test_gyro_bias_random_walk_grows_with_time() -> None:
    noise = GyroNoise(sigma_rad_s=0.002, bias_rw_rad_s_per_sqrt_s=1e-3, bias0_rad_s=0.01)
    biases = np.array([simulate_gyro(np.zeros(1001), 0.01, noise, np.random.default_rng(s))[1]
                       for s in range(400)])
    np.testing.assert_allclose(biases[:, 0], 0.01)
    np.testing.assert_allclose(biases[:, -1].std(), 1e-3 * np.sqrt(10.0), rtol=0.15)
    w, b = simulate_gyro(np.full(5000, 0.3), 0.01, GyroNoise(bias_rw_rad_s_per_sqrt_s=0.0),
                         np.random.default_rng(1))
    np.testing.assert_allclose((w - 0.3).std(), 0.002, rtol=0.05)


@pytest.mark.parametrize("T", [[1.0, 2.0, 0.3], [-4.0, 1.0, 3.1]])
def test_motion_jacobians_match_finite_differences(T: list[float]) -> None:
    T0, v, w, dt, eps = np.array(T), np.array([0.4, -0.1]), 0.2, 0.1, 1e-6
    F, G = motion_jacobians(T0, v, dt)
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        num = (motion_model(T0 + d, v, w, dt) - motion_model(T0 - d, v, w, dt)) / (2 * eps)
        np.testing.assert_allclose(F[:, k], num, atol=1e-8)
        u = np.array([v[0], v[1], w])
        up, um = u + d, u - d
        num = motion_model(T0, up[:2], up[2], dt) - motion_model(T0, um[:2], um[2], dt)
        num /= 2 * eps
        np.testing.assert_allclose(G[:, k], num, atol=1e-8)
    np.testing.assert_allclose(integrate_poses(T0, [[v[0], v[1], w]], dt)[1],
                               motion_model(T0, v, w, dt), atol=1e-12)


def _observe(T: np.ndarray, rng: np.random.Generator) -> Observations:
    rows = [(e, i) for e in EXTRINSICS for i in range(len(LMAP))]
    Tbs = np.array([e.T_base_scanner for e, _ in rows])
    idx = np.array([i for _, i in rows])
    z = predict(T, Tbs, LMAP.xy_m[idx])
    keep = z[:, 0] < 12.0
    z = z + rng.normal(0, [SIG_R, SIG_B], z.shape)
    cov = np.tile(np.diag([SIG_R**2, SIG_B**2]), (len(rows), 1, 1))
    o = Observations(Tbs, LMAP.xy_m[idx], z, cov, idx, tuple(e.name for e, _ in rows))
    return o.subset(keep)


def _trajectory(n: int, dt: float) -> np.ndarray:
    t = np.arange(n) * dt
    return np.stack([0.3 + 0.1 * np.sin(0.2 * t), 0.05 * np.cos(0.3 * t),
                     0.15 * np.sin(0.1 * t)], axis=1)


def _run(seed: int, cfg: EkfConfig, n: int = 300, dt: float = 0.1, update_every: int = 10,
         kidnap_at: int | None = None) -> tuple[list[float], list[float], list[int]]:
    rng = np.random.default_rng(seed)
    v_true = _trajectory(n, dt)
    T_true = integrate_poses([2.5, 3.5, 0.6], v_true, dt)
    odo = simulate_wheel_odometry(v_true, OdometryNoise(
        sigma_frac=(*cfg.odom_sigma_frac, 0.0), sigma_floor=(*cfg.odom_sigma_floor, 0.0)), rng)
    gyro, _ = simulate_gyro(v_true[:, 2], dt, GyroNoise(cfg.gyro_sigma_rad_s, 0.0), rng)
    P0 = np.diag([0.02**2, 0.02**2, 0.01**2])
    st = EkfState(T_true[0] + rng.multivariate_normal(np.zeros(3), P0), P0)
    nees, err, accepted = [], [], []
    for k in range(n):
        st = predict_step(st, odo[k, :2], float(gyro[k]), dt, cfg)
        if kidnap_at is not None and k + 1 == kidnap_at:  # carried away; odometry does not see it
            D = np.array([1.0, -1.0, 0.5])
            T_true[k + 1:] = [compose(D, T) for T in T_true[k + 1:]]
        if (k + 1) % update_every == 0:
            st, acc, _ = update_reflectors(st, _observe(T_true[k + 1], rng), cfg)
            accepted.append(int(acc.sum()))
            if kidnap_at is not None and acc.sum() == 0:  # every reflector gated out: relocalize
                scans = synth_robot_scans(paper_world(LMAP), T_true[k + 1], rng)
                est = Localizer(LMAP, EXTRINSICS, LocalizerConfig()).localize(scans)
                if est.status == "ok":
                    st = reset(est.pose, est.cov, st.t_s)
        e = st.T_map_base - T_true[k + 1]
        e[2] = float(wrap_angle(e[2]))
        nees.append(float(e @ np.linalg.solve(st.cov, e)))
        err.append(float(np.hypot(e[0], e[1])))
    return nees, err, accepted


def test_ekf_nees_is_consistent() -> None:
    cfg = EkfConfig()
    nees = np.concatenate([_run(s, cfg)[0] for s in range(12)])
    assert 2.4 < nees.mean() < 3.6  # chi2(3) mean 3; measured ~3


def test_ekf_update_jacobian_and_gating() -> None:
    cfg = EkfConfig()
    T = np.array([3.0, 5.0, 0.4])
    rng = np.random.default_rng(0)
    o = _observe(T, rng)
    bad = Observations(o.T_base_scanner, o.landmark_xy_m, o.z + [0.5, 0.0], o.cov_rb,
                       o.landmark_index, o.scanner)
    st = EkfState(T.copy(), np.diag([0.01**2, 0.01**2, 0.005**2]))
    _, acc, nis = update_reflectors(st, bad, cfg)
    assert not acc.any() and np.all(nis > cfg.nis_gate_chi2)
    # the gate's NIS uses H = d h / d pose: against central differences of the model
    H_fd = fd_pose_jacobian(T, bad.T_base_scanner, bad.landmark_xy_m)
    nu = bad.z - predict(T, bad.T_base_scanner, bad.landmark_xy_m)
    nu[:, 1] = wrap_angle(nu[:, 1])
    S = H_fd @ st.cov @ H_fd.transpose(0, 2, 1) + bad.cov_rb
    nis_fd = np.einsum("na,nab,nb->n", nu, np.linalg.inv(S), nu)
    np.testing.assert_allclose(nis, nis_fd, rtol=1e-6)
    st2, acc, _ = update_reflectors(st, o, cfg)
    assert acc.all()
    np.testing.assert_allclose(st2.T_map_base[:2], T[:2], atol=0.005)
    assert np.trace(st2.cov) < np.trace(st.cov)


def test_ekf_recovers_after_kidnap_with_global_relocalization() -> None:
    nees, err, accepted = _run(5, EkfConfig(), n=200, kidnap_at=100)
    assert max(err[:99]) < 0.03
    assert 0 in accepted[9:12]  # the kidnap is noticed: all updates gated out
    assert max(err[120:]) < 0.03 and min(accepted[12:]) > 3


@pytest.mark.parametrize("yaw", [0.3, -2.9, 3.1])
def test_predict_step_equals_the_matrix_form(yaw: float) -> None:
    """The scalar predict step is P' = F P F^T + G Q G^T with the model's own Jacobians."""
    from twin.core.ekf import EkfConfig, EkfState, predict_step

    cfg = EkfConfig()
    rng = np.random.default_rng(5)
    A = rng.normal(size=(3, 3))
    P = A @ A.T * 1e-4
    T = np.array([1.0, 2.0, yaw])
    v, w, dt = np.array([0.4, -0.2]), 0.3, 0.02
    out = predict_step(EkfState(T, P), v, w, dt, cfg)
    F, G = motion_jacobians(T, v, dt)
    sig = np.abs(v) * np.array(cfg.odom_sigma_frac) + np.array(cfg.odom_sigma_floor)
    Q = np.diag([sig[0] ** 2, sig[1] ** 2, cfg.gyro_sigma_rad_s**2])
    np.testing.assert_allclose(out.cov, F @ P @ F.T + G @ Q @ G.T, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(out.T_map_base, motion_model(T, v, w, dt), atol=1e-12)


def _kalman_form_iekf(st: EkfState, obs: Observations, iterations: int) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """Reference: the textbook iterated EKF (Kalman gain, Joseph-form covariance)."""
    from twin.core.trilateration import jacobians, predict

    T0, P = st.T_map_base, st.cov
    k = len(obs)
    Rk = np.zeros((2 * k, 2 * k))
    for j, r in enumerate(obs.cov_rb):
        Rk[2 * j:2 * j + 2, 2 * j:2 * j + 2] = r
    T = T0.copy()
    for _ in range(iterations):
        Hk = jacobians(T, obs.T_base_scanner, obs.landmark_xy_m)[0].reshape(2 * k, 3)
        res = obs.z - predict(T, obs.T_base_scanner, obs.landmark_xy_m)
        res[:, 1] = wrap_angle(res[:, 1])
        dT = T - T0
        dT[2] = float(wrap_angle(dT[2]))
        innov = res.reshape(-1) + Hk @ dT
        K = P @ Hk.T @ np.linalg.inv(Hk @ P @ Hk.T + Rk)
        T = T0 + K @ innov
    IKH = np.eye(3) - K @ Hk
    return T, IKH @ P @ IKH.T + K @ Rk @ K.T


@pytest.mark.parametrize("seed", range(6))
def test_information_form_update_equals_kalman_form(seed: int) -> None:
    """The information-form iterated update gives the Kalman-form IEKF's mean and covariance
    (5 iterations each, so both have converged; 1e-9 m / relative 1e-6 on the covariance)."""
    rng = np.random.default_rng(seed)
    T = np.array([3.0, 5.0, 0.4]) + rng.normal(0.0, [0.5, 0.5, 0.3])
    P = np.diag([0.03, 0.02, 0.01]) ** 2
    st = EkfState(T + rng.multivariate_normal(np.zeros(3), P), P)
    o = _observe(T, rng)
    got, acc, _ = update_reflectors(st, o, EkfConfig(), iterations=5, tol=0.0)
    assert acc.all()
    T_ref, P_ref = _kalman_form_iekf(st, o, 5)
    np.testing.assert_allclose(got.T_map_base, T_ref, atol=1e-9)
    np.testing.assert_allclose(got.cov, P_ref, rtol=1e-6, atol=1e-14)
