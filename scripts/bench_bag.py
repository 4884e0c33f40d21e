"""Benchmark of the ROS bag recording's cost against the mission's wall time.

Usage: .venv/bin/python scripts/bench_bag.py [--stations N] [--samples N] [--scan-rate HZ]
       [--fast] [--seed S]

Runs the mission with the bag recorder (``twin run --bag``) and times every recorder callback
(message building, CDR serialization, MCAP writing, the decimated detection markers, closing
the bag); prints that time as a fraction of the mission's wall time (the issue's limit: 15 %).
The same mission is run once more without the recorder and the difference of the two wall
times is printed as a cross-check; on this shared machine that difference is noisy (its speed
drifts by 10-20 % over minutes, see bench_mission.py), the callback time is the measurement.
A second recorder with uncompressed MCAP chunks hears the same mission: the sizes of the two
bags (zstd chunks, the default, and none) and the callback time of each are printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Any

from twin.mission.bag import mission_recorder
from twin.mission.config import MissionConfig
from twin.mission.loop import mission_world, run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.robot.observer import MissionObserver
from twin.ros.recorder import BagRecorder
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
CALLBACKS = ("on_mission_start", "on_odometry", "on_scans", "on_estimate", "on_truth",
             "on_event", "on_mission_end")


class Timed(MissionObserver):
    """Forwards every callback to the recorder and sums the time spent in it."""

    def __init__(self, inner: BagRecorder) -> None:
        self.inner = inner
        self.seconds = 0.0
        self.by_name = dict.fromkeys(CALLBACKS, 0.0)
        for name in CALLBACKS:
            setattr(self, name, self._wrap(name, getattr(inner, name)))

    def _wrap(self, name: str, fn: Any) -> Any:
        def timed(*args: Any) -> None:
            c0 = time.perf_counter()
            fn(*args)
            dt = time.perf_counter() - c0
            self.seconds += dt
            self.by_name[name] += dt
        return timed


def main() -> None:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stations", type=int, default=2)
    ap.add_argument("--samples", type=int, default=None, help="beams (default: the world's)")
    ap.add_argument("--scan-rate", type=float, default=None,
                    help="scan rate while driving, Hz (default: the world's)")
    ap.add_argument("--fast", action="store_true", help="fast printing")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    world = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    if a.scan_rate is not None:
        world = dataclasses.replace(world, scanner=dataclasses.replace(world.scanner,
                                                                       rate_hz=a.scan_rate))
    lm = landmark_maps(world, survey_map(world, a.seed))["optimized"]
    order = tuple(s.id for s in world.stations[: a.stations])
    cfg = MissionConfig(fast_print=a.fast, samples=a.samples, station_order=order)
    with tempfile.TemporaryDirectory() as tmp:
        bag, plain_bag = Path(tmp) / "bag", Path(tmp) / "plain"
        mw = mission_world(world, cfg)
        rec = mission_recorder(bag, mw, cfg)
        plain = BagRecorder(plain_bag, dataclasses.replace(rec.cfg, compress=False), mw)
        timed, timed_plain = Timed(rec), Timed(plain)
        with_bag = run_mission(world, lm, cfg, a.seed, progress=False,
                               observers=[timed, timed_plain])
        size_mb = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
        plain_mb = sum(p.stat().st_size for p in plain_bag.iterdir()) / 1e6
    bare = run_mission(world, lm, cfg, a.seed, progress=False)
    w = mission_world(world, cfg).scanner
    print(f"mission: {len(order)} stations, {w.samples} beams, sim {with_bag.sim_s:.0f} s, "
          f"{with_bag.n_control_ticks} ticks, {with_bag.n_scans} scan instants")
    print(f"bag: {rec.n_messages} messages, {size_mb:.2f} MB with zstd chunks (default), "
          f"{plain_mb:.2f} MB uncompressed ({100 * size_mb / plain_mb:.0f} %)")
    own_wall = with_bag.wall_s - timed_plain.seconds  # the mission with the default recorder
    print(f"mission wall time with both recorders {with_bag.wall_s:.2f} s, without "
          f"{bare.wall_s:.2f} s (difference {with_bag.wall_s - bare.wall_s:+.2f} s, noisy)")
    print(f"recorder callbacks {timed.seconds:.3f} s = "
          f"{100 * timed.seconds / own_wall:.1f} % of the mission's wall time with it "
          f"(limit 15 %; shared machine under load); the uncompressed recorder's "
          f"{timed_plain.seconds:.3f} s")
    print("  " + ", ".join(f"{k} {v:.3f} s" for k, v in timed.by_name.items()))


if __name__ == "__main__":
    main()
