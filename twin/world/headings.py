"""A station's pose checks (what the loader rejects) and the heading ``yaw_deg: auto`` picks.

:func:`station_problem`: the footprint inside the plan and ``robot.clearance_m`` clear of
every unit, the unit inside the reach band ``robot.reach_m`` and printable by the arm
(:func:`twin.world.reach.arm_problem`).

:func:`auto_heading`: the first heading, from the previous station's (the home heading for the
first station; no turn at all) outwards in ``AUTO_STEP_DEG`` steps, from which the station
passes those checks, no reflector stands in its footprint, and the arm reaching for its unit
stays clear of the walls of the units printed before it in the world's order (standing at
full height; the same link model, ``twin.world.arm_clearance.arm_conflict``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.world.reach import arm_meets_standing, arm_problem, unit_distances_m
from twin.world.schema import Station, World
from twin.world.units import distance_to_footprint, footprint_corners

FloatArray = NDArray[np.float64]
AUTO_STEP_DEG = 15.0  # assumption: candidate headings every 15 deg (24 per station)


def station_problem(w: World, s: Station, pts: dict[str, FloatArray],
                    half: dict[str, float]) -> tuple[str, str] | None:
    """(key suffix, expected ...) of the first check the station fails, or None."""
    L, W = w.robot.footprint_m
    corners = footprint_corners(s.xy[0], s.xy[1], s.yaw_rad, L, W)
    if not all(w.plan.contains(cx, cy) for cx, cy in corners):
        return "xy", f"a pose whose {L} x {W} m footprint lies inside the plan (station {s.id})"
    for u in w.units:
        gap = (distance_to_footprint(pts[u.id], s.xy[0], s.xy[1], s.yaw_rad, L, W).min()
               - half[u.id])
        if gap < w.robot.clearance_m:
            return "xy", (f"a footprint at least {w.robot.clearance_m} m clear of unit {u.id} "
                          f"(gap {gap:.3f} m)")
    dist, _ = unit_distances_m(w, s)
    lo, hi = w.robot.reach_m
    if dist.min() < lo or dist.max() > hi:
        return "unit", (f"a unit within the arm's reach [{lo}, {hi}] m (unit {s.unit}: "
                        f"{dist.min():.2f}..{dist.max():.2f} m)")
    return arm_problem(w, s, pts[s.unit])


def _reflector_inside(w: World, s: Station) -> bool:
    L, W = w.robot.footprint_m
    return any(float(distance_to_footprint(np.array([r.xy], float), s.xy[0], s.xy[1],
                                           s.yaw_rad, L, W)[0]) < 0.5 * r.diameter_m
               for r in w.reflectors)


def arm_crosses_walls(w: World, s: Station, pts: dict[str, FloatArray],
                      half: dict[str, float], standing: list[str]) -> bool:
    """Whether the arm printing the station's unit meets a wall of ``standing`` units."""
    return arm_meets_standing(w, s, pts, half, standing) is not None


def auto_heading(w: World, i: int, prev_yaw_rad: float, pts: dict[str, FloatArray],
                 half: dict[str, float]) -> float | None:
    """The heading (rad) ``yaw_deg: auto`` gives station ``i`` (module docstring), or None."""
    s = w.stations[i]
    steps = np.arange(0.0, 360.0, AUTO_STEP_DEG)
    cands = [prev_yaw_rad] + sorted((math.radians(d) for d in steps),
                                    key=lambda y: abs(float(wrap_angle(y - prev_yaw_rad))))
    standing = [st.unit for st in w.stations[:i]]
    for yaw in cands:
        st = replace(s, yaw_rad=float(wrap_angle(yaw)))
        if station_problem(w, st, pts, half) is None and not _reflector_inside(w, st) \
                and not arm_crosses_walls(w, st, pts, half, standing):
            return st.yaw_rad
    return None
