"""Plant-side sensor models: wheel odometry and gyro from the TRUE motion, with noise.

They read the simulation's true velocities (that is what a sensor does) and hand the
estimator only noisy measurements. Randomness comes from the generators passed in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.odometry import GyroNoise, OdometryNoise, wheel_scale

FloatArray = NDArray[np.float64]


class OdometrySensor:
    """Wheel odometry (vx, vy) and gyro yaw rate, one sample per control tick.

    The same models as :func:`~twin.core.odometry.simulate_wheel_odometry` and
    :func:`~twin.core.odometry.simulate_gyro` (per-axis noise proportional to speed, scale
    error, drift; white gyro noise plus a bias random walk that continues across ticks), in
    scalar arithmetic with the normal deviates drawn in blocks: this runs at the control rate.
    """

    BLOCK = 4096

    def __init__(self, odometry: OdometryNoise, gyro: GyroNoise,
                 rng_odom: np.random.Generator, rng_gyro: np.random.Generator) -> None:
        self.odometry = odometry
        self.gyro = gyro
        self.rng_odom = rng_odom
        self.rng_gyro = rng_gyro
        self.bias_rad_s = gyro.bias0_rad_s
        # the block's deviates as flat lists of floats: no numpy call per tick, and no list per
        # sample (thousands of small containers would wake the garbage collector)
        self._odo: list[float] = []
        self._gyr: list[float] = []
        self._k = 0
        self._v_prev: tuple[float, float] | None = None

    def _refill(self) -> None:
        self._odo = self.rng_odom.standard_normal((self.BLOCK, 2)).ravel().tolist()
        self._gyr = self.rng_gyro.standard_normal((self.BLOCK, 2)).ravel().tolist()
        self._k = 0

    def measure(self, v_true_body: Sequence[float], dt_s: float
                ) -> tuple[tuple[float, float], float]:
        """Measured base-frame (vx, vy) [m/s] and yaw rate [rad/s] for one tick."""
        if self._k >= len(self._odo):
            self._refill()
        i = self._k
        o0, o1, g0, g1 = self._odo[i], self._odo[i + 1], self._gyr[i], self._gyr[i + 1]
        self._k += 2
        o = self.odometry
        vx, vy, wz = float(v_true_body[0]), float(v_true_body[1]), float(v_true_body[2])
        vp = self._v_prev
        dt_slip = dt_s if vp is not None else 0.0  # no slip on the first tick
        sx = wheel_scale(o.scale_error[0], o.slip_per_m_s2, vx - vp[0] if vp else 0.0, dt_slip)
        sy = wheel_scale(o.scale_error[1], o.slip_per_m_s2, vy - vp[1] if vp else 0.0, dt_slip)
        self._v_prev = (vx, vy)
        mx = (vx * sx + o.drift[0]
              + o0 * (abs(vx) * o.sigma_frac[0] + o.sigma_floor[0]))
        my = (vy * sy + o.drift[1]
              + o1 * (abs(vy) * o.sigma_frac[1] + o.sigma_floor[1]))
        g = self.gyro
        # the yaw-rate scale error (odometry scale, third axis) acts on the gyro
        w = wz * (1.0 + o.scale_error[2]) + self.bias_rad_s + g0 * g.sigma_rad_s
        self.bias_rad_s += g1 * g.bias_rw_rad_s_per_sqrt_s * math.sqrt(dt_s)
        return (mx, my), w
