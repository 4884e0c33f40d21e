"""The ROS bag recorder of a mission: :class:`twin.ros.recorder.BagRecorder` with the settings
a replay needs to reproduce the mission's estimator (``twin.ros`` knows nothing of the
mission; the mission's configuration is turned into them here)."""

from __future__ import annotations

from pathlib import Path

from twin.mission.config import MissionConfig
from twin.ros.recorder import BagRecorder, RecordConfig
from twin.ros.settings import ReplaySettings
from twin.world.localization import MIN_DETECTION_RANGE_M
from twin.world.schema import World


def mission_recorder(path: str | Path, world: World, config: MissionConfig,
                     epoch_ns: int = 0) -> BagRecorder:
    """A recorder for a mission of ``world`` (the mission's world, beams overridden) run with
    ``config``, with the settings a replay needs to reproduce the mission's estimator and the
    noise of the mission's odometry sensor; ``epoch_ns`` is added to every stamp."""
    sc = world.scanner
    settings = ReplaySettings(reflector_threshold=sc.intensity.threshold,
                              range_sigma_m=sc.range_sigma_m, repeat_count=config.repeat_count,
                              map_sigma_m=config.estimator.map_sigma_m,
                              min_range_m=max(sc.range_min_m, MIN_DETECTION_RANGE_M),
                              max_range_m=sc.range_max_m)
    return BagRecorder(path, RecordConfig(sc, settings, config.odometry, config.gyro,
                                          epoch_ns=epoch_ns), world)
