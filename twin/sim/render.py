"""Headless rendering (OSMesa by default) of a :class:`~twin.sim.simulation.Simulation`.

The renderer is a context manager and always closed (notes section 4: a renderer left to
the garbage collector at exit raises from ``osmesa.free``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.sim.walls import GROUP_COLLISION

CAMERAS = {"top": "site_top", "perspective": "site_overview"}


@dataclass(frozen=True)
class RenderConfig:
    width: int = 1280
    height: int = 720
    camera: str = "perspective"  # "top" | "perspective" | "follow" | a model camera name
    shadows: bool = False
    reflections: bool = False  # floor reflections render the scene twice


class SceneRenderer:
    """Renders a model (a Simulation's ``view_model``, its data from ``view()``); one OpenGL
    context, closed on exit."""

    def __init__(self, model: mujoco.MjModel, config: RenderConfig) -> None:
        if config.width > model.vis.global_.offwidth or config.height > model.vis.global_.offheight:
            model.vis.global_.offwidth = max(config.width, model.vis.global_.offwidth)
            model.vis.global_.offheight = max(config.height, model.vis.global_.offheight)
        self.config = config
        self._r = mujoco.Renderer(model, height=config.height, width=config.width)
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = config.shadows
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = config.reflections
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 1
        self._opt.geomgroup[GROUP_COLLISION] = 0
        self._opt.sitegroup[:] = 0
        self._model = model
        self._follow = mujoco.MjvCamera()
        self._follow.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._follow.trackbodyid = model.body("base_link").id
        self._follow.distance, self._follow.elevation, self._follow.azimuth = 9.0, -35.0, -120.0

    def render(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        cam: int | str | mujoco.MjvCamera
        if self.config.camera == "follow":
            cam = self._follow
        else:
            cam = CAMERAS.get(self.config.camera, self.config.camera)
        self._r.update_scene(data, camera=cam, scene_option=self._opt)
        return np.asarray(self._r.render()).copy()

    def close(self) -> None:
        self._r.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
