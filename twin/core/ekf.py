"""EKF on the base pose ``T_map_base = (x, y, yaw)`` in the map frame.

Prediction with wheel-odometry velocities (vx, vy) and the gyro yaw rate (first-order model of
``odometry.integrate_poses``); update with matched reflectors as range/bearing per detection through
the scanner extrinsics (the model of ``trilateration``), each gated on its NIS, then all
accepted ones in one iterated Kalman step (information form).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.integrity import CHI2_GATE_2DOF
from twin.core.trilateration import Observations, refine_pose, residuals_and_jacobian

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EkfConfig:
    odom_sigma_frac: tuple[float, float] = (0.02, 0.02)  # vx, vy sigma / |v|
    odom_sigma_floor: tuple[float, float] = (0.002, 0.002)  # m/s
    gyro_sigma_rad_s: float = 0.002
    nis_gate_chi2: float = CHI2_GATE_2DOF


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


#: The filter in plain floats, for the control-rate path: (x, y, yaw, p00, p01, p02, p11, p12,
#: p22, t_s), the covariance by its upper triangle (it is symmetric).
FlatState = tuple[float, float, float, float, float, float, float, float, float, float]


def flat_state(state: EkfState) -> FlatState:
    """``state`` as floats (the lower triangle of the covariance is not read)."""
    (x, y, yaw), ((p00, p01, p02), (_, p11, p12), (_, _, p22)) = (state.T_map_base.tolist(),
                                                                  state.cov.tolist())
    return x, y, yaw, p00, p01, p02, p11, p12, p22, state.t_s


def from_flat(f: FlatState) -> EkfState:
    x, y, yaw, p00, p01, p02, p11, p12, p22, t_s = f
    return EkfState(np.array([x, y, yaw]),
                    np.array([[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]]), t_s)


def predict_flat(f: FlatState, vx: float, vy: float, wz_rad_s: float, dt_s: float,
                 cfg: EkfConfig) -> FlatState:
    """:func:`predict_step` on floats (numpy's per-call cost on 3-vectors would dominate at
    the control rate; the estimator keeps the state in floats between scans)."""
    x, y, yaw, p00, p01, p02, p11, p12, p22, t_s = f
    c, s = math.cos(yaw), math.sin(yaw)
    f02 = (-s * vx - c * vy) * dt_s  # F = I + f02 e_02 + f12 e_12
    f12 = (c * vx - s * vy) * dt_s
    sx = abs(vx) * cfg.odom_sigma_frac[0] + cfg.odom_sigma_floor[0]
    sy = abs(vy) * cfg.odom_sigma_frac[1] + cfg.odom_sigma_floor[1]
    qx, qy, qw = (sx * dt_s) ** 2, (sy * dt_s) ** 2, (cfg.gyro_sigma_rad_s * dt_s) ** 2
    # F P F^T written out for F = I + f02 e_02 + f12 e_12 (P symmetric), plus G Q G^T for
    # G = diag(R(yaw) dt, dt), Q = diag(sx^2, sy^2, sw^2)
    a02, a12 = p02 + f02 * p22, p12 + f12 * p22
    n00 = p00 + 2.0 * f02 * p02 + f02 * f02 * p22 + c * c * qx + s * s * qy
    n01 = p01 + f02 * p12 + f12 * p02 + f02 * f12 * p22 + c * s * (qx - qy)
    n11 = p11 + 2.0 * f12 * p12 + f12 * f12 * p22 + s * s * qx + c * c * qy
    yaw_n = (yaw + wz_rad_s * dt_s + math.pi) % (2.0 * math.pi) - math.pi
    return (x + (c * vx - s * vy) * dt_s, y + (s * vx + c * vy) * dt_s, yaw_n,
            n00, n01, a02, n11, a12, p22 + qw, t_s + dt_s)


def predict_step(state: EkfState, v_xy_base: Sequence[float] | FloatArray, wz_rad_s: float,
                 dt_s: float,
                 cfg: EkfConfig) -> EkfState:
    """``P' = F P F^T + G Q G^T`` with the first-order motion model."""
    return from_flat(predict_flat(flat_state(state), float(v_xy_base[0]), float(v_xy_base[1]),
                                  wz_rad_s, dt_s, cfg))


def nis_2d(nu: FloatArray, S: FloatArray) -> FloatArray:
    """(n,) normalised innovation squared ``nu_i^T S_i^-1 nu_i`` of (n, 2) innovations with
    (n, 2, 2) symmetric covariances, closed form."""
    a, b, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    return np.asarray((d * nu[:, 0] ** 2 - 2.0 * b * nu[:, 0] * nu[:, 1] + a * nu[:, 1] ** 2)
                      / (a * d - b * b))


def update_reflectors(state: EkfState, obs: Observations, cfg: EkfConfig, iterations: int = 2,
                      tol: float = 1e-4
                      ) -> tuple[EkfState, NDArray[np.bool_], FloatArray]:
    """Joint range/bearing update of all observations; returns the state, the accepted mask
    and each observation's NIS against the prior.

    Each observation is gated on its own NIS with the predicted state (chi2, 2 dof,
    ``S = H P H^T + R``); the accepted ones update the pose together in one iterated EKF step,
    computed in information form: the iterated EKF is Gauss-Newton on
    ``|z - h(T)|^2_R + |T - T_prior|^2_P`` (Bell & Cathey 1993), which is
    :func:`trilateration.refine_pose` with the prior, relinearized up to ``iterations`` times
    (until a step is below ``tol``). Its covariance ``(P^-1 + H^T R^-1 H)^-1`` equals the
    Joseph-form ``(I - K H) P (I - K H)^T + K R K^T`` of the optimal gain
    (``tests/test_odometry_ekf.py`` checks both against a Kalman-form reference).
    """
    T0, P = state.T_map_base, state.cov
    n = len(obs)
    if n == 0:
        return state, np.zeros(0, dtype=bool), np.zeros(0)
    nu, H = residuals_and_jacobian(T0, obs)  # (n, 2), (n, 2, 3)
    nis = nis_2d(nu, H @ P @ H.transpose(0, 2, 1) + obs.cov_rb)  # S = H P H^T + R
    accepted = nis <= cfg.nis_gate_chi2
    if not accepted.any():
        return state, accepted, nis
    sub = obs if accepted.all() else obs.subset(accepted)
    try:
        r = refine_pose(sub, T0, prior=(T0, P), iterations=max(1, iterations), tol=tol)
    except np.linalg.LinAlgError:  # a singular prior: certain already, nothing to update
        return state, accepted, nis
    return EkfState(r.T_map_base, 0.5 * (r.cov + r.cov.T), state.t_s), accepted, nis


def reset(T_map_base: FloatArray, cov: FloatArray, t_s: float) -> EkfState:
    """Re-initialise after a global relocalization (kidnap recovery)."""
    return EkfState(np.asarray(T_map_base, float).copy(), np.asarray(cov, float).copy(), t_s)
