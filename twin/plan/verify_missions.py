"""Verification that is the truth: reduced missions of the planned layout (issue 29, item 3).

For each survey seed s of ``--verify-seeds N`` (seeds 0..N-1) and each of three worlds (the
planned world DIR/world.yaml; the base world as it is; the base world's layout with the
planned survey, DIR/world_resurveyed.yaml, to tell the layout's share from the survey's)
one draw: survey with seed
s (the world's ``survey:`` section, so the planned world measures the planned pairs), the
optimized map, and a reduced mission with it (``--fast``, the plan's ``--samples`` beams,
``--scan-rate`` Hz while driving: ``twin run --fast --samples N --scan-rate R`` on that
map). The draws run on the sweep executor and its results store (DIR/verify_missions/, as
``--runs``: a rerun after a kill does only the draws not yet done; a progress bar over them).

Per draw: the stations printed, and the wrong prints: printed with the true placement error
above the station's ``print_tolerance_m``. The plan is ``verified`` when on every seed the
planned layout prints no station wrong, prints at least the stations the gate promised
(by count) and at least as many as the base world's layout; otherwise every shortfall is a
``warning:`` line (and ``twin plan-layout --strict`` exits 1).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from twin.plan.gated import GateOutcome
from twin.plan.options import RunOptions
from twin.plan.spec_types import PlanSpec
from twin.sweep.params import Run, run_key
from twin.sweep.variants import digest

TARGET = "twin.plan.verify_missions:mission_draw"
#: planned: DIR/world.yaml; world: the base world as it is; world_resurveyed: the base
#: world's layout with the planned survey's repeats (DIR/world_resurveyed.yaml): what the
#: layout adds beyond the better survey
LAYOUTS = ("planned", "world", "world_resurveyed")
Log = Callable[[str], None]


def mission_options(world: str, samples: int | None, scan_rate_hz: float) -> dict[str, Any]:
    """The options of ``twin run`` (twin/cli/run.py) for a reduced verification mission."""
    return {"world": world, "fast": True, "samples": samples, "scan_rate": scan_rate_hz,
            "layers": None, "stations": None, "calibration": None, "video": False,
            "fps": 25.0, "speedup": 40.0, "width": 960, "height": 540,
            "camera": "perspective", "stills": "", "bag": None, "bag_epoch": None,
            "no_progress": True}


def mission_draw(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """One draw in a worker: survey of the seed, optimized map, the reduced mission."""
    from twin.experiment.draws import fresh_draw
    from twin.experiment.mission import run_map_mission
    from twin.mission.maps import landmark_maps, survey_map
    from twin.tools.mapfile import write_map

    out, _, opts, world, cfg = fresh_draw(payload)
    mres = survey_map(world, opts.seed)
    write_map(out / "map.yaml", mres, {r.id: r.diameter_m for r in world.reflectors})
    run_map_mission(opts, world, landmark_maps(world, mres)["optimized"], cfg, out / "optimized",
                    "optimized", video=False, threads=False, base=mres)
    return []


def resurveyed(spec: PlanSpec, out: Path, gate: GateOutcome | None) -> Path:
    """DIR/world_resurveyed.yaml: the base world's reflectors and pairs, the planned repeats."""
    from twin.plan.verify import write_planned_world

    w = spec.world
    keys: dict[str, Any] = {}
    if gate is not None:
        sigma_m, sigma_rel = gate.survey.sigmas(w)
        keys = {"sigma_m": sigma_m, "sigma_rel": sigma_rel}
    refl = [(r.id, r.xy[0], r.xy[1]) for r in w.reflectors]
    path, _ = write_planned_world(spec.base_world, refl, out, keys, "world_resurveyed.yaml")
    return path


def draw_outcome(run_dir: Path) -> dict[str, Any]:
    """Printed stations and wrong prints of a finished draw (its stations.csv)."""
    with open(run_dir / "optimized" / "stations.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    printed, wrong = [], []
    for r in rows:
        if r["printed"].strip().lower() not in ("1", "true", "yes"):
            continue
        printed.append(r["station"])
        err, tol = float(r["placement_err_m"] or "nan"), float(r["print_tolerance_m"] or "nan")
        if not (math.isfinite(err) and err <= tol):
            wrong.append({"station": r["station"], "placement_err_m": err,
                          "print_tolerance_m": tol})
    return {"n_printed": len(printed), "printed": printed, "n_wrong": len(wrong),
            "wrong": wrong, "n_stations": len(rows)}


def verify_missions(spec: PlanSpec, planned_world: Path, out: Path, gate: GateOutcome | None,
                    opts: RunOptions, log: Log) -> dict[str, Any]:
    from twin.sweep.executor import execute
    from twin.sweep.store import ResultStore

    seeds = tuple(range(max(1, opts.verify_seeds)))
    vdir = out / "verify_missions"
    worlds = {"planned": str(planned_world.resolve()), "world": spec.base_world,
              "world_resurveyed": str(resurveyed(spec, out, gate).resolve())}
    runs: list[Run] = []
    tasks: list[dict[str, Any]] = []
    for p, name in enumerate(LAYOUTS):
        params = {"kind": "plan_verification", "layout": name,
                  "options": mission_options(worlds[name], opts.samples, opts.scan_rate_hz),
                  "world_sha256": digest({"text": Path(worlds[name]).read_text()})}
        for s in seeds:
            key = run_key(params, s)
            run = Run(len(runs), p, digest(params), key, s, params)
            runs.append(run)
            tasks.append({"kind": "call", "target": TARGET, "run_key": key, "seed": s,
                          "payload": {"options": params["options"], "seed": s,
                                      "out": str(vdir / f"{name}_seed{s}")}})
    log(f"verification: {len(runs)} reduced missions (--fast, {opts.samples or 'world'} "
        f"beams, {opts.scan_rate_hz:g} Hz while driving; layouts {', '.join(LAYOUTS)}; "
        f"survey seeds {', '.join(map(str, seeds))}) into {vdir}")
    meta = {"verification": "plan-layout missions"}
    with ResultStore.create_or_resume(vdir, digest([r.run_key for r in runs]), meta) as store:
        done = store.finished_keys()
        todo = [i for i, r in enumerate(runs) if r.run_key not in done]
        execute([runs[i] for i in todo], [tasks[i] for i in todo], store, total=len(runs),
                skipped=len(runs) - len(todo), workers=1, backend=opts.backend,
                address=opts.address, progress=opts.progress)
        status = {r["run_key"]: (r["status"], r.get("error")) for r in store.runs()}
    per: dict[str, list[dict[str, Any]]] = {n: [] for n in LAYOUTS}
    for r, t in zip(runs, tasks, strict=True):
        st, err = status.get(r.run_key, ("missing", None))
        row: dict[str, Any] = {"seed": r.seed, "status": st}
        if st == "ok":
            row.update(draw_outcome(vdir / Path(str(t["payload"]["out"])).name))
        else:
            row["error"] = err
        per[r.params["layout"]].append(row)
    return verdict(per, gate, seeds, opts, log)


def verdict(per: dict[str, list[dict[str, Any]]], gate: GateOutcome | None,
            seeds: tuple[int, ...], opts: RunOptions, log: Log) -> dict[str, Any]:
    """The side-by-side table, the warnings and ``verified`` (module doc)."""
    promised = gate.n_ok if gate is not None else None
    names = [n for n in LAYOUTS if n in per]
    log(f"{'seed':>5}" + "".join(f"{n + ' printed':>26}{'wrong':>7}" for n in names))
    warnings = []
    for i, s in enumerate(seeds):
        p, w = per["planned"][i], per["world"][i]
        log(f"{s:>5}" + "".join(f"{per[n][i].get('n_printed', '-'):>26}"
                                f"{per[n][i].get('n_wrong', '-'):>7}" for n in names))
        for n in names[2:]:
            if per[n][i].get("n_wrong"):
                warnings.append(f"seed {s}: the {n} layout printed {per[n][i]['n_wrong']} "
                                "station(s) out of tolerance")
        if p["status"] != "ok" or w["status"] != "ok":
            warnings.append(f"seed {s}: a verification mission failed "
                            f"({p.get('error') or w.get('error')})")
            continue
        if p["n_wrong"]:
            warnings.append(f"seed {s}: the planned layout printed {p['n_wrong']} station(s) "
                            f"out of tolerance: "
                            + ", ".join(x["station"] for x in p["wrong"]))
        if promised is not None and p["n_printed"] < promised:
            warnings.append(f"seed {s}: the planned layout printed {p['n_printed']} "
                            f"stations, the plan promised {promised}")
        if p["n_printed"] < w["n_printed"]:
            warnings.append(f"seed {s}: the planned layout printed {p['n_printed']} "
                            f"stations, the world's own layout {w['n_printed']}")
    for line in warnings:
        log(f"warning: {line}")
    verified = not warnings
    log(f"verified: {str(verified).lower()} (reduced missions over {len(seeds)} survey "
        f"seed(s); promised {promised if promised is not None else '-'} stations)")
    return {"mode": "missions", "seeds": list(seeds), "samples": opts.samples,
            "scan_rate_hz": opts.scan_rate_hz, "promised": promised,
            **{n: per[n] for n in names}, "warnings": warnings,
            "verified": verified}
