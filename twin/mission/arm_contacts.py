"""The arm's contacts with the walls at a station, without a mission: the robot placed at the
station's pose (truth = belief), the units of earlier stations standing, and the arm stepped
through the postures fast printing visits (:func:`twin.mission.fast_poses.fast_poses`) and the
joint-space ramps between them, the unit's own wall rising layer by layer as the mission's
fast mode lets it. Each posture's MuJoCo contacts (the arm's collision geoms against the wall
boxes, what the mission counts while the legs are down) are listed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.mission.fast_poses import FastPoses, fast_poses
from twin.mission.print_modes import CLEAR_ABOVE_M, LEAVE_ABOVE_M
from twin.mission.printing import Tilt, plan_print
from twin.sim.arm_ik import ArmIK, keyframe_arm_q
from twin.sim.simulation import Simulation
from twin.world.schema import World
from twin.world.tool_tilt import tall_walls_near, tilt_boxes, unit_boxes

FloatArray = NDArray[np.float64]

RAMP_STEPS = 12  # postures sampled along each joint-space ramp


@dataclass(frozen=True)
class PoseContact:
    station: str
    phase: str  # "approach", "print" (a layer's posture or the ramp to it), "leave", "travel"
    layer: int
    geoms: tuple[str, str]


def _contacts(sim: Simulation) -> list[tuple[str, str]]:
    m, d = sim.model, sim.data
    return [(m.geom(int(d.contact.geom1[i])).name, m.geom(int(d.contact.geom2[i])).name)
            for i in range(d.ncon)]


def _at_station(sim: Simulation, world: World, i: int
                ) -> tuple[FloatArray, FloatArray, ArmIK]:
    """The base at station ``i`` with every earlier station's unit standing whole: (its pose,
    the print-ready arm posture, the IK there)."""
    s = world.stations[i]
    sim.walls.set_all(0)
    for st in world.stations[:i]:
        sim.walls.set_layers(st.unit, None)
    T = np.array([s.xy[0], s.xy[1], s.yaw_rad])
    sim.set_base_pose(T.tolist())
    q_ready = keyframe_arm_q(sim.model, sim.arm_qpos, "print_ready")
    return T, q_ready, ArmIK(sim.model, sim.base_qpos, T, q_ready)


def _fast(sim: Simulation, world: World, i: int, T: FloatArray, q_ready: FloatArray,
          ik: ArmIK, tilt: bool = True) -> tuple[FastPoses, FloatArray, Tilt]:
    """Fast mode's postures at station ``i`` (its earlier units standing), the stowed arm and
    the tilt they follow (none with ``tilt`` False)."""
    uid = world.stations[i].unit
    q_stow = keyframe_arm_q(sim.model, sim.arm_qpos, "home")
    boxes = tuple(b for st in world.stations[:i] for b in unit_boxes(world, st.unit)) \
        if tilt else ()
    tl = Tilt(tilt_boxes(world, uid, boxes), world.robot.arm.tool_m,
              world.unit(uid).geometry.points(0.05), tall_walls_near(world, uid, boxes))
    fp = fast_poses(ik, list(world.unit(uid).geometry.polylines),
                    layers=world.unit(uid).n_layers(world.walls),
                    layer_height_m=world.walls.layer_height_m, q_ready=q_ready,
                    T_map_base_est=T, arm_base_xy=np.asarray(world.robot.arm_base_xy_m, float),
                    approach_m=CLEAR_ABOVE_M, leave_m=LEAVE_ABOVE_M, tilt=tl, q_stow=q_stow)
    return fp, q_stow, tl


def station_contacts(sim: Simulation, world: World, i: int, tilt: bool = True
                     ) -> tuple[list[PoseContact], int, float]:
    """Contacts of station ``i`` (its earlier stations' units standing whole): (contacts,
    postures checked, the largest IK position miss [m])."""
    s = world.stations[i]
    uid = s.unit
    walls = sim.walls
    T, q_ready, ik = _at_station(sim, world, i)
    fp, q_stow, _ = _fast(sim, world, i, T, q_ready, ik, tilt)
    n_layers = world.unit(uid).n_layers(world.walls)
    out: list[PoseContact] = []
    n = 0

    def ramp(qa: FloatArray, qb: FloatArray, phase: str, layer: int) -> None:
        nonlocal n
        for u in np.linspace(0.0, 1.0, RAMP_STEPS):
            sim.set_arm_qpos(qa + (0.5 - 0.5 * np.cos(np.pi * u)) * (qb - qa))  # (mj_forward)
            n += 1
            out.extend(PoseContact(s.id, phase, layer, g) for g in _contacts(sim))

    def chain(q: FloatArray, seq: list[FloatArray], phase: str, layer: int) -> FloatArray:
        for qb in seq:
            ramp(q, qb, phase, layer)
            q = qb
        return q

    nj, sweeps = fp.layers.shape[1], dict(fp.sweeps)
    q = chain(q_stow, [*fp.approach, fp.above_start], "approach", 0)
    for k in range(n_layers):  # as twin.mission.print_modes.print_fast
        walls.set_layers(uid, k)
        j = min(nj - 1, k * nj // n_layers)
        q = chain(q, [*sweeps.get(k, ()), fp.layers[k, j]], "print", k)
    walls.set_layers(uid, None)
    chain(q, [fp.above_end, *fp.leave, q_stow], "leave", n_layers - 1)
    return out, n, float(fp.ik_errors_m.max())


def station_contacts_full(sim: Simulation, world: World, i: int, spacing_m: float = 0.1,
                          layer_stride: int = 5) -> tuple[list[PoseContact], float]:
    """As :func:`station_contacts` for full-fidelity printing: the waypoints of the IK joint
    trajectory (:func:`twin.mission.printing.plan_print`, every ``spacing_m`` along the path,
    every ``layer_stride``-th layer and the top one) and its travel ramps between them
    (``RAMP_STEPS`` postures each: the approach, the returns to a layer's start, the leave),
    each with the unit's wall as it stands then: (contacts, the largest IK position miss [m])."""
    s = world.stations[i]
    uid = s.unit
    walls = sim.walls
    T, q_ready, ik = _at_station(sim, world, i)
    fp, q_stow, tl = _fast(sim, world, i, T, q_ready, ik)
    n_layers = world.unit(uid).n_layers(world.walls)
    traj = plan_print(ik, list(world.unit(uid).geometry.polylines), layers=n_layers,
                      layer_height_m=world.walls.layer_height_m, speed_m_s=0.1,
                      spacing_m=spacing_m, q_start=q_stow, q_ready=q_ready, q_end=q_stow,
                      travel_speed_rad_s=1.0, T_map_base_est=T,
                      arm_base_xy=np.asarray(world.robot.arm_base_xy_m, float),
                      tilt=tl, approach=fp.entry(), leave=fp.exit())
    lh = world.walls.layer_height_m
    out: list[PoseContact] = []
    # each row's layer: its target's, for a travel row (NaN target) the next target's
    layer = np.full(len(traj.q), n_layers, dtype=int)
    nxt = n_layers
    for r in range(len(traj.q) - 1, -1, -1):
        if np.isfinite(traj.target_world[r]).all():
            nxt = int(round(float(traj.target_world[r][2]) / lh - 0.5))
        layer[r] = nxt
    for r, (q, printing) in enumerate(zip(traj.q, traj.printing, strict=True)):
        k = int(layer[r])
        if k % layer_stride and k < n_layers - 1:
            continue
        if printing:
            walls.set_layers(uid, k + 1)
            sim.set_arm_qpos(q)  # (mj_forward: the contacts)
            out.extend(PoseContact(s.id, "print", k, g) for g in _contacts(sim))
        elif r > 0:  # a travel ramp: the layers below the next one to print stand
            walls.set_layers(uid, min(k, n_layers))
            for a in np.linspace(0.0, 1.0, RAMP_STEPS)[1:]:
                sim.set_arm_qpos(traj.q[r - 1] + a * (q - traj.q[r - 1]))
                out.extend(PoseContact(s.id, "travel", k, g) for g in _contacts(sim))
    return out, traj.max_ik_error_m
