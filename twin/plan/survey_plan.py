"""The survey is part of the plan: which reflector-to-reflector distances, and how often.

The map's error (and with it every station's protection level) comes from the survey: its
pairs, their lengths (noise ``sigma_m + sigma_rel * d``), how often each is measured and the
geometry they triangulate. :func:`predicted_map` simulates the planned survey on the planned
layout with the world's survey noise (plus the site's distance-proportional part, as the
mission's survey, :func:`twin.mission.maps.survey_map`) and optimizes it
(:func:`twin.core.mapping.build_map`): its joint covariance is the map's the mission will
localize against (one fixed seed, ``SURVEY_SEED``: the Gauss-Newton covariance is set by the
geometry, hardly by the draw).

The plan's survey: every pair within the world's ``survey.max_range_m`` (the world's rule,
listed explicitly as ``survey.pairs`` of the planned world), each measured ``repeats`` times;
the mean of r independent tape measurements has the noise ``sigma / sqrt(r)``, which is what
the planned world's ``survey.sigma_m`` / ``sigma_rel`` carry (so ``twin map`` on it surveys
what the plan says without a new world key). :func:`needed_repeats` finds the fewest repeats
(powers of two up to :data:`MAX_REPEATS`) with which the gate holds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.mapping import MapResult, build_map
from twin.core.survey import simulate_survey
from twin.world import World

FloatArray = NDArray[np.float64]
SURVEY_SEED = 0
Pair = tuple[str, str]


@dataclass(frozen=True)
class SurveyPlan:
    """The pairs to measure (None: every pair within the world's ``survey.max_range_m``),
    each ``repeats`` times."""

    pairs: tuple[Pair, ...] | None = None
    repeats: int = 1

    def sigmas(self, world: World) -> tuple[float, float]:
        """(sigma_m, sigma_rel) of one pair's mean of ``repeats`` measurements."""
        r = math.sqrt(self.repeats)
        return world.survey.sigma_m / r, world.survey.sigma_rel / r

    def resolve(self, ids: list[str], xy: FloatArray, world: World) -> tuple[Pair, ...]:
        """The explicit pairs (the gauge pair is never measured: it is known)."""
        if self.pairs is not None:
            return self.pairs
        g = set(world.survey.gauge)
        lim = world.survey.max_range_m
        out = []
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                if {ids[a], ids[b]} == g:
                    continue
                if lim is None or float(np.hypot(*(xy[a] - xy[b]))) <= lim:
                    out.append((ids[a], ids[b]))
        return tuple(out)


def gauge_sides(ids: list[str], xy: FloatArray, gauge: tuple[str, str]) -> dict[str, int]:
    """Side of the gauge line (+1 left, -1 right) of every other reflector, the world rule of
    :func:`twin.sweep.variants.world_document`."""
    a, b = xy[ids.index(gauge[0])], xy[ids.index(gauge[1])]
    e = b - a
    return {i: (1 if e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0]) >= 0.0 else -1)
            for i, p in zip(ids, xy, strict=True) if i not in gauge}


def predicted_map(world: World, ids: list[str], xy: FloatArray, plan: SurveyPlan) -> MapResult:
    """The optimized map of the planned survey of the layout ``ids`` at ``xy`` (module doc)."""
    sv = world.survey
    pts = np.asarray(xy, float)
    sigma_m, sigma_rel = plan.sigmas(world)
    survey = simulate_survey(ids, pts, np.random.default_rng(SURVEY_SEED), gauge=sv.gauge,
                             sigma_m=sigma_m,
                             sigma_rel=sigma_rel + world.imperfections.site.survey_sigma_rel,
                             pairs=plan.resolve(ids, pts, world), source=world.source)
    return build_map(survey, gauge_sides(ids, pts, sv.gauge), source=world.source)


#: Assumption: more than 64 tape measurements of one distance is no longer a tape survey (the
#: plan should ask for a better instrument instead: its sigma is in the report).
MAX_REPEATS = 64
REPEATS = (1, 2, 4, 8, 16, 32, MAX_REPEATS)


def needed_repeats(n_ok: Callable[[int], int], n_stations: int,
                   log: Callable[[str], None] = print) -> tuple[int | None, dict[int, int]]:
    """The fewest repeats of :data:`REPEATS` with which every station passes (bisection:
    more repeats never raise a protection level), None when even ``MAX_REPEATS`` fail; and
    the stations through the gate at every repeat count tried."""
    seen: dict[int, int] = {}

    def ok(i: int) -> bool:
        r = REPEATS[i]
        if r not in seen:
            seen[r] = n_ok(r)
            log(f"survey: each pair measured {r} time(s): {seen[r]} of {n_stations} "
                "stations through the gate")
        return seen[r] == n_stations

    if not ok(len(REPEATS) - 1):
        return None, seen
    lo, hi = -1, len(REPEATS) - 1  # ok(hi) holds, ok(lo) assumed not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return REPEATS[hi], seen
