"""MP4 of a mission and PNG stills, rendered headless while the mission runs.

``VideoRecorder`` is the mission's ``frame_hook``: the loop calls ``frame(sim, t)`` at the
video's frame rate in simulated time. With a :class:`~twin.mission.video_status.MissionStatus`
(an observer of the same mission) every frame carries a status panel (time, station, phase,
position error) and the scan rays to the reflectors. Shadows are off by default (notes
section 4: shadows dominate render cost on OSMesa). ``render_s`` / ``encode_s`` are the wall
seconds spent rendering (with the overlay) and encoding.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
from numpy.typing import NDArray

from twin.mission.video_status import MissionStatus
from twin.sim.overlay import draw_text_panel
from twin.sim.render import RenderConfig, SceneModel, SceneRenderer
from twin.sim.simulation import Simulation


class VideoRecorder:
    """Streams frames to an MP4 (imageio-ffmpeg) and saves stills at chosen stations."""

    def __init__(self, sim_model: SceneModel, path: str | Path, fps: float = 20.0,
                 width: int = 960, height: int = 540, camera: str = "perspective",
                 shadows: bool = False, *, stills_dir: str | Path | None = None,
                 still_stations: Iterable[str] = (), status: MissionStatus | None = None
                 ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.n_frames = 0
        self.status = status
        self.render_s = self.encode_s = 0.0
        self._renderer = SceneRenderer(sim_model, RenderConfig(width, height, camera, shadows))
        self._writer = iio2.get_writer(str(self.path), fps=fps, codec="libx264", quality=7,
                                       macro_block_size=2)  # yuv420p needs even sizes
        self._stills_dir = Path(stills_dir) if stills_dir is not None else self.path.parent
        self._still_stations = set(still_stations)
        self.stills: list[Path] = []

    def image(self, sim: Simulation, t_s: float) -> NDArray[np.uint8]:
        """The current state rendered, with the status panel and scan rays when tracked."""
        if self.status is None:
            return draw_text_panel(self._renderer.render(sim.view()), [f"t = {t_s:7.1f} s"])
        img = self._renderer.render(sim.view(), self.status.rays())
        return draw_text_panel(img, self.status.lines(t_s))

    def frame(self, sim: Simulation, t_s: float) -> None:
        """Render the current state as the next video frame."""
        t0 = time.perf_counter()
        img = self.image(sim, t_s)
        t1 = time.perf_counter()
        self._writer.append_data(img)
        self.render_s += t1 - t0
        self.encode_s += time.perf_counter() - t1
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

    def summary(self) -> str:
        """One line for the console: where the MP4 is, how long, and what it cost."""
        return (f"video: {self.path} ({self.n_frames} frames, {self.n_frames / self.fps:.0f} s "
                f"at {self.fps:g} fps; rendering {self.render_s:.0f} s, encoding "
                f"{self.encode_s:.0f} s wall)")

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
