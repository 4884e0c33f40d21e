"""The map covariance a layout will have: its survey simulated and optimized (Eqs. 2-13).

The localization error of a station is the scanner noise (CRLB) AND the map's own error; a
layout of few, far-apart reflectors measured from a short gauge has a poor map (sides up to
12 m triangulated from the 2.7 m gauge l1-l2). With ``requirements.crlb_with_map`` the CRLB
sigma bound folds each reflector's predicted map covariance into its observations
(:func:`twin.plan.geometry.batch_crlb_sigma`). The survey is simulated with the base world's
survey settings and one fixed seed (``SURVEY_SEED``: the Gauss-Newton covariance depends on
the geometry, hardly on the noise draw); the result is cached per layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.mapping import build_map
from twin.core.survey import simulate_survey

FloatArray = NDArray[np.float64]
SURVEY_SEED = 0


@dataclass(frozen=True)
class SurveyModel:
    sigma_m: float
    sigma_rel: float
    max_range_m: float | None
    gauge: tuple[int, int]  # candidate indices of the gauge pair (always chosen)


# keyed by content (the survey model's values, the indices and their coordinates' bytes), not
# by id(): an id is reused once its object is freed, and the indices alone do not say where
# the candidates stand
_CACHE: dict[tuple[SurveyModel, tuple[int, ...], bytes], FloatArray] = {}
_CACHE_MAX = 4096


def map_covariance(xy: FloatArray, S: NDArray[np.intp], model: SurveyModel) -> FloatArray:
    """(m, 2, 2) predicted covariance of the reflectors ``S`` (candidate indices, sorted)."""
    pts = np.ascontiguousarray(xy[S], dtype=float)
    key = (model, tuple(int(i) for i in S), pts.tobytes())
    got = _CACHE.get(key)
    if got is not None:
        return got
    ids = [f"r{int(i)}" for i in S]
    g0, g1 = f"r{model.gauge[0]}", f"r{model.gauge[1]}"
    a, b = pts[ids.index(g0)], pts[ids.index(g1)]
    e = b - a
    sides = {i: (1 if e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0]) >= 0.0 else -1)
             for i, p in zip(ids, pts, strict=True) if i not in (g0, g1)}
    sv = simulate_survey(ids, pts, np.random.default_rng(SURVEY_SEED), gauge=(g0, g1),
                         sigma_m=model.sigma_m, sigma_rel=model.sigma_rel,
                         max_range_m=model.max_range_m)
    cov = np.asarray(build_map(sv, sides).cov_xy, float)
    if len(_CACHE) >= _CACHE_MAX:
        _CACHE.clear()
    _CACHE[key] = cov
    return cov
