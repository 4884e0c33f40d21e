"""Behaviour: drive to a station pose on the ESTIMATE (turn on the spot, plan, follow, brake).

A change of heading is made on the spot where the footprint's swept area is free
(``GridPathPlanner.plan_turn``): at the start when it can (as before), else the robot first drives
there at its old heading.

The planner knows the walls only where the robot meant to print them (their nominal place):
where they really stand differs by its localization error, which the planner's clearance has to
absorb. No ground truth here: the behaviour sees the closed loop's estimate and clock.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.mission.closed_loop import ClosedLoop
from twin.robot.controller import BaseController, ControllerConfig
from twin.robot.occupancy import Obstacle, box_obstacle, polyline_obstacle
from twin.robot.path_planner import GridPathPlanner, PlanningError
from twin.world.schema import Station, World

FloatArray = NDArray[np.float64]
TURN_FIRST_M = 0.3  # assumption: farther than this from the goal, turn on the spot first


def site_obstacles(world: World, printed_units: list[str], grid_m: float,
                   reflectors: bool = True) -> list[Obstacle]:
    """The site as the robot knows it: the printed walls (nominal), reflectors (unless not
    ``reflectors``) and objects."""
    w, g = world, grid_m
    obs: list[Obstacle] = []
    for uid in printed_units:
        for p in w.unit(uid).geometry.polylines:
            obs.append(polyline_obstacle(p, 0.5 * w.walls.thickness_m, 0.5 * g))
    for r in w.reflectors if reflectors else ():
        obs.append(Obstacle(np.array([r.xy], float), 0.5 * r.diameter_m))
    for o in w.objects:
        if o.shape == "box":
            obs.append(box_obstacle(o.pos[:2], o.size[:2], o.yaw_rad, 0.5 * g))
        else:
            obs.append(Obstacle(np.array([o.pos[:2]], float), float(o.size[0])))
    return obs


def site_planner(world: World, printed_units: list[str], grid_m: float) -> GridPathPlanner:
    """Grid planner over the site with the printed walls (nominal), reflectors and objects."""
    w, g = world, grid_m
    obs = site_obstacles(world, printed_units, grid_m)
    pts = [np.array(w.plan.origin_xy), np.array(w.plan.origin_xy) + w.plan.size_xy,
           np.array(w.home[:2])] + [np.array(s.xy) for s in w.stations]
    P = np.array(pts)
    m = 0.5 * math.hypot(*w.robot.footprint_m) + 1.0
    lo, hi = P.min(0) - m, P.max(0) + m
    return GridPathPlanner((lo[0], lo[1], hi[0], hi[1]), obs, w.robot.footprint_m, g)


class Driver:
    """Drives the closed loop to station poses; ``printed_units`` grows as walls are printed."""

    def __init__(self, loop: ClosedLoop, world: World, controller: ControllerConfig,
                 scan_hz: float, *, grid_m: float, clearance_m: float, timeout_s: float,
                 pos_tol_m: float, yaw_tol_rad: float) -> None:
        self.loop, self.world = loop, world
        self.ctrl = BaseController(controller)
        self.scan_hz, self.grid_m, self.clearance_m = scan_hz, grid_m, clearance_m
        self.timeout_s = timeout_s
        self.pos_tol_m, self.yaw_tol_rad = pos_tol_m, yaw_tol_rad
        self.printed_units: list[str] = []

    def follow(self, waypoints: FloatArray, yaw_rad: float, deadline_s: float) -> bool:
        """Follow the path until the estimate is within half the arrival tolerance of its
        end, then brake to standstill; False on the deadline."""
        loop, ctrl = self.loop, self.ctrl
        ctrl.set_path(waypoints, yaw_rad)
        goal = waypoints[-1]
        while loop.time_s < deadline_s:
            e = loop.estimator.pose
            if (float(np.linalg.norm(e[:2] - goal)) <= 0.5 * self.pos_tol_m
                    and abs(float(wrap_angle(yaw_rad - e[2]))) <= 0.5 * self.yaw_tol_rad):
                break
            loop.tick(self.scan_hz, ctrl.step(e, loop.dt))
        else:
            ctrl.stop()
            return False
        while ctrl.moving and loop.time_s < deadline_s:
            loop.tick(self.scan_hz, ctrl.brake(loop.dt))
        return True

    def turn(self, planner: GridPathPlanner, st: Station, deadline_s: float,
             clearances: tuple[float, ...]) -> str:
        """Turn to the station's heading before translating: on the spot at the start when
        the swept footprint is free there (or the turn is a correction whose corners move
        less than half the clearance), else at the place ``plan_turn`` finds, driven to at
        the old heading; '' or the reason it failed."""
        e = self.loop.estimator.pose
        d_yaw = abs(float(wrap_angle(st.yaw_rad - e[2])))
        if d_yaw <= self.yaw_tol_rad:
            return ""
        far = float(np.linalg.norm(e[:2] - np.array(st.xy))) > TURN_FIRST_M
        turn_xy = np.array(e[:2], float)
        if 0.5 * math.hypot(*self.world.robot.footprint_m) * d_yaw > 0.5 * self.clearance_m:
            try:
                turn_xy, _ = planner.plan_turn(e[:2], st.xy, float(e[2]), st.yaw_rad, clearances)
            except PlanningError as exc:
                return f"no path: {exc}"
        if float(np.linalg.norm(turn_xy - e[:2])) > 0.5 * self.grid_m:
            try:  # to the turning place at the old heading first
                leg = planner.plan(e[:2], turn_xy, float(e[2]), clearances)
            except PlanningError as exc:
                return f"no path: {exc}"
            if not self.follow(leg.waypoints, float(e[2]), deadline_s):
                return "drive timeout"
            far = True
        if far:  # near the goal the heading is corrected while translating (as before)
            self.follow(np.array([turn_xy, turn_xy]), st.yaw_rad, deadline_s)
        return ""

    def drive_to(self, st: Station) -> str:
        """Drive to a station on the estimate; '' or the reason it failed."""
        loop = self.loop
        deadline = loop.time_s + self.timeout_s
        planner = site_planner(self.world, self.printed_units, self.grid_m)
        clearances = (self.clearance_m, 0.5 * self.clearance_m, 0.0)
        failure = self.turn(planner, st, deadline, clearances)
        if failure:
            return failure
        try:
            path = planner.plan(loop.estimator.pose[:2], st.xy, st.yaw_rad, clearances)
        except PlanningError as exc:
            return f"no path: {exc}"
        if not self.follow(path.waypoints, st.yaw_rad, deadline):
            return "drive timeout"
        return ""
