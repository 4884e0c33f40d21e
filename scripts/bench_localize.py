"""Benchmark of the localization stack (issue 4): speed and accuracy, goals printed alongside.

    .venv/bin/python scripts/bench_localize.py [--quick]

1. one tracking update (``Localizer.localize(scans, prior=...)``: detection + association +
   refinement + integrity) and one global localization on two simulated R2000 scans of the
   paper world (9 reflectors, MuJoCo ray casts), median wall-clock time;
2. global relocalization (``match_global``) on random maps of 9, 100 and 1000 reflectors,
   detections synthesized from a pose (reflectors within 20 m, 5 mm noise), against brute-force
   triangle enumeration (every detection triangle of the 12 nearest detections, all 6 vertex
   orders, against all C(k, 3) map triangles, every hypothesis verified). On 1000 reflectors
   C(k, 3) = 1.7e8 triangles cannot be enumerated: a uniform random sample of them is timed and
   the time extrapolated linearly (said in the table);
3. accuracy at the 15 stations (sim scans, 3 headings x 3 seeds) against the Cramer-Rao lower
   bound of the scanner noise model, with each detection's effective noise from all beams of its
   cluster (``twin.core.crlb``): RMSE / sqrt(mean CRLB).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.core.crlb import crlb  # noqa: E402
from twin.core.detection import DetectionConfig  # noqa: E402
from twin.core.geometry import inverse, transform_points, wrap_angle  # noqa: E402
from twin.core.landmarks import LandmarkMap  # noqa: E402
from twin.core.localizer import Localizer, LocalizerConfig  # noqa: E402
from twin.core.matching import (  # noqa: E402
    MatchingConfig,
    TriangleIndex,
    match_global,
    match_global_exhaustive,
)

AREA_PER_REFLECTOR_M2 = 60.0  # random layouts: one reflector per 60 m^2, >= 1.5 m apart
VISIBLE_M = 20.0
NOISE_M = 0.005


GOAL_UPDATE_S = 0.5e-3  # issue 18: tracking update at most 0.5 ms ...
MARKER_REF_S = 0.88e-3  # ... on the host whose marker read this (issue 18's 0.604 ms there)


def median_time(f: Callable[..., object], n: int, warmup: int = 3,
                warmup_s: float = 0.0) -> float:
    """Median wall time of ``n`` calls after ``warmup`` calls and at least ``warmup_s`` seconds
    of calls (on this shared machine the first ~0.1 s of a tight loop run ~1.5x slower)."""
    t_end = time.perf_counter() + warmup_s
    k = 0
    while k < warmup or (time.perf_counter() < t_end and warmup_s > 0):
        f()
        k += 1
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def random_map(k: int, rng: np.random.Generator) -> np.ndarray:
    side = math.sqrt(k * AREA_PER_REFLECTOR_M2)
    pts = np.zeros((0, 2))
    while len(pts) < k:
        p = rng.uniform(0.0, side, 2)
        if len(pts) == 0 or np.min(np.hypot(*(pts - p).T)) >= 1.5:
            pts = np.vstack([pts, p])
    return pts


def synth_detections(xy: np.ndarray, T: np.ndarray,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Base-frame centres of the reflectors within VISIBLE_M of the pose, and hit counts."""
    d = np.hypot(*(xy - T[:2]).T)
    vis = np.flatnonzero(d <= VISIBLE_M)
    pts = transform_points(inverse(T), xy[vis]) + rng.normal(0.0, NOISE_M, (vis.size, 2))
    hits = np.maximum(2, np.round(0.08 / (d[vis] * 2 * np.pi / 3600))).astype(int)
    return pts, hits


Call = Callable[[], object]


def interleaved_medians(a: list[Call], b: list[Call], n: int,
                        warmup_s: float = 0.3) -> tuple[float, float]:
    """Median wall times of the calls in ``a`` and in ``b``, taken in turns (one of ``a``, one of
    ``b``, ``n`` times each, cycling through each list): both medians come from the same minutes
    of this shared machine, whose speed drifts by 30-60 % within minutes, so their ratio does
    not drift with it."""
    t_end = time.perf_counter() + warmup_s
    while time.perf_counter() < t_end:
        for f in (*a, *b):
            f()
    ta: list[float] = []
    tb: list[float] = []
    for i in range(n):
        for f, ts in ((a[i % len(a)], ta), (b[i % len(b)], tb)):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
    return float(np.median(ta)), float(np.median(tb))


def bench_global_maps(sizes: list[int], n_poses: int, quick: bool
                      ) -> tuple[list[str], dict[int, float], dict[int, list[Call]]]:
    """Table rows, the median relocalization time [s] per map size and its calls (one per pose)."""
    cfg = MatchingConfig()
    rows: list[str] = []
    times: dict[int, float] = {}
    calls: dict[int, list[Call]] = {}
    for k in sizes:
        rng = np.random.default_rng(1000 + k)
        xy = random_map(k, rng)
        t0 = time.perf_counter()
        index = TriangleIndex(xy, cfg)
        t_build = time.perf_counter() - t0
        side = math.sqrt(k * AREA_PER_REFLECTOR_M2)
        fast, ok, n_tri, n_det = [], 0, [], []
        cases = []
        for _ in range(n_poses):
            T = np.array([*rng.uniform(0.3 * side, 0.7 * side, 2), rng.uniform(-np.pi, np.pi)])
            pts, hits = synth_detections(xy, T, rng)
            cases.append((T, pts, hits))
            res = match_global(pts, index, quality=hits)
            ok += res.status == "ok" and math.hypot(*(res.T_map_base[:2] - T[:2])) < 0.02
            n_tri.append(res.n_triangles)
            n_det.append(len(pts))
            fast.append(median_time(lambda p=pts, h=hits, ix=index: match_global(p, ix, quality=h),
                                    5, 1))
        t_fast = times[k] = float(np.median(fast))
        calls[k] = [partial(match_global, p, index, quality=h) for _, p, h in cases]
        # brute force: all C(k, 3) map triangles (or a uniform sample, extrapolated linearly)
        n_all = math.comb(k, 3)
        limit = 60_000 if quick else 300_000
        T, pts, hits = cases[0]
        if n_all <= limit:
            brute = TriangleIndex(xy, cfg, brute_force=True)
            frac = 1.0
        else:
            tri = np.sort(np.stack([rng.choice(k, 3, replace=False) for _ in range(limit)]),
                          axis=1)
            brute = TriangleIndex.from_triangles(xy, cfg, tri)
            frac = limit / n_all
        t_brute = median_time(lambda p=pts, b=brute: match_global_exhaustive(p, b),
                              1 if k > 9 else 5, 0) / frac
        note = "" if frac == 1.0 else f" (timed {frac:.2%} of C(k,3), extrapolated)"
        rows.append(f"| global relocalization, {k:4d} reflectors | {t_fast * 1e3:8.2f} ms | "
                    f"{'<= 20 ms' if k == 1000 else '-':>9} | brute force {t_brute * 1e3:10.1f} ms"
                    f"{note}, ratio {t_brute / t_fast:8.0f}x"
                    f"{' (goal >= 100x)' if k == 1000 else ''}; correct {ok}/{n_poses}, "
                    f"{np.median(n_det):.0f} detections, {np.median(n_tri):.0f} triangles tried, "
                    f"index {len(index.tri)} triangles built in {t_build:.2f} s |")
    return rows, times, calls


def true_map(world) -> LandmarkMap:
    return LandmarkMap(tuple(r.id for r in world.reflectors),
                       np.array([r.xy for r in world.reflectors], float),
                       np.array([r.diameter_m for r in world.reflectors], float))


def main() -> int:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # as the CLI does (twin.tools.threads)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args()
    from twin.sim.simulation import Simulation
    from twin.world import load_world

    world = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    sim = Simulation(world)
    lmap = true_map(world)
    sc = world.scanner
    det = DetectionConfig(diameter_m=float(lmap.diameter_m[0]), range_sigma_m=sc.range_sigma_m,
                          max_range_m=sc.range_max_m)
    loc = Localizer(lmap, sim.extrinsics(), dataclasses.replace(LocalizerConfig(), detection=det))
    reps = 300 if args.quick else 2000
    rows = [f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; times are medians "
            "of wall-clock time",
            "| what | measured | goal | notes |", "|---|---|---|---|"]

    # 1. tracking update and global localization on sim scans (station S1 and S9)
    t_glob: list[float] = []
    updates: list[Call] = []
    for sid in ("S1", "S9"):
        st = world.station(sid)
        T = np.array([st.xy[0], st.xy[1], st.yaw_rad])
        sim.set_base_pose(T.tolist())
        scans = sim.scan(np.random.default_rng(7))
        prior = (T + [0.03, -0.02, 0.005], np.diag([0.1**2, 0.1**2, np.deg2rad(2.0) ** 2]))
        assert loc.localize(scans, prior=prior).method == "tracking"
        assert loc.localize(scans).method == "global"
        updates.append(partial(loc.localize, scans, prior=prior))
        t_glob.append(median_time(lambda s=scans: loc.localize(s), reps // 2, warmup_s=0.3))
    n_det = loc.localize(scans).n_detections

    # 2. global relocalization on random maps against brute force
    reloc_rows, _, reloc_calls = bench_global_maps([9, 100, 1000], 5 if args.quick else 20,
                                                   args.quick)
    # host-speed marker: the 1000-reflector relocalization (0.73 ms on a quiet host of this
    # kind, 0.88 ms on the host of issue 18's 0.604 ms) lets figures of two hosts be compared;
    # the goal scaled by the marker: 0.5 ms on the host whose marker read 0.88 ms. Update and
    # marker are timed in turns, so the ratio is from the same minutes of machine time.
    t_track, t_marker = interleaved_medians(updates, reloc_calls[1000], reps)
    ratio = t_track / t_marker
    goal = GOAL_UPDATE_S / MARKER_REF_S
    rows.append(f"| tracking update (2 scans x 3600 beams, 9 reflectors, {n_det} detections) | "
                f"{t_track * 1e3:8.3f} ms | <= 0.5 ms | detection + association + "
                f"refinement + integrity (S1 and S9); host marker (1000-reflector relocalization, "
                f"timed in turns with the update) {t_marker * 1e3:.2f} ms, update / marker "
                f"{ratio:.2f}: goal on the marker's scale <= {goal:.2f} (0.5 ms where the marker "
                f"reads {MARKER_REF_S * 1e3:.2f} ms) {'met' if ratio <= goal else 'NOT met'} |")
    rows.append(f"| global localization, same scans (no prior) | {np.median(t_glob) * 1e3:8.3f} ms"
                " | - | triangle matching + refinement + integrity |")
    rows += reloc_rows

    # 3. accuracy at the 15 stations against the CRLB
    err2, yaw2, b_pos, b_yaw, n, n_ok = [], [], [], [], 0, 0
    for k, st in enumerate(world.stations):
        for dyaw in (0.0, 37.0, 180.0):
            T = np.array([st.xy[0], st.xy[1], float(wrap_angle(st.yaw_rad + np.deg2rad(dyaw)))])
            sim.set_base_pose(T.tolist())
            for seed in range(3):
                scans = sim.scan(np.random.default_rng(1000 * k + 10 * int(dyaw) + seed))
                est = loc.localize(scans)
                obs = loc.observations(scans, T)
                B = crlb(T, obs.T_base_scanner, obs.landmark_xy_m, np.sqrt(obs.cov_rb[:, 0, 0]),
                         np.sqrt(obs.cov_rb[:, 1, 1]))
                n += 1
                n_ok += est.status == "ok"
                err2.append((est.x - T[0]) ** 2 + (est.y - T[1]) ** 2)
                yaw2.append(float(wrap_angle(est.yaw - T[2])) ** 2)
                b_pos.append(np.trace(B[:2, :2]))
                b_yaw.append(B[2, 2])
    rmse, bound = math.sqrt(np.mean(err2)), math.sqrt(np.mean(b_pos))
    rmse_y, bound_y = math.sqrt(np.mean(yaw2)), math.sqrt(np.mean(b_yaw))
    rows.append(f"| position RMSE at 15 stations ({n} sim scans, no prior) | {rmse * 1e3:.3f} mm "
                f"| <= 1.2x bound | sqrt(mean CRLB) {bound * 1e3:.3f} mm, ratio "
                f"{rmse / bound:.2f}; status ok {n_ok}/{n} |")
    rows.append(f"| heading RMSE, same scans | {math.degrees(rmse_y):.4f} deg | <= 1.2x bound | "
                f"sqrt(mean CRLB) {math.degrees(bound_y):.4f} deg, ratio {rmse_y / bound_y:.2f} |")
    sim.close()
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
