"""Search on a configuration-space grid: A* on the 8-connected grid (no corner cutting,
octile heuristic) and greedy shortcut smoothing by line of sight."""

from __future__ import annotations

import heapq
import math

import numpy as np

from twin.robot.occupancy import BoolArray, FloatArray, OccupancyGrid

Cell = tuple[int, int]


class PlanningError(RuntimeError):
    """No collision-free path between two poses."""


def astar(blocked: BoolArray, s: Cell, g: Cell) -> list[Cell]:
    """Cells of the shortest 8-connected path from ``s`` to ``g`` on the free cells of
    ``blocked``; PlanningError when there is none."""
    nx, ny = blocked.shape
    for name, c in (("start", s), ("goal", g)):
        if not (0 <= c[0] < nx and 0 <= c[1] < ny):
            raise PlanningError(f"{name} outside the planning grid")
        if blocked[c]:
            raise PlanningError(f"{name} in collision")
    free = ~blocked
    cost = np.full(blocked.shape, np.inf)
    parent = np.full(blocked.shape + (2,), -1, dtype=np.int64)
    cost[s] = 0.0
    moves = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
             (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)),
             (-1, -1, math.sqrt(2))]
    gi, gj = g

    def h(i: int, j: int) -> float:
        dx, dy = abs(i - gi), abs(j - gj)
        return (dx + dy) + (math.sqrt(2) - 2.0) * min(dx, dy)

    heap = [(h(*s), 0.0, s[0], s[1])]
    closed = np.zeros(blocked.shape, dtype=bool)
    while heap:
        _, cst, i, j = heapq.heappop(heap)
        if closed[i, j]:
            continue
        closed[i, j] = True
        if (i, j) == g:
            out = [(i, j)]
            while (i, j) != s:
                i, j = (int(v) for v in parent[i, j])
                out.append((i, j))
            return out[::-1]
        for di, dj, w in moves:
            a, b = i + di, j + dj
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and not closed[a, b]:
                if di and dj and not (free[i + di, j] and free[i, j + dj]):
                    continue  # no corner cutting
                nc = cst + w
                if nc < cost[a, b]:
                    cost[a, b] = nc
                    parent[a, b] = (i, j)
                    heapq.heappush(heap, (nc + h(a, b), nc, a, b))
    raise PlanningError("goal not reachable")


def shortcut(grid: OccupancyGrid, blocked: BoolArray, pts: FloatArray) -> FloatArray:
    """``pts`` with every waypoint skipped that a straight free line can (greedy)."""
    out = [pts[0]]
    i = 0
    n = len(pts)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not grid.line_free(blocked, pts[i], pts[j]):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)
