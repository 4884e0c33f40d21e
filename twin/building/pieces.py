"""Printable pieces of a building's walls: openings cut out, long runs split for reach.

A piece is a path interval [s0, s1] of one wall; it becomes one world unit of an existing
type (``straight`` or ``arc``) whose solid ends flush with its path (``flush_ends``: no bead
overhang), so a piece next to an opening ends exactly at the opening's edge and two pieces of
one wall meet end to end. The wall's own ends are where ``twin.building.joints`` put them
(face to face with the walls it meets). A window cuts the wall like a door; below it a sill
piece as high as the sill spans the opening (the lintel zone above the window is not
printed: a precast lintel goes there). A full-height piece rises to its wall's height
(``height_m`` set where it differs from the world's wall height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from twin.building.model import FloatArray, Wall

MIN_PIECE_M = 0.3  # assumption: shorter solid stubs beside an opening are not worth a station
LAYER_HEIGHT_M = 0.05  # as worlds/paper_workshop.yaml (assumption there: 5 cm print layers)


@dataclass(frozen=True)
class Piece:
    wall: Wall
    s0_m: float
    s1_m: float
    height_m: float | None = None  # None: the world's wall height; a sill piece: the sill's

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


def _piece(wall: Wall, s0: float, s1: float, height_m: float | None,
           dropped: list[tuple[Piece, str]]) -> Piece | None:
    """The piece on [s0, s1], or None (and listed in ``dropped``) if shorter than
    MIN_PIECE_M."""
    p = Piece(wall, s0, s1, height_m)
    if s1 - s0 >= MIN_PIECE_M:
        return p
    dropped.append((p, f"a {s1 - s0:.3f} m stub beside an opening, shorter than "
                       f"{MIN_PIECE_M} m (not worth a station)"))
    return None


def solid_pieces(wall: Wall, world_height_m: float | None = None,
                 dropped: list[tuple[Piece, str]] | None = None) -> list[Piece]:
    """The wall's full-height runs between its openings (doors and windows); they carry the
    wall's height unless it is ``world_height_m`` (None: the world's height is the wall's)."""
    h = None if world_height_m is None or abs(wall.height_m - world_height_m) < 1e-6 \
        else wall.height_m
    out = [] if dropped is None else dropped
    pieces = (_piece(wall, s0, s1, h, out) for s0, s1 in wall.solid_intervals())
    return [p for p in pieces if p is not None]


def sill_pieces(wall: Wall, layer_height_m: float = LAYER_HEIGHT_M,
                dropped: list[tuple[Piece, str]] | None = None) -> list[Piece]:
    """One piece below each window, across its span, as high as its sill above the wall's
    base; none for a sill lower than one print layer."""
    out = [] if dropped is None else dropped
    pieces = (_piece(wall, max(0.0, o.s0_m), min(wall.length_m, o.s1_m), o.z0_m, out)
              for o in wall.openings if o.kind == "window" and o.z0_m >= layer_height_m)
    return [p for p in pieces if p is not None]


def wall_pieces(wall: Wall, layer_height_m: float = LAYER_HEIGHT_M,
                world_height_m: float | None = None,
                dropped: list[tuple[Piece, str]] | None = None) -> list[Piece]:
    """Every printable piece of a wall: its full-height runs, then its window sills (pieces
    too short to print are appended to ``dropped`` with the reason)."""
    return solid_pieces(wall, world_height_m, dropped) + sill_pieces(wall, layer_height_m,
                                                                     dropped)


def split(piece: Piece, n: int) -> list[Piece]:
    """``n`` pieces of equal length (and the piece's own height)."""
    edges = np.linspace(piece.s0_m, piece.s1_m, n + 1)
    return [replace(piece, s0_m=float(a), s1_m=float(b))
            for a, b in zip(edges[:-1], edges[1:], strict=True)]
