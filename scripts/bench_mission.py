"""Benchmark of the full-fidelity mission against the bare cost of its physics and ray casts.

Usage: .venv/bin/python scripts/bench_mission.py [--stations N] [--fast] [--seed S]
       [--preset ideal|datasheet|paper]

``--preset`` replaces the world's imperfection preset (default: the world file's own).

Runs the mission (2 x 3600 beams at the world's 50 Hz while driving, 2 Hz while printing, real
arm motion) and replays exactly the same ``mj_step`` calls and ``Simulation.scan`` calls on a
second Simulation, timing only those calls ("bare cost"):

* during the mission every control tick's integration state (``mj_getState``) is recorded
  before its ``mj_step`` (the mission's injectable stepper), with the tick of every scan (an
  observer) and of every change the mission makes to the model (wall progress and offsets,
  support legs: the observers' ``on_model_change``); nothing is monkeypatched;
* after each station (``on_station_end``) the replay catches up: per tick it applies the model
  changes due, restores the state (untimed) and times ``mj_step`` with the same ``nstep``, and
  times the scans cast after that tick. The physics is bit-identical to the mission's and the
  casts see the same robot and walls.

Interleaving keeps both measurements on the same stretch of machine time: this machine is
shared and its speed drifts by 10-20 % over minutes (a replay after the whole mission moved the
ratio between 1.31x and 1.51x for the same code). The hook's time and the recording's own cost
are taken off the mission's wall time (both printed). The time the mission itself spent inside
``mj_step`` and the casts is printed too, with that ratio.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from twin.core.scan import Scan
from twin.mission.config import MissionConfig
from twin.mission.loop import mission_world, run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.robot.observer import MissionObserver
from twin.sim.simulation import Simulation
from twin.world import load_world
from twin.world.imperfections import PRESETS_NAMES

ROOT = Path(__file__).resolve().parents[1]
GOAL_OVERHEAD = 1.15  # issue 18: the mission at most this multiple of its bare physics + casts
KIND = mujoco.mjtState.mjSTATE_INTEGRATION


class Recorder(MissionObserver):
    """The mission's stepper, change listener and observer: logs, per control tick, the state
    before ``mj_step``; model changes and scans are logged with their tick."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.size = mujoco.mj_stateSize(sim.model, KIND)
        self.ticks: list[tuple[np.ndarray, int]] = []  # (state, nstep) not yet replayed
        self.n_ticks = 0  # ticks recorded so far
        self.events: list[tuple[int, Callable[[Simulation], None]]] = []  # (tick, change)
        self.scans: list[int] = []  # ticks after which a scan was cast
        self.record_s = 0.0

    def step(self, m: mujoco.MjModel, d: mujoco.MjData, nstep: int) -> None:
        t0 = time.perf_counter()
        state = np.empty(self.size)
        mujoco.mj_getState(m, d, state, KIND)
        self.ticks.append((state, nstep))
        self.n_ticks += 1
        self.record_s += time.perf_counter() - t0
        mujoco.mj_step(m, d, nstep=nstep)

    def on_model_change(self, change: Callable[[Simulation], None]) -> None:
        self.events.append((self.n_ticks, change))

    def on_scans(self, t_s: float, scans: Sequence[Scan]) -> None:
        self.scans.append(self.n_ticks)


class Replay:
    """Replays recorded ticks and scans on its own Simulation, timing only mj_step and scan."""

    def __init__(self, sim: Simulation, rec: Recorder) -> None:
        self.sim, self.rec = sim, rec
        self.tick = 0  # next tick to replay
        self.n_event = self.n_scan = 0
        self.phys_s = self.scan_s = 0.0
        self.n_steps = 0
        self.rng = np.random.default_rng(0)
        # check: the replayed step lands where the mission's next tick starts (qpos)
        self._after = np.empty(rec.size)
        self._nq = sim.model.nq
        self.n_same = self.n_compared = 0

    def catch_up(self) -> None:
        rec, m, d = self.rec, self.sim.model, self.sim.data
        ticks, rec.ticks = rec.ticks, []
        for state, nstep in ticks:
            while self.n_event < len(rec.events) and rec.events[self.n_event][0] <= self.tick:
                rec.events[self.n_event][1](self.sim)
                self.n_event += 1
            if self.tick:
                q = slice(1, 1 + self._nq)  # the state starts with time, then qpos
                self.n_compared += 1
                self.n_same += bool(np.array_equal(state[q], self._after[q]))
            mujoco.mj_setState(m, d, state, KIND)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=nstep)
            self.phys_s += time.perf_counter() - t0
            mujoco.mj_getState(m, d, self._after, KIND)
            self.n_steps += nstep
            self.tick += 1
            while self.n_scan < len(rec.scans) and rec.scans[self.n_scan] <= self.tick:
                t0 = time.perf_counter()
                self.sim.scan(self.rng)
                self.scan_s += time.perf_counter() - t0
                self.n_scan += 1


def main() -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "paper_workshop.yaml"))
    ap.add_argument("--stations", type=int, default=None, help="run only the first N stations")
    ap.add_argument("--fast", action="store_true", help="fast printing")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--preset", choices=PRESETS_NAMES, default=None,
                    help="imperfection preset (default: the world file's)")
    args = ap.parse_args()
    world = load_world(args.world, preset=args.preset)
    order = tuple(s.id for s in world.stations)[: args.stations]
    cfg = MissionConfig(fast_print=args.fast, station_order=order)
    maps = landmark_maps(world, survey_map(world, args.seed))
    mworld = mission_world(world, cfg)
    with Simulation(mworld) as sim, Simulation(mworld) as bare:
        rec = Recorder(sim)
        replay = Replay(bare, rec)
        hook_s = [0.0]

        class CatchUp(MissionObserver):
            def on_station_end(self, t_s: float, station: str) -> None:
                t0 = time.perf_counter()
                replay.catch_up()
                hook_s[0] += time.perf_counter() - t0

        r = run_mission(world, maps["optimized"], cfg, args.seed, progress=True, sim=sim,
                        observers=[rec, CatchUp()], stepper=rec.step)
        replay.catch_up()  # whatever came after the last station
    assert replay.n_steps == r.n_physics_steps and replay.n_scan == r.n_scans
    wall = r.wall_s - hook_s[0] - rec.record_s
    bare_s = replay.phys_s + replay.scan_s
    print(f"stations: {len(r.stations)} (printed {r.n_printed}), fast print: {args.fast}, "
          f"imperfections: {world.imperfections.preset}")
    print(f"simulated: {r.sim_s:.1f} s; wall: {wall:.1f} s (without the interleaved replay "
          f"{hook_s[0]:.1f} s and the recording {rec.record_s:.2f} s); real-time factor: "
          f"{r.sim_s / wall:.1f}x")
    print(f"physics steps: {r.n_physics_steps} in {r.n_control_ticks} ticks ({replay.phys_s:.2f}"
          f" s bare), scans: {r.n_scans} x {len(sim.scanners)} scanners x "
          f"{mworld.scanner.samples} beams ({replay.scan_s:.2f} s bare)")
    print(f"replayed steps ending where the mission's next tick began (bit-identical qpos): "
          f"{replay.n_same} of {replay.n_compared} (the rest: base placed or legs set)")
    print(f"bare cost: {bare_s:.2f} s; mission / bare: {wall / bare_s:.2f}x")
    inside = r.physics_wall_s + r.scan_wall_s
    print(f"inside the mission: mj_step {r.physics_wall_s:.2f} s, ray casts {r.scan_wall_s:.2f} s "
          f"= {inside:.2f} s; mission / (its own physics + casts): {wall / inside:.2f}x")
    ratio = wall / bare_s
    print(f"goals: real-time factor >= 10x; mission / bare <= {GOAL_OVERHEAD}x (issue 18): "
          f"{'met' if ratio <= GOAL_OVERHEAD else 'NOT met'} ({ratio:.2f}x)")
    st = r.error_stats()
    print(f"mean station error {st['mean_error_m'] * 1e3:.1f} mm, max "
          f"{st['max_error_m'] * 1e3:.1f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
