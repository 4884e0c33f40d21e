"""Behaviour: print a station's unit from the believed pose (paper section 4.2).

The print path is planned in the ESTIMATED base frame (``ArmIK`` on the estimated pose): the
unit is first placed rigidly at ``T_true * inv(T_est) * nominal`` and the nozzle's tracking
error is measured against the nominal path moved by the same offset.
Full fidelity: the arm follows the IK joint trajectory at the print speed, the wall grows with
the printed length and every chunk is laid where the TRUE nozzle tip passed
(:mod:`twin.mission.deposition`); a tip off its path by more than ``nozzle_tolerance_m`` stops
the print ("print failed"). Fast mode: whole layers at once, the arm visits a few IK poses, the
wall keeps the rigid placement and only the IK poses are checked.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import rot2, wrap_angle
from twin.mission.closed_loop import ClosedLoop
from twin.mission.config import MissionConfig
from twin.mission.deposition import DepositionRecorder, PrintReport
from twin.mission.print_modes import print_fast, print_full
from twin.mission.printing import Tilt, placement_error_m
from twin.sim.arm_ik import ArmIK, keyframe_arm_q
from twin.world.schema import Station, World
from twin.world.tool_tilt import tall_walls_near, tilt_boxes, unit_boxes

FloatArray = NDArray[np.float64]


class Printer:
    """The print behaviour of one mission: arm postures, the layers printed of each unit,
    station keeping while printing; the two modes' loops in :mod:`twin.mission.print_modes`."""

    def __init__(self, loop: ClosedLoop, world: World, config: MissionConfig) -> None:
        self.loop, self.world, self.cfg = loop, world, config
        plant = loop.plant
        self.q_stow = plant.arm_q()
        self.q_ready = keyframe_arm_q(plant.sim.model, plant.sim.arm_qpos, "print_ready")
        self.hold: FloatArray | None = None  # station keeping target while printing

    def layers(self, uid: str) -> int:
        """Layers printed of unit ``uid``: its own (Unit.n_layers), capped by --layers."""
        n = self.world.unit(uid).n_layers(self.world.walls)
        return n if self.cfg.layers is None else min(self.cfg.layers, n)

    def height_m(self, uid: str) -> float:
        """Height [m] of unit ``uid`` once printed here (standing before the start: whole)."""
        w = self.world
        n = (w.unit(uid).n_layers(w.walls) if uid in self.cfg.preprinted_units
             else self.layers(uid))
        return n * w.walls.layer_height_m

    def tilt(self, uid: str) -> Tilt:
        """The walls standing while unit ``uid`` is printed (every other unit with a layer
        begun, to the height it stands), which the nozzle tilts away from
        (:mod:`twin.world.tool_tilt`)."""
        w, walls = self.world, self.loop.plant.sim.walls
        lh = w.walls.layer_height_m
        boxes = [b for u in w.units if u.id != uid and walls.printed_m(u.id) > 0.0
                 for b in unit_boxes(w, u.id, math.ceil(walls.printed_layers(u.id) - 1e-9) * lh)]
        return Tilt(tilt_boxes(w, uid, boxes), w.robot.arm.tool_m,
                    w.unit(uid).geometry.points(0.05), tall_walls_near(w, uid, boxes))

    def print_unit(self, st: Station, T_est: FloatArray) -> PrintReport:
        """Print the station's unit (legs already down): placement error, nozzle RMS (NaN in
        fast mode) and the failure that stopped it, if any."""
        w, cfg, plant = self.world, self.cfg, self.loop.plant
        unit = w.unit(st.unit)
        offset = plant.place_unit(unit.id, T_est)
        polys = list(unit.geometry.polylines)
        ik = ArmIK(plant.sim.model, plant.sim.base_qpos, T_est, self.q_ready)
        if cfg.fast_print:
            failure = print_fast(self, unit.id, polys, ik, T_est)
            rms = float("nan")
        else:
            rms, failure = print_full(self, unit.id, polys, ik, T_est, offset)
        return PrintReport(placement_error_m(polys, offset), rms, failure)

    def run(self, st: Station, T_est: FloatArray) -> PrintReport:
        """Legs down, print, stow the arm, legs up; station keeping on ``T_est`` meanwhile."""
        plant = self.loop.plant
        self.hold = np.asarray(T_est, float).copy()
        plant.deploy_legs()  # paper 2.3.1: support legs hold the platform while it prints
        try:
            result = self.print_unit(st, T_est)
            self.stow_arm()
        finally:
            plant.retract_legs()
            self.hold = None
        return result

    def lay(self, rec: DepositionRecorder, uid: str, printed_m: float) -> None:
        """Lay every chunk completed by ``printed_m`` where its tip samples put it (a chunk
        without samples keeps the unit's rigid placement)."""
        for i in rec.completed(printed_m):
            fit = rec.transform(i)
            if fit is not None:
                self.loop.plant.place_chunk(uid, rec.chunks[i].name, fit[0], fit[1])

    def hold_twist(self) -> FloatArray:
        """Station keeping on the estimate while the arm works (its reaction pushes the base)."""
        k = self.cfg.hold_gain_1_s
        if self.hold is None or k <= 0.0:
            return np.zeros(3)
        e = self.loop.estimator.pose
        v_body = rot2(float(e[2])).T @ (self.hold[:2] - e[:2])
        return np.array([k * v_body[0], k * v_body[1], k * float(wrap_angle(self.hold[2] - e[2]))])

    def move_arm(self, q_target: FloatArray) -> None:
        """Joint-space ramp at ``travel_speed_rad_s`` (no step: the reaction would spin the
        base, whose yaw servo is far weaker than A1's)."""
        loop, plant, cfg = self.loop, self.loop.plant, self.cfg
        q0 = plant.arm_command()
        T = max(0.5, float(np.max(np.abs(q_target - q0))) / cfg.travel_speed_rad_s)
        t0 = loop.time_s
        while loop.time_s - t0 < T:
            u = min(1.0, (loop.time_s - t0 + loop.dt) / T)
            a = 0.5 - 0.5 * math.cos(math.pi * u)  # smooth start and stop
            da = 0.5 * math.pi * math.sin(math.pi * u) / T
            loop.tick(cfg.scan_hz_printing, self.hold_twist(),
                      arm=(q0 + a * (q_target - q0), da * (q_target - q0)))
        plant.set_arm_command(q_target)

    def stow_arm(self) -> None:
        """Wait until the arm is back inside the footprint before driving."""
        loop, plant, zero = self.loop, self.loop.plant, np.zeros(6)
        t_end = loop.time_s + 1.0
        while loop.time_s < t_end:
            if float(np.max(np.abs(plant.arm_q() - self.q_stow))) < 0.01:
                break
            loop.tick(self.cfg.scan_hz_printing, self.hold_twist(), arm=(self.q_stow, zero))
