"""Top-level reflector localizer: detection -> association -> refinement -> integrity.

Without a prior it relocalizes globally (triangle matching); with a prior ``(T_map_base, cov)`` it
associates by gated Mahalanobis nearest neighbour and falls back to global matching when fewer than
3 reflectors associate or the residual is bad. Several scans of one scanner (the paper's repeated
measurement while standing, Sec. 3.2.2) are solved jointly: the latest ``repeat_count`` scans of
each scanner enter the same least-squares problem.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.crlb import gdop
from twin.core.detection import Detection, DetectionConfig, detect_reflectors
from twin.core.geometry import rot2, transform_points
from twin.core.integrity import IntegrityConfig, Status, assess
from twin.core.landmarks import LandmarkMap
from twin.core.matching import MatchingConfig, TriangleIndex, associate_tracking, match_global
from twin.core.scan import Scan, ScannerExtrinsics
from twin.core.trilateration import Observations, RefineResult, refine_pose

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalizerConfig:
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    integrity: IntegrityConfig = field(default_factory=IntegrityConfig)
    tracking_gate_chi2: float = 13.8  # chi2(2 dof) 99.9 %
    outlier_nis: float = 13.8  # observations above this are dropped after refinement
    max_tracking_mean_nis: float = 6.0  # worse -> fall back to global matching
    refine_iterations: int = 10
    use_map_cov: bool = True  # fold LandmarkMap.cov_xy into the measurement covariance
    repeat_count: int = 1  # latest scans per scanner solved jointly (paper's repeated measurement)
    global_seed_cov: tuple[float, float, float] = (0.05**2, 0.05**2, float(np.deg2rad(1.0)) ** 2)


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

    @property
    def pose(self) -> FloatArray:
        return np.array([self.x, self.y, self.yaw])

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable; NaN/inf become None."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None
        return {"x": num(self.x), "y": num(self.y), "yaw": num(self.yaw),
                "cov": [[num(float(v)) for v in row] for row in np.asarray(self.cov)],
                "status": self.status, "used": list(self.used), "residual_m": num(self.residual_m)}


@dataclass(frozen=True)
class _Dets:
    items: tuple[Detection, ...]
    T_base_scanner: FloatArray  # (n, 3)
    points_base: FloatArray  # (n, 2)
    cov_base: FloatArray  # (n, 2, 2)
    latest: NDArray[np.bool_]  # from the latest scan of its scanner
    scan_id: NDArray[np.intp]  # which scan (association is unique per scan)


class Localizer:
    def __init__(self, landmarks: LandmarkMap, extrinsics: Sequence[ScannerExtrinsics],
                 config: LocalizerConfig):
        self.landmarks = landmarks
        self.extrinsics = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
        self.config = config
        self.index = TriangleIndex(landmarks.xy_m, config.matching)  # built once per map

    def _detect(self, scans: Sequence[Scan]) -> tuple[_Dets, dict[str, int]]:
        items, T, pts, covs, latest, scan_id = [], [], [], [], [], []
        counts: dict[str, int] = {}
        by_scanner: dict[str, list[Scan]] = {}
        sid = 0
        for s in scans:
            if s.scanner not in self.extrinsics:
                raise KeyError(f"no extrinsics for scanner {s.scanner!r}")
            by_scanner.setdefault(s.scanner, []).append(s)
        for name, group in sorted(by_scanner.items()):
            group = sorted(group, key=lambda s: s.t_s)[-self.config.repeat_count:]
            Tbs = self.extrinsics[name]
            for k, scan in enumerate(group):
                sid += 1
                for d in detect_reflectors(scan, self.config.detection):
                    c, s_ = np.cos(d.bearing_rad), np.sin(d.bearing_rad)
                    G = np.array([[c, -d.range_m * s_], [s_, d.range_m * c]])  # polar -> xy
                    Rb = rot2(float(Tbs[2]))
                    items.append(d)
                    T.append(Tbs)
                    pts.append(transform_points(Tbs, d.centre_scanner_m)[0])
                    covs.append(Rb @ G @ d.cov_rb @ G.T @ Rb.T)
                    latest.append(k == len(group) - 1)
                    scan_id.append(sid)
                    counts[name] = counts.get(name, 0) + 1
            counts.setdefault(name, 0)
        return _Dets(tuple(items), np.array(T, float).reshape(-1, 3),
                     np.array(pts, float).reshape(-1, 2), np.array(covs, float).reshape(-1, 2, 2),
                     np.array(latest, bool), np.array(scan_id, dtype=np.intp)), counts

    def _observations(self, dets: _Dets, pairs: Sequence[tuple[int, int]]) -> Observations:
        di = np.array([p[0] for p in pairs], dtype=np.intp)
        mi = np.array([p[1] for p in pairs], dtype=np.intp)
        z = np.array([[dets.items[i].range_m, dets.items[i].bearing_rad] for i in di])
        z = z.reshape(-1, 2)
        cov = np.array([dets.items[i].cov_rb for i in di]).reshape(-1, 2, 2)
        return Observations(dets.T_base_scanner[di], self.landmarks.xy_m[mi], z, cov, mi,
                            tuple(dets.items[i].scanner for i in di))

    def _solve(self, dets: _Dets, pairs: list[tuple[int, int]], T0: FloatArray,
               prior: tuple[FloatArray, FloatArray] | None) -> tuple[RefineResult, list]:
        cfg = self.config
        map_cov = self.landmarks.cov_xy if cfg.use_map_cov else None
        res = refine_pose(self._observations(dets, pairs), T0, map_cov=map_cov, prior=prior,
                          iterations=cfg.refine_iterations)
        while len(pairs) > 3 and res.nis.max() > cfg.outlier_nis:  # drop the worst, re-solve
            pairs = [p for i, p in enumerate(pairs) if i != int(np.argmax(res.nis))]
            res = refine_pose(self._observations(dets, pairs), res.T_map_base, map_cov=map_cov,
                              prior=prior, iterations=cfg.refine_iterations)
        return res, pairs

    def localize(self, scans: Sequence[Scan],
                 prior: tuple[FloatArray, FloatArray] | None = None) -> PoseEstimate:
        cfg = self.config
        dets, counts = self._detect(scans)
        n_det = len(dets.items)
        method: Literal["global", "tracking", "prior", "none"] = "none"
        result: tuple[RefineResult, list] | None = None
        track_pairs: list[tuple[int, int]] = []
        if prior is not None:
            P0 = (np.asarray(prior[0], float), np.asarray(prior[1], float))
            track_pairs = associate_tracking(dets.points_base, dets.cov_base, P0[0], P0[1],
                                             self.landmarks.xy_m, cfg.tracking_gate_chi2,
                                             self.landmarks.cov_xy if cfg.use_map_cov else None,
                                             dets.scan_id)
            if len({m for _, m in track_pairs}) >= 3:
                r = self._solve(dets, track_pairs, P0[0], None)
                if float(np.mean(r[0].nis)) <= cfg.max_tracking_mean_nis:
                    result, method = r, "tracking"
        ambiguous = False
        if result is None:
            latest = np.flatnonzero(dets.latest)
            match = match_global(dets.points_base[latest], self.index)
            if match.status == "ok":
                seed = (match.T_map_base, np.diag(cfg.global_seed_cov))
                pairs = associate_tracking(dets.points_base, dets.cov_base, seed[0], seed[1],
                                           self.landmarks.xy_m, cfg.tracking_gate_chi2,
                                           groups=dets.scan_id)
                if len({m for _, m in pairs}) < 3:
                    pairs = [(int(latest[d]), m) for d, m in match.pairs]
                result, method = self._solve(dets, pairs, match.T_map_base, None), "global"
            ambiguous = match.status == "ambiguous"
        if result is None and prior is not None and track_pairs:
            P0 = (np.asarray(prior[0], float), np.asarray(prior[1], float))
            result, method = self._solve(dets, track_pairs, P0[0], P0), "prior"
        reports_used: dict[str, int] = {}
        if result is None:
            status: Status = "ambiguous" if ambiguous else "lost"
            pose = np.asarray(prior[0], float) if prior is not None else np.full(3, np.nan)
            cov = np.asarray(prior[1], float) if prior is not None else np.full((3, 3), np.nan)
            return PoseEstimate(float(pose[0]), float(pose[1]), float(pose[2]), cov, status, (),
                                float("nan"), n_det, self._reports(counts, reports_used), "none",
                                reasons=("global matching ambiguous",) if ambiguous else ())
        res, pairs = result
        obs = self._observations(dets, pairs)
        for s in obs.scanner:
            reports_used[s] = reports_used.get(s, 0) + 1
        used = tuple(sorted({self.landmarks.ids[m] for _, m in pairs}))
        pts_map = transform_points(res.T_map_base, dets.points_base[[d for d, _ in pairs]])
        residual = float(np.mean(np.linalg.norm(pts_map - obs.landmark_xy_m, axis=1)))
        g = gdop(res.T_map_base, obs.T_base_scanner, obs.landmark_xy_m)
        mean_nis = float(np.mean(res.nis))
        status, reasons = assess(len(used), res.cov, g, mean_nis, residual, cfg.integrity)
        T = res.T_map_base
        return PoseEstimate(float(T[0]), float(T[1]), float(T[2]), res.cov, status, used, residual,
                            n_det, self._reports(counts, reports_used), method, g, mean_nis,
                            reasons)

    @staticmethod
    def _reports(counts: dict[str, int], used: dict[str, int]) -> tuple[ScannerReport, ...]:
        return tuple(ScannerReport(n, c, used.get(n, 0)) for n, c in sorted(counts.items()))
