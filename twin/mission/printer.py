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
from twin.mission.deposition import DepositionRecorder, PrintFailure, PrintReport
from twin.mission.printing import ArmIK, fast_poses, placement_error_m, plan_print
from twin.world.schema import Station, World

FloatArray = NDArray[np.float64]
CLEAR_ABOVE_M = 1.2  # approach the print path from above the walls (1 m high)
LEAVE_ABOVE_M = 0.3  # assumption: lift the nozzle this far above the top layer, then stow


class Printer:
    def __init__(self, loop: ClosedLoop, world: World, config: MissionConfig) -> None:
        self.loop, self.world, self.cfg = loop, world, config
        plant = loop.plant
        self.q_stow = plant.arm_q()
        m = plant.sim.model
        self.q_ready = np.asarray(m.keyframe("print_ready").qpos, float)[plant.sim.arm_qpos]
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

    def print_unit(self, st: Station, T_est: FloatArray) -> PrintReport:
        """Print the station's unit (legs already down): placement error, nozzle RMS (NaN in
        fast mode) and the failure that stopped it, if any."""
        w, cfg, plant = self.world, self.cfg, self.loop.plant
        unit = w.unit(st.unit)
        offset = plant.place_unit(unit.id, T_est)
        polys = list(unit.geometry.polylines)
        ik = ArmIK(plant.sim.model, plant.sim.base_qpos, T_est, self.q_ready)
        if cfg.fast_print:
            failure = self._print_fast(unit.id, polys, ik, T_est)
            rms = float("nan")
        else:
            rms, failure = self._print_full(unit.id, polys, ik, T_est, offset)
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

    def _print_full(self, uid: str, polys: list[FloatArray], ik: ArmIK, T_est: FloatArray,
                    offset: FloatArray) -> tuple[float, PrintFailure | None]:
        """Follow the IK joint trajectory; every chunk laid where the tip really passed
        (:mod:`twin.mission.deposition`); stopped when the tip leaves its path by more than
        the tolerance. (nozzle RMS, the failure or None)."""
        w, cfg, loop, plant = self.world, self.cfg, self.loop, self.loop.plant
        arm_xy = np.asarray(w.robot.arm_base_xy_m, float)
        traj = plan_print(ik, polys, self.layers(uid), w.walls.layer_height_m, cfg.print_speed_m_s,
                          cfg.ik_spacing_m, plant.arm_q(), self.q_ready, self.q_stow,
                          cfg.travel_speed_rad_s, T_est, arm_xy)
        L = w.unit(uid).geometry.length_m
        rec = DepositionRecorder(plant.sim.walls.chunks[uid], L)
        tol = cfg.nozzle_tolerance_m
        c, s_ = math.cos(float(offset[2])), math.sin(float(offset[2]))
        ox, oy = float(offset[0]), float(offset[1])
        ik_err = traj.ik_error_m.tolist() if traj.ik_error_m is not None else None
        t0 = loop.time_s
        printed_shown = 0.0
        step_m = max(0.05, 0.25 * cfg.print_speed_m_s)  # wall refresh granularity
        sq_sum, n_err = 0.0, 0
        failure: PrintFailure | None = None
        t_k, printing, targets = traj.t_list, traj.printing.tolist(), traj.target_world.tolist()
        dt, n_k, end_s = loop.dt, len(t_k), traj.duration_s
        while True:
            t = loop.time_s - t0 + dt
            q, dq, printed, k = traj.sample(t)
            loop.tick(cfg.scan_hz_printing, self.hold_twist(), arm=(q, dq))
            if 0 < k < n_k and printing[k]:
                a = (t - t_k[k - 1]) / (t_k[k] - t_k[k - 1])
                (x0, y0, z0), (x1, y1, z1) = targets[k - 1], targets[k]
                px, py, pz = x0 + a * (x1 - x0), y0 + a * (y1 - y0), z0 + a * (z1 - z0)
                tip = plant.nozzle_xyz().tolist()
                # the planned path moved as the base stood at the print start
                ex, ey, ez = tip[0] - (c * px - s_ * py + ox), tip[1] - (s_ * px + c * py + oy), \
                    tip[2] - pz
                e2 = ex * ex + ey * ey + ez * ez
                sq_sum += e2
                n_err += 1
                if tol is not None and e2 > tol * tol:
                    layer = min(int(printed // L), self.layers(uid) - 1)
                    miss = max(ik_err[k - 1], ik_err[k]) if ik_err is not None else 0.0
                    failure = PrintFailure(uid, layer, printed - layer * L, math.sqrt(e2), tol,
                                           miss)
                else:
                    rec.add(printed, [px, py, pz], tip)
            done = failure is not None
            if done or printed - printed_shown >= step_m or (t >= end_s
                                                             and printed > printed_shown):
                self._lay(rec, uid, printed)
                plant.set_wall_progress(uid, printed)
                printed_shown = printed
            if done or t >= end_s + 0.5:
                break
        if failure is None:
            end = self.layers(uid) * L
            self._lay(rec, uid, end)
            plant.set_wall_progress(uid, end)
        else:
            self.move_arm(self.q_stow)
        return (math.sqrt(sq_sum / n_err) if n_err else float("nan")), failure

    def _lay(self, rec: DepositionRecorder, uid: str, printed_m: float) -> None:
        """Lay every chunk completed by ``printed_m`` where its tip samples put it (a chunk
        without samples keeps the unit's rigid placement)."""
        for i in rec.completed(printed_m):
            fit = rec.transform(i)
            if fit is not None:
                self.loop.plant.place_chunk(uid, rec.chunks[i].name, fit[0], fit[1])

    def _print_fast(self, uid: str, polys: list[FloatArray], ik: ArmIK,
                    T_est: FloatArray) -> PrintFailure | None:
        """Whole layers at once; per layer the arm stands at a few IK poses along the path
        (start, middle, end) at that layer's nozzle height (``fast_poses``).

        The wall keeps the unit's RIGID placement ``T_true * inv(T_est)`` (no tip samples to
        lay chunks from); the integrity check sees only the IK poses: one that misses its
        target by more than the tolerance stops the print before that layer."""
        w, cfg, loop, plant = self.world, self.cfg, self.loop, self.loop.plant
        arm_xy = np.asarray(w.robot.arm_base_xy_m, float)
        layers = self.layers(uid)
        fp = fast_poses(ik, polys, layers, w.walls.layer_height_m, self.q_ready, T_est, arm_xy,
                        CLEAR_ABOVE_M, LEAVE_ABOVE_M)
        length_m = w.unit(uid).geometry.length_m
        self.move_arm(fp.above_start)
        n = fp.layers.shape[1]
        tol = cfg.nozzle_tolerance_m
        failure = None
        for k in range(layers):
            j = min(n - 1, k * n // layers)
            err = float(fp.ik_errors_m[k, j])
            if tol is not None and err > tol:
                failure = PrintFailure(uid, k, length_m * j / max(1, n - 1), err, tol, err)
                break
            q = fp.layers[k, j]
            if k == 0 or j != min(n - 1, (k - 1) * n // layers):
                self.move_arm(q)
            q0, t0 = plant.arm_command(), loop.time_s
            dq = (q - q0) / cfg.fast_layer_s  # one layer up while the layer is laid
            while loop.time_s < t0 + cfg.fast_layer_s:
                u = min(1.0, (loop.time_s - t0 + loop.dt) / cfg.fast_layer_s)
                loop.tick(cfg.scan_hz_printing, self.hold_twist(), arm=(q0 + u * (q - q0), dq))
            plant.set_arm_command(q)
            plant.set_wall_layers(uid, k + 1)
        self.move_arm(fp.above_end)
        self.move_arm(self.q_stow)
        return failure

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
