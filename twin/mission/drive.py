"""Plant side of the base: a body-frame twist becomes world-frame joint velocity targets.

The base's joints are world-frame slides and a yaw hinge (notes section 2), so the wheels'
physics is emulated by rotating the body twist with the TRUE yaw. This is the only place the
commanded motion meets the truth, and it is the plant, not the controller.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from twin.sim.simulation import Simulation


def apply_body_twist(sim: Simulation, twist_body: Sequence[float] | NDArray[np.float64]) -> None:
    yaw = float(sim.data.qpos[sim.base_qpos[2]])
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy, wz = (float(v) for v in twist_body)
    sim.data.ctrl[sim.base_actuators] = (c * vx - s * vy, s * vx + c * vy, wz)


def true_body_velocity(sim: Simulation) -> tuple[float, float, float]:
    """True base-frame (vx, vy, wz): the input of the wheel-odometry sensor model (Python
    floats: this runs twice per control tick)."""
    d = sim.data
    yaw = float(d.qpos[sim.base_qpos[2]])
    vx, vy, wz = d.qvel[sim.base_dof].tolist()
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx + s * vy, -s * vx + c * vy, wz
