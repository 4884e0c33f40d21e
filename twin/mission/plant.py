"""The plant: the simulated robot and site as the mission drives them, and the only reader of
the truth besides the report.

One :meth:`Plant.tick` applies a body twist (through the TRUE yaw: the base's joints are
world-frame slides and a yaw hinge, notes section 2, so the wheels' physics is emulated here and
not in the controller) and an arm command, advances physics ``nstep`` steps in one call of the
injectable ``stepper`` (default :func:`twin.sim.stepping.mj_stepper`), tells the mission's observers
(:class:`~twin.robot.observer.MissionObserver.on_tick`: fault schedules, video frames), counts
contacts and returns the measured odometry/gyro (:class:`~twin.mission.sensors.OdometrySensor`
on the true motion) and the scans when one is due. Changes to the model (walls, support legs) go
through :meth:`Plant.change` (:mod:`~twin.mission.site_changes`), so observers (a benchmark's
replay) hear each of them (``on_model_change``); wall time is read from the injectable
``clock``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import rotate_xy, unrotate_xy
from twin.core.odometry import GyroNoise, OdometryNoise
from twin.core.scan import Scan
from twin.mission.sensors import OdometrySensor
from twin.mission.site_changes import SiteChanges
from twin.robot.observer import MissionObserver
from twin.sim.simulation import Simulation
from twin.sim.stepping import UNSTABLE_INDEX, Stepper, mj_stepper

FloatArray = NDArray[np.float64]
SERVO_LEAD_S = 0.01  # arm servos: kv / kp (models/robot README): velocity feed-forward


class SimulationUnstable(RuntimeError):
    """MuJoCo reported a diverged simulation (bad qacc, qpos or qvel)."""


@dataclass
class PlantCounters:
    n_steps: int = 0
    n_ticks: int = 0
    n_scans: int = 0  # scan instants (each casts every scanner)
    n_collide: int = 0  # ticks with a contact while driving
    n_arm_contact: int = 0  # ticks with a contact while the legs are down (printing)
    physics_wall_s: float = 0.0  # wall time inside the stepper
    scan_wall_s: float = 0.0  # wall time inside the ray casts


class TickSample(NamedTuple):  # a tuple: built every tick, 3x cheaper than a dataclass
    t_s: float
    v_xy_base_m_s: tuple[float, float]  # measured wheel odometry
    wz_rad_s: float  # measured gyro yaw rate
    dt_s: float
    scans: tuple[Scan, ...] | None  # every scanner's scan when one was due, else None


def _span(idx: NDArray[np.intp]) -> slice | NDArray[np.intp]:
    """Contiguous indices as a slice (basic indexing: no index array to walk), else as they
    are."""
    i = [int(v) for v in idx]
    if i and i == list(range(i[0], i[0] + len(i))):
        return slice(i[0], i[0] + len(i))
    return np.asarray(idx, np.intp)


class _Live:
    """One mjData's arrays that every tick reads or writes, fetched once (each attribute read
    of the bindings builds a new array object, ~1 us, and a tick made a dozen), with the
    robot's indices into them."""

    def __init__(self, sim: Simulation) -> None:
        d = self.data = sim.data
        self.qpos, self.qvel, self.ctrl, self.site_xpos = d.qpos, d.qvel, d.ctrl, d.site_xpos
        self.warn = d.warning.number
        self.yaw = int(sim.base_qpos[2])
        self.base_q = list(sim.base_qpos)  # x, y, yaw
        self.base_act, self.arm_act = _span(sim.base_actuators), _span(sim.arm_actuators)

    def unstable_count(self) -> int:
        n = self.warn.tolist()
        return int(n[UNSTABLE_INDEX[0]] + n[UNSTABLE_INDEX[1]] + n[UNSTABLE_INDEX[2]])


class Plant(SiteChanges):
    def __init__(self, sim: Simulation, control_hz: float, odometry: OdometryNoise,
                 gyro: GyroNoise, seed: int, stepper: Stepper = mj_stepper,
                 clock: Callable[[], float] = time.perf_counter,
                 observers: list[MissionObserver] | None = None) -> None:
        self.sim = sim
        r_scan, r_odom, r_gyro = (np.random.default_rng(s)
                                  for s in np.random.SeedSequence(seed).spawn(3))
        self.rng_scan = r_scan
        self.sensor = OdometrySensor(odometry, gyro, r_odom, r_gyro)
        self.nstep = max(1, int(round(1.0 / (control_hz * sim.model.opt.timestep))))
        self.dt = self.nstep * sim.model.opt.timestep
        self.stepper, self.clock = stepper, clock
        # the mission's one observer list (shared with the closed loop, not a copy)
        self.observers: list[MissionObserver] = [] if observers is None else observers
        self.counters = PlantCounters()
        self.legs_down = False
        self.next_scan = 0.0
        self._arm_goal: FloatArray | None = None  # the arm set-point asked for (slowed arm)
        self._live_data: _Live | None = None
        sim.reset("home")
        self.nozzle_site = sim.model.site("nozzle_site").id
        self._n_warn = self._live().unstable_count()

    def __getstate__(self) -> dict[str, object]:
        """Pickled in a mission checkpoint: observers, stepper and clock are the caller's
        (closures, recorders) and are attached again on resume."""
        state = self.__dict__.copy()
        for k in ("observers", "stepper", "clock"):
            state.pop(k)
        state.pop("_live_data", None)  # views of the live mjData
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.observers = []
        self._live_data = None
        self.stepper, self.clock = mj_stepper, time.perf_counter

    def _live(self) -> _Live:
        """The live arrays of the simulation's current mjData (looked up once per mjData)."""
        live = self._live_data
        if live is None or live.data is not self.sim.data:
            live = self._live_data = _Live(self.sim)
        return live

    # -- truth (plant side only) --------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.sim.time_s

    def nozzle_xyz(self) -> FloatArray:
        """The nozzle's true world position (a live view: read it, do not keep it)."""
        return self._live().site_xpos[self.nozzle_site]

    def arm_q(self) -> FloatArray:
        return self.sim.data.qpos[self.sim.arm_qpos].copy()

    def arm_command(self) -> FloatArray:
        return self.sim.data.ctrl[self.sim.arm_actuators].copy()

    def set_arm_command(self, q: FloatArray) -> None:
        self._arm_goal = np.asarray(q, float).copy()
        if self.sim.arm_speed_scale >= 1.0:
            self.sim.data.ctrl[self.sim.arm_actuators] = q

    # -- one control tick -------------------------------------------------------------------
    def tick(self, scan_hz: float, twist: FloatArray | None = None,
             arm: tuple[FloatArray, FloatArray] | None = None) -> TickSample:
        sim, k, live = self.sim, self.counters, self._live()
        data, ctrl = live.data, live.ctrl
        if twist is not None:  # body twist -> world-frame joint velocity targets
            vx, vy, wz = np.asarray(twist, float).tolist()
            wx, wy = rotate_xy(live.qpos.item(live.yaw), vx, vy)
            ctrl[live.base_act] = (wx, wy, wz)
        if arm is not None:
            q, dq = arm
            self._arm_goal = q + SERVO_LEAD_S * dq
            if sim.arm_speed_scale >= 1.0:
                ctrl[live.arm_act] = self._arm_goal
        if sim.arm_speed_scale < 1.0 and self._arm_goal is not None:
            # a slowed arm (fault): the set-points slew at the drives' reduced speed
            c = ctrl[live.arm_act]
            lim = sim.arm_speed_scale * sim.arm_speed_rad_s * self.dt
            ctrl[live.arm_act] = c + np.clip(self._arm_goal - c, -lim, lim)
        # the sensors report the base's motion over the tick (pose increment / dt), as an
        # integrating gyro and wheel encoders counting over the tick do. Sampling the joint
        # velocities at the tick's two ends aliased the base's vibration on its legs while
        # the arm prints: a mean yaw rate of 5-14 mrad/s where the base stood still, 1-2.5
        # deg of yaw error in the filter after every print (its reflector updates then failed
        # their gate, and a station's fix could fail on that prior)
        q0 = live.qpos[live.base_q].tolist()
        c0 = self.clock()
        self.stepper(sim.model, data, self.nstep)
        q1 = live.qpos[live.base_q].tolist()  # before on_tick: a kidnap is no wheel motion
        k.physics_wall_s += self.clock() - c0
        k.n_steps += self.nstep
        k.n_ticks += 1
        t = float(data.time)
        n_warn = live.unstable_count()
        if n_warn > self._n_warn:
            raise SimulationUnstable(f"MuJoCo: simulation unstable (bad qacc/qpos/qvel) at "
                                     f"t = {t:.3f} s")
        self._n_warn = n_warn  # (a reset of mjData clears the counts)
        for o in self.observers:
            o.on_tick(t)
        if data.ncon:
            if self.legs_down:
                k.n_arm_contact += 1
            else:
                k.n_collide += 1
        dyaw = (q1[2] - q0[2] + math.pi) % (2.0 * math.pi) - math.pi
        bx, by = unrotate_xy(q0[2] + 0.5 * dyaw, (q1[0] - q0[0]) / self.dt,
                             (q1[1] - q0[1]) / self.dt)
        vxy, wz = self.sensor.measure((bx, by, dyaw / self.dt), self.dt)
        scans = None
        if t + 1e-9 >= self.next_scan:
            c0 = self.clock()
            scans = tuple(sim.scan(self.rng_scan))
            k.scan_wall_s += self.clock() - c0
            k.n_scans += 1
            self.next_scan = max(self.next_scan + 1.0 / scan_hz, t - 0.5 * self.dt)
        return TickSample(t, vxy, wz, self.dt, scans)
