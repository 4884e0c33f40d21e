"""The robot's PATH planner for the omnidirectional base at a fixed heading (pure
numpy/scipy); not the reflector LAYOUT planner (``twin.plan``) nor the print ORDER planner
(``twin.building.order``).

The base translates between stations without turning (all paper stations share one heading),
so the configuration space is 2D: an occupancy grid of the obstacles (printed walls where they
really stand, reflectors, world objects) dilated by the footprint rectangle at the heading plus
a clearance. A* on the 8-connected grid, then greedy shortcut smoothing by line of sight.
When no path exists at the full clearance, smaller clearances are tried (``clearances``); the
robot may already stand closer than the clearance to a wall it has just printed.

Turning on the spot (``plan_turn``): the footprint sweeps the union of its rectangles over the
turn (the shorter way round, as the controller turns): the turn's configuration space
(:meth:`~twin.robot.occupancy.OccupancyGrid.turn_cspace`). The turn is made where that swept
c-space is free: at the start when it can, else at the free cell reachable from the start at
the old heading and from the goal at the new one that adds the least straight-line detour.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from twin.robot.grid_search import PlanningError, astar, shortcut
from twin.robot.occupancy import OccupancyGrid

FloatArray = NDArray[np.float64]

__all__ = ["GridPathPlanner", "Path", "PlanningError", "sweep_free"]


@dataclass(frozen=True)
class Path:
    waypoints: FloatArray  # (n, 2) start ... goal, world/map frame
    clearance_m: float  # clearance the path was found with
    length_m: float


class GridPathPlanner(OccupancyGrid):
    """Plans footprint-aware paths on the site's occupancy grid at a fixed heading."""

    def plan(self, start_xy: ArrayLike, goal_xy: ArrayLike, yaw_rad: float,
             clearances: Sequence[float] = (0.1, 0.05, 0.0)) -> Path:
        """Shortest smoothed path at heading ``yaw_rad``; the first clearance that works."""
        a = np.asarray(start_xy, float)[:2]
        b = np.asarray(goal_xy, float)[:2]
        last = None
        for i, c in enumerate(clearances):
            blocked = self.cspace(yaw_rad, c)
            if i == len(clearances) - 1:
                # Last resort: the robot may stand touching the clearance already; free a
                # small disc around the start and the goal.
                for p in (a, b):
                    ci, cj = self.cell(p)
                    r = 2
                    blocked[max(ci - r, 0):ci + r + 1, max(cj - r, 0):cj + r + 1] = False
            try:
                cells = astar(blocked, self.cell(a), self.cell(b))
            except PlanningError as exc:
                last = exc
                continue
            pts = np.array([self.xy(c_) for c_ in cells])
            pts[0], pts[-1] = a, b
            wp = shortcut(self, blocked, pts)
            length = float(np.sum(np.linalg.norm(np.diff(wp, axis=0), axis=1)))
            return Path(wp, float(c), length)
        raise PlanningError(f"no path from ({a[0]:.2f}, {a[1]:.2f}) to ({b[0]:.2f}, {b[1]:.2f}) "
                            f"at heading {math.degrees(yaw_rad):.0f} deg: {last}")

    def plan_turn(self, start_xy: ArrayLike, goal_xy: ArrayLike, yaw_from_rad: float,
                  yaw_to_rad: float, clearances: Sequence[float] = (0.1, 0.05, 0.0)
                  ) -> tuple[FloatArray, float]:
        """Where to turn on the spot on the way from start (old heading) to goal (new one):
        (the turn's position, the clearance it was found with); the start itself when the
        turn is free there. PlanningError when no reachable place has room to turn."""
        a = np.asarray(start_xy, float)[:2]
        b = np.asarray(goal_xy, float)[:2]
        for c in clearances:
            turn = self.turn_cspace(yaw_from_rad, yaw_to_rad, c)
            sa, sb = self.cell(a), self.cell(b)
            if not (self.inside(sa) and self.inside(sb)):
                break
            if not turn[sa]:
                return a, float(c)
            free_a, free_b = ~self.cspace(yaw_from_rad, c), ~self.cspace(yaw_to_rad, c)
            for p in (sa, sb):  # the robot may already stand within the clearance
                free_a[max(p[0] - 2, 0):p[0] + 3, max(p[1] - 2, 0):p[1] + 3] = True
                free_b[max(p[0] - 2, 0):p[0] + 3, max(p[1] - 2, 0):p[1] + 3] = True
            la, _ = ndimage.label(free_a, structure=np.ones((3, 3)))
            lb, _ = ndimage.label(free_b, structure=np.ones((3, 3)))
            ok = ~turn & (la == la[sa]) & (lb == lb[sb]) & (la[sa] > 0) & (lb[sb] > 0)
            ii, jj = np.nonzero(ok)
            if ii.size:
                pts = np.stack([ii, jj], 1) * self.cell_m + self.origin
                cost = np.linalg.norm(pts - a, axis=1) + np.linalg.norm(pts - b, axis=1)
                return pts[int(np.argmin(cost))], float(c)
        raise PlanningError(f"no room to turn from {math.degrees(yaw_from_rad):.0f} to "
                            f"{math.degrees(yaw_to_rad):.0f} deg on the way from "
                            f"({a[0]:.2f}, {a[1]:.2f}) to ({b[0]:.2f}, {b[1]:.2f})")


def sweep_free(planner: GridPathPlanner, xy: ArrayLike, clearance_m: float) -> bool:
    """Whether the circle the footprint sweeps when turning on the spot at ``xy`` is free of
    the planner's obstacles (the importer's print order checks the turns the mission makes
    before it translates)."""
    R = 0.5 * math.hypot(*planner.footprint_m) + clearance_m
    ii, jj = np.nonzero(planner.occupied)
    if ii.size == 0:
        return True
    pts = np.stack([ii, jj], 1) * planner.cell_m + planner.origin
    return bool(np.min(np.linalg.norm(pts - np.asarray(xy, float)[:2], axis=1)) > R)
