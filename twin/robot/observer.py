"""What a mission tells the outside while it runs: ONE set of lifecycle events (in the sense
of dm_control's observables and callbacks) for recorders (ROS bags, video, logs, progress),
fault schedules and benchmarks that must not reach into the loop's state.

An observer is registered once, in the one list ``run_mission(observers=...)`` takes; every
event goes to every observer in that order. Every method has a no-op default, so an observer
implements only what it needs. Stamps are simulation seconds; the mission calls the methods in
simulation-time order:

- ``on_mission_start`` once, then per control tick ``on_tick`` (after physics, before that
  tick's scans), ``on_odometry``, ``on_truth``; per scan instant ``on_scans`` and
  ``on_estimate``; per repeated measurement ``on_fix``; ``on_event`` for station events;
  ``on_map`` when the robot's map changes (online refinement, on arrival at a station);
- ``on_station_start`` / ``on_station_end`` around each station;
- ``on_model_change`` before each change of the simulated site (walls, support legs);
- ``on_mission_end`` once (also when the mission ends with an error).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan, ScannerExtrinsics

FloatArray = NDArray[np.float64]
#: A change of the simulated site, applied to a simulation
#: (``twin.mission.site_changes.ModelChange``: the robot's software never makes one, so its
#: type is the simulator's business).
SiteChange = Callable[[Any], None]


class MissionObserver:
    """Base class of mission observers (all callbacks optional)."""

    def on_mission_start(self, t_s: float, landmarks: LandmarkMap,
                         extrinsics: Sequence[ScannerExtrinsics]) -> None:
        """Once before the first tick: the map the estimator uses and the nominal mounts."""

    def on_tick(self, t_s: float) -> None:
        """Each control tick, after physics and before the scans of the tick (fault schedules
        act here; a video renders its frames here)."""

    def on_odometry(self, t_s: float, v_xy_base_m_s: tuple[float, float], wz_rad_s: float,
                    dt_s: float) -> None:
        """Each control tick: the measured wheel odometry (base frame) and gyro yaw rate."""

    def on_truth(self, t_s: float, pose_world: FloatArray) -> None:
        """Each control tick: the true base pose (x, y, yaw) in the world frame."""

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        """Each scan instant: every scanner's scan (``Scan.pose_world`` is the truth)."""

    def on_estimate(self, t_s: float, pose_map: FloatArray, cov: FloatArray, status: str) -> None:
        """Each new estimate of the estimator: after each update (``status`` "tracking") and
        after each filter reset to a repeated measurement (the localizer's status), (x, y,
        yaw) and its 3x3 cov. The last one of an instant is the estimate of that instant; a
        measurement the filter is not reset to (a skipped station) is not an estimate."""

    def on_fix(self, t_s: float, protection_level_m: float) -> None:
        """After each repeated (station) measurement: its RAIM protection level [m] (NaN: not
        computed), what the policy judges against the print tolerance."""

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        """Station events: ``kind`` in arrived | printed | skipped | fault | failed ..."""

    def on_map(self, t_s: float, landmarks: LandmarkMap) -> None:
        """The robot's map was replaced (online refinement: refined positions, learned
        reflectors appended); ``landmarks`` is the new map, in the same frame."""

    def on_station_start(self, t_s: float, station: str) -> None:
        """Before the robot drives to ``station``."""

    def on_station_end(self, t_s: float, station: str) -> None:
        """Once ``station`` is done (printed or skipped) and checkpointed."""

    def on_model_change(self, change: SiteChange) -> None:
        """Before each change the mission makes to the simulated site (``change(sim)``)."""

    def on_mission_end(self, t_s: float) -> None:
        """Once after the last station (also when the mission ends with an error)."""
