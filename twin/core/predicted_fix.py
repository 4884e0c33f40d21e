"""The fix a station WILL get, predicted from geometry: observations, noise, protection level.

A planner (``twin plan-layout``) must know, before anything stands on site, whether a station
will print: whether its protection level (twin/core/raim.py, the localizer's integrity step)
will be within the station's print tolerance. This module predicts that fix with the
localizer's own pieces, not a second model:

* the detection noise: :func:`detection_cov_table` runs the detector
  (:func:`twin.core.detection.detect_batch`) on noise-free synthetic scans of one reflector at
  a grid of ranges, with the scanner's beam count (fewer beams: fewer hits per reflector, a
  larger range and bearing covariance) and the flagged width of the echo model (beyond the
  range where fewer than ``min_hits`` beams are flagged the detector keeps nothing: the
  visible range shrinks with the beam count); the covariance is what the detector reports
  for such a cluster, i.e. what the localizer weights the real detection with;
* the observations: the reflectors visible from each scanner at the true pose, measured
  exactly (``z = predict(T)``), ``repeat_count`` scans per scanner (the repeated measurement),
  each with the detector's covariance at its range;
* the protection level: :func:`twin.core.fde.separation` on a
  :class:`twin.core.localizer.Localizer` built on the planned map (its predicted joint
  covariance from the planned survey) with the mission's localizer configuration, so the
  fault modes, priors, the joint map covariance and the considered biases are the mission's.

Not predicted (assumption, conservative): the EKF prior the mission passes to the station's
measurement (it only adds information), and decoys (a fault mode is in the bound, not its
occurrence). The fix is solved from the true pose, so the separations are zero and only the
protection level (a function of geometry and covariances) is meaningful.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.detection import DetectionConfig, detect_batch
from twin.core.fde import separation
from twin.core.localizer import Localizer
from twin.core.raim import RaimResult
from twin.core.scan import Scan
from twin.core.trilateration import Observations, predict

FloatArray = NDArray[np.float64]
RANGE_STEP_M = 0.05  # assumption: the detector's covariance changes little within 5 cm of range
PHASES = (0.0, 0.25, 0.5, 0.75)  # reflector bearing in beam spacings (chance: four samples)


@dataclass(frozen=True)
class DetectionCovTable:
    """The detector's (range, bearing) covariance of one reflector by range (a grid)."""

    ranges_m: FloatArray  # (g,) grid
    cov_rb: FloatArray  # (g, 2, 2); NaN where the detector keeps nothing (not detectable)

    def at(self, range_m: FloatArray) -> FloatArray:
        """(n, 2, 2) covariance at the grid range nearest each of ``range_m`` (NaN outside)."""
        r = np.asarray(range_m, float)
        i = np.clip(np.rint((r - self.ranges_m[0]) / RANGE_STEP_M).astype(np.intp), 0,
                    len(self.ranges_m) - 1)
        out = self.cov_rb[i].copy()
        out[(r < self.ranges_m[0]) | (r > self.ranges_m[-1])] = np.nan
        return out

    def detectable(self, range_m: FloatArray) -> NDArray[np.bool_]:
        return np.asarray(np.isfinite(self.at(range_m)[:, 0, 0]))


def synthetic_scan(range_m: float, n_beams: int, radius_m: float, half_flag_m: float,
                   phase: float = 0.0) -> Scan:
    """A noise-free scan of one cylinder of ``radius_m`` centred at range ``range_m`` and
    bearing ``phase`` beam spacings: exact ray-circle hits, flagged where the lateral offset
    is within ``half_flag_m``."""
    a0 = np.arange(n_beams) * (2.0 * math.pi / n_beams)
    a: FloatArray = np.where(a0 > math.pi, a0 - 2.0 * math.pi, a0).astype(np.float64)
    rel = a - phase * 2.0 * math.pi / n_beams  # beam angle relative to the centre
    y = range_m * np.sin(rel)
    hit = (np.abs(y) < radius_m) & (np.cos(rel) > 0)
    rr = np.full(n_beams, np.nan)
    rr[hit] = range_m * np.cos(rel[hit]) - np.sqrt(radius_m**2 - y[hit] ** 2)
    flag = hit & (np.abs(y) <= half_flag_m)
    inten = np.asarray(np.where(flag, 3000.0, np.where(hit, 100.0, np.nan)), float)
    return Scan("predicted", 0.0, a, rr, inten, flag, np.zeros(n_beams, bool),
                np.full(3, np.nan))


def detection_cov_table(cfg: DetectionConfig, n_beams: int, half_flag_m: FloatArray,
                        ranges_m: FloatArray) -> DetectionCovTable:
    """The detector's covariance on a range grid ``ranges_m`` (step :data:`RANGE_STEP_M`),
    ``half_flag_m`` the flagged half-width of the reflector at each grid range.

    Where the beams fall on the reflector is chance (its bearing modulo the beam spacing):
    the covariance is the largest (by trace) over :data:`PHASES` of the phases at which the
    detector keeps the reflector; NaN when it keeps it at none."""
    R = 0.5 * cfg.diameter_m
    r_all = np.asarray(ranges_m, float)
    cov = np.full((len(r_all), 2, 2), np.nan)
    todo = [(i, float(r), float(h)) for i, (r, h) in enumerate(zip(r_all, half_flag_m,
                                                                   strict=True))
            if h > 0 and r > R and cfg.min_range_m <= r <= cfg.max_range_m]
    for ph in PHASES:
        scans = [synthetic_scan(r, n_beams, R, h, ph) for _, r, h in todo]
        if not scans:
            break
        b = detect_batch(scans, cfg)
        for j, c in zip(b.scan_index.tolist(), b.cov_rb, strict=True):
            i = todo[j][0]
            if not np.isfinite(cov[i, 0, 0]) or np.trace(c) > np.trace(cov[i]):
                cov[i] = c
    return DetectionCovTable(r_all, cov)


def predicted_observations(loc: Localizer, T_map_base: FloatArray, scanners: tuple[str, ...],
                           visible: NDArray[np.bool_], table: DetectionCovTable,
                           repeat_count: int) -> Observations:
    """Exact observations of the map rows visible to each scanner (``visible`` (S, m)),
    ``repeat_count`` scans each, the detector's covariance at each range; rows the detector
    would not keep (beyond its range) are left out."""
    Tbs, idx, names = [], [], []
    for s, name in enumerate(scanners):
        rows = np.flatnonzero(visible[s])
        for _ in range(repeat_count):
            Tbs += [loc.extrinsics[name]] * len(rows)
            idx += rows.tolist()
            names += [name] * len(rows)
    Tb = np.array(Tbs, float).reshape(-1, 3)
    li = np.array(idx, dtype=np.intp)
    xy = loc.landmarks.xy_m[li]
    z = predict(np.asarray(T_map_base, float), Tb, xy) if len(li) else np.zeros((0, 2))
    cov = table.at(z[:, 0]) if len(li) else np.zeros((0, 2, 2))
    keep = np.isfinite(cov[:, 0, 0])
    return Observations(Tb, xy, z, cov, li, tuple(names)).subset(keep)


def predicted_protection_level(loc: Localizer, T_map_base: FloatArray, obs: Observations
                               ) -> RaimResult:
    """The localizer's protection level (:func:`twin.core.fde.separation`, no prior) of the
    exact observations ``obs`` at the true pose; infinite with fewer than the localizer's
    minimum of reflectors."""
    n = len(set(obs.landmark_index.tolist()))
    if n < loc.config.integrity.min_reflectors:
        return RaimResult(math.inf, ())
    res = loc._refine(obs, np.asarray(T_map_base, float), None)
    return separation(loc, obs, res, None)
