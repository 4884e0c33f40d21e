"""Plant-side sensor models: wheel odometry and gyro from the TRUE motion, with noise.

They read the simulation's true velocities (that is what a sensor does) and hand the
estimator only noisy measurements. Randomness comes from the generators passed in.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from twin.core.odometry import GyroNoise, OdometryNoise, simulate_gyro, simulate_wheel_odometry

FloatArray = NDArray[np.float64]


class OdometrySensor:
    """Wheel odometry (vx, vy) and gyro yaw rate, one sample per control tick."""

    def __init__(self, odometry: OdometryNoise, gyro: GyroNoise,
                 rng_odom: np.random.Generator, rng_gyro: np.random.Generator) -> None:
        self.odometry = odometry
        self.gyro = gyro
        self.rng_odom = rng_odom
        self.rng_gyro = rng_gyro
        self.bias_rad_s = gyro.bias0_rad_s

    def measure(self, v_true_body: FloatArray, dt_s: float) -> tuple[FloatArray, float]:
        """Measured base-frame (vx, vy) [m/s] and yaw rate [rad/s] for one tick."""
        odo = simulate_wheel_odometry(v_true_body[None, :], self.odometry, self.rng_odom)[0]
        g = replace(self.gyro, bias0_rad_s=self.bias_rad_s)
        wz, _ = simulate_gyro(np.array([v_true_body[2]]), dt_s, g, self.rng_gyro)
        # the bias random walk continues across ticks (simulate_gyro restarts it per call)
        self.bias_rad_s += float(self.rng_gyro.normal()) * \
            self.gyro.bias_rw_rad_s_per_sqrt_s * math.sqrt(dt_s)
        return odo[:2], float(wz[0])
