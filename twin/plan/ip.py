"""The coverage integer program (HiGHS through ``scipy.optimize.milp``) with lazy cuts.

See :mod:`twin.plan.optimize` (step 1) for the model; the cuts are :func:`lazy_cuts`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix
from scipy.spatial import cKDTree

from twin.plan.geometry import triangle_conflicts
from twin.plan.problem import IntArray, Problem, geometry_failures

#: Beyond this many spacing pairs they stay out of the IP and enter as lazy cuts when broken
#: (assumption: measured, 5000 candidates 1 m apart gave ~4e5 pairs and HiGHS found no
#: solution in 60 s under load; the bound stays valid without them).
MAX_SPACING_PAIRS = 100_000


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
