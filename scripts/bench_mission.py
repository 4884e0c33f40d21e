"""Benchmark of the full-fidelity mission against the bare cost of its physics and ray casts.

Usage: .venv/bin/python scripts/bench_mission.py [--stations N] [--fast] [--seed S]

Runs the mission (2 x 3600 beams at the world's 50 Hz while driving, 2 Hz while printing, real
arm motion) and then times, on a fresh Simulation, the same number of ``mj_step`` calls (in
chunks of the control period) and of ``Simulation.scan`` calls, separately. Prints simulated
seconds, wall seconds, the real-time factor and the ratio of the mission's wall time to that
bare cost. It also prints the time the mission itself spent inside ``mj_step`` and the ray
casts: the replayed bare run has a static arm and no support-leg constraint, so its physics is
cheaper than the mission's own steps; both ratios are printed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from twin.mission.config import MissionConfig
from twin.mission.loop import mission_world, run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.sim.simulation import Simulation
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "paper_workshop.yaml"))
    ap.add_argument("--stations", type=int, default=None, help="run only the first N stations")
    ap.add_argument("--fast", action="store_true", help="fast printing")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    world = load_world(args.world)
    order = tuple(s.id for s in world.stations)[: args.stations]
    cfg = MissionConfig(fast_print=args.fast, station_order=order)
    maps = landmark_maps(world, survey_map(world, args.seed))
    r = run_mission(world, maps["optimized"], cfg, args.seed, progress=True)
    # bare cost: same physics steps and scans, nothing else
    with Simulation(mission_world(world, cfg)) as sim:
        sim.reset("print_ready")
        nstep = max(1, int(round(1.0 / (cfg.control_hz * sim.model.opt.timestep))))
        t0 = time.perf_counter()
        for _ in range(r.n_physics_steps // nstep):
            mujoco.mj_step(sim.model, sim.data, nstep=nstep)
        t_phys = time.perf_counter() - t0
        rng = np.random.default_rng(0)
        sim.walls.set_all(None)
        t0 = time.perf_counter()
        for _ in range(r.n_scans):
            sim.scan(rng)
        t_scan = time.perf_counter() - t0
    bare = t_phys + t_scan
    print(f"stations: {len(r.stations)} (printed {r.n_printed}), fast print: {args.fast}")
    print(f"simulated: {r.sim_s:.1f} s; wall: {r.wall_s:.1f} s; real-time factor: "
          f"{r.sim_s / r.wall_s:.1f}x")
    print(f"physics steps: {r.n_physics_steps} ({t_phys:.2f} s bare), scans: {r.n_scans} "
          f"x {len(sim.scanners)} scanners x {world.scanner.samples} beams ({t_scan:.2f} s bare)")
    print(f"bare cost: {bare:.2f} s; mission / bare: {r.wall_s / bare:.2f}x")
    inside = r.physics_wall_s + r.scan_wall_s
    print(f"inside the mission: mj_step {r.physics_wall_s:.2f} s, ray casts {r.scan_wall_s:.2f} s "
          f"= {inside:.2f} s; mission / (its own physics + casts): {r.wall_s / inside:.2f}x")
    print("goals: real-time factor >= 10x; overhead <= 1.3x the bare cost")
    st = r.error_stats()
    print(f"mean station error {st['mean_error_m'] * 1e3:.1f} mm, max "
          f"{st['max_error_m'] * 1e3:.1f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
