"""``run_mission``: drive the stations on the estimate, measure, print, record.

Assembles the parts (:mod:`~twin.mission.plant` the simulated robot, :mod:`~twin.mission.
estimator` its belief, :mod:`~twin.mission.closed_loop` the two wired together, the behaviours
:mod:`~twin.mission.drive`, :mod:`~twin.mission.settle`, :mod:`~twin.mission.printer`, and the
pure :mod:`~twin.mission.policy`), takes the initial fix and runs :func:`~twin.mission.station.
run_station` per station. The run is deterministic from its seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.mission.asbuilt import measure_asbuilt, measure_unit
from twin.mission.checkpoint import MissionRun, save_checkpoint
from twin.mission.closed_loop import ClosedLoop
from twin.mission.config import MissionConfig
from twin.mission.drive import Driver
from twin.mission.estimator import Estimator
from twin.mission.faults import MissionFaults
from twin.mission.monitor import MissionMonitor
from twin.mission.observer import MissionObserver
from twin.mission.plant import ModelChange, Plant, Stepper, mj_stepper
from twin.mission.policy import StationPolicy, arrival_limits
from twin.mission.printer import Printer
from twin.mission.results import MissionResult
from twin.mission.station import run_station
from twin.sim.faults import FaultSchedule
from twin.sim.simulation import Simulation
from twin.world.localization import localizer_config
from twin.world.schema import World

FrameHook = Callable[[Simulation, float], None]


def mission_world(world: World, config: MissionConfig) -> World:
    """The world with the mission's scanner overrides (beams per scan)."""
    if config.samples is None:
        return world
    return replace(world, scanner=replace(world.scanner, samples=int(config.samples)))


def mission_estimator(world: World, landmarks: LandmarkMap, config: MissionConfig,
                      sim: Simulation) -> Estimator:
    """The robot's estimator on this map and these scanners."""
    loc = localizer_config(world, landmarks, config.repeat_count, config.estimator.localizer)
    loc = replace(loc, bias=sim.considered_bias(loc.bias))
    return Estimator(landmarks, sim.extrinsics(), replace(config.estimator, localizer=loc))


def _frame_hook(fn: FrameHook, rate_hz: float) -> Callable[[Plant, float], None]:
    period, nxt = 1.0 / rate_hz, [0.0]

    def hook(plant: Plant, t: float) -> None:
        if t + 1e-9 >= nxt[0]:
            fn(plant.sim, t)
            nxt[0] += period
    return hook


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
              observers: Sequence[MissionObserver]) -> MissionRun:
    plant = Plant(sim, config.control_hz, config.odometry, config.gyro, seed, stepper, clock)
    loop = ClosedLoop(plant, mission_estimator(world, landmarks, config, sim),
                      config.repeat_count, config.traj_hz, observers)
    scan_hz = config.scan_hz_driving or world.scanner.rate_hz
    clearance = world.robot.clearance_m if config.clearance_m is None else config.clearance_m
    arr = config.arrival
    driver = Driver(loop, world, config.controller, scan_hz, config.grid_m, clearance,
                    config.drive_timeout_s, arr.pos_tol_m, arr.yaw_tol_rad)
    printer = Printer(loop, world, config)
    faults = MissionFaults(FaultSchedule.of(sim), loop.event) if world.faults else None
    order = config.station_order or tuple(s.id for s in world.stations)
    extr = sim.extrinsics()
    monitor = MissionMonitor(landmarks, [e.T_base_scanner for e in extr],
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
        asbuilt=measure_asbuilt(run.world, plant.sim.walls, by_unit))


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


def _serve(run: MissionRun, progress: bool, clock: Callable[[], float],
           station_hook: Callable[[Simulation, str], object] | None,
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
            policy = StationPolicy(arrival_limits(run.config.arrival, run.world, st), integrity)
            if run.faults is not None:
                run.faults.station = st.id
            res = run_station(loop, run.driver, run.printer, policy, st, run.config.settle_s,
                              run.driver.scan_hz, run.monitor)
            if run.faults is not None:
                res = replace(res, faults=run.faults.since_last())
            qa = (measure_unit(run.world, plant.sim.walls, st.unit, st.id)
                  if res.printed or res.print_failed else None)  # QA of the unit just printed
            if qa is not None:
                res = replace(res, asbuilt_mean_dev_m=qa.mean_dev_m,
                              asbuilt_max_dev_m=qa.max_dev_m)
            run.results.append(res)
            if checkpoint_dir is not None:
                run.wall_s = wall_before + clock() - wall0
                save_checkpoint(run, checkpoint_dir)
            if station_hook is not None:
                station_hook(plant.sim, st.id)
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


def run_mission(world: World, landmarks: LandmarkMap, config: MissionConfig, seed: int,
                progress: bool = True, frame_hook: FrameHook | None = None,
                frame_rate_hz: float = 0.0, map_name: str = "",
                sim: Simulation | None = None,
                station_hook: Callable[[Simulation, str], object] | None = None,
                observers: Sequence[MissionObserver] = (),
                stepper: Stepper = mj_stepper,
                clock: Callable[[], float] = time.perf_counter,
                change_listeners: Sequence[Callable[[ModelChange], None]] = (),
                checkpoint_dir: Path | None = None) -> MissionResult:
    """Drive every station on the estimate, measure, print (or skip), and report.

    ``frame_hook(sim, t)`` is called every ``1 / frame_rate_hz`` simulated seconds;
    ``station_hook(sim, station_id)`` once a station is done (printed or skipped); each
    ``observers`` entry hears the run (:class:`~twin.mission.observer.MissionObserver`).
    ``sim``: an existing :class:`Simulation` of ``mission_world(world, config)`` to run in
    (e.g. one a video recorder renders); it is reset, and left open. By default one is made and
    closed. ``stepper`` advances physics (default ``mujoco.mj_step``), ``clock`` is the wall
    clock of the timing figures: both injectable for benchmarks and tests;
    ``change_listeners`` hear every change the mission makes to the model (walls, legs).
    ``checkpoint_dir``: a checkpoint (:mod:`~twin.mission.checkpoint`) is written there after
    the initial fix and after every station, for :func:`resume_mission`.

    Any failure (an exception, Ctrl-C, MuJoCo instability) raises :class:`MissionFailed`
    carrying the result so far.
    """
    wall0 = clock()
    world = mission_world(world, config)
    own = sim is None
    sim = Simulation(world) if sim is None else sim
    run = _assemble(world, landmarks, config, seed, map_name, sim, stepper, clock, observers)
    plant = run.plant
    plant.change_listeners.extend(change_listeners)
    if frame_hook is not None and frame_rate_hz > 0:
        plant.hooks.append(_frame_hook(frame_hook, frame_rate_hz))
    if run.faults is not None:
        plant.hooks.append(run.faults.hook)
    for o in observers:
        o.on_start(plant.time_s, landmarks, sim.extrinsics())
    try:
        try:
            _initial_fix(run)
            run.wall_s = clock() - wall0
            if checkpoint_dir is not None:
                save_checkpoint(run, checkpoint_dir)
        except (Exception, KeyboardInterrupt) as exc:
            reason = failure_reason(run, exc)
            raise MissionFailed(reason, _result(run, clock() - wall0, reason)) from exc
        return _serve(run, progress, clock, station_hook, checkpoint_dir)
    finally:
        for o in observers:
            o.on_finish(plant.time_s)
        if own:
            sim.close()


def resume_mission(run: MissionRun, progress: bool = True,
                   station_hook: Callable[[Simulation, str], object] | None = None,
                   clock: Callable[[], float] = time.perf_counter,
                   checkpoint_dir: Path | None = None) -> MissionResult:
    """Continue a mission from a checkpoint (:func:`~twin.mission.checkpoint.load_checkpoint`)
    at its next station, without recorders; the result is the whole mission's."""
    run.plant.clock = clock
    if run.faults is not None:
        run.plant.hooks.append(run.faults.hook)
    try:
        return _serve(run, progress, clock, station_hook, checkpoint_dir)
    finally:
        run.plant.sim.close()
