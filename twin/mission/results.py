"""Frozen result records of a mission (what the report writes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from twin.core.slam.refiner import Refinement
    from twin.mission.asbuilt import AsBuiltReport

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StationResult:
    """One station: the repeated measurement's estimate against the truth, and the print."""

    id: str
    unit: str
    target: tuple[float, float, float]
    est: tuple[float, float, float]  # map frame (x, y, yaw)
    truth: tuple[float, float, float]  # world frame
    pos_error_m: float
    yaw_error_rad: float
    n_matched: int
    used: tuple[str, ...]
    status: str  # localizer status at the repeated measurement
    printed: bool
    skip_reason: str
    placement_error_m: float  # nan when skipped
    n_visible: int  # map reflectors seen in the last scans (associated at the estimate)
    n_detections: int  # detections of the repeated measurement (all scans, both scanners)
    drive_s: float
    print_s: float
    pos_sigma_m: float
    nozzle_rms_m: float = float("nan")  # nozzle tracking error while printing (real arm)
    gdop: float = float("inf")  # of the repeated measurement's used reflectors
    residual_m: float = float("nan")  # its mean reflector residual
    n_unmatched: int = 0  # distinct detections in the last scans that match no reflector
    arrival_offset_m: float = float("nan")  # |estimate - target| when the station was decided
    arrival_yaw_offset_rad: float = float("nan")  # estimate yaw - target yaw (wrapped)
    n_approaches: int = 1  # drives to the station (1 + re-approaches)
    excluded: tuple[str, ...] = ()  # reflectors the localizer left out (moved, doubled, outliers)
    faults: tuple[str, ...] = ()  # injected faults that started, ended or stood during the station
    silent_scanners: tuple[str, ...] = ()  # scanners without a single return at the measurement
    print_status: str = ""  # "printed" | "print failed" (integrity stop) | "skipped"
    asbuilt_mean_dev_m: float = float("nan")  # QA right after the print (twin.mission.asbuilt)
    asbuilt_max_dev_m: float = float("nan")
    n_arm_contact_ticks: int = 0  # control ticks with a contact while the legs were down here
    n_collision_ticks: int = 0  # control ticks with a contact while driving to this station
    protection_level_m: float = float("nan")  # RAIM bound of the measurement (NaN: not computed)
    monitor: tuple[str, ...] = ()  # reflector faults named over time (ReflectorMonitor)
    print_tolerance_m: float = float("nan")  # the PL gate of the station (DIN 18202 default)

    @property
    def print_failed(self) -> bool:
        return self.print_status == "print failed"

    @property
    def measured(self) -> bool:
        return self.status != "lost" and bool(np.isfinite(self.pos_error_m))


@dataclass(frozen=True)
class MissionResult:
    world: str
    map_name: str
    seed: int
    stations: tuple[StationResult, ...]
    traj_est: FloatArray  # (n, 4) t, x, y, yaw in the map frame
    traj_truth: FloatArray  # (n, 4) t, x, y, yaw in the world frame
    sim_s: float
    wall_s: float
    n_physics_steps: int
    n_scans: int  # scan calls (each casts every scanner)
    n_control_ticks: int
    n_collisions: int  # driving control ticks with a robot-wall/reflector contact
    n_arm_contact_ticks: int = 0  # printing ticks with a contact (arm vs the walls' boxes)
    physics_wall_s: float = 0.0  # wall time inside mj_step during the mission
    scan_wall_s: float = 0.0  # wall time inside Simulation.scan (ray casts) during the mission
    faults: tuple[str, ...] = ()  # every injected fault event of the run (world ``faults:``)
    asbuilt: AsBuiltReport | None = None  # the printed walls against the design (asbuilt.csv)
    monitor: tuple[str, ...] = ()  # reflector faults the monitor named by the end of the run
    status: str = "done"  # "failed": the mission stopped early (``reason``), stations so far
    reason: str = ""
    # online map refinement (MissionConfig.refine_map): the map the robot ended with, the
    # reflectors it learned, the map at each station's arrival
    refinement: Refinement | None = None

    @property
    def n_printed(self) -> int:
        return sum(s.printed for s in self.stations)

    @property
    def n_skipped(self) -> int:
        """Stations not printed for a reason found before printing (not a failed print)."""
        return sum(not s.printed and not s.print_failed for s in self.stations)

    @property
    def n_print_failed(self) -> int:
        return sum(s.print_failed for s in self.stations)

    def errors_m(self) -> FloatArray:
        """Position errors of the stations whose estimate was measured (printed or not)."""
        return np.array([s.pos_error_m for s in self.stations if s.measured], dtype=float)

    def error_stats(self) -> dict[str, float]:
        e = self.errors_m()
        if e.size == 0:
            return {"mean_error_m": float("nan"), "rms_error_m": float("nan"),
                    "max_error_m": float("nan")}
        return {"mean_error_m": float(e.mean()), "rms_error_m": float(np.sqrt(np.mean(e**2))),
                "max_error_m": float(e.max())}
