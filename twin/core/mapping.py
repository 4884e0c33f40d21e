"""Reflector map from a survey (paper Sec. 3.1): initial map and graph optimization.

1. :func:`initial_map` - Eqs. 2-3: every reflector from its distances to the gauge l1, l2
   (circle intersection, side of the directed line l1->l2 from a hint). Reflectors without
   both gauge distances are placed incrementally from any two placed reflectors (mirror
   ambiguity resolved by further distances), which generalizes the paper to large sites.
2. :func:`optimize_map` - Eqs. 4-13: every distance is an edge of the graph of Fig. 7, the
   gauge is fixed, solved by Levenberg-Marquardt (:func:`levenberg_marquardt`, Eq. 12).

Residuals (Eqs. 5, 9). The paper squares distances and its Eq. 5 has typos
(``y_l3 - x_l1`` for ``y_l3 - y_l1``). We implement the geometric meaning with *distance*
residuals whitened by the stated sigma, ``e_k = (|p_a - p_b| - d_ab) / sigma_ab``: with
Gaussian distance noise their least-squares minimum is the maximum-likelihood map and
``(J^T J)^-1`` of the whitened Jacobian is its covariance. Squared-distance residuals weight
long edges by ``d^2`` (their noise grows with d) and would need re-weighting to be ML.

Solver (measured in ``scripts/bench_map.py``). Small maps (<= 100 unknowns, the paper's 9
reflectors): :func:`levenberg_marquardt` (Eq. 12) on the dense analytic Jacobian, each step one
LAPACK Cholesky solve (MINPACK's ``least_squares(method="lm")``, used before, reaches the same
optimum but its overhead made 10 reflectors 2x slower than GTSAM); robust losses ("huber",
"soft_l1") there use ``least_squares(method="trf")`` with exact steps. Large maps:
``least_squares(method="trf", tr_solver="lsmr")`` with the sparse Jacobian measured far too
slow (1000 reflectors: 0.3 s per iteration and it does not reach its tolerances in 20), so
:func:`sparse_lm` implements Eq. 12 directly: sparse ``J^T J``, each damped step by
conjugate gradients preconditioned by a sparse direct factorization (SuperLU with a
minimum-degree fill-reducing ordering) that is refreshed only when PCG slows down; 3-4
iterations at 1000-5000 reflectors. Block-Jacobi PCG, used before, needed ~260 CG iterations
per step at 5000 reflectors (the condition number grows with the site's size). CHOLMOD
(cvxopt's bundled copy) factors 3x faster but is not plain numpy/scipy; scikit-sparse builds
only against a system SuiteSparse. After a robust solve, measurements with a
normalized residual above ``blunder_threshold`` are flagged and the map re-solved without them.
Covariances ``(J^T J)^-1``: dense inverse for small problems, else only the 2x2 diagonal blocks
by a block-tridiagonal (reverse Cuthill-McKee) recursion (:mod:`twin.core.map_covariance`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import least_squares

from twin.core.distance_graph import DistanceGraph
from twin.core.initial_map import InitialMap, initial_map, unfixable
from twin.core.map_covariance import joint_covariance, marginal_covariances
from twin.core.spd_solve import DenseSpdSolver, SparseSpdSolver
from twin.core.survey import MapError, Measurement, Survey

FloatArray = NDArray[np.float64]
LAMBDA0 = 1e-9  # initial damping relative to diag(J^T J): the initial map is close
METHODS = ("lm", "trf", "sparse-lm")
LOSSES = ("linear", "huber", "soft_l1")


@dataclass(frozen=True)
class SolverConfig:
    method: str = "auto"  # "auto" (lm if dense-small and linear loss, else trf), "lm", "trf"
    loss: str = "linear"  # "linear", "huber", "soft_l1"
    f_scale: float = 2.0  # robust-loss knee, in sigmas
    blunder_threshold: float = 4.0  # |normalized residual| flagged after a robust solve
    tol: float = 1e-12  # ftol = xtol = gtol of least_squares; ftol of levenberg_marquardt
    dense_max_unknowns: int = 100  # up to this many (2 per free reflector): dense LM/TRF
    dense_cov_max_unknowns: int = 400


@dataclass(frozen=True)
class MapResult:
    """Optimized map; ``cov_xy[i]`` is reflector i's 2x2 covariance (zeros for the gauge);
    ``cov_joint`` the joint (2k, 2k) one (rows 2i, 2i+1: reflector i; zeros for the gauge) for
    maps up to ``dense_cov_max_unknowns``, else None: far reflectors' errors are strongly
    correlated (a short gauge baseline lets the whole map turn about it)."""

    ids: tuple[str, ...]
    gauge: tuple[str, str]
    initial_xy_m: FloatArray
    optimized_xy_m: FloatArray
    cov_xy: FloatArray
    measurements: tuple[Measurement, ...]
    blunders: tuple[Measurement, ...]
    rms_m: float
    iterations: int
    method: str
    loss: str
    cov_joint: FloatArray | None = None  # (2k, 2k) all of it (joint_covariance), or None

    def survey(self) -> Survey:
        """The survey the map was solved from (blunders left out), gauge at its positions."""
        return Survey.of_map(self.ids, self.measurements, self.gauge, self.optimized_xy_m)


def _robust_weights(r: FloatArray, loss: str, c: float) -> FloatArray:
    """IRLS weights rho'(r^2) of scipy's robust losses (``c`` = f_scale, in sigmas)."""
    if loss == "huber":
        return np.asarray(np.minimum(1.0, c / np.maximum(np.abs(r), 1e-300)))
    if loss == "soft_l1":
        return np.asarray(1.0 / np.sqrt(1.0 + (r / c) ** 2))
    return np.ones_like(r)


def _robust_cost(r: FloatArray, loss: str, c: float) -> float:
    if loss == "linear":
        return 0.5 * float(r @ r)
    z = (r / c) ** 2
    if loss == "huber":
        rho = np.where(z <= 1.0, z, 2.0 * np.sqrt(z) - 1.0)
    elif loss == "soft_l1":
        rho = 2.0 * (np.sqrt(1.0 + z) - 1.0)
    else:
        rho = z
    return float(0.5 * c**2 * np.sum(rho))


def sparse_lm(graph: DistanceGraph, x0: FloatArray, loss: str = "linear", f_scale: float = 2.0,
              xtol_m: float = 1e-10, ftol: float = 1e-12,
              max_iter: int = 100) -> tuple[FloatArray, int]:
    """:func:`levenberg_marquardt` on the sparse Jacobian (large maps)."""
    return levenberg_marquardt(graph, x0, loss, f_scale, xtol_m, ftol, max_iter, dense=False)


def levenberg_marquardt(graph: DistanceGraph, x0: FloatArray, loss: str = "linear",
                        f_scale: float = 2.0, xtol_m: float = 1e-10, ftol: float = 1e-12,
                        max_iter: int = 100, *, dense: bool) -> tuple[FloatArray, int]:
    """Levenberg-Marquardt of Eq. 12, ``(J^T W J + lambda diag(J^T W J)) dx = -J^T W e``
    (robust losses by IRLS weights W); damping by Nielsen's gain-ratio rule. Each step by a
    dense Cholesky solve (``dense``: small maps) or :class:`SparseSpdSolver`. Converged
    (MINPACK's tests) when a step is below ``xtol_m`` or its predicted decrease below ``ftol``
    times the cost; that last step is taken unless it raises the cost by more than ``ftol``
    (the cost's rounding level); or when the gradient vanishes. Returns (x*, iterations)."""
    x, lam, nu, it = np.array(x0, dtype=float), LAMBDA0, 2.0, 0
    r = graph.residuals(x)
    cost = _robust_cost(r, loss, f_scale)
    solver = DenseSpdSolver() if dense else SparseSpdSolver()
    for it in range(1, max_iter + 1):
        jac: Any = graph.jacobian_dense(x) if dense else graph.jacobian(x)
        if loss == "linear":  # W = I
            h, g = jac.T @ jac, jac.T @ r
        else:
            w = _robust_weights(r, loss, f_scale)
            h = jac.T @ (w[:, None] * jac) if dense else jac.T @ sp.diags(w) @ jac
            g = jac.T @ (w * r)
        if not dense:
            h = sp.csr_matrix(h)
        if np.max(np.abs(g)) < 1e-12:
            break
        dg = h.diagonal()
        while True:
            a = h + np.diag(lam * dg) if dense else (h + sp.diags(lam * dg)).tocsr()
            step = solver.solve(a, -g, lam)
            r_new = graph.residuals(x + step)
            cost_new = _robust_cost(r_new, loss, f_scale)
            predicted = -float(g @ step) - 0.5 * float(step @ (h @ step))  # model decrease
            if np.max(np.abs(step)) < xtol_m or predicted <= ftol * cost:  # converged
                if cost_new - cost <= ftol * cost:  # not worse beyond the cost's rounding
                    x = x + step
                return x, it
            rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if rho > 0:  # accept (Eq. 13), relax the damping
                x, r, cost = x + step, r_new, cost_new
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                break
            lam, nu = lam * nu, nu * 2.0
            if lam > 1e12:
                return x, it
    return x, it


def _solve(graph: DistanceGraph, x0: FloatArray, cfg: SolverConfig,
           loss: str) -> tuple[FloatArray, int, str]:
    small = 2 * graph.n_free <= cfg.dense_max_unknowns
    method = cfg.method
    if method == "auto":
        method = ("lm" if loss == "linear" else "trf") if small else "sparse-lm"
    if method in ("lm", "sparse-lm"):
        x, it = levenberg_marquardt(graph, x0, loss, cfg.f_scale, ftol=cfg.tol,
                                    dense=method == "lm")
        return x, it, method
    tol = {"ftol": cfg.tol, "xtol": cfg.tol, "gtol": cfg.tol}
    if small:  # dense Jacobian: exact trust-region steps
        sol = least_squares(graph.residuals, x0, jac=graph.jacobian_dense, method=method,
                            loss=loss, f_scale=cfg.f_scale, **tol)
    else:  # sparse Jacobian, LSMR trust-region subproblems (slow here: see bench_map.py)
        sol = least_squares(graph.residuals, x0, jac=graph.jacobian, method="trf", loss=loss,
                            f_scale=cfg.f_scale, x_scale="jac", tr_solver="lsmr", **tol)
    return sol.x, int(sol.njev or sol.nfev), method


def optimize_map(survey: Survey, initial: InitialMap, config: SolverConfig | None = None, *,
                 source: str = "survey") -> MapResult:
    """Graph optimization of Eqs. 4-13 from the initial map; gauge fixed."""
    cfg = config or SolverConfig()
    if cfg.loss not in LOSSES or cfg.method not in ("auto", *METHODS):
        raise MapError(source, "solver", f"method auto|{'|'.join(METHODS)} and loss "
                       f"{'|'.join(LOSSES)}, got {cfg.method}/{cfg.loss}")
    graph = DistanceGraph(survey)
    if cfg.method == "lm" and (cfg.loss != "linear" or 2 * graph.n_free > cfg.dense_max_unknowns):
        raise MapError(source, "solver", "method lm: loss linear, <= dense_max_unknowns unknowns")
    x, iterations, method = _solve(graph, graph.pack(initial.xy_m), cfg, cfg.loss)
    blunders: tuple[Measurement, ...] = ()
    if cfg.loss != "linear":
        flagged = np.abs(graph.residuals(x)) > cfg.blunder_threshold
        blunders = tuple(m for m, f in zip(graph.measurements, flagged, strict=True) if f)
        keep = [m for m, f in zip(graph.measurements, flagged, strict=True) if not f]
        if blunders and not unfixable(survey, keep):  # re-solve (ML) without the blunders
            graph = DistanceGraph(survey, keep)
            redo = "sparse-lm" if method == "sparse-lm" else "trf"
            x, more, _ = _solve(graph, x, replace(cfg, method=redo), "linear")
            iterations += more
    cov = np.zeros((len(survey.ids), 2, 2))
    small = 2 * graph.n_free <= cfg.dense_max_unknowns  # dense J: no sparse overhead
    jac = graph.jacobian_dense(x) if small else graph.jacobian(x)
    cov[graph.var >= 0] = marginal_covariances(jac, cfg.dense_cov_max_unknowns)
    joint = joint_covariance(jac, graph.var >= 0, cfg.dense_cov_max_unknowns)
    r_m = graph.residuals(x) * graph.s
    return MapResult(ids=survey.ids, gauge=survey.gauge, initial_xy_m=initial.xy_m.copy(),
                     optimized_xy_m=graph.unpack(x), cov_xy=cov, measurements=survey.measurements,
                     blunders=blunders, rms_m=float(np.sqrt(np.mean(r_m**2))) if len(r_m) else 0.0,
                     iterations=iterations, method=method, loss=cfg.loss, cov_joint=joint)


def survey_joint_covariance(survey: Survey, xy_m: FloatArray,
                            dense_max_unknowns: int = 400) -> FloatArray | None:
    """:func:`joint_covariance` of a solved map from its survey (e.g. a map file's own
    measurements, blunders left out) at the optimized positions ``xy_m``."""
    graph = DistanceGraph(survey)
    if 2 * graph.n_free > dense_max_unknowns:
        return None
    try:
        return joint_covariance(graph.jacobian_dense(graph.pack(xy_m)), graph.var >= 0,
                                dense_max_unknowns)
    except np.linalg.LinAlgError:  # the survey does not fix the map: the marginals only
        return None


def build_map(survey: Survey, sides: Mapping[str, int] | None = None,
              config: SolverConfig | None = None, *, source: str = "survey") -> MapResult:
    """Initial map (Eqs. 2-3) followed by the graph optimization (Eqs. 4-13)."""
    return optimize_map(survey, initial_map(survey, sides, source=source), config, source=source)
