"""The closed loop: drive the stations on the estimate, measure, print, record.

Per control tick (``MissionConfig.control_hz``): the controller turns the ESTIMATE into a body
twist, the plant applies it (``drive``), physics advances ``nstep`` steps in one
``mj_step(nstep)`` call, the sensor models read the true motion (odometry, gyro), the EKF
predicts, and when a scan is due both scanners are cast and fused. The truth is read only by
the plant, the sensor models, the printed-wall placement and the report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import PoseEstimate
from twin.core.scan import Scan
from twin.mission.config import MissionConfig
from twin.mission.controller import BaseController, ControllerConfig
from twin.mission.drive import apply_body_twist, true_body_velocity
from twin.mission.estimator import Estimator, EstimatorConfig, configured
from twin.mission.observer import MissionObserver
from twin.mission.planner import (
    GridPlanner,
    Obstacle,
    PlanningError,
    box_obstacle,
    polyline_obstacle,
)
from twin.mission.printing import ArmIK, a1_towards, placement_error_m, plan_print, print_offset
from twin.mission.results import MissionResult, StationResult
from twin.mission.sensors import OdometrySensor
from twin.sim import legs
from twin.sim.simulation import Simulation
from twin.world.schema import Station, World

FloatArray = NDArray[np.float64]
FrameHook = Callable[[Simulation, float], None]
CLEAR_ABOVE_M = 1.2  # approach the print path from above the walls (1 m high)
SERVO_LEAD_S = 0.01  # arm servos: kv / kp (models/robot README): velocity feed-forward


def mission_world(world: World, config: MissionConfig) -> World:
    """The world with the mission's scanner overrides (beams per scan)."""
    if config.samples is None:
        return world
    return replace(world, scanner=replace(world.scanner, samples=int(config.samples)))


def _distinct(points: FloatArray, radius_m: float = 0.25) -> int:
    """Number of distinct positions among base-frame detection centres."""
    reps: list[FloatArray] = []
    for p in points:
        if all(float(np.linalg.norm(p - r)) > radius_m for r in reps):
            reps.append(p)
    return len(reps)


class _Mission:
    def __init__(self, world: World, landmarks: LandmarkMap, config: MissionConfig, seed: int,
                 frame_hook: FrameHook | None, frame_rate_hz: float,
                 sim: Simulation | None = None) -> None:
        self.world = world
        self.cfg = config
        ss = np.random.SeedSequence(seed)
        r_scan, r_odom, r_gyro = (np.random.default_rng(s) for s in ss.spawn(3))
        self.rng_scan = r_scan
        self.sim = Simulation(world) if sim is None else sim
        m = self.sim.model
        self.nstep = max(1, int(round(1.0 / (config.control_hz * m.opt.timestep))))
        self.dt = self.nstep * m.opt.timestep
        self.scan_hz_drive = config.scan_hz_driving or world.scanner.rate_hz
        self.sensor = OdometrySensor(config.odometry, config.gyro, r_odom, r_gyro)
        self.sim.reset("home")
        self.q_stow = self.sim.data.qpos[self.sim.arm_qpos].copy()
        self.q_ready = np.asarray(m.keyframe("print_ready").qpos, float)[self.sim.arm_qpos]
        ecfg = configured(landmarks, world.scanner.range_sigma_m, config.repeat_count,
                          EstimatorConfig(map_sigma_m=config.map_sigma_m))
        self.est = Estimator(landmarks, self.sim.extrinsics(), ecfg)
        self.ctrl = BaseController(ControllerConfig(
            config.max_speed_m_s, config.max_accel_m_s2, config.max_yaw_rate_rad_s,
            config.max_yaw_accel_rad_s2, config.lookahead_m, config.gain_pos_1_s,
            config.gain_yaw_1_s))
        self.clearance = world.robot.clearance_m if config.clearance_m is None \
            else config.clearance_m
        self.frame_hook = frame_hook
        self.frame_dt = 1.0 / frame_rate_hz if (frame_hook and frame_rate_hz > 0) else math.inf
        self.next_frame = 0.0 if math.isfinite(self.frame_dt) else math.inf
        self.next_scan = 0.0
        self.next_traj = 0.0
        self.traj_est: list[tuple[float, float, float, float]] = []
        self.traj_truth: list[tuple[float, float, float, float]] = []
        self.recent: list[Scan] = []
        self.n_steps = self.n_scans = self.n_ticks = self.n_collide = 0
        self.printed_units: list[str] = []
        self.hold: FloatArray | None = None
        self.n_arm_contact = 0
        self._v_last: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._v_last_t = -1.0
        self.t_physics = self.t_scans = 0.0  # wall time in mj_step and in the ray casts
        for uid in config.preprinted_units:
            self.sim.walls.set_layers(uid, world.walls.n_layers)
            self.printed_units.append(uid)
        self.nozzle = m.site("nozzle_site").id
        self.observers: Sequence[MissionObserver] = ()

    # -- one control tick ---------------------------------------------------------------
    def tick(self, scan_hz: float, twist: FloatArray | None = None,
             arm: tuple[FloatArray, FloatArray] | None = None) -> None:
        sim = self.sim
        if twist is not None:
            apply_body_twist(sim, twist)
        if arm is not None:
            q, dq = arm
            sim.data.ctrl[sim.arm_actuators] = q + SERVO_LEAD_S * dq
        # the wheels' velocity at the start of this tick is where the last tick left it,
        # unless the base was placed in between (reset, teleport, legs)
        data = sim.data
        v0 = self._v_last if self._v_last_t == float(data.time) else true_body_velocity(sim)
        c0 = time.perf_counter()
        mujoco.mj_step(sim.model, data, nstep=self.nstep)
        self.t_physics += time.perf_counter() - c0
        self.n_steps += self.nstep
        self.n_ticks += 1
        if data.ncon:
            if self.hold is None:
                self.n_collide += 1
            else:
                self.n_arm_contact += 1
        v1 = true_body_velocity(sim)
        t = float(data.time)
        self._v_last, self._v_last_t = v1, t
        vxy, wz = self.sensor.measure((0.5 * (v0[0] + v1[0]), 0.5 * (v0[1] + v1[1]),
                                       0.5 * (v0[2] + v1[2])), self.dt)
        self.est.predict(vxy, wz, self.dt)
        if self.observers:
            tr = sim.base_pose()
            for o in self.observers:
                o.on_odometry(t, vxy, wz, self.dt)
                o.on_truth(t, tr)
        if t + 1e-9 >= self.next_scan:
            c0 = time.perf_counter()
            scans = sim.scan(self.rng_scan)
            self.t_scans += time.perf_counter() - c0
            self.n_scans += 1
            n_acc = self.est.update(scans)
            for o in self.observers:
                o.on_scans(t, scans)
                o.on_estimate(t, self.est.pose, self.est.state.cov,
                              "tracking" if n_acc else "predicted")
            self.recent = (self.recent + list(scans))[-2 * len(scans) * self.cfg.repeat_count:]
            self.next_scan = max(self.next_scan + 1.0 / scan_hz, t - 0.5 * self.dt)
        if t + 1e-9 >= self.next_traj:
            e, tr = self.est.pose, sim.base_pose()
            self.traj_est.append((t, float(e[0]), float(e[1]), float(e[2])))
            self.traj_truth.append((t, float(tr[0]), float(tr[1]), float(tr[2])))
            self.next_traj += 1.0 / self.cfg.traj_hz
        if t + 1e-9 >= self.next_frame and self.frame_hook is not None:
            self.frame_hook(sim, t)
            self.next_frame += self.frame_dt

    # -- planning ------------------------------------------------------------------------
    def planner(self) -> GridPlanner:
        w = self.world
        g = self.cfg.grid_m
        obs: list[Obstacle] = []
        # The robot knows its walls only where it meant to print them (their nominal place):
        # where they really stand differs by its localization error, which the planner's
        # clearance has to absorb. No ground truth here.
        for uid in self.printed_units:
            for p in w.unit(uid).geometry.polylines:
                obs.append(polyline_obstacle(p, 0.5 * w.walls.thickness_m, 0.5 * g))
        for r in w.reflectors:
            obs.append(Obstacle(np.array([r.xy], float), 0.5 * r.diameter_m))
        for o in w.objects:
            if o.shape == "box":
                obs.append(box_obstacle(o.pos[:2], o.size[:2], o.yaw_rad, 0.5 * g))
            else:
                obs.append(Obstacle(np.array([o.pos[:2]], float), float(o.size[0])))
        pts = [np.array(w.plan.origin_xy), np.array(w.plan.origin_xy) + w.plan.size_xy,
               np.array(w.home[:2])] + [np.array(s.xy) for s in w.stations]
        P = np.array(pts)
        m = 0.5 * math.hypot(*w.robot.footprint_m) + 1.0
        lo, hi = P.min(0) - m, P.max(0) + m
        return GridPlanner((lo[0], lo[1], hi[0], hi[1]), obs, w.robot.footprint_m, g)

    # -- driving -------------------------------------------------------------------------
    def _follow(self, waypoints: FloatArray, yaw: float, deadline: float) -> bool:
        cfg = self.cfg
        self.ctrl.set_path(waypoints, yaw)
        goal = waypoints[-1]
        while self.sim.time_s < deadline:
            e = self.est.pose
            if (float(np.linalg.norm(e[:2] - goal)) <= 0.5 * cfg.pos_tol_m
                    and abs(float(wrap_angle(yaw - e[2]))) <= 0.5 * cfg.yaw_tol_rad):
                break
            self.tick(self.scan_hz_drive, self.ctrl.step(e, self.dt))
        else:
            self.ctrl.stop()
            return False
        # stop (decelerate through the controller's limits) then settle
        while float(np.linalg.norm(self.ctrl.cmd)) > 1e-6 and self.sim.time_s < deadline:
            c = self.ctrl.cmd
            lim = cfg.max_accel_m_s2 * self.dt
            n = float(np.linalg.norm(c[:2]))
            c2 = c[:2] * max(0.0, n - lim) / n if n > 0 else c[:2]
            w = float(np.sign(c[2]) * max(0.0, abs(c[2]) - cfg.max_yaw_accel_rad_s2 * self.dt))
            self.ctrl.cmd = np.array([c2[0], c2[1], w])
            self.tick(self.scan_hz_drive, self.ctrl.cmd)
        return True

    def drive_to(self, st: Station) -> str:
        """Drive to a station on the estimate; '' or the reason it failed."""
        cfg = self.cfg
        deadline = self.sim.time_s + cfg.drive_timeout_s
        e = self.est.pose
        planner = self.planner()
        if abs(float(wrap_angle(st.yaw_rad - e[2]))) > cfg.yaw_tol_rad and \
                float(np.linalg.norm(e[:2] - np.array(st.xy))) > 0.3:
            # turn on the spot first (where the swept circle is free), then translate
            if not planner.sweep_free(e[:2], 0.0):
                pass  # turning anyway: recorded as collisions if it bumps
            self._follow(np.array([e[:2], e[:2]]), st.yaw_rad, deadline)
        try:
            path = planner.plan(self.est.pose[:2], st.xy, st.yaw_rad,
                                (self.clearance, 0.5 * self.clearance, 0.0))
        except PlanningError as exc:
            return f"no path: {exc}"
        if not self._follow(path.waypoints, st.yaw_rad, deadline):
            return "drive timeout"
        return ""

    def settle_and_measure(self) -> PoseEstimate:
        cfg = self.cfg
        t_end = self.sim.time_s + cfg.settle_s
        while self.sim.time_s < t_end:
            self.tick(self.scan_hz_drive, np.zeros(3))
        self.recent = []
        n_scanners = len(self.sim.scanners)
        while len(self.recent) < cfg.repeat_count * n_scanners:
            self.tick(self.scan_hz_drive, np.zeros(3))
        return self.est.measure(self.recent[-cfg.repeat_count * n_scanners:])

    # -- printing ----------------------------------------------------------------------
    def print_unit(self, st: Station, T_est: FloatArray) -> tuple[float, float]:
        """Print the station's unit from the believed pose; (placement error, nozzle RMS)."""
        w, cfg, sim = self.world, self.cfg, self.sim
        unit = w.unit(st.unit)
        offset = print_offset(sim.base_pose(), T_est)
        sim.walls.set_offset(unit.id, offset)
        self.printed_units.append(unit.id)
        layers = w.walls.n_layers if cfg.layers is None else min(cfg.layers, w.walls.n_layers)
        ik = ArmIK(sim.model, sim.base_qpos, T_est, self.q_ready)
        arm_xy = np.asarray(w.robot.arm_base_xy_m, float)
        polys = list(unit.geometry.polylines)
        if cfg.fast_print:
            return self._print_fast(unit.id, polys, layers, ik, T_est, arm_xy, offset)
        traj = plan_print(ik, polys, layers, w.walls.layer_height_m, cfg.print_speed_m_s,
                          cfg.ik_spacing_m, sim.data.qpos[sim.arm_qpos].copy(), self.q_ready,
                          self.q_stow, cfg.travel_speed_rad_s, T_est, arm_xy)
        t0 = sim.time_s
        printed_shown = 0.0
        step_m = max(0.05, 0.25 * cfg.print_speed_m_s)  # wall refresh granularity
        err2, n_err = 0.0, 0
        c, s = math.cos(offset[2]), math.sin(offset[2])
        ox, oy = float(offset[0]), float(offset[1])
        t_k, printing, targets = traj.t_list, traj.printing.tolist(), traj.target_world.tolist()
        nozzle_xyz = sim.data.site_xpos[self.nozzle]
        while True:
            t = sim.time_s - t0 + self.dt
            q, dq, printed, k = traj.sample(t)
            self.tick(cfg.scan_hz_printing, self.hold_twist(), arm=(q, dq))
            if printed - printed_shown >= step_m or (t >= traj.duration_s
                                                     and printed > printed_shown):
                sim.walls.set_progress(unit.id, printed)
                printed_shown = printed
            if 0 < k < len(t_k) and printing[k]:  # nozzle against the nominal path, true frame
                a = (t - t_k[k - 1]) / (t_k[k] - t_k[k - 1])
                p0, p1 = targets[k - 1], targets[k]
                px, py, pz = (p0[i] + a * (p1[i] - p0[i]) for i in range(3))
                nx, ny, nz = nozzle_xyz.tolist()
                err2 += ((nx - (c * px - s * py + ox)) ** 2 + (ny - (s * px + c * py + oy)) ** 2
                         + (nz - pz) ** 2)
                n_err += 1
            if t >= traj.duration_s + 0.5:
                break
        sim.walls.set_progress(unit.id, layers * unit.geometry.length_m)
        rms = math.sqrt(err2 / n_err) if n_err else float("nan")
        return placement_error_m(polys, offset), rms

    def _print_fast(self, uid: str, polys: list[FloatArray], layers: int, ik: ArmIK,
                    T_est: FloatArray, arm_xy: FloatArray, offset: FloatArray
                    ) -> tuple[float, float]:
        """Whole layers at once; the arm visits a few IK poses (start, middle, end)."""
        w, cfg, sim = self.world, self.cfg, self.sim
        pts = np.concatenate(polys, axis=0)
        picks = [pts[0], pts[len(pts) // 2], pts[-1]]
        z = 0.5 * w.walls.layer_height_m
        first = np.array([*picks[0], z])
        from twin.core.geometry import inverse, transform_points
        bxy = transform_points(inverse(T_est), picks[0][None])[0]
        q, _, _ = ik.first(first, a1_towards(self.q_ready, bxy, arm_xy))
        poses = [q]
        for p in picks[1:]:
            q, _, _ = ik.solve(np.array([*p, z]), q)
            poses.append(q)
        high, _, _ = ik.solve(np.array([*picks[0], z + CLEAR_ABOVE_M]), poses[0])
        high_end, _, _ = ik.solve(np.array([*picks[-1], z + CLEAR_ABOVE_M]), poses[-1])
        self.move_arm(high)
        zero = np.zeros(6)
        for k in range(layers):
            j = min(len(poses) - 1, k * len(poses) // layers)
            if k == 0 or j != min(len(poses) - 1, (k - 1) * len(poses) // layers):
                self.move_arm(poses[j])
            t_end = sim.time_s + cfg.fast_layer_s
            while sim.time_s < t_end:
                self.tick(cfg.scan_hz_printing, self.hold_twist(), arm=(poses[j], zero))
            sim.walls.set_layers(uid, k + 1)
        self.move_arm(high_end)
        self.move_arm(self.q_stow)
        return placement_error_m(polys, offset), float("nan")

    def hold_twist(self) -> FloatArray:
        """Station keeping on the estimate while the arm works (its reaction pushes the base)."""
        k = self.cfg.hold_gain_1_s
        if self.hold is None or k <= 0.0:
            return np.zeros(3)
        e = self.est.pose
        c, s = math.cos(e[2]), math.sin(e[2])
        dx, dy = self.hold[0] - e[0], self.hold[1] - e[1]
        return np.array([k * (c * dx + s * dy), k * (-s * dx + c * dy),
                         k * float(wrap_angle(self.hold[2] - e[2]))])

    def move_arm(self, q_target: FloatArray) -> None:
        """Joint-space ramp at ``travel_speed_rad_s`` (no step: the reaction would spin the
        base, whose yaw servo is far weaker than A1's)."""
        sim, cfg = self.sim, self.cfg
        q0 = sim.data.ctrl[sim.arm_actuators].copy()
        T = max(0.5, float(np.max(np.abs(q_target - q0))) / cfg.travel_speed_rad_s)
        t0 = sim.time_s
        while sim.time_s - t0 < T:
            u = min(1.0, (sim.time_s - t0 + self.dt) / T)
            a = 0.5 - 0.5 * math.cos(math.pi * u)  # smooth start and stop
            da = 0.5 * math.pi * math.sin(math.pi * u) / T
            self.tick(cfg.scan_hz_printing, self.hold_twist(),
                      arm=(q0 + a * (q_target - q0), da * (q_target - q0)))
        sim.data.ctrl[sim.arm_actuators] = q_target

    def stow_arm(self) -> None:
        """Wait until the arm is back inside the footprint before driving."""
        zero = np.zeros(6)
        t_end = self.sim.time_s + 1.0
        while self.sim.time_s < t_end:
            q = self.sim.data.qpos[self.sim.arm_qpos]
            if float(np.max(np.abs(q - self.q_stow))) < 0.01:
                break
            self.tick(self.cfg.scan_hz_printing, self.hold_twist(), arm=(self.q_stow, zero))


def _sigma(cov: FloatArray) -> float:
    if not np.all(np.isfinite(cov)):
        return float("inf")
    return math.sqrt(max(float(np.linalg.eigvalsh(cov[:2, :2]).max()), 0.0))


def run_mission(world: World, landmarks: LandmarkMap, config: MissionConfig, seed: int,
                progress: bool = True, frame_hook: FrameHook | None = None,
                frame_rate_hz: float = 0.0, map_name: str = "",
                sim: Simulation | None = None,
                station_hook: Callable[[Simulation, str], object] | None = None,
                observers: Sequence[MissionObserver] = ()) -> MissionResult:
    """Drive every station on the estimate, measure, print (or skip), and report.

    ``frame_hook(sim, t)`` is called every ``1 / frame_rate_hz`` simulated seconds;
    ``station_hook(sim, station_id)`` once a station is done (printed or skipped). ``sim``: an
    existing :class:`Simulation` of ``mission_world(world, config)`` to run in (e.g. one a
    video recorder renders); it is reset, and left open. By default one is made and closed.
    ``observers`` (:class:`MissionObserver`) are told what happens, in simulation-time order.
    """
    wall0 = time.perf_counter()
    world = mission_world(world, config)
    own = sim is None
    ms = _Mission(world, landmarks, config, seed, frame_hook, frame_rate_hz, sim)
    order = config.station_order or tuple(s.id for s in world.stations)
    stations = [world.station(sid) for sid in order]
    sim = ms.sim
    if not config.start_at_home:
        first = stations[0]
        sim.set_base_pose((first.xy[0], first.xy[1], first.yaw_rad))
        ms._v_last_t = -1.0
    ms.observers = tuple(observers)
    for o in ms.observers:
        o.on_start(sim.time_s, landmarks, sim.extrinsics())
    try:
        # initial fix at the start pose: global localization on a repeated measurement
        for _ in range(config.repeat_count):
            ms.tick(ms.scan_hz_drive, np.zeros(3))
        est0 = ms.est.measure(ms.recent, use_prior=False)
        if est0.status in ("lost", "ambiguous"):
            raise RuntimeError(f"no initial fix at the start pose: {est0.status}")
        _reset(ms, est0, "", "global")
        results: list[StationResult] = []
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(stations), desc="mission", unit="station")
        for st in stations:
            if bar is not None:
                bar.set_postfix_str(f"{st.id} sim {sim.time_s:.0f}s")
            results.append(r := _station(ms, st))
            for o in ms.observers:
                o.on_event(sim.time_s, st.id, "printed" if r.printed else "skipped",
                           r.skip_reason or f"placement {r.placement_error_m * 1e3:.1f} mm")
            if station_hook is not None:
                station_hook(sim, st.id)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.set_postfix_str(f"done sim {sim.time_s:.0f}s")
            bar.close()
        return MissionResult(
            world=world.name, map_name=map_name, seed=seed, stations=tuple(results),
            traj_est=np.array(ms.traj_est, float).reshape(-1, 4),
            traj_truth=np.array(ms.traj_truth, float).reshape(-1, 4), sim_s=sim.time_s,
            wall_s=time.perf_counter() - wall0, n_physics_steps=ms.n_steps, n_scans=ms.n_scans,
            n_control_ticks=ms.n_ticks, n_collisions=ms.n_collide,
            n_arm_contact_ticks=ms.n_arm_contact, physics_wall_s=ms.t_physics,
            scan_wall_s=ms.t_scans)
    finally:
        for o in ms.observers:
            o.on_finish(sim.time_s)
        if own:
            sim.close()


def _reset(ms: _Mission, est: PoseEstimate, station: str, how: str) -> None:
    """Re-initialise the filter from a repeated measurement (``how``: global = no prior)."""
    ms.est.reset_to(est, ms.sim.time_s)
    for o in ms.observers:
        o.on_event(ms.sim.time_s, station, "reset", f"{how} {est.status}")
        o.on_estimate(ms.sim.time_s, ms.est.pose, ms.est.state.cov, est.status)


def _station(ms: _Mission, st: Station) -> StationResult:
    cfg = ms.cfg
    t0 = ms.sim.time_s
    reason = ms.drive_to(st)
    est = ms.settle_and_measure()
    for _ in range(2):  # re-approach when the repeated measurement is off the target
        if reason or est.status != "ok":
            break
        off = float(np.linalg.norm(est.pose[:2] - np.array(st.xy)))
        if off <= cfg.pos_tol_m and abs(float(wrap_angle(est.yaw - st.yaw_rad))) <= cfg.yaw_tol_rad:
            break
        _reset(ms, est, st.id, "prior")
        reason = ms.drive_to(st)
        est = ms.settle_and_measure()
    drive_s = ms.sim.time_s - t0
    for o in ms.observers:
        o.on_event(ms.sim.time_s, st.id, "arrived", reason or est.status)
    truth = ms.sim.base_pose()
    sig = _sigma(est.cov)
    ysig = math.sqrt(float(est.cov[2, 2])) if np.isfinite(est.cov[2, 2]) else float("inf")
    n_sc = len(ms.sim.scanners)
    last = ms.recent[-n_sc:]
    pb = ms.est.single.detections(last)[0].points_base  # base-frame centres, both scanners
    n_visible = _distinct(pb)
    if not reason:
        if est.status != "ok":
            why = "; ".join(est.reasons) if est.reasons else est.status
            reason = f"estimate {est.status}: {why}"
        elif sig > cfg.max_pos_sigma_m:
            reason = f"position sigma {sig * 1e3:.1f} mm above {cfg.max_pos_sigma_m * 1e3:.1f} mm"
        elif ysig > cfg.max_yaw_sigma_rad:
            reason = f"heading sigma {math.degrees(ysig):.2f} deg above threshold"
    placement, nozzle_rms = float("nan"), float("nan")
    t1 = ms.sim.time_s
    if not reason:
        _reset(ms, est, st.id, "prior")
        ms.hold = est.pose.copy()
        legs.deploy(ms.sim)  # paper 2.3.1: support legs hold the platform while it prints
        ms._v_last_t = -1.0  # deploying stopped the base: no cached wheel velocity
        placement, nozzle_rms = ms.print_unit(st, est.pose)
        ms.stow_arm()
        legs.retract(ms.sim)
        ms.hold = None
    measured = est.status != "lost" and bool(np.all(np.isfinite(est.pose)))
    pos_err = float(np.linalg.norm(est.pose[:2] - truth[:2])) if measured else float("nan")
    yaw_err = float(wrap_angle(est.yaw - truth[2])) if measured else float("nan")
    return StationResult(
        id=st.id, unit=st.unit, target=(st.xy[0], st.xy[1], st.yaw_rad),
        est=(est.x, est.y, est.yaw), truth=(float(truth[0]), float(truth[1]), float(truth[2])),
        pos_error_m=pos_err, yaw_error_rad=yaw_err, n_matched=len(est.used), used=est.used,
        status=est.status, printed=not reason, skip_reason=reason,
        placement_error_m=placement, n_visible=n_visible, n_detections=est.n_detections,
        drive_s=drive_s, print_s=ms.sim.time_s - t1, pos_sigma_m=sig, nozzle_rms_m=nozzle_rms)
