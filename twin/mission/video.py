"""MP4 of a mission and PNG stills, rendered headless while the mission runs.

``VideoRecorder`` is the mission's ``frame_hook``: the loop calls ``frame(sim, t)`` at the
video's frame rate in simulated time. Shadows are off by default (notes section 4: shadows
dominate render cost on OSMesa).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

import imageio.v2 as iio2
import imageio.v3 as iio
import mujoco

from twin.sim.render import RenderConfig, SceneRenderer
from twin.sim.simulation import Simulation


class VideoRecorder:
    """Streams frames to an MP4 (imageio-ffmpeg) and saves stills at chosen stations."""

    def __init__(self, sim_model: mujoco.MjModel, path: str | Path, fps: float = 20.0,
                 width: int = 960, height: int = 540, camera: str = "perspective",
                 shadows: bool = False, stills_dir: str | Path | None = None,
                 still_stations: Iterable[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.n_frames = 0
        self._renderer = SceneRenderer(sim_model, RenderConfig(width, height, camera, shadows))
        self._writer = iio2.get_writer(str(self.path), fps=fps, codec="libx264", quality=7,
                                       macro_block_size=2)  # yuv420p needs even sizes
        self._stills_dir = Path(stills_dir) if stills_dir is not None else self.path.parent
        self._still_stations = set(still_stations)
        self.stills: list[Path] = []

    def frame(self, sim: Simulation, t_s: float) -> None:
        """Render the current state as the next video frame."""
        self._writer.append_data(self._renderer.render(sim.view()))
        self.n_frames += 1

    def still(self, sim: Simulation, station_id: str) -> Path | None:
        """Save a PNG still if ``station_id`` is one of the chosen stations."""
        if station_id not in self._still_stations:
            return None
        self._stills_dir.mkdir(parents=True, exist_ok=True)
        p = self._stills_dir / f"station_{station_id}.png"
        iio.imwrite(p, self._renderer.render(sim.view()))
        self.stills.append(p)
        return p

    def close(self) -> None:
        try:
            self._writer.close()
        finally:
            self._renderer.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
