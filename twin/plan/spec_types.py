"""The plan spec's values (:mod:`twin.plan.spec` reads them from YAML): candidate regions,
lines and points, keep-outs, requirements, objective and optimizer settings. Every default
names its source next to its constant."""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.core.integrity import IntegrityConfig
from twin.core.matching import MatchingConfig
from twin.world import World

DEFAULT_MAX_GDOP = IntegrityConfig().max_gdop
#: Matching thresholds: the matcher's Eq. 18 tolerances (twin/core/matching.py).
DEFAULT_SIDE_TOL_M = MatchingConfig().side_tol_m
DEFAULT_ANGLE_TOL_DEG = math.degrees(MatchingConfig().angle_tol_rad)
#: Minimum spacing: assumption: two reflectors closer than 1 m merge into one cluster at the
#: far end of the 30 m range only below 0.1 m; 1 m keeps installation and triangles sane.
DEFAULT_MIN_SPACING_M = 1.0
#: Free gap between a reflector and a wall face: assumption (the nozzle's bead tolerance).
DEFAULT_WALL_MARGIN_M = 0.05
#: HiGHS time limit: assumption, a bound that keeps a 5000-candidate plan under a few minutes.
DEFAULT_TIME_LIMIT_S = 60.0


@dataclass(frozen=True)
class Polygon:
    name: str
    xy: tuple[tuple[float, float], ...]
    key: str


@dataclass(frozen=True)
class Region:
    polygon: Polygon
    spacing_m: float
    in_plan: bool


@dataclass(frozen=True)
class Line:
    name: str
    points: tuple[tuple[float, float], ...]
    spacing_m: float
    in_plan: bool
    key: str


@dataclass(frozen=True)
class PointCandidate:
    id: str
    xy: tuple[float, float]
    in_plan: bool
    key: str


@dataclass(frozen=True)
class KeepOut:
    plan: bool = True
    plan_margin_m: float = 0.0
    stations: bool = True
    corridors: bool = True
    wall_margin_m: float = DEFAULT_WALL_MARGIN_M
    areas: tuple[Polygon, ...] = ()
    #: the plan area the arm sweeps at each station (A1 to its unit, with the importer's
    #: ARM_GAP_M, twin.building.reflectors): a 1.2 m post there is hit by the arm. Off by
    #: default (specs written before it keep their candidates).
    arm_sweeps: bool = False


@dataclass(frozen=True)
class Requirements:
    # k >= 4 with one-out (issue 29): three reflectors fix a pose, but a fault mode needs a
    # fourth to be detected and the protection level of a three-reflector fix is unbounded
    k: int = 4
    phases: str = "all"
    one_out: bool = True
    max_gdop: float | None = DEFAULT_MAX_GDOP
    max_crlb_sigma_m: float | None = None
    crlb_with_map: bool = False  # fold the layout's predicted survey map error into the CRLB
    min_spacing_m: float = DEFAULT_MIN_SPACING_M
    matching: bool = True
    side_tol_m: float = DEFAULT_SIDE_TOL_M
    angle_tol_rad: float = math.radians(DEFAULT_ANGLE_TOL_DEG)
    paths: bool = False
    path_spacing_m: float = 1.0  # assumption: a pose per metre of drive (2 footprint widths)
    arm_postures: tuple[str, ...] = ("home",)
    pl_gate: bool = True  # predicted protection level within the print tolerance (gate.py)
    gate_rounds: int = 6  # assumption: outer rounds of the gate (each ~ a few s on the paper)


@dataclass(frozen=True)
class Objective:
    kind: str = "count"  # count | weighted
    default_cost: float = 1.0
    costs: tuple[tuple[Polygon, float], ...] = ()


@dataclass(frozen=True)
class OptimizerConfig:
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    local_passes: int = 3
    seed: int = 0


@dataclass(frozen=True)
class PlanSpec:
    source: str
    name: str
    base_world: str  # absolute path
    world: World
    regions: tuple[Region, ...]
    lines: tuple[Line, ...]
    points: tuple[PointCandidate, ...]
    keep_out: KeepOut
    fixed: tuple[str, ...]
    requirements: Requirements
    objective: Objective
    optimizer: OptimizerConfig
    order_search: bool = False
    order_iterations: int = 200
    compare: str | None = None  # sweep spec whose hand-made layouts the report compares
