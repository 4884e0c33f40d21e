"""Survey map, online refinement and the mapping lap side by side over survey seeds (issue 28).

For each survey seed s (``--seeds N``: 0 .. N-1) the world is surveyed with seed s, and the
reduced mission (fast printing, ``--samples`` beams, 10 Hz while driving, every station, the
optimized map, mission noise seed s) runs three ways: on the survey's map (``plain``), refining
it online (``refine``, ``MissionConfig.refine_map``) and refining it after a mapping lap
(``lap``, ``MissionConfig.mapping_lap``). Per seed and variant: stations printed, mean station
error, the map's mean error (surveyed reflectors less the gauge; learned ones apart) at the end,
wrong prints (printed with status ok, placement above the station's tolerance). One JSON per
case in ``--out`` (resumable), then the means with 95 % Student t intervals and the paired
differences against ``plain``.

    .venv/bin/python scripts/refine_table.py --seeds 30 --workers 2 --out refine_table
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("plain", "refine", "lap")


def run_case(world_path: str, seed: int, variant: str, samples: int) -> dict[str, Any]:
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()
    from twin.mission.config import MissionConfig
    from twin.mission.loop import MissionFailed, run_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.tools.refinement import map_error_m
    from twin.world import load_world

    world = load_world(world_path)
    world = replace(world, scanner=replace(world.scanner, samples=samples, rate_hz=10.0))
    mres = survey_map(world, seed)
    start = landmark_maps(world, mres)["optimized"]
    cfg = MissionConfig(fast_print=True, samples=samples, scan_hz_driving=10.0,
                        refine_map=variant != "plain", mapping_lap=variant == "lap")
    failure = ""
    try:
        res = run_mission(world, start, cfg, seed, progress=False, survey=mres.survey())
    except MissionFailed as exc:
        failure, res = exc.reason, exc.result
    truth = {r.id: r.xy for r in world.reflectors}
    gauge = set(world.survey.gauge)
    final = start if res.refinement is None else res.refinement.landmarks
    learned = set() if res.refinement is None else {lr.id for lr in res.refinement.learned}
    st = res.stations
    return {"seed": seed, "variant": variant, "failure": failure,
            "printed": sum(s.printed for s in st),
            "skipped": [s.id for s in st if not s.printed],
            "mean_error_m": (sum(s.pos_error_m for s in st) / len(st)) if st else math.nan,
            "map_error_start_m": map_error_m(start, truth, gauge),
            "map_error_m": map_error_m(final, truth, gauge | learned),
            "wrong_prints": sum(bool(s.printed and s.status == "ok"
                                     and s.placement_error_m > s.print_tolerance_m) for s in st)}


def table(rows: list[dict[str, Any]]) -> str:
    from twin.core.spread import paired_difference, spread

    by = {v: {r["seed"]: r for r in rows if r["variant"] == v} for v in VARIANTS}
    seeds = sorted(set.intersection(*(set(by[v]) for v in VARIANTS if by[v])) if rows else [])
    out = [f"{len(seeds)} survey seeds with every variant: {seeds[:3]}..{seeds[-3:]}"]

    def fmt(key: str, v: str, scale: float) -> str:
        s = spread([by[v][k][key] * scale for k in seeds])
        ci = "" if s.ci95 is None else f" [{s.ci95[0]:.2f}, {s.ci95[1]:.2f}]"
        return f"{s.mean:.2f}{ci}" if s.mean is not None else "-"

    out.append(f"{'variant':<8}{'printed':>22}{'mean error mm':>24}{'map error mm':>24}"
               f"{'wrong':>7}")
    for v in VARIANTS:
        if not by[v]:
            continue
        out.append(f"{v:<8}{fmt('printed', v, 1):>22}{fmt('mean_error_m', v, 1e3):>24}"
                   f"{fmt('map_error_m', v, 1e3):>24}"
                   f"{sum(by[v][k]['wrong_prints'] for k in seeds):>7}")
    s0 = spread([by["plain"][k]["map_error_start_m"] * 1e3 for k in seeds])
    out.append(f"survey map error {s0.mean:.2f} mm; per seed printed (plain/refine/lap): "
               + ", ".join(f"{k}:{'/'.join(str(by[v][k]['printed']) for v in VARIANTS)}"
                           for k in seeds))
    for v in VARIANTS[1:]:
        d = paired_difference([by["plain"][k]["printed"] for k in seeds],
                              [by[v][k]["printed"] for k in seeds])
        ratio = [by[v][k]["map_error_m"] / by[v][k]["map_error_start_m"] for k in seeds]
        if d is None:
            continue
        out.append(f"{v} - plain: printed {d.diff_mean:+.2f} [{d.ci95[0]:+.2f}, "
                   f"{d.ci95[1]:+.2f}]; map error / survey's: mean {sum(ratio) / len(ratio):.3f}"
                   f", max {max(ratio):.3f}")
    failed = [f"{r['variant']}/{r['seed']}" for r in rows if r["failure"]]
    if failed:
        out.append("failed: " + ", ".join(failed))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=str(ROOT / "worlds" / "paper_workshop.yaml"))
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--samples", type=int, default=720, help="beams per scan")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("refine_table"))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    todo = [(s, v) for s in range(a.seeds) for v in a.variants.split(",")
            if not (a.out / f"{v}-s{s}.json").is_file()]
    print(f"{len(todo)} missions to run, {a.workers} workers", flush=True)
    with ProcessPoolExecutor(a.workers) as pool:
        futs = {pool.submit(run_case, a.world, s, v, a.samples): (s, v) for s, v in todo}
        for f in as_completed(futs):
            r = f.result()
            p = a.out / f"{r['variant']}-s{r['seed']}.json"
            p.with_suffix(".tmp").write_text(json.dumps(r))
            p.with_suffix(".tmp").replace(p)
            print(f"done {r['variant']} seed {r['seed']}: printed {r['printed']}", flush=True)
    rows = [json.loads(p.read_text()) for p in sorted(a.out.glob("*-s*.json"))]
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
