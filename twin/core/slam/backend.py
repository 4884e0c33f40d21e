"""The SLAM back end's front door: one :meth:`SlamBackend.update` per scan instant.

Input per update (:class:`SlamStep`): the odometry since the last scan instant (relative pose in
the base frame of the previous one, with its 3x3 covariance) and every reflector detection as
range/bearing in its scanner's frame with its 2x2 covariance, labelled with the map id the
localizer's association gave it or ``None`` (matched nothing). Unlabelled detections are gated
(Mahalanobis, ``gate_chi2``) against the learned reflectors (then they are observations of
them), against the map (then they are dropped: the localizer rejected them, e.g. a moved
reflector the integrity monitor excluded) and else tracked as candidates
(:mod:`twin.core.slam.candidates`) that join the map only when promoted.

A prediction vaguer than targets are apart (3 sigma above ``min_separation_m``: right after a
relocalization, whose odometry is unknown, 1 m) associates nothing unlabelled: the nearest
learned reflector would be a guess, and a wrong one pulls pose and map together (the FZK-Haus
on its way to S1: a learned reflector 176 mm in one update, the pose 0.85 m). Those detections
are dropped from that update; the next scan's prediction is tight again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from twin.core.consistency import DECOY_RADIUS_M
from twin.core.distance_graph import DistanceGraph
from twin.core.geometry import compose
from twin.core.integrity import CHI2_GATE_2DOF
from twin.core.landmarks import LandmarkMap
from twin.core.slam.candidates import Candidate, PromotionConfig
from twin.core.slam.factors import observation_jacobians
from twin.core.slam.window import FixedLagSmoother, Prior, WindowPose
from twin.core.survey import Survey
from twin.core.trilateration import Observations

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SlamConfig:
    #: Poses kept unmarginalized (10 = 0.2 s at 50 Hz: linearization errors of a pose are
    #: below its 1-2 mm noise by then; larger windows cost O(K^3) per update, bench_slam.py).
    window: int = 10
    #: Gauss-Newton steps per update: the new pose starts from the odometry (mm off) and the
    #: rest at their optimum, so one step lands within the noise and the second polishes; what
    #: is left is not lost (the marginal prior keeps its gradient) but finished next update.
    iterations: int = 2
    step_tol: float = 1e-5  # m or rad: 10 um, 500 times below the 5 mm range noise
    gate_chi2: float = CHI2_GATE_2DOF  # the package's one 2-dof gate (99.9 %, integrity.py)
    new_diameter_m: float = 0.08  # diameter given to learned reflectors (worlds' default post)
    #: Nothing is learned nearer a mapped reflector than this: a second target there is a
    #: decoy (the monitor's DECOY_RADIUS_M), or the reflector itself seen through a bias the
    #: association rejected (a robot off its calibration); learning it would put one
    #: reflector in the map twice.
    min_separation_m: float = DECOY_RADIUS_M
    promotion: PromotionConfig = field(default_factory=PromotionConfig)


@dataclass(frozen=True)
class SlamStep:
    odometry: FloatArray  # (3,) T_prev_base_now
    odometry_cov: FloatArray  # (3, 3)
    T_base_scanner: FloatArray  # (n, 3)
    z: FloatArray  # (n, 2) range_m, bearing_rad
    cov_rb: FloatArray  # (n, 2, 2)
    ids: tuple[str | None, ...]  # map id per detection, None: unmatched
    tag: str = ""  # where it happened (a station id): a learned reflector's first_seen


@dataclass(frozen=True)
class LearnedReflector:
    id: str
    first_seen: str
    views: int
    viewpoints: int
    promoted_at: int  # the update (count of :meth:`SlamBackend.update` calls) that promoted it


class SlamBackend:
    """Fixed-lag landmark SLAM over a survey (gauge l1/l2 fixed: the design frame)."""

    def __init__(self, survey: Survey, map_xy: FloatArray, T_map_base0: FloatArray,
                 cov0: FloatArray, config: SlamConfig | None = None) -> None:
        self.cfg = config or SlamConfig()
        graph = DistanceGraph(survey)
        index = {n: i for i, n in enumerate(survey.ids)}
        self.ids: list[str] = [n for n in survey.ids if n not in survey.gauge]
        self.gauge = tuple(survey.gauge)
        xy = np.array([map_xy[index[n]] for n in self.ids], float).reshape(-1, 2)
        m = 2 * len(self.ids)
        L = np.zeros((m + 3, m + 3))
        L[m:, m:] = np.linalg.inv(cov0)
        x0 = np.concatenate([xy.ravel(), np.asarray(T_map_base0, float)])
        self.sm = FixedLagSmoother(graph, xy, np.array(survey.gauge_xy, float),
                                   Prior(L, np.zeros(m + 3), x0), self.cfg.window)
        self.sm.poses.append(self._window_pose(None))
        self.candidates: list[Candidate] = []
        self.learned: dict[str, LearnedReflector] = {}
        self.updates = 0

    def _window_pose(self, step: SlamStep | None) -> WindowPose:
        T0 = self.sm.poses[-1].T if self.sm.poses else self.sm.prior.x0[-3:]
        if step is None:
            obs = Observations(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2)),
                               np.zeros((0, 2, 2)), np.zeros(0, np.intp), ())
            return WindowPose(T0.copy(), obs, np.zeros((0, 2, 2)), np.zeros(0, np.intp))
        rows = np.array([self._row(i) for i in step.ids], dtype=np.intp)
        n = len(step.ids)
        obs = Observations(np.asarray(step.T_base_scanner, float), np.zeros((n, 2)),
                           np.asarray(step.z, float), np.asarray(step.cov_rb, float), rows,
                           ("",) * n)
        return WindowPose(T0.copy(), obs, np.asarray(np.linalg.inv(obs.cov_rb), float), rows)

    def _row(self, rid: str | None) -> int:
        if rid in self.gauge:
            return self.gauge.index(rid) - 2
        return self.ids.index(str(rid))

    def update(self, step: SlamStep) -> tuple[FloatArray, FloatArray]:
        """Add a scan instant, smooth, track/promote candidates; the pose and its cov.

        Unlabelled detections are gated at the predicted pose (the last pose composed with
        the odometry, covariance: the last pose's plus the odometry's, enough for a gate):
        learned reflectors become observations of this solve; the rest, after it, go to the
        candidates at the smoothed pose (they never enter the solve)."""
        self.updates += 1
        _, P_last = self.pose()
        T_pred = compose(self.sm.poses[-1].T, step.odometry)
        ids: list[str | None] = list(step.ids)
        for j in [j for j, i in enumerate(ids) if i is None]:
            xy, meas, posec = _invert(T_pred, P_last + step.odometry_cov,
                                      step.T_base_scanner[j], step.z[j], step.cov_rb[j])
            rid = self._gate(xy, meas + posec)
            ids[j] = "" if rid == "map" else rid  # "": near a mapped reflector, dropped
        use = np.array([bool(i) for i in ids], dtype=bool)
        known = SlamStep(step.odometry, step.odometry_cov, step.T_base_scanner[use],
                         step.z[use], step.cov_rb[use], tuple(str(i) for i in ids if i),
                         step.tag)
        self.sm.add_pose(step.odometry, np.asarray(np.linalg.inv(step.odometry_cov), float),
                         self._window_pose(known))
        self.sm.solve(self.cfg.iterations, self.cfg.step_tol)
        pose, cov = self.pose()
        for j in [j for j, i in enumerate(ids) if i is None]:
            xy, meas, posec = _invert(pose, cov, step.T_base_scanner[j], step.z[j],
                                      step.cov_rb[j])
            self._track(pose, xy, meas, posec, step.tag)
        if len(self.sm.poses) > self.cfg.window:
            self.sm.marginalize_oldest()
        return pose, cov

    def _current_cov(self) -> FloatArray | None:
        """``H^-1`` of the current layout: after a promotion added a map row the last solve's
        is one landmark short, so it is recomputed at the current state."""
        cov = self.sm.cov
        if cov is not None and cov.shape[0] != self.sm.layout.size:
            H, _, _ = self.sm.normal()
            cov = self.sm.cov = np.asarray(np.linalg.inv(H), dtype=np.float64)
        return cov

    def pose(self) -> tuple[FloatArray, FloatArray]:
        """The newest pose and its covariance (the start prior's before the first update)."""
        cov = self._current_cov()
        if cov is None:
            return self.sm.poses[-1].T.copy(), np.asarray(np.linalg.inv(self.sm.prior.L[-3:, -3:]),
                                                          dtype=np.float64)
        c = self.sm.layout.pose_cols(len(self.sm.poses) - 1)
        return self.sm.poses[-1].T.copy(), cov[np.ix_(c, c)].copy()

    def _gate(self, xy: FloatArray, cov: FloatArray) -> str | None:
        """"map" (a mapped reflector in the gate, a target within ``min_separation_m`` of
        a surveyed one or a learned one outside its gate, vague), a learned id, or None."""
        allxy = np.vstack([self.sm.map_xy, self.sm.gauge_xy])
        d = allxy - xy
        dist = np.hypot(d[:, 0], d[:, 1])
        k = int(np.argmin(dist))
        rid = (self.ids + list(self.gauge))[k]
        near = float(dist[k]) < self.cfg.min_separation_m
        if near and rid not in self.learned:
            return "map"  # beside a mapped reflector: its own biased view, or a decoy
        C = cov.copy()
        cov_map = self._current_cov()
        if k < len(self.ids) and cov_map is not None:
            C += cov_map[2 * k:2 * k + 2, 2 * k:2 * k + 2]
        if 3.0 * math.sqrt(float(np.linalg.eigvalsh(C)[-1])) > self.cfg.min_separation_m:
            return "map"  # too vague to tell targets apart (module doc): dropped this once
        if float(d[k] @ np.linalg.solve(C, d[k])) > self.cfg.gate_chi2:
            return "map" if near else None  # beside a learned one: never its twin
        return rid if rid in self.learned else "map"

    def _track(self, T: FloatArray, xy: FloatArray, meas: FloatArray, posec: FloatArray,
               tag: str) -> None:
        cfg = self.cfg.promotion
        best, best_d2 = None, self.cfg.gate_chi2
        for c in self.candidates:
            cxy, ccov = c.estimate()
            d2 = float((xy - cxy) @ np.linalg.solve(ccov + meas + posec, xy - cxy))
            if d2 <= best_d2:
                best, best_d2 = c, d2
        if best is None:
            best = Candidate(tag)
            self.candidates.append(best)
        best.add(T[:2], xy, meas, posec, cfg.viewpoint_spacing_m)
        if best.promotable(cfg):
            cxy, ccov = best.estimate()
            mapped = np.vstack([self.sm.map_xy, self.sm.gauge_xy])
            if float(np.hypot(*(mapped - cxy).T).min()) < self.cfg.min_separation_m:
                self.candidates = [c for c in self.candidates if c is not best]  # a twin
                return
            taken = {*self.ids, *self.gauge}
            rid = next(f"new{k}" for k in range(1, len(taken) + 2) if f"new{k}" not in taken)
            self.ids.append(rid)
            self.sm.add_landmark(cxy, ccov)
            self.learned[rid] = LearnedReflector(rid, best.first_seen, best.views,
                                                 len(best.viewpoints), self.updates)
            self.candidates = [c for c in self.candidates if c is not best]  # by identity

    def add_reflector(self, rid: str, xy: FloatArray, cov: FloatArray) -> None:
        """A reflector outside the survey with a known position prior (one learned before)."""
        self.ids.append(rid)
        self.sm.add_landmark(np.asarray(xy, float), np.asarray(cov, float))

    def landmark_map(self, diameters_m: dict[str, float]) -> LandmarkMap:
        """Gauge, refined and learned reflectors with their joint covariance (gauge rows 0)."""
        cov = self._current_cov()
        assert cov is not None
        ids = (*self.gauge, *self.ids)
        diam = np.array([diameters_m.get(i, self.cfg.new_diameter_m) for i in ids], float)
        return _landmark_map(ids, np.vstack([self.sm.gauge_xy, self.sm.map_xy]), diam, cov)


def _landmark_map(ids: tuple[str, ...], xy: FloatArray, diam: FloatArray, cov: FloatArray
                  ) -> LandmarkMap:
    """The map of ``ids`` (the two gauge reflectors first, exact) with the joint covariance
    ``cov`` of the others (its leading rows)."""
    m = 2 * (len(ids) - 2)
    joint = np.zeros((4 + m, 4 + m))
    joint[4:, 4:] = cov[:m, :m]
    joint = 0.5 * (joint + joint.T)
    per = np.stack([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(len(ids))])
    return LandmarkMap(ids, xy, diam, per, joint)


def _invert(T: FloatArray, P: FloatArray, Tbs: FloatArray, z: FloatArray, R: FloatArray
            ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Map-frame centre of one detection, its measurement and pose covariance parts."""
    S = compose(T, Tbs)
    a = S[2] + z[1]
    xy = S[:2] + z[0] * np.array([math.cos(a), math.sin(a)])
    obs = Observations(Tbs[None], xy[None], z[None], R[None], np.zeros(1, np.intp), ("",))
    _, Jp, Jl = observation_jacobians(T, obs)
    Ji = np.linalg.inv(Jl[0])
    return xy, Ji @ R @ Ji.T, Ji @ Jp[0] @ P @ Jp[0].T @ Ji.T
