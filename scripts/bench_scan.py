"""Benchmark: one double scan (2 x 3600 beams) in the paper world, and one layer change;
the imperfect scanner (datasheet preset) standing and driving, and the cost of its sub-beam
footprint (the same scans with the footprint switched off).

Prints medians over repeated runs measured in this one process (the machine is shared:
compare ratios within a run, not figures across runs).

    .venv/bin/python scripts/bench_scan.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from twin.sim.simulation import Simulation
from twin.world import SOURCES, load_world

ROOT = Path(__file__).resolve().parents[1]


def median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts)


def imperfect_rows(path: str, st, repeats: int) -> list[tuple[str, float]]:
    """Datasheet preset, all walls printed, 1 thread: standing, driving, footprint off."""
    from dataclasses import replace

    rows = []
    rng = np.random.default_rng(0)
    full = load_world(path, preset="datasheet")
    imp = full.imperfections
    cases = (("datasheet preset", imp),
             ("datasheet without footprint", imp.restricted(set(SOURCES) - {"footprint"})))
    for label, im in cases:
        with Simulation(replace(full, imperfections=im), threads=False) as sim:
            sim.set_base_pose((*st.xy, st.yaw_rad))
            sim.walls.set_all(None)
            rows.append((f"double scan, {label}, standing, 1 thread",
                         median_ms(lambda s=sim: s.scan(rng), repeats)))
            sim.data.qvel[sim.base_dof] = [0.5, 0.0, 0.3]  # mission limits: 0.5 m/s, 0.3 rad/s
            rows.append((f"double scan, {label}, driving 0.5 m/s + 0.3 rad/s, 1 thread",
                         median_ms(lambda s=sim: s.scan(rng), repeats)))
    (_, fp_stand), (_, fp_drive), (_, no_stand), (_, no_drive) = rows
    rows.append(("sub-beam footprint cost, standing (difference)", fp_stand - no_stand))
    rows.append(("sub-beam footprint cost, driving (difference)", fp_drive - no_drive))
    return rows


def main() -> None:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "paper_workshop.yaml"))
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    world = load_world(args.world)
    t0 = time.perf_counter()
    sim_mt = Simulation(world, threads=True)
    build_s = time.perf_counter() - t0
    sim_st = Simulation(world, threads=False)
    rng = np.random.default_rng(0)
    st = world.station("S7")
    rows = []
    for sim, label in ((sim_st, "1 thread"), (sim_mt, "2 threads")):
        sim.set_base_pose((*st.xy, st.yaw_rad))
        for printed, name in ((0, "no walls"), (None, "all walls printed")):
            sim.walls.set_all(printed)
            rows.append((f"double scan, {name}, {label}",
                         median_ms(lambda s=sim: s.scan(rng), args.repeats)))
    unit = world.units[0].id
    n = world.units[0].n_layers(world.walls)
    k = [0]

    def layer_change() -> None:
        k[0] = (k[0] + 1) % (n + 1)
        sim_mt.walls.set_layers(unit, k[0])

    rows.append(("one layer change (one unit, both models)", median_ms(layer_change, 2000)))

    def progress_step() -> None:
        k[0] = (k[0] + 1) % 1000
        sim_mt.walls.set_progress(unit, 0.01 * k[0])

    rows.append(("one print-progress update (set_progress)", median_ms(progress_step, 2000)))
    rows.append(("unit offset (set_offset incl. mj_setConst)",
                 median_ms(lambda: sim_mt.walls.set_offset(unit, np.array([0.01, 0.0, 0.001])),
                           200)))
    rows += imperfect_rows(args.world, st, args.repeats)
    print(f"world {world.name}: model {sim_mt.model.ngeom} geoms, scan model "
          f"{sim_mt.scan_model.ngeom} geoms, {world.scanner.samples} beams per scanner; "
          f"build {build_s:.2f} s")
    w = max(len(r[0]) for r in rows)
    for name, ms in rows:
        print(f"{name:<{w}}  {ms:8.3f} ms")
    print("goal: a double scan at most 3 ms with all walls printed")
    sim_mt.close()
    sim_st.close()


if __name__ == "__main__":
    main()
