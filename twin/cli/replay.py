"""``twin replay``: run the localizer on a recorded bag (ROS 1 or ROS 2)."""

from __future__ import annotations

import argparse

from twin.errors import InputError

HELP = "replay a ROS bag (LaserScan with intensities + odometry) through the localizer"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="ROS 2 bag directory (MCAP or sqlite3) or ROS 1 .bag file")
    parser.add_argument("--map", required=True, help="reflector map file (twin map/compare)")
    parser.add_argument("--map-source", choices=("initial", "optimized"), default="optimized",
                        help="which map of the file (default optimized)")
    parser.add_argument("--scan-topics", nargs="+", default=(), metavar="TOPIC",
                        help="LaserScan topics (default: every LaserScan topic)")
    parser.add_argument("--odom-topic", default=None, help="nav_msgs/Odometry topic (/odom)")
    parser.add_argument("--calibration", default=None, metavar="CAL.yaml",
                        help="scanner mounts and estimator settings (default: /tf_static and "
                             "the bag's own settings)")
    parser.add_argument("--reference", default=None, metavar="TRAJ.tum",
                        help="reference trajectory (total station, motion capture) as TUM "
                             "'t x y z qx qy qz qw' (base_link in map, t on the bag's clock): "
                             "errors.csv and the summary's errors against it (default: the "
                             "bag's /ground_truth/pose)")
    parser.add_argument("--reference-max-dt", type=float, default=None, metavar="S",
                        help="largest time difference of an estimate to its nearest reference "
                             "sample (default 0.01 s, evo's association window)")
    parser.add_argument("--refine-map", action="store_true",
                        help="refine the map online from the robot's scans and the map file's "
                             "survey (DIR/map_final.yaml, map_history.csv, "
                             "renders/map_refinement.png)")
    parser.add_argument("--out", required=True, help="output directory")


def run(args: argparse.Namespace) -> int:
    from twin.tools.mapfile import load_map, load_map_file

    try:
        from twin.ros.replay_files import replay_bag
    except ModuleNotFoundError as exc:
        raise InputError("twin replay", "rosbags", f"the ros extra installed ({exc.name} "
                         "missing: pip install -e '.[ros]')") from None
    from twin.ros.reference import REFERENCE_MAX_DT_S

    max_dt = REFERENCE_MAX_DT_S if args.reference_max_dt is None else args.reference_max_dt
    if not max_dt > 0:
        raise InputError("--reference-max-dt", "S", f"a positive number of seconds, got {max_dt}")
    if args.reference_max_dt is not None and args.reference is None:
        raise InputError("--reference-max-dt", "S", "--reference TRAJ.tum with it")
    landmarks = load_map(args.map, args.map_source)
    base = load_map_file(args.map) if args.refine_map else None
    _, doc = replay_bag(args.bag, landmarks, args.out, args.calibration,
                        tuple(args.scan_topics), args.odom_topic, args.reference, max_dt,
                        refine_from=base)
    st = ", ".join(f"{k} {v}" for k, v in sorted(doc["status"].items()))
    print(f"{doc['n_scan_instants']} scan instants: {st}")
    if "mean_error_m" in doc:
        ref = doc["error_reference"]
        print(f"error vs {ref['source']} ({ref['n_associated']} of {ref['n_estimates']} "
              f"estimates within {ref['max_dt_s']:g} s): mean "
              f"{doc['mean_error_m'] * 1e3:.2f} mm, max {doc['max_error_m'] * 1e3:.2f} mm")
    if doc["max_difference_to_recorded_m"] is not None:
        print(f"largest difference to the recorded estimates: "
              f"{doc['max_difference_to_recorded_m']:.3g} m")
    if "learned_reflectors" in doc:
        print(f"refined map: {doc['map_updates']} adoptions, {doc['slam_updates']} smoother "
              f"updates, {len(doc['learned_reflectors'])} reflectors learned")
    print(f"wrote {args.out}/traj_est.tum, scans.csv, summary.json"
          + (", errors.csv" if "mean_error_m" in doc else "")
          + (", map_final.yaml, map_history.csv" if "learned_reflectors" in doc else ""))
    return 0
