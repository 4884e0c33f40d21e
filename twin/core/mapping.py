"""Reflector map from a survey (paper Sec. 3.1): initial map and graph optimization.

1. :func:`initial_map` - Eqs. 2-3: every reflector from its distances to the gauge l1, l2
   (circle intersection, side of the directed line l1->l2 from a hint). Reflectors without
   both gauge distances are placed incrementally from any two placed reflectors (mirror
   ambiguity resolved by further distances), which generalizes the paper to large sites.
2. :func:`optimize_map` - Eqs. 4-13: every distance is an edge of the graph of Fig. 7, the
   gauge is fixed, solved by Levenberg-Marquardt (``scipy.optimize.least_squares``).

Residuals (Eqs. 5, 9). The paper squares distances and its Eq. 5 has typos
(``y_l3 - x_l1`` for ``y_l3 - y_l1``). We implement the geometric meaning with *distance*
residuals whitened by the stated sigma, ``e_k = (|p_a - p_b| - d_ab) / sigma_ab``: with
Gaussian distance noise their least-squares minimum is the maximum-likelihood map and
``(J^T J)^-1`` of the whitened Jacobian is its covariance. Squared-distance residuals weight
long edges by ``d^2`` (their noise grows with d) and would need re-weighting to be ML.

Solver. ``method="lm"`` (MINPACK LM, Eq. 12) on a dense Jacobian for small maps (the paper's
9 reflectors); for large maps ``method="trf"`` (trust-region reflective, a damped Gauss-Newton
like LM) with the sparse analytic Jacobian and ``tr_solver="lsmr"`` - MINPACK cannot take
sparse Jacobians. Robust losses ("huber", "soft_l1") need "trf"; measurements with a
normalized residual above ``blunder_threshold`` are flagged and the map is re-solved without
them. Covariances: dense inverse for small problems, otherwise the 2x2 diagonal blocks of
``(J^T J)^-1`` from a block-tridiagonal (reverse Cuthill-McKee) recursion.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import least_squares
from scipy.sparse.csgraph import reverse_cuthill_mckee

from twin.core.survey import InitialMap, MapError, Measurement, Survey, initial_map, unfixable

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SolverConfig:
    method: str = "auto"  # "auto" (lm if dense-small and linear loss, else trf), "lm", "trf"
    loss: str = "linear"  # "linear", "huber", "soft_l1"
    f_scale: float = 2.0  # robust-loss knee, in sigmas
    blunder_threshold: float = 4.0  # |normalized residual| flagged after a robust solve
    tol: float = 1e-12  # ftol = xtol = gtol of least_squares
    dense_max_unknowns: int = 400  # up to this many (2 per free reflector): dense LM/TRF
    dense_cov_max_unknowns: int = 2000


@dataclass(frozen=True)
class MapResult:
    """Optimized map; ``cov_xy[i]`` is reflector i's 2x2 covariance (zeros for the gauge)."""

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


class DistanceGraph:
    """Whitened distance residuals (Eqs. 4-5, 9) over the free coordinates x (Eq. 7)."""

    def __init__(self, survey: Survey, measurements: Sequence[Measurement] | None = None):
        ms = survey.measurements if measurements is None else tuple(measurements)
        index = {n: i for i, n in enumerate(survey.ids)}
        self.ids = survey.ids
        self.fixed_xy = np.zeros((len(self.ids), 2))
        self.var = np.full(len(self.ids), -1, dtype=np.intp)
        for g, gxy in zip(survey.gauge, survey.gauge_xy, strict=True):
            self.fixed_xy[index[g]] = gxy
        free = [i for i, n in enumerate(self.ids) if n not in survey.gauge]
        self.var[free] = np.arange(len(free))
        self.n_free = len(free)
        ms = tuple(m for m in ms if not (m.a in survey.gauge and m.b in survey.gauge))
        self.measurements = ms
        self.ia = np.array([index[m.a] for m in ms], dtype=np.intp)
        self.ib = np.array([index[m.b] for m in ms], dtype=np.intp)
        self.d = np.array([m.distance_m for m in ms], dtype=float)
        self.s = np.array([m.sigma_m for m in ms], dtype=float)
        # CSR structure: per row [xa, ya, xb, yb] for the free ends only.
        va, vb = self.var[self.ia], self.var[self.ib]
        cols = np.stack([2 * va, 2 * va + 1, 2 * vb, 2 * vb + 1], axis=1)
        self._mask = np.stack([va >= 0, va >= 0, vb >= 0, vb >= 0], axis=1)
        self._indices = cols[self._mask].astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(self._mask.sum(axis=1))]).astype(np.int32)

    def pack(self, xy_m: FloatArray) -> FloatArray:
        return np.asarray(xy_m, dtype=float)[self.var >= 0].ravel()

    def unpack(self, x: FloatArray) -> FloatArray:
        xy = self.fixed_xy.copy()
        xy[self.var >= 0] = np.asarray(x).reshape(-1, 2)
        return xy

    def _diff(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        xy = self.unpack(x)
        diff = xy[self.ia] - xy[self.ib]
        return diff, np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-12)

    def residuals(self, x: FloatArray) -> FloatArray:
        """e_k = (|p_a - p_b| - d_k) / sigma_k (geometric form of Eq. 5)."""
        _, dist = self._diff(x)
        return np.asarray((dist - self.d) / self.s)

    def jacobian(self, x: FloatArray) -> sp.csr_matrix:
        """de_k/dp_a = (p_a - p_b) / (|p_a - p_b| sigma_k) = -de_k/dp_b (J of Eqs. 10-12)."""
        diff, dist = self._diff(x)
        g = diff / (dist * self.s)[:, None]
        vals = np.concatenate([g, -g], axis=1)[self._mask]
        shape = (len(self.d), 2 * self.n_free)
        return sp.csr_matrix((vals, self._indices, self._indptr), shape=shape)


def _solve(graph: DistanceGraph, x0: FloatArray, cfg: SolverConfig, loss: str) -> tuple[Any, str]:
    small = 2 * graph.n_free <= cfg.dense_max_unknowns
    method = cfg.method
    if method == "auto":
        method = "lm" if loss == "linear" and small else "trf"
    tol = {"ftol": cfg.tol, "xtol": cfg.tol, "gtol": cfg.tol}
    if small:  # dense Jacobian, exact trust-region / LM steps (Eq. 12)
        sol = least_squares(graph.residuals, x0, jac=lambda x: graph.jacobian(x).toarray(),
                            method=method, loss=loss, f_scale=cfg.f_scale, **tol)
    else:  # sparse Jacobian, LSMR for the trust-region subproblem
        sol = least_squares(graph.residuals, x0, jac=graph.jacobian, method="trf", loss=loss,
                            f_scale=cfg.f_scale, x_scale="jac", tr_solver="lsmr", **tol)
    return sol, method


def optimize_map(survey: Survey, initial: InitialMap, config: SolverConfig | None = None, *,
                 source: str = "survey") -> MapResult:
    """Graph optimization of Eqs. 4-13 from the initial map; gauge fixed."""
    cfg = config or SolverConfig()
    if cfg.loss not in ("linear", "huber", "soft_l1") or cfg.method not in ("auto", "lm", "trf"):
        raise MapError(source, "solver", "method auto|lm|trf and loss linear|huber|soft_l1")
    graph = DistanceGraph(survey)
    if cfg.method == "lm" and (cfg.loss != "linear" or 2 * graph.n_free > cfg.dense_max_unknowns):
        raise MapError(source, "solver", "method lm: loss linear, <= dense_max_unknowns unknowns")
    sol, method = _solve(graph, graph.pack(initial.xy_m), cfg, cfg.loss)
    iterations = int(sol.njev or sol.nfev)
    blunders: tuple[Measurement, ...] = ()
    if cfg.loss != "linear":
        flagged = np.abs(graph.residuals(sol.x)) > cfg.blunder_threshold
        blunders = tuple(m for m, f in zip(graph.measurements, flagged, strict=True) if f)
        keep = [m for m, f in zip(graph.measurements, flagged, strict=True) if not f]
        if blunders and not unfixable(survey, keep):  # re-solve (ML) without the blunders
            graph = DistanceGraph(survey, keep)
            sol, _ = _solve(graph, sol.x, replace(cfg, method="trf"), "linear")
            iterations += int(sol.njev or sol.nfev)
    jac = graph.jacobian(sol.x)
    cov = np.zeros((len(survey.ids), 2, 2))
    cov[graph.var >= 0] = marginal_covariances(jac, cfg.dense_cov_max_unknowns)
    xy = graph.unpack(sol.x)
    r_m = graph.residuals(sol.x) * graph.s
    return MapResult(ids=survey.ids, gauge=survey.gauge, initial_xy_m=initial.xy_m.copy(),
                     optimized_xy_m=xy, cov_xy=cov, measurements=survey.measurements,
                     blunders=blunders, rms_m=float(np.sqrt(np.mean(r_m**2))) if len(r_m) else 0.0,
                     iterations=iterations, method=method, loss=cfg.loss)


def build_map(survey: Survey, sides: Mapping[str, int] | None = None,
              config: SolverConfig | None = None, *, source: str = "survey") -> MapResult:
    """Initial map (Eqs. 2-3) followed by the graph optimization (Eqs. 4-13)."""
    return optimize_map(survey, initial_map(survey, sides, source=source), config, source=source)


def marginal_covariances(jac: sp.spmatrix, dense_max_unknowns: int = 2000,
                         min_block: int = 64) -> FloatArray:
    """(n, 2, 2) diagonal blocks of (J^T J)^-1, the Gauss-Newton covariance of Eq. 12.

    Small problems: dense inverse. Large ones: reflectors reordered by reverse Cuthill-McKee
    make J^T J block tridiagonal; a forward Schur-complement sweep and the backward recursion
    ``S_kk = A_k^-1 + G_k S_k+1,k+1 G_k^T`` (``G_k = A_k^-1 C_k``) give the diagonal blocks
    in O(n b^2) for bandwidth b.
    """
    h = (jac.T @ jac).tocsr()
    n = h.shape[0] // 2
    if h.shape[0] <= dense_max_unknowns:
        full = cho_solve(cho_factor(h.toarray()), np.eye(h.shape[0]))
        return np.stack([full[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(n)])
    adj = sp.csr_matrix(abs(h[0::2, 0::2]) + abs(h[1::2, 1::2]) + abs(h[0::2, 1::2]))
    order = reverse_cuthill_mckee(adj + adj.T, symmetric_mode=True)
    perm = np.stack([2 * order, 2 * order + 1], axis=1).ravel()
    hp = h[perm][:, perm].tocsr()
    # Block k+1 ends where rows of blocks <= k stop reaching: then J^T J is block tridiagonal.
    reach = np.maximum.accumulate(np.maximum.reduceat(hp.indices, hp.indptr[:-1]) + 1)
    bounds = [0]
    while bounds[-1] < hp.shape[0]:
        lo = bounds[-1]
        hi = max(lo + min_block, int(reach[lo - 1]) if lo > 0 else 0)
        bounds.append(min(hp.shape[0], hi + hi % 2))
    blocks = list(zip(bounds[:-1], bounds[1:], strict=True))
    inv_a, gain = [], []
    schur = hp[: blocks[0][1], : blocks[0][1]].toarray()
    for k, (lo, hi) in enumerate(blocks):
        fac = cho_factor(schur)
        inv_a.append(cho_solve(fac, np.eye(hi - lo)))
        if k + 1 < len(blocks):
            lo2, hi2 = blocks[k + 1]
            c = hp[lo:hi, lo2:hi2].toarray()
            gain.append(cho_solve(fac, c))
            schur = hp[lo2:hi2, lo2:hi2].toarray() - c.T @ gain[-1]
    sig = inv_a[-1]
    diag = [sig]
    for k in range(len(blocks) - 2, -1, -1):
        sig = inv_a[k] + gain[k] @ sig @ gain[k].T
        diag.append(sig)
    full_diag = np.concatenate([np.stack([s[2 * i:2 * i + 2, 2 * i:2 * i + 2]
                                          for i in range(s.shape[0] // 2)]) for s in diag[::-1]])
    out = np.empty((n, 2, 2))
    out[order] = full_diag
    return out
