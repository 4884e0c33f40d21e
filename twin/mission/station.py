"""One station: drive, settle and measure, ask the policy (re-approach / print / skip), print,
and report the estimate against the truth (the truth enters only this report)."""

from __future__ import annotations

import numpy as np

from twin.core.geometry import transform_points, wrap_angle
from twin.mission.closed_loop import ClosedLoop
from twin.mission.drive import Driver, site_obstacles
from twin.mission.printer import Printer
from twin.mission.results import StationResult
from twin.mission.settle import settle_and_measure
from twin.robot.estimator import position_sigma_m
from twin.robot.monitor import MissionMonitor, sight_units
from twin.robot.policy import StationPolicy
from twin.world.schema import Station


def run_station(loop: ClosedLoop, driver: Driver, printer: Printer, policy: StationPolicy,
                st: Station, settle_s: float, scan_hz: float,
                monitor: MissionMonitor | None = None) -> StationResult:
    t0 = loop.time_s
    k = loop.plant.counters
    arm0, col0 = k.n_arm_contact, k.n_collide
    target = (st.xy[0], st.xy[1], st.yaw_rad)
    loop.estimator.tag = st.id  # the drive to it is part of the station
    failure = driver.drive_to(st)
    version = loop.estimator.store.version
    loop.estimator.arrived()  # a refined map is adopted before the station's own scans
    if loop.estimator.store.version != version:
        loop.map_changed(st.id)
    est = settle_and_measure(loop, settle_s, scan_hz)
    n_approaches = 1
    decision = policy.decide(est, target, n_approaches, failure)
    while decision.action == "reapproach":  # the repeated measurement is off the target
        loop.reset_to(est, st.id)
        failure = driver.drive_to(st)
        est = settle_and_measure(loop, settle_s, scan_hz)
        n_approaches += 1
        decision = policy.decide(est, target, n_approaches, failure)
    loop.event(st.id, "arrived", f"offset {decision.offset_m * 1e3:.1f} mm after "
               f"{n_approaches} approaches")
    drive_s = loop.time_s - t0
    truth = loop.plant.base_pose()
    last = loop.recent[-loop.n_scanners:]
    n_visible, rest_base = loop.estimator.unexplained(last, est)
    n_unmatched = len(rest_base)
    # a scanner whose latest scan returned nothing at all: dead, blinded or unplugged
    silent = tuple(sorted(s.scanner for s in last if not np.isfinite(s.ranges_m).any()))
    named: tuple[str, ...] = ()
    if monitor is not None:
        tall = sight_units(driver.world, driver.printed_units, printer.height_m, monitor.names)
        known = site_obstacles(driver.world, tall, driver.grid_m, False)
        named = monitor.observe(est, known, transform_points(est.pose, rest_base)
                                if np.all(np.isfinite(est.pose)) else None, silent)
    placement, nozzle_rms = float("nan"), float("nan")
    t1 = loop.time_s
    printed = decision.action == "print"
    reason, print_status = decision.reason, "printed" if printed else "skipped"
    if printed:
        loop.reset_to(est, st.id)
        rep = printer.run(st, est.pose)
        placement, nozzle_rms = rep.placement_error_m, rep.nozzle_rms_m
        driver.printed_units.append(st.unit)  # a stopped print stands too: an obstacle
        if rep.failure is not None:  # the unit does not count as printed
            printed, print_status, reason = False, "print failed", rep.failure.reason
            loop.event(st.id, "print failed", reason)
        else:
            loop.event(st.id, "printed", f"placement {placement * 1e3:.1f} mm")
    else:
        loop.event(st.id, "skipped", decision.reason)
    measured = est.status != "lost" and bool(np.all(np.isfinite(est.pose)))
    pos_err = float(np.linalg.norm(est.pose[:2] - truth[:2])) if measured else float("nan")
    yaw_err = float(wrap_angle(est.yaw - truth[2])) if measured else float("nan")
    return StationResult(
        id=st.id, unit=st.unit, target=target,
        est=(est.x, est.y, est.yaw), truth=(float(truth[0]), float(truth[1]), float(truth[2])),
        pos_error_m=pos_err, yaw_error_rad=yaw_err, n_matched=len(est.used), used=est.used,
        status=est.status, printed=printed, skip_reason=reason, print_status=print_status,
        placement_error_m=placement, n_visible=n_visible, n_detections=est.n_detections,
        drive_s=drive_s, print_s=loop.time_s - t1, pos_sigma_m=position_sigma_m(est.cov),
        nozzle_rms_m=nozzle_rms, gdop=est.gdop, residual_m=est.residual_m,
        n_unmatched=n_unmatched, arrival_offset_m=decision.offset_m,
        arrival_yaw_offset_rad=decision.yaw_offset_rad, n_approaches=n_approaches,
        excluded=tuple(est.excluded), silent_scanners=silent,
        n_arm_contact_ticks=k.n_arm_contact - arm0, n_collision_ticks=k.n_collide - col0,
        protection_level_m=est.protection_level_m, monitor=named,
        print_tolerance_m=policy.print_tolerance_m)
