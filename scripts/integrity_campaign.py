"""Integrity campaign (issue 27, item 3): surveys and faults nobody tuned the localizer on.

Every case is one surveyed map (survey seed), one robot drawn from the imperfection preset's
tolerance class (``twin.budget.nees.draw_robot``) and one random fault drawn from the case's
own seed, run as a reduced mission (fast printing, one layer, 720 beams, 10 Hz while driving,
the optimized map) on the paper workshop:

* ``none``: the plain site;
* ``decoys``: a retro-reflective pole 0.05-0.5 m beside 1-3 random reflectors (half of the
  draws on the side facing the plan centre);
* ``moved``: a reflector moved 0.05-2 m at a random station; ``removed``: one taken away;
* ``scanner_dead`` / ``scanner_degraded``: one scanner off, or noisier (range sigma 1-3 cm,
  10-40 % dropouts), from a random station on;
* ``spurious``: 1-4 reflective targets anywhere on the plan; ``kidnap``: the robot pushed
  0.2-1 m, 2-15 deg at a random station.

Per station (a fix: a measurement with status other than lost) it counts hazardously misleading
fixes (status ok, position error above the protection level), wrong prints (printed with
status ok, placement error above the station's ``print_tolerance_m``) and availability
(stations printed), per case and per survey seed, with Clopper-Pearson intervals on the miss
rate against the stated integrity risk (``RaimConfig.integrity_risk``). Results go to one JSON
file per case in ``--out`` (resumable: a case already there is not run again).

    .venv/bin/python scripts/integrity_campaign.py --quick [--out DIR] [--workers 2]
    .venv/bin/python scripts/integrity_campaign.py --seeds 30 --presets ideal,datasheet,paper
    .venv/bin/python scripts/integrity_campaign.py --seeds 15 --refine-map   # online refinement
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import tempfile
import time
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("none", "decoys", "moved", "removed", "scanner_dead", "scanner_degraded", "spurious",
         "kidnap")
SCANNERS = ("scanner_front_left", "scanner_rear_right")


@dataclass(frozen=True)
class Case:
    preset: str
    survey_seed: int
    kind: str
    stations: tuple[str, ...]
    refine: bool = False  # online map refinement (--refine-map)

    @property
    def name(self) -> str:
        return f"{self.preset}-s{self.survey_seed}-{self.kind}" + ("-refine" if self.refine
                                                                    else "")

    @property
    def seed(self) -> int:  # the case's own draws (fault layout, robot, mission noise)
        return zlib.crc32(self.name.encode())


def draw_faults(case: Case, doc: dict[str, Any], rng: np.random.Generator
                ) -> list[dict[str, Any]]:
    """The fault schedule of ``case`` (world file syntax, twin/world/faults.py)."""
    refl = {r["id"]: np.array(r["xy"], float) for r in doc["reflectors"]}
    ids = sorted(refl)
    plan0, size = np.array(doc["plan"]["origin_m"], float), np.array(doc["plan"]["size_m"], float)
    centre = plan0 + 0.5 * size
    at = {"station": str(rng.choice(case.stations))}

    def unit(a: float) -> list[float]:
        return [float(np.cos(a)), float(np.sin(a))]

    k = case.kind
    if k == "none":
        return []
    if k == "decoys":
        xy = []
        for rid in rng.choice(ids, int(rng.integers(1, 4)), replace=False):
            d = float(rng.uniform(0.05, 0.5))
            to_c = centre - refl[rid]
            a = (math.atan2(to_c[1], to_c[0]) + rng.uniform(-0.3, 0.3) if rng.random() < 0.5
                 else rng.uniform(-math.pi, math.pi))
            xy.append((refl[rid] + d * np.array(unit(a))).round(4).tolist())
        return [{"kind": "spurious_targets", "xy": xy, "at": {"time_s": 0.0}}]
    if k == "moved":
        rid = str(rng.choice(ids))
        d = float(rng.uniform(0.05, 2.0))
        xy = (refl[rid] + d * np.array(unit(rng.uniform(-math.pi, math.pi)))).round(4).tolist()
        return [{"kind": "reflector_moved", "reflector": rid, "xy": xy, "at": at}]
    if k == "removed":
        return [{"kind": "reflector_removed", "reflector": str(rng.choice(ids)), "at": at}]
    if k == "scanner_dead":
        return [{"kind": "scanner_dead", "scanner": str(rng.choice(SCANNERS)), "at": at}]
    if k == "scanner_degraded":
        return [{"kind": "scanner_degraded", "scanner": str(rng.choice(SCANNERS)),
                 "range_sigma_m": round(float(rng.uniform(0.01, 0.03)), 4),
                 "dropout": round(float(rng.uniform(0.1, 0.4)), 3), "at": at}]
    if k == "spurious":
        n = int(rng.integers(1, 5))
        xy = (plan0 + rng.uniform(0, 1, (n, 2)) * size).round(3).tolist()
        return [{"kind": "spurious_targets", "xy": xy, "at": {"time_s": 0.0}}]
    if k == "kidnap":
        d = float(rng.uniform(0.2, 1.0))
        return [{"kind": "kidnap", "dxy_m": [round(v * d, 4) for v in unit(rng.uniform(-3, 3))],
                 "dyaw_deg": round(float(rng.uniform(2, 15) * rng.choice([-1, 1])), 3),
                 "at": at}]
    raise ValueError(f"unknown fault kind {k!r}")


def run_case(case: Case) -> dict[str, Any]:
    """One reduced mission; per-station rows (or the failure)."""
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()
    from twin.budget.nees import draw_robot
    from twin.errors import InputError
    from twin.mission import MissionConfig
    from twin.mission.loop import MissionFailed, run_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.tools.validate import dump_yaml
    from twin.world import load_world

    rng = np.random.default_rng(case.seed)
    doc = yaml.safe_load((ROOT / "worlds" / "paper_workshop.yaml").read_text())
    doc["robot"]["model"] = str(ROOT / "models" / "robot" / "robot.xml")
    doc.setdefault("imperfections", {})["preset"] = case.preset
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(20):  # a drawn fault the world rejects (a reflector inside a wall): redraw
            d = copy.deepcopy(doc)
            d["faults"] = draw_faults(case, d, rng)
            p = Path(tmp) / "world.yaml"
            p.write_text(dump_yaml(d, sort_keys=False))
            try:
                world = load_world(p)
                break
            except InputError:
                continue
        else:
            return {"case": case.name, "error": "no valid fault layout drawn"}
    if case.preset != "ideal":
        world = replace(world, imperfections=draw_robot(world.imperfections, rng,
                                                        int(rng.integers(1 << 30))))
    mres = survey_map(world, case.survey_seed)
    lm = landmark_maps(world, mres)["optimized"]
    cfg = MissionConfig(fast_print=True, layers=1, samples=720, scan_hz_driving=10.0,
                        station_order=case.stations, refine_map=case.refine)
    failure = ""
    try:
        res = run_mission(world, lm, cfg, case.seed % 100000, progress=False,
                          survey=mres.survey())
    except MissionFailed as exc:
        failure, res = exc.reason, exc.result
    rows = [{"station": s.id, "status": s.status, "printed": bool(s.printed),
             "pos_err_m": s.pos_error_m, "pl_m": s.protection_level_m,
             "placement_m": s.placement_error_m, "tol_m": s.print_tolerance_m,
             "measured": bool(s.measured)} for s in res.stations]
    return {"case": case.name, "preset": case.preset, "survey_seed": case.survey_seed,
            "kind": case.kind, "faults": d["faults"], "failure": failure, "stations": rows,
            "wall_s": time.perf_counter() - t0}


def clopper_pearson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    a = 1 - conf
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def tally(rows: list[dict[str, Any]]) -> dict[str, int]:
    t = {"stations": 0, "fixes": 0, "ok": 0, "hmi": 0, "printed": 0, "wrong_prints": 0}
    for r in rows:
        t["stations"] += 1
        if not r["measured"]:
            continue
        t["fixes"] += 1
        ok = r["status"] == "ok"
        t["ok"] += ok
        pl = r["pl_m"] if r["pl_m"] is not None else math.nan
        t["hmi"] += bool(ok and not (r["pos_err_m"] <= pl))
        t["printed"] += r["printed"]
        t["wrong_prints"] += bool(r["printed"] and ok and r["placement_m"] > r["tol_m"])
    return t


def report(results: list[dict[str, Any]], risk: float) -> str:
    lines = []
    by: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by.setdefault(f"{r.get('preset')}/{r.get('kind')}", []).extend(r.get("stations", []))
    head = f"{'preset/kind':<26}{'st':>5}{'fixes':>6}{'ok':>5}{'HMI':>5}{'printed':>8}{'wrong':>6}"
    lines.append(head)
    allrows: list[dict[str, Any]] = []
    for key in sorted(by):
        t = tally(by[key])
        allrows += by[key]
        lines.append(f"{key:<26}{t['stations']:>5}{t['fixes']:>6}{t['ok']:>5}{t['hmi']:>5}"
                     f"{t['printed']:>8}{t['wrong_prints']:>6}")
    seeds: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        seeds.setdefault(f"{r.get('preset')}/s{r.get('survey_seed')}", []).extend(
            r.get("stations", []))
    lines.append("availability per survey seed (printed / stations):")
    lines.append("  " + ", ".join(f"{k} {tally(v)['printed']}/{tally(v)['stations']}"
                                  for k, v in sorted(seeds.items())))
    t = tally(allrows)
    lo, hi = clopper_pearson(t["hmi"], max(t["ok"], 1))
    lines.append(f"TOTAL: {len(results)} missions, {t['stations']} stations, {t['fixes']} fixes "
                 f"({t['ok']} ok), HMI {t['hmi']} (rate {t['hmi'] / max(t['ok'], 1):.4f}, "
                 f"95 % CP [{lo:.4f}, {hi:.4f}] vs stated risk {risk:g}), wrong prints "
                 f"{t['wrong_prints']}, printed {t['printed']} "
                 f"({t['printed'] / max(t['stations'], 1):.1%} availability)")
    failed = [r["case"] for r in results if r.get("failure") or r.get("error")]
    if failed:
        lines.append(f"failed missions: {', '.join(failed)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from twin.core.raim import RaimConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="a subset for ~25 min on 2 cores: each seed one fault kind (rotating)")
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--presets", default="ideal,datasheet,paper")
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--stations", default="S1,S2,S3,S4,S5,S6")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("integrity_campaign"))
    ap.add_argument("--report-only", action="store_true", help="tally the cases already run")
    ap.add_argument("--reverse", action="store_true",
                    help="run the cases last first (a second process on the same --out)")
    ap.add_argument("--refine-map", action="store_true",
                    help="the missions refine the map online (MissionConfig.refine_map)")
    a = ap.parse_args(argv)
    presets, kinds = a.presets.split(","), a.kinds.split(",")
    n_seeds, stations = a.seeds, tuple(a.stations.split(","))
    if a.quick:  # every seed once, the fault kinds in turn (preset-shifted)
        cases = [Case(p, s, kinds[(s + i) % len(kinds)], stations, a.refine_map)
                 for s in range(n_seeds) for i, p in enumerate(presets)]
    else:  # every kind on every seed
        cases = [Case(p, s, k, stations, a.refine_map)
                 for s in range(n_seeds) for k in kinds for p in presets]
    a.out.mkdir(parents=True, exist_ok=True)
    todo = [] if a.report_only else [c for c in cases
                                     if not (a.out / f"{c.name}.json").is_file()]
    if a.reverse:
        todo.reverse()
    print(f"{len(cases)} cases, {len(todo)} to run, {a.workers} workers", flush=True)
    with ProcessPoolExecutor(a.workers) as pool:
        futs = {pool.submit(run_case, c): c for c in todo}
        for f in as_completed(futs):
            r = f.result()
            tmp = a.out / f"{futs[f].name}.json.tmp"
            tmp.write_text(json.dumps(r, default=lambda v: None if v != v else v))
            tmp.replace(a.out / f"{futs[f].name}.json")
            print(f"done {r['case']} ({r.get('wall_s', 0):.0f} s) {tally(r.get('stations', []))}",
                  flush=True)
    results = [json.loads((a.out / f"{c.name}.json").read_text()) for c in cases
               if (a.out / f"{c.name}.json").is_file()]
    print(report(results, RaimConfig().integrity_risk))
    return 0


if __name__ == "__main__":
    sys.exit(main())
