"""The reflector map of a world (``twin map``) as a library call: the simulated survey of the
world's surveyed reflectors, the initial map (Eqs. 2-3) and the optimized map (Eqs. 4-13), the
same map ``twin compare`` builds (:func:`twin.mission.maps.survey_map`, the one implementation).
"""

from __future__ import annotations

import numpy as np

from twin.core.mapping import MapResult
from twin.world import World


def world_map(world: World, seed: int, sigma_m: float | None = None, robust: bool = False
              ) -> tuple[MapResult, np.ndarray]:
    """The map of the world's surveyed reflectors (survey noise from ``seed``, distance sigma
    ``sigma_m`` or the world's; ``robust``: Huber loss, blunders flagged and left out) and
    their true positions (n, 2) in m."""
    from twin.mission.maps import survey_map

    truth = np.array([r.xy for r in world.surveyed_reflectors()], dtype=float)
    return survey_map(world, seed, sigma_m, robust), truth
