"""``twin replay``'s pieces around :func:`twin.ros.replay.replay`: the inputs (map, bag
settings, calibration, mounts) and the output files.

Output (``DIR``, each file written through a temporary file and a rename):
  * ``traj_est.tum``: the estimate after each scan instant, TUM ``t x y z qx qy qz qw`` at full
    precision (the replay of a twin bag is compared to the live estimates to 1e-9 m);
  * ``scans.csv``: per scan instant the status, reflectors used, mean residual, accepted
    observations, scanners and reasons;
  * ``errors.csv`` (when the bag has ground truth): position and heading error per instant;
  * ``summary.json``: counts, error statistics and, for a bag with its own ``/pose_estimate``,
    the largest difference between the replayed and the recorded estimates.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.geometry import wrap_angle
from twin.core.landmarks import LandmarkMap
from twin.errors import InputError
from twin.ros.bagread import Bag
from twin.ros.replay import ReplayConfig, ReplayResult, replay
from twin.ros.settings import ReplaySettings, load_calibration, settings_dict, settings_from_text
from twin.tools.scanfile import write_json_atomic, write_text_atomic

SCAN_COLUMNS = ("t_s", "x_m", "y_m", "yaw_rad", "status", "n_reflectors", "reflectors",
                "residual_m", "n_accepted", "scanners", "reasons")
TRUTH_TOL_S = 0.005  # assumption: a truth sample this close in time is the same instant


def tum_text(traj: np.ndarray) -> str:
    return "".join(f"{t:.9f} {x!r} {y!r} 0.0 0.0 0.0 {math.sin(0.5 * a)!r} {math.cos(0.5 * a)!r}\n"
                   for t, x, y, a in traj.tolist())


def errors(result: ReplayResult) -> np.ndarray:
    """(n, 5) t, ex, ey, |e_xy|, e_yaw at the instants with a truth sample (empty without)."""
    tr, est = result.truth, result.traj
    if len(tr) == 0 or len(est) == 0:
        return np.zeros((0, 5))
    order = np.argsort(tr[:, 0], kind="stable")
    tr = tr[order]
    j = np.clip(np.searchsorted(tr[:, 0], est[:, 0]), 1, len(tr) - 1) if len(tr) > 1 \
        else np.zeros(len(est), int)
    if len(tr) > 1:
        j = np.where(np.abs(tr[j - 1, 0] - est[:, 0]) <= np.abs(tr[j, 0] - est[:, 0]), j - 1, j)
    ok = np.abs(tr[j, 0] - est[:, 0]) <= TRUTH_TOL_S
    e, t = est[ok], tr[j[ok]]
    d = e[:, 1:3] - t[:, 1:3]
    return np.column_stack([e[:, 0], d, np.hypot(d[:, 0], d[:, 1]),
                            wrap_angle(e[:, 3] - t[:, 3])])


def recorded_difference_m(result: ReplayResult) -> float | None:
    """Largest position difference to the bag's own estimates at the same instants."""
    if len(result.recorded) == 0 or len(result.traj) == 0:
        return None
    rec = {round(t * 1e9): (x, y) for t, x, y, _ in result.recorded}  # the last per instant
    d = [math.hypot(x - rec[k][0], y - rec[k][1]) for t, x, y, _ in result.traj
         if (k := round(t * 1e9)) in rec]
    return max(d) if d else None


def write_replay(result: ReplayResult, out: Path, settings: ReplaySettings) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(SCAN_COLUMNS)
    for r in result.rows:
        w.writerow([f"{r.t_s:.9f}", *(repr(float(v)) for v in r.pose), r.status, len(r.used),
                    " ".join(r.used), repr(float(r.residual_m)), r.n_accepted, " ".join(r.scanners),
                    "; ".join(r.reasons)])
    err = errors(result)
    counts = Counter(r.status for r in result.rows)
    doc: dict[str, Any] = {"n_scan_instants": len(result.rows), "status": dict(counts),
                           "followed_resets": result.followed_resets,
                           "settings": settings_dict(settings),
                           "max_difference_to_recorded_m": recorded_difference_m(result)}
    write_text_atomic(out / "traj_est.tum", tum_text(result.traj))
    write_text_atomic(out / "scans.csv", buf.getvalue())
    if len(err):
        eb = io.StringIO()
        ew = csv.writer(eb)
        ew.writerow(("t_s", "ex_m", "ey_m", "pos_error_m", "yaw_error_rad"))
        for row in err:
            ew.writerow([f"{row[0]:.9f}", *(repr(float(v)) for v in row[1:])])
        write_text_atomic(out / "errors.csv", eb.getvalue())
        doc.update(mean_error_m=float(np.mean(err[:, 3])),
                   rms_error_m=float(np.sqrt(np.mean(err[:, 3] ** 2))),
                   max_error_m=float(np.max(err[:, 3])),
                   max_yaw_error_rad=float(np.max(np.abs(err[:, 4]))))
    write_json_atomic(out / "summary.json", doc)
    return doc


def replay_bag(bag_path: str | Path, landmarks: LandmarkMap, out: str | Path,
               calibration: str | Path | None = None, scan_topics: tuple[str, ...] = (),
               odom_topic: str | None = None) -> tuple[ReplayResult, dict[str, Any]]:
    """Replay ``bag_path`` with ``landmarks``; mounts from the calibration file, else
    ``/tf_static``. Writes ``out`` (see the module doc)."""
    with Bag(bag_path) as bag:
        settings = ReplaySettings()
        custom = bag.custom()
        if custom is not None:
            settings = settings_from_text(f"{bag_path}: metadata custom_data.twin", custom,
                                          settings)
        mounts = bag.static_mounts()
        topics = scan_topics
        if calibration is not None:
            cal = load_calibration(calibration, settings)
            settings = cal.settings
            if cal.mounts:
                mounts = {m.name: m for m in cal.mounts}
            topics = topics or tuple(cal.topics.values())
        scans = set(bag.topics_of("sensor_msgs/msg/LaserScan"))
        for t in topics:
            if t not in scans:
                raise InputError("--scan-topics", t,
                                 f"a LaserScan topic of the bag {sorted(scans)}")
        odom = odom_topic or "/odom"
        if bag.types.get(odom) != "nav_msgs/msg/Odometry":
            have = bag.topics_of("nav_msgs/msg/Odometry")
            raise InputError("--odom-topic", odom, f"a nav_msgs/Odometry topic of the bag {have}")
        if not mounts:
            raise InputError(str(bag_path), "/tf_static", "scanner mounts (base_link -> scanner)"
                             " or a --calibration file with scanners")
        cfg = ReplayConfig(scan_topics=topics, odom_topic=odom)
        result = replay(bag, landmarks, settings, list(mounts.values()), cfg)
    doc = write_replay(result, Path(out), settings)
    return result, doc
