"""``twin run``: one closed-loop mission over a world's stations with one reflector map."""

from __future__ import annotations

import argparse
import contextlib
import importlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from twin.errors import InputError

HELP = "run the closed-loop mission (drive, localize, print) with one map; write the report"


def add_mission_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``run`` and ``compare``."""
    p.add_argument("--world", required=True, help="world YAML file")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--fast", action="store_true",
                   help="fast printing: whole layers at once, the arm at a few poses")
    p.add_argument("--samples", type=int, default=None, help="beams per scan (default: world's)")
    p.add_argument("--scan-rate", type=float, default=None,
                   help="scan rate while driving in Hz (default: the world's)")
    p.add_argument("--layers", type=int, default=None, help="layers per unit (default: all)")
    p.add_argument("--stations", default=None,
                   help="comma-separated station order (default: the world's order)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="output directory")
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


def mission_config(args: argparse.Namespace) -> Any:
    from twin.mission.config import MissionConfig

    if args.samples is not None and args.samples < 8:
        raise InputError("--samples", "N", f"at least 8 beams, got {args.samples}")
    if args.layers is not None and args.layers < 1:
        raise InputError("--layers", "N", f"at least one layer, got {args.layers}")
    for name in ("fps", "speedup"):
        if not getattr(args, name) > 0:
            raise InputError(f"--{name}", "X", f"a positive number, got {getattr(args, name)}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise InputError("--width/--height", f"{args.width}x{args.height}", "16..4096 pixels")
    order = None
    if args.stations:
        order = tuple(t.strip() for t in args.stations.split(",") if t.strip())
    return MissionConfig(fast_print=bool(args.fast), samples=args.samples, layers=args.layers,
                         scan_hz_driving=args.scan_rate, station_order=order)


def load_world_checked(args: argparse.Namespace) -> Any:
    from twin.world import load_world

    world = load_world(args.world)
    if args.stations:
        known = {s.id for s in world.stations}
        for t in (t.strip() for t in args.stations.split(",") if t.strip()):
            if t not in known:
                raise InputError("--stations", t, f"a station id of the world ({sorted(known)})")
    if args.scan_rate is not None:
        if not args.scan_rate > 0:
            raise InputError("--scan-rate", "HZ", "a positive rate")
        world = replace(world, scanner=replace(world.scanner, rate_hz=args.scan_rate))
    return world


@contextlib.contextmanager
def recorder(args: argparse.Namespace, sim_model: Any, out_dir: Path) -> Iterator[Any]:
    """The lead's ``VideoRecorder`` when ``--video`` is on and the module exists, else None."""
    if not args.video:
        yield None
        return
    try:
        video = importlib.import_module("twin.mission.video")
    except ModuleNotFoundError as exc:
        if exc.name != "twin.mission.video":
            raise
        print("video: twin.mission.video not available, skipped")
        yield None
        return
    path = out_dir / "renders" / "mission.mp4"
    path.parent.mkdir(parents=True, exist_ok=True)
    stills = [s.strip() for s in args.stills.split(",") if s.strip()]
    rec = video.VideoRecorder(sim_model, path, args.fps, args.width, args.height, args.camera,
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

    return [mission_recorder(bag, mission_world(world, cfg), cfg.gyro.sigma_rad_s,
                             cfg.repeat_count, cfg.map_sigma_m)]


def run_one(args: argparse.Namespace, world: Any, landmarks: Any, cfg: Any, out: Path,
            map_name: str, video: bool, bag: Path | None = None) -> Any:
    """Run a mission (with the video recorder when asked, and the bag recorder with ``bag``)
    and write its report to ``out``."""
    from twin.mission.loop import mission_world, run_mission
    from twin.mission.report import write_mission
    from twin.sim.simulation import Simulation

    hook, rate, still = None, 0.0, None
    observers = bag_observers(bag, world, cfg)
    with contextlib.ExitStack() as stack:
        sim = None
        if video and args.video:
            sim = stack.enter_context(Simulation(mission_world(world, cfg)))
            rec = stack.enter_context(recorder(args, sim.model, out))
            if rec is not None:
                hook, rate, still = rec.frame, float(args.fps) / float(args.speedup), rec.still
        result = run_mission(world, landmarks, cfg, args.seed, progress=not args.no_progress,
                             frame_hook=hook, frame_rate_hz=rate, map_name=map_name, sim=sim,
                             station_hook=still, observers=observers)
    write_mission(result, out)
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_mission_options(parser)
    parser.add_argument("--map", required=True, help="map file written by twin map/compare")
    parser.add_argument("--map-source", choices=("initial", "optimized"), default="optimized",
                        help="which map of the file (default optimized)")


def run(args: argparse.Namespace) -> int:
    from twin.mission.report import station_table
    from twin.tools.mapfile import load_map

    world = load_world_checked(args)
    landmarks = load_map(args.map, args.map_source)
    cfg = mission_config(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag = Path(args.bag) if args.bag else None
    if bag is not None and bag.exists():
        raise InputError("--bag", str(bag), "a directory that does not exist yet")
    result = run_one(args, world, landmarks, cfg, out, args.map_source, video=True, bag=bag)
    print(station_table(result))
    print(f"wrote {out}/stations.csv, summary.json, traj_est.tum, traj_truth.tum")
    if bag is not None:
        print(f"wrote bag {bag}")
    return 0
