"""Plant side of the base: a body-frame twist becomes world-frame joint velocity targets.

The base's joints are world-frame slides and a yaw hinge (notes section 2), so the wheels'
physics is emulated by rotating the body twist with the TRUE yaw. This is the only place the
commanded motion meets the truth, and it is the plant, not the controller.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.sim.simulation import Simulation


def apply_body_twist(sim: Simulation, twist_body: NDArray[np.float64]) -> None:
    yaw = float(sim.data.qpos[sim.base_qpos[2]])
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy, wz = (float(v) for v in twist_body)
    sim.data.ctrl[sim.base_actuators] = (c * vx - s * vy, s * vx + c * vy, wz)


def true_body_velocity(sim: Simulation) -> NDArray[np.float64]:
    """True base-frame (vx, vy, wz): the input of the wheel-odometry sensor model."""
    qpos, qvel = sim.data.qpos, sim.data.qvel
    yaw = float(qpos[sim.base_qpos[2]])
    vx, vy, wz = (float(qvel[i]) for i in sim.base_dof)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * vx + s * vy, -s * vx + c * vy, wz])
