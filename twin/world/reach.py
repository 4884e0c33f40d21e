"""The arm's reach of a unit from a station pose: what the world loader checks and what the
mission's arrival contract derives its offset limits from.

A1 stands at ``robot.arm_base_xy_m`` in the base frame; every centreline point of the unit must
lie in the ring ``robot.reach_m = [min, max]`` around it (horizontal distance). On top of that
(:func:`arm_problem`, the planar arm model of :mod:`twin.world.arm`): the A1 angles along the
print path fit A1's joint range from the station's heading, every point is reachable nozzle
down at every layer's nozzle height, and the links clear the unit's own wall as it stands
while it is printed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import transform_points
from twin.world.arm import A1_MARGIN_RAD, a1_world_xy, reach_band_m
from twin.world.arm_clearance import CLEARANCE_M, ArmConflict, print_check
from twin.world.arm_standing import arm_meets_boxes
from twin.world.schema import Station, World
from twin.world.tool_tilt import tilt_boxes, unit_boxes

FloatArray = NDArray[np.float64]
REACH_SPACING_M = 0.05  # centreline sampling of the check


def unit_distances_m(world: World, station: Station,
                     spacing_m: float = REACH_SPACING_M) -> tuple[FloatArray, FloatArray]:
    """Horizontal distances of the unit's points from A1 and from the base origin, both (n,),
    with the base at the station's target pose."""
    pts = world.unit(station.unit).geometry.points(spacing_m)
    T = np.array([station.xy[0], station.xy[1], station.yaw_rad])
    a1 = transform_points(T, np.asarray(world.robot.arm_base_xy_m, float)[None])[0]
    return (np.linalg.norm(pts - a1, axis=1),
            np.linalg.norm(pts - np.asarray(station.xy, float), axis=1))


def reach_margin_m(world: World, station: Station) -> float:
    """How far the unit's nearest and farthest points stay inside the reach ring (>= 0 for a
    world the loader accepted)."""
    r, _ = unit_distances_m(world, station)
    lo, hi = world.robot.reach_m
    return float(min(r.min() - lo, hi - r.max()))


def arm_problem(world: World, station: Station, path_xy: FloatArray) -> tuple[str, str] | None:
    """What keeps the arm from printing the station's unit (key suffix, expected ...), or
    None (:func:`twin.world.arm_clearance.print_check`: A1 span, reach at the print heights, links
    against the unit's own wall). ``path_xy`` (n, 2): the unit's points in print order."""
    arm, w, unit = world.robot.arm, world, world.unit(station.unit)
    T = (station.xy[0], station.xy[1], station.yaw_rad)
    lh = w.walls.layer_height_m
    found = print_check(arm, T, w.robot.arm_base_xy_m, path_xy, lh, unit.n_layers(w.walls),
                        0.5 * unit.wall_thickness_m(w.walls))
    if found is None:
        return None
    kind, what = found
    if kind == "a1":
        a1 = np.asarray(what)
        lo, hi = (math.degrees(v) for v in arm.a1_range_rad)
        return "yaw_deg", (f"a heading from which unit {unit.id}'s A1 path fits A1's range "
                           f"[{lo:.0f}, {hi:.0f}] deg less {math.degrees(A1_MARGIN_RAD):.0f} deg "
                           f"(A1 from {math.degrees(a1.min()):.0f} to "
                           f"{math.degrees(a1.max()):.0f} deg, unwrapped along its path)")
    if kind == "reach":
        i, k = what  # type: ignore[misc]
        z = (k + 0.5) * lh
        lo_r, hi_r = reach_band_m(arm, np.array([z]))
        r = unit_distances_m(w, station)[0][i]
        return "unit", (f"a unit the arm reaches nozzle down at every layer (unit {unit.id}: "
                        f"({path_xy[i, 0]:.2f}, {path_xy[i, 1]:.2f}) is {r:.2f} m from A1; at "
                        f"nozzle height {z:.3f} m the arm reaches {lo_r:.2f}..{hi_r:.2f} m)")
    hit = what
    assert isinstance(hit, ArmConflict)
    how = (f"reaches {-hit.gap_m:.2f} m into it" if hit.gap_m < 0
           else f"comes within {hit.gap_m:.3f} m of it")
    return "xy", (f"a station from which the arm clears unit {unit.id}'s own wall (the "
                  f"{hit.link} {how} reaching for "
                  f"({hit.target_xy[0]:.2f}, {hit.target_xy[1]:.2f}) at nozzle height "
                  f"{hit.nozzle_z_m:.2f} m; {CLEARANCE_M} m needed)")


def nozzle_heights_m(world: World, unit_id: str) -> FloatArray:
    """Nozzle height of every layer of a unit (its mid-height, as the printer plans)."""
    lh = world.walls.layer_height_m
    return np.asarray((np.arange(world.unit(unit_id).n_layers(world.walls)) + 0.5) * lh,
                      dtype=float)


def arm_meets_standing(w: World, s: Station, pts: dict[str, FloatArray],
                       half: dict[str, float], standing: list[str]) -> ArmConflict | None:
    """The first place where the arm printing the station's unit meets a wall of the
    ``standing`` units (at their full height; six layers of the unit checked, first to last),
    the tool tilted away from them as the printer tilts it
    (:func:`twin.world.arm_standing.arm_meets_boxes`), or None. ``pts``: every unit's
    centreline points (``half`` is kept for the callers: the boxes carry the thickness)."""
    z = nozzle_heights_m(w, s.unit)
    kk = np.unique(np.linspace(0, len(z) - 1, 6).round().astype(int))
    a1 = a1_world_xy((s.xy[0], s.xy[1], s.yaw_rad), w.robot.arm_base_xy_m)
    far = w.robot.reach_m[1] + 0.5  # beyond the reach band (+ the link radii): never met
    boxes = [b for uid in standing if np.linalg.norm(pts[uid] - a1, axis=1).min() < far
             for b in unit_boxes(w, uid)]
    every = [b for uid in standing for b in unit_boxes(w, uid)]
    return arm_meets_boxes(w.robot.arm, (s.xy[0], s.xy[1], s.yaw_rad), w.robot.arm_base_xy_m,
                           pts[s.unit], z[kk], boxes, tilt_boxes(w, s.unit, every))
