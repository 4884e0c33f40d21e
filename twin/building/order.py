"""Print order: every station stays reachable as the walls rise, and the robot gets out.

The reachability test is the mission's own planner (``twin.robot.path_planner.GridPathPlanner``):
printed units are obstacles with their half thickness, the footprint is dilated at the
target station's heading with half the world's clearance (the mission's fallback), and two
poses are connected when they lie in one 4-connected free region of that configuration
space (the A* the mission runs finds a path exactly then, up to its corner rule). A change
of heading needs the circle the footprint sweeps free at the station it leaves: the mission
turns on the spot before it translates.

Greedy: stations inside the finished building first (their interior walls go up while the shell is
open: the robot leaves a room through the walls still missing, not through a door narrower
than its 1.4 m), then the shell from outside. Within each group, from the current pose, the
nearest station that is reachable now and after whose unit every remaining station and the
exit (the home pose, outside the building) are still reachable. When none qualifies the
nearest reachable one is taken and the station is reported as walling something in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from tqdm import tqdm

from twin.building.footprint import FloatArray
from twin.robot.occupancy import Obstacle, polyline_obstacle
from twin.robot.path_planner import GridPathPlanner, sweep_free

CELL_M = 0.05  # the mission planner's grid (MissionConfig.grid_m)
#: The mission's planner falls back to half the world's clearance when the full one finds no
#: path (it stands 0.15 m off the wall it has just printed, and the grid's cells add up to
#: 0.035 m): connectivity is decided with that fallback.
CLEARANCE_FRACTION = 0.5


@dataclass(frozen=True)
class OrderItem:
    xy: tuple[float, float]
    yaw_deg: float
    polyline: FloatArray  # the unit's centreline
    half_thickness_m: float


@dataclass(frozen=True)
class Order:
    sequence: tuple[int, ...]  # indices into the items, in print order
    problems: tuple[str, ...]  # stations that wall in another one or the exit


class _Reach:
    def __init__(self, items: Sequence[OrderItem], bounds: tuple[float, float, float, float],
                 footprint_m: tuple[float, float], clearance_m: float,
                 extra: Sequence[Obstacle]) -> None:
        self.items, self.bounds, self.footprint = items, bounds, footprint_m
        self.clearance, self.extra = CLEARANCE_FRACTION * clearance_m, list(extra)
        self.cache: dict[tuple[frozenset[int], float], tuple[GridPathPlanner, np.ndarray]] = {}

    def labels(self, printed: frozenset[int], yaw_deg: float) -> tuple[GridPathPlanner, np.ndarray]:
        key = (printed, round(yaw_deg % 180.0, 6))  # the footprint is symmetric
        if key not in self.cache:
            obs = [polyline_obstacle(self.items[i].polyline, self.items[i].half_thickness_m,
                                     0.5 * CELL_M) for i in sorted(printed)] + self.extra
            gp = GridPathPlanner(self.bounds, obs, self.footprint, CELL_M)
            lab, _ = ndimage.label(~gp.cspace(math.radians(yaw_deg), self.clearance))
            self.cache[key] = (gp, lab)
        return self.cache[key]

    def ok(self, printed: frozenset[int], a_xy: Sequence[float], a_yaw_deg: float,
           b_xy: Sequence[float], yaw_deg: float) -> bool:
        gp, lab = self.labels(printed, yaw_deg)
        if abs((a_yaw_deg - yaw_deg + 180.0) % 360.0 - 180.0) > 1e-6 and \
                not sweep_free(gp, a_xy, 0.0):
            return False  # the mission turns on the spot first (twin.mission.loop.drive_to)
        ia, ib = gp.cell(a_xy), gp.cell(b_xy)
        if not (gp.inside(ia) and gp.inside(ib)):
            return False
        return bool(lab[ia] != 0 and lab[ia] == lab[ib])


def outside_region(pieces_xy: Sequence[tuple[FloatArray, float]], home_xy: Sequence[float],
                   yaw_deg: float, bounds: tuple[float, float, float, float],
                   footprint_m: tuple[float, float], clearance_m: float
                   ) -> Callable[[FloatArray], NDArray[np.bool_]]:
    """Which poses (n, 2) at ``yaw_deg`` lie in home's free region once every wall stands."""
    items = [OrderItem((0.0, 0.0), yaw_deg, p, h) for p, h in pieces_xy]
    reach = _Reach(items, bounds, footprint_m, clearance_m, ())
    gp, lab = reach.labels(frozenset(range(len(items))), yaw_deg)
    home = lab[gp.cell(home_xy)]

    def test(xy: FloatArray) -> NDArray[np.bool_]:
        ij = np.round((np.asarray(xy, float) - gp.origin) / gp.cell_m).astype(int)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < lab.shape[0]) & (ij[:, 1] >= 0) & (
            ij[:, 1] < lab.shape[1])
        out = np.zeros(len(ij), dtype=bool)
        out[ok] = (lab[ij[ok, 0], ij[ok, 1]] == home) & (home != 0)
        return out

    return test


def plan_order(items: Sequence[OrderItem], home_xy: tuple[float, float], home_yaw_deg: float,
               bounds: tuple[float, float, float, float], footprint_m: tuple[float, float],
               clearance_m: float, *, inside: Sequence[bool] | None = None,
               extra: Sequence[Obstacle] = (), progress: bool = False) -> Order:
    """Greedy print order (see the module docstring; ``progress``: a bar on stderr)."""
    reach = _Reach(items, bounds, footprint_m, clearance_m, extra)
    remaining = set(range(len(items)))
    printed: frozenset[int] = frozenset()
    cur, cur_yaw = home_xy, home_yaw_deg
    seq: list[int] = []
    problems: list[str] = []
    bar = tqdm(total=len(items), desc="print order", unit="station", disable=not progress,
               leave=False)
    while remaining:
        near = sorted(remaining, key=lambda i: (not (inside is not None and inside[i]),
                                                math.dist(cur, items[i].xy)))
        now = [i for i in near
               if reach.ok(printed, cur, cur_yaw, items[i].xy, items[i].yaw_deg)]
        pick = None
        for i in now:
            after = printed | {i}
            a, ay = items[i].xy, items[i].yaw_deg
            if all(reach.ok(after, a, ay, items[j].xy, items[j].yaw_deg)
                   for j in remaining - {i}) and reach.ok(after, a, ay, home_xy, home_yaw_deg):
                pick = i
                break
        if pick is None:
            pick = now[0] if now else near[0]
            problems.append(f"station {len(seq) + 1}: " + (
                "walls in a later station or the exit" if now else
                "unreachable from the previous station"))
        seq.append(pick)
        remaining.discard(pick)
        printed = printed | {pick}
        cur, cur_yaw = items[pick].xy, items[pick].yaw_deg
        bar.update()
    bar.close()
    return Order(tuple(seq), tuple(problems))


def check_order(items: Sequence[OrderItem], sequence: Sequence[int], home_xy: tuple[float, float],
                home_yaw_deg: float, bounds: tuple[float, float, float, float],
                footprint_m: tuple[float, float], clearance_m: float,
                extra: Sequence[Obstacle] = ()) -> list[str]:
    """Legs of a given order that cannot be driven (home -> 1 -> ... -> n -> home)."""
    reach = _Reach(items, bounds, footprint_m, clearance_m, extra)
    printed: frozenset[int] = frozenset()
    cur, cur_yaw = home_xy, home_yaw_deg
    bad = []
    for k, i in enumerate(sequence):
        if not reach.ok(printed, cur, cur_yaw, items[i].xy, items[i].yaw_deg):
            bad.append(f"leg {k} -> {k + 1}")
        printed = printed | {i}
        cur, cur_yaw = items[i].xy, items[i].yaw_deg
    if not reach.ok(printed, cur, cur_yaw, home_xy, home_yaw_deg):
        bad.append("last station -> exit")
    return bad
