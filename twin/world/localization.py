"""The one place a world (its scanner) and a map (its reflectors) configure the localizer.

Used by the mission's estimator, ``twin localize``, the sweeps and the tests, so all of them run
the localizer the robot would run on that site: the map's reflector diameter, the scanner's range
noise and its range limits (a detection nearer than ``MIN_DETECTION_RANGE_M`` is the robot's own
body or a cluster too wide to fit), and the repeated measurement's scan count.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.core.localizer import LocalizerConfig
from twin.world.schema import World

MIN_DETECTION_RANGE_M = 0.2  # assumption: DetectionConfig's default; the footprint ends beyond it


def localizer_config(world: World, landmarks: LandmarkMap, repeat_count: int = 1,
                     base: LocalizerConfig | None = None) -> LocalizerConfig:
    """``base`` (default ``LocalizerConfig()``) matched to the world's scanner and the map."""
    base = LocalizerConfig() if base is None else base
    sc = world.scanner
    det = replace(base.detection, diameter_m=float(np.mean(landmarks.diameter_m)),
                  range_sigma_m=sc.range_sigma_m,
                  min_range_m=max(sc.range_min_m, MIN_DETECTION_RANGE_M),
                  max_range_m=sc.range_max_m)
    return replace(base, detection=det, repeat_count=repeat_count)
