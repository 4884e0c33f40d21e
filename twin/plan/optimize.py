"""Choose reflectors: an integer program for coverage, then repair and local moves.

1. **Integer program** (``scipy.optimize.milp``, HiGHS): a binary x_c per candidate, minimise
   sum cost_c x_c subject to ``sum_c A[p, c] x_c >= k_p`` for every pose and phase p (A:
   visible to either scanner; k_p = k, or k + 1 with one-out tolerance: with any one removed
   k remain), ``x_i + x_j <= 1`` for candidates closer than the minimum spacing, x = 1 for the
   fixed reflectors. HiGHS's dual bound is a lower bound on ANY layout meeting the
   requirements, since the nonlinear requirements only remove layouts. The nonlinear parts
   enter as lazy cuts (:func:`twin.plan.ip.lazy_cuts`: each removes only layouts that break the same
   requirement): solve, cut off what the solution breaks, solve again; the bound only rises,
   and a feasible optimum of the last round is proven optimal.
2. **Repair** of what the program cannot express (GDOP / CRLB bound, the same under one-out,
   the matching margin): add the candidate that most reduces the violations (a seeded sample
   of the candidates seen at violating poses), or move a reflector of a confusable triangle to
   a nearby candidate.
3. **Local moves**: drop any reflector whose removal keeps every requirement, then move
   reflectors to nearby candidates while the worst-case GDOP improves at the same cost.

A greedy multi-cover (most uncovered demand per cost first), followed by the same repair, is
the baseline printed beside the result. The result is the better of the two repaired layouts
(the repair is a heuristic: from the IP's start it can need one more reflector than from the
greedy one); the bound holds for both.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from twin.plan.geometry import triangle_conflicts
from twin.plan.ip import IPResult, solve_ip_lazy
from twin.plan.problem import IntArray, Problem, Score, bounds_ok, layout_geometry, score

ADD_POOL = 150  # candidates tried per repair step (seeded sample; assumption: time budget)
MOVE_RADIUS_M = 2.0  # local moves go to candidates within this distance (assumption)
MOVE_POOL = 12  # nearby candidates tried per reflector and pass
#: the local search's budget, in units of the IP's time limit (assumption: the search
#: finishes well within it on the paper world; a planner that runs an hour in silence is
#: one nobody waits for)
LOCAL_BUDGET_X = 5.0


def greedy_cover(prob: Problem) -> IntArray:
    """Most uncovered demand per cost first, spacing respected (the baseline)."""
    A = prob.A.astype(np.int64)
    S = list(prob.fixed)
    have = A[:, S].sum(axis=1) if S else np.zeros(len(A), dtype=np.int64)
    allowed = np.ones(len(prob.xy), dtype=bool)
    tree = cKDTree(prob.xy)
    for j in S:
        allowed[tree.query_ball_point(prob.xy[j], prob.min_spacing_m - 1e-9)] = False
        allowed[j] = False
    while True:
        deficit = (have < prob.k_req).astype(np.int64)
        if not deficit.any():
            break
        gain = (deficit @ A) / np.maximum(prob.cost, 1e-12)
        gain[~allowed] = -1
        c = int(np.argmax(gain))
        if gain[c] <= 0:
            break
        S.append(c)
        have += A[:, c]
        allowed[tree.query_ball_point(prob.xy[c], prob.min_spacing_m - 1e-9)] = False
        allowed[c] = False
    return np.array(sorted(S), dtype=np.intp)


def _spaced(prob: Problem, S: IntArray, c: int, ignore: int | None = None) -> bool:
    others = S[S != ignore] if ignore is not None else S
    if len(others) == 0 or prob.min_spacing_m <= 0:
        return True
    return bool(np.linalg.norm(prob.xy[others] - prob.xy[c], axis=1).min()
                >= prob.min_spacing_m - 1e-9)


def _with(S: IntArray, c: int) -> IntArray:
    return np.array(sorted([*S.tolist(), c]), dtype=np.intp)


def _swap(S: IntArray, out: int, c: int) -> IntArray:
    return np.array(sorted([c, *S[S != out].tolist()]), dtype=np.intp)


class Budget:
    """The local search's time budget (repair and local moves): past its deadline every loop
    stops at its next step and the result says so (a layout of 30-40 reflectors with the
    matching margin can otherwise search for hours: each score enumerates its triangles)."""

    def __init__(self, seconds: float) -> None:
        self.deadline = time.perf_counter() + seconds
        self.hit = False

    def over(self) -> bool:
        if time.perf_counter() > self.deadline:
            self.hit = True
        return self.hit


def repair(prob: Problem, S: IntArray, rng: np.random.Generator, max_steps: int = 60,
           budget: Budget | None = None) -> IntArray:
    """Add / move until every requirement holds or no step helps (module docstring, step 2)."""
    budget = budget or Budget(float("inf"))
    S = np.asarray(S, dtype=np.intp)
    cur = score(prob, S)
    fixed = set(prob.fixed.tolist())
    tree = cKDTree(prob.xy)
    for _ in range(max_steps):
        if cur.violations == 0 or budget.over():
            break
        trials: list[IntArray] = []
        if cur.conflicts and prob.matching is not None:  # move a confusable triangle's vertex
            bad = {S[i] for grp in triangle_conflicts(prob.xy[S], prob.matching) for i in grp}
            for j in sorted(bad - fixed):
                near = tree.query_ball_point(prob.xy[j], MOVE_RADIUS_M)
                for c in rng.permutation(near)[:MOVE_POOL]:
                    if c not in S and _spaced(prob, S, int(c), ignore=int(j)):
                        trials.append(_swap(S, int(j), int(c)))
        if cur.violations > cur.conflicts or not trials:  # add a candidate seen where it fails
            vis = prob.vis[:, :, S]
            g, s = layout_geometry(prob, S, vis)
            weak = ((vis.any(axis=1).sum(axis=1) < prob.k_req) | ~bounds_ok(prob, g, s)
                    | (prob.one_out and cur.one_out > 0))
            pool = np.flatnonzero(prob.A[weak].any(axis=0)) if weak.any() else np.arange(
                len(prob.xy))
            pool = np.array([c for c in pool if c not in S and _spaced(prob, S, int(c))],
                            dtype=np.intp)
            trials += [_with(S, int(c)) for c in rng.permutation(pool)[:ADD_POOL]]
        scored = []
        for T in trials:
            scored.append((score(prob, T), T))
            if budget.over():
                break
        if not scored:
            break
        sb, best = min(scored, key=lambda st: st[0].key())
        if sb.violations >= cur.violations and sb.key() >= cur.key():
            break
        S, cur = best, sb
    return S


def improve(prob: Problem, S: IntArray, rng: np.random.Generator, passes: int,
            budget: Budget | None = None) -> IntArray:
    """Drop and move (module docstring, step 3); never makes a feasible layout infeasible."""
    budget = budget or Budget(float("inf"))
    S = np.asarray(S, dtype=np.intp)
    cur = score(prob, S)
    fixed = set(prob.fixed.tolist())
    tree = cKDTree(prob.xy)
    for _ in range(passes):
        changed = False
        for j in sorted(set(S.tolist()) - fixed, key=lambda j: -prob.cost[j]):
            if budget.over():
                return S
            T = S[S != j]
            st = score(prob, T)
            if st.violations <= cur.violations and st.key() < cur.key():
                S, cur, changed = T, st, True
        for j in rng.permutation(sorted(set(S.tolist()) - fixed)):
            if budget.over():
                return S
            near = [c for c in tree.query_ball_point(prob.xy[j], MOVE_RADIUS_M) if c not in S]
            for c in rng.permutation(near)[:MOVE_POOL] if near else []:
                if not _spaced(prob, S, int(c), ignore=int(j)):
                    continue
                T = _swap(S, int(j), int(c))
                st = score(prob, T)
                if st.violations <= cur.violations and st.key() < cur.key():
                    S, cur, changed = T, st, True
                    break
        if not changed:
            break
    return S


@dataclass(frozen=True)
class PlanResult:
    selected: IntArray
    score: Score
    ip: IPResult
    ip_score: Score
    greedy_cover: IntArray
    greedy: IntArray
    greedy_score: Score
    seconds: float
    origin: str  # "ip" or "greedy": which start the repaired result came from
    ip_repaired: IntArray
    ip_repaired_score: Score
    ip_rounds: int = 1
    ip_cuts: int = 0
    ip_feasible: bool = False  # the last IP solution meets every requirement as it is
    local_budget_hit: bool = False  # the local search stopped at its time budget


def optimize(prob: Problem, time_limit_s: float, passes: int, seed: int) -> PlanResult:
    t0 = time.perf_counter()
    ip, rounds, n_cuts, ip_feasible = solve_ip_lazy(prob, time_limit_s)
    rng = np.random.default_rng(seed)
    gc = greedy_cover(prob)
    start = ip.selected if len(ip.selected) else gc  # no IP incumbent within the time limit
    budget = Budget(LOCAL_BUDGET_X * time_limit_s)
    S = improve(prob, repair(prob, start, rng, budget=budget), rng, passes, budget)
    G = improve(prob, repair(prob, gc, np.random.default_rng(seed), budget=budget),
                np.random.default_rng(seed), passes, budget)
    s_ip, s_g = score(prob, S), score(prob, G)
    best, s_best, origin = (S, s_ip, "ip") if s_ip.key() <= s_g.key() else (G, s_g, "greedy")
    return PlanResult(best, s_best, ip, score(prob, ip.selected), gc, G, s_g,
                      time.perf_counter() - t0, origin, S, s_ip, rounds, n_cuts, ip_feasible,
                      budget.hit)
