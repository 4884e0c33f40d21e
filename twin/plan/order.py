"""Station (build) order for a fixed layout: the order that keeps the worst station best.

What a station sees on arrival depends on which units stand, i.e. on the order. A ray is
stopped when any standing unit (or the robot) stops it, so the free/blocked state of every ray
with a set U of units standing is the AND over u in U of its state with u alone: the rays are
cast once per (station, single unit) in the scan model (:func:`twin.plan.visibility.
cast_rays`), and any order is then evaluated without casting again.

Objective, to minimise lexicographically over the stations at their arrival phase: stations
seeing fewer than k reflectors, minus the smallest visible count, the worst GDOP. Search: the
world's order (the paper's) as the baseline, then seeded first-improvement local search over
swaps and insertions. Whether the robot can still drive to a station between the walls printed
before it is not checked here (the mission planner decides: ``twin run --stations ORDER``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.plan.geometry import batch_gdop
from twin.plan.spec_types import PlanSpec
from twin.plan.visibility import cast_rays, hide_reflectors, posture_qpos
from twin.sim.simulation import Simulation
from twin.world import World

BoolArray = NDArray[np.bool_]


class OrderModel:
    """Per-station, per-unit ray states of one layout; evaluates any station order."""

    def __init__(self, world: World, postures: Sequence[str], k: int) -> None:
        self.world = world
        self.k = k
        self.ids = [s.id for s in world.stations]
        self.units = [s.unit for s in world.stations]
        xy = np.array([r.xy for r in world.reflectors], float)
        self.xy = xy
        n_s, n_u = len(world.stations), len(self.units)
        with Simulation(world, threads=False) as sim:
            hide_reflectors(sim)
            sim.reset()
            qs = [posture_qpos(sim, p) for p in postures]
            self.T_bs = np.array([e.T_base_scanner for e in sim.extrinsics()], float)
            n_sc = len(sim.scanners)
            self.ok = np.ones((n_s, n_sc, len(xy)), dtype=bool)
            self.free = np.ones((n_s, n_u + 1, n_sc, 3, len(xy)), dtype=bool)  # [.., 0] = none
            for u in range(n_u + 1):
                sim.walls.set_all(0)
                if u > 0:
                    sim.walls.set_layers(self.units[u - 1], None)
                for i, s in enumerate(world.stations):
                    sim.set_base_pose((s.xy[0], s.xy[1], s.yaw_rad))
                    for q in qs:
                        sim.set_arm_qpos(q.tolist())
                        ok, free = cast_rays(sim, xy)
                        self.free[i, u] &= free
                        if u == 0:
                            self.ok[i] &= ok
        self.T = np.array([[s.xy[0], s.xy[1], s.yaw_rad] for s in world.stations], float)

    def evaluate(self, order: Sequence[int]) -> dict[str, Any]:
        """Visible count and GDOP of every station at its arrival phase under ``order``."""
        n_s = len(order)
        vis = np.zeros_like(self.ok)
        standing = np.zeros(len(self.units) + 1, dtype=bool)
        standing[0] = True
        for j, i in enumerate(order):
            free = self.free[i, standing].all(axis=0)  # (scanners, 3, m)
            vis[i] = self.ok[i] & free.all(axis=1)
            standing[1 + order[j]] = True  # station i's unit is printed before the next
        count = vis.any(axis=1).sum(axis=1)
        g = batch_gdop(self.T, self.T_bs, self.xy, vis)
        below = int((count < self.k).sum())
        worst = int(np.argmin(count))
        return {"order": [self.ids[i] for i in order], "stations_below_k": below,
                "min_visible": int(count.min()), "worst_station": self.ids[worst],
                "worst_gdop": float(g.max()) if np.isfinite(g).all() else None,
                "key": (below, -int(count.min()), float(g.max())), "n": n_s}


def search_order(world: World, spec: PlanSpec, workers: int = 1,
                 log: Callable[[str], None] = print) -> dict[str, Any]:
    """Baseline (world order) and the best order found; both printed."""
    del workers  # the casts take well under a second: no executor needed
    model = OrderModel(world, spec.requirements.arm_postures, spec.requirements.k)
    rng = np.random.default_rng(spec.optimizer.seed)
    cur = list(range(len(world.stations)))
    base = model.evaluate(cur)
    best = base
    n = len(cur)
    for _ in range(spec.order_iterations):
        a, b = (int(v) for v in rng.choice(n, size=2, replace=False))
        cand = cur.copy()
        if rng.random() < 0.5:
            cand[a], cand[b] = cand[b], cand[a]
        else:
            cand.insert(b, cand.pop(a))
        ev = model.evaluate(cand)
        if ev["key"] < best["key"]:
            cur, best = cand, ev
    for name, ev in (("baseline (world order)", base), ("best order found", best)):
        g = "inf" if ev["worst_gdop"] is None else f"{ev['worst_gdop']:.2f}"
        log(f"station order {name}: {','.join(ev['order'])}: stations below k "
            f"{ev['stations_below_k']}, worst visible {ev['min_visible']} ({ev['worst_station']}"
            f"), worst GDOP {g}")
    return {"baseline": {k: v for k, v in base.items() if k != "key"},
            "best": {k: v for k, v in best.items() if k != "key"},
            "iterations": spec.order_iterations}
