"""The station policy: after a settled measurement, go (print), re-approach or skip. Pure.

Arrival contract (issue 10): the print path is planned in the ESTIMATED base frame, so an
arrival offset (estimate vs station target) does not misplace the wall as long as the arm still
reaches the unit. Judged on the estimate only, in this order:

1. the drive failed -> skip with the drive's reason;
2. the estimate is not ``ok``, its covariance exceeds the integrity limits or its protection
   level exceeds the station's print tolerance (DIN 18202 by default) -> skip;
3. the estimate is within ``pos_tol_m`` / ``yaw_tol_rad`` of the target -> print;
4. re-approaches left (``max_reapproaches``) -> re-approach;
5. the offset is within ``max_offset_m`` / ``max_yaw_rad`` (the arm still reaches) -> print,
   with the offset reported;
6. else skip: "arrival offset ... after N re-approaches".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from twin.core.geometry import wrap_angle
from twin.core.integrity import IntegrityConfig
from twin.core.localizer import PoseEstimate
from twin.robot.estimator import position_sigma_m
from twin.world.reach import reach_margin_m, unit_distances_m
from twin.world.schema import Station, World

Action = Literal["print", "reapproach", "skip"]


@dataclass(frozen=True)
class ArrivalConfig:
    """The arrival contract (``StationPolicy``), judged on the ESTIMATE, never the truth.

    The print path is planned in the estimated base frame, so an arrival offset (estimate vs
    station target) does not misplace the wall as long as the arm still reaches the unit. The
    robot re-approaches while the settled measurement is off the target by more than
    ``pos_tol_m`` / ``yaw_tol_rad``, at most ``max_reapproaches`` times; then it prints anyway if
    the offset is within ``max_arrival_offset_m`` / ``max_arrival_yaw_rad`` (reported per
    station), else it skips. ``None`` limits are derived per station from the reach margin the
    world loader checks (``twin.world.reach.reach_margin_m``): half of the margin for the
    position offset, the other half for the heading offset at the unit's farthest point
    (assumption: an even split keeps every path point inside the arm's reach ring).
    """

    pos_tol_m: float = 0.01
    yaw_tol_rad: float = 0.005
    max_reapproaches: int = 2  # as the mission did before the contract was written down
    max_arrival_offset_m: float | None = None
    max_arrival_yaw_rad: float | None = None

    def __post_init__(self) -> None:
        for name in ("pos_tol_m", "yaw_tol_rad"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ArrivalConfig.{name} must be > 0")
        if self.max_reapproaches < 0:
            raise ValueError("ArrivalConfig.max_reapproaches must be >= 0")
        for name in ("max_arrival_offset_m", "max_arrival_yaw_rad"):
            v = getattr(self, name)
            if v is not None and not v >= 0:
                raise ValueError(f"ArrivalConfig.{name} must be >= 0 or None")


@dataclass(frozen=True)
class ArrivalLimits:
    """The arrival contract of one station, every limit resolved to a number."""

    pos_tol_m: float
    yaw_tol_rad: float
    max_reapproaches: int
    max_offset_m: float
    max_yaw_rad: float


@dataclass(frozen=True)
class Decision:
    action: Action
    reason: str  # why a station is skipped ('' otherwise)
    offset_m: float  # |estimate - target| in the plane
    yaw_offset_rad: float  # wrapped estimate yaw - target yaw


def arrival_limits(cfg: ArrivalConfig, world: World, station: Station) -> ArrivalLimits:
    """``cfg`` with its ``None`` limits derived from the station's reach margin: half of it for
    the position offset, half for the heading offset at the unit's farthest point."""
    margin = max(reach_margin_m(world, station), 0.0)
    _, rho = unit_distances_m(world, station)
    max_off = 0.5 * margin if cfg.max_arrival_offset_m is None else cfg.max_arrival_offset_m
    max_yaw = (0.5 * margin / max(float(rho.max()), 1e-9) if cfg.max_arrival_yaw_rad is None
               else cfg.max_arrival_yaw_rad)
    return ArrivalLimits(cfg.pos_tol_m, cfg.yaw_tol_rad, cfg.max_reapproaches,
                         max(max_off, cfg.pos_tol_m), max(max_yaw, cfg.yaw_tol_rad))


def print_tolerance_m(override_m: float | None, world: World, station: Station) -> float:
    """The protection level a station must reach to print: ``override_m`` (the mission's
    ``print_tolerance_m``) or, by default, the permissible deviation of its unit (DIN 18202,
    :mod:`twin.world.tolerance`)."""
    if override_m is not None:
        return override_m
    return world.unit_tolerance_m(station.unit)


class StationPolicy:
    def __init__(self, limits: ArrivalLimits, integrity: IntegrityConfig,
                 print_tolerance_m: float = math.inf) -> None:
        self.limits = limits
        self.integrity = integrity
        self.print_tolerance_m = print_tolerance_m

    def decide(self, est: PoseEstimate, target: tuple[float, float, float], n_approaches: int,
               drive_failure: str = "") -> Decision:
        """What to do after approach number ``n_approaches`` (1 = the first drive)."""
        lim, integ = self.limits, self.integrity
        off = float(np.hypot(est.x - target[0], est.y - target[1]))
        yaw_off = float(wrap_angle(est.yaw - target[2]))
        if not math.isfinite(off):
            off, yaw_off = float("nan"), float("nan")

        def skip(reason: str) -> Decision:
            return Decision("skip", reason, off, yaw_off)

        if drive_failure:
            return skip(drive_failure)
        if est.status != "ok":
            why = "; ".join(est.reasons) if est.reasons else est.status
            return skip(f"estimate {est.status}: {why}")
        pl, tol = est.protection_level_m, self.print_tolerance_m
        if not math.isnan(pl) and not pl <= tol:
            return skip(f"protection level {pl * 1e3:.1f} mm above the print tolerance "
                        f"{tol * 1e3:.1f} mm")
        sig = position_sigma_m(est.cov)
        if sig > integ.max_pos_sigma_m:
            return skip(f"position sigma {sig * 1e3:.1f} mm above "
                        f"{integ.max_pos_sigma_m * 1e3:.1f} mm")
        ysig = math.sqrt(float(est.cov[2, 2])) if np.isfinite(est.cov[2, 2]) else float("inf")
        if ysig > integ.max_yaw_sigma_rad:
            return skip(f"heading sigma {math.degrees(ysig):.2f} deg above threshold")
        if off <= lim.pos_tol_m and abs(yaw_off) <= lim.yaw_tol_rad:
            return Decision("print", "", off, yaw_off)
        if n_approaches <= lim.max_reapproaches:
            return Decision("reapproach", "", off, yaw_off)
        if off <= lim.max_offset_m and abs(yaw_off) <= lim.max_yaw_rad:
            return Decision("print", "", off, yaw_off)
        return skip(f"arrival offset {off * 1e3:.1f} mm / {math.degrees(abs(yaw_off)):.2f} deg "
                    f"above {lim.max_offset_m * 1e3:.1f} mm / "
                    f"{math.degrees(lim.max_yaw_rad):.2f} deg after {n_approaches - 1} "
                    f"re-approaches")
