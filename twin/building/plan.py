"""From a :class:`Building` to a planned site: units, stations, order, reflectors, home.

Steps (each its own module): printable pieces (``pieces``), one station per piece
(``stations``), a print order that walls nobody in (``order``), the default reflector layout
(``reflectors``). The result is what ``twin.building.worldfile`` writes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from tqdm import tqdm

from twin.building.coldjoints import cold_joints
from twin.building.footprint import FloatArray
from twin.building.joints import Joint, join_walls
from twin.building.model import Building, Wall
from twin.building.order import OrderItem, check_order, outside_region, plan_order
from twin.building.pieces import LAYER_HEIGHT_M, Piece, wall_pieces
from twin.building.reflectors import arm_fan, place_reflectors
from twin.building.standing import replan_in_order
from twin.building.stations import (
    Coverage,
    RobotGeometry,
    StationPose,
    a1_positions,
    cover,
    find_station,
)
from twin.core.robot_dims import ARM_BASE_XY_M, CLEARANCE_M, FOOTPRINT_M, REACH_M
from twin.robot.occupancy import Obstacle
from twin.world.arm import reach_band_m
from twin.world.tool_tilt import WallBox

#: assumption: an outside station's footprint reaches at most ~2.8 m beyond a wall's
#: centreline (facing it: 0.25 m gap + 2.4 m length + half the thickness); 3 m plan margin.
PLAN_MARGIN_M = 3.0
#: assumption: home (start and exit) stands this far outside the outline's lower edge.
HOME_OFFSET_M = 2.0

#: The robot of models/robot (footprint, A1 position, nozzle-down reach band), as in
#: worlds/paper_workshop.yaml; the reach band: IK reach 2.78 m at floor level less margin.
DEFAULT_ROBOT = RobotGeometry(footprint_m=FOOTPRINT_M, arm_base_xy_m=ARM_BASE_XY_M,
                              reach_m=REACH_M, clearance_m=CLEARANCE_M)


def arm_reach_band(robot: RobotGeometry, wall_height_m: float) -> RobotGeometry:
    """The robot with its reach band narrowed to what the arm reaches nozzle down at every
    layer of a wall ``wall_height_m`` high (``twin.world.arm.reach_band_m``; e.g. 0.99..2.14 m
    at the 2.675 m nozzle height of a 2.7 m wall's top layer)."""
    n = max(1, int(round(wall_height_m / LAYER_HEIGHT_M)))
    lo, hi = reach_band_m(robot.arm, np.asarray((np.arange(n) + 0.5) * LAYER_HEIGHT_M, float))
    if not lo <= hi:
        return robot
    band = (max(robot.reach_m[0], round(lo, 2)), min(robot.reach_m[1], round(hi, 2)))
    return replace(robot, reach_m=band)


@dataclass(frozen=True)
class SitePlan:
    building: Building
    pieces: tuple[Piece, ...]  # in print order, one station each
    stations: tuple[StationPose, ...]  # same order
    uncovered: tuple[tuple[Piece, str], ...]
    order_problems: tuple[str, ...]
    home: tuple[float, float, float]  # x, y, yaw_rad
    plan_lo: FloatArray
    plan_hi: FloatArray
    reflectors_ring: FloatArray
    reflectors_inside: FloatArray
    reflectors_drawn: FloatArray  # from the plan itself (DXF reflector layer)
    robot: RobotGeometry
    joints: tuple[Joint, ...] = ()  # wall ends moved face to face (twin.building.joints)
    walls: tuple[Wall, ...] = ()  # the building's walls after those joints


def dominant_yaw_deg(building: Building) -> float:
    """Direction (mod 180) of the longest straight wall: the preferred station heading."""
    straight = [w for w in building.walls if not w.is_arc]
    if not straight:
        return 0.0
    w = max(straight, key=lambda w: w.length_m)
    return round(math.degrees(math.atan2(w.end[1] - w.start[1], w.end[0] - w.start[0]))
                 % 180.0, 6)


def outline(pieces: list[Piece]) -> tuple[FloatArray, FloatArray]:
    pts = np.concatenate([p.points(0.05) for p in pieces])
    t = max(p.wall.thickness_m for p in pieces)
    return pts.min(axis=0) - 0.5 * t, pts.max(axis=0) + 0.5 * t


def plan_site(building: Building, robot: RobotGeometry = DEFAULT_ROBOT,
              with_reflectors: bool = True, seed: int = 0, progress: bool = False,
              cold_joint_m: float = 0.0) -> SitePlan:
    """Pieces, stations, order, home and reflectors (``seed``: the reflector ring's jitter;
    ``progress``: bars on stderr for the long steps; ``cold_joint_m`` > 0: units stop that
    short where they touch one printed before, ``twin.building.coldjoints``)."""
    joined, joints = join_walls(building.walls)
    height = max(w.height_m for w in joined)  # the world's wall height (units may be lower)
    dropped: list[tuple[Piece, str]] = []
    solid = [p for w in joined for p in wall_pieces(w, LAYER_HEIGHT_M, height, dropped)]
    robot = arm_reach_band(robot, height)
    lo, hi = outline(solid)
    plan_lo, plan_hi = lo - PLAN_MARGIN_M, hi + PLAN_MARGIN_M
    yaw0 = dominant_yaw_deg(building)
    yaws = tuple((yaw0 + k * 90.0) % 360.0 for k in range(4))
    home = (float(0.5 * (lo[0] + hi[0])), float(lo[1] - HOME_OFFSET_M), math.radians(yaw0))
    fp, cl = robot.footprint_m, robot.clearance_m
    m = 0.5 * math.hypot(*fp) + 1.0
    # the mission's planning bounds: plan corners, home and stations (inside the plan) + m
    bounds = (float(plan_lo[0] - m), float(plan_lo[1] - m), float(plan_hi[0] + m),
              float(plan_hi[1] + m))
    pieces_xy = [(p.points(0.05), 0.5 * p.wall.thickness_m) for p in solid]
    outside = outside_region(pieces_xy, home[:2], yaw0, bounds, fp, cl)
    cov = cover(solid, robot, plan_lo, plan_hi, yaws, outside=outside, wall_height_m=height,
                progress=progress)
    items = [OrderItem(st.xy, st.yaw_deg, p.points(0.05), 0.5 * p.wall.thickness_m)
             for p, st in zip(cov.pieces, cov.stations, strict=True)]
    inside = list(~outside(np.array([s.xy for s in cov.stations]).reshape(-1, 2)))
    order = plan_order(items, home[:2], yaw0, bounds, fp, cl, inside=inside, progress=progress)
    if cold_joint_m <= 0.0:  # (a cold joint's gap changes the pieces after the order)
        cov = replace(cov, stations=tuple(_replanned(
            cov, order.sequence, robot, (plan_lo, plan_hi, outside), height, items,
            (home[:2], yaw0, bounds, fp, cl))))
        items = [OrderItem(st.xy, st.yaw_deg, p.points(0.05), 0.5 * p.wall.thickness_m)
                 for p, st in zip(cov.pieces, cov.stations, strict=True)]
    drawn = np.array([[x, y] for _, x, y, _ in building.reflectors]).reshape(-1, 2)
    ring = ins = np.zeros((0, 2))
    if with_reflectors:
        walls = [(p.points(0.05), 0.5 * p.wall.thickness_m) for p in solid]
        doors = [(w.point_at(0.5 * (o.s0_m + o.s1_m)), o.width_m) for w in building.walls
                 for o in w.openings if o.kind == "door"]
        fans = [arm_fan(a1_positions(np.array([st.xy]), math.radians(st.yaw_deg),
                                        robot.arm_base_xy_m)[0], p.points(0.2))
                for p, st in zip(cov.pieces, cov.stations, strict=True)]
        ring, ins = place_reflectors(walls, [(s.xy, s.yaw_deg) for s in cov.stations], home,
                                     footprint_m=fp, plan_lo=plan_lo, plan_hi=plan_hi,
                                     outline_lo=lo, outline_hi=hi, doors=doors,
                                     rng=np.random.default_rng(seed), fans=fans)
        # drop inside reflectors that would block a leg of the order (the last picked, the
        # least needed for the spread, first)
        bar = tqdm(desc="reflectors out of the way", unit="check", disable=not progress,
                   leave=False)
        while len(ins):
            bar.update()
            obs = [Obstacle(np.concatenate([ring, ins, drawn]), 0.04)]
            bad = check_order(items, order.sequence, home[:2], yaw0, bounds, fp, cl, obs)
            if not bad:
                break
            ins = ins[:-1]
        bar.close()
    seq = order.sequence
    printed, gaps = cold_joints([cov.pieces[i] for i in seq], cold_joint_m)
    return SitePlan(building, tuple(printed), tuple(cov.stations[i] for i in seq),
                    tuple(dropped) + cov.uncovered + tuple(gaps),
                    order.problems, home, plan_lo, plan_hi, ring, ins, drawn, robot, joints,
                    joined)


def _replanned(cov: Coverage, seq: Sequence[int], robot: RobotGeometry,
               plan: tuple[FloatArray, FloatArray, Any], height: float,
               items: list[OrderItem], legs: tuple[Any, ...]) -> list[StationPose]:
    """The stations with those whose arm meets the pieces printed before them moved
    (:func:`twin.building.standing.replan_in_order`), each move kept only if every leg of the
    order stays open (``check_order``). ``plan``: the plan's corners and the outside test."""
    plan_lo, plan_hi, outside = plan
    walls_pts = [(p.points(0.05), 0.5 * p.wall.thickness_m) for p in cov.pieces]
    poses = list(cov.stations)

    def find(piece: Piece, boxes: Sequence[WallBox]) -> StationPose | None:
        i = cov.pieces.index(piece)
        st, _ = find_station(piece, walls_pts, robot, plan_lo, plan_hi,
                             (poses[i].yaw_deg,), outside, height, standing=boxes,
                             strict=True)
        if st is None:
            return None
        trial = list(items)
        trial[i] = OrderItem(st.xy, st.yaw_deg, items[i].polyline, items[i].half_thickness_m)
        return None if check_order(trial, seq, *legs) else st

    return replan_in_order(list(cov.pieces), poses, seq, robot, height, find)
