"""Pose from matched reflectors: the paper's trilateration (Eqs. 19-23) and a nonlinear refinement.

Measurement model (one row per detection, any scanner): the scanner pose is
``T_map_scanner = T_map_base * T_base_scanner``; with ``d = m - t_map_scanner`` the reflector centre
``m`` is seen at range ``|d|`` and bearing ``atan2(d_y, d_x) - yaw_map_scanner``. Ranges are to the
reflector CENTRE, i.e. Eq. 19's ``h_i + D_r / 2``.

Note: Eq. 19 gives the position of the scanner (where the ranges start), not of the robot base;
with two scanners the paper does not say how they are combined. ``paper_pose`` trilaterates each
scanner with >= 3 reflectors and maps the result to the base through its extrinsics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import circular_mean, compose, inverse, wrap_angle

FloatArray = NDArray[np.float64]
_S = np.array([[0.0, -1.0], [1.0, 0.0]])  # d rot2(a) / da = S rot2(a)


@dataclass(frozen=True)
class Observations:
    """n range/bearing observations of map reflectors, stacked.

    T_base_scanner (n, 3), landmark_xy_m (n, 2) map-frame centres, z (n, 2) measured
    (range_m, bearing_rad) in the scanner frame, cov_rb (n, 2, 2), landmark_index (n,) map rows,
    scanner (n,) scanner names.
    """

    T_base_scanner: FloatArray
    landmark_xy_m: FloatArray
    z: FloatArray
    cov_rb: FloatArray
    landmark_index: NDArray[np.intp]
    scanner: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.z.shape[0])

    def subset(self, keep: NDArray[np.intp] | NDArray[np.bool_]) -> Observations:
        k = np.arange(len(self))[keep]
        return Observations(self.T_base_scanner[k], self.landmark_xy_m[k], self.z[k],
                            self.cov_rb[k], self.landmark_index[k],
                            tuple(self.scanner[i] for i in k))


def _scanner_poses(T_map_base: FloatArray, T_base_scanner: FloatArray) -> tuple[FloatArray, ...]:
    c, s = np.cos(T_map_base[2]), np.sin(T_map_base[2])
    R = np.array([[c, -s], [s, c]])
    Rb = T_base_scanner[:, :2] @ R.T  # R * b_xy, (n, 2)
    t_s = T_map_base[:2] + Rb
    yaw_s = T_map_base[2] + T_base_scanner[:, 2]
    return t_s, yaw_s, Rb


def predict(T_map_base: FloatArray, T_base_scanner: FloatArray,
            landmark_xy: FloatArray) -> FloatArray:
    """(n, 2) predicted (range_m, bearing_rad)."""
    t_s, yaw_s, _ = _scanner_poses(np.asarray(T_map_base, float), T_base_scanner)
    d = landmark_xy - t_s
    return np.stack([np.linalg.norm(d, axis=1),
                     wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw_s)], axis=1)


def jacobians(T_map_base: FloatArray, T_base_scanner: FloatArray,
              landmark_xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(n, 2, 3) d(range, bearing)/d(x, y, yaw) of the base and (n, 2, 2) d/d(landmark xy)."""
    t_s, _, Rb = _scanner_poses(np.asarray(T_map_base, float), T_base_scanner)
    d = landmark_xy - t_s
    r2 = np.sum(d**2, axis=1)
    r = np.sqrt(r2)
    Jm = np.empty((d.shape[0], 2, 2))
    Jm[:, 0, :] = d / r[:, None]
    Jm[:, 1, :] = np.stack([-d[:, 1], d[:, 0]], axis=1) / r2[:, None]
    dd_dyaw = -(Rb @ _S.T)  # d(d)/d(yaw) = -S R b
    Jp = np.empty((d.shape[0], 2, 3))
    Jp[:, :, :2] = -Jm
    Jp[:, :, 2] = np.einsum("nij,nj->ni", Jm, dd_dyaw)
    Jp[:, 1, 2] -= 1.0
    return Jp, Jm


def trilaterate_linear(landmark_xy: FloatArray, ranges_centre_m: FloatArray) -> FloatArray:
    """Eqs. 20-22: scanner position from >= 3 centre ranges (rho_i = h_i + D_r / 2).

    Subtracting the n-th circle from the i-th gives 2(x_i - x_n) x + 2(y_i - y_n) y =
    x_i^2 - x_n^2 + y_i^2 - y_n^2 + rho_n^2 - rho_i^2, i.e. Eq. 22's sign convention is right
    (b carries ``+rho_n^2 - rho_i^2``); Eq. 22 prints only two rows but there are n - 1.
    """
    p = np.asarray(landmark_xy, float)
    rho = np.asarray(ranges_centre_m, float)
    A = 2.0 * (p[:-1] - p[-1])
    b = (np.sum(p[:-1] ** 2, axis=1) - np.sum(p[-1] ** 2) + rho[-1] ** 2 - rho[:-1] ** 2)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)  # == (A^T A)^-1 A^T b, Eq. 20
    return np.asarray(sol)


def heading_from_bearings(landmark_xy: FloatArray, xy: FloatArray, bearings_rad: FloatArray,
                          weights: FloatArray | None = None) -> float:
    """Eq. 23 as a (weighted) circular mean: the paper's arithmetic mean wraps wrongly near +-pi."""
    d = np.asarray(landmark_xy, float) - np.asarray(xy, float)
    return circular_mean(np.arctan2(d[:, 1], d[:, 0]) - np.asarray(bearings_rad, float), weights)


def paper_pose(obs: Observations) -> FloatArray | None:
    """Eqs. 19-23 per scanner (>= 3 reflectors each), mapped to the base and averaged."""
    poses, counts = [], []
    for name in sorted(set(obs.scanner)):
        sel = np.array([s == name for s in obs.scanner])
        if np.count_nonzero(sel) < 3:
            continue
        o = obs.subset(sel)
        xy = trilaterate_linear(o.landmark_xy_m, o.z[:, 0])
        yaw = heading_from_bearings(o.landmark_xy_m, xy, o.z[:, 1])
        T_map_scanner = np.array([xy[0], xy[1], yaw])
        poses.append(compose(T_map_scanner, inverse(o.T_base_scanner[0])))
        counts.append(len(o))
    if not poses:
        return None
    P, w = np.array(poses), np.array(counts, float)
    return np.array([*(w @ P[:, :2] / w.sum()), circular_mean(P[:, 2], w)])


@dataclass(frozen=True)
class RefineResult:
    T_map_base: FloatArray
    cov: FloatArray  # (J^T W J)^-1, 3x3
    residuals: FloatArray  # (n, 2) measured - predicted (range_m, bearing_rad)
    nis: FloatArray  # (n,) per-observation normalised squared residual
    chi2: float
    iterations: int


def _meas_cov(obs: Observations, T: FloatArray, map_cov: FloatArray | None) -> FloatArray:
    n = len(obs)
    Rm = np.zeros((2 * n, 2 * n))
    for i in range(n):
        Rm[2 * i:2 * i + 2, 2 * i:2 * i + 2] = obs.cov_rb[i]
    if map_cov is not None:  # shared reflectors correlate observations (full covariance)
        _, Jm = jacobians(T, obs.T_base_scanner, obs.landmark_xy_m)
        for i in range(n):
            for j in range(n):
                if obs.landmark_index[i] == obs.landmark_index[j]:
                    S = map_cov[obs.landmark_index[i]]
                    Rm[2 * i:2 * i + 2, 2 * j:2 * j + 2] += Jm[i] @ S @ Jm[j].T
    return Rm


def refine_pose(obs: Observations, T0: FloatArray, *, map_cov: FloatArray | None = None,
                prior: tuple[FloatArray, FloatArray] | None = None, iterations: int = 10,
                tol: float = 1e-9) -> RefineResult:
    """Gauss-Newton over ranges and bearings of all scanners; optional prior (pose, cov) term."""
    T = np.asarray(T0, float).copy()
    n = len(obs)
    it = 0
    for it in range(1, iterations + 1):  # noqa: B007 (read after the loop)
        L = np.linalg.cholesky(np.linalg.inv(_meas_cov(obs, T, map_cov)))  # W = L L^T
        res = obs.z - predict(T, obs.T_base_scanner, obs.landmark_xy_m)
        res[:, 1] = wrap_angle(res[:, 1])
        Jp, _ = jacobians(T, obs.T_base_scanner, obs.landmark_xy_m)
        J, e = L.T @ Jp.reshape(2 * n, 3), L.T @ res.reshape(2 * n)
        H, g = J.T @ J, J.T @ e
        if prior is not None:
            Pi = np.linalg.inv(prior[1])
            dp = np.asarray(prior[0], float) - T
            dp[2] = float(wrap_angle(dp[2]))
            H, g = H + Pi, g + Pi @ dp
        step = np.linalg.solve(H + 1e-12 * np.eye(3), g)
        T = T + step
        T[2] = float(wrap_angle(T[2]))
        if np.linalg.norm(step) < tol:
            break
    Rm = _meas_cov(obs, T, map_cov)
    res = obs.z - predict(T, obs.T_base_scanner, obs.landmark_xy_m)
    res[:, 1] = wrap_angle(res[:, 1])
    Jp, _ = jacobians(T, obs.T_base_scanner, obs.landmark_xy_m)
    Jf = Jp.reshape(2 * n, 3)
    W = np.linalg.inv(Rm)
    H = Jf.T @ W @ Jf
    if prior is not None:
        H = H + np.linalg.inv(prior[1])
    nis = np.array([res[i] @ np.linalg.solve(Rm[2 * i:2 * i + 2, 2 * i:2 * i + 2], res[i])
                    for i in range(n)])
    e = res.reshape(2 * n)
    cov = np.asarray(np.linalg.pinv(H), dtype=float)
    return RefineResult(T_map_base=T, cov=cov, residuals=res, nis=nis, chi2=float(e @ W @ e),
                        iterations=it)
