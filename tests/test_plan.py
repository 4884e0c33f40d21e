"""Layout planner: geometry, keep-out, ray-cast visibility against real scans, optimizer bound,
matching margin against the real matcher, station order model, the pipeline's contract.

Small candidate sets only (the full paper plan runs in scripts/bench_plan.py and the CLI)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from twin.core.crlb import crlb, gdop
from twin.core.geometry import inverse, transform_points
from twin.core.matching import MatchingConfig, TriangleIndex, match_global
from twin.plan.candidates import build_candidates
from twin.plan.geometry import batch_crlb_sigma, batch_gdop, matching_margin, triangle_conflicts
from twin.plan.ip import solve_ip
from twin.plan.optimize import greedy_cover
from twin.plan.problem import Problem, score
from twin.plan.spec import load_plan_spec
from twin.plan.visibility import compute_visibility, eval_poses
from twin.world import load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "worlds" / "paper_workshop.yaml"
T_BS = np.array([[1.05, 0.55, 0.785], [-1.05, -0.55, -2.356]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batch_geometry_matches_core_crlb(seed: int) -> None:
    rng = np.random.default_rng(seed)
    T = np.c_[rng.uniform(0, 5, (6, 2)), rng.uniform(-3, 3, 6)]
    xy = rng.uniform(-5, 12, (7, 2))
    vis = rng.random((6, 2, 7)) < 0.6
    M = rng.normal(size=(7, 2, 2)) * 0.01
    cov = M @ M.transpose(0, 2, 1)  # a map covariance per reflector
    g = batch_gdop(T, T_BS, xy, vis)
    s = batch_crlb_sigma(T, T_BS, xy, vis, 0.005, 0.001)
    sm = batch_crlb_sigma(T, T_BS, xy, vis, 0.005, 0.001, cov)
    for p in range(6):
        rows = [(T_BS[k], i) for k in range(2) for i in range(7) if vis[p, k, i]]
        idx = [r[1] for r in rows]
        Tb, L = np.array([r[0] for r in rows]), xy[idx]
        C = crlb(T[p], Tb, L, 0.005, 0.001)
        Cm = crlb(T[p], Tb, L, 0.005, 0.001, cov[idx])
        # same maths, different summation order: float64 round-off only
        np.testing.assert_allclose(g[p], gdop(T[p], Tb, L), rtol=1e-9)
        np.testing.assert_allclose(s[p], math.sqrt(C[0, 0] + C[1, 1]), rtol=1e-9)
        np.testing.assert_allclose(sm[p], math.sqrt(Cm[0, 0] + Cm[1, 1]), rtol=1e-9)


def test_congruent_triangles_conflict_and_the_real_matcher_agrees() -> None:
    """A triangle and a rotated copy 10 m away: flagged, and match_global is ambiguous on one;
    move one vertex of the copy by 1 m: no conflict, margin > 1, and the matcher finds the true
    pose. (A translated copy would also make parallelogram halves congruent.)"""
    cfg = MatchingConfig()
    tri = np.array([[0.0, 0.0], [4.0, 0.3], [1.5, 3.0]])
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    for shift, expect_conflict in ((0.0, True), (1.0, False)):
        xy = np.vstack([tri, tri @ rot.T + [12.0, 2.0]])
        xy[5] += [shift, 0.4 * shift]
        conflicts = triangle_conflicts(xy, cfg)
        assert bool(conflicts) == expect_conflict
        assert (matching_margin(xy, cfg) > 1.0) == (not expect_conflict)
        T = np.array([1.0, 1.0, 0.3])
        res = match_global(transform_points(inverse(T), xy[:3]), TriangleIndex(xy, cfg))
        assert (res.status == "ambiguous") == expect_conflict
        if not expect_conflict:
            np.testing.assert_allclose(res.T_map_base, T, atol=1e-6)  # noise-free centres


def _tiny_problem(seed: int, n_c: int = 12, n_p: int = 10) -> Problem:
    rng = np.random.default_rng(seed)
    vis = rng.random((n_p, 2, n_c)) < 0.35
    T = np.c_[rng.uniform(0, 4, (n_p, 2)), np.zeros(n_p)]
    xy = rng.uniform(-6, 10, (n_c, 2))
    return Problem(xy, np.ones(n_c), np.zeros(0, np.intp), vis, T, T_BS, 3, False, None, None,
                   0.005, 0.001, 0.0, None)


@pytest.mark.parametrize("seed", [3, 4, 5, 6])
def test_ip_is_optimal_for_coverage_and_bounds_greedy(seed: int) -> None:
    prob = _tiny_problem(seed)
    A = prob.A
    best = None
    for m in range(1, 13):  # brute force: the smallest cover of every pose's k_req
        for S in itertools.combinations(range(12), m):
            if np.all(A[:, list(S)].sum(axis=1) >= prob.k_req):
                best = m
                break
        if best is not None:
            break
    ip = solve_ip(prob, 10.0)
    assert len(ip.selected) == best
    assert ip.lower_bound <= best
    assert score(prob, ip.selected).deficit == 0
    g = greedy_cover(prob)
    assert len(g) >= ip.lower_bound and score(prob, g).deficit == 0


@pytest.fixture(scope="module")
def small_spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("plan")
    p = d / "small.yaml"
    p.write_text(f"""base_world: {PAPER}
name: small
candidates:
  lines:
    - {{name: gaps, points: [[2.85, 11.57], [3.25, 11.57]], spacing_m: 0.2, in_plan: true}}
    - {{name: south, points: [[1.0, 1.49], [2.45, 1.49]], spacing_m: 0.5, in_plan: true}}
    - {{name: east, points: [[5.6, 9.15], [5.6, 9.6]], spacing_m: 0.2, in_plan: true}}
    - {{name: fence, points: [[-1.2, 3.0], [-1.2, 12.0], [7.2, 12.0], [7.2, 3.0]], spacing_m: 1.5}}
  points:
    - {{id: in_plan, xy: [5.5, 2.2]}}
    - {{id: on_wall, xy: [2.0, 2.5], in_plan: true}}
    - {{id: at_s1, xy: [3.35, 3.86], in_plan: true}}
keep_out:
  areas: [{{name: gate, polygon: [[6.5, 6.0], [8.0, 6.0], [8.0, 8.0], [6.5, 8.0]]}}]
fixed: [l1, l2]
requirements: {{k: 3, one_out: false, pl_gate: false, phases: arrival, max_gdop: 6.0,
               min_spacing_m: 1.0}}
optimizer: {{time_limit_s: 20}}
""")
    return p


def test_keep_out_reasons(small_spec: Path) -> None:
    cs = build_candidates(load_plan_spec(small_spec))
    why = {r.source: r.reason for r in cs.rejected}
    assert why["in_plan"] == "inside the plan"
    assert why["on_wall"].startswith("on wall U1")
    assert why["at_s1"].startswith("in station S1's footprint")
    assert any(r.reason == "in keep-out area gate" for r in cs.rejected)
    kept = {c.source for c in cs.candidates}
    assert {"fixed", "gaps", "south", "fence"} <= kept
    assert [c.id for c in cs.candidates[:2]] == ["l1", "l2"]


def test_visibility_never_claims_what_the_scans_do_not_see() -> None:
    """The paper's reflectors as candidates, every station at its arrival phase: each ray-cast
    'visible' must be among the reflectors the scanner emulation flags (>= MIN_HITS beams);
    the prediction is conservative (edge rays), so agreement is asked for most rows only."""
    from twin.sim.simulation import Simulation
    from twin.sweep.runner import landmarks_for
    from twin.sweep.static import evaluate_static

    w = load_world(PAPER)
    ids = np.array([r.id for r in w.reflectors])
    xy = np.array([r.xy for r in w.reflectors])
    poses = eval_poses(w, "arrival", False, 1.0)
    vis = compute_visibility(w, xy, poses)
    with Simulation(w, threads=False) as sim:
        lm, _ = landmarks_for(w, "truth", np.random.SeedSequence(0))
        rows = evaluate_static(sim, w, lm, np.random.SeedSequence(0), "arrival")
    same = 0
    for p, row in zip(poses, rows, strict=True):
        assert (p.station, p.phase) == (row.station, row.phase)
        pred = set(ids[vis.any_scanner[poses.index(p)]])
        seen = set((row.visible_ids or "").split(",")) - {""}
        assert pred <= seen, (p.station, p.phase, pred - seen)
        same += pred == seen
    assert same >= 0.7 * len(rows)  # assumption: grazing reflectors are the few exceptions


def test_order_model_equals_direct_casts() -> None:
    """Per-unit ray states ANDed == casting with all earlier units standing (world order)."""
    from twin.plan.order import OrderModel

    w = load_world(PAPER)
    model = OrderModel(w, ("home",), 3)
    ev = model.evaluate(list(range(len(w.stations))))
    xy = np.array([r.xy for r in w.reflectors])
    direct = compute_visibility(w, xy, eval_poses(w, "arrival", False, 1.0))
    counts = direct.any_scanner.sum(axis=1)
    assert ev["min_visible"] == int(counts.min())
    assert ev["worst_station"] == w.stations[int(np.argmin(counts))].id


def test_plan_layout_contract(small_spec: Path, tmp_path: Path) -> None:
    from twin.plan.pipeline import RunOptions, plan_layout

    spec = load_plan_spec(small_spec)
    rep = plan_layout(spec, tmp_path, RunOptions(verify=True), log=lambda s: None)
    on_disk = json.loads((tmp_path / "report.json").read_text())
    for key in ("n_reflectors", "lower_bound", "greedy_n_reflectors", "min_visible",
                "worst_gdop", "reflectors"):
        assert key in on_disk
    assert on_disk["n_reflectors"] == len(on_disk["reflectors"]) >= on_disk["lower_bound"]
    assert rep["feasible"] and rep["min_visible"] >= 3 and rep["worst_gdop"] <= 6.0
    planned = load_world(tmp_path / "world.yaml")  # loadable, the loader's rules hold
    assert [r.id for r in planned.reflectors][:2] == ["l1", "l2"]
    np.testing.assert_allclose([r.xy for r in planned.reflectors],
                               [r["xy"] for r in on_disk["reflectors"]], atol=1e-9)
    ver = {v["name"]: v for v in rep["verification"]["layouts"]}
    assert ver["planned"]["min_visible"] >= 3  # the scans confirm the ray casts
    assert ver["planned"]["rows_ambiguous"] == 0
    reloc = rep["verification"]["relocalization"]
    assert reloc["n_ambiguous"] == 0 and reloc["n_wrong"] == 0
    for name in ("site.png", "visible.png"):
        _assert_drawn(tmp_path / "plots" / name)


def _assert_drawn(path: Path) -> None:
    """A decodable PNG with something drawn on it: an empty figure (all background) or a
    truncated file fails, which ``st_size > 0`` let pass."""
    import imageio.v3 as iio

    img = np.asarray(iio.imread(path))[..., :3].astype(int)
    assert img.shape[0] >= 300 and img.shape[1] >= 300, img.shape  # 130 dpi, >= 5 in figures
    ink = np.any(np.abs(img - img[0, 0]) > 30, axis=-1)  # differs from the corner background
    # assumption: plan, walls, footprints, markers and labels cover well over 2 % of the page
    assert ink.mean() > 0.02, (path.name, ink.mean())
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # more than axes in one colour


def test_visibility_on_the_executor_equals_in_process() -> None:
    """The same rays cast in pool workers (the sweep executor, task kind ``call``)."""
    from twin.plan.visibility import compute_visibility_parallel

    w = load_world(PAPER)
    xy = np.array([r.xy for r in w.reflectors] + [[3.05, 11.57], [-1.0, 6.0]])
    poses = [p for p in eval_poses(w, "all", False, 1.0) if p.station in ("S1", "S15")]
    poses = [p for p in poses if p.phase in (0, 7, 14)]
    here = compute_visibility(w, xy, poses)
    there = compute_visibility_parallel(w, xy, poses, ("home",), "local", 2)
    np.testing.assert_array_equal(here.visible, there.visible)
    np.testing.assert_allclose(here.T_base_scanner, there.T_base_scanner, atol=1e-12)
    assert here.n_rays == there.n_rays


def test_local_search_stops_at_its_budget() -> None:
    """A spent budget stops repair and the local moves at once and says so; an ample one
    repairs the same start to a layout with no deficit (the budget changes nothing then)."""
    from twin.plan.optimize import Budget, improve, repair

    prob = _tiny_problem(3)
    start = np.zeros(0, dtype=np.intp)  # nothing chosen: every pose short of k
    spent = Budget(0.0)
    got = improve(prob, repair(prob, start, np.random.default_rng(0), budget=spent),
                  np.random.default_rng(0), 3, spent)
    assert spent.hit and len(got) == 0
    ample = Budget(600.0)
    fixed = repair(prob, start, np.random.default_rng(0), budget=ample)
    assert not ample.hit and score(prob, fixed).deficit == 0
