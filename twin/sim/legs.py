"""The platform's four support legs: deployed while the arm prints, retracted to drive.

Modelled as the weld equality ``support_legs`` of ``models/robot/robot.xml`` between the
world and ``base_link``; deploying sets its target to the pose the base has at that moment
and activates it, so MuJoCo's constraint solver holds the base against the arm's reactions.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.sim.simulation import Simulation

EQ_NAME = "support_legs"


def _eq_id(sim: Simulation) -> int:
    return int(sim.model.equality(EQ_NAME).id)


def deploy(sim: Simulation) -> None:
    """Put the legs down where the base stands now."""
    eq = _eq_id(sim)
    x, y, yaw = sim.base_pose()
    # weld data: anchor (3) in body2's frame, relpose of body2 in body1 (pos 3, quat 4), scale
    sim.model.eq_data[eq, 0:3] = 0.0
    sim.model.eq_data[eq, 3:6] = (x, y, 0.0)
    sim.model.eq_data[eq, 6:10] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    sim.model.eq_data[eq, 10] = 1.0
    sim.data.eq_active[eq] = 1
    sim.data.qvel[sim.base_dof] = 0.0
    mujoco.mj_forward(sim.model, sim.data)


def retract(sim: Simulation) -> None:
    """Lift the legs: the base is free to drive again."""
    sim.data.eq_active[_eq_id(sim)] = 0


def deployed(sim: Simulation) -> bool:
    return bool(sim.data.eq_active[_eq_id(sim)])
