"""What the video's status overlay says, heard from the mission as an observer
(:class:`~twin.robot.observer.MissionObserver`): simulated time, the station being served
and its phase (driving, settling / measuring, printing; a station just skipped or printed with
the reason), the position error of the estimate against the truth in mm with the estimate's
1-sigma, the protection level of the station's fix, and the scan rays to the reflector
returns (flagged beams) of the latest scans."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan
from twin.robot.estimator import position_sigma_m
from twin.robot.observer import MissionObserver

FloatArray = NDArray[np.float64]
MOVING_M_S = 0.005  # base speed above which the robot is "driving": 5 mm/s, well above the
#                     odometry noise at standstill, far below the controller's cruise speeds
MOVING_RAD_S = 0.01  # yaw rate likewise (a turn on the spot is driving too)
HOLD_S = 30.0  # simulated seconds a finished station's outcome stays on screen (about one
#               second of video at the default 40x speed-up)
DONE = ("printed", "skipped", "print failed")


class MissionStatus(MissionObserver):
    """Live status of a mission for the video (``station_order``: the stations in the order
    the mission serves them; ``scan_height_m``: the scanners' height, where the rays are
    drawn)."""

    def __init__(self, station_order: Sequence[str], scan_height_m: float,
                 rays: bool = True) -> None:
        self.order = tuple(station_order)
        self.scan_height_m = scan_height_m
        self.rays_on = rays
        self.k = 0  # index of the station being served
        self.arrived = self.printing = False
        self.truth: FloatArray | None = None
        self.truth_at_est: FloatArray | None = None
        self.est: FloatArray | None = None
        self.sigma_m = math.inf
        self.pl_m = math.nan  # protection level of the latest station fix
        self.est_status = ""
        self.moving = False
        self.last: tuple[float, str] | None = None  # (t, "S2 skipped: ...")
        self._rays: dict[str, FloatArray] = {}

    # -- observer callbacks --------------------------------------------------------------
    def on_truth(self, t_s: float, pose_world: FloatArray) -> None:
        self.truth = np.asarray(pose_world, float)

    def on_odometry(self, t_s: float, v_xy_base_m_s: tuple[float, float], wz_rad_s: float,
                    dt_s: float) -> None:
        self.moving = (math.hypot(*v_xy_base_m_s) > MOVING_M_S or abs(wz_rad_s) > MOVING_RAD_S)

    def on_estimate(self, t_s: float, pose_map: FloatArray, cov: FloatArray, status: str) -> None:
        """The estimate against the truth of the same instant (``on_truth`` of this tick came
        first): between scans the estimate is not retold, and the robot's later pose would
        count its motion since as error (0.3 m/s x 0.1 s = 30 mm at 10 Hz scans)."""
        self.est = np.asarray(pose_map, float)
        self.truth_at_est = self.truth
        self.sigma_m = position_sigma_m(np.asarray(cov, float))
        self.est_status = status

    def on_fix(self, t_s: float, protection_level_m: float) -> None:
        self.pl_m = protection_level_m

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        if not self.rays_on:
            return
        for s in scans:
            p = np.asarray(s.pose_world, float)
            hit = s.flag & np.isfinite(s.ranges_m)
            if not np.all(np.isfinite(p)) or not hit.any():
                self._rays[s.scanner] = np.empty((0, 2, 3))
                continue
            a = p[2] + s.angles_rad[hit]
            r = s.ranges_m[hit]
            ends = np.stack([p[0] + r * np.cos(a), p[1] + r * np.sin(a),
                             np.full(len(r), self.scan_height_m)], axis=1)
            start = np.broadcast_to([p[0], p[1], self.scan_height_m], ends.shape)
            self._rays[s.scanner] = np.stack([start, ends], axis=1)

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        if kind == "arrived":
            self.arrived = True
        elif kind == "reset" and self.arrived and station == self.station:
            self.printing = True  # the filter restarts from the fix, then the arm prints
        elif kind in DONE:
            self.last = (t_s, f"{station} {kind}" + (f": {detail}" if detail else ""))
            self.k += 1
            self.arrived = self.printing = False
            self.pl_m = math.nan  # the next station's fix has none yet

    # -- what the overlay shows ----------------------------------------------------------
    @property
    def station(self) -> str:
        return self.order[self.k] if self.k < len(self.order) else ""

    def phase(self) -> str:
        if not self.station:
            return "done"
        if self.printing:
            return "printing"
        return "driving" if self.moving else "settling / measuring"

    def error_mm(self) -> float:
        """|estimate - truth| in the plane [mm] at the latest estimate's instant (NaN without
        both, or when lost)."""
        tr = self.truth_at_est
        if self.est is None or tr is None or self.est_status == "lost":
            return float("nan")
        return float(np.hypot(*(self.est[:2] - tr[:2])) * 1e3)

    def lines(self, t_s: float) -> list[str]:
        where = (f"{self.station} ({self.k + 1}/{len(self.order)})" if self.station
                 else f"all {len(self.order)} stations served")
        out = [f"t = {t_s:7.1f} s   station {where}   {self.phase()}"]
        e = self.error_mm()
        sig = f"{self.sigma_m * 1e3:.1f} mm" if math.isfinite(self.sigma_m) else "-"
        out.append(f"position error {e:.1f} mm (estimate vs truth), 1-sigma {sig}"
                   if math.isfinite(e)
                   else f"position error - (estimate {self.est_status or 'none'})")
        if math.isfinite(self.pl_m) and self.station:
            out.append(f"protection level of the last fix {self.pl_m * 1e3:.1f} mm")
        if self.last is not None and t_s - self.last[0] <= HOLD_S:
            out.append(self.last[1][:90])
        return out

    def rays(self) -> FloatArray:
        """(n, 2, 3) scan rays of the latest scans to their reflector returns."""
        if not self._rays:
            return np.empty((0, 2, 3))
        return np.concatenate(list(self._rays.values()), axis=0)
