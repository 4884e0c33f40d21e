"""The two maps the paper compares, built from a world's truth by a simulated survey."""

from __future__ import annotations

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.core.mapping import MapResult, SolverConfig, build_map
from twin.core.survey import simulate_survey
from twin.world.schema import World


def survey_map(world: World, seed: int, sigma_m: float | None = None,
               robust: bool = False) -> MapResult:
    """Survey (world's survey config, noise from ``seed``, distance sigma ``sigma_m`` or the
    world's, the site's error growth with distance), initial map, optimized map; ``robust``:
    Huber loss, blunders flagged and left out. The one map of a world: ``twin map``,
    ``twin compare`` and the sweeps."""
    sv = world.survey
    surveyed = world.surveyed_reflectors()  # surveyed: false stands on site, not in the map
    ids = [r.id for r in surveyed]
    truth = np.array([r.xy for r in surveyed], dtype=float)
    survey = simulate_survey(ids, truth, np.random.default_rng(seed), gauge=sv.gauge,
                             sigma_m=sv.sigma_m if sigma_m is None else sigma_m,
                             # survey error growing with distance (imperfections.site)
                             sigma_rel=sv.sigma_rel + world.imperfections.site.survey_sigma_rel,
                             max_range_m=sv.max_range_m, pairs=sv.pairs,
                             source=world.source)
    sides = {r.id: r.side for r in surveyed if r.side != 0}
    return build_map(survey, sides, SolverConfig(loss="huber") if robust else None,
                     source=world.source)


def landmark_maps(world: World, result: MapResult) -> dict[str, LandmarkMap]:
    """``{"initial": ..., "optimized": ...}`` as ``mapfile.load_map`` would give them."""
    diam = np.array([world.reflector(i).diameter_m for i in result.ids], dtype=float)
    return {
        "initial": LandmarkMap(result.ids, result.initial_xy_m.copy(), diam.copy()),
        "optimized": LandmarkMap(result.ids, result.optimized_xy_m.copy(), diam.copy(),
                                 result.cov_xy.copy(),
                                 None if result.cov_joint is None else result.cov_joint.copy()),
    }
