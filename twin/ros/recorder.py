"""``BagRecorder``: a :class:`MissionObserver` writing the mission as a ROS 2 bag (MCAP, zstd
chunks).

Topics (see :mod:`twin.ros.conventions` and the README): one ``sensor_msgs/LaserScan`` per
scanner and scan instant on ``/<scanner>/scan``; ``/odom`` (``nav_msgs/Odometry``, the measured
base-frame twist and its dead-reckoned pose in ``odom``, with covariances from the odometry
noise model, :mod:`twin.ros.dead_reckoning`), ``/imu`` (gyro) and ``/clock`` each control tick;
``/tf`` with ``map->odom`` (from the latest estimate, once there is a fix), ``odom->base_link``
and the truth ``world->base_link_truth``; ``/tf_static`` with ``world->map`` and the scanner
mounts (at their scan-plane height); ``/pose_estimate`` after every estimator update from the
mission's first fix on (no estimate from before it, no "lost" or "ambiguous" measurement);
``/ground_truth/pose``; ``/reflectors``, ``/detections`` and ``/walls`` as
``visualization_msgs/MarkerArray`` (:mod:`twin.ros.markers`); ``/events`` (station events as
JSON in ``std_msgs/String``). Bag time = header stamps = simulation time (+ an optional epoch).

The estimator settings a replay needs to reproduce the mission go into the bag's
``metadata.yaml`` ``custom_data["twin"]`` (YAML, see :mod:`twin.ros.settings`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.core.detection import DetectionConfig
from twin.core.geometry import compose, inverse
from twin.core.integrity import NO_FIX
from twin.core.landmarks import LandmarkMap
from twin.core.odometry import GyroNoise, OdometryNoise
from twin.core.scan import Scan, ScannerExtrinsics
from twin.robot.observer import FloatArray, MissionObserver
from twin.ros import conventions as C
from twin.ros import messages as M
from twin.ros.bagwriter import BagWriter
from twin.ros.dead_reckoning import DeadReckoning
from twin.ros.markers import detection_markers, reflector_markers, wall_markers
from twin.ros.settings import ReplaySettings
from twin.ros.ticks import EstimateMessages, ScanMessages, TickMessages
from twin.world.schema import ScannerConfig, World

#: the mission's topics besides the scans and the latched ones
_TOPICS = ((C.TOPIC_ODOM, M.ODOMETRY), (C.TOPIC_IMU, M.IMU), (C.TOPIC_TF, M.TF_MESSAGE),
           (C.TOPIC_ESTIMATE, M.POSE_COV), (C.TOPIC_TRUTH, M.POSE),
           (C.TOPIC_DETECTIONS, M.MARKER_ARRAY), (C.TOPIC_WALLS, M.MARKER_ARRAY),
           (C.TOPIC_EVENTS, M.STRING), (C.TOPIC_CLOCK, M.CLOCK))


@dataclass(frozen=True)
class RecordConfig:
    """What goes into the bag besides the sensor data.

    ``detections_hz``: rate of the ``/detections`` markers (the detection is run again for
    display, so it is decimated; assumption: 10 Hz is smooth enough for a 3D view).
    ``odometry``, ``gyro``: the noise the mission's odometry sensor draws from (the ``/odom``
    and ``/imu`` covariances, :mod:`twin.ros.dead_reckoning`). ``epoch_ns``: added to every
    stamp (0: simulation time from the 1970 epoch). ``compress``: MCAP chunks compressed with
    zstd (rosbags' ``CompressionMode.STORAGE``; read by Foxglove, rosbag2, rosbags, mcap).
    """

    scanner: ScannerConfig
    settings: ReplaySettings
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    gyro: GyroNoise = field(default_factory=GyroNoise)
    detections_hz: float = 10.0
    epoch_ns: int = 0
    compress: bool = True


class BagRecorder(MissionObserver):
    """Write one mission to ``path`` (a new rosbag2 directory, MCAP storage)."""

    def __init__(self, path: str | Path, config: RecordConfig, world: World | None = None
                 ) -> None:
        self.bag = BagWriter(path, config.epoch_ns, config.compress)
        self.cfg = config
        self.world = world
        self.odom = DeadReckoning(config.odometry, config.gyro)
        self.T_map_odom: tuple[float, float, float] | None = None
        self.det_cfg: DetectionConfig | None = None
        self.next_det = 0.0
        self.odom_period_s: float | None = None
        self.ticks = TickMessages(config.gyro.sigma_rad_s)
        self.fixed = False  # the mission's first fix seen: estimates mean something from then
        self.scan_msgs: dict[str, ScanMessages] = {}
        self.estimate_msgs = EstimateMessages()

    @property
    def path(self) -> Path:
        return self.bag.path

    @property
    def n_messages(self) -> int:
        return self.bag.n_messages

    def on_mission_start(self, t_s: float, landmarks: LandmarkMap,
                         extrinsics: Sequence[ScannerExtrinsics]) -> None:
        self.bag.open([*((C.scan_topic(e.name), M.LASER_SCAN, False) for e in extrinsics),
                       *((topic, typ, False) for topic, typ in _TOPICS),
                       (C.TOPIC_TF_STATIC, M.TF_MESSAGE, True),
                       (C.TOPIC_REFLECTORS, M.MARKER_ARRAY, True)])
        ns = self.bag.ns(t_s)
        static = [M.transform(ns, C.FRAME_WORLD, C.FRAME_MAP, (0.0, 0.0, 0.0))]
        static += [M.transform(ns, C.FRAME_BASE, e.name, e.T_base_scanner,
                               self._mount_height_m(e.name)) for e in extrinsics]
        self.bag.write(C.TOPIC_TF_STATIC, ns, M.tf_message(static))
        self.bag.write(C.TOPIC_REFLECTORS, ns, reflector_markers(ns, landmarks))
        self.det_cfg = DetectionConfig(diameter_m=float(np.mean(landmarks.diameter_m)),
                                       range_sigma_m=self.cfg.settings.range_sigma_m)

    def on_map(self, t_s: float, landmarks: LandmarkMap) -> None:
        """The refined map (latched ``/reflectors`` again: a viewer shows the latest)."""
        ns = self.bag.ns(t_s)
        self.bag.write(C.TOPIC_REFLECTORS, ns, reflector_markers(ns, landmarks))

    def _mount_height_m(self, scanner: str) -> float:
        """The scan plane's height on ``base_link``: the world's ``scanner.height_m`` (with the
        scanner's own override), the value ``twin.sim.builder`` puts into the MJCF body."""
        sc = self.cfg.scanner if self.world is None else self.world.scanner_for(scanner)
        return float(sc.height_m)

    def on_odometry(self, t_s: float, v_xy_base_m_s: tuple[float, float], wz_rad_s: float,
                    dt_s: float) -> None:
        ns = self.bag.ns(t_s)
        self.odom_period_s = dt_s
        dr = self.odom
        dr.step(v_xy_base_m_s, wz_rad_s, dt_s)
        self.bag.write_raw(C.TOPIC_CLOCK, ns, self.ticks.clock(ns))
        self.bag.write_raw(C.TOPIC_ODOM, ns, self.ticks.odometry(
            ns, dr.pose, v_xy_base_m_s, wz_rad_s, dr.pose_cov, dr.twist_var))
        self.bag.write_raw(C.TOPIC_IMU, ns, self.ticks.gyro(ns, wz_rad_s))

    def on_truth(self, t_s: float, pose_world: FloatArray) -> None:
        ns = self.bag.ns(t_s)
        T = (float(pose_world[0]), float(pose_world[1]), float(pose_world[2]))
        self.bag.write_raw(C.TOPIC_TF, ns,
                        self.ticks.transforms(ns, self.odom.pose, T, self.T_map_odom))
        self.bag.write_raw(C.TOPIC_TRUTH, ns, self.ticks.truth_pose(ns, T))

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        ns = self.bag.ns(t_s)
        sc = self.cfg.scanner
        for s in scans:
            t = self.scan_msgs.get(s.scanner)
            if t is None or t.n != s.angles_rad.shape[0]:
                t = self.scan_msgs[s.scanner] = ScanMessages(s, sc.rate_hz, sc.range_min_m,
                                                             sc.range_max_m)
            self.bag.write_raw(C.scan_topic(s.scanner), ns, t.serialize(ns, s))
        if t_s + 1e-9 >= self.next_det and self.det_cfg is not None:
            self.next_det = t_s + 1.0 / self.cfg.detections_hz
            self.bag.write(C.TOPIC_DETECTIONS, ns, detection_markers(
                ns, scans, self.det_cfg, 2.0 / self.cfg.detections_hz))

    def on_estimate(self, t_s: float, pose_map: FloatArray, cov: FloatArray, status: str) -> None:
        """``/pose_estimate`` and ``map->odom`` from a fix on: a measurement that is no fix
        (:data:`NO_FIX`, the prior echoed) and the filter before the mission's first fix (a
        start guess with a covariance its wrong associations shrank) are not written."""
        if status in NO_FIX or (status == "tracking" and not self.fixed):
            return
        self.fixed = True
        ns = self.bag.ns(t_s)
        T = compose(pose_map, inverse(self.odom.pose))
        self.T_map_odom = (float(T[0]), float(T[1]), float(T[2]))
        self.bag.write_raw(C.TOPIC_ESTIMATE, ns, self.estimate_msgs.serialize(ns, pose_map, cov))

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        ns = self.bag.ns(t_s)
        self.bag.write(C.TOPIC_EVENTS, ns, M.string(M.event_text(station, kind, detail)))
        if kind == "printed" and self.world is not None:
            self.bag.write(C.TOPIC_WALLS, ns, wall_markers(ns, self.world, station))

    def on_mission_end(self, t_s: float) -> None:
        if not self.bag.is_open:
            return
        s = self.cfg.settings
        if self.odom_period_s is not None:
            s = ReplaySettings(**{**s.__dict__, "odom_period_s": self.odom_period_s})
        self.bag.close(s.to_yaml())
