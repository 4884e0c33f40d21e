"""Receiver-autonomous integrity monitoring for the reflector fix: solution separation over
fault modes of one or several reflectors, with priors (ARAIM-style, issue 27 item 2).

The GNSS ideas (solution separation, Brown & Chin 1998; the ARAIM baseline of Blanch et al.
2015) carried over to reflectors. A fault mode is a SUBSET of the reflectors of the fix whose
observations are wrong together (one moved, a decoy taken for it, a group shifted, decoys along
a wall). Modes are every subset of up to ``n_max`` reflectors; ``n_max`` is the smallest size
whose unmonitored remainder (more reflectors faulted at once) has a prior below
``p_not_monitored`` (ARAIM's choice of the monitored modes). For every mode ``S`` the pose is
re-solved without it. Without a fault the separation ``x_S - x_0`` is zero-mean with
covariance ``P_S - P_0`` (the all-in solution is the efficient one, the map's joint covariance
and the noise in both); the systematic terms the solver cannot estimate (twin.core.bias: the
considered covariance ``C = P + B``) do not cancel exactly, their part of the separation is
bounded by ``sqrt(b_S) + sqrt(b_0)`` (triangle inequality on the 1-sigma axes).

Horizontal error as a 2-D vector: with ``sigma`` its covariance's largest 1-sigma axis,
``P(|e| > k sigma) <= exp(-k^2 / 2)`` (Rayleigh bound), so a probability ``p`` gives
``k(p) = sqrt(-2 ln p)`` (a 1-D quantile would be optimistic for a 2-D error).

Integrity risk allocation (per fix, i.e. per print decision):

* ``integrity_risk`` I = 1e-3 per station: assumption, one decision per station, a building
  site's risk of one wall out of tolerance per thousand stations (aviation's 1e-7 is for lives);
* ``p_not_monitored`` = I / 10 goes to the fault modes not monitored (more than ``n_max``
  reflectors wrong at once): their prior must stay below it;
* the rest, I_mon = I - P_nm, is shared among the fault-free mode and the monitored modes in
  proportion to their priors (``p_0 = 1 - sum p_S``), so every mode gets the same allowed
  missed-detection probability ``P_md = I_mon / (p_0 + sum p_S)`` and
  ``PL = max(k(P_md) C_0, max_S (T_S + k(P_md) C_S))`` satisfies
  ``sum_S p_S P(|e_S| > PL) + p_0 P(|e_0| > PL) <= I_mon``;
* priors: ``p_reflector`` (1e-2, assumption: one reflector-station in a hundred knocked, taped
  over, blocked or doubled by a decoy) for each reflector, independent; ``p_group`` (1e-3,
  assumption: a correlated fault of two reflectors, e.g. reflective poles along one wall or a
  pair shifted with a formwork) spread over the pairs; ``p_group_large`` (1e-5, assumption: a
  correlated fault of three or more reflectors that the second-target check
  (twin.core.consistency.doubled_reflectors, a decoy resolved beside its reflector) does not
  catch) not monitored: with 4-5 reflectors in view no fix can outvote three of them. A fault
  of more than ``n_max`` reflectors is outside the bound, its prior counted in P_nm;
* false alarms: ``p_false_alarm`` (1e-2 per fix, assumption: a false alarm costs a skipped
  station or an exclusion, not a wrong wall) split equally over the modes,
  ``T_S = k(P_FA / N) sigma_ss,S``.

The map itself wrong: a map-wide error (the survey's correlated error) is not a fault, it is
in the fix's covariance (the map's joint covariance, twin.core.localizer), so a biased map does
not make the separation test take a precise reflector for a faulty one. The datum reflectors
(the gauge pair, ``datum``) are the frame the map and the site reference are defined in: a
mode containing one has the prior ``p_datum``; while those priors sum within
``p_not_monitored`` (minus the remainder) these modes are still TESTED, a suspect one is
reported (``RaimResult.datum_suspect``: the fix cannot be ok, nothing is excluded), but they
do not enter the protection level.

Fewer than two reflectors left without a monitored mode: nothing rules that fault out, PL is
infinite; so is it for a fix of fewer than three reflectors (the datum pair alone included).
The datum's small prior is for a survey mark disturbed, not for an association fault: a
second target inside a datum reflector's decoy radius, or a suspect datum mode, leaves the fix
without a finite bound (twin.core.fde). A single reflector seen by both scanners or in
repeated scans is one reflector: its rows leave together.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.smallmat import eigvalsh_sym2
from twin.core.trilateration import Observations, RefineResult

FloatArray = NDArray[np.float64]
Consider = Callable[[Observations, RefineResult], FloatArray]


@dataclass(frozen=True)
class RaimConfig:
    """Risk allocation and fault priors (every number's reason in the module doc)."""

    integrity_risk: float = 1e-3
    p_not_monitored: float = 1e-4
    p_reflector: float = 1e-2
    p_group: float = 1e-3
    p_group_large: float = 1e-5
    # Assumption: a datum reflector (the gauge pair that defines the map frame and the site
    # reference, zero map covariance) is a protected survey mark, disturbed at 1e-5 per station;
    # its modes fit the unmonitored budget: tested (a suspect datum makes the fix not ok, it is
    # never excluded) but not in the protection level (module doc, "the map itself is wrong").
    p_datum: float = 1e-5
    p_false_alarm: float = 1e-2
    max_fault_size: int = 3  # never more than this many reflectors in one mode (compute cap)
    # Assumption: below 0.5 mm the separation test is at the solver's own rounding (the GN stop
    # tolerance is 1e-4 m); a floor keeps T_S from being 0 when P_S == P_0 numerically.
    min_threshold_m: float = 5e-4


def k_of(p: float) -> float:
    """Multiplier of the largest 1-sigma axis that a 2-D Gaussian error exceeds with
    probability at most ``p`` (Rayleigh bound, module doc)."""
    return math.sqrt(-2.0 * math.log(min(max(p, 1e-300), 1.0)))


def fault_modes(n: int, cfg: RaimConfig) -> tuple[int, list[float]]:
    """``n_max`` (the largest monitored mode size) and the prior of ONE mode of each size
    1..n_max for ``n`` reflectors: independent faults ``p^k (1-p)^(n-k)``, plus ``p_group``
    spread over the pairs and ``p_group_large`` (not monitored) over larger groups.
    ``n_max`` is the smallest size whose remainder (more faulted at once) has a prior within
    ``p_not_monitored`` (capped by ``max_fault_size`` and ``n``; a mode that leaves fewer than
    two reflectors makes the protection level infinite)."""
    p = cfg.p_reflector

    def p_exact(k: int) -> float:  # one given subset of size k faulted, the others not
        return p**k * (1 - p) ** (n - k)

    def unmonitored(m: int) -> float:
        tail = sum(math.comb(n, k) * p_exact(k) for k in range(m + 1, n + 1))
        group = (cfg.p_group if m < 2 else 0.0) + cfg.p_group_large
        return tail + (group if n > m else 0.0)

    cap = max(1, min(cfg.max_fault_size, n))
    n_max = 1
    while n_max < cap and unmonitored(n_max) > cfg.p_not_monitored:
        n_max += 1
    n_pairs = math.comb(n, 2)
    priors = [p_exact(k) + (cfg.p_group / n_pairs if k == 2 else 0.0)
              for k in range(1, n_max + 1)]
    return n_max, priors


@dataclass(frozen=True)
class Separation:
    """One fault mode: the solution without a subset of reflectors."""

    landmarks: tuple[int, ...]  # map rows left out
    separation_m: float  # |x_S - x_0| (horizontal)
    threshold_m: float  # T_S
    protection_m: float  # T_S + k(P_md) * sigma_S

    @property
    def landmark(self) -> int:
        return self.landmarks[0]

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
    n_max: int = 1  # largest fault mode monitored
    p_not_monitored: float = 0.0  # prior of the faults outside the bound
    datum_suspect: tuple[Separation, ...] = ()  # tested datum modes that failed the test

    @property
    def worst(self) -> Separation | None:
        """The most suspect mode (largest separation / threshold; the smaller subset first on
        a tie) if any is suspect."""
        sus = [h for h in self.hypotheses if h.suspect]
        return max(sus, key=lambda h: (h.ratio, -len(h.landmarks))) if sus else None


#: Assumption: a reflector whose map covariance is below (0.1 mm)^2 per axis is part of the
#: map's datum (the gauge pair, fixed by the initial map's definition, Eqs. 2-3).
DATUM_VAR_M2 = 1e-8


def datum_rows(cov_xy: FloatArray | None) -> frozenset[int]:
    """Map rows of the datum reflectors: (k, 2, 2) marginal covariances of ~zero trace."""
    if cov_xy is None:
        return frozenset()
    tr = np.trace(np.asarray(cov_xy, float), axis1=1, axis2=2)
    return frozenset(int(i) for i in np.flatnonzero(tr <= 2 * DATUM_VAR_M2))


def sigma_max_m(cov: FloatArray) -> float:
    """Largest 1-sigma axis of the horizontal block of a 3x3 pose covariance (inf if not finite)."""
    if not np.all(np.isfinite(cov[:2, :2])):
        return math.inf
    return math.sqrt(max(eigvalsh_sym2(cov)[1], 0.0))


def solution_separation(obs: Observations, full: RefineResult,
                        solve: Callable[[Observations, FloatArray], RefineResult],
                        cfg: RaimConfig, consider: Consider | None = None,
                        datum: frozenset[int] = frozenset()) -> RaimResult:
    """Protection level and the separation tests of every monitored fault mode of the fix
    ``full`` of ``obs``; ``solve(subset, T0)`` re-solves a subset (the caller's refinement),
    ``consider(subset, result)`` its covariance with the systematic terms (None: ``cov``),
    ``datum`` the map rows of the datum reflectors (module doc)."""
    def honest(o: Observations, r: RefineResult) -> FloatArray:
        return r.cov if consider is None else consider(o, r)

    landmarks = sorted(set(obs.landmark_index.tolist()))
    sigma0 = sigma_max_m(full.cov)
    if full.singular or not math.isfinite(sigma0) or len(landmarks) < 3:
        # fewer than three reflectors: no fault of one of them can be detected (a datum pair
        # alone included: a decoy beside a datum reflector is an association fault, not the
        # rare disturbance of a survey mark its prior is for)
        return RaimResult(math.inf, ())
    c0 = sigma_max_m(honest(obs, full))
    b0 = math.sqrt(max(c0**2 - sigma0**2, 0.0))
    n_max, priors = fault_modes(len(landmarks), cfg)
    in_fix = [m for m in landmarks if m in datum]
    p_datum_modes = cfg.p_datum * len(in_fix) * 2 ** max(n_max - 1, 0)
    datum_tested_only = bool(in_fix) and p_datum_modes <= cfg.p_not_monitored / 2
    n_modes = sum(math.comb(len(landmarks), k) for k in range(1, n_max + 1))
    n = len(landmarks)
    p_faults = sum(math.comb(n, k) * priors[k - 1] for k in range(1, n_max + 1))
    # p_0 + sum p_S <= 1 + p_faults: dividing by it allocates I_mon in proportion to priors
    p_md = (cfg.integrity_risk - cfg.p_not_monitored) / (1.0 + p_faults)
    k_md = k_of(p_md)
    k_fa = k_of(cfg.p_false_alarm / max(n_modes, 1))
    pl = k_md * c0
    hyps: list[Separation] = []
    datum_bad: list[Separation] = []
    for size in range(1, n_max + 1):
        for S in itertools.combinations(landmarks, size):
            datum_only = datum_tested_only and bool(datum.intersection(S))
            keep = ~np.isin(obs.landmark_index, S)
            if len(set(obs.landmark_index[keep].tolist())) < 2:
                if not datum_only:  # a datum mode that cannot be tested stays unmonitored
                    hyps.append(Separation(S, math.nan, math.inf, math.inf))
                    pl = math.inf
                continue
            sub_obs = obs.subset(keep)
            sub = solve(sub_obs, full.T_map_base)
            sig_s = sigma_max_m(sub.cov)
            if sub.singular or not math.isfinite(sig_s):
                if not datum_only:
                    hyps.append(Separation(S, math.nan, math.inf, math.inf))
                    pl = math.inf
                continue
            c_s = sigma_max_m(honest(sub_obs, sub))
            b_s = math.sqrt(max(c_s**2 - sig_s**2, 0.0))
            sig_ss = math.sqrt(max(eigvalsh_sym2(sub.cov - full.cov)[1], 0.0)) + b_s + b0
            thr = max(k_fa * sig_ss, cfg.min_threshold_m)
            sep = float(np.hypot(*(sub.T_map_base[:2] - full.T_map_base[:2])))
            prot = thr + k_md * c_s
            h = Separation(tuple(S), sep, thr, prot)
            if datum_only:
                if h.suspect:
                    datum_bad.append(h)
                continue
            hyps.append(h)
            pl = max(pl, prot)
    return RaimResult(pl, tuple(hyps), n_max, cfg.p_not_monitored, tuple(datum_bad))
