"""The robot's belief of its pose: EKF on odometry/gyro plus reflector updates from scans.

Frames: the map frame is the frame of the reflector map (``LandmarkMap``); the EKF state is
``T_map_base``. Odometry enters as base-frame velocities (``ekf.predict_step``). Each scan
while driving is reduced to base-frame reflector detections (``Localizer.detections``),
associated to the map by gated Mahalanobis nearest neighbour around the EKF prior
(``associate_tracking``) and fused as range/bearing observations (``ekf.update_reflectors``);
the map's own covariance (optimized map) or ``map_sigma_m`` (a map without covariance) is
folded into each observation. If
tracking fails for ``relocalize_after`` scans in a row the full localizer (global triangle
matching) re-initialises the filter. At a station the paper's repeated measurement is the
localizer solving the latest ``repeat_count`` scans per scanner jointly, with the EKF as
prior. Nothing here reads the ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from twin.core.ekf import (
    EkfConfig,
    EkfState,
    FlatState,
    flat_state,
    from_flat,
    predict_flat,
    reset,
    update_reflectors,
)
from twin.core.geometry import transform_points
from twin.core.integrity import CHI2_GATE_2DOF, IntegrityConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig, PoseEstimate
from twin.core.matching import associate_tracking
from twin.core.scan import Scan, ScannerExtrinsics

FloatArray = NDArray[np.float64]


def mission_localizer() -> LocalizerConfig:
    """The mission's localizer: RAIM on (twin/core/raim.py), so a station prints only when its
    protection level is within ``IntegrityConfig.print_tolerance_m`` (issue 16)."""
    return LocalizerConfig(integrity=IntegrityConfig(raim=True))


@dataclass(frozen=True)
class EstimatorConfig:
    """The robot's estimator. ``localizer`` is the base configuration; its world- and map-
    dependent parts are filled in by :func:`twin.world.localization.localizer_config`. Its
    ``integrity`` limits decide a station's ``ok`` (and so the mission's skip limits),
    including the protection level against the print tolerance (RAIM on)."""

    ekf: EkfConfig = field(default_factory=EkfConfig)
    localizer: LocalizerConfig = field(default_factory=mission_localizer)
    map_sigma_m: float = 0.02  # assumption: initial-map error 1 sigma (paper Table 2: ~1-3 cm)
    gate_chi2: float = CHI2_GATE_2DOF
    relocalize_after: int = 25  # scans in a row without an accepted update
    min_update_reflectors: int = 2


def distinct_points(points: FloatArray, radius_m: float = 0.25) -> FloatArray:
    """The distinct positions among base-frame detection centres (one reflector seen by both
    scanners, or in several scans, is one position): the first of each."""
    reps: list[FloatArray] = []
    for p in points:
        if all(float(np.linalg.norm(p - r)) > radius_m for r in reps):
            reps.append(p)
    return np.array(reps, float).reshape(-1, 2)


def distinct_count(points: FloatArray, radius_m: float = 0.25) -> int:
    """Number of :func:`distinct_points`."""
    return len(distinct_points(points, radius_m))


def position_sigma_m(cov: FloatArray) -> float:
    """Largest 1-sigma axis of the position covariance (inf when not finite)."""
    if not np.all(np.isfinite(cov)):
        return float("inf")
    return math.sqrt(max(float(np.linalg.eigvalsh(cov[:2, :2]).max()), 0.0))


class Estimator:
    def __init__(self, landmarks: LandmarkMap, extrinsics: Sequence[ScannerExtrinsics],
                 config: EstimatorConfig) -> None:
        self.landmarks = landmarks
        self.config = config
        self.extr = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
        if landmarks.cov_xy is not None:
            self.map_cov = landmarks.cov_xy
        else:  # a map without covariance (the initial map): an assumed isotropic error
            self.map_cov = np.broadcast_to(np.eye(2) * config.map_sigma_m**2,
                                           (len(landmarks), 2, 2)).copy()
            landmarks = replace(landmarks, cov_xy=self.map_cov)
        self.localizer = Localizer(landmarks, extrinsics, config.localizer)
        self.single = Localizer(landmarks, extrinsics, replace(config.localizer, repeat_count=1))
        self._state: EkfState | None = EkfState(np.zeros(3), np.eye(3))
        self._flat: FlatState | None = None  # the state predicted since it was last read
        self.misses = 0
        self.n_updates = 0
        self.n_relocalized = 0

    @property
    def state(self) -> EkfState:
        """The EKF state. Predictions run on floats (``ekf.predict_flat``, 50 Hz); the arrays
        are built when the state is read (scans, the controller, the recorded trajectory)."""
        if self._state is None:
            assert self._flat is not None
            self._state = from_flat(self._flat)
        return self._state

    @state.setter
    def state(self, state: EkfState) -> None:
        self._state, self._flat = state, None

    @property
    def pose(self) -> FloatArray:
        return self.state.T_map_base

    def reset_to(self, est: PoseEstimate, t_s: float) -> None:
        self.state = reset(est.pose, est.cov, t_s)
        self.misses = 0

    def predict(self, v_xy_base: Sequence[float], wz_rad_s: float, dt_s: float) -> None:
        f = self._flat if self._flat is not None else flat_state(self.state)
        self._flat = predict_flat(f, float(v_xy_base[0]), float(v_xy_base[1]), wz_rad_s, dt_s,
                                  self.config.ekf)
        self._state = None

    def update(self, scans: Sequence[Scan], twist_base: Sequence[float] | None = None) -> int:
        """Fuse one set of scans (one per scanner); returns the accepted observations.
        ``twist_base``: the odometry (vx, vy, wz) while the scans were taken, which de-skews
        scans that carry per-beam times (``twin.core.deskew``; a no-op for ideal scans)."""
        d, _ = self.single.detections(scans, twist_base)
        n_acc = 0
        if len(d.batch) >= self.config.min_update_reflectors:
            pairs = associate_tracking(d.points_base, d.cov_base, self.state.T_map_base,
                                       self.state.cov, self.landmarks.xy_m,
                                       self.config.gate_chi2, self.map_cov, d.scan_id)
            if len(pairs) >= self.config.min_update_reflectors:
                obs = self.single.pair_observations(d, pairs)
                obs = replace(obs, cov_rb=obs.cov_rb + self._map_cov_rb(obs.T_base_scanner,
                                                                         obs.landmark_index))
                self.state, acc, _ = update_reflectors(self.state, obs, self.config.ekf)
                n_acc = int(acc.sum())
        if n_acc:
            self.misses = 0
            self.n_updates += 1
        else:
            self.misses += 1
            if self.misses >= self.config.relocalize_after:
                est = self.single.localize(scans)
                if est.status == "ok":
                    self.reset_to(est, self.state.t_s)
                    self.n_relocalized += 1
                self.misses = 0
        return n_acc

    def _map_cov_rb(self, Tbs: FloatArray, mi: NDArray[np.intp]) -> FloatArray:
        """Map position covariance mapped into each observation's (range, bearing)."""
        T = self.state.T_map_base
        p_s = transform_points(T, Tbs[:, :2])  # scanner positions in the map frame
        d = self.landmarks.xy_m[mi] - p_s
        r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)
        J = np.empty((len(mi), 2, 2))  # d(range, bearing) / d(landmark xy)
        J[:, 0, 0], J[:, 0, 1] = d[:, 0] / r, d[:, 1] / r
        J[:, 1, 0], J[:, 1, 1] = -J[:, 0, 1] / r, J[:, 0, 0] / r
        return np.asarray(J @ self.map_cov[mi] @ J.transpose(0, 2, 1))

    def visible(self, scans: Sequence[Scan], est: PoseEstimate) -> tuple[int, int]:
        """(map reflectors seen, distinct detections matching none) in ``scans`` at ``est``:
        gated nearest neighbour around the estimate, as the tracking update associates."""
        n_seen, rest = self.unexplained(scans, est)
        return n_seen, len(rest)

    def unexplained(self, scans: Sequence[Scan], est: PoseEstimate
                    ) -> tuple[int, FloatArray]:
        """(map reflectors seen, the distinct base-frame positions of the detections that
        match none) in ``scans`` at ``est``."""
        d, _ = self.single.detections(scans)
        if not len(d.batch):
            return 0, np.zeros((0, 2))
        pairs: list[tuple[int, int]] = []
        if np.all(np.isfinite(est.pose)) and np.all(np.isfinite(est.cov)):
            pairs = associate_tracking(d.points_base, d.cov_base, est.pose, est.cov,
                                       self.landmarks.xy_m, self.config.gate_chi2, self.map_cov,
                                       d.scan_id)
        matched = {i for i, _ in pairs}
        rest = np.array([p for i, p in enumerate(d.points_base) if i not in matched])
        return len({m for _, m in pairs}), distinct_points(rest.reshape(-1, 2))

    def measure(self, scans: Sequence[Scan], use_prior: bool = True) -> PoseEstimate:
        """The paper's repeated measurement: latest ``repeat_count`` scans per scanner."""
        prior = (self.state.T_map_base, self.state.cov) if use_prior else None
        return self.localizer.localize(scans, prior=prior)
