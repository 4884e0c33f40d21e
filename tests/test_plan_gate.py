"""The planner's print gate (issue 29): predicted protection level, survey repeats, the
verification's verdict and the CLI's exit codes. No mission runs here: the verification's
wiring is tested on fabricated draw outcomes, the missions themselves are the CLI's job."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from twin.core.detection import DetectionConfig
from twin.core.predicted_fix import (
    detection_cov_table,
    predicted_observations,
    predicted_protection_level,
)
from twin.plan.gate import GateModel
from twin.plan.survey_plan import SurveyPlan, needed_repeats
from twin.plan.verify_missions import draw_outcome, verdict
from twin.plan.visibility import compute_visibility, eval_poses, flagged_half_width_m
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "worlds" / "paper_workshop.yaml"


@pytest.fixture(scope="module")
def paper_rows() -> tuple:
    """The paper layout at S1 and S5 at their arrival phases (S5: the gauge hidden)."""
    w = load_world(PAPER)
    poses = [p for p in eval_poses(w, "arrival", False, 1.0) if p.station in ("S1", "S5")]
    xy = np.array([r.xy for r in w.reflectors])
    vis = compute_visibility(w, xy, poses)
    return w, poses, [r.id for r in w.reflectors], xy, vis


def _gates(w, poses, ids, xy, vis, plan):  # type: ignore[no-untyped-def]
    g = GateModel(w, vis.scanners, vis.T_base_scanner)
    return g.evaluate(ids, xy, plan, [(p.station, p.phase, p.T_world_base) for p in poses],
                      vis.visible)


def test_fewer_beams_shrink_the_range_and_widen_the_noise() -> None:
    """The detector's own covariance (noise-free synthetic scans): 720 beams keep the
    reflector to a shorter range than 3600 and never report it more precisely."""
    w = load_world(PAPER)
    cfg = dataclasses.replace(DetectionConfig(), diameter_m=w.reflectors[0].diameter_m,
                              range_sigma_m=w.scanner.range_sigma_m)
    grid = np.arange(0.5, 30.0, 0.05)
    half = flagged_half_width_m(w, grid)
    fine = detection_cov_table(cfg, 3600, half, grid)
    coarse = detection_cov_table(cfg, 720, half, grid)
    r_fine, r_coarse = grid[fine.detectable(grid)].max(), grid[coarse.detectable(grid)].max()
    assert r_coarse < 0.6 * r_fine  # measured 8.4 vs 24+ m
    both = fine.detectable(grid) & coarse.detectable(grid)
    tr = lambda t: np.trace(t.at(grid[both]), axis1=1, axis2=2)  # noqa: E731
    # per range the coarse scan has fewer hits on the reflector: its covariance is not
    # smaller (1e-12: rounding of the two fits' sums)
    assert np.all(tr(coarse) >= tr(fine) - 1e-12)


def test_predicted_pl_matches_the_mission_and_more_survey_never_hurts(paper_rows) -> None:
    """S1 (all nine in view) within its 12 mm, S5 (gauge hidden) far above 16 mm: the
    full-fidelity mission's figures (README: 6-8 mm at S1-S4, 69 mm at S5); a survey
    repeated 16 times shrinks S5's protection level roughly by sqrt(16) and never raises
    one (the bisection of the repeats relies on it)."""
    w, poses, ids, xy, vis = paper_rows
    one = {g.station: g for g in _gates(w, poses, ids, xy, vis, SurveyPlan())}
    many = {g.station: g for g in _gates(w, poses, ids, xy, vis, SurveyPlan(None, 16))}
    assert one["S1"].ok and one["S1"].protection_level_m < 0.008
    assert not one["S5"].ok and 0.05 < one["S5"].protection_level_m < 0.09
    for s in ("S1", "S5"):
        assert many[s].protection_level_m <= one[s].protection_level_m + 1e-6  # 1 um: GN stop
    ratio = one["S5"].protection_level_m / many["S5"].protection_level_m
    assert 2.5 < ratio < 5.0  # map-dominated: ~sqrt(16) = 4


def test_too_few_reflectors_have_no_protection_level(paper_rows) -> None:
    w, poses, ids, xy, vis = paper_rows
    g = GateModel(w, vis.scanners, vis.T_base_scanner)
    loc = g.localizer(ids[:2], xy[:2], None)
    T = np.asarray(poses[0].T_world_base, float)
    obs = predicted_observations(loc, T, vis.scanners, vis.visible[0][:, :2], g.table, 5)
    assert math.isinf(predicted_protection_level(loc, T, obs).protection_level_m)


def test_needed_repeats_bisects_to_the_fewest() -> None:
    calls: list[int] = []

    def n_ok(r: int) -> int:
        calls.append(r)
        return 15 if r >= 8 else 4

    need, seen = needed_repeats(n_ok, 15, log=lambda s: None)
    assert need == 8 and seen[64] == 15 and len(calls) <= 4
    need, _ = needed_repeats(lambda r: 3, 15, log=lambda s: None)
    assert need is None


def _draw(tmp: Path, rows: list[tuple[str, int, float, float]]) -> Path:
    d = tmp / "optimized"
    d.mkdir(parents=True)
    lines = ["station,printed,placement_err_m,print_tolerance_m"]
    lines += [f"{s},{p},{e},{t}" for s, p, e, t in rows]
    (d / "stations.csv").write_text("\n".join(lines) + "\n")
    return tmp


def test_verdict_counts_wrong_prints_and_warns(tmp_path: Path) -> None:
    from twin.plan.options import RunOptions

    ok = draw_outcome(_draw(tmp_path / "a", [("S1", 1, 0.003, 0.012), ("S2", 0, math.nan,
                                                                         0.02)]))
    bad = draw_outcome(_draw(tmp_path / "b", [("S1", 1, 0.013, 0.012), ("S2", 1, 0.001,
                                                                          0.02)]))
    assert (ok["n_printed"], ok["n_wrong"]) == (1, 0)
    assert (bad["n_printed"], bad["n_wrong"]) == (2, 1)
    assert bad["wrong"][0]["station"] == "S1"
    lines: list[str] = []
    per = {"planned": [{"seed": 0, "status": "ok", **ok}, {"seed": 1, "status": "ok", **bad}],
           "world": [{"seed": 0, "status": "ok", **bad}, {"seed": 1, "status": "ok", **ok}]}
    v = verdict(per, None, (0, 1), RunOptions(), lines.append)
    assert v["verified"] is False
    assert any("fewer" not in w and "seed 0" in w and "world's own layout 2" in w
               for w in v["warnings"])
    assert any("seed 1" in w and "out of tolerance: S1" in w for w in v["warnings"])
    assert any(line.startswith("warning: ") for line in lines)
    good = {"planned": [{"seed": 0, "status": "ok", **ok}],
            "world": [{"seed": 0, "status": "ok", **ok}]}
    assert verdict(good, None, (0,), RunOptions(), lines.append)["verified"] is True


@pytest.mark.parametrize("strict,verified,code", [(False, False, 0), (True, False, 1),
                                                  (True, True, 0)])
def test_strict_exit_code(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, strict: bool,
                          verified: bool, code: int) -> None:
    """``--strict``: exit 1 when the verification missions do not confirm the plan."""
    import twin.plan.pipeline as pipeline
    from twin.cli import plan_layout

    seen = {}

    def fake(spec, out, opts, log=print):  # type: ignore[no-untyped-def]
        seen["opts"] = opts
        return {"feasible": True, "verification": {"verified": verified}}

    monkeypatch.setattr(pipeline, "plan_layout", fake)
    p = argparse.ArgumentParser()
    plan_layout.add_arguments(p)
    args = p.parse_args(["--spec", str(ROOT / "plans" / "paper_gaps.yaml"), "--out",
                         str(tmp_path / "o"), "--samples", "3600"]
                        + (["--strict"] if strict else []))
    assert plan_layout.run(args) == code
    o = seen["opts"]
    assert (o.verify_mode, o.verify_seeds, o.samples, o.scan_rate_hz) == ("missions", 2, 3600,
                                                                           10.0)


def test_report_states_what_it_optimized(tmp_path: Path) -> None:
    """A small spec with the gate (one round): the report says objective, constraints and
    gate, lists every station's predicted protection level, and the planned world carries
    the planned survey (its pairs, the noise of their mean)."""
    from twin.plan.pipeline import RunOptions, plan_layout
    from twin.plan.spec import load_plan_spec

    p = tmp_path / "s.yaml"
    p.write_text(f"""base_world: {PAPER}
name: small_gate
candidates:
  lines:
    - {{name: fence, points: [[-1.2, 3.0], [-1.2, 12.0], [7.2, 12.0], [7.2, 3.0]], spacing_m: 1.5}}
    - {{name: gaps, points: [[2.85, 11.57], [3.25, 11.57]], spacing_m: 0.2, in_plan: true}}
fixed: [l1, l2]
requirements: {{k: 3, one_out: false, phases: arrival, gate_rounds: 0}}
optimizer: {{time_limit_s: 10, local_passes: 1}}
""")
    rep = plan_layout(load_plan_spec(p), tmp_path / "o", RunOptions(verify=False),
                      log=lambda s: None)
    disk = json.loads((tmp_path / "o" / "report.json").read_text())
    assert "fewest reflectors" in disk["optimized"]["objective"]
    assert any("print gate" in c for c in disk["optimized"]["constraints"])
    assert disk["gate"]["n_stations"] == 15 and len(disk["gate"]["stations"]) == 15
    assert rep["feasible"] == disk["gate"]["met"]
    planned = load_world(tmp_path / "o" / "world.yaml")
    assert planned.survey.pairs is not None and len(planned.survey.pairs) == \
        disk["survey_plan"]["n_pairs"]
    r = disk["survey_plan"]["repeats"]
    np.testing.assert_allclose(planned.survey.sigma_m, 0.01 / math.sqrt(r), rtol=1e-12)
