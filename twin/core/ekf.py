"""EKF on the base pose ``T_map_base = (x, y, yaw)`` in the map frame.

Prediction with wheel-odometry velocities (vx, vy) and the gyro yaw rate (first-order model of
``odometry.integrate_poses``); update with matched reflectors as range/bearing per detection through
the scanner extrinsics (``trilateration.predict``/``jacobians``), each gated on its NIS, then
all accepted ones in one stacked (iterated) Kalman step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.trilateration import Observations, jacobians, predict

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EkfConfig:
    odom_sigma_frac: tuple[float, float] = (0.02, 0.02)  # vx, vy sigma / |v|
    odom_sigma_floor: tuple[float, float] = (0.002, 0.002)  # m/s
    gyro_sigma_rad_s: float = 0.002
    nis_gate_chi2: float = 13.8  # chi2(2 dof) 99.9 %


@dataclass(frozen=True)
class EkfState:
    T_map_base: FloatArray
    cov: FloatArray
    t_s: float = 0.0


def motion_model(T: FloatArray, v_xy: FloatArray, wz: float, dt: float) -> FloatArray:
    c, s = np.cos(T[2]), np.sin(T[2])
    return np.array([T[0] + (c * v_xy[0] - s * v_xy[1]) * dt,
                     T[1] + (s * v_xy[0] + c * v_xy[1]) * dt,
                     float(wrap_angle(T[2] + wz * dt))])


def motion_jacobians(T: FloatArray, v_xy: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """F = d f / d state (3x3), G = d f / d (vx, vy, wz) (3x3)."""
    c, s = np.cos(T[2]), np.sin(T[2])
    F = np.eye(3)
    F[0, 2] = (-s * v_xy[0] - c * v_xy[1]) * dt
    F[1, 2] = (c * v_xy[0] - s * v_xy[1]) * dt
    G = np.array([[c * dt, -s * dt, 0.0], [s * dt, c * dt, 0.0], [0.0, 0.0, dt]])
    return F, G


def predict_step(state: EkfState, v_xy_base: FloatArray, wz_rad_s: float, dt_s: float,
                 cfg: EkfConfig) -> EkfState:
    """``P' = F P F^T + G Q G^T`` with the first-order motion model (scalar arithmetic: this
    runs at the control rate, where numpy's per-call cost on 3-vectors would dominate)."""
    vx, vy = float(v_xy_base[0]), float(v_xy_base[1])
    T = state.T_map_base
    yaw = float(T[2])
    c, s = math.cos(yaw), math.sin(yaw)
    f02 = (-s * vx - c * vy) * dt_s  # F = I + f02 e_02 + f12 e_12
    f12 = (c * vx - s * vy) * dt_s
    sx = abs(vx) * cfg.odom_sigma_frac[0] + cfg.odom_sigma_floor[0]
    sy = abs(vy) * cfg.odom_sigma_frac[1] + cfg.odom_sigma_floor[1]
    qx, qy, qw = (sx * dt_s) ** 2, (sy * dt_s) ** 2, (cfg.gyro_sigma_rad_s * dt_s) ** 2
    (p00, p01, p02), (_, p11, p12), (_, _, p22) = state.cov.tolist()
    # F P F^T written out for F = I + f02 e_02 + f12 e_12 (P symmetric), plus G Q G^T for
    # G = diag(R(yaw) dt, dt), Q = diag(sx^2, sy^2, sw^2)
    a02, a12 = p02 + f02 * p22, p12 + f12 * p22
    n00 = p00 + 2.0 * f02 * p02 + f02 * f02 * p22 + c * c * qx + s * s * qy
    n01 = p01 + f02 * p12 + f12 * p02 + f02 * f12 * p22 + c * s * (qx - qy)
    n11 = p11 + 2.0 * f12 * p12 + f12 * f12 * p22 + s * s * qx + c * c * qy
    Pn = np.array([[n00, n01, a02], [n01, n11, a12], [a02, a12, p22 + qw]])
    yaw_n = (yaw + wz_rad_s * dt_s + math.pi) % (2.0 * math.pi) - math.pi
    Tn = np.array([T[0] + (c * vx - s * vy) * dt_s, T[1] + (s * vx + c * vy) * dt_s, yaw_n])
    return EkfState(Tn, Pn, state.t_s + dt_s)


def update_reflectors(state: EkfState, obs: Observations, cfg: EkfConfig,
                      iterations: int = 2) -> tuple[EkfState, NDArray[np.bool_], FloatArray]:
    """Joint range/bearing update of all observations; returns the state, the accepted mask
    and each observation's NIS against the prior.

    Each observation is gated on its own NIS with the predicted state (chi2, 2 dof); the
    accepted ones update the pose together in one stacked Kalman step, relinearized
    ``iterations`` times (iterated EKF: the bearing model is nonlinear at short range).
    """
    T0, P = state.T_map_base, state.cov
    n = len(obs)
    if n == 0:
        return state, np.zeros(0, dtype=bool), np.zeros(0)
    R = obs.cov_rb
    nu = obs.z - predict(T0, obs.T_base_scanner, obs.landmark_xy_m)
    nu[:, 1] = wrap_angle(nu[:, 1])
    H = jacobians(T0, obs.T_base_scanner, obs.landmark_xy_m)[0]  # (n, 2, 3)
    S = H @ P @ np.transpose(H, (0, 2, 1)) + R  # (n, 2, 2)
    nis = np.einsum("ni,ni->n", nu, np.linalg.solve(S, nu[:, :, None])[:, :, 0])
    accepted = nis <= cfg.nis_gate_chi2
    k = int(accepted.sum())
    if k == 0:
        return state, accepted, nis
    Tb, m, z = obs.T_base_scanner[accepted], obs.landmark_xy_m[accepted], obs.z[accepted]
    Rk = np.zeros((2 * k, 2 * k))
    for j, r in enumerate(R[accepted]):
        Rk[2 * j:2 * j + 2, 2 * j:2 * j + 2] = r
    T = T0.copy()
    for _ in range(max(1, iterations)):
        Hk = jacobians(T, Tb, m)[0].reshape(2 * k, 3)
        res = z - predict(T, Tb, m)
        res[:, 1] = wrap_angle(res[:, 1])
        # iterated EKF: linearize at T, innovation referred back to the prior mean T0
        innov = res.reshape(-1) + Hk @ np.asarray(wrap_angle_pose(T - T0))
        Sk = Hk @ P @ Hk.T + Rk
        K = np.linalg.solve(Sk, Hk @ P).T  # P H^T S^-1 (S and P symmetric)
        T = T0 + K @ innov
        T[2] = float(wrap_angle(T[2]))
    IKH = np.eye(3) - K @ Hk
    P_new = IKH @ P @ IKH.T + K @ Rk @ K.T  # Joseph form
    return EkfState(T, 0.5 * (P_new + P_new.T), state.t_s), accepted, nis


def wrap_angle_pose(dT: FloatArray) -> FloatArray:
    """A pose difference with its heading wrapped to [-pi, pi)."""
    out = np.array(dT, dtype=float)
    out[2] = float(wrap_angle(out[2]))
    return out


def reset(T_map_base: FloatArray, cov: FloatArray, t_s: float) -> EkfState:
    """Re-initialise after a global relocalization (kidnap recovery)."""
    return EkfState(np.asarray(T_map_base, float).copy(), np.asarray(cov, float).copy(), t_s)
