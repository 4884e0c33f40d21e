"""The changes a mission makes to the simulated site (support legs, printed walls and where
they really land), each applied through :meth:`SiteChanges.change`, so every observer hears it
(``on_model_change``: a benchmark replays them on its own simulation)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from twin.mission.printing import print_offset
from twin.robot.observer import MissionObserver
from twin.sim import legs
from twin.sim.simulation import Simulation

FloatArray = NDArray[np.float64]
ModelChange = Callable[[Simulation], None]


class SiteChanges:
    """The plant's model changes (a base of :class:`~twin.mission.plant.Plant`, which holds
    the simulation, the observers and the base's state these read and write)."""

    sim: Simulation
    observers: list[MissionObserver]
    legs_down: bool

    def base_pose(self) -> FloatArray:
        return self.sim.base_pose()

    # -- model changes ----------------------------------------------------------------------
    def change(self, fn: ModelChange) -> None:
        """Apply a change of the model (walls, legs) and tell the observers."""
        for o in self.observers:
            o.on_model_change(fn)
        fn(self.sim)

    def place_base(self, T_world_base: Sequence[float]) -> None:
        self.sim.set_base_pose(T_world_base)

    def deploy_legs(self) -> None:
        """Support legs down where the base stands (paper 2.3.1); the base stops."""
        self.change(legs.deploy)
        self.legs_down = True

    def retract_legs(self) -> None:
        self.change(legs.retract)
        self.legs_down = False

    def set_wall_layers(self, unit: str, layers: int | None) -> None:
        """``layers`` of a unit printed (None: all of them, see WallState.set_layers)."""
        self.change(lambda s: s.walls.set_layers(unit, layers))

    def set_wall_progress(self, unit: str, printed_m: float) -> None:
        self.change(lambda s: s.walls.set_progress(unit, printed_m))

    def place_chunk(self, unit: str, chunk: str, T_world_design: FloatArray,
                    dz_m: float) -> None:
        """Lay one chunk where the nozzle really passed (``WallState.place_chunk``)."""
        self.change(lambda s: s.walls.place_chunk(unit, chunk, T_world_design, dz_m))

    def place_unit(self, unit: str, T_map_base_est: FloatArray) -> FloatArray:
        """Where a unit printed from the believed pose really lands: the rigid offset
        ``T_true * inv(T_est)`` is applied to its wall; returned for the report."""
        offset = print_offset(self.base_pose(), T_map_base_est)
        self.change(lambda s: s.walls.set_offset(unit, offset))
        return offset
