"""Advancing the physics: the mission's stepper and MuJoCo's signs of a diverged state.

The plant (``twin.mission.plant``) steps through an injectable :data:`Stepper` (benchmarks and
tests pass their own) and stops the mission on the first :data:`UNSTABLE` warning: MuJoCo
resets mjData and goes on after one (a silent teleport of the robot)."""

from __future__ import annotations

from collections.abc import Callable

import mujoco

Stepper = Callable[[mujoco.MjModel, mujoco.MjData, int], None]
UNSTABLE = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
            mujoco.mjtWarning.mjWARN_BADQVEL)
#: indices of :data:`UNSTABLE` into ``mjData.warning`` (read per tick: plain ints)
UNSTABLE_INDEX = tuple(int(w) for w in UNSTABLE)


def mj_stepper(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> None:
    mujoco.mj_step(model, data, nstep=nstep)
