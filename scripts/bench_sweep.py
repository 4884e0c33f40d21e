"""Benchmark the sweep executor: static runs per minute with 1 and 2 workers, and the per-run
overhead of the executor (no-op tasks through the same pool + store path).

The spec: the paper world at 720 beams per scan, phases "arrival" (15 stations), map = truth,
N layouts that each add one reflector outside the plan (every run a distinct world, so the
worker's Simulation cache helps neither case), one seed. Each configuration is repeated and
the median is printed; "steady" subtracts the pool start-up (time to the first no-op result).

    .venv/bin/python scripts/bench_sweep.py [--runs 16] [--repeats 3] [--noop 200]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from twin.sweep.executor import execute, local_results, run_sweep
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


def startup_s(workers: int) -> float:
    """Time to the first result of a no-op task on a fresh pool (spawn + imports)."""
    t0 = time.perf_counter()
    tasks = [{"kind": "noop", "run_key": f"{i:024x}"} for i in range(workers)]
    gen = local_results(tasks, workers)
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 16 runs = 8 per worker: the last, unevenly long runs weigh less in the ratio
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--noop", type=int, default=200)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as td:
        tmp = Path(td)
        spec = load_spec(bench_spec(tmp, args.runs))
        n = len(expand(spec))
        per_run, first = noop_overhead(tmp, args.noop)
        print(f"executor overhead: {per_run * 1e3:.2f} ms per run (median path: pool submit, "
              f"result pickling, one SQLite commit) over {args.noop} no-op tasks; pool start "
              f"{first:.2f} s (1 worker)")
        rate: dict[int, float] = {}
        steady: dict[int, float] = {}
        for w in (1, 2):
            walls = []
            for rep in range(args.repeats):
                res = run_sweep(spec, tmp / f"w{w}_{rep}", workers=w, progress=False)
                assert res.failed == 0 and res.done == n
                walls.append(res.wall_s)
            st = statistics.median(startup_s(w) for _ in range(2))
            wall = statistics.median(walls)
            rate[w] = n / wall * 60.0
            steady[w] = n / max(wall - st, 1e-9) * 60.0
            print(f"{w} worker(s): {n} static runs in {wall:.2f} s (median of {args.repeats}: "
                  f"{', '.join(f'{x:.2f}' for x in walls)}) -> {rate[w]:.1f} runs/min; pool "
                  f"start {st:.2f} s, steady {steady[w]:.1f} runs/min")
        r, rs = rate[2] / rate[1], steady[2] / steady[1]
        print(f"speed-up 1 -> 2 workers: {r:.2f}x including pool start, {rs:.2f}x steady "
              f"(goal >= {GOAL_RATIO}x: {'met' if rs >= GOAL_RATIO else 'NOT met'} steady, "
              f"{'met' if r >= GOAL_RATIO else 'not met'} including start)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
