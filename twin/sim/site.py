"""The site as it really is (imperfections ``site`` and ``floor``): where the reflectors truly
stand after tilts and bumps, how thick they truly are, how the floor tilts the platform.

Draws come from ``SeedSequence(site.seed)`` with one child stream per source (tilt, bump), so
switching one source off leaves the other's realisation unchanged (the error budget relies on
it). The survey (``twin.mission.maps.survey_map``) measures the reflectors as they stood
BEFORE the bump, at their feet: the map holds the nominal positions and diameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.world.imperfections import FloorTerms
from twin.world.schema import World

TILT_STREAM, BUMP_STREAM = 0, 1


@dataclass(frozen=True)
class TrueReflector:
    id: str
    foot_xy: tuple[float, float]  # centre at the floor, after any bump
    axis: tuple[float, float, float]  # unit vector of the pole axis (0, 0, 1 when vertical)
    diameter_m: float
    height_m: float  # along the axis
    reflectivity: float

    def centre_at(self, z_m: float) -> NDArray[np.float64]:
        """Centre of the cross-section at height ``z_m``: foot + z tan(tilt) (planar)."""
        ax, ay, az = self.axis
        return np.array([self.foot_xy[0] + z_m * ax / az, self.foot_xy[1] + z_m * ay / az])


def true_reflectors(world: World) -> tuple[TrueReflector, ...]:
    site = world.imperfections.site
    n = len(world.reflectors)
    ss = np.random.SeedSequence(site.seed)
    tilt_rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=(TILT_STREAM,)))
    bump_rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=(BUMP_STREAM,)))
    phi_tilt = tilt_rng.uniform(-math.pi, math.pi, n)
    n_bumped = 0 if site.bump_m <= 0 or site.bump_fraction <= 0 else max(
        1, int(round(site.bump_fraction * n)))
    bumped = set(bump_rng.permutation(n)[:n_bumped].tolist())
    phi_bump = bump_rng.uniform(-math.pi, math.pi, n)
    out = []
    t = site.pole_tilt_rad
    for i, r in enumerate(world.reflectors):
        x, y = r.xy
        if i in bumped:
            x += site.bump_m * math.cos(phi_bump[i])
            y += site.bump_m * math.sin(phi_bump[i])
        axis = (math.sin(t) * math.cos(phi_tilt[i]), math.sin(t) * math.sin(phi_tilt[i]),
                math.cos(t))
        out.append(TrueReflector(r.id, (x, y), axis, r.diameter_m + site.diameter_error_m,
                                 r.height_m, r.reflectivity))
    return tuple(out)


def floor_tilt(floor: FloorTerms, x_m: float, y_m: float) -> tuple[float, float]:
    """Platform tilt (about world x, about world y) in rad at base position (x, y)."""
    ax, ay = floor.slope_rad
    if floor.unevenness_rad:
        k = 2.0 * math.pi / floor.wavelength_m
        ax += floor.unevenness_rad * math.sin(k * y_m)
        ay += floor.unevenness_rad * math.sin(k * x_m)
    for reg in floor.regions:
        if (reg.origin_m[0] <= x_m <= reg.origin_m[0] + reg.size_m[0]
                and reg.origin_m[1] <= y_m <= reg.origin_m[1] + reg.size_m[1]):
            ax += reg.slope_rad[0]
            ay += reg.slope_rad[1]
    return ax, ay


def scan_band_m(world: World) -> float:
    """Half height of the band around the scan plane that tilted beams can reach within range:
    (largest mount tilt + floor tilt) x range_max (0 for level scanners on a level floor)."""
    imp = world.imperfections
    terms = [imp.scanner_defaults, *(t for _, t in imp.scanners)]
    tilt = max(max(abs(v) for v in t.mount_tilt_rad) for t in terms)
    fl = imp.floor
    tilt += (max(abs(v) for v in fl.slope_rad) + fl.unevenness_rad
             + max((max(abs(v) for v in r.slope_rad) for r in fl.regions), default=0.0))
    return math.tan(tilt) * world.scanner.range_max_m if tilt > 0 else 0.0
