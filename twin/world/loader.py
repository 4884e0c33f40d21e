"""The one place world YAML files are read: parse, validate, build :class:`World`.

Every problem becomes an :class:`~twin.errors.InputError` naming the file, the key and
what was expected; nothing is half-built.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

from twin.errors import InputError
from twin.tools.validate import MAX_COORD_M, MAX_REFLECTOR_M, Node, check_vec, load_yaml
from twin.world.arm import arm_geometry
from twin.world.faults import installations, parse_faults
from twin.world.imperfections_file import parse_imperfections
from twin.world.layout_checks import auto_headings, check_layout
from twin.world.limits import check_plan_cells, check_wall_chunks
from twin.world.scanners import (
    SCANNER_KEYS,
    check_footprint,
    mjcf_scanners,
    scanner_config,
    scanner_overrides,
)
from twin.world.schema import (
    Plan,
    Reflector,
    RobotConfig,
    ScannerConfig,
    Station,
    SurveyConfig,
    Unit,
    UnitSource,
    WallConfig,
    World,
    WorldObject,
)
from twin.world.tolerance import parse_print_tolerance
from twin.world.units import (
    MIN_SEGMENT_M,
    UNIT_PARAMS,
    UNIT_TYPES,
    check_unit_shape,
    unit_geometry,
)

TOP_KEYS = ("name", "description", "robot", "scanner", "scanners", "reflector_defaults",
            "reflectors", "survey", "plan", "walls", "units", "stations", "home", "objects",
            "faults", "imperfections", "print_tolerance")
SIDES = {"left": 1, "right": -1, "gauge": 0}
#: Largest plan side (m). Assumption: one building of a printing robot, not a city block;
#: the scanners see 30 m and the builder lays out geoms over the plan.
MAX_PLAN_M = 1000.0
#: Largest angle in degrees (assumption: yaws are within a few turns; 1e300 loses all digits).
MAX_ANGLE_DEG = 3600.0


def load_world(path: str | Path, preset: str | None = None) -> World:
    """Read and validate a world file; ``preset`` replaces its ``imperfections.preset``."""
    p = Path(path)
    src = str(p)
    root = Node(src, "", load_yaml(p), TOP_KEYS)
    robot = _robot(root, p.parent)
    scanner = _scanner(root)
    reflectors = _reflectors(root)
    survey = _survey(root, {r.id for r in reflectors if r.surveyed})
    pn = root.child("plan", ("origin_m", "size_m"))
    size = pn.vec("size_m", 2)
    if min(size) <= 0 or max(size) > MAX_PLAN_M:
        raise pn.error("size_m", f"two positive lengths of at most {MAX_PLAN_M:g} m")
    check_plan_cells(pn, size)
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
    units = _units(root, walls)
    stations, auto = _stations(root, {u.id for u in units})
    hn = root.child("home", ("xy", "yaw_deg"))
    hxy = hn.vec("xy", 2)
    home = (hxy[0], hxy[1], math.radians(hn.num("yaw_deg", 0.0, abs_max=MAX_ANGLE_DEG)))
    if not (plan.origin_xy[0] <= hxy[0] <= plan.origin_xy[0] + plan.size_xy[0]
            and plan.origin_xy[1] <= hxy[1] <= plan.origin_xy[1] + plan.size_xy[1]):
        raise hn.error("xy", f"a home inside the plan (origin {list(plan.origin_xy)}, size "
                       f"{list(plan.size_xy)} m), got {list(hxy)}")
    objects = _objects(root)
    imperfections = parse_imperfections(root, preset=preset)
    overrides = scanner_overrides(root, scanner, robot.scanners)
    faults = parse_faults(root, {r.id: (r.diameter_m, r.height_m, r.reflectivity)
                                 for r in reflectors}, [s.id for s in stations], robot.scanners)
    faults += installations(root.source, reflectors, [s.id for s in stations], len(faults))
    world = World(
        name=root.text("name"), source=src, robot=robot, scanner=scanner,
        reflectors=tuple(reflectors), survey=survey, plan=plan, walls=walls,
        units=tuple(units), stations=tuple(stations), home=home, objects=tuple(objects),
        imperfections=imperfections, scanner_overrides=overrides, faults=faults,
        print_tolerance=parse_print_tolerance(root, {r.id for r in reflectors}),
    )
    check_wall_chunks(world)
    world = auto_headings(world, auto)
    check_layout(world)
    return world


def _robot(root: Node, base: Path) -> RobotConfig:
    n = root.child("robot", ("model", "footprint_m", "arm_base_xy_m", "reach_m", "clearance_m"))
    model, scanners, xml = mjcf_scanners(n, base)
    try:
        arm = arm_geometry(xml)
    except ValueError as exc:
        raise n.error("model", f"a robot model with the KUKA-like arm ({exc})") from None
    d = RobotConfig(model=str(model))
    reach = n.vec("reach_m", 2, list(d.reach_m))
    if not 0 <= reach[0] < reach[1]:
        raise n.error("reach_m", "[min, max] with 0 <= min < max")
    footprint = n.vec("footprint_m", 2, list(d.footprint_m))
    check_footprint(n, footprint, xml, scanners)
    return RobotConfig(
        model=str(model),
        footprint_m=footprint,  # type: ignore[arg-type]
        arm_base_xy_m=n.vec("arm_base_xy_m", 2, list(d.arm_base_xy_m)),  # type: ignore[arg-type]
        reach_m=reach,  # type: ignore[arg-type]
        clearance_m=n.num("clearance_m", d.clearance_m, lo=0.0, hi=10.0),
        scanners=scanners, arm=arm,
    )


def _scanner(root: Node) -> ScannerConfig:
    return scanner_config(root.child("scanner", SCANNER_KEYS, {}), ScannerConfig())


def _reflectors(root: Node) -> list[Reflector]:
    dn = root.child("reflector_defaults", ("diameter_m", "height_m", "reflectivity"), {})
    dd = dn.num("diameter_m", 0.08, lo=0.0, lo_open=True, hi=MAX_REFLECTOR_M)
    dh = dn.num("height_m", 1.2, lo=0.0, lo_open=True, hi=MAX_REFLECTOR_M * 10)
    dr = dn.num("reflectivity", 1.0, lo=0.0, hi=1.0)
    out: list[Reflector] = []
    for key, raw in root.items("reflectors"):
        n = Node(root.source, key, raw, ("id", "xy", "side", "diameter_m", "height_m",
                                         "reflectivity", "surveyed", "installed_at"))
        out.append(Reflector(
            id=n.ident("id"), xy=n.vec("xy", 2),  # type: ignore[arg-type]
            diameter_m=n.num("diameter_m", dd, lo=0.0, lo_open=True, hi=MAX_REFLECTOR_M),
            height_m=n.num("height_m", dh, lo=0.0, lo_open=True, hi=MAX_REFLECTOR_M * 10),
            reflectivity=n.num("reflectivity", dr, lo=0.0, hi=1.0),
            side=SIDES[n.text("side", choices=tuple(SIDES))],
            surveyed=n.boolean("surveyed", True),
            installed_at=n.text("installed_at") if n.has("installed_at") else None,
        ))
    if len(out) < 3:
        raise InputError(root.source, "reflectors", "at least 3 reflectors")
    if sum(r.surveyed for r in out) < 3:
        raise InputError(root.source, "reflectors", "at least 3 reflectors with surveyed: true")
    _unique(root.source, "reflectors", [r.id for r in out])
    for (_, a), (j, b) in itertools.combinations(enumerate(out), 2):
        if math.dist(a.xy, b.xy) < 0.5 * (a.diameter_m + b.diameter_m):
            raise InputError(root.source, f"reflectors[{j}].xy",
                             f"a position apart from {a.id} (coincident reflectors {a.id}/{b.id})")
    return out


def _survey(root: Node, ids: set[str]) -> SurveyConfig:
    n = root.child("survey", ("sigma_m", "sigma_rel", "max_range_m", "pairs", "gauge"), {})
    d = SurveyConfig()
    raw_gauge = n.raw("gauge", list(d.gauge))
    gauge = tuple(raw_gauge) if isinstance(raw_gauge, list) else ()
    if (len(gauge) != 2 or any(not isinstance(g, str) or g not in ids for g in gauge)
            or gauge[0] == gauge[1]):
        raise n.error("gauge", f"two distinct reflector ids, got {list(gauge)}")
    pairs = None
    if n.raw("pairs", None) is not None:
        pairs = []
        for key, raw in n.items("pairs"):
            if (not isinstance(raw, list) or len(raw) != 2 or raw[0] == raw[1]
                    or any(not isinstance(x, str) or x not in ids for x in raw)):
                raise InputError(root.source, key,
                                 f"a pair of distinct known reflector ids, got {raw}")
            pairs.append((str(raw[0]), str(raw[1])))
    return SurveyConfig(
        sigma_m=n.num("sigma_m", d.sigma_m, lo=0.0, hi=1.0),
        sigma_rel=n.num("sigma_rel", d.sigma_rel, lo=0.0, hi=1.0),
        max_range_m=n.opt_num("max_range_m", lo=0.0, lo_open=True, hi=MAX_COORD_M),
        pairs=tuple(pairs) if pairs is not None else None,
        gauge=(str(gauge[0]), str(gauge[1])),
    )


def _units(root: Node, walls: WallConfig) -> list[Unit]:
    out: list[Unit] = []
    for key, raw in root.items("units"):
        typ = raw.get("type") if isinstance(raw, dict) else None
        if typ not in UNIT_TYPES:
            raise InputError(root.source, f"{key}.type",
                             f"one of {', '.join(UNIT_TYPES)}, got {typ!r}")
        n = Node(root.source, key, raw, ("id", "type", *UNIT_PARAMS[typ], "thickness_m",
                                         "height_m", "flush_ends", "source"))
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
                params[p] = n.num(p, lo=MIN_SEGMENT_M, hi=MAX_PLAN_M)
            elif p in ("start_deg", "end_deg"):
                params[p] = n.num(p, abs_max=MAX_ANGLE_DEG)
            else:  # stem_m (signed), flange_m
                params[p] = n.num(p, abs_max=MAX_PLAN_M)
                if abs(params[p]) < MIN_SEGMENT_M:
                    raise n.error(p, f"a length of at least {MIN_SEGMENT_M} m")
        check_unit_shape(n, params)
        source = None
        if n.has("source"):
            sn = n.child("source", ("file", "entity"))
            source = UnitSource(sn.text("file"), sn.text("entity"))
        out.append(Unit(id=n.ident("id"), type=str(typ), geometry=unit_geometry(str(typ), params),
                        thickness_m=n.opt_num("thickness_m", lo=0.0, lo_open=True), source=source,
                        height_m=n.opt_num("height_m", lo=0.0, lo_open=True, hi=walls.height_m),
                        flush_ends=n.boolean("flush_ends", False)))
    _unique(root.source, "units", [u.id for u in out])
    return out


def _stations(root: Node, unit_ids: set[str]) -> tuple[list[Station], list[int]]:
    """The stations and the indices of those with ``yaw_deg: auto`` (heading NaN here)."""
    out: list[Station] = []
    auto: list[int] = []
    for key, raw in root.items("stations"):
        n = Node(root.source, key, raw, ("id", "xy", "yaw_deg", "unit"))
        unit = n.text("unit")
        if unit not in unit_ids:
            raise n.error("unit", f"the id of a unit in 'units', got {unit!r}")
        if n.raw("yaw_deg", None) == "auto":
            auto.append(len(out))
            yaw_rad = math.nan
        else:
            yaw_rad = math.radians(n.num("yaw_deg", abs_max=MAX_ANGLE_DEG))
        out.append(Station(n.ident("id"), n.vec("xy", 2), yaw_rad, unit))  # type: ignore[arg-type]
    if not out:
        raise InputError(root.source, "stations", "at least one station")
    _unique(root.source, "stations", [s.id for s in out])
    _unique(root.source, "stations[].unit", [s.unit for s in out])
    return out, auto


def _objects(root: Node) -> list[WorldObject]:
    out: list[WorldObject] = []
    for key, raw in root.items("objects", None):
        n = Node(root.source, key, raw, ("id", "shape", "pos", "size", "yaw_deg", "reflectivity"))
        shape = n.text("shape", choices=("box", "cylinder"))
        size = n.vec("size", 3 if shape == "box" else 2)
        if min(size) <= 0:
            raise n.error("size", "positive half sizes")
        out.append(WorldObject(n.ident("id"), shape, n.vec("pos", 3), size,  # type: ignore[arg-type]
                               math.radians(n.num("yaw_deg", 0.0, abs_max=MAX_ANGLE_DEG)),
                               n.num("reflectivity", lo=0.0, hi=1.0)))
    _unique(root.source, "objects", [o.id for o in out])
    return out


def _unique(source: str, key: str, names: list[str]) -> None:
    seen: set[str] = set()
    for i, name in enumerate(names):
        if name in seen:
            raise InputError(source, f"{key}[{i}]", f"a unique id ({name!r} is used twice)")
        seen.add(name)
