"""Mission parameters: frozen dataclasses, every number with its unit in its name.

``MissionConfig`` COMPOSES the configurations of its parts instead of copying their fields:
``controller`` (:class:`~twin.robot.controller.ControllerConfig`, base motion limits),
``estimator`` (:class:`~twin.robot.estimator.EstimatorConfig`: EKF, gate, assumed map error,
the localizer with its integrity limits, which are also the station skip limits) and
``arrival`` (:class:`~twin.robot.policy.ArrivalConfig`, the station policy). The world- and
map-dependent parts of the localizer (reflector diameter, range noise and limits, repeated
measurement) are filled in by :func:`twin.world.localization.localizer_config`, the one place
that does it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any

from twin.core.odometry import GyroNoise, OdometryNoise
from twin.robot.controller import ControllerConfig
from twin.robot.estimator import REPEAT_COUNT, EstimatorConfig
from twin.robot.policy import ArrivalConfig

#: Print integrity tolerance. Assumption (no standard for 3D concrete printing names one): 15 mm,
#: an eighth of the paper world's 120 mm bead, so a layer still rests on 3/4 of the width of the
#: one below; inside the 10-20 mm positioning tolerances quoted for printed walls.
DEFAULT_NOZZLE_TOLERANCE_M = 0.015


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
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    arrival: ArrivalConfig = field(default_factory=ArrivalConfig)
    settle_s: float = 1.0
    repeat_count: int = REPEAT_COUNT  # scans per scanner in the repeated measurement
    drive_timeout_s: float = 120.0
    # planning
    grid_m: float = 0.05
    clearance_m: float | None = None  # None = the world's robot.clearance_m
    # printing
    print_speed_m_s: float = 0.2
    fast_print: bool = False
    layers: int | None = None  # None = all layers of each unit (Unit.n_layers); else a cap
    ik_spacing_m: float = 0.05  # joint waypoints along the print path
    travel_speed_rad_s: float = 0.5  # joint-space moves to / from the print path
    hold_gain_1_s: float = 0.0  # station keeping on the estimate while printing (0 = off)
    fast_layer_s: float = 0.2  # simulated time per layer in fast mode
    # integrity: nozzle off its path by more than this stops the print (None: never)
    nozzle_tolerance_m: float | None = DEFAULT_NOZZLE_TOLERANCE_M
    # a station prints only when its protection level is within this: None = the permissible
    # deviation of its unit from DIN 18202 (World.unit_tolerance_m, twin/world/tolerance.py)
    print_tolerance_m: float | None = None
    # sensors (plant side noise models)
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    gyro: GyroNoise = field(default_factory=GyroNoise)
    # mission
    station_order: tuple[str, ...] | None = None  # None = world order
    start_at_home: bool = True
    preprinted_units: tuple[str, ...] = ()  # walls standing (nominal pose) before the start
    traj_hz: float = 10.0  # decimation of the recorded trajectories
    # online map refinement (issue 28): the robot's scans refine the surveyed map (needs the
    # map's survey: run_mission(survey=...)); the refined map is adopted at each station
    refine_map: bool = False
    # before the first print, drive the stations once refining the map (needs refine_map;
    # twin/mission/mapping_lap.py)
    mapping_lap: bool = False

    def __post_init__(self) -> None:
        for name in ("control_hz", "scan_hz_printing", "print_speed_m_s", "grid_m",
                     "traj_hz", "travel_speed_rad_s", "ik_spacing_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MissionConfig.{name} must be > 0")
        if self.repeat_count < 1:
            raise ValueError("MissionConfig.repeat_count must be >= 1")
        if self.nozzle_tolerance_m is not None and not self.nozzle_tolerance_m > 0:
            raise ValueError("MissionConfig.nozzle_tolerance_m must be > 0 or None")
        if self.print_tolerance_m is not None and not self.print_tolerance_m > 0:
            raise ValueError("MissionConfig.print_tolerance_m must be > 0 or None")
        if self.layers is not None and self.layers < 1:
            raise ValueError("MissionConfig.layers must be >= 1 or None")
        if self.mapping_lap and not self.refine_map:
            raise ValueError("MissionConfig.mapping_lap needs refine_map")


def override_keys(cls: type = MissionConfig, prefix: str = "") -> list[str]:
    """Every settable key of ``cls``: plain fields and dotted fields of nested configs
    (``controller.max_speed_m_s``, ``estimator.localizer.integrity.max_gdop``)."""
    keys: list[str] = []
    for f in fields(cls):
        default = f.default_factory() if callable(f.default_factory) else f.default
        if is_dataclass(default) and not isinstance(default, type):
            keys += override_keys(type(default), f"{prefix}{f.name}.")
        else:
            keys.append(prefix + f.name)
    return keys


def with_overrides(base: Any, overrides: Mapping[str, Any]) -> Any:
    """``base`` with dotted-key overrides applied (lists become tuples); unknown keys raise
    ``TypeError``, bad values ``ValueError`` (the configs' own checks)."""
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[head] = tuple(value) if isinstance(value, list) else value
    names = {f.name for f in fields(base)}
    for head, sub in nested.items():
        if head not in names or not is_dataclass(getattr(base, head)):
            raise TypeError(f"{type(base).__name__} has no nested config {head!r}")
        top[head] = with_overrides(getattr(base, head), sub)
    unknown = sorted(set(top) - names)
    if unknown:
        raise TypeError(f"{type(base).__name__} has no field {unknown[0]!r}")
    return replace(base, **top)
