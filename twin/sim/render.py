"""Headless rendering (OSMesa by default) of a :class:`~twin.sim.simulation.Simulation`.

The renderer is a context manager and always closed (notes section 4: a renderer left to
the garbage collector at exit raises from ``osmesa.free``). An orthographic camera (the
``top`` view) gets a scale bar and the world's x/y axes drawn into the image
(:mod:`twin.sim.overlay`); ``render(data, lines_world=...)`` adds 3-D line segments (the
video's scan rays) to the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.sim.overlay import draw_legend, draw_scale_and_axes
from twin.sim.raycast import GROUP_COLLISION

#: The compiled model a renderer draws (for callers outside twin.sim, which import no mujoco).
SceneModel = mujoco.MjModel
CAMERAS = {"top": "site_top", "perspective": "site_overview"}
# the top view's colour key: twin.sim.builder's geoms as they come out of the top view's
# headlight (sampled from a rendered image, so the swatches match what one sees)
TOP_LEGEND = (("reflector (cap)", (255, 53, 64)), ("station", (72, 255, 113)),
              ("plan area", (95, 177, 255)), ("unit footprint (to print)", (215, 218, 109)),
              ("printed wall", (255, 255, 255)))


@dataclass(frozen=True)
class RenderConfig:
    width: int = 1280
    height: int = 720
    camera: str = "perspective"  # "top" | "perspective" | "follow" | a model camera name
    shadows: bool = False
    reflections: bool = False  # floor reflections render the scene twice
    scale_bar: bool = True  # orthographic cameras: scale bar and x/y axes (top: a colour key)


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

    def _camera(self) -> int | str | mujoco.MjvCamera:
        if self.config.camera == "follow":
            return self._follow
        return CAMERAS.get(self.config.camera, self.config.camera)

    def m_per_px(self) -> float | None:
        """Metres per pixel of an orthographic model camera (its ``fovy`` is the view's height
        in metres), None for a perspective one."""
        cam = self._camera()
        if isinstance(cam, mujoco.MjvCamera):
            return None
        i = self._model.camera(cam).id
        if int(self._model.cam_projection[i]) != int(mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC):
            return None
        return float(self._model.cam_fovy[i]) / self.config.height

    def render(self, data: mujoco.MjData, lines_world: NDArray[np.float64] | None = None,
               rgba: tuple[float, float, float, float] = (1.0, 0.15, 0.1, 0.9)
               ) -> NDArray[np.uint8]:
        """The image (height, width, 3); ``lines_world`` (n, 2, 3): segments drawn in the
        scene in ``rgba`` (as many as the scene has room for)."""
        self._r.update_scene(data, camera=self._camera(), scene_option=self._opt)
        if lines_world is not None:
            self._add_lines(np.asarray(lines_world, float), rgba)
        img = np.asarray(self._r.render()).copy()
        mpp = self.m_per_px() if self.config.scale_bar else None
        if mpp is None:
            return img
        img = draw_scale_and_axes(img, mpp)
        return draw_legend(img, TOP_LEGEND) if self.config.camera == "top" else img

    def _add_lines(self, lines: NDArray[np.float64], rgba: tuple[float, ...]) -> None:
        scn = self._r.scene
        colour = np.asarray(rgba, np.float32)
        for a, b in lines[: max(0, scn.maxgeom - scn.ngeom)]:
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), colour)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 2.0, a, b)
            scn.ngeom += 1

    def close(self) -> None:
        self._r.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
