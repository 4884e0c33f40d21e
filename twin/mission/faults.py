"""The world's fault schedule in a running mission (issue 16): applied once per tick as a plant
hook, every start and end told to the observers as a ``fault`` event and kept per station for
the report, so that what happened to the site and what the robot did about it stand side by side.

The faults act only through the simulation (:mod:`twin.sim.faults`); the robot learns of them, if
at all, through its sensors: the station report shows which reflectors its localizer excluded
and whether it printed.
"""

from __future__ import annotations

from collections.abc import Callable

from twin.mission.plant import Plant
from twin.sim.faults import FaultEvent, FaultSchedule


def describe(e: FaultEvent) -> str:
    at = f" at {e.station}" if e.station else ""
    return f"t={e.t_s:.2f} s{at}: {e.phase} {e.description}"


class MissionFaults:
    """Per-tick fault application; ``station`` is the station the mission serves now."""

    def __init__(self, schedule: FaultSchedule,
                 tell: Callable[[str, str, str], None] = lambda station, kind, detail: None
                 ) -> None:
        self.schedule = schedule
        self.tell = tell  # (station, kind, detail): the closed loop's event
        self.station: str | None = None
        self._seen = 0

    def hook(self, plant: Plant, t_s: float) -> None:
        for e in self.schedule.apply(plant.sim, t_s, self.station):
            self.tell(self.station or "", "fault", describe(e))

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
