"""Online map refinement beside the robot's filter (issue 28, item 3): the SLAM back end fed
from what the estimator already has, the refined map handed out when the mission asks.

The robot's EKF stays the pose estimator (it is what the controller and the station fixes
use); the refiner runs :class:`twin.core.slam.SlamBackend` on the same inputs:

- odometry between scan instants: the wheel/gyro increments the EKF predicts with, integrated
  from the identity with the EKF's own motion and noise model (:func:`twin.core.ekf.predict_flat`
  started at the identity pose with zero covariance gives exactly the relative pose since the
  last scan instant in that instant's base frame, and its covariance);
- reflector detections as range/bearing in their scanner's frame with the detector's own
  covariance (not the map's: the map is what is being estimated), labelled with the map id the
  estimator's tracking association gave them, or ``None``;
- the survey's distances (the map file's own measurements) and its gauge: l1/l2 stay the map
  frame, so the design frame of the walls never moves (see :mod:`twin.core.slam`).

Scans taken at rest are thinned to one per ``rest_period_s``: while the robot stands still
every scan sees the same geometry, and a systematic error of that view (a range bias, an
incidence effect) is the same in all of them; counting each as independent would make the
map's covariance claim what one viewpoint cannot give. Driving scans are all used.

The refined map (:meth:`MapRefiner.landmark_map`) is in the input map's row order with the
learned reflectors appended, with its joint covariance (zero rows for the gauge, as the
optimized map's). The mission adopts it when a station begins, before the station's own
measurement scans, so a station fix never reuses its own scans through the map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from twin.core.bias import BiasModel
from twin.core.ekf import EkfConfig, FlatState, predict_flat
from twin.core.landmarks import LandmarkMap
from twin.core.slam.backend import LearnedReflector, SlamBackend, SlamConfig, SlamStep
from twin.core.slam.factors import between
from twin.core.survey import Survey

FloatArray = NDArray[np.float64]

_ZERO: FlatState = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Refinement:
    """What a refining run ends with: the map (input rows, learned ones appended, joint
    covariance), the learned reflectors, the map at each adoption ``(t_s, tag, ids, xy_m)``,
    the time of the end and the number of smoother updates."""

    landmarks: LandmarkMap
    learned: tuple[LearnedReflector, ...]
    history: tuple[tuple[float, str, tuple[str, ...], FloatArray], ...]
    t_end_s: float
    n_updates: int


@dataclass(frozen=True)
class RefineConfig:
    slam: SlamConfig = field(default_factory=SlamConfig)
    #: At rest, one scan instant per this many seconds (see the module docstring). 1 s: the
    #: R2000's range noise is white from scan to scan, its biases are not; a second standing
    #: still is where the paper's repeated measurement (10 scans) ends too.
    rest_period_s: float = 1.0
    #: Below these speeds the robot is at rest (odometry noise floor of EkfConfig: 2 mm/s).
    rest_speed_m_s: float = 0.005
    rest_rate_rad_s: float = 0.005
    #: A relocalization jump: the odometry across it is unknown (1 m, 1 rad sigma).
    jump_sigma: tuple[float, float, float] = (1.0, 1.0, 1.0)
    #: Fewer labelled detections than this in a scan instant: no update (the pose would rest
    #: on odometry alone and the step would only cost time).
    min_labelled: int = 2
    #: The robot's systematic errors the localizer considers (its bias model). The smoother
    #: models none of them, so the map it refines inherits them while its covariance averages
    #: down with every scan: they are added to the refined map's covariance at their full
    #: considered size, the scanner offsets and mounts as one common shift of every reflector
    #: (one robot sees them all through the same mounts), the scale and yaw terms per
    #: reflector at ``typical_range_m``. The integrity campaign (scripts/integrity_campaign.py
    #: --refine-map) found fixes with errors above their protection level without it.
    bias: BiasModel = field(default_factory=BiasModel)
    typical_range_m: float = 10.0  # the paper site's reflectors are 2-15 m from the stations


class MapRefiner:
    """Incremental refinement of a surveyed map from the robot's own scans."""

    def __init__(self, survey: Survey, landmarks: LandmarkMap, ekf: EkfConfig,
                 config: RefineConfig | None = None) -> None:
        self.cfg = config or RefineConfig()
        self.survey = survey
        self.input_map = landmarks
        self.ekf = ekf
        self.backend: SlamBackend | None = None
        self._odo: FlatState = _ZERO
        self._moving = False
        self._t_last = -math.inf
        self._t = 0.0
        self.n_updates = 0
        missing = sorted(set(survey.ids) - set(landmarks.ids))
        if missing:
            raise ValueError(f"the map has no row for surveyed reflector(s) {missing}")
        if landmarks.cov_xy is None:
            raise ValueError("a map to refine needs its covariance (the filter's)")
        #: (t_s, station, ids, xy_m) each time the mission adopted the refined map
        self.history: list[tuple[float, str, tuple[str, ...], FloatArray]] = []

    @property
    def started(self) -> bool:
        return self.backend is not None

    def start(self, T_map_base: FloatArray, cov: FloatArray, t_s: float) -> None:
        """The first fix: the smoother's first pose (its covariance is the fix's)."""
        xy = np.array([self.input_map.xy_m[self.input_map.index(n)] for n in self.survey.ids])
        self.backend = SlamBackend(self.survey, xy, np.asarray(T_map_base, float),
                                   np.asarray(cov, float), self.cfg.slam)
        assert self.input_map.cov_xy is not None
        for i, n in enumerate(self.input_map.ids):  # reflectors learned on an earlier run:
            if n not in self.survey.ids:  # no survey distance, their covariance the prior
                self.backend.add_reflector(n, self.input_map.xy_m[i], self.input_map.cov_xy[i])
        self._odo, self._t, self._t_last = _ZERO, t_s, -math.inf

    def predict(self, vx: float, vy: float, wz_rad_s: float, dt_s: float) -> None:
        """The odometry increment the EKF predicts with (base-frame velocities)."""
        if self.backend is None:
            return
        self._odo = predict_flat(self._odo, vx, vy, wz_rad_s, dt_s, self.ekf)
        self._t += dt_s
        c = self.cfg
        if math.hypot(vx, vy) > c.rest_speed_m_s or abs(wz_rad_s) > c.rest_rate_rad_s:
            self._moving = True

    def jump(self, T_map_base: FloatArray) -> None:
        """The filter was re-initialised (relocalization): the next odometry is unknown."""
        if self.backend is None:
            return
        last = self.backend.sm.poses[-1].T
        rel = between(last, np.asarray(T_map_base, float))
        s = self.cfg.jump_sigma
        self._odo = (float(rel[0]), float(rel[1]), float(rel[2]), s[0] ** 2, 0.0, 0.0,
                     s[1] ** 2, 0.0, s[2] ** 2, self._odo[9])
        self._moving = True

    def observe(self, T_base_scanner: FloatArray, z: FloatArray, cov_rb: FloatArray,
                ids: tuple[str | None, ...], tag: str = "") -> bool:
        """One scan instant's detections; True when it became a smoother update."""
        if self.backend is None:
            return False
        if sum(i is not None for i in ids) < self.cfg.min_labelled:
            return False
        if not self._moving and self._t - self._t_last < self.cfg.rest_period_s:
            return False
        x, y, yaw, p00, p01, p02, p11, p12, p22, _ = self._odo
        odo_cov = np.array([[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]])
        # a scan instant right after the last one at rest: keep the odometry well posed
        odo_cov = odo_cov + np.diag([1e-10, 1e-10, 1e-12])
        step = SlamStep(np.array([x, y, yaw]), odo_cov, np.asarray(T_base_scanner, float),
                        np.asarray(z, float), np.asarray(cov_rb, float), ids, tag)
        self.backend.update(step)
        self._odo, self._moving, self._t_last = _ZERO, False, self._t
        self.n_updates += 1
        return True

    def snapshot(self, tag: str) -> LandmarkMap:
        """:meth:`landmark_map`, kept in :attr:`history` (the map's evolution)."""
        m = self.landmark_map()
        self.history.append((self._t, tag, m.ids, m.xy_m.copy()))
        return m

    def result(self) -> Refinement | None:
        """The run's :class:`Refinement` (None before the first fix)."""
        if self.backend is None:
            return None
        return Refinement(self.landmark_map(), tuple(self.learned.values()),
                          tuple(self.history), self._t, self.n_updates)

    @property
    def learned(self) -> dict[str, LearnedReflector]:
        return {} if self.backend is None else dict(self.backend.learned)

    def landmark_map(self) -> LandmarkMap:
        """The refined map in the input map's row order, learned reflectors appended; the
        input map itself before the first update."""
        be = self.backend
        if be is None or be.sm.cov is None:
            return self.input_map
        diam = dict(zip(self.input_map.ids, self.input_map.diameter_m.tolist(), strict=True))
        refined = be.landmark_map(diam)
        order = [refined.index(n) for n in self.input_map.ids if n in refined.ids]
        order += [i for i, n in enumerate(refined.ids) if n not in self.input_map.ids]
        rows = np.repeat(2 * np.array(order), 2) + np.tile([0, 1], len(order))
        assert refined.cov_joint is not None
        ids = tuple(refined.ids[i] for i in order)
        joint = refined.cov_joint[np.ix_(rows, rows)] + self._bias_cov(ids)
        cov = np.stack([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(len(ids))])
        return LandmarkMap(ids, refined.xy_m[order], refined.diameter_m[order], cov, joint)

    def _bias_cov(self, ids: tuple[str, ...]) -> FloatArray:
        """(2k, 2k) the robot's considered biases in the map (see ``RefineConfig.bias``);
        zero in the gauge's rows (the map frame)."""
        b, r = self.cfg.bias, self.cfg.typical_range_m
        common = b.mount_xy_sigma_m**2 + b.range_offset_sigma_m**2 + b.common_range_sigma_m**2
        own = (b.range_scale_sigma * r) ** 2 + (b.mount_yaw_sigma_rad * r) ** 2
        free = np.array([n not in self.survey.gauge for n in ids], float)
        m = np.outer(free, free) * common + np.diag(free) * own
        return np.asarray(np.kron(m, np.eye(2)), dtype=np.float64)

