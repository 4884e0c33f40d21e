"""The robot placed at a pose in the simulated site, some units printed: its scans
(``twin scan``) or a rendered still (``twin render``), as library calls."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan
from twin.errors import InputError
from twin.world import World

#: Render camera names of the CLI and the model camera each is checked against.
CAMERA_CHECK = {"top": "site_top", "perspective": "site_overview", "follow": "site_top"}


def scan_at(world: World, units: Sequence[str], pose: tuple[float, float, float],
            seed: int) -> list[Scan]:
    """Both scanners' scans with the base at ``pose`` (x m, y m, yaw rad), ``units`` printed."""
    from twin.sim.simulation import Simulation

    with Simulation(world) as sim:
        for u in units:
            sim.walls.set_layers(u, None)
        sim.set_base_pose(pose)
        return sim.scan(np.random.default_rng(seed))


def render_still(world: World, units: Sequence[str], pose: tuple[float, float, float],
                 camera: str, size: tuple[int, int], shadows: bool = False,
                 log: Callable[[str], object] = lambda _: None) -> NDArray[np.uint8]:
    """A headless (OSMesa) RGB still, ``size`` (width, height) pixels, of the robot at
    ``pose`` with ``units`` printed, from ``camera`` (a CLI name or a camera of the model);
    ``log`` hears when the scene is built and rendering starts."""
    from twin.sim.render import RenderConfig, SceneRenderer
    from twin.sim.simulation import Simulation

    with Simulation(world, threads=False) as sim:
        try:
            sim.view_model.camera(CAMERA_CHECK.get(camera, camera))
        except KeyError:
            raise InputError("--camera", camera,
                             "top, perspective, follow or a camera of the model") from None
        for u in units:
            sim.walls.set_layers(u, None)
        sim.set_base_pose(pose)
        cfg = RenderConfig(width=size[0], height=size[1], camera=camera, shadows=shadows)
        log(f"rendering {size[0]}x{size[1]} (OSMesa)")
        with SceneRenderer(sim.view_model, cfg) as r:
            return r.render(sim.view())
