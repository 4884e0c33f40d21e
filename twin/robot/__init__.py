"""The robot's own software: what would run on the real machine, above the estimation core.

Nothing here imports mujoco or reads the ground truth (``tests/test_core_purity.py`` checks the
first); it sees the world only through scans, odometry and the reflector map.

- ``estimator``: EKF on odometry/gyro plus reflector tracking updates, relocalization and the
  repeated measurement at a station (:class:`~twin.robot.estimator.Estimator`);
- ``monitor``: the mission's reflector monitor (decoys, missing reflectors);
- ``path_planner``: the robot's PATH planner, grid A* in the footprint's configuration space
  (:class:`~twin.robot.path_planner.GridPathPlanner`; not the reflector LAYOUT planner of
  ``twin.plan`` nor the print ORDER planner of ``twin.building.order``);
- ``controller``: the omnidirectional base controller on the estimate;
- ``policy``: the station policy (the arrival contract: print, re-approach or skip);
- ``observer``: the mission's lifecycle events (:class:`~twin.robot.observer.MissionObserver`),
  the one hook mechanism recorders, video, faults and benchmarks plug into.

The map's owner is :class:`twin.core.map_store.MapStore` (:func:`twin.robot.estimator.robot_map`
makes the robot's one): the estimator, its localizers and the monitor read the current map
from it and keep no copy; a SLAM back end updates it with ``MapStore.replace``. The tracker
(association around the prior and the EKF update) is ``twin.core.tracker``.

The simulated side (plant, sensor emulation, printing, the closed-loop wiring and the mission
loop) is in ``twin.mission``; the estimation core (detection, matching, tracking, refinement,
integrity) in ``twin.core``.
"""
