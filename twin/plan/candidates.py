"""Candidate reflector positions from a plan spec, with the keep-out rules applied.

Sources: polygons filled with a square grid, polylines sampled at a spacing, explicit points,
and the fixed reflectors of the base world (always chosen). Every rejected position keeps its
first failing reason (checked in this order): on a wall, in a station footprint, inside the
plan, in a driving corridor, in a keep-out area, within the minimum spacing of a fixed
reflector, a duplicate of an earlier candidate.

Driving corridors are the straight drives home -> first station -> ... -> last station (world
order) swept by the footprint at the station heading, grown by the robot's clearance
(assumption: the mission's A* paths between neighbouring stations are short and nearly
straight; the verification mission is the check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from twin.plan.spec_types import PlanSpec, Polygon
from twin.world import World
from twin.world.units import distance_to_footprint

FloatArray = NDArray[np.float64]
DUPLICATE_M = 0.01  # assumption: positions closer than 1 cm are the same install point
CORRIDOR_STEP_M = 0.1  # footprint samples along a drive (assumption: < clearance resolution)


@dataclass(frozen=True)
class Candidate:
    id: str
    xy: tuple[float, float]
    source: str  # spec name of the region/line/point, or "fixed"
    cost: float
    fixed: bool = False


@dataclass(frozen=True)
class Rejected:
    xy: tuple[float, float]
    source: str
    reason: str


@dataclass(frozen=True)
class CandidateSet:
    candidates: tuple[Candidate, ...]
    rejected: tuple[Rejected, ...]

    @property
    def xy(self) -> FloatArray:
        return np.array([c.xy for c in self.candidates], dtype=float).reshape(-1, 2)

    @property
    def fixed_idx(self) -> NDArray[np.intp]:
        return np.array([i for i, c in enumerate(self.candidates) if c.fixed], dtype=np.intp)

    def costs(self) -> FloatArray:
        return np.array([c.cost for c in self.candidates], dtype=float)


def inside(poly: Polygon, xy: FloatArray) -> NDArray[np.bool_]:
    return np.asarray(MplPath(np.asarray(poly.xy)).contains_points(xy), dtype=bool)


def grid_in(poly: Polygon, spacing_m: float) -> FloatArray:
    """Square grid (half a spacing in from the bounding box) points inside the polygon."""
    p = np.asarray(poly.xy)
    lo, hi = p.min(axis=0), p.max(axis=0)
    xs = np.arange(lo[0] + spacing_m / 2, hi[0], spacing_m)
    ys = np.arange(lo[1] + spacing_m / 2, hi[1], spacing_m)
    g = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return g[inside(poly, g)] if len(g) else g


def along(points: tuple[tuple[float, float], ...], spacing_m: float) -> FloatArray:
    """Points every ``spacing_m`` (or slightly less) along a polyline, both ends included."""
    out = [np.asarray(points[:1], float)]
    for a, b in zip(points[:-1], points[1:], strict=True):
        a_, b_ = np.asarray(a, float), np.asarray(b, float)
        n = max(1, math.ceil(float(np.linalg.norm(b_ - a_)) / spacing_m - 1e-9))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a_ + t * (b_ - a_))
    return np.concatenate(out)


def drives(world: World) -> list[tuple[str, FloatArray, FloatArray, float]]:
    """(name, start xy, end xy, heading) of the straight drives of the world's station order."""
    poses = [("home", np.asarray(world.home[:2], float), float(world.home[2]))]
    poses += [(s.id, np.asarray(s.xy, float), s.yaw_rad) for s in world.stations]
    return [(f"{a[0]}->{b[0]}", a[1], b[1], b[2]) for a, b in zip(poses[:-1], poses[1:],
                                                                     strict=True)]


def _reasons(world: World, spec: PlanSpec, P: FloatArray, in_plan: NDArray[np.bool_],
             fixed_xy: FloatArray) -> list[str | None]:
    """The first keep-out reason of every point (n, 2), None where it may stand."""
    n = len(P)
    out: list[str | None] = [None] * n
    r = 0.5 * float(np.median([f.diameter_m for f in world.reflectors]))
    half_t = 0.5 * world.walls.thickness_m
    ko = spec.keep_out

    def mark(bad: NDArray[np.bool_], text: object) -> None:
        for i in np.flatnonzero(bad):
            if out[i] is None:
                out[i] = text(i) if callable(text) else str(text)

    for u in world.units:
        gap = cKDTree(u.geometry.points(0.02)).query(P)[0] - half_t - r
        mark(gap < ko.wall_margin_m, lambda i, g=gap, u=u: (
            f"on wall {u.id} ({g[i]:.2f} m from its face, margin {ko.wall_margin_m} m)"))
    L, W = world.robot.footprint_m
    clear = world.robot.clearance_m
    if ko.stations:
        for s in world.stations:
            gap = distance_to_footprint(P, s.xy[0], s.xy[1], s.yaw_rad, L, W) - r
            mark(gap < clear, f"in station {s.id}'s footprint (+ clearance {clear} m)")
    if ko.plan:
        (x0, y0), (sx, sy) = world.plan.origin_xy, world.plan.size_xy
        m = ko.plan_margin_m + r
        bad = ((x0 - m < P[:, 0]) & (P[:, 0] < x0 + sx + m) & (y0 - m < P[:, 1])
               & (P[:, 1] < y0 + sy + m) & ~in_plan)
        mark(bad, "inside the plan" + (f" (+{ko.plan_margin_m} m)" if ko.plan_margin_m else ""))
    if ko.corridors:
        for name, a, b, yaw in drives(world):
            k = max(1, math.ceil(float(np.linalg.norm(b - a)) / CORRIDOR_STEP_M))
            cs = [a + t * (b - a) for t in np.linspace(0.0, 1.0, k + 1)]
            gap = np.min([distance_to_footprint(P, float(c[0]), float(c[1]), yaw, L, W)
                          for c in cs], axis=0) - r
            mark(gap < clear, f"in the driving corridor {name}")
    if ko.arm_sweeps:
        from twin.building.reflectors import ARM_GAP_M, arm_fan
        from twin.building.stations import a1_positions

        for s in world.stations:
            a1 = a1_positions(np.array([s.xy]), s.yaw_rad, world.robot.arm_base_xy_m)[0]
            fan = cKDTree(arm_fan(a1, world.unit(s.unit).geometry.points(0.05)))
            mark(fan.query(P)[0] < ARM_GAP_M, f"in the arm's sweep at station {s.id} "
                 f"(+{ARM_GAP_M} m)")
    for area in ko.areas:
        mark(inside(area, P), f"in keep-out area {area.name}")
    if len(fixed_xy):
        d, j = cKDTree(fixed_xy).query(P)
        mark(d < spec.requirements.min_spacing_m, lambda i: (
            f"within the minimum spacing {spec.requirements.min_spacing_m} m of fixed "
            f"reflector {spec.fixed[int(j[i])]}"))
    return out


def _cost(spec: PlanSpec, xy: FloatArray) -> float:
    if spec.objective.kind == "count":
        return 1.0
    for poly, cost in spec.objective.costs:
        if inside(poly, xy[None])[0]:
            return cost
    return spec.objective.default_cost


def build_candidates(spec: PlanSpec) -> CandidateSet:
    """Every candidate of the spec, fixed reflectors first; rejected ones with their reason."""
    world = spec.world
    raw: list[tuple[str | None, FloatArray, str, bool]] = []
    for reg in spec.regions:
        raw += [(None, p, reg.polygon.name, reg.in_plan) for p in grid_in(reg.polygon,
                                                                           reg.spacing_m)]
    for line in spec.lines:
        raw += [(None, p, line.name, line.in_plan) for p in along(line.points, line.spacing_m)]
    raw += [(pt.id, np.asarray(pt.xy, float), pt.id, pt.in_plan) for pt in spec.points]
    fixed_xy = np.array([world.reflector(i).xy for i in spec.fixed], float).reshape(-1, 2)
    cands = [Candidate(i, (float(world.reflector(i).xy[0]), float(world.reflector(i).xy[1])),
                       "fixed", 0.0, True) for i in spec.fixed]
    P = np.round(np.array([q[1] for q in raw], float).reshape(-1, 2), 4)
    why = _reasons(world, spec, P, np.array([q[3] for q in raw], bool), fixed_xy)
    earlier: dict[int, list[int]] = {}  # point -> earlier points within DUPLICATE_M
    if len(P) > 1:
        for i, j in cKDTree(P).query_pairs(DUPLICATE_M - 1e-12):
            earlier.setdefault(max(i, j), []).append(min(i, j))
    rejected: list[Rejected] = []
    cand_of: dict[int, int] = {}  # kept point -> candidate index
    for n, ((cid, _, src, _), p, reason) in enumerate(zip(raw, P, why, strict=True)):
        xy = (float(p[0]), float(p[1]))
        dup = [cand_of[e] for e in earlier.get(n, []) if e in cand_of]
        if reason is None and dup:
            reason = f"a duplicate of candidate {cands[min(dup)].id}"
        if reason is not None:
            rejected.append(Rejected(xy, src, reason))
            continue
        cand_of[n] = len(cands)
        cands.append(Candidate(cid or f"c{len(cand_of)}", xy, src, _cost(spec, p)))
    return CandidateSet(tuple(cands), tuple(rejected))
