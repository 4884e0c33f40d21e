"""The one place world YAML files are read: parse, validate, build :class:`World`.

Every problem becomes an :class:`~twin.errors.InputError` naming the file, the key and
what was expected; nothing is half-built.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.errors import InputError
from twin.tools.validate import Node, check_vec, load_yaml
from twin.world.reach import unit_distances_m
from twin.world.schema import (
    IntensityModel,
    Plan,
    Reflector,
    RobotConfig,
    ScannerConfig,
    Station,
    SurveyConfig,
    Unit,
    WallConfig,
    World,
    WorldObject,
)
from twin.world.units import (
    UNIT_PARAMS,
    UNIT_TYPES,
    distance_to_footprint,
    footprint_corners,
    unit_geometry,
)

TOP_KEYS = ("name", "description", "robot", "scanner", "reflector_defaults", "reflectors",
            "survey", "plan", "walls", "units", "stations", "home", "objects")
SIDES = {"left": 1, "right": -1, "gauge": 0}


def load_world(path: str | Path) -> World:
    """Read and validate a world file."""
    p = Path(path)
    src = str(p)
    root = Node(src, "", load_yaml(p), TOP_KEYS)
    robot = _robot(root, p.parent)
    scanner = _scanner(root)
    reflectors = _reflectors(root)
    survey = _survey(root, {r.id for r in reflectors})
    pn = root.child("plan", ("origin_m", "size_m"))
    size = pn.vec("size_m", 2)
    if min(size) <= 0:
        raise pn.error("size_m", "two positive lengths")
    plan = Plan(pn.vec("origin_m", 2), size)  # type: ignore[arg-type]
    wn = root.child("walls", ("thickness_m", "layer_height_m", "height_m", "reflectivity"), {})
    d = WallConfig()
    walls = WallConfig(
        wn.num("thickness_m", d.thickness_m, lo=0.01, hi=1.0),
        wn.num("layer_height_m", d.layer_height_m, lo=0.005, hi=0.5),
        wn.num("height_m", d.height_m, lo=0.01, hi=5.0),
        wn.num("reflectivity", d.reflectivity, lo=0.0, hi=1.0),
    )
    if walls.height_m <= scanner.height_m:
        raise wn.error("height_m", f"a wall height above the scanner plane ({scanner.height_m} m)")
    units = _units(root)
    stations = _stations(root, {u.id for u in units})
    hn = root.child("home", ("xy", "yaw_deg"))
    hxy = hn.vec("xy", 2)
    home = (hxy[0], hxy[1], math.radians(hn.num("yaw_deg", 0.0)))
    objects = _objects(root)
    world = World(
        name=root.text("name"), source=src, robot=robot, scanner=scanner,
        reflectors=tuple(reflectors), survey=survey, plan=plan, walls=walls,
        units=tuple(units), stations=tuple(stations), home=home, objects=tuple(objects),
    )
    _check_layout(world)
    return world


def _robot(root: Node, base: Path) -> RobotConfig:
    n = root.child("robot", ("model", "footprint_m", "arm_base_xy_m", "reach_m", "clearance_m"))
    model = (base / n.text("model")).resolve()
    if not model.is_file():
        raise n.error("model", f"an existing MJCF file (no file at {model})")
    d = RobotConfig(model=str(model))
    reach = n.vec("reach_m", 2, list(d.reach_m))
    if not 0 <= reach[0] < reach[1]:
        raise n.error("reach_m", "[min, max] with 0 <= min < max")
    return RobotConfig(
        model=str(model),
        footprint_m=n.vec("footprint_m", 2, list(d.footprint_m)),  # type: ignore[arg-type]
        arm_base_xy_m=n.vec("arm_base_xy_m", 2, list(d.arm_base_xy_m)),  # type: ignore[arg-type]
        reach_m=reach,  # type: ignore[arg-type]
        clearance_m=n.num("clearance_m", d.clearance_m, lo=0.0),
    )


def _scanner(root: Node) -> ScannerConfig:
    keys = ("height_m", "samples", "rate_hz", "range_min_m", "range_max_m", "range_sigma_m",
            "intensity")
    n = root.child("scanner", keys, {})
    d = ScannerConfig()
    inn = n.child("intensity", ("r_ref_m", "range_exponent", "incidence_exponent", "noise_rel",
                                "threshold"), {})
    di = IntensityModel()
    intensity = IntensityModel(
        inn.num("r_ref_m", di.r_ref_m, lo=0.0, lo_open=True),
        inn.num("range_exponent", di.range_exponent, lo=0.0),
        inn.num("incidence_exponent", di.incidence_exponent, lo=0.0),
        inn.num("noise_rel", di.noise_rel, lo=0.0),
        inn.num("threshold", di.threshold, lo=32.0, hi=4095.0),
    )
    cfg = ScannerConfig(
        height_m=n.num("height_m", d.height_m, lo=0.05, hi=3.0),
        samples=n.integer("samples", d.samples, lo=72, hi=25200),
        rate_hz=n.num("rate_hz", d.rate_hz, lo=10.0, hi=50.0),
        range_min_m=n.num("range_min_m", d.range_min_m, lo=0.0),
        range_max_m=n.num("range_max_m", d.range_max_m, lo=0.0, lo_open=True),
        range_sigma_m=n.num("range_sigma_m", d.range_sigma_m, lo=0.0),
        intensity=intensity,
    )
    # R2000: the sample rate is capped near 252 kHz (sensors-and-peers.md).
    if cfg.samples * cfg.rate_hz > 252_000 * 1.0001:
        raise n.error("samples", f"samples x rate_hz <= 252000 (R2000 limit), got "
                      f"{cfg.samples} x {cfg.rate_hz:g}")
    if cfg.range_min_m >= cfg.range_max_m:
        raise n.error("range_min_m", "a value below range_max_m")
    return cfg


def _reflectors(root: Node) -> list[Reflector]:
    dn = root.child("reflector_defaults", ("diameter_m", "height_m", "reflectivity"), {})
    dd = dn.num("diameter_m", 0.08, lo=0.0, lo_open=True)
    dh = dn.num("height_m", 1.2, lo=0.0, lo_open=True)
    dr = dn.num("reflectivity", 1.0, lo=0.0, hi=1.0)
    out: list[Reflector] = []
    for key, raw in root.items("reflectors"):
        n = Node(root.source, key, raw, ("id", "xy", "side", "diameter_m", "height_m",
                                         "reflectivity"))
        out.append(Reflector(
            id=n.text("id"), xy=n.vec("xy", 2),  # type: ignore[arg-type]
            diameter_m=n.num("diameter_m", dd, lo=0.0, lo_open=True),
            height_m=n.num("height_m", dh, lo=0.0, lo_open=True),
            reflectivity=n.num("reflectivity", dr, lo=0.0, hi=1.0),
            side=SIDES[n.text("side", choices=tuple(SIDES))],
        ))
    if len(out) < 3:
        raise InputError(root.source, "reflectors", "at least 3 reflectors")
    _unique(root.source, "reflectors", [r.id for r in out])
    for (_, a), (j, b) in itertools.combinations(enumerate(out), 2):
        if math.dist(a.xy, b.xy) < 0.5 * (a.diameter_m + b.diameter_m):
            raise InputError(root.source, f"reflectors[{j}].xy",
                             f"a position apart from {a.id} (coincident reflectors {a.id}/{b.id})")
    return out


def _survey(root: Node, ids: set[str]) -> SurveyConfig:
    n = root.child("survey", ("sigma_m", "sigma_rel", "max_range_m", "pairs", "gauge"), {})
    d = SurveyConfig()
    gauge = tuple(n.raw("gauge", list(d.gauge)))
    if len(gauge) != 2 or any(g not in ids for g in gauge) or gauge[0] == gauge[1]:
        raise n.error("gauge", f"two distinct reflector ids, got {list(gauge)}")
    pairs = None
    if n.raw("pairs", None) is not None:
        pairs = []
        for key, raw in n.items("pairs"):
            if (not isinstance(raw, list) or len(raw) != 2 or raw[0] == raw[1]
                    or any(x not in ids for x in raw)):
                raise InputError(root.source, key,
                                 f"a pair of distinct known reflector ids, got {raw}")
            pairs.append((str(raw[0]), str(raw[1])))
    return SurveyConfig(
        sigma_m=n.num("sigma_m", d.sigma_m, lo=0.0),
        sigma_rel=n.num("sigma_rel", d.sigma_rel, lo=0.0),
        max_range_m=n.opt_num("max_range_m", lo=0.0, lo_open=True),
        pairs=tuple(pairs) if pairs is not None else None,
        gauge=(str(gauge[0]), str(gauge[1])),
    )


def _units(root: Node) -> list[Unit]:
    out: list[Unit] = []
    for key, raw in root.items("units"):
        typ = raw.get("type") if isinstance(raw, dict) else None
        if typ not in UNIT_TYPES:
            raise InputError(root.source, f"{key}.type",
                             f"one of {', '.join(UNIT_TYPES)}, got {typ!r}")
        n = Node(root.source, key, raw, ("id", "type", *UNIT_PARAMS[typ]))
        params: dict[str, Any] = {}
        for p in UNIT_PARAMS[typ]:
            if p in ("start", "end", "center"):
                params[p] = n.vec(p, 2)
            elif p == "vertices":
                verts = n.raw(p)
                if not isinstance(verts, list) or len(verts) != 3:
                    raise n.error(p, "three [x, y] vertices")
                params[p] = [check_vec(root.source, f"{key}.{p}[{i}]", v, 2)
                             for i, v in enumerate(verts)]
            elif p == "radius_m":
                params[p] = n.num(p, lo=0.0, lo_open=True)
            else:
                params[p] = n.num(p)
        if "end" in params and math.dist(params["start"], params["end"]) < 0.05:
            raise n.error("end", "a point at least 0.05 m from start")
        out.append(Unit(id=n.text("id"), type=str(typ), geometry=unit_geometry(str(typ), params)))
    _unique(root.source, "units", [u.id for u in out])
    return out


def _stations(root: Node, unit_ids: set[str]) -> list[Station]:
    out: list[Station] = []
    for key, raw in root.items("stations"):
        n = Node(root.source, key, raw, ("id", "xy", "yaw_deg", "unit"))
        unit = n.text("unit")
        if unit not in unit_ids:
            raise n.error("unit", f"the id of a unit in 'units', got {unit!r}")
        out.append(Station(n.text("id"), n.vec("xy", 2), math.radians(n.num("yaw_deg")), unit))  # type: ignore[arg-type]
    if not out:
        raise InputError(root.source, "stations", "at least one station")
    _unique(root.source, "stations", [s.id for s in out])
    _unique(root.source, "stations[].unit", [s.unit for s in out])
    return out


def _objects(root: Node) -> list[WorldObject]:
    out: list[WorldObject] = []
    for key, raw in root.items("objects", None):
        n = Node(root.source, key, raw, ("id", "shape", "pos", "size", "yaw_deg", "reflectivity"))
        shape = n.text("shape", choices=("box", "cylinder"))
        size = n.vec("size", 3 if shape == "box" else 2)
        if min(size) <= 0:
            raise n.error("size", "positive half sizes")
        out.append(WorldObject(n.text("id"), shape, n.vec("pos", 3), size,  # type: ignore[arg-type]
                               math.radians(n.num("yaw_deg", 0.0)),
                               n.num("reflectivity", lo=0.0, hi=1.0)))
    _unique(root.source, "objects", [o.id for o in out])
    return out


def _unique(source: str, key: str, names: list[str]) -> None:
    seen: set[str] = set()
    for i, name in enumerate(names):
        if name in seen:
            raise InputError(source, f"{key}[{i}]", f"a unique id ({name!r} is used twice)")
        seen.add(name)


def _check_layout(w: World) -> None:
    """Stations inside the plan, clear of every wall, each unit within its station's reach."""
    L, W = w.robot.footprint_m
    half_t = 0.5 * w.walls.thickness_m
    pts = {u.id: u.geometry.points(0.05) for u in w.units}
    x0, y0 = w.plan.origin_xy
    x1, y1 = x0 + w.plan.size_xy[0], y0 + w.plan.size_xy[1]
    for i, u in enumerate(w.units):
        p = pts[u.id]
        if (p[:, 0].min() - half_t < x0 - 1e-9 or p[:, 0].max() + half_t > x1 + 1e-9
                or p[:, 1].min() - half_t < y0 - 1e-9 or p[:, 1].max() + half_t > y1 + 1e-9):
            raise InputError(w.source, f"units[{i}]",
                             f"a unit {u.id} whose wall lies inside the plan")
    for i, s in enumerate(w.stations):
        key = f"stations[{i}]"
        corners = footprint_corners(s.xy[0], s.xy[1], s.yaw_rad, L, W)
        if not all(w.plan.contains(cx, cy) for cx, cy in corners):
            raise InputError(w.source, f"{key}.xy", f"a pose whose {L} x {W} m footprint lies "
                             f"inside the plan (station {s.id})")
        for u in w.units:
            gap = distance_to_footprint(pts[u.id], s.xy[0], s.xy[1], s.yaw_rad, L, W).min() - half_t
            if gap < w.robot.clearance_m:
                raise InputError(w.source, f"{key}.xy", f"a footprint at least "
                                 f"{w.robot.clearance_m} m clear of unit {u.id} (gap {gap:.3f} m)")
        dist, _ = unit_distances_m(w, s)
        lo, hi = w.robot.reach_m
        if dist.min() < lo or dist.max() > hi:
            raise InputError(w.source, f"{key}.unit", f"a unit within the arm's reach "
                             f"[{lo}, {hi}] m (unit {s.unit}: "
                             f"{dist.min():.2f}..{dist.max():.2f} m)")
    for i, r in enumerate(w.reflectors):
        for u in w.units:
            gap = np.linalg.norm(pts[u.id] - np.asarray(r.xy), axis=1).min()
            if gap < half_t + r.diameter_m / 2:
                raise InputError(w.source, f"reflectors[{i}].xy", f"a place off wall unit {u.id}")
