"""``BagRecorder``: a :class:`MissionObserver` writing the mission as a ROS 2 bag (MCAP).

Topics (see :mod:`twin.ros.conventions` and the README): one ``sensor_msgs/LaserScan`` per
scanner and scan instant on ``/<scanner>/scan``; ``/odom`` (``nav_msgs/Odometry``, the measured
base-frame twist and its dead-reckoned pose in ``odom``) and ``/imu`` (gyro) each control tick;
``/tf`` with ``map->odom`` (from the latest estimate), ``odom->base_link`` and the truth
``world->base_link_truth``; ``/tf_static`` with ``world->map`` and the scanner mounts;
``/pose_estimate`` after every estimator update; ``/ground_truth/pose``; ``/reflectors``,
``/detections`` and ``/walls`` as ``visualization_msgs/MarkerArray``; ``/events`` (station
events as JSON in ``std_msgs/String``). Bag time = header stamps = simulation time.

The estimator settings a replay needs to reproduce the mission go into the bag's
``metadata.yaml`` ``custom_data["twin"]`` (YAML, see :mod:`twin.ros.settings`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as QT
from rosbags.rosbag2 import StoragePlugin, Writer

from twin.core.detection import DetectionConfig, detect_batch
from twin.core.geometry import compose, inverse
from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan, ScannerExtrinsics
from twin.mission.config import MissionConfig
from twin.mission.observer import FloatArray, MissionObserver
from twin.ros import conventions as C
from twin.ros import messages as M
from twin.ros.settings import ReplaySettings
from twin.ros.ticks import EstimateMessages, ScanMessages, TickMessages
from twin.world.localization import MIN_DETECTION_RANGE_M
from twin.world.schema import ScannerConfig, World

# latched like a static transform publisher, so `ros2 bag play` re-delivers it to late joiners
_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               QT(0, 0), QT(0, 0), QosLiveliness.AUTOMATIC, QT(0, 0), False)
REFLECTOR_MARKER_HEIGHT_M = 1.0  # display only (assumption: the paper's reflector posts)
WALL_MARKER_COLOR = (0.6, 0.6, 0.6, 0.8)


@dataclass(frozen=True)
class RecordConfig:
    """What goes into the bag besides the sensor data.

    ``detections_hz``: rate of the ``/detections`` markers (the detection is run again for
    display, so it is decimated; assumption: 10 Hz is smooth enough for a 3D view).
    """

    scanner: ScannerConfig
    settings: ReplaySettings
    gyro_sigma_rad_s: float = 0.0
    detections_hz: float = 10.0


class BagRecorder(MissionObserver):
    """Write one mission to ``path`` (a new rosbag2 directory, MCAP storage)."""

    def __init__(self, path: str | Path, config: RecordConfig, world: World | None = None
                 ) -> None:
        self.path = Path(path)
        self.cfg = config
        self.world = world
        self.writer: Writer | None = None
        self.conn: dict[str, Any] = {}
        self.T_odom_base = (0.0, 0.0, 0.0)
        self.T_map_odom: tuple[float, float, float] | None = None
        self.det_cfg: DetectionConfig | None = None
        self.next_det = 0.0
        self.odom_period_s: float | None = None
        self.n_messages = 0
        self.ticks = TickMessages(config.gyro_sigma_rad_s)
        self.scan_msgs: dict[str, ScanMessages] = {}
        self.estimate_msgs = EstimateMessages()

    # -- writing -----------------------------------------------------------------------
    def _add(self, topic: str, msgtype: str, latched: bool = False) -> None:
        assert self.writer is not None
        self.conn[topic] = self.writer.add_connection(
            topic, msgtype, typestore=M.TYPESTORE,
            offered_qos_profiles=[_LATCHED] if latched else [])

    def _write(self, topic: str, ns: int, msg: Any) -> None:
        c = self.conn[topic]
        self._write_raw(topic, ns, M.TYPESTORE.serialize_cdr(msg, c.msgtype))

    def _write_raw(self, topic: str, ns: int, data: bytes | memoryview) -> None:
        assert self.writer is not None
        self.writer.write(self.conn[topic], ns, data)
        self.n_messages += 1

    # -- observer ----------------------------------------------------------------------
    def on_start(self, t_s: float, landmarks: LandmarkMap,
                 extrinsics: Sequence[ScannerExtrinsics]) -> None:
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        for e in extrinsics:
            self._add(C.scan_topic(e.name), M.LASER_SCAN)
        for topic, typ in ((C.TOPIC_ODOM, M.ODOMETRY), (C.TOPIC_IMU, M.IMU),
                           (C.TOPIC_TF, M.TF_MESSAGE), (C.TOPIC_ESTIMATE, M.POSE_COV),
                           (C.TOPIC_TRUTH, M.POSE), (C.TOPIC_DETECTIONS, M.MARKER_ARRAY),
                           (C.TOPIC_WALLS, M.MARKER_ARRAY), (C.TOPIC_EVENTS, M.STRING)):
            self._add(topic, typ)
        self._add(C.TOPIC_TF_STATIC, M.TF_MESSAGE, latched=True)
        self._add(C.TOPIC_REFLECTORS, M.MARKER_ARRAY, latched=True)
        ns = C.stamp_ns(t_s)
        static = [M.transform(ns, C.FRAME_WORLD, C.FRAME_MAP, (0.0, 0.0, 0.0))]
        static += [M.transform(ns, C.FRAME_BASE, e.name, e.T_base_scanner) for e in extrinsics]
        self._write(C.TOPIC_TF_STATIC, ns, M.tf_message(static))
        self._write(C.TOPIC_REFLECTORS, ns, self._reflector_markers(ns, landmarks))
        self.det_cfg = DetectionConfig(diameter_m=float(np.mean(landmarks.diameter_m)),
                                       range_sigma_m=self.cfg.settings.range_sigma_m)

    def on_odometry(self, t_s: float, v_xy_base_m_s: tuple[float, float], wz_rad_s: float,
                    dt_s: float) -> None:
        ns = C.stamp_ns(t_s)
        self.odom_period_s = dt_s
        x, y, yaw = self.T_odom_base  # dead reckoning, the motion model of ekf.predict_step
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy = v_xy_base_m_s
        yaw = (yaw + wz_rad_s * dt_s + math.pi) % (2.0 * math.pi) - math.pi
        self.T_odom_base = (x + (c * vx - s * vy) * dt_s, y + (s * vx + c * vy) * dt_s, yaw)
        self._write_raw(C.TOPIC_ODOM, ns,
                        self.ticks.odometry(ns, self.T_odom_base, v_xy_base_m_s, wz_rad_s))
        self._write_raw(C.TOPIC_IMU, ns, self.ticks.gyro(ns, wz_rad_s))

    def on_truth(self, t_s: float, pose_world: FloatArray) -> None:
        ns = C.stamp_ns(t_s)
        T = (float(pose_world[0]), float(pose_world[1]), float(pose_world[2]))
        self._write_raw(C.TOPIC_TF, ns,
                        self.ticks.transforms(ns, self.T_odom_base, T, self.T_map_odom))
        self._write_raw(C.TOPIC_TRUTH, ns, self.ticks.truth_pose(ns, T))

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        ns = C.stamp_ns(t_s)
        sc = self.cfg.scanner
        for s in scans:
            t = self.scan_msgs.get(s.scanner)
            if t is None or t.n != s.angles_rad.shape[0]:
                t = self.scan_msgs[s.scanner] = ScanMessages(s, sc.rate_hz, sc.range_min_m,
                                                             sc.range_max_m)
            self._write_raw(C.scan_topic(s.scanner), ns, t.serialize(ns, s))
        if t_s + 1e-9 >= self.next_det and self.det_cfg is not None:
            self.next_det = t_s + 1.0 / self.cfg.detections_hz
            self._write(C.TOPIC_DETECTIONS, ns, self._detection_markers(ns, scans))

    def on_estimate(self, t_s: float, pose_map: FloatArray, cov: FloatArray, status: str) -> None:
        ns = C.stamp_ns(t_s)
        T = compose(pose_map, inverse(self.T_odom_base))
        self.T_map_odom = (float(T[0]), float(T[1]), float(T[2]))
        self._write_raw(C.TOPIC_ESTIMATE, ns, self.estimate_msgs.serialize(ns, pose_map, cov))

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        ns = C.stamp_ns(t_s)
        self._write(C.TOPIC_EVENTS, ns, M.string(M.event_text(station, kind, detail)))
        if kind == "printed" and self.world is not None:
            self._write(C.TOPIC_WALLS, ns, self._wall_markers(ns, station))

    def on_finish(self, t_s: float) -> None:
        if self.writer is None:
            return
        s = self.cfg.settings
        if self.odom_period_s is not None:
            s = ReplaySettings(**{**s.__dict__, "odom_period_s": self.odom_period_s})
        self.writer.set_custom_data(C.CUSTOM_KEY, s.to_yaml())
        self.writer.close()
        self.writer = None

    # -- markers -----------------------------------------------------------------------
    def _reflector_markers(self, ns: int, lm: LandmarkMap) -> Any:
        h = REFLECTOR_MARKER_HEIGHT_M
        ms = []
        for i, (rid, xy, d) in enumerate(zip(lm.ids, lm.xy_m, lm.diameter_m, strict=True)):
            T = (float(xy[0]), float(xy[1]), 0.0)
            ms.append(M.marker(ns, C.FRAME_MAP, "reflectors", i, M.MARKER_CYLINDER, T,
                               (float(d), float(d), h), M.color(1.0, 0.85, 0.0), 0.5 * h))
            ms.append(M.marker(ns, C.FRAME_MAP, "reflector_ids", i, M.MARKER_TEXT, T,
                               (0.2, 0.2, 0.2), M.color(1.0, 1.0, 1.0), h + 0.15, text=rid))
        return M.marker_array(ms)

    def _detection_markers(self, ns: int, scans: Sequence[Scan]) -> Any:
        assert self.det_cfg is not None
        b = detect_batch(scans, self.det_cfg)
        ms = []
        for k, s in enumerate(scans):
            pts = [(float(p[0]), float(p[1]), 0.0) for p in b.centre_scanner_m[b.scan_index == k]]
            d = self.det_cfg.diameter_m
            ms.append(M.marker(ns, s.scanner, "detections", k, M.MARKER_SPHERE_LIST,
                               (0.0, 0.0, 0.0), (2 * d, 2 * d, 2 * d), M.color(0.1, 1.0, 0.2),
                               points=pts, lifetime_s=2.0 / self.cfg.detections_hz))
        return M.marker_array(ms)

    def _wall_markers(self, ns: int, station: str) -> Any:
        """The printed unit's walls where they were meant to stand (nominal, map frame)."""
        assert self.world is not None
        w = self.world
        uid = w.station(station).unit
        ms = []
        k = 0
        unit = w.unit(uid)
        t, h = unit.wall_thickness_m(w.walls), unit.wall_height_m(w.walls)
        for poly in unit.geometry.polylines:
            P = np.asarray(poly, float)
            for a, b in zip(P[:-1], P[1:], strict=True):
                d = b - a
                T = (float(0.5 * (a[0] + b[0])), float(0.5 * (a[1] + b[1])),
                     math.atan2(float(d[1]), float(d[0])))
                ms.append(M.marker(ns, C.FRAME_MAP, f"walls/{uid}", k, M.MARKER_CUBE, T,
                                   (float(np.hypot(*d)) + t, t, h),
                                   M.color(*WALL_MARKER_COLOR), 0.5 * h))
                k += 1
        return M.marker_array(ms)


def mission_recorder(path: str | Path, world: World, config: MissionConfig) -> BagRecorder:
    """A recorder for a mission of ``world`` (the mission's world, beams overridden) run with
    ``config``, with the settings a replay needs to reproduce the mission's estimator."""
    sc = world.scanner
    settings = ReplaySettings(reflector_threshold=sc.intensity.threshold,
                              range_sigma_m=sc.range_sigma_m, repeat_count=config.repeat_count,
                              map_sigma_m=config.estimator.map_sigma_m,
                              min_range_m=max(sc.range_min_m, MIN_DETECTION_RANGE_M),
                              max_range_m=sc.range_max_m)
    return BagRecorder(path, RecordConfig(sc, settings, config.gyro.sigma_rad_s), world)
