"""Cold joints: where two units touch, one stops short so the arm clears the other.

Optional (``twin import --cold-joint-m G``; default 0: exact coverage, every joint flush). In
print order, for every unit and every unit printed before it that it touches (its solid within
a few cm of the other's): if one of its own ends is at the other unit, that end is pulled back
by G (the arm then prints it with the wrist G from the standing wall); otherwise the earlier
unit butts into its side (a T), and the earlier unit's touching end is pulled back instead, so
the later one passes it with G to spare. The gaps are left for casting after printing and are
reported as not covered (``twin.building.coverage``). Why: ``twin.building.contacts``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from twin.building.pieces import MIN_PIECE_M, Piece

TOUCH_TOL_M = 0.05  # assumption: the path sampling (5 cm) of the touch test


def _ends(p: Piece) -> list[tuple[str, np.ndarray]]:
    return [("start", p.wall.point_at(p.s0_m)), ("end", p.wall.point_at(p.s1_m))]


def _touching_end(p: Piece, other: Piece) -> str | None:
    """The end of ``p`` that lies at ``other`` (None: no end of p touches it)."""
    pts = other.points(TOUCH_TOL_M)
    reach = 0.5 * (p.wall.thickness_m + other.wall.thickness_m) + TOUCH_TOL_M
    best = min(((float(np.linalg.norm(pts - e, axis=1).min()), k) for k, e in _ends(p)))
    return best[1] if best[0] <= reach else None


def _touch(a: Piece, b: Piece) -> bool:
    d = np.linalg.norm(a.points(TOUCH_TOL_M)[:, None] - b.points(TOUCH_TOL_M)[None], axis=2)
    return float(d.min()) <= 0.5 * (a.wall.thickness_m + b.wall.thickness_m) + TOUCH_TOL_M


def cold_joints(pieces: list[Piece], gap_m: float
                ) -> tuple[list[Piece], list[tuple[Piece, str]]]:
    """The pieces (in print order) with their ends pulled back at the joints (module
    docstring), and the gaps left (as pieces of their walls, with the reason)."""
    out = list(pieces)
    if gap_m <= 0:
        return out, []
    cut: set[tuple[int, str]] = set()
    for k in range(len(out)):
        for i in range(k):
            if not _touch(out[i], out[k]):
                continue
            end = _touching_end(out[k], out[i])
            j, e = (k, end) if end is not None else (i, _touching_end(out[i], out[k]))
            if e is None or (j, e) in cut:
                continue
            p = out[j]
            q = replace(p, s0_m=p.s0_m + gap_m) if e == "start" else \
                replace(p, s1_m=p.s1_m - gap_m)
            if q.length_m >= MIN_PIECE_M:
                out[j] = q
                cut.add((j, e))
    gaps = []
    for p0, p1 in zip(pieces, out, strict=True):
        for a, b in ((p0.s0_m, p1.s0_m), (p1.s1_m, p0.s1_m)):
            if b - a > 1e-9:
                gaps.append((replace(p0, s0_m=a, s1_m=b),
                             f"cold joint of {b - a:.2f} m, cast after printing (the arm "
                             "clears the unit printed before)"))
    return out, gaps
