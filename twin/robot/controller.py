"""Omnidirectional base controller on the pose ESTIMATE (never the truth).

Carrot following: the target is the point ``lookahead_m`` further along the path than the
projection of the estimated position; near the goal the carrot is the goal itself and the
commanded speed follows ``v = min(v_max, gain * d, sqrt(2 a d))``. The output is a BODY-frame
twist (vx, vy, wz), rate limited (acceleration limits) from the previous command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import rot2, wrap_angle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ControllerConfig:
    """Base motion limits (body frame) and gains; assumption: a slow site platform (paper 2.3)."""

    max_speed_m_s: float = 0.5
    max_accel_m_s2: float = 0.5
    max_yaw_rate_rad_s: float = 0.3
    max_yaw_accel_rad_s2: float = 0.5
    lookahead_m: float = 0.4
    gain_pos_1_s: float = 1.2  # final approach: v = gain * error
    gain_yaw_1_s: float = 1.5

    def __post_init__(self) -> None:
        for name in ("max_speed_m_s", "max_accel_m_s2", "max_yaw_rate_rad_s",
                     "max_yaw_accel_rad_s2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ControllerConfig.{name} must be > 0")


def _project(path: FloatArray, p: FloatArray) -> tuple[int, float]:
    """Segment index and arc position (from the path start) of p's closest path point."""
    best = (0, 0.0, math.inf)
    s_acc = 0.0
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        d = b - a
        L2 = float(d @ d)
        t = 0.0 if L2 == 0 else float(np.clip((p - a) @ d / L2, 0.0, 1.0))
        dist = float(np.linalg.norm(a + t * d - p))
        if dist < best[2]:
            best = (k, s_acc + t * math.sqrt(L2), dist)
        s_acc += math.sqrt(L2)
    return best[0], best[1]


def point_at(path: FloatArray, s: float) -> FloatArray:
    """Point at arc length s along the polyline (clamped to its ends)."""
    for k in range(len(path) - 1):
        L = float(np.linalg.norm(path[k + 1] - path[k]))
        if s <= L or k == len(path) - 2:
            t = 0.0 if L == 0 else min(max(s / L, 0.0), 1.0)
            return np.asarray(path[k] + t * (path[k + 1] - path[k]))
        s -= L
    return np.asarray(path[-1])


class BaseController:
    """Follows a path of waypoints to a goal heading; ``step`` gives a body-frame twist."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.path = np.zeros((1, 2))
        self.goal_yaw = 0.0
        self.length_m = 0.0
        self.cmd = np.zeros(3)

    def set_path(self, waypoints: FloatArray, goal_yaw_rad: float) -> None:
        self.path = np.asarray(waypoints, float).reshape(-1, 2)
        if len(self.path) == 1:
            self.path = np.vstack([self.path, self.path])
        self.goal_yaw = float(goal_yaw_rad)
        self.length_m = float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))

    def stop(self) -> None:
        self.cmd = np.zeros(3)

    @property
    def moving(self) -> bool:
        return float(np.linalg.norm(self.cmd)) > 1e-6

    def brake(self, dt_s: float) -> FloatArray:
        """The command one tick nearer to standstill, within the acceleration limits."""
        cfg, c = self.config, self.cmd
        lim = cfg.max_accel_m_s2 * dt_s
        n = float(np.linalg.norm(c[:2]))
        c2 = c[:2] * max(0.0, n - lim) / n if n > 0 else c[:2]
        w = float(np.sign(c[2]) * max(0.0, abs(c[2]) - cfg.max_yaw_accel_rad_s2 * dt_s))
        self.cmd = np.array([c2[0], c2[1], w])
        return self.cmd

    def step(self, est: FloatArray, dt_s: float) -> FloatArray:
        """Body-frame twist (vx_m_s, vy_m_s, wz_rad_s) from the estimated pose (x, y, yaw)."""
        cfg = self.config
        p = np.asarray(est[:2], float)
        _, s = _project(self.path, p)
        goal = self.path[-1]
        d_goal = float(np.linalg.norm(goal - p))
        remaining = max(self.length_m - s, d_goal)
        carrot = point_at(self.path, s + cfg.lookahead_m)
        if remaining <= cfg.lookahead_m:
            carrot = goal
        e = carrot - p
        n = float(np.linalg.norm(e))
        speed = min(cfg.max_speed_m_s, cfg.gain_pos_1_s * remaining,
                    math.sqrt(2.0 * cfg.max_accel_m_s2 * remaining))
        v_world = e / n * speed if n > 1e-9 else np.zeros(2)
        e_yaw = float(wrap_angle(self.goal_yaw - est[2]))
        wz = float(np.clip(cfg.gain_yaw_1_s * e_yaw, -cfg.max_yaw_rate_rad_s,
                           cfg.max_yaw_rate_rad_s))
        wz = math.copysign(min(abs(wz), math.sqrt(2.0 * cfg.max_yaw_accel_rad_s2 * abs(e_yaw))),
                           wz)
        v_body = rot2(float(est[2])).T @ v_world
        target = np.array([v_body[0], v_body[1], wz])
        # acceleration limits on the command
        dv = target[:2] - self.cmd[:2]
        dvn = float(np.linalg.norm(dv))
        lim = cfg.max_accel_m_s2 * dt_s
        if dvn > lim:
            dv *= lim / dvn
        dw = float(np.clip(target[2] - self.cmd[2], -cfg.max_yaw_accel_rad_s2 * dt_s,
                           cfg.max_yaw_accel_rad_s2 * dt_s))
        self.cmd = np.array([self.cmd[0] + dv[0], self.cmd[1] + dv[1], self.cmd[2] + dw])
        return self.cmd.copy()
