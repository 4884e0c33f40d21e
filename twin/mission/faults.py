"""The world's fault schedule in a running mission (issue 16): applied once per tick (a mission
observer's ``on_tick``), every start and end told to the observers as a ``fault`` event and
kept per station for the report, so that what happened to the site and what the robot did
about it stand side by side.

The faults act only through the simulation (:mod:`twin.sim.faults`); the robot learns of them, if
at all, through its sensors: the station report shows which reflectors its localizer excluded
and whether it printed.
"""

from __future__ import annotations

from typing import Protocol

from twin.robot.observer import MissionObserver
from twin.sim.faults import FaultEvent, FaultSchedule
from twin.sim.simulation import Simulation


def describe(e: FaultEvent) -> str:
    at = f" at {e.station}" if e.station else ""
    return f"t={e.t_s:.2f} s{at}: {e.phase} {e.description}"


class EventSink(Protocol):
    """Where a fault is told (the closed loop: ``event(station, kind, detail)`` to every
    observer)."""

    def event(self, station: str, kind: str, detail: str = "") -> None: ...


class MissionFaults(MissionObserver):
    """Per-tick fault application on ``sim``; ``station`` is the station the mission serves
    now (from ``on_station_start``). It holds objects, not a callback: a mission checkpoint
    stores it (``twin.tools.statefile`` rebuilds twin's classes, never a bound method)."""

    def __init__(self, schedule: FaultSchedule, sim: Simulation, events: EventSink) -> None:
        self.schedule = schedule
        self.sim = sim
        self.events = events
        self.station: str | None = None
        self._seen = 0

    def on_station_start(self, t_s: float, station: str) -> None:
        self.station = station

    def on_tick(self, t_s: float) -> None:
        for e in self.schedule.apply(self.sim, t_s, self.station):
            self.events.event(self.station or "", "fault", describe(e))

    def since_last(self) -> tuple[str, ...]:
        """Descriptions of the events since the last call, then the faults still active."""
        new = self.schedule.events[self._seen:]
        self._seen = len(self.schedule.events)
        started = {e.index for e in new}
        active = tuple(f"active: {f.describe()}" for f in self.schedule.active()
                       if f.index not in started)
        return tuple(describe(e) for e in new) + active

    def all_events(self) -> tuple[str, ...]:
        return tuple(describe(e) for e in self.schedule.events)
