"""Closed-loop mission: drive the stations on the estimate, print the units, report.

The simulated side of a mission. The robot's own software (estimator, monitor, path planner,
base controller, station policy, the observer protocol) is in :mod:`twin.robot`; the map's
owner is :class:`twin.core.map_store.MapStore`.

Modules (one concept each):

- ``config``: MissionConfig (composes the robot's ControllerConfig, EstimatorConfig,
  ArrivalConfig);
- ``plant``: the simulated robot (stepping through an injectable stepper, sensors, truth,
  counters; it tells the observers each tick), ``site_changes`` (legs, walls: every change
  told to the observers);
- ``sensors``: wheel odometry and gyro emulation from the true motion;
- ``closed_loop``: plant and estimator wired per tick, observers notified;
- behaviours: ``drive`` (plan and follow to a pose), ``settle`` (settle and measure),
  ``printer`` (print a unit from the believed pose, legs down);
- ``station``: one station (behaviours + policy -> StationResult);
- ``loop``: ``run_mission`` assembles the parts;
- ``frames`` (a video's frames and stills as an observer), ``faults`` (the fault schedule as
  an observer), ``bag`` (the ROS bag recorder of a mission); the ONE hook mechanism is the
  observer list of ``run_mission`` (:class:`twin.robot.observer.MissionObserver`);
- ``printing`` (print paths in the estimated base frame, arm IK trajectories, placement
  error), ``results``, ``report``, ``maps``, ``plots``, ``video``.
"""

from twin.mission.config import MissionConfig
from twin.mission.results import MissionResult, StationResult

__all__ = ["MissionConfig", "MissionResult", "StationResult", "run_mission"]


def __getattr__(name: str) -> object:  # lazy: keeps mujoco out of light imports
    if name == "run_mission":
        from twin.mission.loop import run_mission

        return run_mission
    raise AttributeError(name)
