"""Default reflector layout for an imported building (until a layout planner places them).

TODO(layout planner): another issue builds an optimizing reflector layout planner; when it
lands, ``place_reflectors`` is the one hook to replace (same inputs: the walls, the stations
and home; same output: reflector positions). Until then, the stated default:

- a ring on a rectangle ``RING_OFFSET_M`` outside the plan (the paper's reflectors stand
  outside the plan too, Fig. 10), one every ``RING_SPACING_M`` along it (assumption: the
  paper's nine reflectors are 3-5 m apart around a 10.2 x 4.96 m plan), each moved by a
  seeded jitter (``RING_JITTER_M`` along the edge, up to ``RING_JITTER_M`` outwards): a
  regular row would make the triangle features of the matching (Eqs. 14-18) repeat and put
  reflectors on the gauge line l1-l2 (a degenerate initial trilateration, Eqs. 2-3);
- reflectors inside the outline hugging the walls (``INSIDE_GAP_M`` off a wall face: out of
  the robot's way, which keeps its clearance from walls anyway), spread by farthest-point
  sampling at least ``INSIDE_SPACING_M`` apart, at most ``INSIDE_MAX`` of them, none in a
  doorway (``DOOR_GAP_M`` beyond half the door's width from its centre). Once the
  walls (2.7 m, far above the 0.40 m scan plane) close a room, the ring is out of sight from
  inside it and only these are left to localize against.
Every reflector keeps ``STATION_GAP_M`` from every station footprint and the home pose, and
``ARM_GAP_M`` from the arm's fan at each station (the plan area between the A1 axis and the
unit it prints, which the forearm and wrist sweep; a 1.2 m reflector there is hit by the arm).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from twin.building.footprint import FloatArray
from twin.building.stations import footprint_gaps

RING_OFFSET_M = 0.5
RING_SPACING_M = 4.0
RING_JITTER_M = 0.6
DOOR_GAP_M = 0.5  # assumption: the robot passes a door with its 1.4 m width centred
INSIDE_GAP_M = (0.15, 0.30)
INSIDE_SPACING_M = 2.0
INSIDE_MAX = 12
STATION_GAP_M = 0.3  # assumption: room for the stopping tolerance and the scanner housings
#: assumption: the forearm / wrist collision geoms are ~0.15 m in radius (models/robot), plus
#: the reflector's radius and a margin
ARM_GAP_M = 0.35


def arm_fan(a1_xy: FloatArray, path_xy: FloatArray) -> FloatArray:
    """Plan points (n, 2) of the area the arm sweeps printing ``path_xy`` from ``a1_xy``."""
    t = np.linspace(0.0, 1.0, 16)[None, :, None]
    return np.asarray((a1_xy[None, None, :] + t * (path_xy[:, None, :] - a1_xy)).reshape(-1, 2))


def ring(plan_lo: FloatArray, plan_hi: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Points every ~RING_SPACING_M on the rectangle RING_OFFSET_M outside the plan,
    starting at its lower-left corner, counter-clockwise, jittered (see the module doc)."""
    lo, hi = plan_lo - RING_OFFSET_M, plan_hi + RING_OFFSET_M
    corners = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])
    out = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        L = float(np.linalg.norm(b - a))
        d = (b - a) / L
        outward = np.array([d[1], -d[0]])  # right of a counter-clockwise edge
        n = max(1, math.ceil(L / RING_SPACING_M))
        for t in np.arange(n) / n:
            along = rng.uniform(-0.5, 0.5) * RING_JITTER_M if t > 0 else 0.0
            out.append(a + d * (t * L + along) + outward * rng.uniform(0.0, RING_JITTER_M))
    return np.array(out)


def inside(walls: Sequence[tuple[FloatArray, float]], outline_lo: FloatArray,
           outline_hi: FloatArray, doors: Sequence[tuple[FloatArray, float]]) -> FloatArray:
    """Candidate points inside the outline box at INSIDE_GAP_M from a wall face, out of the
    doorways (centre, width)."""
    g = 0.05
    t = max((h for _, h in walls), default=0.0) * 2.0
    xs = np.arange(outline_lo[0] + t, outline_hi[0] - t + 1e-9, g)
    ys = np.arange(outline_lo[1] + t, outline_hi[1] - t + 1e-9, g)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    gap = np.full(len(P), np.inf)
    for pts, half_t in walls:
        gap = np.minimum(gap, cKDTree(pts).query(P)[0] - half_t)
    keep = (gap >= INSIDE_GAP_M[0]) & (gap <= INSIDE_GAP_M[1])
    for c, width in doors:
        keep &= np.linalg.norm(P - c, axis=1) > 0.5 * width + DOOR_GAP_M
    return np.asarray(P[keep])


def farthest_points(cands: FloatArray, k: int, min_gap_m: float) -> FloatArray:
    """Up to ``k`` candidates, each the farthest from those already chosen, none closer than
    ``min_gap_m`` (deterministic: the first pick is the first candidate)."""
    chosen: list[FloatArray] = []
    d = np.full(len(cands), np.inf)
    while len(chosen) < k and len(cands):
        j = int(np.argmax(d))
        if d[j] < min_gap_m:
            break
        chosen.append(cands[j])
        d = np.minimum(d, np.linalg.norm(cands - cands[j], axis=1))
    return np.array(chosen).reshape(-1, 2)


def place_reflectors(walls: Sequence[tuple[FloatArray, float]],
                     stations: Sequence[tuple[tuple[float, float], float]],
                     home: tuple[float, float, float], *, footprint_m: tuple[float, float],
                     plan_lo: FloatArray, plan_hi: FloatArray, outline_lo: FloatArray,
                     outline_hi: FloatArray, doors: Sequence[tuple[FloatArray, float]],
                     rng: np.random.Generator, fans: Sequence[FloatArray] = ()
                     ) -> tuple[FloatArray, FloatArray]:
    """(ring (n, 2), inside (m, 2)) reflector positions clear of stations, home and the arm's
    fans (see :func:`arm_fan`)."""
    L, W = footprint_m
    poses = [*stations, ((home[0], home[1]), math.degrees(home[2]))]

    def clear(P: FloatArray) -> FloatArray:
        keep = np.ones(len(P), dtype=bool)
        for xy, yaw_deg in poses:
            g = footprint_gaps(np.asarray([xy], float), P, math.radians(yaw_deg), L, W)
            keep &= g >= STATION_GAP_M
        for fan in fans:
            keep &= cKDTree(fan).query(P)[0] >= ARM_GAP_M
        return np.asarray(P[keep])

    out = clear(ring(plan_lo, plan_hi, rng))
    cands = clear(inside(walls, outline_lo, outline_hi, doors)) if walls else np.zeros((0, 2))
    ins = farthest_points(cands, INSIDE_MAX, INSIDE_SPACING_M)
    return out, ins
