"""Planar (SE(2)) helpers shared by the estimation core.

Poses are ``(x_m, y_m, yaw_rad)`` arrays. ``T_a_b`` maps coordinates in frame b to frame a.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
XY = TypeVar("XY", float, FloatArray)  # Python floats (hot path) or arrays, elementwise


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap angles to [-pi, pi)."""
    a = np.asarray(angle_rad, dtype=float)
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi)


def wrap_angle_float(angle_rad: float) -> float:
    """:func:`wrap_angle` of one Python float (the same floored modulo, no array round trip)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def rot2(yaw_rad: float) -> FloatArray:
    """2x2 rotation matrix of a planar heading."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)  # the same values as np.cos on a float
    return np.array([[c, -s], [s, c]])


def rotate_xy(yaw_rad: float, x: XY, y: XY) -> tuple[XY, XY]:
    """``rot2(yaw) @ (x, y)`` elementwise (body -> world; floats on the control-rate path)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * x - s * y, s * x + c * y


def unrotate_xy(yaw_rad: float, x: XY, y: XY) -> tuple[XY, XY]:
    """``rot2(yaw).T @ (x, y)`` elementwise (world -> body)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * x + s * y, -s * x + c * y


def compose(T_a_b: ArrayLike, T_b_c: ArrayLike) -> FloatArray:
    """Pose composition ``T_a_c = T_a_b * T_b_c``."""
    ab = np.asarray(T_a_b, dtype=float)
    bc = np.asarray(T_b_c, dtype=float)
    xy = ab[:2] + rot2(float(ab[2])) @ bc[:2]
    return np.array([xy[0], xy[1], float(wrap_angle(ab[2] + bc[2]))])


def inverse(T_a_b: ArrayLike) -> FloatArray:
    """Inverse pose ``T_b_a``."""
    ab = np.asarray(T_a_b, dtype=float)
    R = rot2(float(ab[2]))
    xy = -R.T @ ab[:2]
    return np.array([xy[0], xy[1], float(wrap_angle(-ab[2]))])


def transform_points(T_a_b: ArrayLike, points_b: ArrayLike) -> FloatArray:
    """Map (n, 2) points from frame b to frame a."""
    ab = np.asarray(T_a_b, dtype=float)
    p = np.asarray(points_b, dtype=float)
    if p.ndim == 1:
        p = p.reshape(1, -1)
    return np.asarray(p @ rot2(float(ab[2])).T + ab[:2])


def transform_points_many(T_a_b: ArrayLike, points_b: ArrayLike) -> FloatArray:
    """(c, 3) poses applied to the same (n, 2) points -> (c, n, 2)."""
    T = np.asarray(T_a_b, dtype=float).reshape(-1, 3)
    pts = np.asarray(points_b, dtype=float).reshape(-1, 2)
    c, s = np.cos(T[:, 2])[:, None], np.sin(T[:, 2])[:, None]
    return np.stack([c * pts[:, 0] - s * pts[:, 1] + T[:, :1],
                     s * pts[:, 0] + c * pts[:, 1] + T[:, 1:2]], axis=2)


def circular_mean(angles_rad: ArrayLike, weights: ArrayLike | None = None) -> float:
    """Mean direction of angles, never wrapping wrongly (used for Eq. 23)."""
    a = np.asarray(angles_rad, dtype=float)
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float)
    return float(np.arctan2(np.sum(w * np.sin(a)), np.sum(w * np.cos(a))))
