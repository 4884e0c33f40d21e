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

``--draw-installed K``: each seed's world is the given one with K reflectors that are not in
the survey, at places drawn for that seed (:func:`draw_world`; the world file is kept as
``world-s<seed>.yaml`` in ``--out``): the learned reflectors' errors, the reflectors never
learned and the ok fixes with an error above their protection level join the table.

    .venv/bin/python scripts/refine_table.py --seeds 30 --workers 2 --out refine_table
    .venv/bin/python scripts/refine_table.py --seeds 10 --samples 3600 --variants plain,refine \
        --draw-installed 3 --out installed_table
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
#: Drawn reflectors stand this far outside the plan (its walls, the robot's stations and the
#: arm's sweep are inside) and at least MIN_GAP_M from every other reflector (twice the
#: decoy radius: nothing is learned nearer a mapped one than 0.5 m).
BAND_M = (0.5, 3.0)
MIN_GAP_M = 1.0


def draw_world(base: Path, k: int, seed: int, out: Path) -> Path:
    """``base`` with ``k`` reflectors ``surveyed: false`` drawn for ``seed`` (Generator seed
    7000 + seed): uniform in the band ``BAND_M`` outside the plan rectangle, ``MIN_GAP_M``
    apart from every reflector; each installed at a station drawn from the second to the
    second-last, or (one in four) standing from the start. Written to ``out``; its path."""
    import numpy as np
    import yaml

    doc = yaml.safe_load(base.read_text())
    doc["robot"]["model"] = str((base.parent / doc["robot"]["model"]).resolve())
    rng = np.random.default_rng(7000 + seed)
    lo = np.array(doc["plan"]["origin_m"], float)
    hi = lo + np.array(doc["plan"]["size_m"], float)
    taken = [np.array(r["xy"], float) for r in doc["reflectors"]]
    stations = [st["id"] for st in doc["stations"]]
    added = 0
    while added < k:
        xy = rng.uniform(lo - BAND_M[1], hi + BAND_M[1])
        outside = float(np.max(np.maximum(lo - xy, xy - hi)))  # > 0: outside the rectangle
        if not BAND_M[0] <= outside <= BAND_M[1]:
            continue
        if min(float(np.hypot(*(xy - t))) for t in taken) < MIN_GAP_M:
            continue
        entry = {"id": f"d{added + 1}", "xy": [round(float(v), 4) for v in xy],
                 "side": "left", "surveyed": False}
        if rng.random() >= 0.25:
            entry["installed_at"] = stations[int(rng.integers(1, len(stations) - 1))]
        doc["reflectors"].append(entry)
        taken.append(xy)
        added += 1
    path = out / f"world-s{seed}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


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
                                     and s.placement_error_m > s.print_tolerance_m) for s in st),
            "ok_above_pl": sum(bool(s.status == "ok" and s.pos_error_m > s.protection_level_m)
                               for s in st),
            "unsurveyed": sorted(r.id for r in world.reflectors if not r.surveyed),
            "learned_error_m": learned_errors(final, learned, truth)}


def learned_errors(lm: Any, learned: set[str], truth: dict[str, Any]) -> list[float]:
    """Each learned reflector's distance to the nearest reflector standing on site."""
    import numpy as np

    pts = np.array(list(truth.values()), float)
    return sorted(float(np.min(np.hypot(*(pts - lm.xy_m[i]).T)))
                  for i, n in enumerate(lm.ids) if n in learned)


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
    ran = [v for v in VARIANTS if by[v]]
    s0 = spread([by[ran[0]][k]["map_error_start_m"] * 1e3 for k in seeds])
    out.append(f"survey map error {s0.mean:.2f} mm; per seed printed ({'/'.join(ran)}): "
               + ", ".join(f"{k}:{'/'.join(str(by[v][k]['printed']) for v in ran)}"
                           for k in seeds))
    for v in VARIANTS[1:]:
        if not by[v] or not by["plain"]:
            continue
        d = paired_difference([by["plain"][k]["printed"] for k in seeds],
                              [by[v][k]["printed"] for k in seeds])
        ratio = [by[v][k]["map_error_m"] / by[v][k]["map_error_start_m"] for k in seeds]
        if d is None:
            continue
        out.append(f"{v} - plain: printed {d.diff_mean:+.2f} [{d.ci95[0]:+.2f}, "
                   f"{d.ci95[1]:+.2f}]; map error / survey's: mean {sum(ratio) / len(ratio):.3f}"
                   f", max {max(ratio):.3f}")
    for v in VARIANTS[1:]:
        if not by[v] or not any(by[v][k].get("unsurveyed") for k in seeds):
            continue
        errs = [e for k in seeds for e in by[v][k]["learned_error_m"]]
        n_un = sum(len(by[v][k]["unsurveyed"]) for k in seeds)
        worst = f", largest {max(errs) * 1e3:.1f} mm" if errs else ""
        out.append(f"{v}: learned {len(errs)} of {n_un} unsurveyed reflectors{worst}, "
                   f"{sum(e > 0.010 for e in errs)} above 10 mm; ok fixes above their "
                   f"protection level {sum(by[v][k].get('ok_above_pl', 0) for k in seeds)}")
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
    ap.add_argument("--draw-installed", type=int, default=0, metavar="K",
                    help="K unsurveyed reflectors at places drawn per seed (draw_world)")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    worlds = {s: (str(draw_world(Path(a.world), a.draw_installed, s, a.out))
                  if a.draw_installed else a.world) for s in range(a.seeds)}
    todo = [(s, v) for s in range(a.seeds) for v in a.variants.split(",")
            if not (a.out / f"{v}-s{s}.json").is_file()]
    print(f"{len(todo)} missions to run, {a.workers} workers", flush=True)
    with ProcessPoolExecutor(a.workers) as pool:
        futs = {pool.submit(run_case, worlds[s], s, v, a.samples): (s, v) for s, v in todo}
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
