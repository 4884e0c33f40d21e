"""How much of each wall the units cover: at floor level, the wall minus its doors.

Per wall (after ``twin.building.joints``), the path intervals of its units (full-height runs
and window sills alike) are compared with [0, length] minus the doors' intervals. Units of one
wall meet end to end (the as-built QA's joint: design path ends within a wall thickness,
``twin.mission.asbuilt``; here they coincide), so any stretch left over is a hole and any
stretch covered twice an overlap. Each is listed with the reason when a piece was left out
(``SitePlan.uncovered``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from twin.building.model import Wall
from twin.building.pieces import Piece

#: assumption: stretches under 5 mm are float and mm rounding of the source, not holes
#: (DIN 18202's tightest flatness limit is 1 mm/0.1 m; a 5 mm joint is grouted anyway).
COVER_TOL_M = 0.005


@dataclass(frozen=True)
class WallCoverage:
    wall: Wall
    target_m: float  # length minus the doors' widths
    covered_m: float  # sum of its units' path lengths
    holes: tuple[tuple[float, float, str], ...]  # (s0, s1, why) not covered
    overlaps: tuple[tuple[float, float], ...]  # covered twice


def _minus(base: list[tuple[float, float]], cuts: Sequence[tuple[float, float]]
           ) -> list[tuple[float, float]]:
    out = base
    for a, b in cuts:
        nxt = []
        for s, e in out:
            if b <= s or a >= e:
                nxt.append((s, e))
                continue
            if a > s:
                nxt.append((s, a))
            if b < e:
                nxt.append((b, e))
        out = nxt
    return out


def wall_coverage(wall: Wall, pieces: Sequence[Piece],
                  left_out: Sequence[tuple[Piece, str]] = ()) -> WallCoverage:
    doors = [(o.s0_m, o.s1_m) for o in wall.openings if o.kind == "door"]
    target = _minus([(0.0, wall.length_m)], doors)
    spans = sorted((p.s0_m, p.s1_m) for p in pieces)
    holes = []
    for s, e in _minus(target, spans):
        if e - s < COVER_TOL_M:
            continue
        why = next((r for p, r in left_out if p.s0_m < e and p.s1_m > s), "no unit planned")
        holes.append((s, e, why))
    overlaps = [(max(a0, b0), min(a1, b1)) for i, (a0, a1) in enumerate(spans)
                for b0, b1 in spans[i + 1:] if min(a1, b1) - max(a0, b0) >= COVER_TOL_M]
    return WallCoverage(wall, sum(e - s for s, e in target),
                        sum(p.length_m for p in pieces), tuple(holes), tuple(overlaps))


def site_coverage(walls: Sequence[Wall], pieces: Sequence[Piece],
                  left_out: Sequence[tuple[Piece, str]] = ()) -> list[WallCoverage]:
    """:func:`wall_coverage` of every wall (pieces matched to walls by entity and name)."""
    def key(w: Wall) -> tuple[str, str]:
        return w.entity, w.name
    return [wall_coverage(w, [p for p in pieces if key(p.wall) == key(w)],
                          [(p, r) for p, r in left_out if key(p.wall) == key(w)])
            for w in walls]
