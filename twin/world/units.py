"""Architectural units of the paper's Table 1 as print paths (polylines in the plan).

Five unit types: straight, T-shaped, I-shaped, triangular and arc. Each becomes a list of
polylines (the nozzle's centreline path, layer after layer) and, extruded by the wall
thickness and layer height, the wall's solid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import inverse, transform_points
from twin.tools.validate import Node

#: Smallest wall segment (m): a unit's polyline vertices closer than this are degenerate
#: (assumption: about half the wall thickness 0.12 m, the nozzle cannot print shorter).
MIN_SEGMENT_M = 0.05

UNIT_TYPES = ("straight", "t_shaped", "i_shaped", "triangular", "arc")

#: Parameters each unit type takes in the world file (besides ``id`` and ``type``).
UNIT_PARAMS: dict[str, tuple[str, ...]] = {
    "straight": ("start", "end"),
    "t_shaped": ("start", "end", "stem_m"),
    "i_shaped": ("start", "end", "flange_m"),
    "triangular": ("vertices",),
    "arc": ("center", "radius_m", "start_deg", "end_deg"),
}


@dataclass(frozen=True)
class UnitGeometry:
    """Plan geometry of one unit: polylines of the wall centreline (world frame, metres)."""

    polylines: tuple[NDArray[np.float64], ...]

    @property
    def length_m(self) -> float:
        return float(sum(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in self.polylines))

    def points(self, spacing_m: float) -> NDArray[np.float64]:
        """All centreline points resampled at ``spacing_m`` (for reach and clearance checks)."""
        out = [resample(p, spacing_m) for p in self.polylines]
        return np.concatenate(out, axis=0)


def resample(polyline: NDArray[np.float64], spacing_m: float) -> NDArray[np.float64]:
    """Points along a polyline no further than ``spacing_m`` apart, vertices included."""
    pts = [polyline[0]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing_m)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        pts.extend(a + t * (b - a))
    return np.asarray(pts)


def unit_geometry(unit_type: str, params: dict[str, object], arc_step_deg: float = 5.0
                  ) -> UnitGeometry:
    """Polylines of a unit from its type's parameters (see :data:`UNIT_PARAMS`)."""

    def v(name: str) -> NDArray[np.float64]:
        return np.asarray(params[name], dtype=float)

    if unit_type == "straight":
        return UnitGeometry((np.stack([v("start"), v("end")]),))
    if unit_type in ("t_shaped", "i_shaped"):
        a, b = v("start"), v("end")
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])  # left normal of the bar
        bar = np.stack([a, b])
        if unit_type == "t_shaped":
            # The stem leaves the bar's midpoint to its left (negative stem_m: to its right).
            mid = 0.5 * (a + b)
            stem = float(params["stem_m"])  # type: ignore[arg-type]
            return UnitGeometry((bar, np.stack([mid, mid + stem * n])))
        half = 0.5 * float(params["flange_m"])  # type: ignore[arg-type]
        return UnitGeometry(
            (np.stack([a - half * n, a + half * n]), bar, np.stack([b - half * n, b + half * n]))
        )
    if unit_type == "triangular":
        vert = v("vertices")
        return UnitGeometry((np.vstack([vert, vert[:1]]),))
    if unit_type == "arc":
        c, r = v("center"), float(params["radius_m"])  # type: ignore[arg-type]
        a0, a1 = float(params["start_deg"]), float(params["end_deg"])  # type: ignore[arg-type]
        n_pts = max(2, int(np.ceil(abs(a1 - a0) / arc_step_deg)) + 1)
        ang = np.deg2rad(np.linspace(a0, a1, n_pts))
        return UnitGeometry((c + r * np.stack([np.cos(ang), np.sin(ang)], axis=1),))
    raise ValueError(f"unknown unit type {unit_type!r}")


def footprint_corners(x_m: float, y_m: float, yaw_rad: float, length_m: float,
                      width_m: float) -> NDArray[np.float64]:
    """Corners (4, 2) of the robot's rectangular footprint at a pose."""
    hx, hy = 0.5 * length_m, 0.5 * width_m
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return transform_points((x_m, y_m, yaw_rad), local)


def distance_to_footprint(points: NDArray[np.float64], x_m: float, y_m: float, yaw_rad: float,
                          length_m: float, width_m: float) -> NDArray[np.float64]:
    """Distance of each point (n, 2) to the footprint rectangle (0 inside)."""
    local = transform_points(inverse((x_m, y_m, yaw_rad)), points)  # footprint frame
    q = np.abs(local) - np.array([0.5 * length_m, 0.5 * width_m])
    return np.asarray(np.linalg.norm(np.maximum(q, 0.0), axis=1))


def check_unit_shape(n: Node, params: dict[str, Any]) -> None:
    """Reject degenerate shapes: coincident ends or vertices, a flat triangle, an empty arc."""
    if "end" in params and math.dist(params["start"], params["end"]) < MIN_SEGMENT_M:
        raise n.error("end", f"a point at least {MIN_SEGMENT_M} m from start")
    if "vertices" in params:
        a, b, c = (np.asarray(v) for v in params["vertices"])
        sides = [float(np.linalg.norm(q - r)) for q, r in ((a, b), (b, c), (c, a))]
        (ux, uy), (vx, vy) = b - a, c - a
        area2 = abs(float(ux * vy - uy * vx))
        if min(sides) < MIN_SEGMENT_M or area2 / max(sides) < MIN_SEGMENT_M:
            raise n.error("vertices", f"three distinct, non-collinear vertices (each side and "
                          f"height at least {MIN_SEGMENT_M} m)")
    if "start_deg" in params:
        sweep = abs(params["end_deg"] - params["start_deg"])
        if math.radians(sweep) * params["radius_m"] < MIN_SEGMENT_M or sweep > 360.0:
            raise n.error("end_deg", f"an arc of 0..360 deg from start_deg, at least "
                          f"{MIN_SEGMENT_M} m long (got {sweep:g} deg)")
