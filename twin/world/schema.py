"""World description as frozen dataclasses: what a world YAML file says, validated.

Every number here carries its unit in its name. Defaults are assumptions, documented in
``worlds/README.md``; the paper's own numbers come from its Tables 2 and 3.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from twin.core.robot_dims import ARM_BASE_XY_M, CLEARANCE_M, FOOTPRINT_M, REACH_M
from twin.world.arm import ArmGeometry
from twin.world.faults import Fault
from twin.world.imperfections import Imperfections
from twin.world.tolerance import PrintTolerance, reference_xy, unit_tolerance_m
from twin.world.units import UnitGeometry


@dataclass(frozen=True)
class Reflector:
    """A cylindrical retro-reflective landmark standing on the floor."""

    id: str
    xy: tuple[float, float]
    diameter_m: float
    height_m: float
    reflectivity: float
    side: int  # +1 left of the directed gauge line l1->l2, -1 right, 0 for gauge reflectors
    surveyed: bool = True  # False: stands on site but is not in the survey (``twin map``)
    installed_at: str | None = None  # a station id: absent for the scans until it is served


@dataclass(frozen=True)
class SurveyConfig:
    """How the reflector-to-reflector distances are measured (paper section 3.1)."""

    sigma_m: float = 0.01
    sigma_rel: float = 0.0
    max_range_m: float | None = None
    pairs: tuple[tuple[str, str], ...] | None = None
    gauge: tuple[str, str] = ("l1", "l2")


@dataclass(frozen=True)
class IntensityModel:
    """Echo amplitude of a beam (R2000-like 32..4095 scale).

    ``amplitude = 4095 * reflectivity * cos(incidence)**incidence_exponent
    * min(1, (r_ref_m / range)**range_exponent)``, times (1 + noise_rel * N(0, 1)).
    """

    r_ref_m: float = 4.0
    range_exponent: float = 0.5
    incidence_exponent: float = 0.8
    noise_rel: float = 0.05
    threshold: float = 1200.0


@dataclass(frozen=True)
class ScannerConfig:
    """One R2000's settings: the world's ``scanner:`` section is the default of every scanner,
    a ``scanners: {NAME: {...}}`` entry overrides it for one (see :meth:`World.scanner_for`)."""

    height_m: float = 0.40
    samples: int = 3600
    rate_hz: float = 50.0
    range_min_m: float = 0.1
    range_max_m: float = 30.0
    range_sigma_m: float = 0.005
    intensity: IntensityModel = field(default_factory=IntensityModel)


@dataclass(frozen=True)
class RobotConfig:
    """Robot model file and the planning limits derived from it."""

    model: str  # absolute path of robot.xml
    footprint_m: tuple[float, float] = FOOTPRINT_M
    arm_base_xy_m: tuple[float, float] = ARM_BASE_XY_M  # A1 axis in the base frame
    reach_m: tuple[float, float] = REACH_M  # horizontal nozzle reach from A1 (min, max)
    clearance_m: float = CLEARANCE_M  # free gap kept between the footprint and any wall
    # scanner bodies of the model (a body NAME with a site NAME_site), in model order
    scanners: tuple[str, ...] = ("scanner_front_left", "scanner_rear_right")
    arm: ArmGeometry = field(default_factory=ArmGeometry)  # read from the model's MJCF


@dataclass(frozen=True)
class ScannerOverride:
    """A ``scanners:`` entry: the keys it sets (over the default ``scanner:``) and on/off."""

    name: str
    values: tuple[tuple[str, object], ...] = ()
    enabled: bool = True


@dataclass(frozen=True)
class Plan:
    """Axis-aligned building plan rectangle (world frame)."""

    origin_xy: tuple[float, float]
    size_xy: tuple[float, float]

    def contains(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        x0, y0 = self.origin_xy
        return (x0 + margin_m <= x <= x0 + self.size_xy[0] - margin_m
                and y0 + margin_m <= y <= y0 + self.size_xy[1] - margin_m)


@dataclass(frozen=True)
class WallConfig:
    thickness_m: float = 0.12
    layer_height_m: float = 0.05
    height_m: float = 1.0
    reflectivity: float = 0.08  # printed concrete, diffuse

    @property
    def n_layers(self) -> int:
        return int(round(self.height_m / self.layer_height_m))


@dataclass(frozen=True)
class UnitSource:
    """Where an imported unit comes from: the file and its entity (IFC GlobalId, DXF handle)."""

    file: str
    entity: str


@dataclass(frozen=True)
class Unit:
    id: str
    type: str
    geometry: UnitGeometry
    thickness_m: float | None = None  # None: the world's walls.thickness_m
    source: UnitSource | None = None  # optional, imported units (twin import)
    height_m: float | None = None  # None: the world's walls.height_m (e.g. a window's sill)
    #: False: the bead overhangs the path's ends by half the thickness (closes corners
    #: between units meeting at centreline points); True: the solid ends flush with the
    #: path's ends (imported units: their paths already run face to face, twin.building.joints)
    flush_ends: bool = False

    def wall_thickness_m(self, walls: WallConfig) -> float:
        return walls.thickness_m if self.thickness_m is None else self.thickness_m

    def wall_height_m(self, walls: WallConfig) -> float:
        return walls.height_m if self.height_m is None else self.height_m

    def n_layers(self, walls: WallConfig) -> int:
        """Layers printed for this unit: ``round(height / layer height)``, at least 1 (the
        world's own :attr:`WallConfig.n_layers` when the unit has no height of its own)."""
        if self.height_m is None:
            return walls.n_layers
        return max(1, int(round(self.height_m / walls.layer_height_m)))


@dataclass(frozen=True)
class Station:
    id: str
    xy: tuple[float, float]
    yaw_rad: float
    unit: str


@dataclass(frozen=True)
class WorldObject:
    """Any other object on site (a shiny panel, a vest, a column), box or cylinder."""

    id: str
    shape: str  # "box" | "cylinder"
    pos: tuple[float, float, float]  # centre
    size: tuple[float, ...]  # box: half extents (3); cylinder: radius, half height
    yaw_rad: float
    reflectivity: float


@dataclass(frozen=True)
class World:
    name: str
    source: str
    robot: RobotConfig
    scanner: ScannerConfig
    reflectors: tuple[Reflector, ...]
    survey: SurveyConfig
    plan: Plan
    walls: WallConfig
    units: tuple[Unit, ...]
    stations: tuple[Station, ...]
    home: tuple[float, float, float]
    objects: tuple[WorldObject, ...] = ()
    imperfections: Imperfections = field(default_factory=Imperfections)  # default: ideal
    scanner_overrides: tuple[ScannerOverride, ...] = ()
    faults: tuple[Fault, ...] = ()
    print_tolerance: PrintTolerance = field(default_factory=PrintTolerance)  # DIN 18202

    def unit_tolerance_m(self, uid: str) -> float:
        """Permissible deviation of unit ``uid`` from the site reference (twin.world.tolerance)."""
        ref = reference_xy(self.print_tolerance, {r.id: r.xy for r in self.reflectors},
                           self.survey.gauge)
        return unit_tolerance_m(self.print_tolerance, ref, self.unit(uid).geometry.points(0.05))

    def scanner_for(self, name: str) -> ScannerConfig:
        """The settings of scanner ``name``: :attr:`scanner` with its own entry's keys."""
        for o in self.scanner_overrides:
            if o.name == name:
                return replace(self.scanner, **dict(o.values))  # type: ignore[arg-type]
        return self.scanner

    def scanner_enabled(self, name: str) -> bool:
        return all(o.enabled for o in self.scanner_overrides if o.name == name)

    def surveyed_reflectors(self) -> tuple[Reflector, ...]:
        """The reflectors the survey measures (``surveyed: false`` left out), in world order."""
        return tuple(r for r in self.reflectors if r.surveyed)

    def reflector(self, rid: str) -> Reflector:
        return next(r for r in self.reflectors if r.id == rid)

    def unit(self, uid: str) -> Unit:
        return next(u for u in self.units if u.id == uid)

    def station(self, sid: str) -> Station:
        return next(s for s in self.stations if s.id == sid)
