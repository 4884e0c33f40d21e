"""Spread of a figure over independent draws: the mean with a 95 % interval, and paired
differences of two sets of draws made with the same seeds.

Interval: Student's t on the mean, ``m +- t_{0.975, n-1} s / sqrt(n)`` (s the sample standard
deviation, ddof=1). It assumes the draws are independent and their mean roughly normal (a
station error's mean over 15 stations is; with few draws the t quantile widens the interval
to account for the estimated s). Fewer than two finite values: no interval (None).

Paired difference (``twin regress``): draws made with the same seed share their survey and
their noise streams, so ``d_i = candidate_i - base_i`` cancels the survey's variance, and the
interval is the t interval of the mean of ``d``. Paired ratio: station errors scale with the
map's error (a survey twice as noisy gives errors about twice as large on every seed), so the
difference of a scale figure grows with the survey's luck and its interval stays wide while
``log(candidate_i / base_i)`` is nearly constant over the draws: the t interval of the mean
log ratio, back-transformed, is the interval of the geometric-mean ratio (positive figures
only). Plain numpy/scipy, no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95  # the interval every figure over draws reports


@dataclass(frozen=True)
class Spread:
    values: tuple[float | None, ...]  # one per draw, None where the draw has no figure
    mean: float | None  # over the finite values
    ci95: tuple[float, float] | None  # Student t on the mean; None with < 2 finite values

    @property
    def n(self) -> int:
        return sum(v is not None for v in self.values)

    def as_dict(self) -> dict[str, object]:
        return {"values": list(self.values), "mean": self.mean,
                "ci95": None if self.ci95 is None else list(self.ci95)}


def t_interval(x: Sequence[float] | np.ndarray, level: float = LEVEL
               ) -> tuple[float, float] | None:
    """Student-t interval of the mean of ``x`` (finite values); None with fewer than two."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size < 2:
        return None
    m = float(a.mean())
    half = float(stats.t.ppf(0.5 + level / 2.0, a.size - 1)) * float(a.std(ddof=1)) \
        / math.sqrt(a.size)
    return (m - half, m + half)


def spread(values: Sequence[float | None]) -> Spread:
    """Mean and t interval of per-draw values (None and non-finite values left out)."""
    vals = tuple(None if v is None or not math.isfinite(float(v)) else float(v) for v in values)
    fin = [v for v in vals if v is not None]
    return Spread(vals, float(np.mean(fin)) if fin else None, t_interval(fin))


@dataclass(frozen=True)
class PairedDiff:
    n: int  # pairs with both values finite
    base_mean: float
    candidate_mean: float
    diff_mean: float  # mean of candidate - base
    ci95: tuple[float, float]  # t interval of the mean difference (a point when n == 1)


def paired_difference(base: Sequence[float | None], candidate: Sequence[float | None],
                      level: float = LEVEL) -> PairedDiff | None:
    """The paired t interval of ``candidate - base`` (pairs by position: same seed); pairs
    with a missing value on either side are left out. None without any pair; one pair gives
    a zero-width interval (no spread is known: the verdict then rests on the threshold)."""
    if len(base) != len(candidate):
        raise ValueError(f"paired draws need equal counts ({len(base)} vs {len(candidate)})")
    b = np.array([np.nan if v is None else float(v) for v in base], dtype=float)
    c = np.array([np.nan if v is None else float(v) for v in candidate], dtype=float)
    ok = np.isfinite(b) & np.isfinite(c)
    if not ok.any():
        return None
    d = c[ok] - b[ok]
    ci = t_interval(d, level)
    m = float(d.mean())
    return PairedDiff(int(ok.sum()), float(b[ok].mean()), float(c[ok].mean()), m,
                      ci if ci is not None else (m, m))


def paired_ratio(base: Sequence[float | None], candidate: Sequence[float | None],
                 level: float = LEVEL) -> tuple[float, tuple[float, float]] | None:
    """Geometric-mean ratio ``candidate / base`` over the pairs and its interval (t interval
    of the mean log ratio, exponentiated); None when a pair is not positive or none is left."""
    b = np.array([np.nan if v is None else float(v) for v in base], dtype=float)
    c = np.array([np.nan if v is None else float(v) for v in candidate], dtype=float)
    ok = np.isfinite(b) & np.isfinite(c)
    if not ok.any() or (b[ok] <= 0).any() or (c[ok] <= 0).any():
        return None
    r = np.log(c[ok]) - np.log(b[ok])
    m = float(r.mean())
    lo, hi = t_interval(r, level) or (m, m)
    return math.exp(m), (math.exp(lo), math.exp(hi))


def verdict(diff: PairedDiff, higher_is_better: bool, threshold: float = 0.0,
            ratio_ci: tuple[float, float] | None = None) -> str:
    """``worse`` when the whole interval of the change lies on the worse side and the mean
    difference exceeds ``threshold``, ``better`` the same on the better side, else
    ``no change``. The interval is the ratio's (``ratio_ci``, given for scale figures) or
    else the difference's (then its whole interval must lie beyond the threshold)."""
    lo, hi = diff.ci95
    m = diff.diff_mean
    if higher_is_better:  # as an increase of a lower-is-better figure
        lo, hi, m = -hi, -lo, -m
        if ratio_ci is not None:
            ratio_ci = (1.0 / ratio_ci[1], 1.0 / ratio_ci[0])
    if ratio_ci is not None:
        if ratio_ci[0] > 1.0 and m > threshold:
            return "worse"
        if ratio_ci[1] < 1.0 and m < -threshold:
            return "better"
        return "no change"
    if lo > threshold:
        return "worse"
    if hi < -threshold:
        return "better"
    return "no change"
