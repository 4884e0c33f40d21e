"""Benchmark of the reflector SLAM back end (issue 28): one update per scan instant.

    .venv/bin/python scripts/bench_slam.py [--seeds 5] [--rest 30] [--drive 10] [--window 10]

Problem (the tests' site, ``twin.core.slam.synthetic``): the paper's nine reflectors surveyed
with 1 cm sigma, six stations, two scanners at 5 mm range and 1 mrad bearing noise, one
unsurveyed reflector tracked and promoted on the way. Each update is one scan instant of a
50 Hz scanner, so the goal is 20 ms (one scan period) per update on this machine. Timed:
``SlamBackend.update`` (add pose, Gauss-Newton, candidates, marginalization, the joint map
covariance) after the window has filled, as wall-clock and as CPU (process) time, since the
machine may be shared (the load average is printed); per seed (median) and over all updates
(median, 10-90 % spread, 99 %, max).

GTSAM reference (``--gtsam``, needs ``import gtsam``, e.g. a throwaway venv with ``pip install
gtsam scipy pyyaml`` running this script with ``PYTHONPATH=.``): iSAM2 on the same factors
(``BetweenFactorPose2`` odometry, ``BearingRangeFactor2D`` observations, ``RangeFactor2`` survey
distances, the gauge by ``PriorFactorPoint2`` of 1e-9 m) with the scanners at the base origin in
BOTH solvers for this comparison (GTSAM's 2-D bearing-range factor has no sensor offset); the
unsurveyed reflector is left out of it. Timed: ``ISAM2.update`` + ``calculateEstimate`` per scan
instant (full smoothing: its problem grows), and separately ``jointMarginalCovariance`` of the
map (what our update keeps current) at the end.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.core.mapping import build_map  # noqa: E402
from twin.core.slam import SlamBackend, SlamConfig, SlamStep  # noqa: E402
from twin.core.slam.synthetic import PAPER_STATIONS, simulate_steps, station_path  # noqa: E402
from twin.core.survey import Survey, simulate_survey  # noqa: E402

GOAL_MS = 20.0  # one scan period at 50 Hz
NEW_XY = np.array([[8.8, 5.0]])  # the unsurveyed reflector (as in tests/test_slam.py)
COV0 = np.diag([0.01**2, 0.01**2, 0.002**2])


def _site() -> tuple[list[str], np.ndarray, dict[str, int]]:
    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    ids = [r["id"] for r in doc["reflectors"]]
    xy = np.array([r["xy"] for r in doc["reflectors"]], float)
    sides = {r["id"]: 1 if r["side"] == "left" else -1 for r in doc["reflectors"]
             if r["side"] != "gauge"}
    return ids, xy, sides


def _problem(seed: int, args: argparse.Namespace, extrinsics: np.ndarray | None = None,
             new: bool = True) -> tuple[Survey, np.ndarray, np.ndarray, list[SlamStep]]:
    ids, truth, sides = _site()
    rng = np.random.default_rng(seed)
    survey = simulate_survey(ids, truth, rng, sigma_m=0.01)
    map_xy = build_map(survey, sides).optimized_xy_m
    path = station_path(PAPER_STATIONS, args.rest, args.drive)
    kw = {} if extrinsics is None else {"extrinsics": extrinsics}
    steps = simulate_steps(path, dict(zip(ids, truth, strict=True)), rng,
                           unlabelled=(lambda k, T: NEW_XY) if new else None, **kw)
    return survey, map_xy, path, steps


def _ours(seed: int, args: argparse.Namespace, extrinsics: np.ndarray | None = None,
          new: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Wall-clock and CPU (process) time per update, ms."""
    survey, map_xy, path, steps = _problem(seed, args, extrinsics, new)
    be = SlamBackend(survey, map_xy, path[0], COV0, SlamConfig(window=args.window))
    t, c = [], []
    for s in steps:
        t0, c0 = time.perf_counter(), time.process_time()
        be.update(s)
        t.append(time.perf_counter() - t0)
        c.append(time.process_time() - c0)
    return np.array(t[args.window:]) * 1e3, np.array(c[args.window:]) * 1e3


def _gtsam(seed: int, args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray, float]:
    import gtsam  # optional: only the reference needs it

    survey, map_xy, path, steps = _problem(seed, args, np.zeros((1, 3)), new=False)
    key = {r: gtsam.symbol("l", i) for i, r in enumerate(survey.ids)}
    X = [gtsam.symbol("x", k) for k in range(len(path))]
    isam = gtsam.ISAM2(gtsam.ISAM2Params())
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for m in survey.measurements:
        graph.add(gtsam.RangeFactor2(key[m.a], key[m.b], m.distance_m,
                                     gtsam.noiseModel.Isotropic.Sigma(1, m.sigma_m)))
    for g, gxy in zip(survey.gauge, survey.gauge_xy, strict=True):
        graph.add(gtsam.PriorFactorPoint2(key[g], np.asarray(gxy, float),
                                          gtsam.noiseModel.Isotropic.Sigma(2, 1e-9)))
    for i, r in enumerate(survey.ids):
        values.insert(key[r], map_xy[i])
    graph.add(gtsam.PriorFactorPose2(X[0], gtsam.Pose2(*path[0]),
                                     gtsam.noiseModel.Gaussian.Covariance(COV0)))
    values.insert(X[0], gtsam.Pose2(*path[0]))
    isam.update(graph, values)
    pose = gtsam.Pose2(*path[0])
    t, cpu = [], []
    for k, s in enumerate(steps, start=1):
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        odo = gtsam.Pose2(*s.odometry)
        graph.add(gtsam.BetweenFactorPose2(X[k - 1], X[k], odo,
                                           gtsam.noiseModel.Gaussian.Covariance(s.odometry_cov)))
        for rid, z, c in zip(s.ids, s.z, s.cov_rb, strict=True):
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.sqrt([c[1, 1], c[0, 0]]))
            graph.add(gtsam.BearingRangeFactor2D(X[k], key[str(rid)], gtsam.Rot2(z[1]), z[0],
                                                 noise))
        values.insert(X[k], pose.compose(odo))
        t0, c0 = time.perf_counter(), time.process_time()
        isam.update(graph, values)
        est = isam.calculateEstimate()
        t.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        pose = est.atPose2(X[k])
    free = gtsam.KeyVector([key[r] for r in survey.ids if r not in survey.gauge])
    t0 = time.perf_counter()
    isam.marginalCovariance(free[0])
    gtsam.Marginals(isam.getFactorsUnsafe(), isam.calculateEstimate()).jointMarginalCovariance(
        free)
    return (np.array(t[args.window:]) * 1e3, np.array(cpu[args.window:]) * 1e3,
            (time.perf_counter() - t0) * 1e3)


def _print(name: str, per_seed: list[np.ndarray]) -> None:
    allt = np.concatenate(per_seed)
    meds = [float(np.median(t)) for t in per_seed]
    p10, p50, p90, p99 = np.percentile(allt, [10, 50, 90, 99])
    print(f"{name}: {allt.size} updates over {len(per_seed)} seeds: median {p50:.2f} ms "
          f"(10-90 %: {p10:.2f}-{p90:.2f} ms, 99 %: {p99:.2f} ms, max {allt.max():.2f} ms); "
          f"per-seed medians {min(meds):.2f}-{max(meds):.2f} ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--rest", type=int, default=30, help="scan instants at each station")
    ap.add_argument("--drive", type=int, default=10, help="scan instants between stations")
    ap.add_argument("--window", type=int, default=SlamConfig().window)
    ap.add_argument("--gtsam", action="store_true", help="also time GTSAM iSAM2 (reference)")
    args = ap.parse_args()
    print(f"SLAM update, paper site, window {args.window}, goal {GOAL_MS:g} ms (50 Hz); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall time "
          f"grows with it, CPU time much less)")
    ours = [_ours(s, args) for s in range(args.seeds)]
    _print("ours, wall (2 scanners, 1 unsurveyed reflector)", [w for w, _ in ours])
    _print("ours, CPU  (2 scanners, 1 unsurveyed reflector)", [c for _, c in ours])
    for what, k in (("wall", 0), ("CPU", 1)):
        med = float(np.median(np.concatenate([r[k] for r in ours])))
        print(f"goal ({what}): median {'within' if med <= GOAL_MS else 'ABOVE'} {GOAL_MS:g} ms")
    if args.gtsam:
        centre = np.zeros((1, 3))
        ref = [_ours(s, args, centre, new=False) for s in range(args.seeds)]
        _print("ours, wall (reference problem: 1 scanner at the base origin)", [w for w, _ in ref])
        _print("ours, CPU  (reference problem: 1 scanner at the base origin)", [c for _, c in ref])
        runs = [_gtsam(s, args) for s in range(args.seeds)]
        _print("GTSAM iSAM2 update + estimate, wall (reference problem)", [r[0] for r in runs])
        _print("GTSAM iSAM2 update + estimate, CPU  (reference problem)", [r[1] for r in runs])
        cov = [r[2] for r in runs]
        print(f"GTSAM joint map covariance at the end: {np.median(cov):.2f} ms median "
              f"({min(cov):.2f}-{max(cov):.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
