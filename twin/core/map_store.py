"""``MapStore``: the ONE owner of the robot's reflector map.

The map (:class:`~twin.core.landmarks.LandmarkMap`, frozen) is held here and nowhere else:
the estimator, its localizers and the mission's monitor keep the store, never a copy of the
map, and read ``store.landmarks`` when they need it. What is derived from the map (the
triangle index of global matching, the localizer's map covariance terms, ...) is built once
per map version through :meth:`MapStore.derived` and shared by every reader.

:meth:`MapStore.replace` puts a new map in (a SLAM back end, ``twin.core.slam``, updating the
reflectors): the version counter goes up and every derived object is rebuilt on its next
read. A map without covariance is given ``assumed_sigma_m`` (isotropic, per reflector) when
it enters the store, so every reader sees the same covariance.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import replace as dc_replace
from typing import Any, TypeVar

import numpy as np

from twin.core.landmarks import LandmarkMap
from twin.core.matching import MatchingConfig, TriangleIndex

T = TypeVar("T")


def with_assumed_cov(landmarks: LandmarkMap, sigma_m: float) -> LandmarkMap:
    """``landmarks`` with an isotropic ``sigma_m`` position error per reflector when it has
    no covariance of its own (the initial map), else as it is."""
    if landmarks.cov_xy is not None:
        return landmarks
    cov = np.broadcast_to(np.eye(2) * sigma_m**2, (len(landmarks), 2, 2)).copy()
    return dc_replace(landmarks, cov_xy=cov)


class MapStore:
    def __init__(self, landmarks: LandmarkMap, assumed_sigma_m: float | None = None) -> None:
        self.assumed_sigma_m = assumed_sigma_m
        self.version = 0
        self._landmarks = self._admit(landmarks)
        self._derived: dict[Hashable, Any] = {}

    def _admit(self, landmarks: LandmarkMap) -> LandmarkMap:
        if self.assumed_sigma_m is None:
            return landmarks
        return with_assumed_cov(landmarks, self.assumed_sigma_m)

    @property
    def landmarks(self) -> LandmarkMap:
        """The current map (read it when needed; do not keep it)."""
        return self._landmarks

    def replace(self, new_map: LandmarkMap) -> None:
        """Make ``new_map`` the current map: a new version, derived objects rebuilt lazily."""
        self._landmarks = self._admit(new_map)
        self.version += 1
        self._derived.clear()

    def derived(self, key: Hashable, build: Callable[[LandmarkMap], T]) -> T:
        """``build(landmarks)`` once per map version and ``key`` (shared by every reader)."""
        if key not in self._derived:
            self._derived[key] = build(self._landmarks)
        return self._derived[key]

    def triangle_index(self, config: MatchingConfig) -> TriangleIndex:
        """The triangle index of global matching, built once per version and configuration."""
        return self.derived(("triangle_index", config),
                            lambda lm: TriangleIndex(lm.xy_m, config))


def as_store(landmarks: LandmarkMap | MapStore) -> MapStore:
    """``landmarks`` if it is a store, else a new store owning that map (a caller that has a
    map and no store: tests, one-off localizations)."""
    return landmarks if isinstance(landmarks, MapStore) else MapStore(landmarks)
