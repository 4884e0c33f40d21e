"""Frames, topics and units of twin's ROS bags (REP-103 / REP-105), and the stamp and
quaternion conversions every bag module shares.

Frames: ``world`` (the simulation's truth frame) -> ``map`` (identity: the twin's reflector map
is surveyed in world coordinates) -> ``odom`` (dead-reckoned from the wheel odometry, continuous,
drifts) -> ``base_link`` (platform centre on the floor, x forward, y left, z up); one frame per
scanner named after its body (``scanner_front_left`` ...), a child of ``base_link``; the truth
is a separate ``world -> base_link_truth``.

Stamps are simulation time: integer nanoseconds from the start of the mission, plus an
optional epoch (``RecordConfig.epoch_ns``, ``--bag-epoch``; default 0, the 1970 epoch), the
same on every header, as the bag's log time and on ``/clock``.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

FRAME_WORLD = "world"
FRAME_MAP = "map"
FRAME_ODOM = "odom"
FRAME_BASE = "base_link"
FRAME_TRUTH = "base_link_truth"

TOPIC_ODOM = "/odom"
TOPIC_IMU = "/imu"
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_ESTIMATE = "/pose_estimate"
TOPIC_TRUTH = "/ground_truth/pose"
TOPIC_REFLECTORS = "/reflectors"
TOPIC_DETECTIONS = "/detections"
TOPIC_WALLS = "/walls"
TOPIC_EVENTS = "/events"
TOPIC_CLOCK = "/clock"

# metadata.yaml custom_data key holding the estimator settings of a twin recording (YAML)
CUSTOM_KEY = "twin"


def scan_topic(scanner: str) -> str:
    """LaserScan topic of a scanner: ``/<scanner body name>/scan``."""
    return f"/{scanner}/scan"


def stamp_ns(t_s: float) -> int:
    """Simulation seconds -> integer nanoseconds (the bag's clock)."""
    return int(round(t_s * 1e9))


def epoch_ns(text: str) -> int:
    """An ISO 8601 UTC time (``2026-12-22T10:00:00Z``, or with an offset) as nanoseconds since
    1970-01-01 (the stamp of the mission's start); ValueError when it is none."""
    t = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    if t.tzinfo is None:
        raise ValueError("no time zone (end with Z for UTC)")
    d = t - datetime(1970, 1, 1, tzinfo=UTC)
    s = d.days * 86_400 + d.seconds
    if not 0 <= s < 2**31 - 86_400 * 366:  # builtin_interfaces/Time.sec is an int32
        raise ValueError("outside 1970..2037 (a ROS 2 stamp's sec is a 32-bit integer)")
    return s * 1_000_000_000 + d.microseconds * 1000


def split_ns(ns: int) -> tuple[int, int]:
    """Nanoseconds -> (sec, nanosec) of builtin_interfaces/Time."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation about +z."""
    h = 0.5 * yaw_rad
    return 0.0, 0.0, math.sin(h), math.cos(h)


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about +z) of a quaternion; roll and pitch are ignored."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
