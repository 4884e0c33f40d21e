"""Simulation layer: everything that touches MuJoCo.

Importing this package selects the headless OpenGL backend (``MUJOCO_GL=osmesa`` unless the
user chose another) before any submodule imports mujoco.
"""

from twin.sim import gl as _gl  # noqa: F401
