"""The layout problem (candidates, visibility, requirements) and the score of a layout.

:class:`Score` counts what a layout ``S`` (candidate indices) breaks: missing visible
reflectors, poses above the GDOP / CRLB bound, the same with any one visible reflector removed
(one-out), confusable triangle groups (:func:`twin.plan.geometry.triangle_conflicts`), pairs
closer than the minimum spacing; then its cost and worst geometry (the secondary objective).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from twin.core.matching import MatchingConfig
from twin.plan.geometry import batch_crlb_sigma, batch_gdop, triangle_conflicts
from twin.plan.mapcov import SurveyModel, map_covariance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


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
    # (P,) more reflectors demanded at a pose (the print gate's rounds, twin/plan/gated.py)
    extra_k: IntArray | None = None
    k_req: IntArray = field(init=False)

    def __post_init__(self) -> None:
        need = self.k + (1 if self.one_out else 0) + (0 if self.extra_k is None
                                                      else np.asarray(self.extra_k))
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


def bounds_ok(prob: Problem, g: FloatArray, s: FloatArray) -> NDArray[np.bool_]:
    ok = np.ones(len(g), dtype=bool)
    if prob.max_gdop is not None:
        ok &= g <= prob.max_gdop
    if prob.max_sigma_m is not None:
        ok &= s <= prob.max_sigma_m
    return ok


def layout_geometry(prob: Problem, S: IntArray, vis: NDArray[np.bool_]
                    ) -> tuple[FloatArray, FloatArray]:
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
    g, s = layout_geometry(prob, S, vis)
    ok = bounds_ok(prob, g, s)
    bad_one = np.zeros(len(g), dtype=bool)
    if prob.one_out and (prob.max_gdop is not None or prob.max_sigma_m is not None):
        for j in range(len(S)):
            v = vis.copy()
            v[:, :, j] = False
            gj, sj = layout_geometry(prob, S, v)
            bad_one |= ~bounds_ok(prob, gj, sj) & vis[:, :, j].any(axis=1)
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
