"""What the localizer derives from the map: the per-reflector covariance it weights with, the
joint covariance, the cross terms it only considers, and the datum reflectors. Built once per
map version in the map's owner (:meth:`twin.core.map_store.MapStore.derived`)."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.landmarks import LandmarkMap
from twin.core.pose_estimate import LocalizerConfig
from twin.core.raim import datum_rows

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalizerMapTerms:
    map_cov: FloatArray | None  # (k, 2, 2) per reflector (+ the landmark bias variance)
    map_joint: FloatArray | None  # (2k, 2k) joint, when the solver uses it
    # without the joint covariance in the solver its cross terms are CONSIDERED in the
    # reported covariance (twin.core.bias); with it they are in the fix's own covariance
    map_cov_consider: FloatArray | None
    datum: frozenset[int]  # map rows of the datum reflectors (twin.core.raim)


def terms_key(config: LocalizerConfig) -> Hashable:
    """The parts of ``config`` the terms depend on (the derived-object key in the store)."""
    return ("localizer_terms", config.use_map_cov, config.use_map_joint_cov,
            config.bias.landmark_sigma_m)


def localizer_map_terms(landmarks: LandmarkMap, config: LocalizerConfig) -> LocalizerMapTerms:
    map_cov = landmarks.cov_xy if config.use_map_cov else None
    map_joint = (landmarks.cov_joint if map_cov is not None and config.use_map_joint_cov
                 else None)
    consider = landmarks.cov_joint if config.use_map_cov and map_joint is None else None
    sl = config.bias.landmark_sigma_m
    if sl > 0:  # per-reflector errors (pole tilt, bumps): extra landmark variance
        base = map_cov if map_cov is not None else np.zeros((len(landmarks), 2, 2))
        map_cov = base + sl**2 * np.eye(2)
        if map_joint is not None:  # independent per reflector: the diagonal
            map_joint = map_joint + sl**2 * np.eye(2 * len(landmarks))
    return LocalizerMapTerms(map_cov, map_joint, consider, datum_rows(landmarks.cov_xy))
