"""The layout optimized against the mission's print gate (issue 29, item 1).

The integer program and its repair (twin/plan/optimize.py) cover k visible reflectors (k >= 4
with one-out by default), the geometry bound and the matching margin at every pose and phase.
The gate (twin/plan/gate.py: each station's predicted protection level within its print
tolerance, at its arrival phase) is not linear in the layout and costs ~0.3 s per station, so
it is an outer loop of lazy demands: optimize, predict every station's protection level, and
where it breaks the tolerance demand one more reflector in view of that station (while more
are visible at all), then optimize again; at most ``requirements.gate_rounds`` rounds. The
result is the layout of the round that meets the other requirements, then with the most
stations through the gate, then the fewest survey repeats, then the lowest cost.

A station the last round cannot bring through the gate is reported with its predicted
protection level, its tolerance, the reflectors in view and the protection level the same
geometry would have with an exact map: above the tolerance means the scanner and geometry
limit it, below means the survey (the map's joint covariance) does.

Each round also plans the survey's repeats (twin/plan/survey_plan.py): the fewest with which
every station passes. A station that fails even with the most repeats is geometry-limited:
that is where the next round demands one more reflector.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.plan.candidates import CandidateSet
from twin.plan.gate import GateModel, StationGate
from twin.plan.optimize import PlanResult, optimize
from twin.plan.problem import Problem
from twin.plan.spec_types import PlanSpec
from twin.plan.survey_plan import MAX_REPEATS, SurveyPlan, needed_repeats
from twin.plan.visibility import Visibility

Log = Callable[[str], None]


@dataclass(frozen=True)
class GateOutcome:
    stations: tuple[StationGate, ...]
    exact_map_pl_m: tuple[float, ...]  # per station: the PL with an exact map (the reason)
    rounds: int
    survey: SurveyPlan
    samples: int
    seconds: float
    baseline: dict[str, Any] = field(default_factory=dict)  # the world's layout, predicted

    @property
    def n_ok(self) -> int:
        return sum(g.ok for g in self.stations)

    def promised(self) -> list[str]:
        return [g.station for g in self.stations if g.ok]

    def as_dict(self) -> dict[str, object]:
        rows = []
        for g, e in zip(self.stations, self.exact_map_pl_m, strict=True):
            d = g.as_dict()
            d["exact_map_protection_level_m"] = e if math.isfinite(e) else None
            rows.append(d)
        return {"what": "predicted protection level (twin/core/raim.py via "
                "twin/core/predicted_fix.py) <= print tolerance (DIN 18202) at each "
                "station's arrival phase", "samples": self.samples, "rounds": self.rounds,
                "n_stations": len(self.stations), "n_promised": self.n_ok,
                "promised": self.promised(), "met": self.n_ok == len(self.stations),
                "stations": rows, "seconds": self.seconds, "world_layout": self.baseline}


def arrival_rows(vis: Visibility, station_ids: list[str]) -> list[int]:
    """Pose rows of each station at its arrival phase (the units before it standing)."""
    idx = {s: i for i, s in enumerate(station_ids)}
    return [i for i, p in enumerate(vis.poses)
            if p.station is not None and p.phase == idx[p.station]]


def _gates(model: GateModel, spec: PlanSpec, cands: CandidateSet, sel: np.ndarray,
           vis: Visibility, rows: list[int], survey: SurveyPlan | None) -> list[StationGate]:
    ids = [cands.candidates[int(i)].id for i in sel]
    poses = [(str(vis.poses[r].station), vis.poses[r].phase, vis.poses[r].T_world_base)
             for r in rows]
    return model.evaluate(ids, cands.xy[sel], survey, poses, vis.visible[rows][:, :, sel])


def baseline_gate(spec: PlanSpec, model: GateModel, vis: Visibility, rows: list[int],
                  repeats: int) -> dict[str, Any]:
    """The same prediction for the base world's own layout (with its survey, and with the
    planned repeats): what the plan is compared with."""
    from twin.plan.visibility import compute_visibility

    w = spec.world
    ids = [r.id for r in w.reflectors]
    xy = np.array([r.xy for r in w.reflectors], float)
    poses = [vis.poses[r] for r in rows]
    bv = compute_visibility(w, xy, poses, spec.requirements.arm_postures)
    P = [(str(p.station), p.phase, p.T_world_base) for p in poses]
    out: dict[str, Any] = {"n_reflectors": len(ids), "n_ok_by_repeats": {}, "stations": {}}
    for r in sorted({1, repeats}):
        got = model.evaluate(ids, xy, SurveyPlan(w.survey.pairs, r), P, bv.visible)
        out["n_ok_by_repeats"][r] = sum(g.ok for g in got)
        out["stations"][r] = [g.as_dict() for g in got]
    return out


def fmt_fail(g: StationGate) -> str:
    pl = "inf" if not math.isfinite(g.protection_level_m) else f"{g.protection_level_m * 1e3:.1f}"
    return f"{g.station} ({pl} > {g.tolerance_m * 1e3:.0f} mm, {g.n_visible} in view)"


def optimize_gated(spec: PlanSpec, cands: CandidateSet, vis: Visibility,
                   build: Callable[[np.ndarray | None], Problem], log: Log
                   ) -> tuple[Problem, PlanResult, GateOutcome | None]:
    """The optimized layout under the gate (module doc); no gate: one plain optimization."""
    opt = spec.optimizer
    req = spec.requirements
    prob = build(None)
    if not req.pl_gate:
        return prob, optimize(prob, opt.time_limit_s, opt.local_passes, opt.seed), None
    t0 = time.perf_counter()
    st_ids = [s.id for s in spec.world.stations]
    rows = arrival_rows(vis, st_ids)
    model = GateModel(spec.world, vis.scanners, vis.T_base_scanner)
    extra = np.zeros(len(vis.poses), dtype=np.intp)
    best: tuple[tuple[float, ...], Problem, PlanResult, int] | None = None
    n_rounds = 0
    for rnd in range(req.gate_rounds + 1):
        n_rounds = rnd + 1
        prob = build(extra if rnd else None)
        res = optimize(prob, opt.time_limit_s, opt.local_passes, opt.seed)
        by_r: dict[int, list[StationGate]] = {}

        def n_ok(r: int, sel: np.ndarray = res.selected,
                 by_r: dict[int, list[StationGate]] = by_r) -> int:
            by_r[r] = _gates(model, spec, cands, sel, vis, rows, SurveyPlan(None, r))
            return sum(g.ok for g in by_r[r])
        log(f"gate round {n_rounds}: {len(res.selected)} reflectors; predicted protection "
            f"levels with the survey repeated 1..{MAX_REPEATS} times:")
        need, seen = needed_repeats(n_ok, len(rows), log)
        r_use = need if need is not None else min(r for r, n in seen.items()
                                                  if n == max(seen.values()))
        key = (float(res.score.violations == 0), float(max(seen.values())), -float(r_use),
               -res.score.cost)
        if best is None or key > best[0]:
            best = (key, prob, res, r_use)
        if need is not None:
            break
        bad = [r for r, g in zip(rows, by_r[MAX_REPEATS], strict=True) if not g.ok]
        log(f"gate: even with the survey repeated {MAX_REPEATS} times: "
            + ", ".join(fmt_fail(g) for g in by_r[MAX_REPEATS] if not g.ok))
        more = [r for r in bad if prob.k_req[r] < prob.A[r].sum()]
        if not more:
            log("gate: every failing station already demands all the candidates it sees")
            break
        extra[more] += 1
    assert best is not None
    _, prob, res, r_use = best
    ids = [cands.candidates[int(i)].id for i in res.selected]
    xy = cands.xy[res.selected]
    survey = SurveyPlan(SurveyPlan().resolve(ids, xy, spec.world), r_use)
    gates = _gates(model, spec, cands, res.selected, vis, rows, survey)
    exact = [g.protection_level_m for g in _gates(model, spec, cands, res.selected, vis, rows,
                                                  None)]
    base = baseline_gate(spec, model, vis, rows, r_use)
    out = GateOutcome(tuple(gates), tuple(exact), n_rounds, survey, spec.world.scanner.samples,
                      time.perf_counter() - t0, base)
    log(f"gate, the world's own layout ({len(spec.world.reflectors)} reflectors): "
        + "; ".join(f"survey x{r}: {n} of {len(gates)} stations predicted to print"
                    for r, n in base["n_ok_by_repeats"].items()))
    sig, _ = survey.sigmas(spec.world)
    log(f"gate: layout of {len(res.selected)} reflectors, survey of {len(survey.pairs or ())} "
        f"pairs each measured {r_use} time(s) (sigma {sig * 1e3:.2f} mm per distance): "
        f"{out.n_ok} of {len(gates)} stations predicted to print")
    for g, e in zip(gates, exact, strict=True):
        if not g.ok:
            why = ("the survey (the map's error) limits it" if e <= g.tolerance_m else
                   "geometry and scanner limit it (too few or badly placed reflectors in view)")
            log(f"gate: {fmt_fail(g)} not met; with an exact map {e * 1e3:.1f} mm: {why}")
    return prob, res, out
