"""The sweep report and plan verification over seeds (issue 25 item 5): each point's mean
error is the mean of its per-seed means with a 95 % t interval over seeds, the ranking says
what it ranks by (rows without a fix first, then that mean error) and plan verification's
best hand layout follows the same ranking. Synthetic stores, no simulation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from twin.core.spread import t_interval
from twin.plan.verify import best_hand, verdicts
from twin.sweep.report import RANKING, format_table, load, summarize
from twin.sweep.runner import RunResult
from twin.sweep.store import ResultStore, columns

# layout -> per seed: (station, status, error [m]); "far" is accurate but loses a fix
LAYOUTS = {
    "coarse": [[("S1", "ok", 0.014), ("S2", "degraded", 0.016)],
               [("S1", "ok", 0.012), ("S2", "ok", 0.015)]],
    "fine": [[("S1", "ok", 0.003), ("S2", "ok", 0.005)],
             [("S1", "ok", 0.004), ("S2", "degraded", 0.006)]],
    "far": [[("S1", "ok", 0.001), ("S2", "lost", None)],
            [("S1", "ok", 0.001), ("S2", "ok", 0.002)]],
}


def _store(out: Path) -> None:
    with ResultStore.create_or_resume(out, "d" * 24, {"geometry": json.dumps({})}) as st:
        for pi, (name, seeds) in enumerate(LAYOUTS.items()):
            params = {"layout": {"name": name, "reflectors": [["r1", 0.0, float(pi)]]}}
            for seed, rows in enumerate(seeds):
                full = [{**dict.fromkeys(columns()), "station": s, "station_index": i,
                         "phase": i, "status": stat, "pos_error_m": e, "n_visible": 4}
                        for i, (s, stat, e) in enumerate(rows)]
                key = f"{pi}{seed}".ljust(24, "0")
                st.commit(RunResult(key, "ok", None, 0.0, 0.0, 0.0, tuple(full)), f"p{pi}", pi,
                          params, seed)


def test_ranking_is_explicit_and_by_fixes_then_mean_error_over_seeds(tmp_path: Path) -> None:
    _store(tmp_path)
    pts = summarize(load(tmp_path))
    assert [p.layout for p in pts] == ["fine", "coarse", "far"]  # far lost a fix
    fine = pts[0]
    per_seed = [0.004, 0.005]  # each seed's mean over its rows
    np.testing.assert_allclose(fine.seed_errors.values, per_seed, rtol=1e-12)
    np.testing.assert_allclose(fine.mean_error_m, np.mean(per_seed), rtol=1e-12)
    np.testing.assert_allclose(fine.seed_errors.ci95, t_interval(per_seed), rtol=1e-12)
    assert pts[2].no_fix == pts[2].no_fix_arrival == 1  # S2 lost at its arrival phase
    assert pts[1].not_ok == 1 and pts[1].no_fix == 0
    table = format_table(pts)
    assert table.splitlines()[0] == RANKING and "95% over seeds" in table
    lo, hi = t_interval(per_seed) or (0.0, 0.0)
    assert f"[{lo * 1e3:.1f}, {hi * 1e3:.1f}]" in table.splitlines()[3]  # fine's, in mm


def test_plan_verification_shows_the_spread_and_ranks_alike(tmp_path: Path) -> None:
    _store(tmp_path)
    vs = {v.name: v for v in verdicts(tmp_path)}
    assert vs["fine"].n_seeds == 2 and vs["fine"].mean_error_ci95_m is not None
    np.testing.assert_allclose(vs["fine"].mean_error_ci95_m, t_interval([0.004, 0.005]),
                               rtol=1e-12)
    assert vs["far"].rows_no_fix == 1
    best = best_hand(list(vs.values()))
    assert best is not None and best.name == "fine"
