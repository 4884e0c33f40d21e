"""A video's frames and stills as a mission observer: ``frame(sim, t)`` every ``1 / rate_hz``
simulated seconds (at the control tick that reaches it) and ``still(sim, station)`` once a
station is done (:class:`~twin.mission.video.VideoRecorder` provides both)."""

from __future__ import annotations

from collections.abc import Callable

from twin.robot.observer import MissionObserver
from twin.sim.simulation import Simulation


class FrameObserver(MissionObserver):
    def __init__(self, sim: Simulation, frame: Callable[[Simulation, float], object],
                 rate_hz: float,
                 still: Callable[[Simulation, str], object] | None = None) -> None:
        if not rate_hz > 0:
            raise ValueError("FrameObserver.rate_hz must be > 0")
        self.sim, self.frame, self.still = sim, frame, still
        self.period_s = 1.0 / rate_hz
        self.next_s = 0.0

    def on_tick(self, t_s: float) -> None:
        if t_s + 1e-9 >= self.next_s:
            self.frame(self.sim, t_s)
            self.next_s += self.period_s

    def on_station_end(self, t_s: float, station: str) -> None:
        if self.still is not None:
            self.still(self.sim, station)
