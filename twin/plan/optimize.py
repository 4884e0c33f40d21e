"""Choose reflectors: an integer program for coverage, then repair and local moves.

1. **Integer program** (``scipy.optimize.milp``, HiGHS): a binary x_c per candidate, minimise
   sum cost_c x_c subject to ``sum_c A[p, c] x_c >= k_p`` for every pose and phase p (A:
   visible to either scanner; k_p = k, or k + 1 with one-out tolerance: with any one removed
   k remain), ``x_i + x_j <= 1`` for candidates closer than the minimum spacing, x = 1 for the
   fixed reflectors. HiGHS's dual bound is a lower bound on ANY layout meeting the
   requirements, since the nonlinear requirements only remove layouts. The nonlinear parts
   enter as lazy cuts (:func:`lazy_cuts`: each removes only layouts that break the same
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

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix
from scipy.spatial import cKDTree

from twin.core.matching import MatchingConfig
from twin.plan.geometry import batch_crlb_sigma, batch_gdop, triangle_conflicts
from twin.plan.mapcov import SurveyModel, map_covariance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: Beyond this many spacing pairs they stay out of the IP and enter as lazy cuts when broken
#: (assumption: measured, 5000 candidates 1 m apart gave ~4e5 pairs and HiGHS found no
#: solution in 60 s under load; the bound stays valid without them).
MAX_SPACING_PAIRS = 100_000
ADD_POOL = 150  # candidates tried per repair step (seeded sample; assumption: time budget)
MOVE_RADIUS_M = 2.0  # local moves go to candidates within this distance (assumption)
MOVE_POOL = 12  # nearby candidates tried per reflector and pass


@dataclass(frozen=True)
class Problem:
    xy: FloatArray  # (C, 2)
    cost: FloatArray  # (C,)
    fixed: IntArray
    vis: NDArray[np.bool_]  # (P, S, C)
    T_world_base: FloatArray  # (P, 3)
    T_base_scanner: FloatArray  # (S, 3)
    k: int
    one_out: bool
    max_gdop: float | None
    max_sigma_m: float | None
    sigma_range_m: float
    sigma_bearing_rad: float
    min_spacing_m: float
    matching: MatchingConfig | None
    survey: SurveyModel | None = None  # fold the predicted map covariance into the CRLB
    k_req: IntArray = field(init=False)

    def __post_init__(self) -> None:
        need = self.k + (1 if self.one_out else 0)
        object.__setattr__(self, "k_req", np.minimum(need, self.A.sum(axis=1)).astype(np.intp))

    @property
    def A(self) -> NDArray[np.bool_]:
        return np.asarray(self.vis.any(axis=1))

    @property
    def unsatisfiable(self) -> IntArray:
        """Poses where fewer candidates are visible than required at all."""
        need = self.k + (1 if self.one_out else 0)
        return np.flatnonzero(self.A.sum(axis=1) < need)


@dataclass(frozen=True)
class Score:
    deficit: int  # missing visible reflectors, summed over poses
    geometry: int  # poses above the GDOP / CRLB bound
    one_out: int  # poses where removing one visible reflector breaks the bound
    conflicts: int  # confusable triangle pairs
    spacing: int  # pairs closer than the minimum spacing
    cost: float
    worst_gdop: float
    worst_sigma_m: float
    min_visible: int

    @property
    def violations(self) -> int:
        return self.deficit + self.geometry + self.one_out + self.conflicts + self.spacing

    def key(self) -> tuple[float, float, float]:
        return (float(self.violations), round(self.cost, 9), self.worst_gdop)


def _bounds_ok(prob: Problem, g: FloatArray, s: FloatArray) -> NDArray[np.bool_]:
    ok = np.ones(len(g), dtype=bool)
    if prob.max_gdop is not None:
        ok &= g <= prob.max_gdop
    if prob.max_sigma_m is not None:
        ok &= s <= prob.max_sigma_m
    return ok


def _geometry(prob: Problem, S: IntArray, vis: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
    xy = prob.xy[S]
    g = batch_gdop(prob.T_world_base, prob.T_base_scanner, xy, vis)
    if prob.max_sigma_m is None:
        return g, np.zeros(len(g))
    cov = None
    if prob.survey is not None and set(prob.survey.gauge) <= set(S.tolist()) and len(S) >= 3:
        cov = map_covariance(prob.xy, np.sort(S), prob.survey)[np.argsort(np.argsort(S))]
    s = batch_crlb_sigma(prob.T_world_base, prob.T_base_scanner, xy, vis, prob.sigma_range_m,
                         prob.sigma_bearing_rad, cov)
    return g, s


def geometry_failures(prob: Problem, S: IntArray, vis: NDArray[np.bool_] | None = None
                      ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], FloatArray, FloatArray]:
    """Per pose: bound broken, bound broken with one visible reflector removed (one-out), and
    the GDOP and CRLB sigma of the layout ``S``."""
    vis = prob.vis[:, :, S] if vis is None else vis
    g, s = _geometry(prob, S, vis)
    ok = _bounds_ok(prob, g, s)
    bad_one = np.zeros(len(g), dtype=bool)
    if prob.one_out and (prob.max_gdop is not None or prob.max_sigma_m is not None):
        for j in range(len(S)):
            v = vis.copy()
            v[:, :, j] = False
            gj, sj = _geometry(prob, S, v)
            bad_one |= ~_bounds_ok(prob, gj, sj) & vis[:, :, j].any(axis=1)
    return ~ok, bad_one & ok, g, s


def score(prob: Problem, S: IntArray) -> Score:
    S = np.asarray(S, dtype=np.intp)
    vis = prob.vis[:, :, S]
    cnt = vis.any(axis=1).sum(axis=1)
    deficit = int(np.maximum(prob.k_req - cnt, 0).sum())
    bad, bad_one, g, s = geometry_failures(prob, S, vis)
    geometry = int((bad & (cnt >= prob.k_req)).sum())  # a count deficit is counted once
    conflicts = (len(set(triangle_conflicts(prob.xy[S], prob.matching)))
                 if prob.matching is not None else 0)
    spacing = 0
    if prob.min_spacing_m > 0 and len(S) > 1:
        spacing = len(cKDTree(prob.xy[S]).query_pairs(prob.min_spacing_m - 1e-9))
    finite_s = s[np.isfinite(s)]
    return Score(deficit, geometry, int(bad_one.sum()), conflicts, spacing,
                 float(prob.cost[S].sum()), float(g.max()) if len(g) else math.inf,
                 float(s.max()) if len(finite_s) == len(s) and len(s) else math.inf,
                 int(cnt.min()) if len(cnt) else 0)


Cut = tuple[IntArray, IntArray, float]  # sum x[plus] - sum x[minus] <= rhs


def lazy_cuts(prob: Problem, S: IntArray, max_cuts: int = 60) -> list[Cut]:
    """Valid inequalities that cut the layout ``S`` off for what it breaks (each removes only
    layouts that break the same requirement, so the IP bound stays a bound):

    * a confusable triangle group G (matching margin): ``sum_G x <= |G| - 1``;
    * a pose p whose visible set V = S n A_p breaks the geometry bound (or its one-out form):
      any layout with all of V and nothing else visible at p has the same visible set there,
      so ``sum_V x - sum_{A_p \\ V} x <= |V| - 1`` (not with the map in the CRLB, where
      every reflector's survey moves every pose's bound: the repair handles that);
    * two reflectors closer than the minimum spacing (when the pairs were left out).
    """
    S = np.asarray(S, dtype=np.intp)
    none = np.zeros(0, dtype=np.intp)
    cuts: list[Cut] = []
    if prob.matching is not None:
        for grp in sorted(set(triangle_conflicts(prob.xy[S], prob.matching))):
            idx = S[list(grp)]
            cuts.append((idx, none, float(len(idx) - 1)))
    bad, bad_one, _, _ = geometry_failures(prob, S)
    if prob.survey is not None and prob.max_sigma_m is not None:
        bad[:] = bad_one[:] = False  # the map couples every pose to all of S: no local cut
    seen: set[tuple[int, ...]] = set()
    for p in np.flatnonzero(bad | bad_one):
        V = S[prob.A[p, S]]
        if tuple(V) in seen or len(cuts) >= max_cuts:
            continue
        seen.add(tuple(V))
        cuts.append((V, np.setdiff1d(np.flatnonzero(prob.A[p]), V), float(len(V) - 1)))
    if prob.min_spacing_m > 0 and len(S) > 1:
        for a, b in cKDTree(prob.xy[S]).query_pairs(prob.min_spacing_m - 1e-9):
            cuts.append((S[[a, b]], none, 1.0))
    return cuts[:max_cuts] if len(cuts) > max_cuts else cuts


@dataclass(frozen=True)
class IPResult:
    selected: IntArray
    objective: float
    lower_bound: float
    status: str
    seconds: float
    n_spacing_pairs: int
    spacing_in_ip: bool
    optimal: bool = False  # HiGHS proved this IP's optimum


def spacing_pairs(prob: Problem) -> NDArray[np.intp]:
    if prob.min_spacing_m <= 0:
        return np.zeros((0, 2), dtype=np.intp)
    return cKDTree(prob.xy).query_pairs(prob.min_spacing_m - 1e-9,
                                        output_type="ndarray").astype(np.intp)


def _cut_matrix(cuts: list[Cut], C: int) -> LinearConstraint:
    rows, cols, vals = [], [], []
    for r, (plus, minus, _) in enumerate(cuts):
        rows += [r] * (len(plus) + len(minus))
        cols += [*plus.tolist(), *minus.tolist()]
        vals += [1.0] * len(plus) + [-1.0] * len(minus)
    M = coo_matrix((vals, (rows, cols)), shape=(len(cuts), C)).tocsr()
    return LinearConstraint(M, lb=-np.inf, ub=np.array([c[2] for c in cuts]))


def solve_ip(prob: Problem, time_limit_s: float, cuts: list[Cut] | None = None) -> IPResult:
    """The coverage integer program (module docstring, step 1), with optional cuts."""
    t0 = time.perf_counter()
    C = len(prob.xy)
    A = csr_matrix(prob.A.astype(float))
    cons = [LinearConstraint(A, lb=prob.k_req.astype(float), ub=np.inf)]
    pairs = spacing_pairs(prob)
    use_pairs = 0 < len(pairs) <= MAX_SPACING_PAIRS
    if use_pairs:
        rows = np.repeat(np.arange(len(pairs)), 2)
        M = coo_matrix((np.ones(2 * len(pairs)), (rows, pairs.ravel())), shape=(len(pairs), C))
        cons.append(LinearConstraint(M.tocsr(), lb=-np.inf, ub=1.0))
    if cuts:
        cons.append(_cut_matrix(cuts, C))
    lb = np.zeros(C)
    lb[prob.fixed] = 1.0
    res = milp(prob.cost, constraints=cons, integrality=np.ones(C), bounds=Bounds(lb, 1.0),
               options={"time_limit": float(time_limit_s), "disp": False})
    dual = getattr(res, "mip_dual_bound", None)
    if res.x is None:
        if cuts is not None:
            raise RuntimeError(f"coverage integer program: {res.message}")
        # no incumbent in time: the dual bound (or the trivial one) and no solution
        trivial = float(prob.k_req.max()) if len(prob.k_req) else 0.0
        b = max(float(dual), trivial) if dual is not None and np.isfinite(dual) else trivial
        if np.allclose(prob.cost, 1.0):
            b = math.ceil(b - 1e-6)
        return IPResult(np.zeros(0, dtype=np.intp), math.inf, b, str(res.message),
                        time.perf_counter() - t0, len(pairs), use_pairs, False)
    sel = np.flatnonzero(res.x > 0.5).astype(np.intp)
    bound = float(dual if dual is not None and np.isfinite(dual) else res.fun)
    if np.allclose(prob.cost, np.round(prob.cost)):
        bound = math.ceil(bound - 1e-6)  # integer costs: the optimum is an integer
    return IPResult(sel, float(res.fun), bound, str(res.message), time.perf_counter() - t0,
                    len(pairs), use_pairs, bool(res.status == 0))


def solve_ip_lazy(prob: Problem, time_limit_s: float, max_rounds: int = 30
                  ) -> tuple[IPResult, int, int, bool]:
    """Solve, cut off what the solution breaks (:func:`lazy_cuts`), solve again, until the
    solution meets every requirement, the rounds or the time run out. Returns the last IP
    (its bound is valid for the whole problem), rounds, cuts, and whether its solution is
    feasible (then, with an optimal status, it is proven optimal)."""
    t0 = time.perf_counter()
    cuts: list[Cut] = []
    ip = solve_ip(prob, time_limit_s)
    rounds = 1
    if len(ip.selected) == 0 and not math.isfinite(ip.objective):
        return ip, rounds, 0, False  # no incumbent: the caller starts from the greedy cover
    while rounds < max_rounds:
        new = lazy_cuts(prob, ip.selected)
        if not new:
            return ip, rounds, len(cuts), True
        left = time_limit_s - (time.perf_counter() - t0)
        if left <= 0.5:
            break
        cuts += new
        try:
            nxt = solve_ip(prob, left, cuts)
        except RuntimeError:  # no solution within the time left: keep the last round's
            break
        ip = IPResult(nxt.selected, nxt.objective, max(nxt.lower_bound, ip.lower_bound),
                      nxt.status, time.perf_counter() - t0, nxt.n_spacing_pairs,
                      nxt.spacing_in_ip, nxt.optimal)
        rounds += 1
    return ip, rounds, len(cuts), not lazy_cuts(prob, ip.selected, 1)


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


def repair(prob: Problem, S: IntArray, rng: np.random.Generator, max_steps: int = 60
           ) -> IntArray:
    """Add / move until every requirement holds or no step helps (module docstring, step 2)."""
    S = np.asarray(S, dtype=np.intp)
    cur = score(prob, S)
    fixed = set(prob.fixed.tolist())
    tree = cKDTree(prob.xy)
    for _ in range(max_steps):
        if cur.violations == 0:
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
            g, s = _geometry(prob, S, vis)
            weak = ((vis.any(axis=1).sum(axis=1) < prob.k_req) | ~_bounds_ok(prob, g, s)
                    | (prob.one_out and cur.one_out > 0))
            pool = np.flatnonzero(prob.A[weak].any(axis=0)) if weak.any() else np.arange(
                len(prob.xy))
            pool = np.array([c for c in pool if c not in S and _spaced(prob, S, int(c))],
                            dtype=np.intp)
            trials += [_with(S, int(c)) for c in rng.permutation(pool)[:ADD_POOL]]
        if not trials:
            break
        best = min(trials, key=lambda T: score(prob, T).key())
        sb = score(prob, best)
        if sb.violations >= cur.violations and sb.key() >= cur.key():
            break
        S, cur = best, sb
    return S


def improve(prob: Problem, S: IntArray, rng: np.random.Generator, passes: int) -> IntArray:
    """Drop and move (module docstring, step 3); never makes a feasible layout infeasible."""
    S = np.asarray(S, dtype=np.intp)
    cur = score(prob, S)
    fixed = set(prob.fixed.tolist())
    tree = cKDTree(prob.xy)
    for _ in range(passes):
        changed = False
        for j in sorted(set(S.tolist()) - fixed, key=lambda j: -prob.cost[j]):
            T = S[S != j]
            st = score(prob, T)
            if st.violations <= cur.violations and st.key() < cur.key():
                S, cur, changed = T, st, True
        for j in rng.permutation(sorted(set(S.tolist()) - fixed)):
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


def optimize(prob: Problem, time_limit_s: float, passes: int, seed: int) -> PlanResult:
    t0 = time.perf_counter()
    ip, rounds, n_cuts, ip_feasible = solve_ip_lazy(prob, time_limit_s)
    rng = np.random.default_rng(seed)
    gc = greedy_cover(prob)
    start = ip.selected if len(ip.selected) else gc  # no IP incumbent within the time limit
    S = improve(prob, repair(prob, start, rng), rng, passes)
    G = improve(prob, repair(prob, gc, np.random.default_rng(seed)), np.random.default_rng(seed),
                passes)
    s_ip, s_g = score(prob, S), score(prob, G)
    best, s_best, origin = (S, s_ip, "ip") if s_ip.key() <= s_g.key() else (G, s_g, "greedy")
    return PlanResult(best, s_best, ip, score(prob, ip.selected), gc, G, s_g,
                      time.perf_counter() - t0, origin, S, s_ip, rounds, n_cuts, ip_feasible)
