"""Receiver-autonomous integrity monitoring for the reflector fix (solution separation).

The GNSS idea (RAIM; solution separation as in Brown & Chin 1998 and the ARAIM baseline of
Blanch et al. 2015) carried over to reflectors: a fault is one reflector whose observations
are wrong (moved, a decoy taken for it, a map error). For every reflector ``j`` the pose is
re-solved without it. Under "no fault" the separation ``x_j - x_0`` is zero-mean with
covariance ``P_j - P_0`` (the all-in solution is the efficient one), so

* detection: reflector ``j`` is suspect when ``|x_j - x_0|`` exceeds
  ``T_j = K_fa * sigma_ss,j`` (``sigma_ss,j`` the largest 1-sigma axis of ``P_j - P_0``);
* protection level: the horizontal position error the residuals cannot rule out is
  ``PL = max(K_ff * sigma_0, max_j (T_j + K_md * sigma_j))``: if reflector ``j`` were faulty
  by just less than what the test sees, the error could still reach ``T_j`` plus the
  fault-free spread of the solution without ``j``.

A single reflector seen by both scanners or in repeated scans is one fault hypothesis: all its
rows leave together. Fewer than two reflectors left in a subset: the pose is not fixed without
``j``, nothing rules a fault of ``j`` out, PL is infinite.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.smallmat import eigvalsh_sym2
from twin.core.trilateration import Observations, RefineResult

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RaimConfig:
    """Multipliers of the test; each is a standard normal quantile of a chosen probability.

    Assumption (one print decision per station, integrity risk budget 1e-3 per station, not
    aviation's 1e-7): fault-free part 1e-3 two-sided (K_ff = 3.29); false alarm 1e-3
    two-sided (K_fa = 3.29); missed detection 0.1 (K_md = 1.28), with a prior of 1e-2 that a
    reflector is disturbed at a station (a site where one reflector-station in a hundred is
    knocked, taped over or blocked) P_md x P_fault = 1e-3.
    """

    k_fa: float = 3.29
    k_md: float = 1.28
    k_ff: float = 3.29
    # Assumption: below 0.5 mm the separation test is at the solver's own rounding (the GN stop
    # tolerance is 1e-4 m); a floor keeps T_j from being 0 when P_j == P_0 numerically.
    min_threshold_m: float = 5e-4


@dataclass(frozen=True)
class Separation:
    """One fault hypothesis: the solution without one reflector."""

    landmark: int  # map row left out
    separation_m: float  # |x_j - x_0| (horizontal)
    threshold_m: float  # T_j
    protection_m: float  # T_j + K_md * sigma_j

    @property
    def suspect(self) -> bool:
        return self.separation_m > self.threshold_m

    @property
    def ratio(self) -> float:
        return self.separation_m / self.threshold_m if self.threshold_m > 0 else math.inf


@dataclass(frozen=True)
class RaimResult:
    protection_level_m: float
    hypotheses: tuple[Separation, ...]

    @property
    def worst(self) -> Separation | None:
        """The most suspect hypothesis (largest separation / threshold) if any is suspect."""
        sus = [h for h in self.hypotheses if h.suspect]
        return max(sus, key=lambda h: h.ratio) if sus else None


def _sigma_max_m(cov: FloatArray) -> float:
    """Largest 1-sigma axis of the horizontal block of a 3x3 pose covariance (inf if not finite)."""
    if not np.all(np.isfinite(cov[:2, :2])):
        return math.inf
    return math.sqrt(max(eigvalsh_sym2(cov)[1], 0.0))


def solution_separation(obs: Observations, full: RefineResult,
                        solve: Callable[[Observations, FloatArray], RefineResult],
                        cfg: RaimConfig) -> RaimResult:
    """Protection level and the per-reflector separation tests of the fix ``full`` of
    ``obs``; ``solve(subset, T0)`` re-solves a subset (the caller's refinement)."""
    sigma0 = _sigma_max_m(full.cov)
    pl = cfg.k_ff * sigma0
    landmarks = sorted(set(obs.landmark_index.tolist()))
    hyps: list[Separation] = []
    if full.singular or not math.isfinite(sigma0):
        return RaimResult(math.inf, ())
    for j in landmarks:
        keep = obs.landmark_index != j
        if len(set(obs.landmark_index[keep].tolist())) < 2:
            hyps.append(Separation(j, math.nan, math.inf, math.inf))
            pl = math.inf
            continue
        sub = solve(obs.subset(keep), full.T_map_base)
        sig_j = _sigma_max_m(sub.cov)
        if sub.singular or not math.isfinite(sig_j):
            hyps.append(Separation(j, math.nan, math.inf, math.inf))
            pl = math.inf
            continue
        d_cov = sub.cov - full.cov
        sig_ss = math.sqrt(max(eigvalsh_sym2(d_cov)[1], 0.0))
        thr = max(cfg.k_fa * sig_ss, cfg.min_threshold_m)
        sep = float(np.hypot(*(sub.T_map_base[:2] - full.T_map_base[:2])))
        prot = thr + cfg.k_md * sig_j
        hyps.append(Separation(j, sep, thr, prot))
        pl = max(pl, prot)
    return RaimResult(pl, tuple(hyps))
