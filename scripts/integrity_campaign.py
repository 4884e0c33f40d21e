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

Per fix (a station's measurement with status other than lost, the initial global fix at the
start pose and every relocalization while driving: ``GlobalFixes``) it counts hazardously misleading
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
    calibrate: bool = False  # the drawn robot calibrated first (--calibrate, twin calibrate)

    @property
    def name(self) -> str:
        return (f"{self.preset}-s{self.survey_seed}-{self.kind}"
                + ("-refine" if self.refine else "")
                + ("-cal" if self.calibrate and self.preset != "ideal" else ""))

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


class GlobalFixes:
    """Mission observer: the fixes that are no station's measurement (the initial global fix,
    heard as the ``reset`` event "global ...", and the relocalizations while driving, heard as
    ``relocalized`` events), each with the true pose of its instant (map frame = world frame
    in the twin: the station rows compare the same way)."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []
        self._truth = np.full(3, np.nan)
        self._pl = math.nan
        self._pending: tuple[str, str, float] | None = None

    def on_truth(self, t_s: float, pose_world: Any) -> None:
        if pose_world is not None:
            self._truth = np.asarray(pose_world, float)

    def on_fix(self, t_s: float, protection_level_m: float) -> None:
        self._pl = protection_level_m

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        if kind == "reset" and detail.startswith("global"):
            self._pending = ("initial", detail.split()[-1], self._pl)
        elif kind == "relocalized":  # "<status> <protection level m>"
            status, pl = detail.split()
            self._pending = (f"reloc@{t_s:.1f}", status, float(pl))

    def on_estimate(self, t_s: float, pose_map: Any, cov: Any, status: str) -> None:
        if self._pending is None:
            return
        name, st, pl = self._pending
        self._pending = None
        err = float(np.hypot(*(np.asarray(pose_map, float)[:2] - self._truth[:2])))
        self.rows.append({"station": name, "status": st, "printed": False, "pos_err_m": err,
                          "pl_m": pl, "placement_m": math.nan, "tol_m": math.nan,
                          "measured": st not in ("lost", "ambiguous")})

    def __getattr__(self, name: str) -> Any:  # every other observer callback: a no-op
        if name.startswith("on_"):
            return lambda *a, **k: None
        raise AttributeError(name)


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
    extra = GlobalFixes()
    sim = None
    if case.calibrate and case.preset != "ideal":  # the robot's scanners calibrated on its
        # own pattern past the reflectors (the map it has), as a crew does before printing
        from twin.experiment.calibrate import calibrate_world
        from twin.mission.loop import mission_world
        from twin.sim.calibrated import CalibratedSimulation

        cal = calibrate_world(world, lm, case.seed % 100000 + 1, 10.0)
        sim = CalibratedSimulation(mission_world(world, cfg), cal.result.scanners)
    try:
        res = run_mission(world, lm, cfg, case.seed % 100000, progress=False, sim=sim,
                          survey=mres.survey(), observers=[extra])  # type: ignore[list-item]
    except MissionFailed as exc:
        failure, res = exc.reason, exc.result
    finally:
        if sim is not None:
            sim.close()
    rows = [{"station": s.id, "status": s.status, "printed": bool(s.printed),
             "pos_err_m": s.pos_error_m, "pl_m": s.protection_level_m,
             "placement_m": s.placement_error_m, "tol_m": s.print_tolerance_m,
             "measured": bool(s.measured), "skip_reason": s.skip_reason}
            for s in res.stations] + extra.rows
    return {"case": case.name, "preset": case.preset, "survey_seed": case.survey_seed,
            "kind": case.kind, "faults": d["faults"], "failure": failure, "stations": rows,
            "wall_s": time.perf_counter() - t0}


def clopper_pearson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    a = 1 - conf
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def tally(rows: list[dict[str, Any]]) -> dict[str, int]:
    """Counts over station rows and the global-fix rows (``GlobalFixes``: no station, never
    printed). A PL miss: a fix with a finite protection level (any status) whose error
    exceeds it; HMI: one with status ok."""
    t = {"stations": 0, "fixes": 0, "ok": 0, "hmi": 0, "printed": 0, "wrong_prints": 0,
         "global_fixes": 0, "finite_pl": 0, "pl_miss": 0}
    for r in rows:
        is_station = not (r["station"] == "initial" or r["station"].startswith("reloc@"))
        t["stations"] += is_station
        if not r["measured"]:
            continue
        t["fixes"] += 1
        t["global_fixes"] += not is_station
        ok = r["status"] == "ok"
        t["ok"] += ok
        pl = r["pl_m"] if r["pl_m"] is not None else math.nan
        err = r["pos_err_m"] if r["pos_err_m"] is not None else math.nan
        finite = math.isfinite(pl)
        t["finite_pl"] += finite
        t["pl_miss"] += bool(finite and not (err <= pl))
        t["hmi"] += bool(ok and not (err <= pl))
        t["printed"] += r["printed"]
        t["wrong_prints"] += bool(r["printed"] and ok and r["placement_m"] > r["tol_m"])
    return t


def _cp(k: int, n: int) -> str:
    lo, hi = clopper_pearson(k, max(n, 1))
    return f"{k}/{n} (95 % CP [{lo:.5f}, {hi:.5f}])"


def report(results: list[dict[str, Any]], risk: float) -> str:
    lines = []
    by: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by.setdefault(f"{r.get('preset')}/{r.get('kind')}", []).extend(r.get("stations", []))
    head = (f"{'preset/kind':<26}{'st':>5}{'fixes':>6}{'glob':>5}{'ok':>5}{'HMI':>5}"
            f"{'finPL':>6}{'miss':>5}{'printed':>8}{'wrong':>6}")
    lines.append(head)
    allrows: list[dict[str, Any]] = []
    for key in sorted(by):
        t = tally(by[key])
        allrows += by[key]
        lines.append(f"{key:<26}{t['stations']:>5}{t['fixes']:>6}{t['global_fixes']:>5}"
                     f"{t['ok']:>5}{t['hmi']:>5}{t['finite_pl']:>6}{t['pl_miss']:>5}"
                     f"{t['printed']:>8}{t['wrong_prints']:>6}")
    seeds: dict[str, list[dict[str, Any]]] = {}
    presets: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        seeds.setdefault(f"{r.get('preset')}/s{r.get('survey_seed')}", []).extend(
            r.get("stations", []))
        presets.setdefault(str(r.get("preset")), []).extend(r.get("stations", []))
    lines.append("availability per survey seed (printed / stations):")
    lines.append("  " + ", ".join(f"{k} {tally(v)['printed']}/{tally(v)['stations']}"
                                  for k, v in sorted(seeds.items())))
    lines.append("availability per preset: " + ", ".join(
        f"{k} {tally(v)['printed']}/{tally(v)['stations']}" for k, v in sorted(presets.items())))
    t = tally(allrows)
    lines.append(f"TOTAL: {len(results)} missions, {t['stations']} stations, {t['fixes']} fixes "
                 f"({t['global_fixes']} initial/relocalization, {t['ok']} ok), stated risk "
                 f"{risk:g} per fix")
    lines.append(f"  HMI (ok, error > PL): {_cp(t['hmi'], t['ok'])}")
    lines.append(f"  PL misses (finite PL, error > PL): {_cp(t['pl_miss'], t['finite_pl'])}")
    lines.append(f"  wrong prints: {_cp(t['wrong_prints'], t['printed'])}, printed "
                 f"{t['printed']} ({t['printed'] / max(t['stations'], 1):.1%} availability)")
    bad = [(r["case"], s) for r in results for s in r.get("stations", [])
           if s["measured"] and s["pl_m"] is not None and math.isfinite(s["pl_m"])
           and not ((s["pos_err_m"] if s["pos_err_m"] is not None else math.inf) <= s["pl_m"])]
    for name, s in bad:
        lines.append(f"  miss: {name} {s['station']} {s['status']} error "
                     f"{(s['pos_err_m'] or math.nan) * 1e3:.1f} mm > PL {s['pl_m'] * 1e3:.1f} mm")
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
    ap.add_argument("--survey-seeds", default="",
                    help="comma-separated survey seeds (instead of 0 .. --seeds - 1)")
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
    ap.add_argument("--calibrate", action="store_true",
                    help="calibrate each drawn robot's scanners first (twin calibrate's pattern "
                         "on the case's map) and run its mission with the calibration applied")
    a = ap.parse_args(argv)
    presets, kinds = a.presets.split(","), a.kinds.split(",")
    stations = tuple(a.stations.split(","))
    seed_list = ([int(v) for v in a.survey_seeds.split(",")] if a.survey_seeds
                 else list(range(a.seeds)))
    if a.quick:  # every seed once, the fault kinds in turn (preset-shifted)
        cases = [Case(p, s, kinds[(s + i) % len(kinds)], stations, a.refine_map, a.calibrate)
                 for s in seed_list for i, p in enumerate(presets)]
    else:  # every kind on every seed
        cases = [Case(p, s, k, stations, a.refine_map, a.calibrate)
                 for s in seed_list for k in kinds for p in presets]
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
