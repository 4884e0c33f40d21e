"""What a mission tells the outside while it runs: the seam for recorders (ROS bags, logs,
fault monitors) that must not reach into the loop's state.

Every method has a no-op default, so an observer implements only what it needs. Stamps are
simulation seconds. The mission calls the methods in simulation-time order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan, ScannerExtrinsics

FloatArray = NDArray[np.float64]


class MissionObserver:
    """Base class of mission observers (all callbacks optional)."""

    def on_start(self, t_s: float, landmarks: LandmarkMap,
                 extrinsics: Sequence[ScannerExtrinsics]) -> None:
        """Once before the first tick: the map the estimator uses and the nominal mounts."""

    def on_odometry(self, t_s: float, v_xy_base_m_s: tuple[float, float], wz_rad_s: float,
                    dt_s: float) -> None:
        """Each control tick: the measured wheel odometry (base frame) and gyro yaw rate."""

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        """Each scan instant: every scanner's scan (``Scan.pose_world`` is the truth)."""

    def on_estimate(self, t_s: float, pose_map: FloatArray, cov: FloatArray, status: str) -> None:
        """After each estimator update (``status`` "tracking") or station measurement (the
        localizer's status): (x, y, yaw) and its 3x3 cov."""

    def on_truth(self, t_s: float, pose_world: FloatArray) -> None:
        """Each control tick: the true base pose (x, y, yaw) in the world frame."""

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        """Station events: ``kind`` in arrived | printed | skipped | fault | failed ..."""

    def on_finish(self, t_s: float) -> None:
        """Once after the last station (also when the mission ends with an error)."""
