"""The recorder's frequent messages through :class:`~twin.ros.fastcdr.CdrTemplate`: odometry
(with its covariances), IMU, /tf, /clock and truth per control tick, LaserScans and the
estimate per scan instant. The bytes are those ``twin.ros.messages`` would give (checked in
``tests/test_ros_bag.py`` and ``tests/test_ros_bag_fields.py``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from twin.core.scan import Scan
from twin.ros import conventions as C
from twin.ros import messages as M
from twin.ros.fastcdr import CdrTemplate, float32_array_offset

Pose = tuple[float, float, float]
_T = M.TYPESTORE.types


def _pose(f: list[float], k: int) -> Any:
    return _T["geometry_msgs/msg/Pose"](position=M.point(f[k], f[k + 1]),
                                        orientation=M.quaternion(f[k + 2], f[k + 3]))


_COV_IDX = (0, 1, 5)  # x, y, yaw rows/columns of a 6x6 pose (or twist) covariance


def _cov36(f: list[float], k: int) -> Any:
    """The 6x6 of the row-major 3x3 at ``f[k:k + 9]`` (``messages.cov6`` on floats)."""
    c = np.zeros(36)
    for a in range(3):
        for b in range(3):
            c[6 * _COV_IDX[a] + _COV_IDX[b]] = f[k + 3 * a + b]
    return c


def _odometry(f: list[float], i: list[int]) -> Any:
    tw = np.zeros(36)
    for a in range(3):
        tw[7 * _COV_IDX[a]] = f[16 + a]
    return _T[M.ODOMETRY](
        header=M.header_at(i[0], i[1], C.FRAME_ODOM), child_frame_id=C.FRAME_BASE,
        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(f, 0),
                                                         covariance=_cov36(f, 7)),
        twist=_T["geometry_msgs/msg/TwistWithCovariance"](
            twist=_T["geometry_msgs/msg/Twist"](linear=M.vector(f[4], f[5], 0.0),
                                                angular=M.vector(0.0, 0.0, f[6])),
            covariance=tw))


def _transform(f: list[float], i: list[int], k: int, parent: str, child: str) -> Any:
    return _T["geometry_msgs/msg/TransformStamped"](
        header=M.header_at(i[2 * k], i[2 * k + 1], parent), child_frame_id=child,
        transform=_T["geometry_msgs/msg/Transform"](
            translation=M.vector(f[4 * k], f[4 * k + 1], 0.0),
            rotation=M.quaternion(f[4 * k + 2], f[4 * k + 3])))


_TF_FRAMES = ((C.FRAME_ODOM, C.FRAME_BASE), (C.FRAME_WORLD, C.FRAME_TRUTH),
              (C.FRAME_MAP, C.FRAME_ODOM))


def _tf(n: int) -> Any:
    def make(f: list[float], i: list[int]) -> Any:
        return M.tf_message([_transform(f, i, k, *_TF_FRAMES[k]) for k in range(n)])
    return make


def _parts(T: Pose) -> list[float]:
    h = 0.5 * T[2]
    return [float(T[0]), float(T[1]), math.sin(h), math.cos(h)]


class TickMessages:
    """Serialized per-tick messages; stamps in ns."""

    def __init__(self, gyro_sigma_rad_s: float) -> None:
        self.odom = CdrTemplate(M.ODOMETRY, _odometry, 19, 2)
        self.clock_tpl = CdrTemplate(M.CLOCK, lambda f, i: _T[M.CLOCK](
            clock=_T["builtin_interfaces/msg/Time"](sec=i[0], nanosec=i[1])), 0, 2)
        self.imu = CdrTemplate(M.IMU, lambda f, i: M.imu_msg(
            M.header_at(i[0], i[1], C.FRAME_BASE), f[0], gyro_sigma_rad_s), 1, 2)
        self.tf = {n: CdrTemplate(M.TF_MESSAGE, _tf(n), 4 * n, 2 * n) for n in (2, 3)}
        self.truth = CdrTemplate(M.POSE, lambda f, i: _T[M.POSE](
            header=M.header_at(i[0], i[1], C.FRAME_WORLD), pose=_pose(f, 0)), 4, 2)

    def odometry(self, ns: int, T_odom_base: Pose, v_xy: tuple[float, float],
                 wz: float, pose_cov: Sequence[float] = (0.0,) * 9,
                 twist_var: Sequence[float] = (0.0,) * 3) -> bytes:
        """``pose_cov``: row-major 3x3 (x, y, yaw); ``twist_var``: (vx, vy, wz) variances."""
        return self.odom.serialize([*_parts(T_odom_base), float(v_xy[0]), float(v_xy[1]),
                                    float(wz), *pose_cov, *twist_var], C.split_ns(ns))

    def clock(self, ns: int) -> bytes:
        return self.clock_tpl.serialize((), C.split_ns(ns))

    def gyro(self, ns: int, wz: float) -> bytes:
        return self.imu.serialize([float(wz)], C.split_ns(ns))

    def transforms(self, ns: int, T_odom_base: Pose, T_world_truth: Pose,
                   T_map_odom: Pose | None) -> bytes:
        poses = [T_odom_base, T_world_truth] + ([T_map_odom] if T_map_odom is not None else [])
        return self.tf[len(poses)].serialize([v for T in poses for v in _parts(T)],
                                             list(C.split_ns(ns)) * len(poses))

    def truth_pose(self, ns: int, T_world_base: Pose) -> bytes:
        return self.truth.serialize(_parts(T_world_base), C.split_ns(ns))


def _estimate(f: list[float], i: list[int]) -> Any:
    return _T[M.POSE_COV](header=M.header_at(i[0], i[1], C.FRAME_MAP),
                          pose=_T["geometry_msgs/msg/PoseWithCovariance"](
                              pose=_pose(f, 0), covariance=_cov36(f, 4)))


class ScanMessages:
    """``sensor_msgs/LaserScan`` of one scanner (fixed beam count) and the estimate."""

    def __init__(self, template_scan: Scan, rate_hz: float, range_min_m: float,
                 range_max_m: float) -> None:
        n = template_scan.angles_rad.shape[0]
        s_r, s_i = _sentinel_first(0), _sentinel_first(1)
        pr, pi = np.full(n, 1.0), np.full(n, 1.0)
        pr[0], pi[0] = s_r, s_i
        scan = Scan(template_scan.scanner, 0.0, template_scan.angles_rad, pr, pi,
                    np.zeros(n, bool), np.zeros(n, bool), np.full(3, np.nan))
        self.n = n
        self.tpl = CdrTemplate(M.LASER_SCAN, lambda f, i: self._with_stamp(
            M.laser_scan(scan, 0, rate_hz, range_min_m, range_max_m), i), 0, 2)
        self.r_off = float32_array_offset(self.tpl.raw, np.float32(s_r), n)
        self.i_off = float32_array_offset(self.tpl.raw, np.float32(s_i), n)

    @staticmethod
    def _with_stamp(msg: Any, i: list[int]) -> Any:
        msg.header = M.header_at(i[0], i[1], msg.header.frame_id)
        return msg

    def serialize(self, ns: int, scan: Scan) -> bytes:
        b = self.tpl.patch((), C.split_ns(ns))
        r = scan.ranges_m.astype(np.float32)
        r[~np.isfinite(r)] = np.inf  # REP-117: no return
        inten = scan.intensity.astype(np.float32)
        inten[np.isnan(inten)] = 0.0
        n4 = 4 * self.n
        b[self.r_off:self.r_off + n4] = r.tobytes()
        b[self.i_off:self.i_off + n4] = inten.tobytes()
        return bytes(b)


def _sentinel_first(k: int) -> float:
    return float(np.frombuffer(bytes([0x5A, 0xA5 + k, 0x3C, 0x4E]), np.float32)[0])


class EstimateMessages:
    def __init__(self) -> None:
        self.tpl = CdrTemplate(M.POSE_COV, _estimate, 13, 2)

    def serialize(self, ns: int, T: Any, cov: Any) -> bytes:
        cov = np.asarray(cov, float)
        if not np.all(np.isfinite(cov)):
            return bytes(M.TYPESTORE.serialize_cdr(M.pose_with_cov(ns, C.FRAME_MAP, T, cov),
                                                   M.POSE_COV))
        return self.tpl.serialize([*_parts((float(T[0]), float(T[1]), float(T[2]))),
                                   *cov.ravel().tolist()], C.split_ns(ns))
