"""Printable pieces of a building's walls: door gaps cut out, long runs split for reach.

A piece is a path interval [s0, s1] of one wall; it becomes one world unit of an existing
type (``straight`` or ``arc``). The twin's bead overhangs a unit's ends by half the wall
thickness (``twin.sim.walls.chunk_pieces``), so a piece next to a door stops half a
thickness short of the opening: the printed faces stand exactly at the opening's edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.building.model import FloatArray, Wall

MIN_PIECE_M = 0.3  # assumption: shorter solid stubs beside an opening are not worth a station


@dataclass(frozen=True)
class Piece:
    wall: Wall
    s0_m: float
    s1_m: float

    @property
    def length_m(self) -> float:
        return self.s1_m - self.s0_m

    def params(self) -> dict[str, Any]:
        """Unit type and parameters for the world file (see twin.world.units.UNIT_PARAMS)."""
        w = self.wall
        if w.center is not None:
            return {"type": "arc", "center": [round(w.center[0], 4), round(w.center[1], 4)],
                    "radius_m": round(w.radius_m, 4),
                    "start_deg": round(w.angle_at_deg(self.s0_m), 3),
                    "end_deg": round(w.angle_at_deg(self.s1_m), 3)}
        a, b = w.point_at(self.s0_m), w.point_at(self.s1_m)
        return {"type": "straight", "start": [round(float(a[0]), 4), round(float(a[1]), 4)],
                "end": [round(float(b[0]), 4), round(float(b[1]), 4)]}

    def points(self, spacing_m: float) -> FloatArray:
        n = max(2, int(math.ceil(self.length_m / spacing_m)) + 1)
        return np.array([self.wall.point_at(s) for s in np.linspace(self.s0_m, self.s1_m, n)])


def solid_pieces(wall: Wall) -> list[Piece]:
    """The wall's runs between door-like openings, ends pulled back by half a thickness at
    each opening (the bead's overhang)."""
    half = 0.5 * wall.thickness_m
    out = []
    for s0, s1 in wall.solid_intervals():
        a = s0 + (half if s0 > 0.0 else 0.0)
        b = s1 - (half if s1 < wall.length_m else 0.0)
        if b - a >= MIN_PIECE_M:
            out.append(Piece(wall, a, b))
    return out


def split(piece: Piece, n: int) -> list[Piece]:
    """``n`` pieces of equal length."""
    edges = np.linspace(piece.s0_m, piece.s1_m, n + 1)
    return [Piece(piece.wall, float(a), float(b)) for a, b in zip(edges[:-1], edges[1:],
                                                                   strict=True)]
