"""What a replay needs besides the bag: estimator settings and scanner mounts.

They come, in increasing priority, from the defaults below, from a twin recording's
``metadata.yaml`` ``custom_data["twin"]`` (the settings the live mission ran with) and from a
calibration file (``--calibration``)::

    scanners:                       # mounts on base_link; replace /tf_static when given
      - {name: scanner_front_left, mount: [1.2, 0.7, 0.785398]}   # [x_m, y_m, yaw_rad]
      - {name: scanner_rear_right, mount: [-1.2, -0.7, -2.356194], topic: /rear/scan}
    reflector_threshold: 1200       # echo amplitude at or above which a beam is a reflector
    range_sigma_m: 0.005            # scanner range noise (1 sigma)
    repeat_count: 5                 # scans per scanner in a repeated measurement
    map_sigma_m: 0.02               # reflector error of a map without covariance
    min_range_m: 0.2                # detections nearer than this are ignored
    max_range_m: 30.0               # ... and farther than this
    odom_period_s: 0.02             # nominal odometry period (default: from the stamps)

Every key is optional; unknown keys are rejected (``twin/tools/validate.py``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from twin.core.detection import DetectionConfig
from twin.core.landmarks import LandmarkMap
from twin.core.scan import ScannerExtrinsics
from twin.robot.estimator import REPEAT_COUNT, EstimatorConfig
from twin.tools.validate import Node, load_yaml
from twin.world.schema import IntensityModel, ScannerConfig

_KEYS = ("reflector_threshold", "range_sigma_m", "repeat_count", "map_sigma_m", "odom_period_s",
         "min_range_m", "max_range_m")


@dataclass(frozen=True)
class ReplaySettings:
    """Defaults: the twin's own (world scanner defaults, the robot's estimator defaults)."""

    reflector_threshold: float = IntensityModel().threshold
    range_sigma_m: float = ScannerConfig().range_sigma_m
    repeat_count: int = REPEAT_COUNT
    map_sigma_m: float = EstimatorConfig().map_sigma_m
    odom_period_s: float | None = None
    min_range_m: float = DetectionConfig().min_range_m
    max_range_m: float = DetectionConfig().max_range_m

    def estimator_config(self, landmarks: LandmarkMap) -> EstimatorConfig:
        """The estimator the live mission ran (``twin.world.localization.localizer_config`` of
        a world without imperfections), from these settings and the map."""
        base = EstimatorConfig(map_sigma_m=self.map_sigma_m)
        loc = base.localizer
        det = replace(loc.detection, diameter_m=float(np.median(landmarks.diameter_m)),
                      range_sigma_m=self.range_sigma_m, min_range_m=self.min_range_m,
                      max_range_m=self.max_range_m)
        return replace(base, localizer=replace(loc, detection=det,
                                               repeat_count=self.repeat_count))

    def to_yaml(self) -> str:
        return yaml.safe_dump({k: v for k, v in asdict(self).items() if v is not None},
                              sort_keys=True)


@dataclass(frozen=True)
class Calibration:
    settings: ReplaySettings = field(default_factory=ReplaySettings)
    mounts: tuple[ScannerExtrinsics, ...] = ()
    topics: dict[str, str] = field(default_factory=dict)  # scanner -> LaserScan topic


def read_settings(node: Node, base: ReplaySettings) -> ReplaySettings:
    """``base`` with the keys ``node`` has (validated)."""
    period = node.opt_num("odom_period_s", lo=0.0, lo_open=True)
    return ReplaySettings(
        reflector_threshold=node.num("reflector_threshold", base.reflector_threshold, lo=0.0),
        range_sigma_m=node.num("range_sigma_m", base.range_sigma_m, lo=0.0, lo_open=True),
        repeat_count=node.integer("repeat_count", base.repeat_count, lo=1),
        map_sigma_m=node.num("map_sigma_m", base.map_sigma_m, lo=0.0, lo_open=True),
        odom_period_s=base.odom_period_s if period is None else period,
        min_range_m=node.num("min_range_m", base.min_range_m, lo=0.0),
        max_range_m=node.num("max_range_m", base.max_range_m, lo=0.0, lo_open=True))


def settings_from_text(source: str, text: str, base: ReplaySettings) -> ReplaySettings:
    """Settings from the YAML a twin recording keeps in its metadata."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    return read_settings(Node(source, "", data, _KEYS), base)


def load_calibration(path: str | Path, base: ReplaySettings) -> Calibration:
    src = str(path)
    root = Node(src, "", load_yaml(path), (*_KEYS, "scanners"))
    mounts: list[ScannerExtrinsics] = []
    topics: dict[str, str] = {}
    for key, raw in root.items("scanners", []):
        n = Node(src, key, raw, ("name", "mount", "topic"))
        name = n.text("name")
        if any(m.name == name for m in mounts):
            raise n.error("name", f"a unique scanner name ({name!r} repeats)")
        x, y, yaw = n.vec("mount", 3)
        mounts.append(ScannerExtrinsics(name, (x, y, yaw)))
        if n.has("topic"):
            topics[name] = n.text("topic")
    return Calibration(read_settings(root, base), tuple(mounts), topics)


def settings_dict(s: ReplaySettings) -> dict[str, Any]:
    return asdict(s)
