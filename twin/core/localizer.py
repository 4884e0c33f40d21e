"""Top-level reflector localizer: detection -> association -> refinement -> integrity.

Without a prior it relocalizes globally (triangle matching); with a prior ``(T_map_base, cov)`` it
associates by gated Mahalanobis nearest neighbour and falls back to global matching when fewer than
3 reflectors associate or the residual is bad. Several scans of one scanner (the paper's repeated
measurement while standing, Sec. 3.2.2) are solved jointly: the latest ``repeat_count`` scans of
each scanner enter the same least-squares problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.bias import consider_cov
from twin.core.consistency import doubled_reflectors, nis_by_reflector, squared_distances
from twin.core.crlb import gdop, gdop_from_jacobian
from twin.core.deskew import deskew
from twin.core.detection import detect_batch
from twin.core.geometry import transform_points
from twin.core.integrity import Status, assess
from twin.core.landmarks import LandmarkMap
from twin.core.matching import TriangleIndex, associate_tracking, match_global
from twin.core.pose_estimate import Detections, LocalizerConfig, PoseEstimate, ScannerReport
from twin.core.raim import solution_separation
from twin.core.scan import Scan, ScannerExtrinsics
from twin.core.trilateration import Observations, RefineResult, refine_pose

__all__ = ["Detections", "Localizer", "LocalizerConfig", "PoseEstimate", "ScannerReport"]

FloatArray = NDArray[np.float64]
Pairs = list[tuple[int, int]]


@dataclass(frozen=True)
class _Checks:
    protection_level_m: float
    excluded: tuple[str, ...]
    decoys: tuple[str, ...]
    reasons: tuple[str, ...]  # unresolved faults: the status cannot be "ok"
    d2_m2: FloatArray  # (n, k) squared distance of each detection to each reflector at the fix


class Localizer:
    def __init__(self, landmarks: LandmarkMap, extrinsics: Sequence[ScannerExtrinsics],
                 config: LocalizerConfig):
        self.landmarks = landmarks
        self.extrinsics = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
        self.config = config
        self.index = TriangleIndex(landmarks.xy_m, config.matching)  # built once per map
        self._map_cov = landmarks.cov_xy if config.use_map_cov else None
        self._map_joint = (landmarks.cov_joint if self._map_cov is not None
                           and config.use_map_joint_cov else None)
        # the cross terms are always CONSIDERED in the reported covariance (twin.core.bias)
        self._map_cov_consider = landmarks.cov_joint if config.use_map_cov else None
        sl = config.bias.landmark_sigma_m
        if sl > 0:  # per-reflector errors (pole tilt, bumps): extra landmark variance
            base = (self._map_cov if self._map_cov is not None
                    else np.zeros((len(landmarks), 2, 2)))
            self._map_cov = base + sl**2 * np.eye(2)
            if self._map_joint is not None:  # independent per reflector: the diagonal
                self._map_joint = self._map_joint + sl**2 * np.eye(2 * len(landmarks))

    def detections(self, scans: Sequence[Scan], twist_base: Sequence[float] | None = None
                   ) -> tuple[Detections, dict[str, int]]:
        """Reflector detections of the latest ``repeat_count`` scans per scanner, with their
        base-frame centres and covariances; and the number of detections per scanner.
        ``twist_base`` (odometry vx, vy, wz during the scans) de-skews scans that carry
        per-beam times (:func:`twin.core.deskew.deskew`)."""
        by_scanner: dict[str, list[Scan]] = {}
        for s in scans:
            if s.scanner not in self.extrinsics:
                raise KeyError(f"no extrinsics for scanner {s.scanner!r}")
            by_scanner.setdefault(s.scanner, []).append(s)
        chosen: list[Scan] = []
        is_latest: list[bool] = []
        rc = self.config.repeat_count
        for _, group in sorted(by_scanner.items()):
            if len(group) > 1:
                group = sorted(group, key=lambda s: s.t_s)[-rc:]
            chosen += group
            is_latest += [False] * (len(group) - 1) + [True]
        if twist_base is not None:
            # only the beams detect_batch reads (flagged, not the robot's own body)
            chosen = [deskew(s, twist_base, tuple(self.extrinsics[s.scanner]),
                             beams=s.flag > s.self_hit) for s in chosen]
        b = detect_batch(chosen, self.config.detection)
        Tbs_scan = np.array([self.extrinsics[s.scanner] for s in chosen], float).reshape(-1, 3)
        k = b.scan_index
        Tbs = Tbs_scan[k]
        phi = Tbs[:, 2] + b.bearing_rad  # bearing of each centre in the base frame
        cph, sph = np.cos(phi), np.sin(phi)
        n = len(b)
        pts = np.empty((n, 2))
        pts[:, 0] = Tbs[:, 0] + b.range_m * cph
        pts[:, 1] = Tbs[:, 1] + b.range_m * sph
        M = np.empty((n, 2, 2))  # d(point_base)/d(range, bearing)
        M[:, 0, 0], M[:, 0, 1] = cph, -b.range_m * sph
        M[:, 1, 0], M[:, 1, 1] = sph, b.range_m * cph
        cov = M @ b.cov_rb @ M.transpose(0, 2, 1)
        z = np.empty((n, 2))
        z[:, 0], z[:, 1] = b.range_m, b.bearing_rad
        scan_names = [s.scanner for s in chosen]
        names = tuple(scan_names[i] for i in k.tolist())
        counts = {name: names.count(name) for name in by_scanner}
        return Detections(b, names, Tbs, pts, cov, np.array(is_latest, bool)[k], k.astype(np.intp),
                     z), counts

    def pair_observations(self, dets: Detections, pairs: Pairs) -> Observations:
        """Range/bearing observations of (detection row, map row) ``pairs``."""
        dm = np.array(pairs, dtype=np.intp).reshape(-1, 2)  # one conversion, four gathers
        di, mi = dm[:, 0], dm[:, 1]
        return Observations(dets.T_base_scanner[di], self.landmarks.xy_m[mi], dets.z[di],
                            dets.batch.cov_rb[di], mi,
                            tuple(dets.scanner[d] for d, _ in pairs))

    def _refine(self, obs: Observations, T0: FloatArray,
                prior: tuple[FloatArray, FloatArray] | None) -> RefineResult:
        """Gauss-Newton on ``obs`` with the map's covariance (joint when the map has it)."""
        cfg = self.config
        return refine_pose(obs, T0, map_cov=self._map_cov, map_cov_joint=self._map_joint,
                           prior=prior, iterations=cfg.refine_iterations, tol=cfg.refine_tol)

    def _solve(self, dets: Detections, pairs: Pairs, T0: FloatArray,
               prior: tuple[FloatArray, FloatArray] | None
               ) -> tuple[RefineResult, Pairs, Observations]:
        cfg = self.config
        obs = self.pair_observations(dets, pairs)
        res = self._refine(obs, T0, prior)
        while len(pairs) > 3 and res.nis.max() > cfg.outlier_nis:  # drop the worst, re-solve
            pairs = [p for i, p in enumerate(pairs) if i != int(np.argmax(res.nis))]
            obs = self.pair_observations(dets, pairs)
            res = self._refine(obs, res.T_map_base, prior)
        return res, pairs, obs

    def localize(self, scans: Sequence[Scan],
                 prior: tuple[FloatArray, FloatArray] | None = None,
                 twist_base: Sequence[float] | None = None) -> PoseEstimate:
        """Pose of the base from one set of scans (latest ``repeat_count`` per scanner).

        With ``prior = (T_map_base, cov)`` detections are associated by gated Mahalanobis
        nearest neighbour (tracking); without one, or when tracking fails, globally by triangle
        matching (Eqs. 14-18). The pose is then Gauss-Newton over the ranges and bearings of all
        scanners (Eq. 19's model), started from the prior (tracking) or the matcher's rigid fit
        (global); the closed-form Eqs. 20-23 (``trilateration.paper_pose``) are not the start
        (they need three reflectors per scanner; both starts reach the same optimum, tested).
        """
        cfg = self.config
        dets, counts = self.detections(scans, twist_base)
        n_det = len(dets.batch)
        method: Literal["global", "tracking", "prior", "none"] = "none"
        result: tuple[RefineResult, Pairs, Observations] | None = None
        track_pairs: Pairs = []
        cand: Pairs = []  # the associated pairs the fix started from
        P0: tuple[FloatArray, FloatArray] | None = None
        if prior is not None:
            P0 = (np.asarray(prior[0], float), np.asarray(prior[1], float))
            track_pairs = associate_tracking(dets.points_base, dets.cov_base, P0[0], P0[1],
                                             self.landmarks.xy_m, cfg.tracking_gate_chi2,
                                             self._map_cov, dets.scan_id)
            if len({m for _, m in track_pairs}) >= 3:
                r = self._solve(dets, track_pairs, P0[0], None)
                if float(r[0].nis.sum()) <= cfg.max_tracking_mean_nis * len(r[0].nis):
                    result, method, cand = r, "tracking", track_pairs
        ambiguous = False
        if result is None:
            latest = np.flatnonzero(dets.latest)
            match = match_global(dets.points_base[latest], self.index,
                                 quality=dets.batch.n_hits[latest].astype(float))
            if match.status == "ok":
                seed = (match.T_map_base, np.diag(cfg.global_seed_cov))
                pairs = associate_tracking(dets.points_base, dets.cov_base, seed[0], seed[1],
                                           self.landmarks.xy_m, cfg.tracking_gate_chi2,
                                           groups=dets.scan_id)
                if len({m for _, m in pairs}) < 3:
                    pairs = [(int(latest[d]), m) for d, m in match.pairs]
                result, method = self._solve(dets, pairs, match.T_map_base, None), "global"
                cand = pairs
            ambiguous = match.status == "ambiguous"
        if result is None and P0 is not None and track_pairs:
            result, method = self._solve(dets, track_pairs, P0[0], P0), "prior"
            cand = track_pairs
        if result is None:
            status: Status = "ambiguous" if ambiguous else "lost"
            pose = P0[0] if P0 is not None else np.full(3, np.nan)
            cov = P0[1] if P0 is not None else np.full((3, 3), np.nan)
            why: tuple[str, ...] = ("global matching ambiguous",) if ambiguous else ()
            if P0 is not None:
                why += ("no fix: the pose given is the prior, not a measurement",)
            return PoseEstimate(float(pose[0]), float(pose[1]), float(pose[2]), cov, status, (),
                                float("nan"), n_det, self._reports(counts, {}), "none",
                                reasons=why)
        solve_prior = P0 if method == "prior" else None
        result, checks = self._integrity(dets, result, solve_prior, cand)
        res, pairs, obs = result
        reports_used: dict[str, int] = {}
        for s in obs.scanner:
            reports_used[s] = reports_used.get(s, 0) + 1
        ids = self.landmarks.ids
        used = tuple(sorted({ids[m] for m in obs.landmark_index.tolist()}))
        T = res.T_map_base
        d_pair = np.array(pairs, dtype=np.intp).reshape(-1, 2)
        # mean distance of the paired detections to their reflectors
        residual = float(np.sqrt(checks.d2_m2[d_pair[:, 0], d_pair[:, 1]]).sum()) / len(pairs)
        g = gdop_from_jacobian(res.J_pose) if res.J_pose is not None else gdop(
            T, obs.T_base_scanner, obs.landmark_xy_m)
        mean_nis = float(res.nis.sum()) / len(res.nis)
        cov = consider_cov(obs, T, res.cov, self._map_cov, cfg.bias, self._map_cov_consider)
        status, reasons = assess(len(used), cov, g, mean_nis, residual, cfg.integrity,
                                 checks.protection_level_m, checks.reasons)
        nis = tuple(nis_by_reflector(ids, obs.landmark_index, res.nis).items())
        return PoseEstimate(float(T[0]), float(T[1]), float(T[2]), cov, status, used, residual,
                            n_det, self._reports(counts, reports_used), method, g, mean_nis,
                            reasons, checks.protection_level_m, checks.excluded, checks.decoys,
                            nis)

    def _integrity(self, dets: Detections, result: tuple[RefineResult, Pairs, Observations],
                   prior: tuple[FloatArray, FloatArray] | None, cand: Pairs
                   ) -> tuple[tuple[RefineResult, Pairs, Observations], _Checks]:
        """Decoys out, then fault detection and exclusion by solution separation (one
        reflector at a time, at most ``max_exclusions``), then the protection level. Every
        reflector associated but left out (residual test, separation test) is named, and so
        is one not associated while a detection stands within ``moved_search_m`` of it."""
        cfg = self.config
        icfg = cfg.integrity
        ids = self.landmarks.ids
        res, pairs, obs = result
        reasons: list[str] = []
        T_fix = res.T_map_base
        pts_map = transform_points(T_fix, dets.points_base)
        d2 = squared_distances(pts_map, self.landmarks.xy_m)
        excluded = self._rejected(d2, pairs, cand)
        used_rows = set(obs.landmark_index.tolist())
        doubled = [m for m in doubled_reflectors(pts_map, dets.scan_id, self.landmarks.xy_m,
                                                 icfg.decoy_radius_m, d2) if m in used_rows]
        decoys: list[str] = []
        if doubled:
            kept = [p for p in pairs if p[1] not in doubled]
            if len({m for _, m in kept}) >= icfg.min_reflectors:
                decoys = [ids[m] for m in doubled]
                res, pairs, obs = self._solve(dets, kept, res.T_map_base, prior)
            else:
                reasons.append("a second target beside reflector(s) "
                               f"{', '.join(ids[m] for m in doubled)} (decoy?) and too few "
                               "other reflectors to leave them out")
        if res.singular:
            reasons.append("singular geometry: the reflectors do not fix the pose")
        if not icfg.raim:
            return (res, pairs, obs), _Checks(float("nan"), tuple(excluded), tuple(decoys),
                                              tuple(reasons), self._at(res, T_fix, d2, dets))

        def solve(o: Observations, T0: FloatArray) -> RefineResult:
            return self._refine(o, T0, prior)

        n_excl = 0
        while True:
            rr = solution_separation(obs, res, solve, icfg.raim_config)
            worst = rr.worst
            if worst is None:
                break
            n_left = len(set(obs.landmark_index.tolist())) - 1
            name = ids[worst.landmark]
            if n_left < icfg.min_reflectors or n_excl >= icfg.max_exclusions:
                reasons.append(f"reflector {name} inconsistent with the others (separation "
                               f"{worst.separation_m * 1e3:.1f} mm > "
                               f"{worst.threshold_m * 1e3:.1f} mm) and cannot be excluded")
                break
            excluded.append(name)
            n_excl += 1
            pairs = [p for p in pairs if p[1] != worst.landmark]
            res, pairs, obs = self._solve(dets, pairs, res.T_map_base, prior)
        # excluded reflectors are named in PoseEstimate.excluded; the fix without them may be ok
        return (res, pairs, obs), _Checks(rr.protection_level_m, tuple(excluded), tuple(decoys),
                                          tuple(reasons), self._at(res, T_fix, d2, dets))

    def _at(self, res: RefineResult, T: FloatArray, d2: FloatArray, dets: Detections
            ) -> FloatArray:
        """``d2`` (detections to reflectors at ``T``) at the final fix ``res``: the same
        unless the fix was solved again without a decoy or an excluded reflector."""
        if res.T_map_base is T:
            return d2
        return squared_distances(transform_points(res.T_map_base, dets.points_base),
                                 self.landmarks.xy_m)

    def _rejected(self, d2_m2: FloatArray, pairs: Pairs, cand: Pairs) -> list[str]:
        """Reflectors associated in ``cand`` but left out by the residual test, and mapped
        reflectors not in the fix with an unassociated detection near them (moved?);
        ``d2_m2`` (n, k) squared distances of all detections to the reflectors at the fix."""
        ids = self.landmarks.ids
        in_fix = {m for _, m in pairs}
        out = {m for _, m in cand} - in_fix
        used_det = {d for d, _ in pairs}
        free = [d for d in range(d2_m2.shape[0]) if d not in used_det]
        r = self.config.integrity.moved_search_m
        if free and r > 0:
            d2 = d2_m2[free]
            near = d2.argmin(axis=1).tolist()
            gaps = np.sqrt(d2.min(axis=1)).tolist()
            r_min = self.config.integrity.decoy_radius_m * 0.1
            out.update(m for m, gap in zip(near, gaps, strict=True)
                       if m not in in_fix and r_min < gap <= r)
        return [ids[m] for m in sorted(out)]

    def observations(self, scans: Sequence[Scan], T_map_base: FloatArray,
                     cov: FloatArray | None = None) -> Observations:
        """Detections of ``scans`` associated at a known pose (e.g. the truth, for the CRLB):
        gated nearest neighbour around ``T_map_base`` with ``cov`` (default 1 cm, 0.1 deg)."""
        dets, _ = self.detections(scans)
        P = np.diag([1e-4, 1e-4, float(np.deg2rad(0.1)) ** 2]) if cov is None else cov
        pairs = associate_tracking(dets.points_base, dets.cov_base, np.asarray(T_map_base, float),
                                   P, self.landmarks.xy_m, self.config.tracking_gate_chi2,
                                   self._map_cov, dets.scan_id)
        return self.pair_observations(dets, pairs)

    @staticmethod
    def _reports(counts: dict[str, int], used: dict[str, int]) -> tuple[ScannerReport, ...]:
        return tuple(ScannerReport(n, c, used.get(n, 0)) for n, c in sorted(counts.items()))
