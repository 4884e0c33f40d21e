"""``twin replay``'s pieces around :func:`twin.ros.replay.replay`: the inputs (map, bag
settings, calibration, mounts) and the output files.

Output (``DIR``, each file written through a temporary file and a rename):
  * ``traj_est.tum``: the estimate of each scan instant (the last: after a reset at that
    instant, as the live mission's), TUM ``t x y z qx qy qz qw`` at full
    precision (the replay of a twin bag is compared to the live estimates to 1e-9 m);
  * ``scans.csv``: per scan instant the status, reflectors used, mean residual, accepted
    observations, scanners and reasons;
  * ``errors.csv`` (when the bag has ground truth, or with a reference TUM file): position and
    heading error per instant (``summary.json`` ``error_reference`` says against what);
  * ``summary.json``: counts, error statistics and, for a bag with its own ``/pose_estimate``,
    the largest difference between the replayed and the recorded estimates.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.errors import InputError
from twin.ros import conventions as C
from twin.ros.bagread import Bag
from twin.ros.reference import REFERENCE_MAX_DT_S, associate, load_reference_tum
from twin.ros.replay import ReplayConfig, ReplayResult, replay
from twin.ros.settings import ReplaySettings, load_calibration, settings_dict, settings_from_text
from twin.tools.mapfile import MapFile
from twin.tools.refinement import write_refinement
from twin.tools.scanfile import write_json_atomic, write_text_atomic
from twin.tools.tum import write_tum

SCAN_COLUMNS = ("t_s", "x_m", "y_m", "yaw_rad", "status", "n_reflectors", "reflectors",
                "residual_m", "n_accepted", "scanners", "reasons")
TRUTH_TOL_S = 0.005  # assumption: a truth sample this close in time is the same instant


@dataclass(frozen=True)
class Reference:
    """The trajectory errors are taken against: the bag's ``/ground_truth/pose`` by default,
    or a TUM file (``twin replay --reference``, :mod:`twin.ros.reference`)."""

    name: str
    traj: np.ndarray  # (k, 4) t, x, y, yaw, sorted by time
    max_dt_s: float


def errors(result: ReplayResult, reference: Reference | None = None) -> np.ndarray:
    """(n, 5) t, ex, ey, |e_xy|, e_yaw at the instants with a reference sample (empty
    without): the bag's truth within ``TRUTH_TOL_S`` unless ``reference`` is given."""
    if reference is None:
        tr = result.truth[np.argsort(result.truth[:, 0], kind="stable")]
        reference = Reference(C.TOPIC_TRUTH, tr, TRUTH_TOL_S)
    return associate(result.traj, reference.traj, reference.max_dt_s)


def recorded_difference_m(result: ReplayResult) -> float | None:
    """Largest position difference to the bag's own estimates at the same instants."""
    if len(result.recorded) == 0 or len(result.traj) == 0:
        return None
    rec = {round(t * 1e9): (x, y) for t, x, y, _ in result.recorded}  # the last per instant
    d = [math.hypot(x - rec[k][0], y - rec[k][1]) for t, x, y, _ in result.traj
         if (k := round(t * 1e9)) in rec]
    return max(d) if d else None


def write_replay(result: ReplayResult, out: Path, settings: ReplaySettings,
                 reference: Reference | None = None) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(SCAN_COLUMNS)
    for r in result.rows:
        w.writerow([f"{r.t_s:.9f}", *(repr(float(v)) for v in r.pose), r.status, len(r.used),
                    " ".join(r.used), repr(float(r.residual_m)), r.n_accepted, " ".join(r.scanners),
                    "; ".join(r.reasons)])
    err = errors(result, reference)
    counts = Counter(r.status for r in result.rows)
    doc: dict[str, Any] = {"n_scan_instants": len(result.rows), "status": dict(counts),
                           "followed_resets": result.followed_resets,
                           "settings": settings_dict(settings),
                           "max_difference_to_recorded_m": recorded_difference_m(result)}
    write_tum(out / "traj_est.tum", result.traj)
    write_text_atomic(out / "scans.csv", buf.getvalue())
    if len(err):
        eb = io.StringIO()
        ew = csv.writer(eb)
        ew.writerow(("t_s", "ex_m", "ey_m", "pos_error_m", "yaw_error_rad"))
        for row in err:
            ew.writerow([f"{row[0]:.9f}", *(repr(float(v)) for v in row[1:])])
        write_text_atomic(out / "errors.csv", eb.getvalue())
        doc["error_reference"] = {
            "source": C.TOPIC_TRUTH if reference is None else reference.name,
            "max_dt_s": TRUTH_TOL_S if reference is None else reference.max_dt_s,
            "n_associated": len(err), "n_estimates": len(result.traj)}
        doc.update(mean_error_m=float(np.mean(err[:, 3])),
                   rms_error_m=float(np.sqrt(np.mean(err[:, 3] ** 2))),
                   max_error_m=float(np.max(err[:, 3])),
                   max_yaw_error_rad=float(np.max(np.abs(err[:, 4]))))
    write_json_atomic(out / "summary.json", doc)
    return doc


def replay_bag(bag_path: str | Path, landmarks: LandmarkMap, out: str | Path,
               calibration: str | Path | None = None, scan_topics: tuple[str, ...] = (),
               odom_topic: str | None = None, reference: str | Path | None = None,
               reference_max_dt_s: float = REFERENCE_MAX_DT_S, *,
               refine_from: MapFile | None = None) -> tuple[ReplayResult, dict[str, Any]]:
    """Replay ``bag_path`` with ``landmarks``; mounts from the calibration file, else
    ``/tf_static``; errors against the TUM file ``reference`` when given (nearest sample
    within ``reference_max_dt_s``), else the bag's ground truth. Writes ``out`` (see the
    module doc). ``refine_from``: the map file ``landmarks`` came from; its survey refines
    the map online (``map_final.yaml`` and the rest of :mod:`twin.tools.refinement`)."""
    ref = None if reference is None else Reference(str(reference), load_reference_tum(reference),
                                                   reference_max_dt_s)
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
        result = replay(bag, landmarks, settings, list(mounts.values()), cfg,
                        None if refine_from is None else refine_from.survey())
    if ref is not None and len(result.traj) and not len(errors(result, ref)):
        raise InputError(ref.name, "t", f"reference stamps on the bag's clock: none within "
                         f"{ref.max_dt_s:g} s of an estimate (reference {ref.traj[0, 0]:.3f}.."
                         f"{ref.traj[-1, 0]:.3f} s, estimates {result.traj[0, 0]:.3f}.."
                         f"{result.traj[-1, 0]:.3f} s)")
    doc = write_replay(result, Path(out), settings, ref)
    if refine_from is not None and result.refinement is not None:
        doc |= write_refinement(Path(out), result.refinement, refine_from, landmarks, None)
        write_json_atomic(Path(out) / "summary.json", doc)
    return result, doc
