"""Simulation layer: everything that touches MuJoCo (``tests/test_structure.py`` checks it).

Where things are: :mod:`twin.sim.simulation` owns a world's MjModel/MjData (with the scan twin,
:mod:`twin.sim.scan_rig`, and the printed walls, :mod:`twin.sim.walls`); every ray is cast in
:mod:`twin.sim.raycast` (the seam a GPU backend plugs into); the arm's kinematics and IK are
:mod:`twin.sim.ik` and the printer's warm-started :mod:`twin.sim.arm_ik`.

Importing this package selects the headless OpenGL backend (``MUJOCO_GL=osmesa`` unless the
user chose another) before any submodule imports mujoco.
"""

from twin.sim import gl as _gl  # noqa: F401
