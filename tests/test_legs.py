"""Support legs hold the platform while deployed and release it when retracted."""

from __future__ import annotations

import numpy as np

from twin.sim import legs
from twin.sim.simulation import Simulation


def test_legs_hold_against_the_arm_reaction_and_release(paper_world):
    with Simulation(paper_world, threads=False) as sim:
        st = paper_world.station("S9")
        moved = {}
        for deployed in (False, True):
            sim.set_base_pose((*st.xy, st.yaw_rad))
            if deployed:
                legs.deploy(sim)
                assert legs.deployed(sim)
            p0 = sim.base_pose()
            sim.data.qfrc_applied[sim.base_dof] = (8000.0, -5000.0, 3000.0)  # N, N, N m
            sim.step(1000)  # 2 s
            sim.data.qfrc_applied[:] = 0.0
            moved[deployed] = np.abs(sim.base_pose() - p0)
            legs.retract(sim)
            assert not legs.deployed(sim)
        assert np.all(moved[True] < 1e-3)  # held within a millimetre / milliradian
        assert moved[False][0] > 0.1  # a free base is pushed away by the same forces
        # once retracted the base drives again
        sim.data.ctrl[sim.base_actuators] = (0.5, 0.0, 0.0)
        x0 = sim.base_pose()[0]
        sim.step(500)
        assert sim.base_pose()[0] - x0 > 0.2


def test_wall_growth_keeps_the_legs_where_they_were_put_down(paper_world):
    """Growing a wall recomputes bounding volumes (mj_setConst); the weld target must stay."""
    with Simulation(paper_world, threads=False) as sim:
        st = paper_world.station("S1")
        sim.set_base_pose((*st.xy, st.yaw_rad))
        legs.deploy(sim)
        p0 = sim.base_pose()
        for k in range(1, 6):
            sim.walls.set_layers(st.unit, k)
            sim.step(100)
        np.testing.assert_allclose(sim.base_pose(), p0, atol=1e-3)
        assert sim.data.ncon == 0


def test_wall_growth_leaves_the_kinematics_at_the_current_state(paper_world):
    """After a wall grows (mj_setConst inside), positions read off the data (the nozzle the
    mission compares with its print path) are those of the current joints, not of qpos0."""
    with Simulation(paper_world, threads=False) as sim:
        st = paper_world.station("S2")
        sim.set_base_pose((*st.xy, st.yaw_rad))
        sim.reset("print_ready")
        sim.set_base_pose((*st.xy, st.yaw_rad))
        nozzle = sim.model.site("nozzle_site").id
        before = sim.data.site_xpos[nozzle].copy()
        for k in range(1, 4):
            sim.walls.set_layers(st.unit, k)  # each new layer grows the collision boxes
            np.testing.assert_allclose(sim.data.site_xpos[nozzle], before, atol=1e-12)
