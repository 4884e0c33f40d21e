"""The plant and the estimator wired together: what every behaviour drives.

Per control tick: the plant applies the command and advances physics, the EKF predicts on the
MEASURED odometry/gyro, and when a scan is due both scanners' scans are fused. Observers
(:class:`~twin.robot.observer.MissionObserver`) hear, in simulation-time order, the odometry,
the truth, the scans and each new estimate (the one observer list is the plant's,
``plant.observers``); the trajectories are decimated to ``traj_hz``.
Behaviours read the estimate (``estimator.pose``) and the plant's clock, nothing else of the
truth.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.core.integrity import NO_FIX
from twin.core.localizer import PoseEstimate
from twin.core.scan import Scan
from twin.mission.plant import Plant
from twin.robot.estimator import Estimator
from twin.robot.observer import MissionObserver

FloatArray = NDArray[np.float64]


class ClosedLoop:
    def __init__(self, plant: Plant, estimator: Estimator, repeat_count: int, traj_hz: float
                 ) -> None:
        self.plant = plant
        self.estimator = estimator
        self.repeat_count = repeat_count
        self.n_scanners = len(plant.sim.scanners)
        self.recent: list[Scan] = []  # the latest scans (enough for one repeated measurement)
        self.traj_dt = 1.0 / traj_hz
        self.next_traj = 0.0
        self.traj_est: list[tuple[float, float, float, float]] = []
        self.traj_truth: list[tuple[float, float, float, float]] = []
        # the filter's estimate means something from the mission's first fix on (before it, a
        # start guess): both trajectories are kept from then (traj_est.tum says no more)
        self.fixed = False
        # the last trajectory sample instant the tick passed and the truth there
        self.sampled: tuple[float, float, float, float] = (math.nan,) * 4

    def __setstate__(self, state: dict[str, object]) -> None:
        # a checkpoint is written after the initial fix (twin.mission.loop), also one from
        # before ``fixed`` existed
        self.__dict__.update({"fixed": True, "sampled": (math.nan,) * 4, **state})

    @property
    def observers(self) -> list[MissionObserver]:
        """The mission's one observer list (the plant's; recorders are not resumable)."""
        return self.plant.observers

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    @property
    def dt(self) -> float:
        return self.plant.dt

    def tick(self, scan_hz: float, twist: FloatArray | None = None,
             arm: tuple[FloatArray, FloatArray] | None = None) -> None:
        s = self.plant.tick(scan_hz, twist, arm)
        est, t = self.estimator, s.t_s
        est.predict(s.v_xy_base_m_s, s.wz_rad_s, s.dt_s)
        truth = self.plant.base_pose() if (self.observers or t + 1e-9 >= self.next_traj) \
            else None
        for o in self.observers:
            o.on_odometry(t, s.v_xy_base_m_s, s.wz_rad_s, s.dt_s)
            o.on_truth(t, truth)  # type: ignore[arg-type]
        if s.scans is not None:
            n_reloc = est.n_relocalized
            est.update(s.scans, (*s.v_xy_base_m_s, s.wz_rad_s))
            if est.n_relocalized != n_reloc and est.last_relocalization is not None:
                fix = est.last_relocalization  # a fix of its own: heard before the estimate
                self.event("", "relocalized",
                           f"{fix.status} {float(fix.protection_level_m)!r}")
            self.recent = (self.recent + list(s.scans))[-2 * len(s.scans) * self.repeat_count:]
            for o in self.observers:
                o.on_scans(t, s.scans)
                o.on_estimate(t, est.pose.copy(), est.state.cov.copy(), "tracking")
        if t + 1e-9 >= self.next_traj:
            e, tr = est.pose, truth
            assert tr is not None
            self.sampled = (t, float(tr[0]), float(tr[1]), float(tr[2]))
            if self.fixed:
                self.traj_est.append((t, float(e[0]), float(e[1]), float(e[2])))
                self.traj_truth.append((t, float(tr[0]), float(tr[1]), float(tr[2])))
            self.next_traj += self.traj_dt

    def forget_scans(self) -> None:
        """Start a new repeated measurement: only scans from now on count."""
        self.recent = []

    def measure(self, use_prior: bool = True) -> PoseEstimate:
        """The repeated measurement on the latest ``repeat_count`` scans per scanner. It is
        the localizer's, not yet the estimator's: observers hear it as an estimate when the
        filter is reset to it (:meth:`reset_to`); a station skipped on it leaves the filter's
        estimate as the estimate of that instant. Its protection level is heard at once
        (``on_fix``): the station's integrity verdict, whatever the filter does next."""
        est = self.estimator.measure(self.recent[-self.repeat_count * self.n_scanners:],
                                     use_prior=use_prior)
        for o in self.observers:
            o.on_fix(self.time_s, float(est.protection_level_m))
        return est

    def reset_to(self, est: PoseEstimate, station: str = "", how: str = "prior") -> None:
        """The filter restarts from a repeated measurement (``how``: "global" when it was
        taken without the prior). Observers hear it as a ``reset`` event: a replay of the
        recorded data resets its filter at the same instants (``twin.ros.replay``). The
        estimate of an instant is the filter's last one: the trajectory's sample of this
        instant (taken by the tick, before the reset) becomes the reset estimate."""
        self.estimator.reset_to(est, self.time_s)
        e = self.estimator.pose
        sample = (self.time_s, float(e[0]), float(e[1]), float(e[2]))
        if self.traj_est and self.traj_est[-1][0] == self.time_s:
            self.traj_est[-1] = sample
        elif not self.fixed and est.status not in NO_FIX and self.sampled[0] == self.time_s:
            # the first fix at a sample instant: the trajectories start with it
            self.traj_est.append(sample)
            self.traj_truth.append(self.sampled)
        self.fixed = self.fixed or est.status not in NO_FIX
        for o in self.observers:
            o.on_event(self.time_s, station, "reset", f"{how} {est.status}")
            o.on_estimate(self.time_s, self.estimator.pose, self.estimator.state.cov,
                          est.status)

    def map_changed(self, station: str) -> None:
        """The estimator's map was replaced: observers hear the new map and a ``map`` event
        (a replay of the bag adopts its own refined map at that instant)."""
        lm = self.estimator.landmarks
        for o in self.observers:
            o.on_map(self.time_s, lm)
        self.event(station, "map", f"map version {self.estimator.store.version}: "
                   f"{len(lm)} reflectors")

    def event(self, station: str, kind: str, detail: str = "") -> None:
        for o in self.observers:
            o.on_event(self.time_s, station, kind, detail)
