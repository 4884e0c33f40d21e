"""The arm's reach of a unit from a station pose: what the world loader checks and what the
mission's arrival contract derives its offset limits from.

A1 stands at ``robot.arm_base_xy_m`` in the base frame; every centreline point of the unit must
lie in the ring ``robot.reach_m = [min, max]`` around it (horizontal distance).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import transform_points
from twin.world.schema import Station, World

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
