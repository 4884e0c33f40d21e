"""Top-level reflector localizer: detection -> association -> refinement -> integrity.

Without a prior it relocalizes globally (triangle matching); with a prior ``(T_map_base, cov)`` it
associates by gated Mahalanobis nearest neighbour and falls back to global matching when fewer than
3 reflectors associate or the residual is bad. Several scans of one scanner (the paper's repeated
measurement while standing, Sec. 3.2.2) are solved jointly: the latest ``repeat_count`` scans of
each scanner enter the same least-squares problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.base_detections import base_detections
from twin.core.fde import fault_checks
from twin.core.fix_report import fix_estimate, no_fix
from twin.core.landmarks import LandmarkMap
from twin.core.localizer_map import LocalizerMapTerms, localizer_map_terms, terms_key
from twin.core.map_store import MapStore, as_store
from twin.core.matching import TriangleIndex, match_global
from twin.core.pose_estimate import Detections, LocalizerConfig, PoseEstimate, ScannerReport
from twin.core.scan import Scan, ScannerExtrinsics
from twin.core.tracker import Pairs, associate
from twin.core.trilateration import Observations, RefineResult, refine_pose

__all__ = ["Detections", "Localizer", "LocalizerConfig", "PoseEstimate", "ScannerReport"]

FloatArray = NDArray[np.float64]


class Localizer:
    """Reads the map from its owner (``landmarks``: a :class:`~twin.core.map_store.MapStore`,
    or a map, which gets a store of its own); the triangle index and the map's covariance
    terms are the store's, built once per map version."""

    def __init__(self, landmarks: LandmarkMap | MapStore,
                 extrinsics: Sequence[ScannerExtrinsics], config: LocalizerConfig):
        self.store = as_store(landmarks)
        self.extrinsics = {e.name: np.asarray(e.T_base_scanner, float) for e in extrinsics}
        self.config = config

    @property
    def landmarks(self) -> LandmarkMap:
        return self.store.landmarks

    @property
    def index(self) -> TriangleIndex:
        return self.store.triangle_index(self.config.matching)

    @property
    def _terms(self) -> LocalizerMapTerms:
        cfg = self.config
        return self.store.derived(terms_key(cfg), lambda lm: localizer_map_terms(lm, cfg))

    @property
    def _map_cov(self) -> FloatArray | None:
        return self._terms.map_cov

    @property
    def _map_joint(self) -> FloatArray | None:
        return self._terms.map_joint

    @property
    def _map_cov_consider(self) -> FloatArray | None:
        return self._terms.map_cov_consider

    @property
    def _datum(self) -> frozenset[int]:
        return self._terms.datum

    def detections(self, scans: Sequence[Scan], twist_base: Sequence[float] | None = None
                   ) -> tuple[Detections, dict[str, int]]:
        """Reflector detections of the latest ``repeat_count`` scans per scanner, with their
        base-frame centres and covariances; and the number of detections per scanner
        (:func:`twin.core.base_detections.base_detections`)."""
        return base_detections(scans, self.extrinsics, self.config, twist_base)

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
        # drop the worst, re-solve; never the LAST observation of a datum reflector: the map
        # frame is defined on it, and a biased map or scanner makes it the most
        # "inconsistent" one (the datum test of twin/core/raim.py judges it instead, without
        # excluding it); one blunder among its repeated observations still goes
        while len(pairs) > 3:
            rows = [m for _, m in pairs]
            last = np.array([m in self._datum and rows.count(m) == 1 for m in rows], bool)
            nis = np.where(last, -np.inf, res.nis)
            worst = int(np.argmax(nis))
            if not nis[worst] > cfg.outlier_nis:
                break
            pairs = [p for i, p in enumerate(pairs) if i != worst]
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
            track_pairs = associate(dets, P0[0], P0[1], self.landmarks.xy_m,
                                    cfg.tracking_gate_chi2, self._map_cov)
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
                pairs = associate(dets, seed[0], seed[1], self.landmarks.xy_m,
                                  cfg.tracking_gate_chi2)
                if len({m for _, m in pairs}) < 3:
                    pairs = [(int(latest[d]), m) for d, m in match.pairs]
                result, method = self._solve(dets, pairs, match.T_map_base, None), "global"
                cand = pairs
            ambiguous = match.status == "ambiguous"
        if result is None and P0 is not None and track_pairs:
            result, method = self._solve(dets, track_pairs, P0[0], P0), "prior"
            cand = track_pairs
        if result is None:
            return no_fix(P0, ambiguous, n_det, counts)
        solve_prior = P0 if method == "prior" else None
        result, checks = fault_checks(self, dets, result, solve_prior, cand)
        return fix_estimate(result, checks, method=method, n_det=n_det, counts=counts,
                            ids=self.landmarks.ids, config=cfg, terms=self._terms)

    def observations(self, scans: Sequence[Scan], T_map_base: FloatArray,
                     cov: FloatArray | None = None) -> Observations:
        """Detections of ``scans`` associated at a known pose (e.g. the truth, for the CRLB):
        gated nearest neighbour around ``T_map_base`` with ``cov`` (default 1 cm, 0.1 deg)."""
        dets, _ = self.detections(scans)
        P = np.diag([1e-4, 1e-4, float(np.deg2rad(0.1)) ** 2]) if cov is None else cov
        pairs = associate(dets, np.asarray(T_map_base, float), P, self.landmarks.xy_m,
                          self.config.tracking_gate_chi2, self._map_cov)
        return self.pair_observations(dets, pairs)
