"""Where walls meet: each wall's path ends moved so that the walls' solids tile the plan.

Imported units end flush with their paths (``flush_ends``, no bead overhang), so the paths
themselves must run face to face. The rule, per end of a wall A that lies in (or on the face
of) a straight wall B crossing it at more than ``MIN_ANGLE_DEG``:

* **T-joint** (B runs past A's end: no end of B near it): A is the butting wall; its end goes
  to B's near face (the face on A's side).
* **L-joint** (an end of B lies near A's end too): the wall of higher rank (thicker, then
  longer, then the smaller entity id) is the through wall and runs to the other's far face;
  the other stops at the through wall's near face. Both ends are moved from the other's
  centreline line and thickness only, so the result does not depend on the order.

A wall end at no other wall keeps the extent of its own body (``twin.building.ifc``). The
moved end is square to A: for walls meeting at right angles the solids neither overlap nor
leave a hole; at an oblique joint a sliver of width ~ t * |cot(angle)| / 2 remains (the
importer's joints notes list each joint). Curved walls (arcs) as B are not joined (their ends
keep their body's extent); an arc's own end moves along its tangent like a straight end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from twin.building.model import FloatArray, Opening, Wall

#: assumption: a wall drawn to another's face lies within 2 cm of it (CAD snapping; the
#: FZK-Haus is exact to the mm), and a joint needs walls at more than 30 deg to each other.
JOINT_TOL_M = 0.02
MIN_ANGLE_DEG = 30.0


@dataclass(frozen=True)
class Joint:
    wall: str  # the moved wall's name
    end: str  # "start" | "end"
    kind: str  # "T" | "L-through" | "L-butting"
    other: str
    moved_m: float  # > 0: the end moved outward (extended), < 0: pulled back


def _end(w: Wall, which: str) -> tuple[FloatArray, FloatArray]:
    """End point and outward unit direction (along the path, away from the wall)."""
    s = 0.0 if which == "start" else w.length_m
    p = w.point_at(s)
    eps = min(1e-3, 0.5 * w.length_m)
    q = w.point_at(eps if which == "start" else w.length_m - eps)
    u = (p - q) / np.linalg.norm(p - q)
    return p, u


def _rank(w: Wall) -> tuple[float, float, str]:
    return (-round(w.thickness_m, 4), -round(w.length_m, 4), w.entity + w.name)


def _move(a: Wall, which: str, b: Wall) -> tuple[float, str] | None:
    """How far A's end ``which`` moves outward at its joint with straight wall B (None: no
    joint), and the joint's kind."""
    if b.is_arc or b is a:
        return None
    p, u = _end(a, which)
    bs, be = np.asarray(b.start), np.asarray(b.end)
    d = (be - bs) / b.length_m
    n = np.array([-d[1], d[0]])
    un = float(u @ n)
    if abs(un) < math.sin(math.radians(MIN_ANGLE_DEG)):
        return None
    sb, nb = float((p - bs) @ d), float((p - bs) @ n)
    hb, ha = 0.5 * b.thickness_m, 0.5 * a.thickness_m
    if abs(nb) > hb + JOINT_TOL_M or not -ha - JOINT_TOL_M <= sb <= b.length_m + ha + JOINT_TOL_M:
        return None
    near_side = -math.copysign(1.0, un)  # A's interior lies behind its end, against u
    corner = min(math.dist(p, bs), math.dist(p, be)) <= ha + hb + JOINT_TOL_M
    if not corner:
        kind, face = "T", near_side * hb
    elif _rank(a) < _rank(b):
        kind, face = "L-through", -near_side * hb
    else:
        kind, face = "L-butting", near_side * hb
    return (face - nb) / un, kind


def _shifted(w: Wall, d0: float, d1: float) -> Wall:
    """The wall with its start moved outward by d0 and its end by d1 (openings follow)."""
    ops = tuple(Opening(o.entity, o.kind, o.s0_m + d0, o.s1_m + d0, o.z0_m, o.z1_m)
                for o in w.openings)
    if w.center is not None:
        sign = 1.0 if w.end_deg >= w.start_deg else -1.0
        k = 180.0 / (math.pi * w.radius_m)
        return replace(w, start_deg=w.start_deg - sign * d0 * k,
                       end_deg=w.end_deg + sign * d1 * k, openings=ops)
    a, b = np.asarray(w.start), np.asarray(w.end)
    d = (b - a) / w.length_m
    s, e = a - d0 * d, b + d1 * d
    return replace(w, start=(float(s[0]), float(s[1])), end=(float(e[0]), float(e[1])),
                   openings=ops)


def join_walls(walls: tuple[Wall, ...]) -> tuple[tuple[Wall, ...], tuple[Joint, ...]]:
    """The walls with their ends moved to the joint rule (module docstring), and the joints."""
    out, joints = [], []
    for a in walls:
        moved = {}
        for which in ("start", "end"):
            hits = [(m, b) for b in walls if (m := _move(a, which, b)) is not None]
            if hits:
                (delta, kind), b = min(hits, key=lambda h: abs(h[0][0]))
                moved[which] = delta
                joints.append(Joint(a.name, which, kind, b.name, delta))
        out.append(_shifted(a, moved.get("start", 0.0), moved.get("end", 0.0)))
    return tuple(out), tuple(joints)
