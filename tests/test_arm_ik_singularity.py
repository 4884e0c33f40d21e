"""Full-fidelity printing near the wrist singularity (issue 30, item 4): the wrist branches
hold the nozzle where the posture holds it, and on the FZK-Haus the IK chain reaches every
lowest-layer target of the stations whose tilted tool passes the forearm's axis (A5 near 0),
where before the chain turned A4 into its 350 deg stop and missed by up to 42 mm."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
#: the stations of `twin import` of the FZK-Haus whose full-fidelity IK chain missed (1-42 mm)
SINGULAR_STATIONS = ("S3", "S21", "S22", "S23", "S24", "S30", "S39")


def _ik(sim, T):
    from twin.sim.arm_ik import ArmIK, keyframe_arm_q

    sim.set_base_pose(np.asarray(T, float).tolist())
    q_ready = keyframe_arm_q(sim.model, sim.arm_qpos, "print_ready")
    return ArmIK(sim.model, sim.base_qpos, np.asarray(T, float), q_ready), q_ready


def test_the_wrist_branches_hold_the_nozzle_and_its_axis():
    import mujoco

    from twin.sim.simulation import Simulation

    sim = Simulation(load_world(ROOT / "worlds" / "paper_workshop.yaml"), threads=False)
    ik, q_ready = _ik(sim, [0.0, 0.0, 0.0])
    site = sim.model.site("nozzle_site").id
    q = ik.first(np.array([1.8, 0.4, 0.03]), q_ready)[0]
    q[4] = 0.3  # A5 off the singularity, so the flip is a different posture

    def nozzle(qq):
        sim.set_arm_qpos(qq)
        mujoco.mj_kinematics(sim.model, sim.data)
        return sim.data.site_xpos[site].copy(), sim.data.site_xmat[site].reshape(3, 3)[:, 2]

    tip, axis = nozzle(q)
    branches = ik.wrist_branches(q)
    assert len(branches) >= 2  # A4 at ~0: both flips fit, the +-2 pi turns do not
    for b in branches:
        assert np.all(b >= ik.lo) and np.all(b <= ik.hi)
        bt, ba = nozzle(b)
        np.testing.assert_allclose(bt, tip, atol=1e-9)
        np.testing.assert_allclose(ba, axis, atol=1e-9)


def test_the_full_ik_reaches_the_lowest_layers_next_to_the_wrist_singularity(fzk):
    """The mission's joint waypoints (every 5 cm, ``MissionConfig.ik_spacing_m``) of the three
    lowest layers, the tool tilted from the walls standing: every one within the IK's
    position tolerance (0.1 mm), none unconverged."""
    from twin.mission.config import MissionConfig
    from twin.mission.printing import Tilt, plan_print
    from twin.sim.simulation import Simulation
    from twin.world.tool_tilt import tilt_boxes, unit_boxes

    sim = Simulation(fzk, threads=False)
    ids = [s.id for s in fzk.stations]
    a5_min = []
    for sid in SINGULAR_STATIONS:
        i = ids.index(sid)
        s = fzk.stations[i]
        T = np.array([s.xy[0], s.xy[1], s.yaw_rad])
        ik, q_ready = _ik(sim, T)
        boxes = tuple(b for st in fzk.stations[:i] for b in unit_boxes(fzk, st.unit))
        unit = fzk.unit(s.unit)
        traj = plan_print(ik, list(unit.geometry.polylines), layers=3,
                          layer_height_m=fzk.walls.layer_height_m, speed_m_s=0.1,
                          spacing_m=MissionConfig().ik_spacing_m, q_start=q_ready,
                          q_ready=q_ready, q_end=q_ready, travel_speed_rad_s=1.0,
                          T_map_base_est=T,
                          arm_base_xy=np.asarray(fzk.robot.arm_base_xy_m, float),
                          tilt=Tilt(tilt_boxes(fzk, s.unit, boxes), fzk.robot.arm.tool_m,
                                    unit.geometry.points(0.05)))
        assert traj.n_ik_fail == 0, sid
        assert traj.max_ik_error_m <= ik.config.tol_pos_m, sid
        a5_min.append(float(np.abs(traj.q[traj.printing, 4]).min()))
    assert min(a5_min) < np.radians(1.0)  # the paths do pass the singularity
