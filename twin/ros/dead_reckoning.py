"""The ``/odom`` pose and its covariances: dead reckoning of the measured odometry with the
noise model the twin's odometry sensor draws from.

Noise (``twin.core.odometry.OdometryNoise`` and ``GyroNoise``, the ones the simulator's
odometry sensor applies per control tick): wheel
speeds ``sigma_v = sigma_frac * |v| + sigma_floor`` per axis (defaults 2 % + 2 mm/s,
assumptions stated there), the yaw rate from the gyro with ``sigma_rad_s`` (default 2 mrad/s).
The twist covariance of a message is those per-tick variances (``v`` the measured speed, the
only one a driver has); the pose covariance is their propagation through the first-order motion
model from ``odom``'s origin (zero at the start), ``P' = F P F^T + G Q G^T``: the one
implementation of it, ``twin.core.ekf.predict_flat``. It grows with the distance driven (and
with the heading variance times the distance squared). Scale error, drift and slip of an
imperfection preset are systematic: they are not white noise and are not in these covariances.
"""

from __future__ import annotations

from twin.core.ekf import EkfConfig, FlatState, predict_flat
from twin.core.odometry import GyroNoise, OdometryNoise, odometry_sigma

Pose = tuple[float, float, float]


def odometry_ekf_config(odometry: OdometryNoise, gyro: GyroNoise) -> EkfConfig:
    """The motion-model noise of the sensor (the estimator may assume another)."""
    return EkfConfig(odom_sigma_frac=(odometry.sigma_frac[0], odometry.sigma_frac[1]),
                     odom_sigma_floor=(odometry.sigma_floor[0], odometry.sigma_floor[1]),
                     gyro_sigma_rad_s=gyro.sigma_rad_s)


class DeadReckoning:
    """``T_odom_base`` and its covariance, one :meth:`step` per odometry message."""

    def __init__(self, odometry: OdometryNoise, gyro: GyroNoise) -> None:
        self.cfg = odometry_ekf_config(odometry, gyro)
        self.state: FlatState = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.twist_var: Pose = (0.0, 0.0, 0.0)

    @property
    def pose(self) -> Pose:
        return self.state[0], self.state[1], self.state[2]

    @property
    def pose_cov(self) -> list[float]:
        """Row-major 3x3 (x, y, yaw) covariance."""
        _, _, _, p00, p01, p02, p11, p12, p22, _ = self.state
        return [p00, p01, p02, p01, p11, p12, p02, p12, p22]

    def step(self, v_xy_base: tuple[float, float], wz_rad_s: float, dt_s: float) -> None:
        vx, vy = float(v_xy_base[0]), float(v_xy_base[1])
        self.state = predict_flat(self.state, vx, vy, float(wz_rad_s), dt_s, self.cfg)
        c = self.cfg
        sx, sy, sw = odometry_sigma((vx, vy, 0.0), (*c.odom_sigma_frac, 0.0),
                                    (*c.odom_sigma_floor, c.gyro_sigma_rad_s)).tolist()
        self.twist_var = (sx * sx, sy * sy, sw * sw)
