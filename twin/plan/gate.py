"""The mission's print gate, predicted for a layout: protection level within the tolerance.

A station prints only when its fix's protection level (twin/core/raim.py) is within its
unit's print tolerance (DIN 18202, twin/world/tolerance.py; twin/mission/policy.py). For a
candidate layout this module predicts, per station at its arrival phase (the phase at which
it prints: the units of the stations before it standing), that protection level with the
localizer's own code (:mod:`twin.core.predicted_fix`):

* the map: the planned survey (:mod:`twin.plan.survey_plan`: which distances, the world's
  survey noise with the site's distance-proportional part) simulated and optimized; its
  joint covariance is the map's (``twin map`` writes the same one);
* the localizer: the mission's configuration (:func:`twin.mission.estimator.
  mission_localizer` through :func:`twin.world.localization.localizer_config`, the
  mission's ``repeat_count``), i.e. the same fault modes, priors, considered biases;
* the scanner: the beam count the mission runs with (``--samples``) in the detector's
  covariance and range (fewer beams: fewer flagged hits, larger covariance, shorter range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer
from twin.core.predicted_fix import (
    RANGE_STEP_M,
    DetectionCovTable,
    detection_cov_table,
    predicted_observations,
    predicted_protection_level,
)
from twin.core.scan import ScannerExtrinsics
from twin.mission.config import MissionConfig
from twin.plan.survey_plan import SurveyPlan, predicted_map
from twin.plan.visibility import flagged_half_width_m
from twin.world import World
from twin.world.localization import localizer_config

FloatArray = NDArray[np.float64]
#: "an error-free map" for the reason of a failed gate: 0.5 mm per axis (assumption: above
#: twin.core.raim.DATUM_VAR_M2, so the reflectors stay fault modes, far below any survey)
NEAR_EXACT_MAP_M = 5e-4


@dataclass(frozen=True)
class StationGate:
    station: str
    phase: int
    n_visible: int  # reflectors the detector keeps (either scanner)
    protection_level_m: float
    tolerance_m: float

    @property
    def ok(self) -> bool:
        return self.protection_level_m <= self.tolerance_m

    def as_dict(self) -> dict[str, object]:
        pl = self.protection_level_m
        return {"station": self.station, "phase": self.phase, "n_visible": self.n_visible,
                "protection_level_m": pl if math.isfinite(pl) else None,
                "print_tolerance_m": self.tolerance_m, "ok": self.ok}


def cov_table(world: World, loc_detection: object) -> DetectionCovTable:
    """The detector's covariance by range for the world's scanner (its beam count)."""
    sc = world.scanner
    grid = np.arange(max(sc.range_min_m, RANGE_STEP_M), sc.range_max_m + 1e-9, RANGE_STEP_M)
    return detection_cov_table(loc_detection, sc.samples,  # type: ignore[arg-type]
                               flagged_half_width_m(world, grid), grid)


class GateModel:
    """Predicts the gate for layouts of one world (the detector's table built once)."""

    def __init__(self, world: World, scanners: tuple[str, ...], T_base_scanner: FloatArray,
                 mission: MissionConfig | None = None) -> None:
        self.world = world
        self.mission = mission or MissionConfig()
        self.scanners = scanners
        self.extrinsics = [ScannerExtrinsics(n, (float(t[0]), float(t[1]), float(t[2])))
                           for n, t in zip(scanners, T_base_scanner, strict=True)]
        base = self.mission.estimator.localizer
        self.table = cov_table(world, localizer_config(world, None, 1, base).detection)

    def localizer(self, ids: list[str], xy: FloatArray, survey: SurveyPlan | None
                  ) -> Localizer:
        """The mission's localizer on the planned map (``survey`` None: an error-free map,
        the scanner's and the geometry's share of the protection level alone)."""
        diam = np.full(len(ids), float(np.median([r.diameter_m for r in self.world.reflectors])))
        if survey is None:  # the gauge exact, the rest to NEAR_EXACT_MAP_M (not datum)
            var = np.array([0.0 if i in self.world.survey.gauge else NEAR_EXACT_MAP_M**2
                            for i in ids])
            cov = var[:, None, None] * np.eye(2)
            lm = LandmarkMap(tuple(ids), np.asarray(xy, float), diam, cov,
                             np.diag(np.repeat(var, 2)))
        else:
            res = predicted_map(self.world, ids, xy, survey)
            lm = LandmarkMap(tuple(ids), np.asarray(xy, float), diam, res.cov_xy,
                             res.cov_joint)
        cfg = localizer_config(self.world, lm, self.mission.repeat_count,
                               self.mission.estimator.localizer)
        return Localizer(lm, self.extrinsics, cfg)

    def evaluate(self, ids: list[str], xy: FloatArray, survey: SurveyPlan | None,
                 poses: list[tuple[str, int, tuple[float, float, float]]],
                 visible: NDArray[np.bool_]) -> list[StationGate]:
        """Per (station, phase, true pose) and its (S, m) visible rows: the predicted gate."""
        loc = self.localizer(ids, xy, survey)
        out = []
        for (sid, phase, T), vis in zip(poses, visible, strict=True):
            T_arr = np.asarray(T, float)
            obs = predicted_observations(loc, T_arr, self.scanners, vis, self.table,
                                         self.mission.repeat_count)
            rr = predicted_protection_level(loc, T_arr, obs)
            tol = self.world.unit_tolerance_m(self.world.station(sid).unit)
            out.append(StationGate(sid, phase, len(set(obs.landmark_index.tolist())),
                                   float(rr.protection_level_m), tol))
        return out
