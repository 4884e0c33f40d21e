"""Unmapped reflectors: detections that match no map reflector, tracked outside the smoother
(they never steer the pose) until they earn a place in the map.

Each detection is inverted through the localizer's measurement model (its Jacobians, Eq. 19
with centre ranges): ``m = t_map_scanner + r e^{i(yaw_map_scanner + b)}``, ``d m = Jl^-1 (d z -
Jp d T)``, so its covariance has a measurement part ``Jl^-1 R Jl^-T`` and a pose part
``Jl^-1 Jp P Jp^T Jl^-T`` (P the smoother's pose covariance). Views from one place share their
pose error and their measurement's systematic part (the centre fit of the same few beams of the
same post from the same side: at 720 beams an 8 cm post spans two or three beams at 4-5 m, and
the quantization of its centre bearing repeats from scan to scan): they are grouped into
*viewpoints* (robot positions closer than ``viewpoint_spacing_m``) whose mean has covariance
``mean pose part + mean measurement part``, neither averaged down by the number of views;
viewpoints are fused by information (treated as independent: the pose errors of places metres
apart are, to first order, only correlated through the map). Averaging the measurement part
down (``/ n``, as white noise) promoted the FZK-Haus's inside reflectors 5-10 mm off under a
3-sigma of 10 mm, and their prior then bent the refined ring by 4-7 mm.

Promotion (:meth:`Candidate.promotable`), all of:

* ``views >= min_views`` (30: 0.6 s at 50 Hz; spurious echoes and transient glints last a few
  scans),
* ``viewpoints >= min_viewpoints`` (3, at least ``viewpoint_spacing_m`` = 1 m apart: one station
  repeats one pose error, three places triangulate the centre from different directions and
  expose a decoy whose apparent centre moves with the viewpoint),
* ``3 sqrt(lambda_max(cov)) <= promote_3sigma_m`` (10 mm: the issue's bar for a learned
  reflector, well inside DIN 18202's 16-20 mm for the walls it will steer),
* chi2 consistency of the viewpoint means with the fused centre at ``consistency_alpha``
  (1 %): ``sum (m_v - m)^T C_v^-1 (m_v - m) <= chi2_{2(V-1)}(1 - alpha)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PromotionConfig:
    min_views: int = 30
    min_viewpoints: int = 3
    viewpoint_spacing_m: float = 1.0
    promote_3sigma_m: float = 0.010
    consistency_alpha: float = 0.01


@dataclass(eq=False)  # a tracker (mutable, holds arrays): identity, not value, equality
class Viewpoint:
    anchor_xy: FloatArray  # robot position of its first view
    n: int = 0
    sum_xy: FloatArray = field(default_factory=lambda: np.zeros(2))
    sum_meas_cov: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    sum_pose_cov: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))

    def mean(self) -> FloatArray:
        return self.sum_xy / self.n

    def cov(self) -> FloatArray:
        return (self.sum_pose_cov + self.sum_meas_cov) / self.n  # see the module doc


@dataclass(eq=False)
class Candidate:
    first_seen: str
    viewpoints: list[Viewpoint] = field(default_factory=list)
    views: int = 0
    #: :meth:`estimate` of the views so far (every detection of every scan is gated against
    #: every candidate: recomputed only when a view is added)
    _fused: tuple[FloatArray, FloatArray] | None = field(default=None, repr=False)

    def add(self, robot_xy: FloatArray, xy: FloatArray, meas_cov: FloatArray,
            pose_cov: FloatArray, spacing_m: float) -> None:
        near = [v for v in self.viewpoints
                if math.dist(v.anchor_xy, robot_xy) < spacing_m]
        if near:
            v = min(near, key=lambda v: math.dist(v.anchor_xy, robot_xy))
        else:
            v = Viewpoint(np.asarray(robot_xy, float).copy())
            self.viewpoints.append(v)
        v.n += 1
        v.sum_xy = v.sum_xy + xy
        v.sum_meas_cov = v.sum_meas_cov + meas_cov
        v.sum_pose_cov = v.sum_pose_cov + pose_cov
        self.views += 1
        self._fused = None

    def estimate(self) -> tuple[FloatArray, FloatArray]:
        """Fused centre and its covariance (information-weighted viewpoint means)."""
        if self._fused is None:
            infos = [np.linalg.inv(v.cov()) for v in self.viewpoints]
            cov = np.linalg.inv(sum(infos))
            xy = cov @ sum(i @ v.mean() for i, v in zip(infos, self.viewpoints, strict=True))
            self._fused = (xy, cov)
        return self._fused

    def chi2_stat(self) -> float:
        xy, _ = self.estimate()
        return float(sum((v.mean() - xy) @ np.linalg.solve(v.cov(), v.mean() - xy)
                         for v in self.viewpoints))

    def promotable(self, cfg: PromotionConfig) -> bool:
        if self.views < cfg.min_views or len(self.viewpoints) < cfg.min_viewpoints:
            return False
        _, cov = self.estimate()
        if 3.0 * math.sqrt(float(np.linalg.eigvalsh(cov)[-1])) > cfg.promote_3sigma_m:
            return False
        dof = 2 * (len(self.viewpoints) - 1)
        return self.chi2_stat() <= float(chi2.ppf(1.0 - cfg.consistency_alpha, dof))
