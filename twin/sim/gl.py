"""Choose a headless OpenGL backend before mujoco is imported.

``MUJOCO_GL=osmesa`` is set when the user chose no backend (machines here have no display
and no GPU). Import this module before ``mujoco`` wherever rendering may happen.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
if os.environ["MUJOCO_GL"] == "osmesa":
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
