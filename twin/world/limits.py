"""Size budgets of a world (issue 32, item 3): what the simulation and the planner would make
of it, counted from the file before anything is allocated, each refused with its limit."""

from __future__ import annotations

from collections.abc import Sequence

from twin.errors import InputError
from twin.tools.validate import Node
from twin.world.schema import World

#: Most cells of a site's planning grid (twin/mission/planner.py, refused before it is made).
#: Assumption: the planner peaks at about 80 bytes a cell (occupancy as float64, its padded
#: complex FFT, the search's cost and parent arrays): 16 million cells are about 1.3 GB, a
#: 200 m square at the mission's 5 cm grid (MissionConfig.grid_m).
MAX_GRID_CELLS = 16_000_000
PLAN_GRID_M = 0.05  # MissionConfig.grid_m's default: the grid the plan's budget is counted in
#: Longest stretch of one wall layer in one mesh chunk (m), twin/sim/builder.py's default.
DEFAULT_CHUNK_M = 0.6
#: Most wall chunks (one mesh geom each, and its boxes in the scan model) a world may make.
#: Assumption: the paper world makes about 850; MuJoCo compiles every chunk into all three
#: models, so 100 000 (over 100 such buildings) is past what a mission on one machine runs.
MAX_WALL_CHUNKS = 100_000


def check_plan_cells(pn: Node, size_m: Sequence[float]) -> None:
    cells = (size_m[0] / PLAN_GRID_M + 1) * (size_m[1] / PLAN_GRID_M + 1)
    if cells > MAX_GRID_CELLS:
        raise pn.error("size_m", f"a plan of at most {MAX_GRID_CELLS} cells of the "
                       f"{PLAN_GRID_M} m planning grid (about 200 x 200 m); this one has "
                       f"{cells:.3g}")


def check_wall_chunks(world: World, chunk_m: float = DEFAULT_CHUNK_M) -> None:
    """The units' layers cut into chunks of ``chunk_m`` number at most MAX_WALL_CHUNKS."""
    n = sum((u.geometry.length_m / chunk_m + 1.0) * u.n_layers(world.walls) for u in world.units)
    if n > MAX_WALL_CHUNKS:
        raise InputError(world.source, "units", f"walls of at most {MAX_WALL_CHUNKS} mesh "
                         f"chunks of {chunk_m} m a layer (these units make about {n:.3g})")
