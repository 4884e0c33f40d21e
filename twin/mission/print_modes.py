"""The printer's two modes (:class:`twin.mission.printer.Printer`): full fidelity follows the
IK joint trajectory tick by tick and lays every chunk where the true tip passed; fast mode
prints whole layers from a few IK poses (module docstring of :mod:`twin.mission.printer`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from twin.mission.deposition import DepositionRecorder, PrintFailure
from twin.mission.fast_poses import fast_poses
from twin.mission.printing import plan_print
from twin.sim.arm_ik import ArmIK

if TYPE_CHECKING:
    from twin.mission.printer import Printer

FloatArray = NDArray[np.float64]
CLEAR_ABOVE_M = 1.2  # approach the print path from above the walls (1 m high)
LEAVE_ABOVE_M = 0.3  # assumption: lift the nozzle this far above the top layer, then stow


def print_full(p: Printer, uid: str, polys: list[FloatArray], ik: ArmIK, T_est: FloatArray,
               offset: FloatArray) -> tuple[float, PrintFailure | None]:
    """Follow the IK joint trajectory; every chunk laid where the tip really passed
    (:mod:`twin.mission.deposition`); stopped when the tip leaves its path by more than
    the tolerance. (nozzle RMS, the failure or None)."""
    w, cfg, loop, plant = p.world, p.cfg, p.loop, p.loop.plant
    arm_xy = np.asarray(w.robot.arm_base_xy_m, float)
    fp = fast_poses(ik, polys, layers=p.layers(uid), layer_height_m=w.walls.layer_height_m,
                    q_ready=p.q_ready, T_map_base_est=T_est, arm_base_xy=arm_xy,
                    approach_m=CLEAR_ABOVE_M, leave_m=LEAVE_ABOVE_M, tilt=p.tilt(uid),
                    q_stow=p.q_stow)  # the way in and out: fast mode's, above the walls
    traj = plan_print(ik, polys, layers=p.layers(uid), layer_height_m=w.walls.layer_height_m,
                      speed_m_s=cfg.print_speed_m_s, spacing_m=cfg.ik_spacing_m,
                      q_start=plant.arm_q(), q_ready=p.q_ready, q_end=p.q_stow,
                      travel_speed_rad_s=cfg.travel_speed_rad_s, T_map_base_est=T_est,
                      arm_base_xy=arm_xy, tilt=p.tilt(uid), approach=fp.entry(),
                      leave=fp.exit(), joint_speed_rad_s=plant.sim.arm_speed_rad_s)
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
        loop.tick(cfg.scan_hz_printing, p.hold_twist(), arm=(q, dq))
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
                layer = min(int(printed // L), p.layers(uid) - 1)
                miss = max(ik_err[k - 1], ik_err[k]) if ik_err is not None else 0.0
                failure = PrintFailure(uid, layer, printed - layer * L, math.sqrt(e2), tol,
                                       miss)
            else:
                rec.add(printed, [px, py, pz], tip)
        done = failure is not None
        if done or printed - printed_shown >= step_m or (t >= end_s
                                                         and printed > printed_shown):
            p.lay(rec, uid, printed)
            plant.set_wall_progress(uid, printed)
            printed_shown = printed
        if done or t >= end_s + 0.5:
            break
    if failure is None:
        end = p.layers(uid) * L
        p.lay(rec, uid, end)
        plant.set_wall_progress(uid, end)
    else:
        p.move_arm(p.q_stow)
    return (math.sqrt(sq_sum / n_err) if n_err else float("nan")), failure

def print_fast(p: Printer, uid: str, polys: list[FloatArray], ik: ArmIK,
                T_est: FloatArray) -> PrintFailure | None:
    """Whole layers at once; per layer the arm stands at a few IK poses along the path
    (start, middle, end) at that layer's nozzle height (``fast_poses``).

    The wall keeps the unit's RIGID placement ``T_true * inv(T_est)`` (no tip samples to
    lay chunks from); the integrity check sees only the IK poses: one that misses its
    target by more than the tolerance stops the print before that layer."""
    w, cfg, loop, plant = p.world, p.cfg, p.loop, p.loop.plant
    arm_xy = np.asarray(w.robot.arm_base_xy_m, float)
    layers = p.layers(uid)
    fp = fast_poses(ik, polys, layers=layers, layer_height_m=w.walls.layer_height_m,
                    q_ready=p.q_ready, T_map_base_est=T_est, arm_base_xy=arm_xy,
                    approach_m=CLEAR_ABOVE_M, leave_m=LEAVE_ABOVE_M, tilt=p.tilt(uid),
                    q_stow=p.q_stow)
    length_m = w.unit(uid).geometry.length_m
    sweeps = dict(fp.sweeps)
    for q in fp.approach:
        p.move_arm(q)
    p.move_arm(fp.above_start)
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
            for v in sweeps.get(k, ()):
                p.move_arm(v)
            p.move_arm(q)
        q0, t0 = plant.arm_command(), loop.time_s
        dq = (q - q0) / cfg.fast_layer_s  # one layer up while the layer is laid
        while loop.time_s < t0 + cfg.fast_layer_s:
            u = min(1.0, (loop.time_s - t0 + loop.dt) / cfg.fast_layer_s)
            loop.tick(cfg.scan_hz_printing, p.hold_twist(), arm=(q0 + u * (q - q0), dq))
        plant.set_arm_command(q)
        plant.set_wall_layers(uid, k + 1)
    p.move_arm(fp.above_end)
    for q in fp.leave:
        p.move_arm(q)
    p.move_arm(p.q_stow)
    return failure
