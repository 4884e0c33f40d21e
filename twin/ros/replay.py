"""Replay a bag through the estimator: odometry prediction, reflector detection, matching,
tracking and integrity, with :class:`twin.robot.estimator.Estimator` and ``twin.core``.

Messages are taken in bag-time order; messages of one instant are applied odometry first, then
the scans (one ``Estimator.update`` with every scanner's scan of that instant and the latest
odometry twist, as the live loop calls it), then events.
A twin recording's ``/events`` say where the live mission re-initialised its filter from a
repeated measurement (``reset``): the replay measures on its own latest scans at that instant
and resets likewise, and runs the filter from the first message on, as the mission did, so it
reproduces the live estimates. Any other bag starts tracking at the first instant where a
global localization (no prior) is "ok", and relocalizes when tracking is lost (the estimator's
own rule). The estimate of an instant is the filter's last one (after a reset at that
instant), as in the live mission's ``traj_est`` and ``/pose_estimate``.

With the map's ``survey`` the replay refines the map online as the mission does
(:mod:`twin.core.slam.refiner`): the refiner starts at the first fix, and the refined map
replaces the estimator's at each ``map`` event of a twin bag (where the live mission adopted
its own, on arrival at a station); a bag without such events keeps the input map for its
estimates and yields the refined one at its end.

Per scan instant the estimate is assessed like the localizer's output
(:func:`twin.core.integrity.assess`: reflectors associated at the estimate, GDOP, normalised
residual, covariance), and a scanner whose last scan is older than ``max_scan_age_s`` makes the
status "degraded" (a scanner that stops publishing is a fault even while the others track).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import groupby

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from twin.core.crlb import gdop
from twin.core.ekf import nis_2d
from twin.core.integrity import IntegrityConfig, Status, assess
from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan, ScannerExtrinsics
from twin.core.slam.refiner import MapRefiner, RefineConfig, Refinement
from twin.core.survey import Survey
from twin.core.tracker import map_cov_rb
from twin.core.trilateration import residuals_and_jacobian
from twin.robot.estimator import Estimator
from twin.ros import conventions as C
from twin.ros.bagread import Bag, Event, parse_event, planar, scan_from_msg, stamp
from twin.ros.settings import ReplaySettings

FloatArray = NDArray[np.float64]
# stamps are whole nanoseconds: two rounded stamps differ from the true period by <= 1 ns
_STAMP_TOL_S = 2e-9


@dataclass(frozen=True)
class ReplayConfig:
    """Topics (``scan_topics`` empty = every LaserScan topic) and the scan-age limit
    (assumption: 1 s, two scans at the twin's 2 Hz printing rate)."""

    scan_topics: tuple[str, ...] = ()
    odom_topic: str = C.TOPIC_ODOM
    truth_topic: str = C.TOPIC_TRUTH
    estimate_topic: str = C.TOPIC_ESTIMATE
    max_scan_age_s: float = 1.0
    integrity: IntegrityConfig = field(default_factory=IntegrityConfig)


@dataclass(frozen=True)
class ScanRow:
    """The estimate after one scan instant and its assessment."""

    t_s: float
    pose: tuple[float, float, float]
    status: Status
    used: tuple[str, ...]
    residual_m: float
    n_accepted: int
    scanners: tuple[str, ...]
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class ReplayResult:
    rows: tuple[ScanRow, ...]
    traj: FloatArray  # (n, 4) t, x, y, yaw: the last estimate of each instant
    truth: FloatArray  # (m, 4) the bag's ground truth (empty without)
    recorded: FloatArray  # (k, 4) the bag's own /pose_estimate (empty without)
    followed_resets: bool
    refinement: Refinement | None = None  # with a survey: the refined map and its history


def _quality(est: Estimator, scans: Sequence[Scan], cfg: IntegrityConfig
             ) -> tuple[Status, tuple[str, ...], float, tuple[str, ...]]:
    """Integrity of the filter's estimate on this instant's detections (reflectors used,
    mean residual, status and reasons)."""
    T, P = est.pose, est.state.cov
    obs = est.single.observations(scans, T, P)
    if len(obs) == 0:
        return "lost", (), float("nan"), ("no reflector matched",)
    nu, _ = residuals_and_jacobian(T, obs)
    nis = nis_2d(nu, obs.cov_rb + map_cov_rb(T, obs, est.map_cov))  # R as in the update
    residual = float(np.mean(np.hypot(nu[:, 0], obs.z[:, 0] * nu[:, 1])))
    ids = tuple(sorted({est.landmarks.ids[m] for m in obs.landmark_index.tolist()}))
    g = gdop(T, obs.T_base_scanner, obs.landmark_xy_m)
    status, reasons = assess(len(ids), P, g, float(np.mean(nis)), residual, cfg)
    return status, ids, residual, reasons


def replay(bag: Bag, landmarks: LandmarkMap, settings: ReplaySettings,
           mounts: Sequence[ScannerExtrinsics], cfg: ReplayConfig,
           survey: Survey | None = None) -> ReplayResult:
    """Run the estimator on the bag's odometry and scans (see the module doc); ``survey``:
    refine the map from it online."""
    ecfg = settings.estimator_config(landmarks)
    est = Estimator(landmarks, mounts, ecfg)
    if survey is not None:
        est.refiner = MapRefiner(survey, est.landmarks, ecfg.ekf,
                                 RefineConfig(bias=ecfg.localizer.bias))
    scan_topics = set(cfg.scan_topics or bag.topics_of("sensor_msgs/msg/LaserScan"))
    names = sorted(m.name for m in mounts)
    follow = any(e.kind == "reset" for e in bag.events())
    tracking = follow  # a twin bag: the filter runs from the start, as in the mission
    fixed = not follow  # ... but its estimate means something only after the initial fix
    rc = settings.repeat_count
    recent: dict[str, list[Scan]] = {}
    last_seen: dict[str, int] = {}
    rows: list[ScanRow] = []
    traj: list[tuple[float, float, float, float]] = []
    truth: list[tuple[float, float, float, float]] = []
    recorded: list[tuple[float, float, float, float]] = []
    prev_odom: int | None = None
    twist: tuple[float, float, float] | None = None  # the latest odometry (vx, vy, wz)
    period = settings.odom_period_s

    def latest() -> list[Scan]:
        return [s for n in sorted(recent) for s in recent[n]]

    def keep(t_s: float) -> None:
        p = est.pose
        item = (t_s, float(p[0]), float(p[1]), float(p[2]))
        if traj and traj[-1][0] == t_s:
            traj[-1] = item
        else:
            traj.append(item)

    topics = [cfg.odom_topic, *sorted(scan_topics), C.TOPIC_EVENTS, cfg.truth_topic,
              cfg.estimate_topic]
    stream = bag.messages([t for t in topics if t in bag.types])
    t0_ns, t1_ns = bag.span_ns
    bar = tqdm(total=round(max(t1_ns - t0_ns, 0) * 1e-9, 1), desc="replay", unit="s",
               disable=None, leave=False, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s "
               "of the bag [{elapsed}<{remaining}]")  # shown on a terminal only
    for ns, group in groupby(stream, key=lambda m: m[1]):
        bar.update(round(max(ns - t0_ns, 0) * 1e-9, 1) - bar.n)
        odoms: list[object] = []
        scans: list[Scan] = []
        events: list[Event] = []
        for topic, _, msg in group:
            if topic == cfg.odom_topic:
                odoms.append(msg)
            elif topic in scan_topics:
                s = scan_from_msg(msg, settings.reflector_threshold)
                if s.scanner in est.extr:
                    scans.append(s)
            elif topic == C.TOPIC_EVENTS:
                if (e := parse_event(ns, msg)) is not None:
                    events.append(e)
            elif topic == cfg.truth_topic:
                truth.append((stamp(msg) * 1e-9, *planar(msg.pose.position, msg.pose.orientation)))
            elif topic == cfg.estimate_topic:
                p = msg.pose.pose
                recorded.append((stamp(msg) * 1e-9, *planar(p.position, p.orientation)))
        for msg in odoms:  # 1. prediction
            t_ns = stamp(msg)
            tw = msg.twist.twist  # type: ignore[attr-defined]
            if prev_odom is None:
                dt = period or 0.0
            else:
                dt = (t_ns - prev_odom) * 1e-9
                if period is not None and abs(dt - period) <= _STAMP_TOL_S:
                    dt = period
            prev_odom = t_ns
            twist = (float(tw.linear.x), float(tw.linear.y), float(tw.angular.z))
            if dt > 0.0:
                est.predict(twist[:2], twist[2], dt)
        if scans:  # 2. one update with every scanner's scan of this instant
            t_s = max(s.t_s for s in scans)
            for s in scans:
                recent[s.scanner] = (recent.get(s.scanner, []) + [s])[-rc:]
                last_seen[s.scanner] = ns
            n_acc = 0
            if tracking:
                n_acc = est.update(scans, twist)  # as the live loop: the scan tick's odometry
            else:
                e0 = est.measure(latest(), use_prior=False)
                if e0.status == "ok":
                    est.reset_to(e0, t_s)
                    tracking = True
            if tracking and fixed:
                status, used, residual, reasons = _quality(est, scans, cfg.integrity)
                stale = [f"{n}: no scan for {(ns - last_seen[n]) * 1e-9:.2f} s"
                         if n in last_seen else f"{n}: no scan yet" for n in names
                         if n not in last_seen
                         or (ns - last_seen[n]) * 1e-9 > cfg.max_scan_age_s]
                if stale:
                    reasons = (*reasons, *stale)
                    status = "degraded" if status == "ok" else status
                p = est.pose
                rows.append(ScanRow(t_s, (float(p[0]), float(p[1]), float(p[2])), status, used,
                                    residual, n_acc, tuple(s.scanner for s in scans), reasons))
                keep(t_s)
            else:
                rows.append(ScanRow(t_s, (math.nan,) * 3, "lost", (), math.nan, n_acc,
                                    tuple(s.scanner for s in scans), ("no initial fix yet",)))
        for e in events:  # 3. the live mission's filter resets (repeated measurements)
            if e.kind == "map" and est.refiner is not None:  # where the mission adopted its map
                est.tag = e.station
                est.arrived()
            if follow and e.kind == "reset":
                t_s = ns * 1e-9
                m = est.measure(latest(), use_prior=not e.detail.startswith("global"))
                est.reset_to(m, t_s)
                fixed = True
                keep(t_s)
    bar.close()
    return ReplayResult(tuple(rows), np.array(traj, float).reshape(-1, 4),
                        np.array(truth, float).reshape(-1, 4),
                        np.array(recorded, float).reshape(-1, 4), follow,
                        None if est.refiner is None else est.refiner.result())
