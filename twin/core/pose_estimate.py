"""The localizer's values: its configuration, the pose estimate it returns (with NAV350-like
quality figures and the integrity results) and the detections of one set of scans as arrays
(:mod:`twin.core.localizer` computes them)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.bias import BiasModel
from twin.core.detection import DetectionBatch, DetectionConfig
from twin.core.integrity import CHI2_GATE_2DOF, IntegrityConfig, Status
from twin.core.matching import MatchingConfig

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalizerConfig:
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    integrity: IntegrityConfig = field(default_factory=IntegrityConfig)
    tracking_gate_chi2: float = CHI2_GATE_2DOF
    outlier_nis: float = CHI2_GATE_2DOF  # observations above this are dropped after refinement
    max_tracking_mean_nis: float = 6.0  # worse -> fall back to global matching
    refine_iterations: int = 10
    # GN stops after a step below this (m and rad): on mm residuals over metre ranges GN converges
    # quadratically, the next step would be ~1e-8 (measured 4e-9 m after a 2.5e-5 step)
    refine_tol: float = 1e-4
    use_map_cov: bool = True  # fold LandmarkMap.cov_xy into the measurement covariance
    # ... and the map's joint covariance (LandmarkMap.cov_joint: survey errors correlated
    # between reflectors) into the fix, on by default (issue 27): the map's error is one error
    # shared by every station; with the marginal blocks alone the fix weights it as if it
    # averaged out, its covariance and the protection level are too small on a badly surveyed
    # map and the separation test takes a map-wide bias for a fault of the gauge reflector.
    # Off: the marginal weighting, the cross terms only considered (twin.core.bias).
    use_map_joint_cov: bool = True
    repeat_count: int = 1  # latest scans per scanner solved jointly (paper's repeated measurement)
    global_seed_cov: tuple[float, float, float] = (0.05**2, 0.05**2, float(np.deg2rad(1.0)) ** 2)
    # systematic errors considered in the covariance (twin.core.bias; zero: the plain one)
    bias: BiasModel = field(default_factory=BiasModel)


@dataclass(frozen=True)
class ScannerReport:
    scanner: str
    n_detections: int
    n_used: int


@dataclass(frozen=True)
class PoseEstimate:
    """Pose of the base in the map frame with NAV350-like quality figures."""

    x: float
    y: float
    yaw: float
    cov: FloatArray
    status: Status
    used: tuple[str, ...]
    residual_m: float
    n_detections: int
    scanners: tuple[ScannerReport, ...] = ()
    method: Literal["global", "tracking", "prior", "none"] = "none"
    gdop: float = float("inf")
    mean_nis: float = float("nan")
    reasons: tuple[str, ...] = ()
    # integrity (twin/core/raim.py, twin/core/consistency.py): the horizontal position error
    # the residuals cannot rule out (NaN: not computed), reflectors left out as inconsistent
    # with the others (moved, wrong in the map), reflectors left out for a decoy beside them
    protection_level_m: float = float("nan")
    excluded: tuple[str, ...] = ()
    decoys: tuple[str, ...] = ()
    reflector_nis: tuple[tuple[str, float], ...] = ()  # mean NIS of each used reflector

    @property
    def pose(self) -> FloatArray:
        return np.array([self.x, self.y, self.yaw])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable; NaN/inf become None."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None
        return {"x": num(self.x), "y": num(self.y), "yaw": num(self.yaw),
                "cov": [[num(float(v)) for v in row] for row in np.asarray(self.cov)],
                "status": self.status, "used": list(self.used), "residual_m": num(self.residual_m),
                "protection_level_m": num(self.protection_level_m),
                "excluded": list(self.excluded), "decoys": list(self.decoys)}


@dataclass(frozen=True)
class Detections:
    """Detections of one set of scans in the base frame, as arrays (row i = one detection)."""

    batch: DetectionBatch
    scanner: tuple[str, ...]  # scanner name of each detection
    T_base_scanner: FloatArray  # (n, 3)
    points_base: FloatArray  # (n, 2)
    cov_base: FloatArray  # (n, 2, 2)
    latest: NDArray[np.bool_]  # from the latest scan of its scanner
    scan_id: NDArray[np.intp]  # which scan (association is unique per scan)
    z: FloatArray  # (n, 2) measured (range_m, bearing_rad) of each centre, scanner frame
    spacing_rad: FloatArray | None = None  # (n,) beam spacing of each detection's scan
    # the range-noise scale applied to each scanner's covariances (twin.core.range_noise)
    noise_scale: tuple[tuple[str, float], ...] = ()
