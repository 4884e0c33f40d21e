"""The robot's belief of its pose: EKF on odometry/gyro plus reflector updates from scans.

Frames: the map frame is the frame of the reflector map (``LandmarkMap``); the EKF state is
``T_map_base``. Odometry enters as base-frame velocities (``ekf.predict_step``). Each scan
while driving is reduced to base-frame reflector detections (``Localizer.detections``),
associated to the map by gated Mahalanobis nearest neighbour around the EKF prior
and fused as range/bearing observations by the core's tracker (``twin.core.tracker``);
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
)
from twin.core.integrity import CHI2_GATE_2DOF, NO_FIX, IntegrityConfig
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import Localizer, LocalizerConfig, PoseEstimate
from twin.core.map_store import MapStore
from twin.core.scan import Scan, ScannerExtrinsics
from twin.core.slam.refiner import MapRefiner
from twin.core.tracker import associate, tracking_update

FloatArray = NDArray[np.float64]
#: Scans per scanner in the repeated measurement while standing (paper Sec. 3.2.2).
REPEAT_COUNT = 5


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


def bounded(est: PoseEstimate) -> bool:
    """Whether ``est`` is a fix the integrity checks bound: measured, and its protection level
    not infinite (NaN: RAIM off, nothing computed, the fix taken as it is)."""
    return est.status not in NO_FIX and est.protection_level_m != math.inf


def robot_map(landmarks: LandmarkMap, config: EstimatorConfig) -> MapStore:
    """The owner of the robot's map: ``landmarks``, a map without covariance (the initial
    map) with the assumed isotropic error ``config.map_sigma_m``."""
    return MapStore(landmarks, assumed_sigma_m=config.map_sigma_m)


class Estimator:
    """The robot's filter. ``landmarks``: the map's owner (:class:`MapStore`, read on every
    use, shared with the localizers and the monitor) or a map (given its own
    :func:`robot_map`)."""

    def __init__(self, landmarks: LandmarkMap | MapStore,
                 extrinsics: Sequence[ScannerExtrinsics], config: EstimatorConfig) -> None:
        self.store = landmarks if isinstance(landmarks, MapStore) else robot_map(landmarks,
                                                                                 config)
        if self.store.landmarks.cov_xy is None:
            raise ValueError("Estimator: a map store whose maps have a covariance "
                             "(MapStore(..., assumed_sigma_m=...), see robot_map)")
        self.config = config
        self.extr = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
        self.localizer = Localizer(self.store, extrinsics, config.localizer)
        self.single = Localizer(self.store, extrinsics,
                                replace(config.localizer, repeat_count=1))
        self._state: EkfState | None = EkfState(np.zeros(3), np.eye(3))
        self._flat: FlatState | None = None  # the state predicted since it was last read
        self.misses = 0
        self.n_updates = 0
        self.n_relocalized = 0
        #: the fix of the latest relocalization (a fix like a station's: the campaign counts it)
        self.last_relocalization: PoseEstimate | None = None
        #: online map refinement (issue 28): fed here, its map adopted by :meth:`arrived`
        self.refiner: MapRefiner | None = None
        self.tag = ""  # the station being served, drive included (a learned one's first_seen)

    @property
    def landmarks(self) -> LandmarkMap:
        return self.store.landmarks

    @property
    def map_cov(self) -> FloatArray:
        """(k, 2, 2) the map's per-reflector covariance (the assumed one for a map without)."""
        cov = self.store.landmarks.cov_xy
        assert cov is not None  # the store gives every map a covariance (robot_map)
        return cov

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
        if self.refiner is not None and not self.refiner.started and bounded(est):
            # the first bounded fix starts the smoother: one whose faults no mode covers (an
            # infinite protection level) would have it learn the map from a wrong pose
            self.refiner.start(est.pose, est.cov, t_s)

    def arrived(self) -> None:
        """At the station ``tag`` (the robot has arrived, its own scans are still to come):
        the refined map, when refining, replaces the map in its owner (every localizer and the
        monitor read it from there; same frame: the gauge is fixed)."""
        if self.refiner is not None and self.refiner.started:
            self.store.replace(self.refiner.snapshot(self.tag))

    def predict(self, v_xy_base: Sequence[float], wz_rad_s: float, dt_s: float) -> None:
        f = self._flat if self._flat is not None else flat_state(self.state)
        self._flat = predict_flat(f, float(v_xy_base[0]), float(v_xy_base[1]), wz_rad_s, dt_s,
                                  self.config.ekf)
        self._state = None
        if self.refiner is not None:
            self.refiner.predict(float(v_xy_base[0]), float(v_xy_base[1]), wz_rad_s, dt_s)

    def update(self, scans: Sequence[Scan], twist_base: Sequence[float] | None = None) -> int:
        """Fuse one set of scans (one per scanner); returns the accepted observations.
        ``twist_base``: the odometry (vx, vy, wz) while the scans were taken, which de-skews
        scans that carry per-beam times (``twin.core.deskew``; a no-op for ideal scans)."""
        d, _ = self.single.detections(scans, twist_base)
        n_acc = 0
        if len(d.batch) >= self.config.min_update_reflectors:
            pairs = associate(d, self.state.T_map_base, self.state.cov, self.landmarks.xy_m,
                              self.config.gate_chi2, self.map_cov)
            if len(pairs) >= self.config.min_update_reflectors:
                obs = self.single.pair_observations(d, pairs)
                self.state, acc, _ = tracking_update(self.state, obs, self.map_cov,
                                                     self.config.ekf)
                n_acc = int(acc.sum())
                if self.refiner is not None:
                    ids: list[str | None] = [None] * len(d.batch)
                    for (di, mi), ok in zip(pairs, acc.tolist(), strict=True):
                        ids[di] = self.landmarks.ids[mi] if ok else None
                    self.refiner.observe(d.T_base_scanner, d.z, d.batch.cov_rb, tuple(ids),
                                         self.tag)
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
                    self.last_relocalization = est
                    if self.refiner is not None:
                        self.refiner.jump(est.pose)
                self.misses = 0
        return n_acc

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
            pairs = associate(d, est.pose, est.cov, self.landmarks.xy_m, self.config.gate_chi2,
                              self.map_cov)
        matched = {i for i, _ in pairs}
        rest = np.array([p for i, p in enumerate(d.points_base) if i not in matched])
        return len({m for _, m in pairs}), distinct_points(rest.reshape(-1, 2))

    def measure(self, scans: Sequence[Scan], use_prior: bool = True) -> PoseEstimate:
        """The paper's repeated measurement: latest ``repeat_count`` scans per scanner."""
        prior = (self.state.T_map_base, self.state.cov) if use_prior else None
        return self.localizer.localize(scans, prior=prior)
