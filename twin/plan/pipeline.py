"""``twin plan-layout`` end to end: candidates -> visibility -> optimizer -> world -> verification.

Writes ``DIR/world.yaml`` (the base world with the planned reflectors), ``DIR/report.json``
(contract keys: ``n_reflectors``, ``lower_bound``, ``greedy_n_reflectors``, ``min_visible``
over every station and phase, ``worst_gdop``, ``reflectors`` [{id, xy}]), ``DIR/plots/`` and,
with verification, ``DIR/verify/`` (the static sweep of paper, hand-made and planned layouts).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from twin.core.matching import MatchingConfig
from twin.plan import report as plots
from twin.plan.candidates import CandidateSet, build_candidates
from twin.plan.gated import GateOutcome, optimize_gated
from twin.plan.geometry import matching_margin
from twin.plan.mapcov import SurveyModel
from twin.plan.optimize import PlanResult
from twin.plan.options import RunOptions
from twin.plan.problem import Problem
from twin.plan.spec_types import PlanSpec
from twin.plan.verify import write_planned_world
from twin.plan.verify_static import matching_cfg, verify_static
from twin.plan.visibility import (
    EvalPose,
    Visibility,
    compute_visibility,
    compute_visibility_parallel,
    eval_poses,
)
from twin.tools.scanfile import write_json_atomic

__all__ = ["RunOptions", "matching_cfg", "plan_layout"]

#: What the planner optimizes, for the report (issue 29 item 5)
OBJECTIVE = ("fewest reflectors (objective count; weighted: the spec's cost per candidate), "
             "then the smallest worst GDOP")


def visibility(spec: PlanSpec, cands: CandidateSet, poses: list[EvalPose],
               opts: RunOptions) -> Visibility:
    if opts.backend == "local" and opts.workers <= 1:
        return compute_visibility(spec.world, cands.xy, poses, spec.requirements.arm_postures)
    return compute_visibility_parallel(spec.world, cands.xy, poses,
                                       spec.requirements.arm_postures, opts.backend,
                                       opts.workers, address=opts.address, samples=opts.samples)


def problem(spec: PlanSpec, cands: CandidateSet, vis: Visibility,
            extra_k: np.ndarray | None = None) -> Problem:
    r, sc = spec.requirements, spec.world.scanner
    cost = cands.costs()
    if spec.objective.kind == "count":
        cost[cands.fixed_idx] = 1.0  # the count includes the kept reflectors
    return Problem(cands.xy, cost, cands.fixed_idx, vis.visible,
                   np.array([p.T_world_base for p in vis.poses], float), vis.T_base_scanner,
                   r.k, r.one_out, r.max_gdop, r.max_crlb_sigma_m, max(sc.range_sigma_m, 1e-6),
                   (2.0 * math.pi / sc.samples) / math.sqrt(12.0), r.min_spacing_m,
                   matching_cfg(spec), survey_model(spec, cands), extra_k)


def survey_model(spec: PlanSpec, cands: CandidateSet) -> SurveyModel | None:
    if not spec.requirements.crlb_with_map:
        return None
    sv = spec.world.survey
    ids = [c.id for c in cands.candidates]
    return SurveyModel(sv.sigma_m, sv.sigma_rel, sv.max_range_m,
                       (ids.index(sv.gauge[0]), ids.index(sv.gauge[1])))


def chosen_reflectors(cands: CandidateSet, sel: np.ndarray) -> list[dict[str, Any]]:
    out, n = [], 0
    for i in sel:
        c = cands.candidates[int(i)]
        if not c.fixed:
            n += 1
        out.append({"id": c.id if c.fixed else f"p{n}", "xy": [c.xy[0], c.xy[1]],
                    "candidate": c.id, "source": c.source, "fixed": c.fixed, "cost": c.cost})
    return out


def station_grid(poses: tuple[EvalPose, ...], counts: np.ndarray, stations: list[str]
                 ) -> np.ndarray:
    g = np.full((len(stations), len(stations)), np.nan)
    idx = {s: i for i, s in enumerate(stations)}
    for p, c in zip(poses, counts, strict=True):
        if p.station is not None:
            g[idx[p.station], p.phase] = c
    return g


def _score_dict(s: Any, n: int) -> dict[str, Any]:
    return {"n_reflectors": n, "cost": s.cost, "violations": s.violations,
            "deficit": s.deficit, "geometry_violations": s.geometry,
            "one_out_violations": s.one_out, "triangle_conflicts": s.conflicts,
            "spacing_violations": s.spacing, "min_visible": s.min_visible,
            "worst_gdop": s.worst_gdop if math.isfinite(s.worst_gdop) else None}


def plan_layout(spec: PlanSpec, out: Path, opts: RunOptions,
                log: Callable[[str], None] = print) -> dict[str, Any]:
    t_all = time.perf_counter()
    if opts.samples is not None:  # the beam count the missions run with (--samples)
        from twin.world.scanners import with_scanner_overrides

        spec = replace(spec, world=with_scanner_overrides(spec.world, {"samples": opts.samples},
                                                          {"samples": "--samples"}))
    world = spec.world
    req = spec.requirements
    cands = build_candidates(spec)
    log(f"candidates: {len(cands.candidates)} kept ({len(cands.fixed_idx)} fixed), "
        f"{len(cands.rejected)} rejected by keep-out")
    poses = eval_poses(world, req.phases, req.paths, req.path_spacing_m)
    vis = visibility(spec, cands, poses, opts)
    n_c = len(cands.candidates)
    cast_ms = 1e3 * (vis.seconds - vis.build_seconds) / max(n_c, 1)
    log(f"visibility: {len(poses)} poses x phases x {len(req.arm_postures)} posture(s) x "
        f"{n_c} candidates: {vis.n_rays} rays in {vis.seconds:.2f} s (model build "
        f"{vis.build_seconds:.2f} s; casting {cast_ms:.2f} ms per candidate, backend "
        f"{opts.backend})")
    unsat = [poses[i].name + f"@{poses[i].phase}"
             for i in problem(spec, cands, vis).unsatisfiable]
    if unsat:
        log(f"warning: {len(unsat)} pose/phase(s) see fewer candidates than required: "
            f"{', '.join(unsat[:8])}{' ...' if len(unsat) > 8 else ''}")
    prob, res, gate = optimize_gated(spec, cands, vis, lambda e: problem(spec, cands, vis, e),
                                     log)
    report = _report(spec, cands, vis, prob, res, unsat, gate)
    _log_result(report, log)
    refl = [(r["id"], r["xy"][0], r["xy"][1]) for r in report["reflectors"]]
    world_path, planned_world = write_planned_world(spec.base_world, refl, out,
                                                    report["survey"])
    report["world"] = str(world_path)
    if opts.order:
        from twin.plan.order import search_order

        report["station_order"] = search_order(planned_world, spec, opts.workers, log)
    if opts.verify and opts.verify_mode == "static":
        report["verification"] = verify_static(spec, out, refl, opts, log)
    elif opts.verify:
        from twin.plan.verify_missions import verify_missions

        report["verification"] = verify_missions(spec, world_path, out, gate, opts, log)
    st_ids = [s.id for s in world.stations]
    counts = vis.any_scanner[:, res.selected].sum(axis=1)
    grids = [("planned: ray-cast prediction", station_grid(vis.poses, counts, st_ids))]
    if "planned_visible_grid" in report.get("verification", {}):
        grids.append(("planned: static sweep (scans)",
                      np.array(report["verification"]["planned_visible_grid"], float)))
    plots.plot_heatmaps(st_ids, grids, req.k, out / "plots" / "visible.png")
    if report.get("verification", {}).get("mode") == "missions":
        plots.plot_verification(report["verification"], None if gate is None else gate.n_ok,
                                len(st_ids), out / "plots" / "verify.png")
    rej = np.array([r.xy for r in cands.rejected], float).reshape(-1, 2)
    plots.plot_site(world, cands.xy, rej, [(r["id"], r["xy"][0], r["xy"][1], r["fixed"])
                                           for r in report["reflectors"]],
                    out / "plots" / "site.png",
                    f"{spec.name}: {report['n_reflectors']} reflectors (IP bound "
                    f"{report['lower_bound']}), worst GDOP {report['worst_gdop']:.2f}")
    report["seconds_total"] = time.perf_counter() - t_all
    write_json_atomic(out / "report.json", report)
    log(f"wrote {out}/world.yaml, report.json, plots/ (site, visible"
        + (", verify" if (out / "plots" / "verify.png").is_file() else "") + ")")
    log(f"mission check: twin map --world {world_path} --seed 1 --out {out}/map.yaml && "
        f"twin run --world {world_path} --map {out}/map.yaml --fast --samples "
        f"{world.scanner.samples} --scan-rate {opts.scan_rate_hz:g} --out {out}/mission")
    return report


def _report(spec: PlanSpec, cands: CandidateSet, vis: Visibility, prob: Problem,
            res: PlanResult, unsat: list[str], gate: GateOutcome | None) -> dict[str, Any]:
    sel = res.selected
    st = np.array([p.station is not None for p in vis.poses])
    counts = vis.any_scanner[:, sel].sum(axis=1)
    n = len(sel)
    lb = res.ip.lower_bound
    cfg = matching_cfg(spec) or MatchingConfig()
    reflectors = chosen_reflectors(cands, sel)
    return {
        "name": spec.name, "spec": spec.source, "base_world": spec.base_world,
        "n_reflectors": n, "cost": res.score.cost, "lower_bound": lb,
        "gap": (res.score.cost - lb) / res.score.cost if res.score.cost else 0.0,
        "ip": {"objective": res.ip.objective, "n_reflectors": len(res.ip.selected),
               "status": res.ip.status, "seconds": res.ip.seconds,
               "spacing_pairs": res.ip.n_spacing_pairs, "spacing_in_ip": res.ip.spacing_in_ip,
               "rounds": res.ip_rounds, "lazy_cuts": res.ip_cuts,
               "solution_feasible": res.ip_feasible, "optimal": res.ip.optimal,
               "score": _score_dict(res.ip_score, len(res.ip.selected))},
        "greedy_n_reflectors": len(res.greedy), "greedy_cover_n_reflectors":
            len(res.greedy_cover), "greedy": _score_dict(res.greedy_score, len(res.greedy)),
        "min_visible": int(counts[st].min()) if st.any() else None,
        "path_min_visible": int(counts[~st].min()) if (~st).any() else None,
        "worst_gdop": res.score.worst_gdop,
        "worst_crlb_sigma_m": res.score.worst_sigma_m if math.isfinite(res.score.worst_sigma_m)
        else None,
        "requirements": {"k": spec.requirements.k, "one_out": spec.requirements.one_out,
                         "max_gdop": spec.requirements.max_gdop,
                         "max_crlb_sigma_m": spec.requirements.max_crlb_sigma_m,
                         "crlb_with_map": spec.requirements.crlb_with_map,
                         "min_spacing_m": spec.requirements.min_spacing_m,
                         "matching": spec.requirements.matching,
                         "phases": spec.requirements.phases, "paths": spec.requirements.paths},
        "score": _score_dict(res.score, n),
        "result_from": res.origin,
        "local_search_budget_hit": res.local_budget_hit,
        "ip_repaired": _score_dict(res.ip_repaired_score, len(res.ip_repaired)),
        "matching_margin": matching_margin(cands.xy[sel], cfg),
        "reflectors": reflectors,
        "unsatisfiable_poses": unsat,
        "n_candidates": len(cands.candidates), "n_poses": len(vis.poses),
        "rejected": [{"xy": list(r.xy), "source": r.source, "reason": r.reason}
                     for r in cands.rejected],
        "visibility": {"seconds": vis.seconds, "n_rays": vis.n_rays,
                       "model_build_seconds": vis.build_seconds},
        "optimizer_seconds": res.seconds,
        "optimized": {"objective": OBJECTIVE, "constraints": _constraints(spec),
                      "gate": None if gate is None else gate.as_dict()["what"],
                      "scanner_samples": spec.world.scanner.samples},
        "gate": None if gate is None else gate.as_dict(),
        "survey_plan": None if gate is None else {
            "repeats": gate.survey.repeats, "n_pairs": len(gate.survey.pairs or ()),
            "tape_sigma_m": spec.world.survey.sigma_m,
            "what": "measure every listed pair `repeats` times and enter the mean: the "
                    "planned world's survey.sigma_m is that mean's noise"},
        "survey": None if gate is None else planned_survey(gate, reflectors, spec),
        # the plan's verdict: every requirement AND (with the gate) every station through it
        "feasible": res.score.violations == 0 and (gate is None or gate.n_ok == len(
            gate.stations)),
        "requirements_met": res.score.violations == 0,
    }


def planned_survey(gate: GateOutcome, reflectors: list[dict[str, Any]], spec: PlanSpec
                   ) -> dict[str, Any]:
    """The planned world's ``survey:`` keys: the pairs (planned ids) and the noise of each
    pair's mean of ``repeats`` measurements (twin/plan/survey_plan.py)."""
    name = {r["candidate"]: r["id"] for r in reflectors}
    sigma_m, sigma_rel = gate.survey.sigmas(spec.world)
    return {"pairs": [[name[a], name[b]] for a, b in gate.survey.pairs or ()],
            "sigma_m": sigma_m, "sigma_rel": sigma_rel}


def _constraints(spec: PlanSpec) -> list[str]:
    r = spec.requirements
    out = [f"k >= {r.k} reflectors visible" + (" with any one removed (one-out)"
                                                 if r.one_out else "")
           + f" at every station and phase ({r.phases})" + (" and along the drives"
                                                             if r.paths else "")]
    if r.max_gdop is not None:
        out.append(f"GDOP <= {r.max_gdop:g}")
    if r.max_crlb_sigma_m is not None:
        out.append(f"CRLB sigma <= {r.max_crlb_sigma_m * 1e3:g} mm")
    if r.matching:
        out.append("no two layout triangles confusable by the matcher")
    if r.min_spacing_m > 0:
        out.append(f"reflectors >= {r.min_spacing_m:g} m apart")
    if r.pl_gate:
        out.append("print gate: predicted protection level <= print tolerance at every "
                   "station's arrival phase (lazy demands, up to "
                   f"{r.gate_rounds} rounds)")
    return out


def _log_result(r: dict[str, Any], log: Callable[[str], None]) -> None:
    ip = r["ip"]
    log(f"integer program: {ip['n_reflectors']} reflectors after {ip['rounds']} round(s), "
        f"{ip['lazy_cuts']} lazy cuts ({ip['status']}, {ip['seconds']:.2f} s); its solution "
        f"{'meets' if ip['solution_feasible'] else 'breaks'} every requirement; lower bound "
        f"{r['lower_bound']}")
    log(f"planned: {r['n_reflectors']} reflectors (cost {r['cost']:g}), bound "
        f"{r['lower_bound']}, gap {100 * r['gap']:.1f} %, feasible {r['feasible']}, "
        f"min visible {r['min_visible']}, worst GDOP {r['worst_gdop']:.2f}, matching margin "
        f"{r['matching_margin']:.2f} (> 1 holds); from the {r['result_from']} start")
    if r.get("local_search_budget_hit"):
        log("warning: the local search (repair, moves) stopped at its time budget "
            "(optimizer.time_limit_s x 5): the layout is the best found by then")
    log(f"greedy baseline: {r['greedy_n_reflectors']} reflectors after repair "
        f"({r['greedy_cover_n_reflectors']} for coverage alone), worst GDOP "
        f"{r['greedy']['worst_gdop'] or float('inf'):.2f}, violations "
        f"{r['greedy']['violations']}")
    log("reflectors: " + ", ".join(f"{x['id']} ({x['xy'][0]:.2f}, {x['xy'][1]:.2f})"
                                   for x in r["reflectors"]))
