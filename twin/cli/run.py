"""``twin run``: one closed-loop mission over a world's stations with one reflector map.

Parses and prints; the mission itself: :func:`twin.experiment.mission.run_map_mission`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import output_dir, seed
from twin.errors import InputError

HELP = "run the closed-loop mission (drive, localize, print) with one map; write the report"


def add_mission_options(p: argparse.ArgumentParser, resumable: bool = False) -> None:
    """Options shared by ``run`` and ``compare`` (``resumable``: --world and --out may be
    left out for --resume)."""
    p.add_argument("--world", required=not resumable, help="world YAML file")
    p.add_argument("--seed", type=seed, default=0, help="noise seed (default 0)")
    p.add_argument("--fast", action="store_true",
                   help="fast printing: whole layers at once, the arm at a few poses")
    p.add_argument("--samples", type=int, default=None, help="beams per scan (default: world's)")
    p.add_argument("--scan-rate", type=float, default=None,
                   help="scan rate while driving in Hz (default: the world's)")
    p.add_argument("--layers", type=int, default=None, help="layers per unit (default: all)")
    p.add_argument("--stations", default=None,
                   help="comma-separated station order (default: the world's order)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--calibration", default=None, metavar="CAL.yaml",
                   help="scanner calibration from `twin calibrate`: the localizer uses its "
                   "mounts, ranges and stamps corrected (default: nominal mounts)")
    p.add_argument("--out", required=not resumable, help="output directory")
    p.add_argument("--video", action=argparse.BooleanOptionalAction, default=False,
                   help="record an MP4 of the (optimized) mission under OUT/renders")
    p.add_argument("--fps", type=float, default=25.0, help="video playback frame rate")
    p.add_argument("--speedup", type=float, default=40.0,
                   help="simulated seconds per video second (time lapse, default 40)")
    p.add_argument("--width", type=int, default=960)
    p.add_argument("--height", type=int, default=540)
    p.add_argument("--camera", default="perspective",
                   help="render camera: top | perspective | follow (default perspective)")
    p.add_argument("--stills", default="", help="stations with a PNG still, e.g. S1,S8")
    p.add_argument("--bag", default=None, metavar="DIR",
                   help="record a ROS 2 bag (MCAP) in DIR, a new directory (compare: "
                        "DIR/initial and DIR/optimized); needs the ros extra")
    p.add_argument("--refine-map", action="store_true",
                   help="refine the map online from the robot's own scans and the map's "
                        "survey (OUT/map_final.yaml, map_history.csv, "
                        "renders/map_refinement.png; docs/slam.md)")
    p.add_argument("--mapping-lap", action="store_true",
                   help="before the first print, drive the stations once refining the map "
                        "from the robot's scans (implies --refine-map; docs/slam.md)")
    p.add_argument("--bag-epoch", default=None, metavar="ISO8601",
                   help="stamp the bag from this UTC time, e.g. 2026-12-22T10:00:00Z (default: "
                        "simulation time from the 1970 epoch)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_options(parser, resumable=True)
    parser.add_argument("--map", help="map file written by twin map/compare")
    parser.add_argument("--map-source", choices=("initial", "optimized"), default="optimized",
                        help="which map of the file (default optimized)")
    parser.add_argument("--resume", default=None, metavar="DIR",
                        help="continue a failed or interrupted run from the checkpoint of its "
                        "last finished station in its output directory DIR (alone, or with "
                        "--no-progress: the checkpoint holds the world, map and options)")
    from twin.cli.runs import add_runs_options

    add_runs_options(parser)


def resume(args: argparse.Namespace) -> int:
    """``twin run --resume DIR``."""
    from twin.experiment.mission import resume_run
    from twin.mission.report import station_table

    given = [f"--{k}" for k in ("world", "map", "out", "stations", "samples", "scan_rate",
                                "layers", "calibration", "bag", "bag_epoch")
             if getattr(args, k) is not None] + (["--fast"] if args.fast else []) \
        + (["--video"] if args.video else [])
    if given:
        raise InputError("--resume", args.resume, f"given alone (the checkpoint holds the run's "
                         f"options; got {' '.join(given).replace('_', '-')})")
    out = Path(args.resume)
    result = resume_run(out, progress=not args.no_progress, log=print)
    print(station_table(result))
    print(f"wrote {out}/stations.csv, summary.json, traj_est.tum, traj_truth.tum")
    return 0


def run(args: argparse.Namespace) -> int:
    from twin.cli.runs import check_runs, run_draws_command
    from twin.experiment.mission import (
        MissionOptions,
        load_world_checked,
        mission_config,
        run_map_mission,
    )
    from twin.mission.report import station_table
    from twin.tools.mapfile import load_map, load_map_file

    workers = check_runs(args) if args.runs is not None else 0
    if args.resume is not None:
        return resume(args)
    for opt in ("world", "map", "out"):
        if getattr(args, opt) is None:
            raise InputError(f"--{opt}", "<missing>", "required (unless --resume DIR)")
    opts = MissionOptions.of(vars(args))
    world = load_world_checked(opts)
    landmarks = load_map(args.map, args.map_source)
    cfg = mission_config(opts, world)
    if args.runs is not None:
        return run_draws_command(args, "run", workers)
    bag = Path(args.bag) if args.bag else None
    if bag is not None and bag.exists():
        raise InputError("--bag", str(bag), "a directory that does not exist yet")
    with output_dir(Path(args.out)) as out:
        result = run_map_mission(opts, world, landmarks, cfg, out, args.map_source, video=True,
                                 bag=bag, log=print, base=load_map_file(args.map))
    print(station_table(result))
    print(f"wrote {out}/stations.csv, summary.json, asbuilt.csv, asbuilt_joints.csv, "
          "asbuilt.png, traj_est.tum, traj_truth.tum"
          + (", map_final.yaml, map_history.csv" if result.refinement is not None else ""))
    if bag is not None:
        print(f"wrote bag {bag}")
    return 0
