"""Benchmark the sweep executor: how static runs scale with the cores (1 -> 2 workers, local
and on a 2-node local Ray cluster), the executor's cast-thread sizing, and its per-run overhead.

The spec: the paper world at 720 beams per scan, phases "arrival" (15 stations), map = truth,
N layouts that each add one reflector outside the plan (every run a distinct world, so the
worker's Simulation cache helps no configuration), one seed. Configurations, each repeated
``--repeats`` times, interleaved (A B C A B C ...) so a drifting host load hits all alike:

  A  1 worker,  1 cast thread   (one core: the baseline)
  B  2 workers, 1 cast thread   (what the executor picks for --workers 2)
  C  1 worker,  2 cast threads  (what the executor picks for --workers 1 on 2 cores)

Printed first: the host's ceiling, 2 processes of a physics kernel that shares nothing against
one (:func:`host_ceiling`), which bounds every 1 -> 2 ratio below. Then: median wall time
with its spread (max - min over median), runs per minute, the
1 -> 2 worker speed-up B/A as the median of the per-repeat ratios (adjacent runs: the load
drift cancels) with their range, per-core efficiency (speed-up / cores used), and "steady"
figures with the pool start-up (time to the first result of a no-op task) taken out. The
host's cores and load average come first and last: a load above the cores means the runs
shared them with other work, and the ratios, not the times, are what to read.

    .venv/bin/python scripts/bench_sweep.py [--runs 32] [--repeats 3] [--noop 200] [--ray]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from twin.sweep.executor import cast_threads, execute, local_results, run_sweep
from twin.sweep.params import expand
from twin.sweep.spec import load_spec
from twin.sweep.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]
GOAL_RATIO = 1.8


def bench_spec(tmp: Path, n: int) -> Path:
    lines = [f"base_world: {ROOT / 'worlds' / 'paper_workshop.yaml'}", "name: bench",
             "mode: static", "map_source: truth", "phases: arrival", "seeds: [0]", "params:",
             "  scanner_samples: 720", "  layouts:"]
    for i in range(n):
        lines.append(f"    - {{name: b{i}, add: [{{id: x{i}, xy: [-1.6, {1.0 + 1.1 * i:.2f}]}}]}}")
    p = tmp / "bench.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def host() -> str:
    la = os.getloadavg()
    return (f"host: {os.cpu_count()} cores, load average {la[0]:.2f} / {la[1]:.2f} / "
            f"{la[2]:.2f} (1 / 5 / 15 min)")


def first_result_s(results: Callable[[list[dict[str, Any]]], Iterator[Any]], n: int) -> float:
    """Time to the first result of ``n`` no-op tasks on a fresh pool (spawn + imports)."""
    t0 = time.perf_counter()
    gen = results([{"kind": "noop", "run_key": f"{i:024x}"} for i in range(n)])
    next(gen)
    t = time.perf_counter() - t0
    for _ in gen:
        pass
    return t


def noop_overhead(tmp: Path, m: int) -> tuple[float, float]:
    """(per-run overhead s, first-result latency s) of m no-op tasks via pool + store."""
    from twin.sweep.params import Run

    runs = [Run(i, i, f"{i:024x}", f"{i:024x}", 0, {"noop": True}) for i in range(m)]
    tasks = [{"kind": "noop", "run_key": r.run_key} for r in runs]
    with ResultStore.create_or_resume(tmp / "noop", "noop", {}) as store:
        t0 = time.perf_counter()
        first = [0.0]

        class Timed:
            def commit(self, *a: object) -> None:
                if not first[0]:
                    first[0] = time.perf_counter() - t0
                store.commit(*a)  # type: ignore[arg-type]

        out = execute(runs, tasks, Timed(), total=m, skipped=0, workers=1, progress=False)
    return (out.wall_s - first[0]) / max(m - 1, 1), first[0]


def spread(xs: list[float]) -> str:
    med = statistics.median(xs)
    return f"spread {(max(xs) - min(xs)) / med * 100:.0f} % ({', '.join(f'{x:.2f}' for x in xs)})"


def recorded_threads(out: Path) -> set[int]:
    import json
    import sqlite3

    con = sqlite3.connect(str(out / "results.sqlite"))
    try:
        return {int(json.loads(r[0]).get("cast_threads", 0))
                for r in con.execute("SELECT info_json FROM runs")}
    finally:
        con.close()


def ratio_line(name: str, walls_a: list[float], walls_b: list[float], cores_b: int,
               start_a: float, start_b: float, goal: bool = True) -> float:
    """Print the B/A speed-up (median of per-repeat ratios), its range and per-core
    efficiency (B on ``cores_b`` cores, A on one), with and without pool start; return the
    steady median ratio."""
    r = [a / b for a, b in zip(walls_a, walls_b, strict=True)]
    rs = [(a - start_a) / max(b - start_b, 1e-9) for a, b in zip(walls_a, walls_b, strict=True)]
    m, ms = statistics.median(r), statistics.median(rs)
    line = (f"{name}: {ms:.2f}x steady (per repeat {min(rs):.2f} - {max(rs):.2f}), "
            f"{m:.2f}x including pool start ({min(r):.2f} - {max(r):.2f})")
    if goal:
        line += (f"; per-core efficiency {ms / cores_b * 100:.0f} % steady, "
                 f"{m / cores_b * 100:.0f} % including start (goal >= {GOAL_RATIO}x: "
                 f"{'met' if ms >= GOAL_RATIO else 'NOT met'} steady, "
                 f"{'met' if m >= GOAL_RATIO else 'not met'} including start)")
    print(line)
    return ms


def _kernel(seconds: float) -> float:
    """Single-threaded MuJoCo physics (the stepped paper model) for about ``seconds``; returns
    steps per second. Module level: it runs in pool workers."""
    import mujoco

    from twin.sim.builder import build_model
    from twin.tools.threads import limit_blas_threads
    from twin.world import load_world

    limit_blas_threads()
    m = build_model(load_world(ROOT / "worlds" / "paper_workshop.yaml"), for_physics=True)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=200)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_step(m, d, nstep=500)
        n += 500
    return n / (time.perf_counter() - t0)


def host_ceiling(seconds: float = 4.0, repeats: int = 3) -> float:
    """What 2 processes on this host give over 1 for work that shares nothing (the same
    physics kernel alone, then twice at once): the ceiling of any 1 -> 2 worker speed-up
    here. Real cores give ~2.0x; hyper-threads of one core, or a host that lends this VM's
    second vCPU elsewhere, give less."""
    from concurrent.futures import ProcessPoolExecutor

    ratios = []
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_kernel, [0.2, 0.2]))  # start both workers (spawn + imports)
        for _ in range(repeats):
            one = pool.submit(_kernel, seconds).result()
            two = sum(pool.map(_kernel, [seconds, seconds]))
            ratios.append(two / one)
    m = statistics.median(ratios)
    print(f"host ceiling: 2 processes of single-threaded physics give {m:.2f}x the throughput "
          f"of 1 (per repeat {', '.join(f'{r:.2f}' for r in ratios)}); no 1 -> 2 worker "
          f"speed-up can exceed it here")
    return m


def bench_local(spec: Any, tmp: Path, n: int, repeats: int) -> None:
    configs = [("A 1 worker  x 1 cast thread ", 1, 1), ("B 2 workers x 1 cast thread ", 2, 1),
               ("C 1 worker  x 2 cast threads", 1, 2)]
    print(f"executor sizing on this host: --workers 1 -> {cast_threads(1)} cast thread(s), "
          f"--workers 2 -> {cast_threads(2)} per worker")
    walls: dict[str, list[float]] = {c[0]: [] for c in configs}
    threads_seen: dict[str, set[int]] = {c[0]: set() for c in configs}
    for rep in range(repeats):
        for name, w, th in configs:
            out = tmp / f"{name[0]}_{rep}"
            res = run_sweep(spec, out, workers=w, progress=False, threads=th)
            assert res.failed == 0 and res.done == n
            walls[name].append(res.wall_s)
            threads_seen[name] |= recorded_threads(out)
    start = {w: statistics.median(first_result_s(lambda t, w=w: local_results(t, w), w)
                                  for _ in range(2)) for w in (1, 2)}
    for name, w, _ in configs:
        wall = statistics.median(walls[name])
        print(f"{name}: {n} static runs in {wall:.2f} s median -> {n / wall * 60:.1f} runs/min; "
              f"{spread(walls[name])}; threads recorded by the runs "
              f"{sorted(threads_seen[name])}; pool start {start[w]:.2f} s")
    a, b, c = (walls[cfg[0]] for cfg in configs)
    ratio_line("speed-up 1 -> 2 workers (B / A)", a, b, 2, start[1], start[2])
    ratio_line("cast threads 1 -> 2 in one worker (C / A)", a, c, 2, start[1], start[1], False)
    ratio_line("executor defaults, --workers 1 -> 2 (B / C)", c, b, 2, start[1], start[2],
               False)


def bench_ray(spec: Any, tmp: Path, n: int, repeats: int) -> None:
    """1 -> 2 nodes of one CPU each on a local Ray cluster (ray.cluster_utils.Cluster)."""
    from ray.cluster_utils import Cluster

    from twin.sweep.executor import ray_results

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        walls: dict[int, list[float]] = {1: [], 2: []}
        start: dict[int, list[float]] = {1: [], 2: []}
        for rep in range(repeats):
            for nodes in (1, 2):
                if nodes == 2:
                    second = cluster.add_node(num_cpus=1)
                    cluster.wait_for_nodes()
                # a standing cluster: the nodes' boot (raylet, prestarted workers, the twin
                # package unpacked) is done before a sweep comes, not part of it
                first_result_s(lambda t, k=nodes: ray_results(t, k, cluster.address), 4 * nodes)
                res = run_sweep(spec, tmp / f"ray{nodes}_{rep}", workers=nodes, backend="ray",
                                address=cluster.address, progress=False)
                assert res.failed == 0 and res.done == n
                walls[nodes].append(res.wall_s)
                start[nodes].append(first_result_s(
                    lambda t, k=nodes: ray_results(t, k, cluster.address), nodes))
                if nodes == 2:
                    cluster.remove_node(second)
        for nodes in (1, 2):
            wall = statistics.median(walls[nodes])
            print(f"Ray, {nodes} local node(s) x 1 CPU: {n} static runs in {wall:.2f} s median "
                  f"-> {n / wall * 60:.1f} runs/min; {spread(walls[nodes])}; start (connect, "
                  f"ship twin, first no-op result) {statistics.median(start[nodes]):.2f} s")
        ratio_line("Ray speed-up 1 -> 2 nodes", walls[1], walls[2], 2,
                   statistics.median(start[1]), statistics.median(start[2]))
    finally:
        cluster.shutdown()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 32 runs = 16 per worker: the last, unevenly long runs weigh little in the ratio (with
    # 16, a run now ~0.7 s, the per-repeat ratios spread 1.71 - 2.05 and the median 1.76x)
    ap.add_argument("--runs", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--noop", type=int, default=200)
    ap.add_argument("--ray", action="store_true", help="also 1 -> 2 nodes on a local Ray cluster")
    args = ap.parse_args()
    print(host())
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as td:
        tmp = Path(td)
        spec = load_spec(bench_spec(tmp, args.runs))
        n = len(expand(spec))
        per_run, first = noop_overhead(tmp, args.noop)
        print(f"executor overhead: {per_run * 1e3:.2f} ms per run (pool submit, result "
              f"pickling, one SQLite commit) over {args.noop} no-op tasks; pool start "
              f"{first:.2f} s (1 worker)")
        host_ceiling()
        bench_local(spec, tmp, n, args.repeats)
        if args.ray:
            bench_ray(spec, tmp, n, args.repeats)
    print(host())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
