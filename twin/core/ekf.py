"""EKF on the base pose ``T_map_base = (x, y, yaw)`` in the map frame.

Prediction with wheel-odometry velocities (vx, vy) and the gyro yaw rate (first-order model of
``odometry.integrate_poses``); update with matched reflectors as range/bearing per detection through
the scanner extrinsics (``trilateration.predict``/``jacobians``), each gated on its NIS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.odometry import odometry_sigma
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
    v = np.asarray(v_xy_base, float)
    F, G = motion_jacobians(state.T_map_base, v, dt_s)
    sig = odometry_sigma(v, cfg.odom_sigma_frac, cfg.odom_sigma_floor)
    Qv = np.diag([sig[0] ** 2, sig[1] ** 2, cfg.gyro_sigma_rad_s**2])
    P = F @ state.cov @ F.T + G @ Qv @ G.T
    return EkfState(motion_model(state.T_map_base, v, wz_rad_s, dt_s), 0.5 * (P + P.T),
                    state.t_s + dt_s)


def update_reflectors(state: EkfState, obs: Observations,
                      cfg: EkfConfig) -> tuple[EkfState, NDArray[np.bool_], FloatArray]:
    """Sequential range/bearing updates; returns the state, the accepted mask and each NIS."""
    T, P = state.T_map_base.copy(), state.cov.copy()
    n = len(obs)
    accepted = np.zeros(n, dtype=bool)
    nis = np.full(n, np.nan)
    for i in range(n):
        Tb, m = obs.T_base_scanner[i:i + 1], obs.landmark_xy_m[i:i + 1]
        nu = obs.z[i] - predict(T, Tb, m)[0]
        nu[1] = float(wrap_angle(nu[1]))
        H = jacobians(T, Tb, m)[0][0]
        S = H @ P @ H.T + obs.cov_rb[i]
        nis[i] = float(nu @ np.linalg.solve(S, nu))
        if nis[i] > cfg.nis_gate_chi2:
            continue
        K = P @ H.T @ np.linalg.inv(S)
        T = T + K @ nu
        T[2] = float(wrap_angle(T[2]))
        IKH = np.eye(3) - K @ H
        P = IKH @ P @ IKH.T + K @ obs.cov_rb[i] @ K.T  # Joseph form
        accepted[i] = True
    return EkfState(T, 0.5 * (P + P.T), state.t_s), accepted, nis


def reset(T_map_base: FloatArray, cov: FloatArray, t_s: float) -> EkfState:
    """Re-initialise after a global relocalization (kidnap recovery)."""
    return EkfState(np.asarray(T_map_base, float).copy(), np.asarray(cov, float).copy(), t_s)
