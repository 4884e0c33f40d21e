"""The reflector tracker: association around a prior and the update on what it associated.

One implementation, used by the localizer (``twin.core.localizer``: tracking with a prior, the
global seed's re-association, observations at a known pose) and by the robot's estimator
(``twin.robot.estimator``: the EKF's reflector updates and the visible/unexplained counts).

- :func:`associate` / :func:`associate_tracking`: gated nearest neighbour on the Mahalanobis
  distance of each detection to each map reflector predicted in the base frame (pose covariance
  and optional map covariance), unique per scan (Hungarian);
- :func:`map_cov_rb`: the map's position covariance mapped into each observation's (range,
  bearing) through the landmark Jacobian of :func:`twin.core.trilateration.jacobians`;
- :func:`tracking_update`: the EKF update (``twin.core.ekf.update_reflectors``) on the
  associated observations with the map's covariance folded into each of them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from twin.core.ekf import EkfConfig, EkfState, update_reflectors
from twin.core.pose_estimate import Detections
from twin.core.trilateration import Observations, jacobians

FloatArray = NDArray[np.float64]
Pairs = list[tuple[int, int]]


def mahalanobis_costs(points_base: FloatArray, cov_base: FloatArray, T_map_base: FloatArray,
                      P: FloatArray, map_xy: FloatArray,
                      map_cov: FloatArray | None = None) -> FloatArray:
    """(n, k) squared Mahalanobis distance of each detection to each map reflector predicted
    in the base frame, with the pose covariance ``P`` and optional map covariances."""
    c, s = np.cos(T_map_base[2]), np.sin(T_map_base[2])
    dx, dy = map_xy[:, 0] - T_map_base[0], map_xy[:, 1] - T_map_base[1]
    px, py = c * dx + s * dy, -s * dx + c * dy  # R^T (m - t): the reflector in the base frame
    k = map_xy.shape[0]
    H = np.empty((k, 2, 3))  # d(prediction)/d(x, y, yaw)
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = -c, -s, py
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = s, -c, -px
    S0 = H @ P @ H.transpose(0, 2, 1)
    if map_cov is not None:
        Rt = np.array([[c, s], [-s, c]])
        S0 = S0 + Rt @ map_cov @ Rt.T
    S = S0[None] + cov_base[:, None]  # (n, k, 2, 2)
    nx = points_base[:, 0, None] - px[None]
    ny = points_base[:, 1, None] - py[None]
    a, b, d = S[..., 0, 0], S[..., 0, 1] + S[..., 1, 0], S[..., 1, 1]
    return (d * nx * nx - b * nx * ny + a * ny * ny) / (a * d - 0.25 * b * b)


def associate_tracking(points_base: FloatArray, cov_base: FloatArray, T_map_base: FloatArray,
                       P: FloatArray, map_xy: FloatArray, gate_chi2: float,
                       map_cov: FloatArray | None = None,
                       groups: NDArray[np.intp] | None = None) -> list[tuple[int, int]]:
    """Gated nearest neighbour on the Mahalanobis distance, unique assignment (Hungarian).

    A map reflector is used at most once per group (one group = one scan); the same reflector
    seen by both scanners, or in repeated scans, is kept once per scan. When every detection
    gates to at most one reflector and no reflector twice, that is the assignment already.
    """
    n, k = len(points_base), len(map_xy)
    if n == 0 or k == 0:
        return []
    cost = mahalanobis_costs(np.asarray(points_base, float), np.asarray(cov_base, float),
                             np.asarray(T_map_base, float), np.asarray(P, float), map_xy, map_cov)
    gated = cost <= gate_chi2
    g = np.zeros(n, dtype=np.intp) if groups is None else np.asarray(groups, dtype=np.intp)
    n_gated = gated.sum(axis=1)
    col = np.argmax(gated, axis=1)
    if int(n_gated.max()) <= 1:
        rows1 = np.flatnonzero(n_gated)
        cols1 = col[rows1].tolist()
        if len(set(zip(g[rows1].tolist(), cols1, strict=True))) == len(cols1):
            return list(zip(rows1.tolist(), cols1, strict=True))
    out: list[tuple[int, int]] = []
    for grp in np.unique(g):
        rows_g = np.flatnonzero((g == grp) & (n_gated > 0))
        if rows_g.size == 0:
            continue
        cols_g = np.flatnonzero(gated[rows_g].any(axis=0))
        sub = cost[np.ix_(rows_g, cols_g)]
        rows, cols = linear_sum_assignment(np.where(sub <= gate_chi2, sub, 1e9))
        out += [(int(rows_g[r]), int(cols_g[c])) for r, c in zip(rows, cols, strict=True)
                if sub[r, c] <= gate_chi2]
    return sorted(out)


def associate(dets: Detections, T_map_base: FloatArray, P: FloatArray, map_xy: FloatArray,
              gate_chi2: float, map_cov: FloatArray | None = None) -> Pairs:
    """:func:`associate_tracking` of ``dets`` (unique per scan) around ``(T_map_base, P)``."""
    return associate_tracking(dets.points_base, dets.cov_base, T_map_base, P, map_xy, gate_chi2,
                              map_cov, dets.scan_id)


def map_cov_rb(T_map_base: FloatArray, obs: Observations, map_cov: FloatArray) -> FloatArray:
    """(n, 2, 2) map position covariance of each observation's reflector in its (range,
    bearing): ``Jm C Jm^T`` with ``Jm = d(range, bearing)/d(landmark xy)`` at ``T_map_base``."""
    _, Jm = jacobians(T_map_base, obs.T_base_scanner, obs.landmark_xy_m)
    return np.asarray(Jm @ map_cov[obs.landmark_index] @ Jm.transpose(0, 2, 1))


def tracking_update(state: EkfState, obs: Observations, map_cov: FloatArray, cfg: EkfConfig
                    ) -> tuple[EkfState, NDArray[np.bool_], FloatArray]:
    """The EKF update on associated observations, each with its reflector's map covariance
    added to its measurement covariance (reflectors independent: the robot's filter keeps no
    cross terms); returns the state, the accepted mask and each observation's NIS."""
    folded = replace(obs, cov_rb=obs.cov_rb + map_cov_rb(state.T_map_base, obs, map_cov))
    return update_reflectors(state, folded, cfg)
