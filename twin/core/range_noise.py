"""A scanner's range noise measured on its own scan (issue 27: the scanner-noise fault mode).

The fix's covariance (Eq. 19's measurement model, :mod:`twin.core.rb_covariance`) and the
protection level (:mod:`twin.core.raim`) assume the nominal range noise
``sigma(r) = range_sigma_m + range_sigma_per_m * r``. A dirty window or a failing head makes
it several times larger, and the reflector fit cannot say so (two or three beams per reflector
at 720 beams leave the circle fit almost no residual degrees of freedom). The scan's other
beams can: the robot's own chassis (always in view, a fixed surface), walls, printed units.
Three neighbouring beams at angles ``a - D, a, a + D`` on a plane lie on a line
``1 / r(t) = A cos t + B sin t``, so the middle range is exactly
``l = 2 r_0 r_2 cos(D) / (r_0 + r_2)`` and ``d = r_1 - l`` is pure noise, whatever the
incidence: ``d = e_1 - w_0 e_0 - w_2 e_2`` to first order in ``e / r``
(``w_0 = dl/dr_0 = 2 cos(D) r_2^2 / (r_0 + r_2)^2``, about 1/2), variance
``sigma_1^2 + w_0^2 sigma_0^2 + w_2^2 sigma_2^2``. ``z = d / sqrt(var)`` is standard normal
when the noise is nominal, ``s N(0, 1)`` when it is ``s`` times it. Left out: triples at
grazing incidence (``tan(phi) = |r_2 - r_0| / (2 r_1 D)``, beyond 78 deg by default) and
edges (``|r_2 - r_0|`` above a jump); both depend on ``e_2 - e_0`` only, which is independent
of ``d`` (``w_0 = w_2`` to first order), so the selection does not bias the noise low.

Disjoint triples (centres 1, 4, 7, ...) are independent. Corners, edges between the outer
beams and mixed pixels are outliers; the estimator is the median of ``|z|`` (robust, and an
outlier can only make it larger, i.e. the bound more conservative). Its upper confidence
bound is distribution-free: the population median lies below the k-th order statistic of
``n`` samples with probability ``P(Binomial(n, 1/2) <= k - 1)``; the smallest ``k`` with that
probability at least ``confidence`` gives ``s_up = |z|_(k) / 0.6745`` (0.6745: the median of
``|N(0, 1)|``; the estimator's standard error is ``1.166 s / sqrt(n)``). The factor applied
to the scanner's detection covariances is ``max(1, s_up)`` squared: never below the nominal
noise; a nominal scanner's covariance grows by the bound's margin, about
``1 + 1.645 * 1.166 / sqrt(n)`` (1.2x for the ~45 chassis triples of one 720-beam scan in the
paper workshop, 1.1x for the station's five scans; tests/test_range_noise.py bounds it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from twin.core.scan import Scan

FloatArray = NDArray[np.float64]
HALF_NORMAL_MEDIAN = 0.6744897501960817  # median of |N(0, 1)|
#: Assumption: a scanner whose scans show fewer than ``min_samples`` triples (a head losing
#: most beams, a window covered) cannot be shown nominal; its noise is taken 10x nominal, so
#: it barely weighs in a fix (a finite factor keeps every covariance finite).
MAX_SCALE = 10.0


@dataclass(frozen=True)
class NoiseEstimate:
    """Range noise of one scanner relative to the nominal model."""

    n_samples: int  # wall triples used
    ratio: float  # median estimate of sigma_true / sigma_nominal (NaN without samples)
    upper: float  # its upper confidence bound (inf without enough samples)

    @property
    def scale(self) -> float:
        """The factor on the scanner's range noise: max(1, upper bound), at most
        ``MAX_SCALE`` (also when the scans have too few beams to say: module doc)."""
        return min(max(1.0, self.upper), MAX_SCALE)


def wall_triples(scan: Scan, sigma_m: float, sigma_per_m: float,
                 min_cos: float, max_jump_m: float) -> FloatArray:
    """``|z|`` of the disjoint wall-beam triples of ``scan`` (module doc)."""
    r = np.asarray(scan.ranges_m, float)
    n = r.size
    if n < 3:
        return np.zeros(0)
    valid = np.isfinite(r) & ~scan.flag
    c = np.arange(1, n - 1, 3)
    c = c[valid[c - 1] & valid[c] & valid[c + 1]]
    if not c.size:
        return np.zeros(0)
    a = np.asarray(scan.angles_rad, float)
    r0, r1, r2 = r[c - 1], r[c], r[c + 1]
    d_a = 0.5 * (a[c + 1] - a[c - 1])
    cd = np.cos(d_a)
    s0 = r0 + r2
    line = 2.0 * r0 * r2 * cd / s0  # range of beam i to the chord (1/r = A cos + B sin)
    w0 = 2.0 * cd * r2 * r2 / (s0 * s0)  # d line / d r0
    w2 = 2.0 * cd * r0 * r0 / (s0 * s0)
    tan_phi = np.abs(r2 - r0) / (2.0 * r1 * np.maximum(np.abs(d_a), 1e-12))
    # selection on r_2 - r_0 only: independent of d (w_0 = w_2 to first order), so the kept
    # triples' noise is not biased low; an edge at the middle beam stays in, an outlier
    good = ((np.abs(r2 - r0) <= max_jump_m)
            & (tan_phi * min_cos <= math.sqrt(max(1.0 - min_cos**2, 0.0)))
            & (np.abs(a[c + 1] - 2.0 * a[c] + a[c - 1]) <= 1e-3 * np.abs(d_a)))
    sig0, sig1, sig2 = (sigma_m + sigma_per_m * rr for rr in (r0, r1, r2))
    var = sig1 * sig1 + (w0 * sig0) ** 2 + (w2 * sig2) ** 2
    good &= var > 0
    return np.asarray(np.abs(r1[good] - line[good]) / np.sqrt(var[good]), float)


def range_noise(scans: Sequence[Scan], sigma_m: float, sigma_per_m: float = 0.0, *,
                confidence: float = 0.95, min_samples: int = 10, min_cos: float = 0.2,
                max_jump_m: float = 0.1) -> NoiseEstimate:
    """Range noise of one scanner from its ``scans`` pooled, against the nominal
    ``sigma_m + sigma_per_m * r`` (module doc). ``min_cos``: triples at grazing incidence
    are left out (the noise model is for a beam's spot, not a smear); ``max_jump_m``: outer
    neighbours further apart in range are an edge, not a wall. Fewer than ``min_samples``
    triples: no bound (``upper`` inf, the scale ``MAX_SCALE``)."""
    parts = [wall_triples(s, sigma_m, sigma_per_m, min_cos, max_jump_m) for s in scans]
    z = np.concatenate(parts) if parts else np.zeros(0)
    n = int(z.size)
    if n == 0:
        return NoiseEstimate(0, math.nan, math.inf)
    ratio = float(np.median(z)) / HALF_NORMAL_MEDIAN
    if n < min_samples:
        return NoiseEstimate(n, ratio, math.inf)
    # smallest k (1-based) with P(Binomial(n, 1/2) <= k - 1) >= confidence
    k = min(int(stats.binom.ppf(confidence, n, 0.5)) + 1, n)
    zk = float(np.partition(z, k - 1)[k - 1])
    return NoiseEstimate(n, ratio, zk / HALF_NORMAL_MEDIAN)
