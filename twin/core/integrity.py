"""Integrity of a pose estimate, reported the way a SICK NAV350 does (reflectors used, mean
deviation, covariance) plus a status. Fewer than ``min_reflectors`` (3) distinct reflectors never
yields ``"ok"``, whatever the covariance says."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.consistency import DECOY_RADIUS_M
from twin.core.gates import CHI2_GATE_2DOF as CHI2_GATE_2DOF  # its users import it from here
from twin.core.raim import RaimConfig
from twin.core.smallmat import eigvalsh_sym2

Status = Literal["ok", "degraded", "lost", "ambiguous"]
#: Statuses of a measurement that is no fix (the pose given is the prior echoed, or none).
NO_FIX = frozenset({"lost", "ambiguous"})



@dataclass(frozen=True)
class IntegrityConfig:
    min_reflectors: int = 3  # NAV350 needs three identified reflectors
    max_gdop: float = 6.0
    max_pos_sigma_m: float = 0.03  # largest 1-sigma position axis
    max_yaw_sigma_rad: float = float(np.deg2rad(0.5))
    max_mean_nis: float = 6.0  # mean normalised residual per observation (chi2 2 dof has mean 2)
    max_residual_m: float = 0.05
    # Print tolerance: a fix whose protection level (twin/core/raim.py) exceeds it is not "ok".
    # Assumption (the paper states none): under half the 0.12 m printed wall thickness
    # (worlds/README.md), so a wall placed with this error still overlaps its neighbours by
    # more than half a wall. At 0.03 m the paper mission (optimized map, 4-5 reflectors in
    # view behind printed walls) has protection levels of 30-43 mm and prints 6 of 15
    # stations. Set it per site in the localizer config.
    print_tolerance_m: float = 0.05
    # Solution-separation test, fault exclusion and protection level on every fix. Off in the
    # plain core default (a bare fix); the mission (twin.robot.estimator.mission_localizer),
    # `twin localize` and the integrity tests switch it on.
    raim: bool = False
    raim_config: RaimConfig = field(default_factory=RaimConfig)
    # Assumption: two faulty reflectors at one station (a moved one and a decoy) at most;
    # beyond that the fix is not trusted (status degraded).
    max_exclusions: int = 2
    decoy_radius_m: float = DECOY_RADIUS_M
    # Assumption: a forklift knocks a reflector 0.3-1 m (issue 16); an unassociated detection
    # this close (1 m and a margin) to a mapped reflector not in the fix names it as moved.
    moved_search_m: float = 1.5


def assess(n_reflectors: int, cov: NDArray[np.float64], gdop: float, mean_nis: float,
           residual_m: float, cfg: IntegrityConfig, protection_level_m: float = math.nan,
           extra: tuple[str, ...] = ()) -> tuple[Status, tuple[str, ...]]:
    """Status and the reasons for anything short of "ok". ``protection_level_m`` (NaN: not
    computed) above ``cfg.print_tolerance_m`` and any ``extra`` reason (an unresolved fault,
    singular geometry) make the status "degraded"."""
    if n_reflectors == 0:
        return "lost", ("no reflector matched",)
    reasons: list[str] = list(extra)
    if not math.isnan(protection_level_m) and not protection_level_m <= cfg.print_tolerance_m:
        # the localizer's own ceiling for "ok", whatever the site: a station's print gate
        # (DIN 18202, twin.robot.policy) is the tighter one
        reasons.append(f"protection level {protection_level_m * 1e3:.1f} mm above the "
                       f"localizer's ok limit {cfg.print_tolerance_m * 1e3:.1f} mm")
    if n_reflectors < cfg.min_reflectors:
        reasons.append(f"only {n_reflectors} reflectors")
    if not math.isfinite(float(cov.sum())):
        reasons.append("covariance not finite")
    else:
        if math.sqrt(max(eigvalsh_sym2(cov)[1], 0.0)) > cfg.max_pos_sigma_m:
            reasons.append("position covariance above threshold")
        if math.sqrt(max(float(cov[2, 2]), 0.0)) > cfg.max_yaw_sigma_rad:
            reasons.append("heading covariance above threshold")
    if not gdop <= cfg.max_gdop:
        reasons.append(f"GDOP {gdop:.1f} above {cfg.max_gdop}")
    if not mean_nis <= cfg.max_mean_nis:
        reasons.append(f"mean NIS {mean_nis:.1f} above {cfg.max_mean_nis}")
    if not residual_m <= cfg.max_residual_m:
        reasons.append(f"mean residual {residual_m:.3f} m above {cfg.max_residual_m}")
    return ("degraded" if reasons else "ok"), tuple(reasons)
