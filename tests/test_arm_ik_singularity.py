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


def _full_plan(sim, world, sid, speeds):
    """The mission's full-fidelity plan of station ``sid`` (every layer; fast mode's way in
    and out, the tool tilted as the mission tilts it), the drives' speeds ``speeds`` or none."""
    from twin.mission.arm_contacts import _at_station, _fast
    from twin.mission.config import MissionConfig
    from twin.mission.printing import plan_print

    cfg = MissionConfig()
    i = [s.id for s in world.stations].index(sid)
    T, q_ready, ik = _at_station(sim, world, i)
    fp, q_stow, tl = _fast(sim, world, i, T, q_ready, ik)
    unit = world.unit(world.stations[i].unit)
    return plan_print(ik, list(unit.geometry.polylines), layers=unit.n_layers(world.walls),
                      layer_height_m=world.walls.layer_height_m, speed_m_s=cfg.print_speed_m_s,
                      spacing_m=cfg.ik_spacing_m, q_start=q_stow, q_ready=q_ready,
                      q_end=q_stow, travel_speed_rad_s=cfg.travel_speed_rad_s,
                      T_map_base_est=T, arm_base_xy=np.asarray(world.robot.arm_base_xy_m, float),
                      tilt=tl, approach=fp.entry(), leave=fp.exit(), joint_speed_rad_s=speeds)


def _rate_ratio(traj, speeds):
    """Each printing segment's largest joint speed as a fraction of that drive's top speed."""
    rate = np.abs(np.diff(traj.q, axis=0)) / np.diff(traj.t_s)[:, None]
    return (rate / speeds).max(axis=1)[traj.printing[1:]]


def test_printing_never_turns_a_joint_faster_than_its_drive(fzk):
    """FZK-Haus S11: at the path's 0.2 m/s A4 swings past the wrist singularity faster than its
    datasheet 2.37 rad/s; timed with the drives' speeds every printing segment stays within them (to
    rounding), the path's points and order unchanged. The paper workshop's S1, whose joints
    stay below a tenth of their speeds, keeps its timing bit for bit."""
    from twin.sim.simulation import Simulation

    sim = Simulation(fzk, threads=False)
    speeds = sim.arm_speed_rad_s
    fast = _full_plan(sim, fzk, "S11", None)
    assert _rate_ratio(fast, speeds).max() > 1.5  # the case is the one described
    slowed = _full_plan(sim, fzk, "S11", speeds)
    assert _rate_ratio(slowed, speeds).max() <= 1.0 + 1e-9
    np.testing.assert_array_equal(slowed.q, fast.q)
    np.testing.assert_array_equal(slowed.printed_m, fast.printed_m)
    assert slowed.t_s[-1] > fast.t_s[-1]
    paper = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    psim = Simulation(paper, threads=False)
    a = _full_plan(psim, paper, "S1", None)
    b = _full_plan(psim, paper, "S1", psim.arm_speed_rad_s)
    np.testing.assert_array_equal(a.t_s, b.t_s)
