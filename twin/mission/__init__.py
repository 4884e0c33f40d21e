"""Closed-loop mission: drive the stations on the estimate, print the units, report.

Modules (one concept each):

- ``config``: MissionConfig (composes ControllerConfig, EstimatorConfig, ArrivalConfig);
- ``plant``: the simulated robot (stepping through an injectable stepper, sensors, truth,
  counters, per-tick hooks, model-change listeners);
- ``sensors``: wheel odometry and gyro emulation from the true motion;
- ``estimator``: EKF + reflector updates + the repeated measurement (no truth);
- ``closed_loop``: plant and estimator wired per tick, observers notified;
- behaviours: ``drive`` (plan and follow to a pose), ``settle`` (settle and measure),
  ``printer`` (print a unit from the believed pose, legs down);
- ``policy``: the pure StationPolicy (the arrival contract);
- ``station``: one station (behaviours + policy -> StationResult);
- ``loop``: ``run_mission`` assembles the parts;
- ``observer``: MissionObserver, the seam for recorders;
- ``planner`` (grid A* in the footprint's configuration space), ``controller`` (omni base
  controller on the estimate), ``printing`` (print paths in the estimated base frame, arm IK
  trajectories, placement error), ``results``, ``report``, ``maps``, ``plots``, ``video``.
"""

from twin.mission.config import MissionConfig
from twin.mission.results import MissionResult, StationResult

__all__ = ["MissionConfig", "MissionResult", "StationResult", "run_mission"]


def __getattr__(name: str) -> object:  # lazy: keeps mujoco out of light imports
    if name == "run_mission":
        from twin.mission.loop import run_mission

        return run_mission
    raise AttributeError(name)
