"""Standard ROS 2 messages of a twin recording, built with the ``rosbags`` type store.

Only message types of the ROS 2 core interfaces are used (``sensor_msgs``, ``nav_msgs``,
``geometry_msgs``, ``tf2_msgs``, ``visualization_msgs``, ``std_msgs``). Planar poses
``(x_m, y_m, yaw_rad)`` become 3D poses with z = 0 and a rotation about +z.

LaserScan fields follow the Pepperl+Fuchs R2000 ROS driver (``pepperl_fuchs_r2000``,
``r2000_node``): ``angle_increment = 2 pi / n``, ``scan_time = 1 / scan frequency``,
``time_increment = scan_time / n`` (one full turn spread over the n samples; the driver
hard-codes a 35 Hz turn there, we use the real rate), ranges in float32 metres from whole
millimetres, ``intensities`` the raw echo amplitude (32..4095), and ``range_min``/``range_max``
the scanner's configured limits (the driver writes its 0..60 m datasheet span). Where the beam
has no return the range is +inf and the intensity 0 (REP-117). Our emulated scanner's first beam
is along its +x axis, so ``angle_min = 0`` (the driver's is -pi): replay handles either.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from twin.core.scan import Scan
from twin.ros.conventions import split_ns, yaw_quaternion

FloatArray = NDArray[np.float64]
Pose2 = Sequence[float] | FloatArray  # (x_m, y_m, yaw_rad)

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
_T = TYPESTORE.types

LASER_SCAN = "sensor_msgs/msg/LaserScan"
IMU = "sensor_msgs/msg/Imu"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
POSE_COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
POSE = "geometry_msgs/msg/PoseStamped"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
STRING = "std_msgs/msg/String"
CLOCK = "rosgraph_msgs/msg/Clock"

_Time = _T["builtin_interfaces/msg/Time"]
_Duration = _T["builtin_interfaces/msg/Duration"]
_Header = _T["std_msgs/msg/Header"]
_Vector3 = _T["geometry_msgs/msg/Vector3"]
_Point = _T["geometry_msgs/msg/Point"]
_Quat = _T["geometry_msgs/msg/Quaternion"]
_Pose = _T["geometry_msgs/msg/Pose"]
_Transform = _T["geometry_msgs/msg/Transform"]
_ColorRGBA = _T["std_msgs/msg/ColorRGBA"]
_ZERO9 = np.zeros(9)
_NO_ORIENTATION = np.array([-1.0] + [0.0] * 8)  # Imu: "-1 in element 0: no estimate"


def header(ns: int, frame: str) -> Any:
    sec, nsec = split_ns(ns)
    return header_at(sec, nsec, frame)


def header_at(sec: int, nsec: int, frame: str) -> Any:
    return _Header(stamp=_Time(sec=sec, nanosec=nsec), frame_id=frame)


def quaternion(qz: float, qw: float) -> Any:
    """A rotation about +z from its (z, w) components."""
    return _Quat(x=0.0, y=0.0, z=qz, w=qw)


def point(x: float, y: float) -> Any:
    return _Point(x=x, y=y, z=0.0)


def vector(x: float, y: float, z: float) -> Any:
    return _Vector3(x=x, y=y, z=z)


def pose3(T: Pose2, z_m: float = 0.0) -> Any:
    qx, qy, qz, qw = yaw_quaternion(float(T[2]))
    return _Pose(position=_Point(x=float(T[0]), y=float(T[1]), z=z_m),
                 orientation=_Quat(x=qx, y=qy, z=qz, w=qw))


def transform(ns: int, parent: str, child: str, T: Pose2, z_m: float = 0.0) -> Any:
    """A planar transform (x, y, yaw) lifted by ``z_m`` (roll = pitch = 0)."""
    qx, qy, qz, qw = yaw_quaternion(float(T[2]))
    return _T["geometry_msgs/msg/TransformStamped"](
        header=header(ns, parent), child_frame_id=child,
        transform=_Transform(translation=_Vector3(x=float(T[0]), y=float(T[1]), z=z_m),
                             rotation=_Quat(x=qx, y=qy, z=qz, w=qw)))


def tf_message(transforms: Sequence[Any]) -> Any:
    return _T[TF_MESSAGE](transforms=list(transforms))


def cov6(cov3: FloatArray) -> FloatArray:
    """3x3 covariance of (x, y, yaw) -> the row-major 6x6 of (x, y, z, roll, pitch, yaw)."""
    c = np.zeros((6, 6))
    idx = np.array([0, 1, 5])
    c[np.ix_(idx, idx)] = np.asarray(cov3, float)
    return c.ravel()


def cov3(cov36: Pose2) -> FloatArray:
    """Inverse of :func:`cov6`."""
    c = np.asarray(cov36, float).reshape(6, 6)
    idx = np.array([0, 1, 5])
    return np.asarray(c[np.ix_(idx, idx)])


def laser_scan(scan: Scan, ns: int, rate_hz: float, range_min_m: float,
               range_max_m: float) -> Any:
    """One scan as ``sensor_msgs/LaserScan`` (fields as the R2000 driver fills them)."""
    n = scan.angles_rad.shape[0]
    inc = 2.0 * np.pi / n
    ranges = scan.ranges_m.astype(np.float32)
    ranges[~np.isfinite(ranges)] = np.inf
    inten = np.nan_to_num(scan.intensity, nan=0.0).astype(np.float32)
    scan_time = 1.0 / rate_hz
    return _T[LASER_SCAN](
        header=header(ns, scan.scanner), angle_min=float(scan.angles_rad[0]) % (2.0 * np.pi),
        angle_max=float(scan.angles_rad[0]) % (2.0 * np.pi) + (n - 1) * inc,
        angle_increment=inc, time_increment=scan_time / n, scan_time=scan_time,
        range_min=range_min_m, range_max=range_max_m, ranges=ranges, intensities=inten)


def odometry(ns: int, T_odom_base: Pose2, v_xy_base: tuple[float, float],
             wz_rad_s: float, frame: str, child: str, pose_cov3: FloatArray | None = None,
             twist_var3: Sequence[float] = (0.0, 0.0, 0.0)) -> Any:
    """Wheel odometry: the dead-reckoned pose in ``odom`` and the base-frame twist, with the
    3x3 (x, y, yaw) pose covariance and the (vx, vy, wz) twist variances (:func:`cov6`)."""
    twist = _T["geometry_msgs/msg/Twist"](
        linear=_Vector3(x=float(v_xy_base[0]), y=float(v_xy_base[1]), z=0.0),
        angular=_Vector3(x=0.0, y=0.0, z=float(wz_rad_s)))
    pc = cov6(np.zeros((3, 3)) if pose_cov3 is None else pose_cov3)
    tc = cov6(np.diag(np.asarray(twist_var3, float)))
    return _T[ODOMETRY](
        header=header(ns, frame), child_frame_id=child,
        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=pose3(T_odom_base), covariance=pc),
        twist=_T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=tc))


def clock(ns: int) -> Any:
    """``rosgraph_msgs/Clock``: the time every stamp of the bag is in."""
    sec, nsec = split_ns(ns)
    return _T[CLOCK](clock=_Time(sec=sec, nanosec=nsec))


def imu(ns: int, wz_rad_s: float, frame: str, gyro_sigma_rad_s: float) -> Any:
    return imu_msg(header(ns, frame), wz_rad_s, gyro_sigma_rad_s)


def imu_msg(hdr: Any, wz_rad_s: float, gyro_sigma_rad_s: float) -> Any:
    """Gyro yaw rate; no orientation, no accelerometer (element 0 of those covariances -1)."""
    gcov = np.zeros(9)
    gcov[8] = gyro_sigma_rad_s ** 2
    return _T[IMU](header=hdr, orientation=_Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                   orientation_covariance=_NO_ORIENTATION,
                   angular_velocity=_Vector3(x=0.0, y=0.0, z=float(wz_rad_s)),
                   angular_velocity_covariance=gcov,
                   linear_acceleration=_Vector3(x=0.0, y=0.0, z=0.0),
                   linear_acceleration_covariance=_NO_ORIENTATION)


def pose_with_cov(ns: int, frame: str, T: Pose2, cov: FloatArray) -> Any:
    cov = np.asarray(cov, float)
    c = cov6(cov) if np.all(np.isfinite(cov)) else np.full(36, -1.0)
    return _T[POSE_COV](header=header(ns, frame),
                        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=pose3(T),
                                                                         covariance=c))


def pose_stamped(ns: int, frame: str, T: Pose2) -> Any:
    return _T[POSE](header=header(ns, frame), pose=pose3(T))


def string(text: str) -> Any:
    return _T[STRING](data=text)


def event_text(station: str, kind: str, detail: str) -> str:
    """Station events are JSON objects in ``std_msgs/String`` (readable and parseable)."""
    return json.dumps({"station": station, "kind": kind, "detail": detail})


def color(r: float, g: float, b: float, a: float = 1.0) -> Any:
    return _ColorRGBA(r=r, g=g, b=b, a=a)


MARKER_CUBE, MARKER_SPHERE, MARKER_CYLINDER, MARKER_LINE_LIST = 1, 2, 3, 5
MARKER_CUBE_LIST, MARKER_SPHERE_LIST, MARKER_TEXT = 6, 7, 9
ACTION_ADD, ACTION_DELETEALL = 0, 3


def marker(ns: int, frame: str, namespace: str, mid: int, kind: int, T: Pose2,
           scale: tuple[float, float, float], rgba: Any, *, z_m: float = 0.0,
           points: Sequence[tuple[float, float, float]] = (), text: str = "",
           lifetime_s: float = 0.0) -> Any:
    p = pose3(T, z_m)
    life_ns = int(round(lifetime_s * 1e9))
    return _T["visualization_msgs/msg/Marker"](
        header=header(ns, frame), ns=namespace, id=mid, type=kind, action=ACTION_ADD, pose=p,
        scale=_Vector3(x=scale[0], y=scale[1], z=scale[2]), color=rgba,
        lifetime=_Duration(sec=life_ns // 1_000_000_000, nanosec=life_ns % 1_000_000_000),
        frame_locked=False, points=[_Point(x=x, y=y, z=z) for x, y, z in points], colors=[],
        texture_resource="", texture=_T["sensor_msgs/msg/CompressedImage"](
            header=header(ns, frame), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text=text, mesh_resource="",
        mesh_file=_T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


def marker_array(markers: Sequence[Any]) -> Any:
    return _T[MARKER_ARRAY](markers=list(markers))
