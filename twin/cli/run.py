"""``twin run``: one closed-loop mission over a world's stations with one reflector map."""

from __future__ import annotations

import argparse
import contextlib
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from twin.cli.common import check_out_dir, output_dir, seed, station_list
from twin.errors import InputError, RunFailed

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


def mission_config(args: argparse.Namespace, world: Any) -> Any:
    """The mission configuration of the options (``world`` from :func:`load_world_checked`)."""
    from twin.mission.config import MissionConfig

    if args.layers is not None and args.layers < 1:
        raise InputError("--layers", "N", f"at least one layer, got {args.layers}")
    for name in ("fps", "speedup"):
        if not getattr(args, name) > 0:
            raise InputError(f"--{name}", "X", f"a positive number, got {getattr(args, name)}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise InputError("--width/--height", f"{args.width}x{args.height}", "16..4096 pixels")
    order = station_list(world, args.stations)
    return MissionConfig(fast_print=bool(args.fast), samples=args.samples, layers=args.layers,
                         scan_hz_driving=args.scan_rate, station_order=order)


def load_world_checked(args: argparse.Namespace) -> Any:
    from twin.world import load_world
    from twin.world.scanners import with_scanner_overrides

    check_out_dir(Path(args.out))
    world = load_world(args.world)
    station_list(world, args.stations)
    # --samples and --scan-rate obey the world file's scanner rules (R2000 limits), one check.
    world = with_scanner_overrides(world, {"samples": args.samples, "rate_hz": args.scan_rate},
                                   {"samples": "--samples", "rate_hz": "--scan-rate"})
    if args.calibration is not None:  # bad file: fail before anything is written
        from twin.tools.calfile import load_calibration_for

        load_calibration_for(args.calibration, world.robot.scanners)
    return world


@contextlib.contextmanager
def recorder(args: argparse.Namespace, sim_model: Any, out_dir: Path) -> Iterator[Any]:
    """The ``VideoRecorder`` when ``--video`` is on, else None."""
    if not args.video:
        yield None
        return
    from twin.mission.video import VideoRecorder

    path = out_dir / "renders" / "mission.mp4"
    path.parent.mkdir(parents=True, exist_ok=True)
    stills = [s.strip() for s in args.stills.split(",") if s.strip()]
    rec = VideoRecorder(sim_model, path, args.fps, args.width, args.height, args.camera,
                        stills_dir=out_dir / "renders", still_stations=stills)
    with rec as r:
        yield r


def bag_observers(bag: Path | None, world: Any, cfg: Any) -> list[Any]:
    """The ROS bag recorder of ``--bag`` (checked before the mission starts)."""
    if bag is None:
        return []
    if bag.exists():
        raise InputError("--bag", str(bag), "a directory that does not exist yet")
    try:
        from twin.ros.recorder import mission_recorder
    except ModuleNotFoundError as exc:
        raise InputError("--bag", str(bag), f"the ros extra installed ({exc.name} missing: "
                         "pip install -e '.[ros]')") from None
    from twin.mission.loop import mission_world

    return [mission_recorder(bag, mission_world(world, cfg), cfg)]


def mission_report(out: Path, mission: Callable[[], Any]) -> Any:
    """Run ``mission()`` and write its report to ``out``. A mission that fails writes what it
    has (stations so far, trajectories, summary with status "failed" and the reason), its
    traceback in ``out/error.log``, keeps its last checkpoint, and ends in one line
    (:class:`~twin.errors.RunFailed`)."""
    from twin.mission.checkpoint import CHECKPOINT_NAME, remove_checkpoint
    from twin.mission.loop import MissionFailed
    from twin.mission.report import write_mission

    try:
        result = mission()
    except MissionFailed as exc:
        write_mission(exc.result, out)
        cause = exc.__cause__ or exc
        (out / "error.log").write_text("".join(traceback.format_exception(cause)))
        again = (f"continue: twin run --resume {out}" if (out / CHECKPOINT_NAME).is_file()
                 else "no station finished: run it again")
        code = 130 if isinstance(cause, KeyboardInterrupt) else 1
        raise RunFailed(f"{exc.reason} (report of the {len(exc.result.stations)} finished "
                        f"stations in {out}, traceback in {out}/error.log; {again})",
                        code) from None
    write_mission(result, out)
    remove_checkpoint(out)
    (out / "error.log").unlink(missing_ok=True)
    return result


def run_one(args: argparse.Namespace, world: Any, landmarks: Any, cfg: Any, out: Path,
            map_name: str, video: bool, bag: Path | None = None) -> Any:
    """Run a mission (with the video recorder when asked, and the bag recorder with ``bag``)
    and write its report to ``out``."""
    from twin.mission.loop import mission_world, run_mission
    from twin.sim.simulation import Simulation

    hook, rate, still = None, 0.0, None
    observers = bag_observers(bag, world, cfg)
    out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        sim = None
        if args.calibration is not None:
            from twin.sim.calibrated import CalibratedSimulation
            from twin.tools.calfile import load_calibration_for

            cal = load_calibration_for(args.calibration, world.robot.scanners)
            sim = stack.enter_context(CalibratedSimulation(mission_world(world, cfg), cal))
        if video and args.video:
            if sim is None:
                sim = stack.enter_context(Simulation(mission_world(world, cfg)))
            rec = stack.enter_context(recorder(args, sim.view_model, out))
            if rec is not None:
                hook, rate, still = rec.frame, float(args.fps) / float(args.speedup), rec.still
        return mission_report(out, lambda: run_mission(
            world, landmarks, cfg, args.seed, progress=not args.no_progress, frame_hook=hook,
            frame_rate_hz=rate, map_name=map_name, sim=sim, station_hook=still,
            observers=observers, checkpoint_dir=out))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_options(parser, resumable=True)
    parser.add_argument("--map", help="map file written by twin map/compare")
    parser.add_argument("--map-source", choices=("initial", "optimized"), default="optimized",
                        help="which map of the file (default optimized)")
    parser.add_argument("--resume", default=None, metavar="DIR",
                        help="continue a failed or interrupted run from the checkpoint of its "
                        "last finished station in its output directory DIR (alone, or with "
                        "--no-progress: the checkpoint holds the world, map and options)")


def resume(args: argparse.Namespace) -> int:
    """``twin run --resume DIR``."""
    from twin.mission.checkpoint import load_checkpoint
    from twin.mission.loop import resume_mission
    from twin.mission.report import station_table

    given = [f"--{k}" for k in ("world", "map", "out", "stations", "samples", "scan_rate",
                                "layers", "calibration", "bag")
             if getattr(args, k) is not None] + (["--fast"] if args.fast else []) \
        + (["--video"] if args.video else [])
    if given:
        raise InputError("--resume", args.resume, f"given alone (the checkpoint holds the run's "
                         f"options; got {' '.join(given).replace('_', '-')})")
    out = Path(args.resume)
    run = load_checkpoint(out)
    print(f"resuming {run.world.name} ({run.map_name} map, seed {run.seed}) at "
          f"{run.next_station or 'the end'}: {len(run.results)} of {len(run.stations)} "
          "stations done")
    result = mission_report(out, lambda: resume_mission(run, progress=not args.no_progress,
                                                        checkpoint_dir=out))
    print(station_table(result))
    print(f"wrote {out}/stations.csv, summary.json, traj_est.tum, traj_truth.tum")
    return 0


def run(args: argparse.Namespace) -> int:
    from twin.mission.report import station_table
    from twin.tools.mapfile import load_map

    if args.resume is not None:
        return resume(args)
    for opt in ("world", "map", "out"):
        if getattr(args, opt) is None:
            raise InputError(f"--{opt}", "<missing>", "required (unless --resume DIR)")
    world = load_world_checked(args)
    landmarks = load_map(args.map, args.map_source)
    cfg = mission_config(args, world)
    bag = Path(args.bag) if args.bag else None
    if bag is not None and bag.exists():
        raise InputError("--bag", str(bag), "a directory that does not exist yet")
    with output_dir(Path(args.out)) as out:
        result = run_one(args, world, landmarks, cfg, out, args.map_source, video=True, bag=bag)
    print(station_table(result))
    print(f"wrote {out}/stations.csv, summary.json, asbuilt.csv, asbuilt_joints.csv, "
          "asbuilt.png, traj_est.tum, traj_truth.tum")
    if bag is not None:
        print(f"wrote bag {bag}")
    return 0
