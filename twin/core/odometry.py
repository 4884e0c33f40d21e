"""Wheel-odometry and gyro emulation from true base-frame velocities (pure numpy, seeded).

Wheel odometry: ``v_meas = (1 + scale_error) * v_true + drift + N(0, (frac * |v_true| + floor)^2)``
per axis (vx, vy, wz); the multiplicative scale error is wheel slip / radius error, ``drift`` a
constant additive bias. Gyro: ``wz_meas = wz_true + b + N(0, sigma^2)`` with a bias random walk
``b_k+1 = b_k + N(0, rw^2 dt)``. Defaults are assumptions (no datasheet figures in the notes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
_S = TypeVar("_S", float, FloatArray)  # a scalar per tick or an array per batch


@dataclass(frozen=True)
class OdometryNoise:
    sigma_frac: tuple[float, float, float] = (0.02, 0.02, 0.03)  # of |v| per axis (assumption)
    sigma_floor: tuple[float, float, float] = (0.002, 0.002, 0.003)  # m/s, m/s, rad/s
    scale_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # slip: multiplicative error
    drift: tuple[float, float, float] = (0.0, 0.0, 0.0)  # additive bias, m/s, m/s, rad/s
    # wheel slip: the wheels read (1 + slip * |a|) of the true speed while the base
    # accelerates by |a| m/s^2 (per axis; docs/imperfections.md, robot.slip_per_m_s2)
    slip_per_m_s2: float = 0.0


@dataclass(frozen=True)
class GyroNoise:
    sigma_rad_s: float = 0.002  # white noise per sample (assumption)
    bias_rw_rad_s_per_sqrt_s: float = 1e-4  # bias random walk (assumption)
    bias0_rad_s: float = 0.0


def odometry_sigma(v_base: ArrayLike, frac: ArrayLike, floor: ArrayLike) -> FloatArray:
    """(n, 3) per-axis standard deviation proportional to speed."""
    return np.asarray(np.abs(np.asarray(v_base, float)) * np.asarray(frac) + np.asarray(floor))


def wheel_scale(scale_error: _S, slip_per_m_s2: float, dv_m_s: _S, dt_s: float) -> _S:
    """What the wheels read per metre travelled: ``1 + scale_error``, plus the slip
    ``slip_per_m_s2 * |dv| / dt`` while the base accelerates (``dv`` the change of the true
    speed over the last ``dt_s``; no slip when ``dt_s`` is not positive). The one slip model:
    :class:`twin.mission.sensors.OdometrySensor` per tick (floats: no numpy call at the
    control rate), :func:`simulate_wheel_odometry` per batch (arrays)."""
    scale = 1.0 + scale_error
    if slip_per_m_s2 and dt_s > 0:
        scale = scale + slip_per_m_s2 * abs(dv_m_s) / dt_s
    return scale


def simulate_wheel_odometry(v_true_base: ArrayLike, noise: OdometryNoise,
                            rng: np.random.Generator, dt_s: float = 0.0) -> FloatArray:
    """(n, 3) measured (vx_m_s, vy_m_s, wz_rad_s) from true base-frame velocities (n, 3)
    sampled every ``dt_s``: slip (:func:`wheel_scale`) on vx and vy from the change since the
    previous sample (none on the first; none at all when ``dt_s`` is 0)."""
    v = np.atleast_2d(np.asarray(v_true_base, float))
    sigma = odometry_sigma(v, noise.sigma_frac, noise.sigma_floor)
    scale = np.broadcast_to(1.0 + np.asarray(noise.scale_error), v.shape)
    if noise.slip_per_m_s2 and dt_s > 0:
        dv = np.zeros((v.shape[0], 2))
        dv[1:] = np.diff(v[:, :2], axis=0)
        scale = np.concatenate([wheel_scale(np.asarray(noise.scale_error[:2]),
                                            noise.slip_per_m_s2, dv, dt_s),
                                scale[:, 2:]], axis=1)
    return np.asarray(v * scale + np.asarray(noise.drift)
                      + rng.normal(0.0, 1.0, v.shape) * sigma)


def simulate_gyro(wz_true_rad_s: ArrayLike, dt_s: ArrayLike, noise: GyroNoise,
                  rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """Measured yaw rate (n,) and the bias (n,) that was applied at each sample."""
    w = np.asarray(wz_true_rad_s, float).reshape(-1)
    dt = np.broadcast_to(np.asarray(dt_s, float), w.shape)
    steps = rng.normal(0.0, 1.0, w.shape) * noise.bias_rw_rad_s_per_sqrt_s * np.sqrt(dt)
    bias = noise.bias0_rad_s + np.concatenate([[0.0], np.cumsum(steps[:-1])])
    return w + bias + rng.normal(0.0, noise.sigma_rad_s, w.shape), bias


def integrate_poses(T_map_base0: ArrayLike, v_base: ArrayLike, dt_s: ArrayLike) -> FloatArray:
    """(n + 1, 3) poses from base-frame velocities with the EKF's first-order motion model:
    ``xy += R(yaw) (vx, vy) dt; yaw += wz dt``."""
    v = np.atleast_2d(np.asarray(v_base, float))
    dt = np.broadcast_to(np.asarray(dt_s, float), (v.shape[0],))
    out = np.empty((v.shape[0] + 1, 3))
    out[0] = np.asarray(T_map_base0, float)
    for k in range(v.shape[0]):
        x, y, yaw = out[k]
        c, s = np.cos(yaw), np.sin(yaw)
        out[k + 1] = [x + (c * v[k, 0] - s * v[k, 1]) * dt[k],
                      y + (s * v[k, 0] + c * v[k, 1]) * dt[k],
                      np.angle(np.exp(1j * (yaw + v[k, 2] * dt[k])))]
    return out
