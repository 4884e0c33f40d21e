"""The world file's whole-layout checks, run by the loader once every section is read:
headings chosen for ``yaw_deg: auto`` stations, units inside the plan, stations clear of the
walls with their unit in reach, reflectors off the walls and clear of the station footprints.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from twin.errors import InputError
from twin.world.headings import AUTO_STEP_DEG, auto_heading, station_problem
from twin.world.schema import World
from twin.world.units import distance_to_footprint


def auto_headings(w: World, auto: list[int]) -> World:
    """The world with the heading of every ``yaw_deg: auto`` station chosen
    (:func:`twin.world.headings.auto_heading`, in station order)."""
    if not auto:
        return w
    half = {u.id: 0.5 * u.wall_thickness_m(w.walls) for u in w.units}
    pts = {u.id: u.geometry.points(0.05) for u in w.units}
    stations = list(w.stations)
    for i in range(len(stations)):
        if i in auto:
            prev = stations[i - 1].yaw_rad if i else w.home[2]
            yaw = auto_heading(replace(w, stations=tuple(stations)), i, prev, pts, half)
            if yaw is None:
                raise InputError(w.source, f"stations[{i}].yaw_deg", "a station with a heading "
                                 "(auto: none of the headings every "
                                 f"{AUTO_STEP_DEG:g} deg passes the station checks)")
            stations[i] = replace(stations[i], yaw_rad=yaw)
    return replace(w, stations=tuple(stations))


def check_layout(w: World) -> None:
    """Stations inside the plan, clear of every wall, each unit within its station's reach."""
    half = {u.id: 0.5 * u.wall_thickness_m(w.walls) for u in w.units}
    pts = {u.id: u.geometry.points(0.05) for u in w.units}
    x0, y0 = w.plan.origin_xy
    x1, y1 = x0 + w.plan.size_xy[0], y0 + w.plan.size_xy[1]
    for i, u in enumerate(w.units):
        p, half_t = pts[u.id], half[u.id]
        if (p[:, 0].min() - half_t < x0 - 1e-9 or p[:, 0].max() + half_t > x1 + 1e-9
                or p[:, 1].min() - half_t < y0 - 1e-9 or p[:, 1].max() + half_t > y1 + 1e-9):
            raise InputError(w.source, f"units[{i}]",
                             f"a unit {u.id} whose wall lies inside the plan")
    for i, s in enumerate(w.stations):
        problem = station_problem(w, s, pts, half)
        if problem is not None:
            raise InputError(w.source, f"stations[{i}].{problem[0]}", problem[1])
    for i, r in enumerate(w.reflectors):
        for u in w.units:
            gap = np.linalg.norm(pts[u.id] - np.asarray(r.xy), axis=1).min()
            if gap < half[u.id] + r.diameter_m / 2:
                raise InputError(w.source, f"reflectors[{i}].xy", f"a place off wall unit {u.id}")
    hit = footprint_conflict(w, margin_m=0.0)
    if hit is not None:
        i, sid, gap = hit
        raise InputError(w.source, f"reflectors[{i}]", f"a place clear of the station "
                         f"footprints (reflector {w.reflectors[i].id} is {-gap:.2f} m inside "
                         f"station {sid}'s footprint)")


def footprint_conflict(world: World, margin_m: float | None = None
                       ) -> tuple[int, str, float] | None:
    """(reflector index, station id, gap) of the first reflector closer than the robot's
    clearance to a station footprint, or None."""
    L, W = world.robot.footprint_m
    clear = world.robot.clearance_m if margin_m is None else margin_m
    for i, r in enumerate(world.reflectors):
        p = np.array([r.xy], dtype=float)
        for s in world.stations:
            gap = float(distance_to_footprint(p, s.xy[0], s.xy[1], s.yaw_rad, L, W)[0])
            gap -= 0.5 * r.diameter_m
            if gap < clear:
                return i, s.id, gap
    return None
