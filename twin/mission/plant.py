"""The plant: the simulated robot and site as the mission drives them, and the only reader of
the truth besides the report.

One :meth:`Plant.tick` applies a body twist (through the TRUE yaw: the base's joints are
world-frame slides and a yaw hinge, notes section 2, so the wheels' physics is emulated here and
not in the controller) and an arm command, advances physics ``nstep`` steps in one call of the
injectable ``stepper`` (default ``mujoco.mj_step``), runs the per-tick ``hooks`` (the place for
fault schedules and as-built printing), counts contacts and returns the measured odometry/gyro
(:class:`~twin.mission.sensors.OdometrySensor` on the true motion) and the scans when one is
due. Changes to the model (walls, support legs) go through :meth:`Plant.change`, so listeners
(a benchmark's replay) see each of them; wall time is read from the injectable ``clock``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import rotate_xy, unrotate_xy
from twin.core.odometry import GyroNoise, OdometryNoise
from twin.core.scan import Scan
from twin.mission.printing import print_offset
from twin.mission.sensors import OdometrySensor
from twin.sim import legs
from twin.sim.simulation import Simulation

FloatArray = NDArray[np.float64]
Stepper = Callable[[mujoco.MjModel, mujoco.MjData, int], None]
ModelChange = Callable[[Simulation], None]
TickHook = Callable[["Plant", float], None]
SERVO_LEAD_S = 0.01  # arm servos: kv / kp (models/robot README): velocity feed-forward
# MuJoCo's own signs of a numerically broken state: it resets mjData and goes on (a silent
# teleport of the robot), so the mission stops on the first one instead
UNSTABLE = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
            mujoco.mjtWarning.mjWARN_BADQVEL)
_UNSTABLE_IDX = [int(w) for w in UNSTABLE]


class SimulationUnstable(RuntimeError):
    """MuJoCo reported a diverged simulation (bad qacc, qpos or qvel)."""


def mj_stepper(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
    mujoco.mj_step(model, data, nstep=nstep)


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
        self.base_dof = _span(sim.base_dof)
        self.base_act, self.arm_act = _span(sim.base_actuators), _span(sim.arm_actuators)

    def unstable_count(self) -> int:
        n = self.warn.tolist()
        return int(n[_UNSTABLE_IDX[0]] + n[_UNSTABLE_IDX[1]] + n[_UNSTABLE_IDX[2]])


class Plant:
    def __init__(self, sim: Simulation, control_hz: float, odometry: OdometryNoise,
                 gyro: GyroNoise, seed: int, stepper: Stepper = mj_stepper,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.sim = sim
        r_scan, r_odom, r_gyro = (np.random.default_rng(s)
                                  for s in np.random.SeedSequence(seed).spawn(3))
        self.rng_scan = r_scan
        self.sensor = OdometrySensor(odometry, gyro, r_odom, r_gyro)
        self.nstep = max(1, int(round(1.0 / (control_hz * sim.model.opt.timestep))))
        self.dt = self.nstep * sim.model.opt.timestep
        self.stepper, self.clock = stepper, clock
        self.hooks: list[TickHook] = []
        self.change_listeners: list[Callable[[ModelChange], None]] = []
        self.counters = PlantCounters()
        self.legs_down = False
        self.next_scan = 0.0
        self._v_last = (0.0, 0.0, 0.0)
        self._v_last_t = -1.0
        self._arm_goal: FloatArray | None = None  # the arm set-point asked for (slowed arm)
        self._live_data: _Live | None = None
        sim.reset("home")
        self.nozzle_site = sim.model.site("nozzle_site").id
        self._n_warn = self._live().unstable_count()

    def __getstate__(self) -> dict[str, object]:
        """Pickled in a mission checkpoint: hooks, listeners, stepper and clock are the
        caller's (closures, recorders) and are attached again on resume."""
        state = self.__dict__.copy()
        for k in ("hooks", "change_listeners", "stepper", "clock"):
            state.pop(k)
        state.pop("_live_data", None)  # views of the live mjData
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.hooks, self.change_listeners = [], []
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

    def base_pose(self) -> FloatArray:
        return self.sim.base_pose()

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

    # -- model changes ----------------------------------------------------------------------
    def change(self, fn: ModelChange) -> None:
        """Apply a change of the model (walls, legs) and tell the listeners."""
        for listener in self.change_listeners:
            listener(fn)
        fn(self.sim)

    def place_base(self, T_world_base: Sequence[float]) -> None:
        self.sim.set_base_pose(T_world_base)
        self._v_last_t = -1.0  # placed: no cached wheel velocity

    def deploy_legs(self) -> None:
        """Support legs down where the base stands (paper 2.3.1); the base stops."""
        self.change(legs.deploy)
        self.legs_down = True
        self._v_last_t = -1.0

    def retract_legs(self) -> None:
        self.change(legs.retract)
        self.legs_down = False

    def set_wall_layers(self, unit: str, layers: int | None) -> None:
        """``layers`` of a unit printed (None: all of them, see WallState.set_layers)."""
        self.change(lambda s: s.walls.set_layers(unit, layers))

    def set_wall_progress(self, unit: str, printed_m: float) -> None:
        self.change(lambda s: s.walls.set_progress(unit, printed_m))

    def place_chunk(self, unit: str, chunk: str, T_world_design: FloatArray,
                    dz_m: float) -> None:
        """Lay one chunk where the nozzle really passed (``WallState.place_chunk``)."""
        self.change(lambda s: s.walls.place_chunk(unit, chunk, T_world_design, dz_m))

    def place_unit(self, unit: str, T_map_base_est: FloatArray) -> FloatArray:
        """Where a unit printed from the believed pose really lands: the rigid offset
        ``T_true * inv(T_est)`` is applied to its wall; returned for the report."""
        offset = print_offset(self.base_pose(), T_map_base_est)
        self.change(lambda s: s.walls.set_offset(unit, offset))
        return offset

    # -- one control tick -------------------------------------------------------------------
    def _body_velocity(self) -> tuple[float, float, float]:
        """True base-frame (vx, vy, wz): the wheel-odometry sensor model's input."""
        live = self._live()
        vx, vy, wz = live.qvel[live.base_dof].tolist()
        bx, by = unrotate_xy(live.qpos.item(live.yaw), vx, vy)
        return bx, by, wz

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
        # the wheels' velocity at the start of this tick is where the last tick left it,
        # unless the base was placed in between (reset, teleport, legs)
        v0 = self._v_last if self._v_last_t == float(data.time) else self._body_velocity()
        c0 = self.clock()
        self.stepper(sim.model, data, self.nstep)
        k.physics_wall_s += self.clock() - c0
        k.n_steps += self.nstep
        k.n_ticks += 1
        t = float(data.time)
        n_warn = live.unstable_count()
        if n_warn > self._n_warn:
            raise SimulationUnstable(f"MuJoCo: simulation unstable (bad qacc/qpos/qvel) at "
                                     f"t = {t:.3f} s")
        self._n_warn = n_warn  # (a reset of mjData clears the counts)
        for hook in self.hooks:
            hook(self, t)
        if data.ncon:
            if self.legs_down:
                k.n_arm_contact += 1
            else:
                k.n_collide += 1
        v1 = self._body_velocity()
        self._v_last, self._v_last_t = v1, t
        vxy, wz = self.sensor.measure((0.5 * (v0[0] + v1[0]), 0.5 * (v0[1] + v1[1]),
                                       0.5 * (v0[2] + v1[2])), self.dt)
        scans = None
        if t + 1e-9 >= self.next_scan:
            c0 = self.clock()
            scans = tuple(sim.scan(self.rng_scan))
            k.scan_wall_s += self.clock() - c0
            k.n_scans += 1
            self.next_scan = max(self.next_scan + 1.0 / scan_hz, t - 0.5 * self.dt)
        return TickSample(t, vxy, wz, self.dt, scans)
