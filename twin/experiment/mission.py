"""One closed-loop mission as a library call: the options of ``twin run`` / ``twin compare``
checked against the world, the mission run (with the video and bag recorders when asked) and
its report written (:func:`run_map_mission`), or a checkpointed run resumed
(:func:`resume_run`). The CLI (:mod:`twin.cli.run`) only parses the options and prints.
"""

from __future__ import annotations

import contextlib
import json
import traceback
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twin.errors import InputError, RunFailed

if TYPE_CHECKING:
    from twin.core.landmarks import LandmarkMap
    from twin.core.mapping import MapResult
    from twin.core.slam.refiner import Refinement
    from twin.mission.checkpoint import MissionRun
    from twin.mission.config import MissionConfig
    from twin.mission.results import MissionResult
    from twin.mission.video import VideoRecorder
    from twin.robot.observer import MissionObserver
    from twin.sim.render import SceneModel
    from twin.tools.mapfile import MapFile
    from twin.world import World

Log = Callable[[str], None]


#: DIR/map_start.yaml: the map file a refining run (``--refine-map``) started from
START_MAP = "map_start.yaml"


def _quiet(_: str) -> None:
    return None


@dataclass(frozen=True)
class MissionOptions:
    """The options of one mission (``twin run`` / ``twin compare`` flags, same names)."""

    world: str
    out: str
    seed: int = 0
    fast: bool = False
    samples: int | None = None
    scan_rate: float | None = None
    layers: int | None = None
    stations: str | None = None
    no_progress: bool = False
    calibration: str | None = None
    video: bool = False
    fps: float = 25.0
    speedup: float = 40.0
    width: int = 960
    height: int = 540
    camera: str = "perspective"
    stills: str = ""
    bag: str | None = None
    bag_epoch: str | None = None
    refine_map: bool = False
    mapping_lap: bool = False

    @classmethod
    def of(cls, options: Mapping[str, Any]) -> MissionOptions:
        """The mission's options out of a command's (``vars(args)``; others are ignored)."""
        return cls(**{f.name: options[f.name] for f in fields(cls) if f.name in options})


def load_world_checked(opts: MissionOptions) -> World:
    """The world with the scanner overrides, every option checked before anything is written."""
    from twin.experiment.checks import station_list
    from twin.tools.outpaths import check_out_dir
    from twin.world import load_world
    from twin.world.scanners import with_scanner_overrides

    check_out_dir(Path(opts.out))
    world = load_world(opts.world)
    station_list(world, opts.stations)
    # --samples and --scan-rate obey the world file's scanner rules (R2000 limits), one check.
    world = with_scanner_overrides(world, {"samples": opts.samples, "rate_hz": opts.scan_rate},
                                   {"samples": "--samples", "rate_hz": "--scan-rate"})
    if opts.calibration is not None:  # bad file: fail before anything is written
        from twin.tools.calfile import load_calibration_for

        load_calibration_for(opts.calibration, world.robot.scanners)
    return world


def mission_config(opts: MissionOptions, world: World) -> MissionConfig:
    """The mission configuration of the options (``world`` from :func:`load_world_checked`)."""
    from twin.experiment.checks import check_video_options, station_list
    from twin.mission.config import MissionConfig

    if opts.layers is not None and opts.layers < 1:
        raise InputError("--layers", "N", f"at least one layer, got {opts.layers}")
    for name in ("fps", "speedup"):
        if not getattr(opts, name) > 0:
            raise InputError(f"--{name}", "X", f"a positive number, got {getattr(opts, name)}")
    if not (16 <= opts.width <= 4096 and 16 <= opts.height <= 4096):
        raise InputError("--width/--height", f"{opts.width}x{opts.height}", "16..4096 pixels")
    order = station_list(world, opts.stations)
    check_video_options(world, bool(opts.video), opts.camera, opts.stills)
    return MissionConfig(fast_print=bool(opts.fast), samples=opts.samples, layers=opts.layers,
                         scan_hz_driving=opts.scan_rate, station_order=order,
                         refine_map=bool(opts.refine_map) or bool(opts.mapping_lap),
                         mapping_lap=bool(opts.mapping_lap))


@contextlib.contextmanager
def recorder(opts: MissionOptions, sim_model: SceneModel, out_dir: Path,
             world: World | None = None, cfg: MissionConfig | None = None
             ) -> Iterator[VideoRecorder | None]:
    """The ``VideoRecorder`` when ``video`` is on, else None; with ``world`` and ``cfg`` its
    frames carry the mission's status (``rec.status``, an observer of the mission)."""
    if not opts.video:
        yield None
        return
    from twin.mission.video import VideoRecorder
    from twin.mission.video_status import MissionStatus

    path = out_dir / "renders" / "mission.mp4"
    path.parent.mkdir(parents=True, exist_ok=True)
    stills = [s.strip() for s in opts.stills.split(",") if s.strip()]
    status = None
    if world is not None and cfg is not None:
        order = cfg.station_order or tuple(s.id for s in world.stations)
        status = MissionStatus(order, world.scanner.height_m)
    rec = VideoRecorder(sim_model, path, opts.fps, opts.width, opts.height, opts.camera,
                        stills_dir=out_dir / "renders", still_stations=stills, status=status)
    with rec as r:
        yield r


def bag_observers(bag: Path | None, world: World, cfg: MissionConfig,
                  epoch: str | None = None) -> list[MissionObserver]:
    """The ROS bag recorder of ``--bag`` (checked before the mission starts); ``epoch``: the
    ``--bag-epoch`` text."""
    if bag is None:
        if epoch is not None:
            raise InputError("--bag-epoch", epoch, "--bag DIR with it")
        return []
    if bag.exists():
        raise InputError("--bag", str(bag), "a directory that does not exist yet")
    try:
        from twin.mission.bag import mission_recorder
    except ModuleNotFoundError as exc:
        raise InputError("--bag", str(bag), f"the ros extra installed ({exc.name} missing: "
                         "pip install -e '.[ros]')") from None
    from twin.mission.loop import mission_world
    from twin.ros.conventions import epoch_ns

    try:
        start_ns = 0 if epoch is None else epoch_ns(epoch)
    except ValueError as exc:
        raise InputError("--bag-epoch", epoch or "", f"an ISO 8601 UTC time such as "
                         f"2026-12-22T10:00:00Z ({exc})") from None
    return [mission_recorder(bag, mission_world(world, cfg), cfg, start_ns)]


def mission_report(out: Path, mission: Callable[[], MissionResult]) -> MissionResult:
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


def run_map_mission(opts: MissionOptions, world: World, landmarks: LandmarkMap,
                    cfg: MissionConfig, out: Path, map_name: str, *, video: bool,
                    bag: Path | None = None, threads: bool = True, log: Log = _quiet,
                    base: MapResult | MapFile | None = None) -> MissionResult:
    """Run a mission (with the video recorder when ``video`` and ``opts.video``, and the bag
    recorder with ``bag``) and write its report to ``out``; the video's summary goes to
    ``log``. ``threads=False``: the scanners cast on the calling thread (a ``--runs`` worker:
    the workers already fill the cores, :func:`twin.sweep.executor.cast_threads`).
    ``base``: the survey result or map file ``landmarks`` came from; with
    ``cfg.refine_map`` its survey refines the map online, and ``out`` gets the refined map
    (:mod:`twin.tools.refinement`; the keys in ``summary.json``)."""
    from twin.mission.loop import mission_world, run_mission
    from twin.sim.simulation import Simulation

    rec = None
    observers = bag_observers(bag, world, cfg, opts.bag_epoch)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.refine_map and base is not None:  # what a resumed run refines from (--resume)
        from twin.tools.mapfile import write_map

        write_map(out / START_MAP, base, {r.id: r.diameter_m for r in world.reflectors})
    with contextlib.ExitStack() as stack:
        sim = None
        if opts.calibration is not None:
            from twin.sim.calibrated import CalibratedSimulation
            from twin.tools.calfile import load_calibration_for

            cal = load_calibration_for(opts.calibration, world.robot.scanners)
            sim = stack.enter_context(CalibratedSimulation(mission_world(world, cfg), cal))
        if sim is None and not threads:
            sim = stack.enter_context(Simulation(mission_world(world, cfg), threads=False))
        if video and opts.video:
            if sim is None:
                sim = stack.enter_context(Simulation(mission_world(world, cfg)))
            rec = stack.enter_context(recorder(opts, sim.view_model, out, world, cfg))
            if rec is not None:
                from twin.mission.frames import FrameObserver

                rate = float(opts.fps) / float(opts.speedup)
                observers.append(FrameObserver(sim, rec.frame, rate, rec.still))
                if rec.status is not None:  # always with world and cfg given
                    observers.append(rec.status)
        result = mission_report(out, lambda: run_mission(
            world, landmarks, cfg, opts.seed, progress=not opts.no_progress,
            map_name=map_name, sim=sim, observers=observers, checkpoint_dir=out,
            survey=None if base is None else base.survey()))
        if result.refinement is not None and base is not None:
            write_refinement_summary(out, result.refinement, base, landmarks, world)
    if rec is not None:
        log(rec.summary())
    return result


def resume_run(out: Path, progress: bool = True, log: Log = _quiet) -> MissionResult:
    """Continue the checkpointed run in ``out`` (``twin run --resume``); ``log`` hears where."""
    from twin.mission.checkpoint import load_checkpoint
    from twin.mission.loop import resume_mission

    run: MissionRun = load_checkpoint(out)
    log(f"resuming {run.world.name} ({run.map_name} map, seed {run.seed}) at "
        f"{run.next_station or 'the end'}: {len(run.results)} of {len(run.stations)} "
        "stations done")
    result = mission_report(out, lambda: resume_mission(run, progress=progress,
                                                        checkpoint_dir=out))
    if result.refinement is not None and (out / START_MAP).is_file():
        from twin.tools.mapfile import load_map_file

        write_refinement_summary(out, result.refinement, load_map_file(out / START_MAP),
                                 run.landmarks, run.world)
    return result


def write_refinement_summary(out: Path, ref: Refinement, base: MapResult | MapFile,
                             start: LandmarkMap, world: World) -> dict[str, Any]:
    """The refined map's files under ``out`` and its keys added to ``out/summary.json``."""
    from twin.tools.refinement import write_refinement
    from twin.tools.scanfile import write_json_atomic

    keys = write_refinement(out, ref, base, start, {r.id: r.xy for r in world.reflectors})
    doc = json.loads((out / "summary.json").read_text())
    doc.update(keys)
    write_json_atomic(out / "summary.json", doc)
    return keys
