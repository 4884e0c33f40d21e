"""Mission parameters: one frozen dataclass, every number with its unit in its name."""

from __future__ import annotations

from dataclasses import dataclass, field

from twin.core.odometry import GyroNoise, OdometryNoise


@dataclass(frozen=True)
class MissionConfig:
    """How the mission is run. Defaults are the full-fidelity setting.

    Rates: the controller and the EKF prediction run at ``control_hz``; scans are taken at
    ``scan_hz_driving`` while the base moves (None = the world's scanner rate) and at
    ``scan_hz_printing`` while it stands and prints. ``samples`` overrides the beams per scan
    (None = the world's).
    """

    control_hz: float = 50.0
    scan_hz_driving: float | None = None
    scan_hz_printing: float = 2.0
    samples: int | None = None
    # base motion limits (body frame)
    max_speed_m_s: float = 0.5
    max_accel_m_s2: float = 0.5
    max_yaw_rate_rad_s: float = 0.3
    max_yaw_accel_rad_s2: float = 0.5
    lookahead_m: float = 0.4
    gain_pos_1_s: float = 1.2  # final approach: v = gain * error
    gain_yaw_1_s: float = 1.5
    # station arrival, judged on the estimate
    pos_tol_m: float = 0.01
    yaw_tol_rad: float = 0.005
    settle_s: float = 1.0
    repeat_count: int = 5  # scans per scanner in the repeated measurement (paper 3.2.2)
    drive_timeout_s: float = 120.0
    # planning
    grid_m: float = 0.05
    clearance_m: float | None = None  # None = the world's robot.clearance_m
    # printing
    print_speed_m_s: float = 0.2
    fast_print: bool = False
    layers: int | None = None  # None = all layers of the world
    ik_spacing_m: float = 0.05  # joint waypoints along the print path
    travel_speed_rad_s: float = 0.5  # joint-space moves to / from the print path
    hold_gain_1_s: float = 0.0  # station keeping on the estimate while printing (0 = off)
    fast_layer_s: float = 0.2  # simulated time per layer in fast mode
    # skipping: the station estimate must be "ok" and its covariance below these
    max_pos_sigma_m: float = 0.03  # as the localizer's integrity check (NAV350-like)
    max_yaw_sigma_rad: float = 0.0087  # 0.5 deg
    map_sigma_m: float = 0.02  # assumed reflector error of a map without covariance
    # sensors (plant side noise models)
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    gyro: GyroNoise = field(default_factory=GyroNoise)
    # mission
    station_order: tuple[str, ...] | None = None  # None = world order
    start_at_home: bool = True
    preprinted_units: tuple[str, ...] = ()  # walls standing (nominal pose) before the start
    traj_hz: float = 10.0  # decimation of the recorded trajectories

    def __post_init__(self) -> None:
        for name in ("control_hz", "scan_hz_printing", "max_speed_m_s", "max_accel_m_s2",
                     "max_yaw_rate_rad_s", "print_speed_m_s", "grid_m", "pos_tol_m",
                     "yaw_tol_rad", "traj_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MissionConfig.{name} must be > 0")
        if self.repeat_count < 1:
            raise ValueError("MissionConfig.repeat_count must be >= 1")
        if self.layers is not None and self.layers < 1:
            raise ValueError("MissionConfig.layers must be >= 1 or None")
