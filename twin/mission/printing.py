"""Printing on arrival (paper section 4.2): print paths in the ESTIMATED base frame.

The robot believes it stands at ``T_map_base_est``; it expresses the unit's nominal print path
(world/map frame) in its base frame with that belief and moves the nozzle along it. The arm is
mounted on the real base, so the wall lands at ``T_true * inv(T_est) * nominal``: a
localization error becomes a misplaced wall (``WallState.set_offset``).

Arm trajectories: joint waypoints every ``spacing_m`` along each layer's path from the arm's IK
(:class:`twin.sim.arm_ik.ArmIK`: the simulator owns the arm model), solved on a private copy of
the robot placed at the ESTIMATED base pose with the nominal world targets, i.e. exactly the
base-frame path. Between waypoints the joints are interpolated linearly, so no IK runs on the
per-step hot path. This module holds no MuJoCo: geometry and trajectory planning only.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import compose, inverse, transform_points
from twin.sim.arm_ik import ArmIK
from twin.world.arm import a1_path_rad, a1_shift_rad
from twin.world.tool_tilt import WallBox, path_tangents, tool_axis, tool_leans
from twin.world.units import resample

FloatArray = NDArray[np.float64]


# -- geometry (pure numpy) ------------------------------------------------------------------
def base_frame_paths(polylines_world: Sequence[FloatArray],
                     T_map_base_est: FloatArray) -> list[FloatArray]:
    """The unit's print path expressed in the base frame the robot believes it has."""
    T_base_map = inverse(T_map_base_est)
    return [transform_points(T_base_map, p) for p in polylines_world]


def print_offset(T_world_base_true: FloatArray, T_map_base_est: FloatArray) -> FloatArray:
    """Rigid misplacement ``T_true * inv(T_est)`` of everything printed from this stand."""
    return compose(T_world_base_true, inverse(T_map_base_est))


def placement_error_m(polylines_world: Sequence[FloatArray], offset: FloatArray,
                      spacing_m: float = 0.02) -> float:
    """Mean distance between the really printed path and the nominal path (point to point)."""
    pts = np.concatenate([resample(p, spacing_m) for p in polylines_world], axis=0)
    return float(np.mean(np.linalg.norm(transform_points(offset, pts) - pts, axis=1)))


def layer_z_m(layer: Any, layer_height_m: float) -> Any:
    """Nozzle height of a layer (an int or an array of them): its mid-height."""
    return (layer + 0.5) * layer_height_m


# -- joint trajectories -------------------------------------------------------------------------
@dataclass(frozen=True)
class ArmTrajectory:
    """Piecewise-linear joint trajectory with the printed path length along it.

    ``t_s`` (n,) from 0, ``q`` (n, 6), ``printed_m`` (n,) path printed so far (all layers),
    ``target_world`` (n, 3) nominal nozzle targets (NaN on travel moves), ``printing`` (n,)
    whether the segment ending at the row deposits material.
    """

    t_s: FloatArray
    q: FloatArray
    printed_m: FloatArray
    target_world: FloatArray
    printing: NDArray[np.bool_]
    n_ik_fail: int
    max_ik_error_m: float
    ik_error_m: FloatArray | None = None  # (n,) each waypoint's IK position error (0: travel)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @cached_property
    def t_list(self) -> list[float]:
        return [float(v) for v in self.t_s]  # bisect on a list: no numpy call per tick

    @cached_property
    def _segments(self) -> tuple[FloatArray, list[float], list[float]]:
        """Per segment: joint velocity (n - 1, 6), printed length at its start and its rate."""
        dt = np.diff(self.t_s)
        rate = np.diff(self.printed_m) / dt
        return np.diff(self.q, axis=0) / dt[:, None], self.printed_m.tolist(), rate.tolist()

    def sample(self, t: float) -> tuple[FloatArray, FloatArray, float, int]:
        """Joint reference, its velocity (read-only), printed length and the segment index at
        time t."""
        k = bisect.bisect_right(self.t_list, t)
        if k <= 0:
            return self.q[0].copy(), np.zeros(6), float(self.printed_m[0]), 0
        if k >= len(self.t_list):
            return self.q[-1].copy(), np.zeros(6), float(self.printed_m[-1]), len(self.t_s) - 1
        dq, s0, rate = self._segments
        u = t - self.t_list[k - 1]
        return self.q[k - 1] + u * dq[k - 1], dq[k - 1], s0[k - 1] + u * rate[k - 1], k


#: Dwell at the start of every polyline before material flows: the travel move stops abruptly
#: and the tip rings for a few ticks (measured at S15: 15 mm off at the first tick, < 1 mm after
#: 0.1 s). Assumption: 0.2 s, 20 servo time constants (kv/kp = 10 ms, models/robot/README.md).
PATH_SETTLE_S = 0.2


def _travel_s(qa: FloatArray, qb: FloatArray, speed_rad_s: float, min_s: float = 0.5) -> float:
    return max(min_s, float(np.max(np.abs(qb - qa))) / speed_rad_s)


#: Travel between polylines and back to a layer's start is a bridge in the air over the path:
#: IK waypoints this far apart along the way (back along the layer just printed, or straight
#: across the gap to the next polyline), this far above the next layer's nozzle height
#: (assumptions: 0.25 m keeps the joint steps small; 5 cm over the fresh layer). A straight
#: joint ramp swept the wrist through whatever stood beside the path: on the FZK-Haus at S1
#: through reflector i6 (the arm stuck there, layer 2 failed 1.2 m off its path), at S35
#: through the wall of U34. The bridge keeps the arm in the postures that print the path.
BRIDGE_SPACING_M = 0.25
BRIDGE_LIFT_M = 0.05


def _bridge(ik: ArmIK, way_xy: FloatArray, z_m: float, tilt: Tilt,
            q_from: FloatArray) -> list[FloatArray]:
    """Joint waypoints along the polyline ``way_xy`` at height ``z_m``, the tool tilted there
    as it prints (``tilt``), from ``q_from``; [] when the IK misses one (then the plain
    ramp)."""
    pts = resample(np.asarray(way_xy, float), BRIDGE_SPACING_M)
    targets = np.column_stack([pts, np.full(len(pts), z_m)])
    axes = tilt.axes(pts, np.array([z_m]))[0]
    qs, ok, _ = ik.solve_path(targets, axes, ik.solve(targets[0], q_from, axes[0]))
    return [np.asarray(q, float) for q in qs] if all(ok) else []


def a1_start(ik: ArmIK, q: FloatArray, polylines_world: Sequence[FloatArray],
             T_map_base_est: FloatArray, arm_base_xy: FloatArray) -> FloatArray:
    """``q`` with A1 turned towards the path's first point, on the turn (+-2 pi) from which
    the path's whole A1 sweep (unwrapped along it) stays inside A1's range: the branch the
    world loader checked (``twin.world.arm.a1_shift_rad``); the principal bearing
    (``twin.world.arm.a1_path_rad``'s first point) when that already fits or nothing does."""
    pts = np.concatenate([resample(np.asarray(p, float), 0.05) for p in polylines_world])
    a1 = a1_path_rad(T_map_base_est, arm_base_xy, pts)
    out = np.array(q, float)
    out[0] = float(a1[0]) + (a1_shift_rad(a1, (float(ik.lo[0]), float(ik.hi[0])), 0.0) or 0.0)
    return out


@dataclass(frozen=True)
class Tilt:
    """The walls standing beside the unit (:mod:`twin.world.tool_tilt`) and the tool's length:
    what the nozzle's axis along the path follows (no boxes: straight down)."""

    boxes: tuple[WallBox, ...] = ()
    tool_m: float = 0.515
    #: the unit's path, densely sampled (its direction at the points asked for)
    path: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    #: walls taller than the stowed wrist stand by (the unit's own or one printed before):
    #: the approach and the leave go through the stowed posture turned to the path
    tall: bool = False

    def axes(self, xy: FloatArray, z_m: FloatArray) -> FloatArray:
        """The nozzle's z axis (k, n, 3) at the points (n, 2) and nozzle heights (k,)."""
        p = np.asarray(xy, float).reshape(-1, 2)
        tan = None
        if len(self.path) > 1:
            near = np.argmin(np.linalg.norm(self.path[None] - p[:, None], axis=2), axis=1)
            tan = path_tangents(self.path)[near]
        lean = tool_leans(p, np.atleast_1d(z_m), self.boxes, self.tool_m, tan)
        return tool_axis(lean, self.tool_m)


def plan_print(ik: ArmIK, polylines_world: Sequence[FloatArray], *, layers: int,
               layer_height_m: float, speed_m_s: float, spacing_m: float, q_start: FloatArray,
               q_ready: FloatArray, q_end: FloatArray, travel_speed_rad_s: float,
               T_map_base_est: FloatArray, arm_base_xy: FloatArray,
               tilt: Tilt = Tilt(),  # noqa: B008 (frozen dataclass)
               approach: Sequence[FloatArray] = (),
               leave: Sequence[FloatArray] = (),
               joint_speed_rad_s: FloatArray | None = None) -> ArmTrajectory:
    """Joint trajectory printing ``layers`` layers of the unit, from ``q_start`` to ``q_end``.

    ``q_ready`` is the posture the first IK starts from (A1 is turned towards the target);
    the nozzle tilted away from standing walls (``tilt``). ``approach`` / ``leave``: postures
    passed through on the way to the first layer's start and from the last layer's end (fast
    mode's, above the walls: :meth:`twin.mission.fast_poses.FastPoses.entry`); a straight
    joint ramp from the stowed arm to the floor swept the forearm through a reflector beside
    the path (the FZK-Haus, S1 and S3). ``joint_speed_rad_s``: the drives' top speeds (the
    datasheet's, :attr:`twin.sim.simulation.Simulation.arm_speed_rad_s`); a printing segment
    that would turn a joint faster is slowed to that speed (the pump follows the printed
    length, so the bead does not change). Next to the wrist singularity A4 swung at up to 2.8x
    its 2.37 rad/s at the path's 0.2 m/s (the FZK-Haus, S11 and S30).
    """
    paths = [resample(np.asarray(p, float), spacing_m) for p in polylines_world]
    axes = tilt.axes(np.concatenate(paths), layer_z_m(np.arange(layers), layer_height_m))
    seg_len = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
               for p in paths]
    L = float(sum(s[-1] for s in seg_len))
    nan3 = np.full(3, np.nan)
    ts, qs, ss, tg, pr = [0.0], [np.asarray(q_start, float)], [0.0], [nan3], [False]
    ie = [0.0]
    n_fail, max_err = 0, 0.0
    q_prev_layer: list[FloatArray] = []
    q_last = None

    def travel(q_to: FloatArray, min_s: float = 0.5) -> None:
        """A row of travel in the air (no material) to the posture ``q_to``."""
        q_to = np.asarray(q_to, float)
        ts.append(ts[-1] + _travel_s(qs[-1], q_to, travel_speed_rad_s, min_s))
        qs.append(q_to)
        ss.append(ss[-1])
        tg.append(nan3)
        pr.append(False)
        ie.append(0.0)

    for k in range(layers):
        z = layer_z_m(k, layer_height_m)
        s_base = k * L
        row: list[FloatArray] = []
        j = 0
        for p, sl in zip(paths, seg_len, strict=True):
            targets = np.column_stack([p, np.full(len(p), z)])
            target = targets[0]
            if q_last is None:  # on the approach's branch (a short way down), else cold
                first = (ik.solve(target, np.asarray(approach[-1], float), axes[k, j])
                         if approach else (q_ready, False, math.inf))
                if not first[1]:
                    first = ik.first(target, a1_start(ik, q_ready, polylines_world,
                                                      T_map_base_est, arm_base_xy), axes[k, j])
            else:
                first = ik.solve(target, q_prev_layer[j] if q_prev_layer else q_last,
                                 axes[k, j])
            path_q = zip(*ik.solve_path(targets, axes[k, j:j + len(p)], first), strict=True)
            for i, (target, (q, ok, err)) in enumerate(zip(targets, path_q, strict=True)):
                n_fail += not ok
                max_err = max(max_err, err)
                if i == 0:  # travel (no material) to the start of the polyline, then settle
                    if k == 0 and j == 0:
                        back = [np.asarray(a, float) for a in approach]
                    elif j == 0:  # back over the whole layer just printed
                        back = _bridge(ik, np.vstack([pp[::-1] for pp in paths[::-1]]),
                                       z + BRIDGE_LIFT_M, tilt, qs[-1])
                    else:  # across the gap to this polyline
                        back = _bridge(ik, np.vstack([tg[-1][:2], p[0]]),
                                       z + BRIDGE_LIFT_M, tilt, qs[-1])
                    for qb in back:
                        travel(qb, 0.05)
                    ts.append(ts[-1] + _travel_s(qs[-1], q, travel_speed_rad_s))
                    pr.append(False)
                    qs.append(q)
                    ss.append(s_base + float(sl[i]))
                    tg.append(target)
                    ie.append(err)
                    ts.append(ts[-1] + PATH_SETTLE_S)
                    pr.append(False)
                else:
                    dt = (sl[i] - sl[i - 1]) / speed_m_s
                    if joint_speed_rad_s is not None:
                        dt = max(dt, float(np.max(np.abs(q - qs[-1]) / joint_speed_rad_s)))
                    ts.append(ts[-1] + dt)
                    pr.append(True)
                qs.append(q)
                ss.append(s_base + float(sl[i]))
                tg.append(target)
                ie.append(err)
                row.append(q)
                q_last = q
                j += 1
            s_base += float(sl[-1])
        q_prev_layer = row
    for qb in [*leave, q_end]:
        travel(qb)
    return ArmTrajectory(np.array(ts), np.array(qs), np.array(ss), np.array(tg),
                         np.array(pr, dtype=bool), n_fail, max_err, np.array(ie))
