"""The SLAM back end's factors as Gauss-Newton blocks: odometry between poses, reflector
range/bearing observations (the localizer's measurement model) and the survey's distances.

Every factor adds ``J^T W J`` and ``J^T W e`` (``e = h(x) - z``, ``W`` the inverse measurement
covariance) to a dense normal system over the state (:class:`Layout`). Columns a factor does not
have (the gauge reflectors l1/l2, fixed like in :mod:`twin.core.mapping`'s Eq. 7) go to dump
columns that are dropped.

* odometry (:func:`between`, :func:`between_jacobians`): ``z = T_i^-1 T_j`` (the relative pose in
  the base frame of pose i) with its 3x3 covariance;
* observations (:func:`observation_blocks`): the measurement model of
  :mod:`twin.core.trilateration` (``residuals_and_jacobian``; Eq. 19 with ranges to the centre).
  Its range and bearing depend on the landmark only through ``m - t_map_scanner``, so
  d h / d m = -d h / d t_map_base: the localizer's own pose Jacobian, not re-derived (checked
  against ``trilateration.jacobians`` in the tests);
* survey (:func:`survey_blocks`): the whitened distance residuals and Jacobian of
  :class:`twin.core.distance_graph.DistanceGraph` (Eqs. 4-5, 9) over the map's free coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.distance_graph import DistanceGraph
from twin.core.geometry import compose, inverse, wrap_angle_float
from twin.core.trilateration import Observations, residuals_and_jacobian

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Layout:
    """Columns of the state: ``2 * n_map`` map coordinates (x0, y0, x1, ...) then 3 per
    window pose."""

    n_map: int
    n_poses: int

    @property
    def size(self) -> int:
        return 2 * self.n_map + 3 * self.n_poses

    def pose_cols(self, k: int) -> IntArray:
        c = 2 * self.n_map + 3 * k
        return np.arange(c, c + 3, dtype=np.intp)


def add_block(H: FloatArray, g: FloatArray, cols: IntArray, J: FloatArray, W: FloatArray,
              e: FloatArray) -> None:
    """Add ``J^T W J`` and ``J^T W e`` of a stack of factors (J (r, c) dense over the
    consecutive columns ``cols``, W (r, r), e (r,)) to H and g."""
    WJ = W @ J
    c = slice(cols[0], cols[-1] + 1)  # consecutive columns
    H[c, c] += J.T @ WJ
    g[c] += WJ.T @ e


def between(T_i: FloatArray, T_j: FloatArray) -> FloatArray:
    """``T_i^-1 T_j``: pose j in the base frame of pose i."""
    return compose(inverse(T_i), T_j)


def between_error(T_i: FloatArray, T_j: FloatArray, z: FloatArray) -> FloatArray:
    """``between(T_i, T_j) - z`` with the heading difference wrapped."""
    d = between(T_i, T_j) - np.asarray(z, float)
    d[2] = wrap_angle_float(float(d[2]))
    return d


def between_jacobians(T_i: FloatArray, T_j: FloatArray) -> tuple[FloatArray, FloatArray]:
    """d between / d T_i and d between / d T_j (3x3 each): with ``R_i^T (t_j - t_i)`` and
    ``yaw_j - yaw_i``."""
    c, s = math.cos(T_i[2]), math.sin(T_i[2])
    dx, dy = T_j[0] - T_i[0], T_j[1] - T_i[1]
    Ji = np.array([[-c, -s, -s * dx + c * dy],
                   [s, -c, -c * dx - s * dy],
                   [0.0, 0.0, -1.0]])
    Jj = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return Ji, Jj


def odometry_blocks(H: FloatArray, g: FloatArray, lay: Layout, k: int, T_i: FloatArray,
                    T_j: FloatArray, z: FloatArray, W: FloatArray) -> float:
    """Odometry between window poses k and k + 1; returns its cost ``e^T W e``."""
    e = between_error(T_i, T_j, z)
    Ji, Jj = between_jacobians(T_i, T_j)
    c = 2 * lay.n_map + 3 * k  # poses k and k + 1: six consecutive columns
    add_block(H, g, np.arange(c, c + 6), np.concatenate([Ji, Jj], axis=1), W, e)
    return float(e @ W @ e)


def observation_jacobians(T_map_base: FloatArray, obs: Observations
                          ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``e = h - z`` (n, 2), d h / d pose (n, 2, 3), d h / d landmark (n, 2, 2)."""
    res, Jp = residuals_and_jacobian(T_map_base, obs)
    return -res, Jp, -Jp[:, :, :2]


def observation_blocks(H: FloatArray, g: FloatArray, lay: Layout, k: int,
                       T_map_base: FloatArray, obs: Observations, W: FloatArray,
                       map_rows: IntArray) -> float:
    """Observations from window pose k of map rows ``map_rows`` (-1: gauge, fixed): one dense
    (2n, 3 + 2M + 2) Jacobian over [pose k | map | gauge dump], one product."""
    n = len(obs)
    if n == 0:
        return 0.0
    e, Jp, Jl = observation_jacobians(T_map_base, obs)
    m = 2 * lay.n_map
    J = np.zeros((n, 2, 3 + m + 2))
    J[:, :, :3] = Jp
    c = np.where(map_rows >= 0, 3 + 2 * map_rows, 3 + m)  # gauge: the two dump columns
    rows = np.arange(n)
    J[rows, :, c] = Jl[:, :, 0]
    J[rows, :, c + 1] = Jl[:, :, 1]
    WJ = np.einsum("nij,njc->nic", W, J).reshape(2 * n, -1)
    Jf = J.reshape(2 * n, -1)
    Hl = Jf.T @ WJ
    gl = WJ.T @ e.ravel()
    p = slice(m + 3 * k, m + 3 * k + 3)
    H[p, p] += Hl[:3, :3]
    H[p, :m] += Hl[:3, 3:3 + m]
    H[:m, p] += Hl[3:3 + m, :3]
    H[:m, :m] += Hl[3:3 + m, 3:3 + m]
    g[p] += gl[:3]
    g[:m] += gl[3:3 + m]
    return float(np.einsum("ni,nij,nj->", e, W, e))


def survey_blocks(H: FloatArray, g: FloatArray, graph: DistanceGraph,
                  map_xy: FloatArray) -> float:
    """The survey's whitened distances (Eqs. 4-5, 9); the graph's free reflectors are the
    first map rows, in the graph's order."""
    x = map_xy[: graph.n_free].ravel()
    e = graph.residuals(x)
    J = graph.jacobian_dense(x)
    m = 2 * graph.n_free
    H[:m, :m] += J.T @ J
    g[:m] += J.T @ e
    return float(e @ e)
