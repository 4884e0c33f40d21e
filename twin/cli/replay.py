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
    parser.add_argument("--out", required=True, help="output directory")


def run(args: argparse.Namespace) -> int:
    from twin.tools.mapfile import load_map

    try:
        from twin.ros.replay_files import replay_bag
    except ModuleNotFoundError as exc:
        raise InputError("twin replay", "rosbags", f"the ros extra installed ({exc.name} "
                         "missing: pip install -e '.[ros]')") from None
    landmarks = load_map(args.map, args.map_source)
    _, doc = replay_bag(args.bag, landmarks, args.out, args.calibration,
                        tuple(args.scan_topics), args.odom_topic)
    st = ", ".join(f"{k} {v}" for k, v in sorted(doc["status"].items()))
    print(f"{doc['n_scan_instants']} scan instants: {st}")
    if "mean_error_m" in doc:
        print(f"error vs ground truth: mean {doc['mean_error_m'] * 1e3:.2f} mm, max "
              f"{doc['max_error_m'] * 1e3:.2f} mm")
    if doc["max_difference_to_recorded_m"] is not None:
        print(f"largest difference to the recorded estimates: "
              f"{doc['max_difference_to_recorded_m']:.3g} m")
    print(f"wrote {args.out}/traj_est.tum, scans.csv, summary.json"
          + (", errors.csv" if "mean_error_m" in doc else ""))
    return 0
