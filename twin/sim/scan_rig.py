"""The scan twin of a world: the lighter compiled model scans are cast in, one ``MjData`` per
scanner, the scanners themselves and the thread pool that casts them in parallel.

:class:`twin.sim.simulation.Simulation` owns one; the scanners' rays go through
:mod:`twin.sim.raycast`.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan
from twin.errors import InputError
from twin.sim.builder import ROBOT_ROOT, build_model
from twin.sim.imperfect_scan import ScanContext
from twin.sim.scanner import ScannerSim
from twin.world.schema import World


class ScanRig:
    """Scan model, its datas and the scanners of a world (see the module docstring)."""

    def __init__(self, world: World, chunk_m: float, threads: bool) -> None:
        # Scans are cast in a lighter twin of the model (see builder.build_spec).
        self.model = build_model(world, chunk_m, for_scans=True)
        imp = world.imperfections
        names = world.robot.scanners
        for name, _ in imp.scanners:
            if name not in names:
                raise InputError(world.source, f"imperfections.scanners.{name}",
                                 f"a scanner body name (one of {', '.join(names)})")
        self.imperfect = imp.scanner_active
        self.scanners = [ScannerSim(self.model, b, world.scanner_for(b), ROBOT_ROOT,
                                    (imp.scanner, imp.terms(b)) if self.imperfect else None)
                         for b in names]
        for s in self.scanners:  # `enabled: false` in the world: a scanner without returns
            s.blind = not world.scanner_enabled(s.name)
        # One MjData per scanner: mj_multiRay allocates its per-geom bounding angles and
        # elimination flags on the mjData's stack (mj_markStack/mj_freeStack, not thread-safe
        # without a bound MuJoCo thread pool). Two scanners casting on the pool into ONE
        # mjData raced on that stack: rarely, one cast overwrote the other's buffers and a
        # scan differed between runs of one seed (issue 16, item 5).
        self.datas = [mujoco.MjData(self.model) for _ in range(max(1, len(self.scanners)))]
        self._pool = (ThreadPoolExecutor(max_workers=len(self.scanners) - 1)
                      if threads and len(self.scanners) > 1 else None)

    @property
    def cast_threads(self) -> int:
        """Threads casting one scan: the calling one, plus the pool's (one per further
        scanner) when built with ``threads=True``."""
        return 1 if self._pool is None else len(self.scanners)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __getstate__(self) -> dict[str, object]:
        """Saved (a mission checkpoint) with its MjModel and MjDatas whole, not the thread
        pool: restoring starts a new one."""
        state = self.__dict__.copy()
        state["_pool"] = self._pool is not None
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        threaded = bool(state.pop("_pool"))
        self.__dict__.update(state)
        self._pool = (ThreadPoolExecutor(max_workers=len(self.scanners) - 1)
                      if threaded else None)

    def sync(self, qpos: NDArray[np.float64], time_s: float) -> None:
        """The robot's joint state into every scan data, kinematics refreshed."""
        for d in self.datas:
            d.qpos[:] = qpos
            d.time = time_s
            mujoco.mj_kinematics(self.model, d)

    def scan(self, t_s: float, rng: np.random.Generator, ctx: ScanContext | None) -> list[Scan]:
        """One scan of every scanner at the synced state; one generator per scanner drawn
        from ``rng``."""
        seeds = rng.integers(0, 2**63 - 1, size=len(self.scanners))
        gens = [np.random.default_rng(int(s)) for s in seeds]
        if self._pool is None:
            return [s.scan(self.model, d, t_s, g, ctx)
                    for s, d, g in zip(self.scanners, self.datas, gens, strict=True)]
        # the first scanner on the calling thread, the others on the pool: the caller is
        # running already, while waking an idle worker costs ~0.5 ms on this VM (measured:
        # 2.3 ms per double scan in a tight loop, 3.3 ms with 1.4 ms idle between scans)
        futures = [self._pool.submit(s.scan, self.model, d, t_s, g, ctx)
                   for s, d, g in zip(self.scanners[1:], self.datas[1:], gens[1:],
                                      strict=True)]
        first = self.scanners[0].scan(self.model, self.datas[0], t_s, gens[0], ctx)
        return [first] + [f.result() for f in futures]
