"""``run_mission``: drive the stations on the estimate, measure, print, record.

Assembles the parts (:mod:`~twin.mission.plant` the simulated robot, :mod:`~twin.mission.
estimator` its belief, :mod:`~twin.mission.closed_loop` the two wired together, the behaviours
:mod:`~twin.mission.drive`, :mod:`~twin.mission.settle`, :mod:`~twin.mission.printer`, and the
pure :mod:`~twin.robot.policy`), takes the initial fix and runs :func:`~twin.mission.station.
run_station` per station. The run is deterministic from its seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.core.map_store import MapStore
from twin.core.slam.refiner import MapRefiner, RefineConfig
from twin.core.survey import Survey
from twin.mission.asbuilt import measure_asbuilt, measure_unit
from twin.mission.checkpoint import MissionRun, save_checkpoint
from twin.mission.closed_loop import ClosedLoop
from twin.mission.config import MissionConfig
from twin.mission.drive import Driver
from twin.mission.faults import MissionFaults
from twin.mission.mapping_lap import mapping_lap
from twin.mission.plant import Plant
from twin.mission.printer import Printer
from twin.mission.results import MissionResult
from twin.mission.station import run_station
from twin.robot.estimator import Estimator, robot_map
from twin.robot.monitor import MissionMonitor
from twin.robot.observer import MissionObserver
from twin.robot.policy import StationPolicy, arrival_limits, print_tolerance_m
from twin.sim.faults import FaultSchedule
from twin.sim.simulation import Simulation
from twin.sim.stepping import Stepper, mj_stepper
from twin.world.localization import localizer_config
from twin.world.schema import World


def mission_world(world: World, config: MissionConfig) -> World:
    """The world with the mission's scanner overrides (beams per scan)."""
    if config.samples is None:
        return world
    return replace(world, scanner=replace(world.scanner, samples=int(config.samples)))


def mission_estimator(world: World, store: MapStore, config: MissionConfig,
                      sim: Simulation, survey: Survey | None = None) -> Estimator:
    """The robot's estimator on the map of ``store`` and these scanners (refining the map
    from its ``survey`` when ``config.refine_map``)."""
    loc = localizer_config(world, store.landmarks, config.repeat_count,
                           config.estimator.localizer)
    loc = replace(loc, bias=sim.considered_bias(loc.bias))
    est = Estimator(store, sim.extrinsics(), replace(config.estimator, localizer=loc))
    if config.refine_map:
        if survey is None:
            raise ValueError("refine_map needs the map's survey (a map file from `twin map`)")
        est.refiner = MapRefiner(survey, store.landmarks, config.estimator.ekf,
                                 RefineConfig(bias=loc.bias))
    return est


class MissionFailed(Exception):
    """A mission that stopped before its last station. ``result`` holds what it has (the
    stations so far, the trajectories, ``status`` "failed" and the reason); the cause is
    chained (``__cause__``) for the traceback log."""

    def __init__(self, reason: str, result: MissionResult) -> None:
        super().__init__(reason)
        self.reason = reason
        self.result = result


def _assemble(world: World, landmarks: LandmarkMap, config: MissionConfig, seed: int,
              map_name: str, sim: Simulation, stepper: Stepper, clock: Callable[[], float],
              *, survey: Survey | None = None) -> MissionRun:
    plant = Plant(sim, config.control_hz, config.odometry, config.gyro, seed, stepper, clock)
    store = robot_map(landmarks, config.estimator)  # the one owner of the robot's map
    loop = ClosedLoop(plant, mission_estimator(world, store, config, sim, survey),
                      config.repeat_count, config.traj_hz)
    scan_hz = config.scan_hz_driving or world.scanner.rate_hz
    clearance = world.robot.clearance_m if config.clearance_m is None else config.clearance_m
    arr = config.arrival
    driver = Driver(loop, world, config.controller, scan_hz, grid_m=config.grid_m,
                    clearance_m=clearance, timeout_s=config.drive_timeout_s,
                    pos_tol_m=arr.pos_tol_m, yaw_tol_rad=arr.yaw_tol_rad)
    printer = Printer(loop, world, config)
    faults = MissionFaults(FaultSchedule.of(sim), sim, loop) if world.faults else None
    order = config.station_order or tuple(s.id for s in world.stations)
    extr = sim.extrinsics()
    monitor = MissionMonitor(store, [e.T_base_scanner for e in extr],
                             loop.estimator.config.localizer.detection.min_range_m,
                             [e.name for e in extr], world.robot.footprint_m)
    return MissionRun(world, landmarks, config, seed, map_name, plant, loop, driver, printer,
                      faults, monitor, [world.station(sid) for sid in order])


def _result(run: MissionRun, wall_s: float, reason: str = "") -> MissionResult:
    plant, loop, k = run.plant, run.loop, run.plant.counters
    by_unit = {r.unit: r.id for r in run.results if r.printed or r.print_failed}
    return MissionResult(
        world=run.world.name, map_name=run.map_name, seed=run.seed,
        stations=tuple(run.results),
        traj_est=np.array(loop.traj_est, float).reshape(-1, 4),
        traj_truth=np.array(loop.traj_truth, float).reshape(-1, 4), sim_s=plant.time_s,
        wall_s=wall_s, n_physics_steps=k.n_steps, n_scans=k.n_scans,
        n_control_ticks=k.n_ticks, n_collisions=k.n_collide,
        n_arm_contact_ticks=k.n_arm_contact, physics_wall_s=k.physics_wall_s,
        scan_wall_s=k.scan_wall_s,
        faults=run.faults.all_events() if run.faults is not None else (),
        monitor=run.monitor.faults(), status="failed" if reason else "done", reason=reason,
        asbuilt=measure_asbuilt(run.world, plant.sim.walls, by_unit, run.config.layers),
        refinement=(None if loop.estimator.refiner is None
                    else loop.estimator.refiner.result()))


def failure_reason(run: MissionRun, exc: BaseException) -> str:
    """One line: where the mission stopped and why."""
    where = run.next_station or "the end"
    what = ("interrupted" if isinstance(exc, KeyboardInterrupt)
            else f"{type(exc).__name__}: {exc}")
    return " ".join(f"stopped before finishing {where} (sim t = {run.plant.time_s:.1f} s): "
                    f"{what}".split())


def _initial_fix(run: MissionRun) -> None:
    """Global localization on a repeated measurement at the start pose."""
    loop, cfg = run.loop, run.config
    for uid in cfg.preprinted_units:
        run.plant.set_wall_layers(uid, None)  # fully printed
        run.driver.printed_units.append(uid)
    if not cfg.start_at_home:
        first = run.stations[0]
        run.plant.place_base((first.xy[0], first.xy[1], first.yaw_rad))
    for _ in range(cfg.repeat_count):
        loop.tick(run.driver.scan_hz, np.zeros(3))
    est0 = loop.measure(use_prior=False)
    if est0.status in ("lost", "ambiguous"):
        raise RuntimeError(f"no initial fix at the start pose: {est0.status}")
    loop.reset_to(est0, "", "global")


def _observe(run: MissionRun, observers: Sequence[MissionObserver]) -> None:
    """Register the mission's observers in its one list: the caller's, then the fault
    schedule (so a frame rendered at a tick shows the site before that tick's faults)."""
    run.plant.observers[:] = [*observers, *([run.faults] if run.faults is not None else [])]


def _serve(run: MissionRun, progress: bool, clock: Callable[[], float],
           checkpoint_dir: Path | None) -> MissionResult:
    """The stations not served yet, one by one (checkpoint after each); a failure anywhere
    becomes :class:`MissionFailed` with what the run has."""
    wall_before, wall0 = run.wall_s, clock()
    loop, plant = run.loop, run.plant
    bar = None
    try:
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(run.stations), initial=len(run.results), desc="mission",
                       unit="station")
        integrity = loop.estimator.config.localizer.integrity
        while run.next_station:
            st = run.stations[len(run.results)]
            if bar is not None:
                bar.set_postfix_str(f"{st.id} sim {plant.time_s:.0f}s")
            policy = StationPolicy(arrival_limits(run.config.arrival, run.world, st), integrity,
                                   print_tolerance_m(run.config.print_tolerance_m, run.world, st))
            for o in loop.observers:
                o.on_station_start(plant.time_s, st.id)
            res = run_station(loop, run.driver, run.printer, policy, st, run.config.settle_s,
                              run.driver.scan_hz, run.monitor)
            if run.faults is not None:
                res = replace(res, faults=run.faults.since_last())
            qa = (measure_unit(run.world, plant.sim.walls, st.unit, st.id, run.config.layers)
                  if res.printed or res.print_failed else None)  # QA of the unit just printed
            if qa is not None:
                res = replace(res, asbuilt_mean_dev_m=qa.mean_dev_m,
                              asbuilt_max_dev_m=qa.max_dev_m)
            run.results.append(res)
            if checkpoint_dir is not None:
                run.wall_s = wall_before + clock() - wall0
                save_checkpoint(run, checkpoint_dir)
            for o in loop.observers:
                o.on_station_end(plant.time_s, st.id)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.set_postfix_str(f"done sim {plant.time_s:.0f}s")
        return _result(run, wall_before + clock() - wall0)
    except (Exception, KeyboardInterrupt) as exc:
        reason = failure_reason(run, exc)
        raise MissionFailed(reason, _result(run, wall_before + clock() - wall0, reason)) \
            from exc
    finally:
        if bar is not None:
            bar.close()


def run_mission(world: World, landmarks: LandmarkMap, config: MissionConfig, seed: int, *,
                progress: bool = True, map_name: str = "", sim: Simulation | None = None,
                observers: Sequence[MissionObserver] = (), stepper: Stepper = mj_stepper,
                clock: Callable[[], float] = time.perf_counter,
                checkpoint_dir: Path | None = None, survey: Survey | None = None
                ) -> MissionResult:
    """Drive every station on the estimate, measure, print (or skip), and report.

    ``observers`` hear the run's lifecycle events, in this order
    (:class:`~twin.robot.observer.MissionObserver`: start, ticks, odometry, truth, scans,
    estimates, fixes, station events, station start/end, model changes, end; a video's frames
    and stills, a bag recorder, a benchmark's replay).
    ``sim``: an existing :class:`Simulation` of ``mission_world(world, config)`` to run in
    (e.g. one a video recorder renders); it is reset, and left open. By default one is made and
    closed. ``stepper`` advances physics (default ``mujoco.mj_step``), ``clock`` is the wall
    clock of the timing figures: both injectable for benchmarks and tests.
    ``checkpoint_dir``: a checkpoint (:mod:`~twin.mission.checkpoint`) is written there after
    the initial fix and after every station, for :func:`resume_mission`. ``survey``: the
    map's survey, which ``config.refine_map`` refines the map from (online map refinement,
    :mod:`twin.core.slam.refiner`).

    Any failure (an exception, Ctrl-C, MuJoCo instability) raises :class:`MissionFailed`
    carrying the result so far.
    """
    wall0 = clock()
    world = mission_world(world, config)
    own = sim is None
    sim = Simulation(world) if sim is None else sim
    run = _assemble(world, landmarks, config, seed, map_name, sim, stepper, clock,
                    survey=survey)
    plant = run.plant
    _observe(run, observers)
    for o in plant.observers:
        o.on_mission_start(plant.time_s, landmarks, sim.extrinsics())
    try:
        try:
            _initial_fix(run)
            if config.mapping_lap:
                mapping_lap(run)
            run.wall_s = clock() - wall0
            if checkpoint_dir is not None:
                save_checkpoint(run, checkpoint_dir)
        except (Exception, KeyboardInterrupt) as exc:
            reason = failure_reason(run, exc)
            raise MissionFailed(reason, _result(run, clock() - wall0, reason)) from exc
        return _serve(run, progress, clock, checkpoint_dir)
    finally:
        for o in plant.observers:
            o.on_mission_end(plant.time_s)
        if own:
            sim.close()


def resume_mission(run: MissionRun, *, progress: bool = True,
                   observers: Sequence[MissionObserver] = (),
                   clock: Callable[[], float] = time.perf_counter,
                   checkpoint_dir: Path | None = None) -> MissionResult:
    """Continue a mission from a checkpoint (:func:`~twin.mission.checkpoint.load_checkpoint`)
    at its next station, with ``observers`` (no recorders: they hear no mission start); the
    result is the whole mission's."""
    run.plant.clock = clock
    _observe(run, observers)
    try:
        return _serve(run, progress, clock, checkpoint_dir)
    finally:
        run.plant.sim.close()
