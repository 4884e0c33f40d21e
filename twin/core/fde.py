"""Fault detection and exclusion of one fix (the localizer's integrity step): decoys out
(two detections of one scan beside a reflector, or a cluster too wide for one cylinder), then
the solution-separation test over the fault modes (twin/core/raim.py) with exclusion, then the
protection level; reflectors associated but left out are named."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from twin.core.bias import consider_cov
from twin.core.consistency import doubled_reflectors, merged_clusters, squared_distances
from twin.core.geometry import transform_points
from twin.core.pose_estimate import Detections
from twin.core.raim import RaimResult, solution_separation
from twin.core.trilateration import Observations, RefineResult

if TYPE_CHECKING:
    from twin.core.localizer import Localizer

FloatArray = NDArray[np.float64]
Pairs = list[tuple[int, int]]


@dataclass(frozen=True)
class Checks:
    protection_level_m: float
    excluded: tuple[str, ...]
    decoys: tuple[str, ...]
    reasons: tuple[str, ...]  # unresolved faults: the status cannot be "ok"
    d2_m2: FloatArray  # (n, k) squared distance of each detection to each reflector at the fix


def fault_checks(loc: Localizer, dets: Detections,
                 result: tuple[RefineResult, Pairs, Observations],
                 prior: tuple[FloatArray, FloatArray] | None, cand: Pairs
                 ) -> tuple[tuple[RefineResult, Pairs, Observations], Checks]:
    """Decoys out, then fault detection and exclusion by solution separation (the most
    suspect fault mode, one or several reflectors, at most ``max_exclusions`` reflectors in
    all), then the protection level. Every
    reflector associated but left out (residual test, separation test) is named, and so
    is one not associated while a detection stands within ``moved_search_m`` of it."""
    cfg = loc.config
    icfg = cfg.integrity
    ids = loc.landmarks.ids
    res, pairs, obs = result
    reasons: list[str] = []
    T_fix = res.T_map_base
    pts_map = transform_points(T_fix, dets.points_base)
    d2 = squared_distances(pts_map, loc.landmarks.xy_m)
    excluded = _rejected(loc, d2, pairs, cand)
    used_rows = set(obs.landmark_index.tolist())
    doubled = [m for m in doubled_reflectors(pts_map, dets.scan_id, loc.landmarks.xy_m,
                                             icfg.decoy_radius_m, d2) if m in used_rows]
    if dets.spacing_rad is not None and pairs:  # a second target merged into the cluster
        wide = merged_clusters(dets.batch.width_rad, dets.batch.range_m, dets.spacing_rad,
                               cfg.detection.diameter_m)
        doubled = sorted(set(doubled) | {m for d, m in pairs if wide[d]})
    decoys: list[str] = []
    unbounded = False  # a fault no mode covers: the protection level is infinite
    if doubled:
        # a doubled datum reflector: the fix was solved with the datum kept at any cost (the
        # outlier test never drops its last observation), so the reflectors the decoy made
        # look inconsistent may be gone; start again from every associated pair
        base = cand if datum_doubled(loc, doubled) else pairs
        kept = [p for p in base if p[1] not in doubled]
        if len({m for _, m in kept}) >= icfg.min_reflectors:
            decoys = [ids[m] for m in doubled]
            res, pairs, obs = loc._solve(dets, kept, res.T_map_base, prior)
            in_fix = {ids[m] for _, m in pairs}
            excluded = [x for x in excluded if x not in in_fix and x not in decoys]
        else:
            # a second target inside the gate of a reflector that stays in the fix: which
            # of the two is the reflector is a fault no mode bounds (issue 27 item 2)
            unbounded = True
            reasons.append("a second target beside reflector(s) "
                           f"{', '.join(ids[m] for m in doubled)} (decoy?) and too few "
                           "other reflectors to leave them out")
    if res.singular:
        reasons.append("singular geometry: the reflectors do not fix the pose")
    if not icfg.raim:
        return (res, pairs, obs), Checks(float("nan"), tuple(excluded), tuple(decoys),
                                          tuple(reasons), _at(loc, res, T_fix, d2, dets))

    # reflectors the residual test left out entirely (all their observations) count as faults
    # excluded: more than the protection level's fault modes cover (``max_exclusions``) means
    # the reflectors kept may be the faulty ones (decoys the matcher took for reflectors, a
    # wrong initial match): no bound then (issue 27 item 2)
    dropped = sorted({m for _, m in cand} - {m for _, m in pairs} - set(doubled))
    if len(dropped) > icfg.max_exclusions:
        unbounded = True
        reasons.append(f"the residual test left out {len(dropped)} reflectors "
                       f"({', '.join(ids[m] for m in dropped)}), more than the "
                       f"{icfg.max_exclusions} faults the protection level covers")
    n_excl = len(dropped)
    while True:
        rr = separation(loc, obs, res, prior)
        if rr.datum_suspect:  # the map frame itself in doubt: never ok, nothing excluded,
            unbounded = True  # and no bound (a datum mode is not in the protection level)
            h = rr.datum_suspect[0]
            reasons.append(f"datum reflector(s) {', '.join(ids[m] for m in h.landmarks)} "
                           f"inconsistent with the map (separation "
                           f"{h.separation_m * 1e3:.1f} mm > {h.threshold_m * 1e3:.1f} mm)")
        worst = rr.worst
        if worst is None:
            break
        bad = set(worst.landmarks)
        n_left = len(set(obs.landmark_index.tolist())) - len(bad)
        names = [ids[m] for m in worst.landmarks]
        if (n_left < icfg.min_reflectors
                or n_excl + len(bad) > icfg.max_exclusions):
            reasons.append(f"reflector(s) {', '.join(names)} inconsistent with the others "
                           f"(separation {worst.separation_m * 1e3:.1f} mm > "
                           f"{worst.threshold_m * 1e3:.1f} mm) and cannot be excluded")
            break
        excluded += names
        n_excl += len(bad)
        pairs = [p for p in pairs if p[1] not in bad]
        res, pairs, obs = loc._solve(dets, pairs, res.T_map_base, prior)
    # excluded reflectors are named in PoseEstimate.excluded; the fix without them may be ok
    pl = math.inf if unbounded else rr.protection_level_m
    return (res, pairs, obs), Checks(pl, tuple(excluded), tuple(decoys),
                                      tuple(reasons), _at(loc, res, T_fix, d2, dets))


def datum_doubled(loc: Localizer, doubled: list[int]) -> bool:
    """Whether a datum reflector (the gauge pair, twin/core/raim.py) has a second target
    inside its decoy radius."""
    return bool(loc._datum.intersection(doubled))

def separation(loc: Localizer, obs: Observations, res: RefineResult,
               prior: tuple[FloatArray, FloatArray] | None) -> RaimResult:
    """The solution-separation test and protection level of the fix ``res`` of ``obs``
    (twin/core/raim.py) with the localizer's refinement, map covariance, considered biases
    and datum: the one protection level of the package (the mission's, and the planner's
    prediction, twin/core/predicted_fix.py)."""
    cfg = loc.config

    def solve(o: Observations, T0: FloatArray) -> RefineResult:
        return loc._refine(o, T0, prior)

    def consider(o: Observations, r: RefineResult) -> FloatArray:
        return consider_cov(o, r.T_map_base, r.cov, loc._map_cov, cfg.bias,
                            loc._map_cov_consider)
    honest = consider if cfg.bias.active or loc._map_cov_consider is not None else None
    return solution_separation(obs, res, solve, cfg.integrity.raim_config, honest, loc._datum)


def _at(loc: Localizer, res: RefineResult, T: FloatArray, d2: FloatArray, dets: Detections
        ) -> FloatArray:
    """``d2`` (detections to reflectors at ``T``) at the final fix ``res``: the same
    unless the fix was solved again without a decoy or an excluded reflector."""
    if res.T_map_base is T:
        return d2
    return squared_distances(transform_points(res.T_map_base, dets.points_base),
                             loc.landmarks.xy_m)

def _rejected(loc: Localizer, d2_m2: FloatArray, pairs: Pairs, cand: Pairs) -> list[str]:
    """Reflectors associated in ``cand`` but left out by the residual test, and mapped
    reflectors not in the fix with an unassociated detection near them (moved?);
    ``d2_m2`` (n, k) squared distances of all detections to the reflectors at the fix."""
    ids = loc.landmarks.ids
    in_fix = {m for _, m in pairs}
    out = {m for _, m in cand} - in_fix
    used_det = {d for d, _ in pairs}
    free = [d for d in range(d2_m2.shape[0]) if d not in used_det]
    r = loc.config.integrity.moved_search_m
    if free and r > 0:
        d2 = d2_m2[free]
        near = d2.argmin(axis=1).tolist()
        gaps = np.sqrt(d2.min(axis=1)).tolist()
        r_min = loc.config.integrity.decoy_radius_m * 0.1
        out.update(m for m, gap in zip(near, gaps, strict=True)
                   if m not in in_fix and r_min < gap <= r)
    return [ids[m] for m in sorted(out)]

