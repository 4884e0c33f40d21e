"""Plan spec: the one place a layout-planning YAML file is read and validated.

Format (every key but ``base_world`` and ``candidates`` optional; unknown keys are errors)::

    name: paper_gaps
    description: free text
    base_world: ../worlds/paper_workshop.yaml   # relative to this file
    candidates:                  # where reflectors may stand
      regions:                   # polygons filled with a square grid of `spacing_m`
        - {name: west, polygon: [[-1.6, 0.5], [0.5, 0.5], [0.5, 13.5], [-1.6, 13.5]],
           spacing_m: 0.5}
      lines:                     # polylines (wall gaps, columns, a fence) sampled every spacing_m
        - {name: gap_top, points: [[2.78, 11.57], [3.32, 11.57]], spacing_m: 0.25,
           in_plan: true}        # in_plan: exempt from the plan keep-out (a gap of the walls)
      points: [{id: p1, xy: [6.6, 4.5]}]
    keep_out:                    # rejected candidates are listed with the reason in the report
      plan: true                 # the plan rectangle (grown by plan_margin_m)
      plan_margin_m: 0.0
      stations: true             # station footprints + the robot's clearance
      corridors: true            # straight drives home -> S1 -> S2 ... swept by the footprint
      wall_margin_m: 0.05        # free gap between a reflector and a wall's face
      arm_sweeps: false          # also the plan area the arm sweeps at each station
      areas: [{name: gate, polygon: [[...], ...]}]
    fixed: [l1, l2]              # base-world reflector ids kept as they are (the survey gauge)
    requirements:
      k: 4                       # reflectors visible at every pose and phase (3 or 4)
      phases: all                # all: every station at every phase; arrival: S_k+1 at phase k
      one_out: true              # still k visible (and the geometry bound) with any one removed
      pl_gate: true              # the mission's print gate: predicted protection level within
                                 # each station's print tolerance (twin/plan/gate.py)
      gate_rounds: 6             # re-optimizations with more reflectors where the gate fails
      max_gdop: 6.0              # null: no geometry bound
      max_crlb_sigma_m: null     # CRLB position sigma bound, from the scanner noise model
      crlb_with_map: false       # ... with the layout's predicted survey map error folded in
      min_spacing_m: 1.0
      matching: {enabled: true, side_tol_m: 0.3, angle_tol_deg: 10.0}
      paths: {enabled: false, spacing_m: 1.0}   # poses along the drives between stations
      arm_postures: [home]       # robot keyframes; visible = visible in every posture
    objective: {kind: count}     # count | weighted ({kind: weighted, default_cost: 1.0,
                                 #   costs: [{polygon: [...], cost: 3.0}]})
    optimizer: {time_limit_s: 60, local_passes: 3, seed: 0}
    station_order: {enabled: false, iterations: 200}   # also: twin plan-layout --order
    compare: ../sweeps/paper_layouts.yaml   # hand-made layouts the report compares with

The values (and every default, with its source) are in :mod:`twin.plan.spec_types`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from twin.errors import InputError
from twin.plan.spec_limits import check_candidates
from twin.plan.spec_types import (
    DEFAULT_ANGLE_TOL_DEG,
    DEFAULT_MAX_GDOP,
    DEFAULT_MIN_SPACING_M,
    DEFAULT_SIDE_TOL_M,
    DEFAULT_TIME_LIMIT_S,
    DEFAULT_WALL_MARGIN_M,
    KeepOut,
    Line,
    Objective,
    OptimizerConfig,
    PlanSpec,
    PointCandidate,
    Polygon,
    Region,
    Requirements,
)
from twin.tools.validate import Node, check_vec, load_yaml, spec_header
from twin.world import World, load_world

TOP_KEYS = ("name", "description", "base_world", "candidates", "keep_out", "fixed",
            "requirements", "objective", "optimizer", "station_order", "compare")
PHASES = ("all", "arrival")
#: GDOP bound: the localizer's own integrity limit (twin/core/integrity.py, NAV350-like).
def load_plan_spec(path: str | Path) -> PlanSpec:
    """Read and validate a plan spec; every error is one :class:`InputError`."""
    p = Path(path)
    src = str(p)
    root = Node(src, "", load_yaml(p), TOP_KEYS)
    name, world_path = spec_header(root, p)
    world = load_world(world_path)
    cn = root.child("candidates", ("regions", "lines", "points"))
    regions = tuple(_region(src, k, v) for k, v in cn.items("regions", []))
    lines = tuple(_line(src, k, v) for k, v in cn.items("lines", []))
    points = tuple(_point(src, k, v) for k, v in cn.items("points", []))
    if not (regions or lines or points):
        raise cn.error("regions", "at least one region, line or point")
    seen: set[str] = set()
    for pt in points:
        if pt.id in seen:
            raise InputError(src, f"{pt.key}.id", f"a unique candidate id ({pt.id!r} twice)")
        seen.add(pt.id)
    check_candidates(src, regions, lines)
    keep = _keep_out(root)
    fixed = _fixed(root, world)
    req = _requirements(root, world)
    if req.crlb_with_map and (req.max_crlb_sigma_m is None
                              or not set(world.survey.gauge) <= set(fixed)):
        raise root.error("requirements.crlb_with_map", "a max_crlb_sigma_m and the survey "
                         f"gauge {', '.join(world.survey.gauge)} among the fixed reflectors")
    obj = _objective(root)
    on = root.child("optimizer", ("time_limit_s", "local_passes", "seed"), {})
    opt = OptimizerConfig(on.num("time_limit_s", DEFAULT_TIME_LIMIT_S, lo=0.1, hi=86400.0),
                          on.integer("local_passes", 3, lo=0, hi=100),
                          on.integer("seed", 0, lo=0))
    sn = root.child("station_order", ("enabled", "iterations"), {})
    compare = None
    if root.has("compare"):
        cp = (p.parent / root.text("compare")).resolve()
        if not cp.is_file():
            raise root.error("compare", f"an existing sweep spec (no file at {cp})")
        compare = str(cp)
    return PlanSpec(src, name, str(world_path), world, regions, lines, points, keep, fixed, req,
                    obj, opt, sn.boolean("enabled", False),
                    sn.integer("iterations", 200, lo=1, hi=100000), compare)


def _xy_list(src: str, key: str, raw: Any, n_min: int) -> tuple[tuple[float, float], ...]:
    if not isinstance(raw, list) or len(raw) < n_min:
        raise InputError(src, key, f"a list of at least {n_min} [x, y] points")
    return tuple((lambda v: (v[0], v[1]))(check_vec(src, f"{key}[{i}]", e, 2))
                 for i, e in enumerate(raw))


def _polygon(src: str, key: str, node: Node, default_name: str) -> Polygon:
    xy = _xy_list(src, f"{key}.polygon", node.raw("polygon"), 3)
    area2 = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(xy, xy[1:] + xy[:1], strict=True))
    if abs(area2) < 1e-9:
        raise InputError(src, f"{key}.polygon", "a polygon with a non-zero area")
    return Polygon(node.text("name", default_name), xy, key)


def _region(src: str, key: str, raw: Any) -> Region:
    n = Node(src, key, raw, ("name", "polygon", "spacing_m", "in_plan"))
    return Region(_polygon(src, key, n, key), n.num("spacing_m", lo=0.05, hi=100.0),
                  n.boolean("in_plan", False))


def _line(src: str, key: str, raw: Any) -> Line:
    n = Node(src, key, raw, ("name", "points", "spacing_m", "in_plan"))
    pts = _xy_list(src, f"{key}.points", n.raw("points"), 2)
    if sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)) <= 0.0:
        raise n.error("points", "a polyline of non-zero length")
    return Line(n.text("name", key), pts, n.num("spacing_m", lo=0.05, hi=100.0),
                n.boolean("in_plan", False), key)


def _point(src: str, key: str, raw: Any) -> PointCandidate:
    n = Node(src, key, raw, ("id", "xy", "in_plan"))
    x, y = n.vec("xy", 2)
    return PointCandidate(n.ident("id"), (x, y), n.boolean("in_plan", False), key)


def _keep_out(root: Node) -> KeepOut:
    n = root.child("keep_out", ("plan", "plan_margin_m", "stations", "corridors",
                                "wall_margin_m", "areas", "arm_sweeps"), {})
    areas = []
    for k, raw in n.items("areas", []):
        a = Node(root.source, k, raw, ("name", "polygon"))
        areas.append(_polygon(root.source, k, a, k))
    return KeepOut(n.boolean("plan", True), n.num("plan_margin_m", 0.0, lo=0.0, hi=50.0),
                   n.boolean("stations", True), n.boolean("corridors", True),
                   n.num("wall_margin_m", DEFAULT_WALL_MARGIN_M, lo=0.0, hi=5.0), tuple(areas),
                   n.boolean("arm_sweeps", False))


def _fixed(root: Node, world: World) -> tuple[str, ...]:
    known = [r.id for r in world.reflectors]
    out: list[str] = []
    for k, v in root.items("fixed", []):
        if not isinstance(v, str) or v not in known:
            raise InputError(root.source, k, f"a reflector id of the base world "
                             f"({', '.join(known)}), got {v!r}")
        if v in out:
            raise InputError(root.source, k, f"an id not already listed ({v!r} twice)")
        out.append(v)
    return tuple(out)


def _requirements(root: Node, world: World) -> Requirements:
    n = root.child("requirements", ("k", "phases", "one_out", "max_gdop", "max_crlb_sigma_m",
                                    "min_spacing_m", "matching", "paths", "arm_postures",
                                    "crlb_with_map", "pl_gate", "gate_rounds"), {})
    mn = n.child("matching", ("enabled", "side_tol_m", "angle_tol_deg"), {})
    pn = n.child("paths", ("enabled", "spacing_m"), {})
    postures = []
    for k, v in n.items("arm_postures", ["home"]):
        if v not in ("home", "print_ready"):
            raise InputError(root.source, k, f"a robot keyframe (home, print_ready), got {v!r}")
        postures.append(str(v))
    if not postures:
        raise n.error("arm_postures", "at least one posture")
    gd = n.raw("max_gdop", DEFAULT_MAX_GDOP)
    max_gdop = None if gd is None else n.num("max_gdop", DEFAULT_MAX_GDOP, lo=1.0, hi=1e6)
    return Requirements(
        k=n.integer("k", 4, lo=3, hi=4), phases=n.text("phases", "all", choices=PHASES),
        one_out=n.boolean("one_out", True), max_gdop=max_gdop,
        max_crlb_sigma_m=n.opt_num("max_crlb_sigma_m", lo=0.0, lo_open=True),
        crlb_with_map=n.boolean("crlb_with_map", False),
        min_spacing_m=n.num("min_spacing_m", DEFAULT_MIN_SPACING_M, lo=0.0, hi=100.0),
        matching=mn.boolean("enabled", True),
        side_tol_m=mn.num("side_tol_m", DEFAULT_SIDE_TOL_M, lo=0.0, hi=10.0),
        angle_tol_rad=math.radians(mn.num("angle_tol_deg", DEFAULT_ANGLE_TOL_DEG, lo=0.0,
                                          hi=90.0)),
        paths=pn.boolean("enabled", False),
        path_spacing_m=pn.num("spacing_m", 1.0, lo=0.1, hi=50.0),
        arm_postures=tuple(dict.fromkeys(postures)),
        pl_gate=n.boolean("pl_gate", True),
        gate_rounds=n.integer("gate_rounds", 6, lo=0, hi=50))


def _objective(root: Node) -> Objective:
    n = root.child("objective", ("kind", "default_cost", "costs"), {})
    kind = n.text("kind", "count", choices=("count", "weighted"))
    costs = []
    for k, raw in n.items("costs", []):
        c = Node(root.source, k, raw, ("name", "polygon", "cost"))
        costs.append((_polygon(root.source, k, c, k), c.num("cost", lo=0.0, lo_open=True)))
    if kind == "count" and (costs or n.has("default_cost")):
        raise n.error("costs" if costs else "default_cost", "no costs unless kind is weighted")
    return Objective(kind, n.num("default_cost", 1.0, lo=0.0, lo_open=True), tuple(costs))
