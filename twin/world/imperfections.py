"""The imperfection model: what makes the twin's sensors, robot and site less than ideal.

One optional ``imperfections:`` section of the world file, read by the world loader::

    imperfections:
      preset: ideal | datasheet | paper          # default ideal: every term zero
      scanner: {per_beam_time, motion_chunks, exit_diameter_m, divergence_rad, sub_beams,
                range_walk_m, range_sigma_per_m, angle_jitter_rad, dropout_prob, spurious_prob}
      scanner_defaults: {mount_error, mount_tilt_rad, range_offset_m, range_scale,
                         angle_offset_rad, time_offset_s}      # every scanner, then ...
      scanners: {<scanner body name>: {same keys as scanner_defaults}}   # ... per scanner
      robot: {odometry_scale: [sx, sy, syaw], slip_per_m_s2}
      floor: {slope_rad: [about_x, about_y], unevenness_rad, wavelength_m,
              regions: [{origin_m: [x, y], size_m: [sx, sy], slope_rad: [ax, ay]}]}
      site: {pole_tilt_rad, bump_m, bump_fraction, diameter_error_m, survey_sigma_rel, seed}

The keys given override the preset's (per scanner: key by key). Every default, its unit and
its source ("datasheet: ..." / "assumption: ...") is listed in ``docs/imperfections.md``.
The terms are grouped into the named :data:`SOURCES` of the error budget; :meth:`restricted`
keeps some sources and zeroes the others. The section is read by
:func:`twin.world.imperfections_file.parse_imperfections`.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

PRESETS_NAMES = ("ideal", "datasheet", "paper")


@dataclass(frozen=True)
class ScannerModel:
    """Terms shared by every scanner (the R2000 type)."""

    per_beam_time: bool = False  # each beam leaves at its own instant (motion distortion)
    motion_chunks: int = 36  # beams cast per common origin when the scanner moves
    exit_diameter_m: float = 0.0  # beam footprint: exit diameter ...
    divergence_rad: float = 0.0  # ... plus full-angle divergence x range
    sub_beams: int = 5  # sub-beams across the footprint, on beams next to an edge
    range_walk_m: float = 0.0  # range change of a full-scale echo (vs one at 32)
    range_sigma_per_m: float = 0.0  # range noise sigma grows by this per metre
    angle_jitter_rad: float = 0.0  # per-beam angular jitter (1 sigma)
    dropout_prob: float = 0.0  # a return is lost
    spurious_prob: float = 0.0  # a beam returns a weak echo at a random shorter range


@dataclass(frozen=True)
class ScannerTerms:
    """Per-scanner terms: TRUE mount = nominal + error (base frame), range and angle biases."""

    mount_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # dx_m, dy_m, dyaw_rad
    mount_tilt_rad: tuple[float, float] = (0.0, 0.0)  # roll, pitch of the scan plane
    range_offset_m: float = 0.0  # r_meas = r (1 + range_scale) + range_offset_m
    range_scale: float = 0.0
    angle_offset_rad: float = 0.0  # encoder zero: true beam angle = reported + offset
    time_offset_s: float = 0.0  # scan stamp minus true acquisition time (odometry clock)


@dataclass(frozen=True)
class RobotTerms:
    odometry_scale: tuple[float, float, float] = (0.0, 0.0, 0.0)  # per-axis scale error
    slip_per_m_s2: float = 0.0  # wheels read |a| * this fraction more speed while accelerating


@dataclass(frozen=True)
class FloorRegion:
    origin_m: tuple[float, float]
    size_m: tuple[float, float]
    slope_rad: tuple[float, float]  # platform tilt about world x and y inside the region


@dataclass(frozen=True)
class FloorTerms:
    slope_rad: tuple[float, float] = (0.0, 0.0)  # everywhere
    unevenness_rad: float = 0.0  # amplitude of a sinusoidal tilt pattern
    wavelength_m: float = 2.0
    regions: tuple[FloorRegion, ...] = ()


@dataclass(frozen=True)
class SiteTerms:
    pole_tilt_rad: float = 0.0  # every pole leans this much, direction random
    bump_m: float = 0.0  # a bumped reflector moved this far after the survey, direction random
    bump_fraction: float = 0.0  # fraction of the reflectors bumped (at least one if > 0)
    diameter_error_m: float = 0.0  # true minus nominal diameter
    survey_sigma_rel: float = 0.0  # extra survey sigma per metre of measured distance
    seed: int = 0  # draws of tilt directions and bumps


@dataclass(frozen=True)
class Imperfections:
    preset: str = "ideal"
    scanner: ScannerModel = field(default_factory=ScannerModel)
    scanner_defaults: ScannerTerms = field(default_factory=ScannerTerms)
    scanners: tuple[tuple[str, ScannerTerms], ...] = ()
    robot: RobotTerms = field(default_factory=RobotTerms)
    floor: FloorTerms = field(default_factory=FloorTerms)
    site: SiteTerms = field(default_factory=SiteTerms)

    def terms(self, scanner: str) -> ScannerTerms:
        return dict(self.scanners).get(scanner, self.scanner_defaults)

    @property
    def is_ideal(self) -> bool:
        """Every source off: the simulation takes today's exact code paths."""
        return not active_sources(self)

    @property
    def scanner_active(self) -> bool:
        """Any term the scanner emulation has to model (the ideal cast path otherwise)."""
        scan_sources = set(SOURCES) - {"odometry", "pole_tilt", "bumped", "diameter", "survey"}
        return bool(scan_sources & set(active_sources(self)))

    def restricted(self, keep: Iterable[str]) -> Imperfections:
        """A copy with only the sources in ``keep`` (names of :data:`SOURCES`) left on."""
        keep = set(keep)
        unknown = keep - set(SOURCES)
        if unknown:
            raise ValueError(f"unknown imperfection sources {sorted(unknown)}")
        out = self
        for name, zero in SOURCES.items():
            if name not in keep:
                out = zero(out)
        return out


def _scanners(imp: Imperfections, **kw: Any) -> Imperfections:
    return replace(imp, scanner_defaults=replace(imp.scanner_defaults, **kw),
                   scanners=tuple((n, replace(t, **kw)) for n, t in imp.scanners))


def _model(imp: Imperfections, **kw: Any) -> Imperfections:
    return replace(imp, scanner=replace(imp.scanner, **kw))


def _site(imp: Imperfections, **kw: Any) -> Imperfections:
    return replace(imp, site=replace(imp.site, **kw))


#: budget sources: name -> the function that switches that source off
SOURCES = {
    "motion_distortion": lambda i: _model(i, per_beam_time=False),
    "footprint": lambda i: _model(i, exit_diameter_m=0.0, divergence_rad=0.0),
    "range_bias": lambda i: _scanners(i, range_offset_m=0.0, range_scale=0.0),
    "range_walk": lambda i: _model(i, range_walk_m=0.0),
    "range_noise": lambda i: _model(i, range_sigma_per_m=0.0),
    "angle": lambda i: _model(_scanners(i, angle_offset_rad=0.0), angle_jitter_rad=0.0),
    "dropouts": lambda i: _model(i, dropout_prob=0.0, spurious_prob=0.0),
    "mount": lambda i: _scanners(i, mount_error=(0.0, 0.0, 0.0)),
    "tilt": lambda i: _scanners(i, mount_tilt_rad=(0.0, 0.0)),
    "time_offset": lambda i: _scanners(i, time_offset_s=0.0),
    "odometry": lambda i: replace(i, robot=RobotTerms()),
    "floor": lambda i: replace(i, floor=FloorTerms()),
    "pole_tilt": lambda i: _site(i, pole_tilt_rad=0.0),
    "bumped": lambda i: _site(i, bump_m=0.0, bump_fraction=0.0),
    "diameter": lambda i: _site(i, diameter_error_m=0.0),
    "survey": lambda i: _site(i, survey_sigma_rel=0.0),
}


def active_sources(imp: Imperfections) -> tuple[str, ...]:
    """Names of the sources that are not zero in ``imp``."""
    return tuple(n for n, zero in SOURCES.items() if zero(imp) != imp)


# -- presets (same schema as the world file; sources in docs/imperfections.md) ------------------
_DATASHEET: dict[str, Any] = {
    "scanner": {"per_beam_time": True, "exit_diameter_m": 0.002, "divergence_rad": 0.0005,
                "sub_beams": 5, "range_walk_m": -0.005, "range_sigma_per_m": 0.0001,
                "angle_jitter_rad": 8.7e-5, "dropout_prob": 0.001, "spurious_prob": 0.0002},
    "scanners": {
        "scanner_front_left": {"mount_error": [0.002, -0.002, 0.0017],
                               "mount_tilt_rad": [0.0035, -0.0035], "range_offset_m": 0.005,
                               "range_scale": 1e-4, "angle_offset_rad": 1.7e-4,
                               "time_offset_s": 0.002},
        "scanner_rear_right": {"mount_error": [-0.002, 0.002, -0.0017],
                               "mount_tilt_rad": [-0.0035, 0.0035], "range_offset_m": -0.005,
                               "range_scale": -1e-4, "angle_offset_rad": -1.7e-4,
                               "time_offset_s": 0.002},
    },
    "robot": {"odometry_scale": [0.005, -0.005, 0.01], "slip_per_m_s2": 0.02},
    "floor": {"slope_rad": [0.0015, 0.0], "unevenness_rad": 0.001, "wavelength_m": 2.0},
    "site": {"pole_tilt_rad": 0.0087, "bump_m": 0.02, "bump_fraction": 0.1,
             "diameter_error_m": 0.001, "survey_sigma_rel": 0.0002, "seed": 0},
}
# fitted by scripts/fit_paper.py (issue 11 item 4, case A "plausible", seed 1, 3600 beams): the
# datasheet terms plus what brings the twin's static station errors with the paper's own maps
# closest to Table 3 within the bounds stated in that script. Every fitted term ends on its
# bound (mounts +-10 mm / 0.5 deg, range offsets +-30 mm, one pole bumped 50 mm, poles tilted
# 1 deg): the worst plausible robot, still 113 / 72 mm against the paper's 326 / 254 mm.
_PAPER: dict[str, Any] = copy.deepcopy(_DATASHEET)
_PAPER["scanners"]["scanner_front_left"].update(
    {"mount_error": [0.010, 0.010, -0.00527], "range_offset_m": -0.030})
_PAPER["scanners"]["scanner_rear_right"].update(
    {"mount_error": [0.010, 0.010, -0.00757], "range_offset_m": 0.030})
_PAPER["site"].update({"bump_m": 0.05, "pole_tilt_rad": 0.01745})
PRESETS: dict[str, dict[str, Any]] = {"ideal": {}, "datasheet": _DATASHEET, "paper": _PAPER}
