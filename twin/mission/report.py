"""Mission report files: stations.csv, summary.json, TUM trajectories (evo-readable)."""

from __future__ import annotations

import csv
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from twin.mission.results import MissionResult
from twin.tools.scanfile import write_json_atomic
from twin.tools.tum import write_tum

STATION_COLUMNS = ("station", "est_x", "est_y", "est_yaw", "true_x", "true_y", "true_yaw",
                   "pos_err_m", "yaw_err_deg", "n_matched", "status", "printed", "skip_reason",
                   "placement_err_m", "arrival_offset_m", "arrival_yaw_offset_rad", "n_approaches",
                   "excluded", "silent_scanners", "faults", "print_status", "nozzle_rms_m",
                   "asbuilt_mean_dev_m", "asbuilt_max_dev_m", "arm_contact_ticks",
                   "collision_ticks", "protection_level_m", "monitor", "print_tolerance_m")


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def summary(result: MissionResult) -> dict[str, Any]:
    st = result.error_stats()
    yaw = np.array([abs(s.yaw_error_rad) for s in result.stations if s.measured], float)
    pl = np.array([s.placement_error_m for s in result.stations if s.printed], float)
    return {
        "world": result.world, "map": result.map_name, "seed": result.seed,
        "status": result.status, "reason": result.reason,
        "n_stations": len(result.stations),
        "n_measured": int(sum(s.measured for s in result.stations)),
        **{k: _num(v) for k, v in st.items()},
        "mean_yaw_error_deg": _num(float(np.degrees(yaw.mean()))) if yaw.size else None,
        "max_yaw_error_deg": _num(float(np.degrees(yaw.max()))) if yaw.size else None,
        "mean_placement_error_m": _num(float(pl.mean())) if pl.size else None,
        "n_printed": result.n_printed, "n_skipped": result.n_skipped,
        "n_print_failed": result.n_print_failed,
        "print_failed": {s.id: s.skip_reason for s in result.stations if s.print_failed},
        "by_status": dict(Counter(s.status for s in result.stations)),
        "skipped": {s.id: s.skip_reason for s in result.stations
                    if not s.printed and not s.print_failed},
        "sim_s": result.sim_s, "wall_s": result.wall_s,
        "real_time_factor": result.sim_s / result.wall_s if result.wall_s > 0 else None,
        "n_physics_steps": result.n_physics_steps, "n_scans": result.n_scans,
        "n_control_ticks": result.n_control_ticks, "n_collision_ticks": result.n_collisions,
        "n_arm_contact_ticks": result.n_arm_contact_ticks,
        "arm_contact_ticks": {s.id: s.n_arm_contact_ticks for s in result.stations
                              if s.n_arm_contact_ticks},
        "collision_ticks": {s.id: s.n_collision_ticks for s in result.stations
                            if s.n_collision_ticks},
        "faults": list(result.faults),
        "max_asbuilt_dev_m": (max(u.max_dev_m for u in result.asbuilt.units)
                              if result.asbuilt is not None and result.asbuilt.units else None),
        "asbuilt_within_tolerance": (
            {"pass": sum(u.within_tolerance for u in result.asbuilt.units),
             "fail": sum(not u.within_tolerance for u in result.asbuilt.units)}
            if result.asbuilt is not None else None),
        "monitor": list(result.monitor),
        "monitor_by_station": {s.id: list(s.monitor) for s in result.stations if s.monitor},
        "excluded": {s.id: list(s.excluded) for s in result.stations if s.excluded},
        "silent_scanners": {s.id: list(s.silent_scanners) for s in result.stations
                            if s.silent_scanners},
    }


def write_mission(result: MissionResult, out_dir: str | Path) -> dict[str, Any]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "stations.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(STATION_COLUMNS)
        for s in result.stations:
            w.writerow([s.id, f"{s.est[0]:.5f}", f"{s.est[1]:.5f}", f"{s.est[2]:.6f}",
                        f"{s.truth[0]:.5f}", f"{s.truth[1]:.5f}", f"{s.truth[2]:.6f}",
                        f"{s.pos_error_m:.5f}", f"{math.degrees(s.yaw_error_rad):.4f}",
                        s.n_matched, s.status, int(s.printed), s.skip_reason,
                        f"{s.placement_error_m:.5f}", f"{s.arrival_offset_m:.5f}",
                        f"{s.arrival_yaw_offset_rad:.6f}", s.n_approaches,
                        " ".join(s.excluded), " ".join(s.silent_scanners),
                        "; ".join(s.faults), s.print_status, f"{s.nozzle_rms_m:.5f}",
                        f"{s.asbuilt_mean_dev_m:.5f}", f"{s.asbuilt_max_dev_m:.5f}",
                        s.n_arm_contact_ticks, s.n_collision_ticks,
                        f"{s.protection_level_m:.5f}", "; ".join(s.monitor),
                        f"{s.print_tolerance_m:.5f}"])
    doc = summary(result)
    write_json_atomic(out / "summary.json", doc)
    if result.asbuilt is not None:
        from twin.mission.asbuilt_report import write_asbuilt

        write_asbuilt(result.asbuilt, out,
                      f"{result.map_name} map" if result.map_name else "")
    write_tum(out / "traj_est.tum", result.traj_est)
    write_tum(out / "traj_truth.tum", result.traj_truth)
    return doc


def station_table(result: MissionResult) -> str:
    lines = [f"{'station':<8}{'est x':>9}{'est y':>9}{'true x':>9}{'true y':>9}{'err mm':>8}"
             f"{'yaw mdeg':>9}{'refl':>5}  {'status':<9}{'printed':<8}{'place mm':>9}  reason"]
    for s in result.stations:
        # a lost estimate is the prior echoed, not a pose: no coordinates
        ex, ey = (f"{s.est[0]:>9.4f}", f"{s.est[1]:>9.4f}") if s.measured else ("-", "-")
        lines.append(f"{s.id:<8}{ex:>9}{ey:>9}{s.truth[0]:>9.4f}"
                     f"{s.truth[1]:>9.4f}{s.pos_error_m * 1e3:>8.1f}"
                     f"{math.degrees(s.yaw_error_rad) * 1e3:>9.0f}{s.n_matched:>5}  "
                     f"{s.status:<9}{'yes' if s.printed else 'no':<8}"
                     f"{s.placement_error_m * 1e3:>9.1f}  {s.skip_reason}")
    st = result.error_stats()
    lines.append(f"mean {st['mean_error_m'] * 1e3:.1f} mm, RMS {st['rms_error_m'] * 1e3:.1f} mm, "
                 f"max {st['max_error_m'] * 1e3:.1f} mm over {len(result.errors_m())} measured "
                 f"stations; printed {result.n_printed}, skipped {result.n_skipped}, "
                 f"print failed {result.n_print_failed}; "
                 f"sim {result.sim_s:.0f} s in {result.wall_s:.1f} s wall")
    return "\n".join(lines)
