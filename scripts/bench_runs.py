"""Benchmark ``twin compare --runs``: draws per hour with 1 and 2 workers on the same tiny
compare, and the per-core efficiency (speed-up / workers).

The compare: the paper world, stations S1,S2, one layer, fast printing, 720 beams at 10 Hz
(each draw = a survey, two maps, two short missions, plots off). Each configuration runs the
same ``--draws`` draws (seeds 0..) into a fresh directory; the two are interleaved
``--repeats`` times (1 2 1 2 ...) so a drifting host load hits both alike, and the per-repeat
ratios are reported with their range. The host's cores and load average (``os.getloadavg``,
as ``uptime``) are printed before and after: on a shared machine a load above the cores means
the draws competed with other work and the ratio, not the rate, is what to read.

    .venv/bin/python scripts/bench_runs.py [--draws 4] [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from twin.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
TINY = ["--world", str(ROOT / "worlds" / "paper_workshop.yaml"), "--fast", "--samples", "720",
        "--scan-rate", "10", "--layers", "1", "--stations", "S1,S2", "--no-plots",
        "--no-progress"]


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"cores {os.cpu_count()}, load average {one:.2f} (1 min) {five:.2f} (5 min)"


def timed(draws: int, workers: int) -> float:
    """Wall seconds of ``twin compare --runs draws --workers workers`` into a new directory."""
    with tempfile.TemporaryDirectory(prefix="bench_runs_") as d:
        t0 = time.perf_counter()
        code = main(["compare", *TINY, "--runs", str(draws), "--workers", str(workers),
                     "--out", str(Path(d) / "out")])
        wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"twin compare --runs failed (exit {code})")
    return wall


def run(draws: int, repeats: int) -> None:
    print(f"host before: {_load()}")
    walls: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for w in (1, 2):
            walls[w].append(timed(draws, w))
    rate = {w: 3600.0 * draws / statistics.median(v) for w, v in walls.items()}
    for w, v in walls.items():
        print(f"{w} worker(s): {draws} draws in {statistics.median(v):.1f} s (median of "
              f"{len(v)}; {', '.join(f'{x:.1f}' for x in v)}): {rate[w]:.0f} draws per hour")
    ratios = [a / b for a, b in zip(walls[1], walls[2], strict=True)]
    s = statistics.median(ratios)
    print(f"speed-up 1 -> 2 workers: {s:.2f} (per repeat {min(ratios):.2f}..{max(ratios):.2f});"
          f" per-core efficiency {s / 2:.0%}")
    print(f"host after: {_load()}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    run(a.draws, a.repeats)
