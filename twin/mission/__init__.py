"""Closed-loop mission: drive the stations on the estimate, print the units, report.

Modules (one concept each): ``config`` (MissionConfig), ``planner`` (grid A* in the
configuration space of the footprint), ``controller`` (omni base controller on the estimate),
``drive`` (plant side: body twist -> world-frame joint velocities), ``sensors`` (wheel
odometry and gyro emulation from the true motion), ``estimator`` (EKF + reflector updates),
``printing`` (print paths in the estimated base frame, arm trajectories, placement error),
``loop`` (``run_mission``), ``results`` (frozen result records), ``report`` (files).
"""

from twin.mission.config import MissionConfig
from twin.mission.results import MissionResult, StationResult

__all__ = ["MissionConfig", "MissionResult", "StationResult", "run_mission"]


def __getattr__(name: str) -> object:  # lazy: keeps mujoco out of light imports
    if name == "run_mission":
        from twin.mission.loop import run_mission

        return run_mission
    raise AttributeError(name)
