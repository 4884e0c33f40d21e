"""A building's walls as read from a BIM model or a CAD plan, before it becomes a world.

Plain frozen dataclasses in metres, world frame (the file's own plan coordinates, z up from
the storey's floor). A wall is a centreline (a straight segment or a circular arc) with a
thickness and a height; openings are intervals of path length along it with a z range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: assumption: an opening whose bottom lies within 5 cm of the wall's base is a door-like cut
#: down to the floor (thresholds and floor finishes are a few cm).
FLOOR_TOL_M = 0.05


@dataclass(frozen=True)
class Opening:
    """A void in a wall: path interval [s0, s1] along the centreline, heights [z0, z1]."""

    entity: str  # IFC GlobalId or DXF handle of the opening
    kind: str  # "door" (down to the floor) | "window" (from its sill up)
    s0_m: float
    s1_m: float
    z0_m: float
    z1_m: float

    @property
    def width_m(self) -> float:
        return self.s1_m - self.s0_m


@dataclass(frozen=True)
class Wall:
    """One wall: a straight centreline ``start -> end`` or an arc (``center`` set)."""

    entity: str  # IFC GlobalId or DXF handle
    name: str
    start: tuple[float, float]
    end: tuple[float, float]
    thickness_m: float
    height_m: float
    openings: tuple[Opening, ...] = ()
    center: tuple[float, float] | None = None  # arcs: centre, radius, angles (CCW, degrees)
    radius_m: float = 0.0
    start_deg: float = 0.0
    end_deg: float = 0.0

    @property
    def is_arc(self) -> bool:
        return self.center is not None

    @property
    def length_m(self) -> float:
        if self.center is not None:
            return self.radius_m * math.radians(abs(self.end_deg - self.start_deg))
        return math.dist(self.start, self.end)

    def point_at(self, s_m: float) -> FloatArray:
        """Centreline point at path length ``s_m`` from the start."""
        if self.center is not None:
            sign = 1.0 if self.end_deg >= self.start_deg else -1.0
            a = math.radians(self.start_deg) + sign * s_m / self.radius_m
            return np.array([self.center[0] + self.radius_m * math.cos(a),
                             self.center[1] + self.radius_m * math.sin(a)])
        p0, p1 = np.asarray(self.start), np.asarray(self.end)
        return np.asarray(p0 + (p1 - p0) * (s_m / self.length_m))

    def angle_at_deg(self, s_m: float) -> float:
        sign = 1.0 if self.end_deg >= self.start_deg else -1.0
        return self.start_deg + sign * math.degrees(s_m / self.radius_m)

    def solid_intervals(self) -> list[tuple[float, float]]:
        """Path intervals that rise to the wall's full height: the wall minus its openings
        (doors and windows alike; what stands below a window's sill is its own piece)."""
        cuts = sorted((max(0.0, o.s0_m), min(self.length_m, o.s1_m)) for o in self.openings)
        out, s = [], 0.0
        for a, b in cuts:
            if a > s:
                out.append((s, a))
            s = max(s, b)
        if s < self.length_m:
            out.append((s, self.length_m))
        return out


@dataclass(frozen=True)
class Skipped:
    """An element that is not printed, and why."""

    entity: str
    kind: str  # IFC class or DXF entity type
    name: str
    reason: str


@dataclass(frozen=True)
class Building:
    """Walls to print, reflectors drawn in the plan (DXF), what was left out."""

    file: str
    walls: tuple[Wall, ...]
    skipped: tuple[Skipped, ...] = ()
    reflectors: tuple[tuple[str, float, float, float], ...] = ()  # (entity, x, y, diameter_m)
    storey: str = ""
