"""Fixed-lag smoother: the map (every non-gauge reflector) and the last K poses in one dense
Gauss-Newton problem; the oldest pose marginalized into a Gaussian prior on (map, next pose).

Cost (all terms ``e^T W e`` of :mod:`twin.core.slam.factors`):

    survey distances (Eqs. 4-5, 9, nonlinear, kept forever: they only touch the map)
  + prior ``(x - x0)^T L (x - x0) + 2 b^T (x - x0)`` on (map, oldest kept pose)
  + odometry between consecutive window poses + reflector observations from each window pose.

Marginalization (Schur complement): the factors touching the oldest pose (the prior, its
odometry, its observations) linearized at the current estimate, ``L' = H_kk - H_km H_mm^-1
H_mk``, ``b' = g_k - H_km H_mm^-1 g_m``, ``x0' = x_k`` (kept: map and the next pose). The map
columns never leave the state, so ``H^-1``'s map block is the map's joint covariance given
everything seen so far, at every update.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from twin.core.distance_graph import DistanceGraph
from twin.core.geometry import compose, wrap_angle_float
from twin.core.slam.factors import Layout, observation_blocks, odometry_blocks, survey_blocks
from twin.core.trilateration import Observations

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass
class WindowPose:
    """One scan instant: its pose, its observations (``rows``: map row, or ``i - 2`` for
    gauge reflector i: negative rows index ``[map | gauge]`` from its end), their information
    matrices, the odometry to the next pose."""

    T: FloatArray
    obs: Observations
    W: FloatArray
    rows: IntArray
    odo_z: FloatArray | None = None
    odo_W: FloatArray | None = None


@dataclass
class Prior:
    """Gaussian prior on [map | oldest pose]: information L, gradient b at point x0."""

    L: FloatArray
    b: FloatArray
    x0: FloatArray


@dataclass
class FixedLagSmoother:
    graph: DistanceGraph
    map_xy: FloatArray  # (M, 2): the graph's free reflectors first, then learned ones
    gauge_xy: FloatArray  # (2, 2)
    prior: Prior
    window: int
    poses: list[WindowPose] = field(default_factory=list)
    cov: FloatArray | None = None  # H^-1 over [map | window poses] at the last solve

    @property
    def layout(self) -> Layout:
        return Layout(self.map_xy.shape[0], len(self.poses))

    def state(self) -> FloatArray:
        return np.concatenate([self.map_xy.ravel(), *(p.T for p in self.poses)])

    def set_state(self, x: FloatArray) -> None:
        m = 2 * self.map_xy.shape[0]
        self.map_xy = x[:m].reshape(-1, 2).copy()
        for k, p in enumerate(self.poses):
            T = x[m + 3 * k: m + 3 * k + 3].copy()
            T[2] = wrap_angle_float(float(T[2]))
            p.T = T

    def add_landmark(self, xy: FloatArray, cov: FloatArray) -> int:
        """A new map row with prior (xy, cov) (a promoted candidate); its row index."""
        m = 2 * self.map_xy.shape[0]
        self.map_xy = np.vstack([self.map_xy, np.asarray(xy, float)[None]])
        pr = self.prior
        L = np.insert(np.insert(pr.L, [m, m], 0.0, axis=0), [m, m], 0.0, axis=1)
        L[m:m + 2, m:m + 2] = np.linalg.inv(cov)
        self.prior = Prior(L, np.insert(pr.b, [m, m], 0.0), np.insert(pr.x0, [m, m], xy))
        return self.map_xy.shape[0] - 1

    def add_pose(self, odo_z: FloatArray, odo_W: FloatArray, pose: WindowPose) -> None:
        """Append a pose (``pose.T`` replaced by the last pose composed with the odometry)."""
        last = self.poses[-1]
        last.odo_z, last.odo_W = np.asarray(odo_z, float), np.asarray(odo_W, float)
        pose.T = compose(last.T, last.odo_z)
        self.poses.append(pose)

    def normal(self, marginal: bool = False) -> tuple[FloatArray, FloatArray, float]:
        """H, g and the cost at the current state; ``marginal``: only the factors touching
        the oldest pose."""
        lay = self.layout
        H = np.zeros((lay.size, lay.size))
        g = np.zeros(lay.size)
        cost = 0.0 if marginal else survey_blocks(H, g, self.graph, self.map_xy)
        cost += self._prior_blocks(H, g, lay)
        last = 1 if marginal else len(self.poses)
        xy = np.vstack([self.map_xy, self.gauge_xy])
        for k, p in enumerate(self.poses[:last]):
            if p.odo_z is not None and p.odo_W is not None and k + 1 < len(self.poses):
                cost += odometry_blocks(H, g, lay, k, p.T, self.poses[k + 1].T, p.odo_z,
                                        p.odo_W)
            obs = replace(p.obs, landmark_xy_m=xy[p.rows])  # gauge rows -1, -2: the last two
            cost += observation_blocks(H, g, lay, k, p.T, obs, p.W, p.rows)
        return H, g, cost

    def solve(self, iterations: int, tol: float) -> None:
        """Gauss-Newton to ``tol`` (largest step, m or rad) or ``iterations`` steps; keeps
        :attr:`cov` (``H^-1`` at the last step's linearization point)."""
        for _ in range(iterations):
            H, g, _ = self.normal()
            cov = np.asarray(np.linalg.inv(H), dtype=np.float64)
            self.cov = cov
            dx = -cov @ g
            self.set_state(self.state() + dx)
            if float(np.max(np.abs(dx))) < tol:
                break

    def marginalize_oldest(self) -> None:
        """Schur complement of the oldest pose into the prior on (map, next pose)."""
        H, g, _ = self.normal(marginal=True)
        m = 2 * self.map_xy.shape[0]
        drop = np.arange(m, m + 3)
        keep = np.concatenate([np.arange(m), np.arange(m + 3, m + 6)])
        Hmm_inv = np.linalg.inv(H[np.ix_(drop, drop)])
        Hkm = H[np.ix_(keep, drop)]
        L = H[np.ix_(keep, keep)] - Hkm @ Hmm_inv @ Hkm.T
        b = g[keep] - Hkm @ Hmm_inv @ g[drop]
        self.prior = Prior(0.5 * (L + L.T), b, self.state()[keep])
        self.poses.pop(0)

    def _prior_blocks(self, H: FloatArray, g: FloatArray, lay: Layout) -> float:
        m = 2 * lay.n_map
        cols = np.concatenate([np.arange(m), lay.pose_cols(0)])
        pr = self.prior
        dx = self.state()[cols] - pr.x0
        dx[-1] = wrap_angle_float(float(dx[-1]))
        H[np.ix_(cols, cols)] += pr.L
        g[cols] += pr.L @ dx + pr.b
        return float(dx @ pr.L @ dx + 2.0 * pr.b @ dx)
