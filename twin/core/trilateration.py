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
    J_pose: FloatArray | None = None  # (n, 2, 3) d(range, bearing)/d(pose) at T_map_base


def _residual_jacobians(T: FloatArray, obs: Observations
                        ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residual z - h(T) (bearing wrapped), d h/d pose (n, 2, 3) and d h/d landmark (n, 2, 2):
    ``predict`` and ``jacobians`` fused, one pass over the observations."""
    c, s = np.cos(T[2]), np.sin(T[2])
    b = obs.T_base_scanner
    rbx, rby = c * b[:, 0] - s * b[:, 1], s * b[:, 0] + c * b[:, 1]  # R * b_xy
    dx = obs.landmark_xy_m[:, 0] - T[0] - rbx
    dy = obs.landmark_xy_m[:, 1] - T[1] - rby
    r2 = dx * dx + dy * dy
    r = np.sqrt(r2)
    res = np.empty((dx.shape[0], 2))
    res[:, 0] = obs.z[:, 0] - r
    res[:, 1] = (obs.z[:, 1] - np.arctan2(dy, dx) + T[2] + b[:, 2] + np.pi) % (2 * np.pi) - np.pi
    Jm = np.empty((dx.shape[0], 2, 2))
    Jm[:, 0, 0], Jm[:, 0, 1] = dx / r, dy / r
    Jm[:, 1, 0], Jm[:, 1, 1] = -dy / r2, dx / r2
    Jp = np.empty((dx.shape[0], 2, 3))
    Jp[:, :, :2] = -Jm
    # d(d)/d(yaw) = -S R b = (rby, -rbx)
    Jp[:, :, 2] = Jm[:, :, 0] * rby[:, None] - Jm[:, :, 1] * rbx[:, None]
    Jp[:, 1, 2] -= 1.0
    return res, Jp, Jm


def _inv2(A: FloatArray) -> FloatArray:
    """Batched closed-form inverse of (n, 2, 2) matrices."""
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    out = np.empty_like(A)
    out[:, 0, 0], out[:, 1, 1] = A[:, 1, 1] / det, A[:, 0, 0] / det
    out[:, 0, 1], out[:, 1, 0] = -A[:, 0, 1] / det, -A[:, 1, 0] / det
    return out


def _shared(obs: Observations, map_cov: FloatArray | None) -> NDArray[np.bool_] | None:
    """(n, n) mask of observations of the same map reflector, None when they are independent."""
    if map_cov is None:
        return None
    li = obs.landmark_index
    same = li[:, None] == li[None, :]
    return same if int(np.count_nonzero(same)) > len(li) else None


def _meas_cov_blocks(obs: Observations, Jm: FloatArray, map_cov: FloatArray | None
                     ) -> FloatArray:
    """Diagonal (n, 2, 2) blocks: detection covariance plus the map covariance mapped through
    d h/d landmark."""
    if map_cov is None:
        return obs.cov_rb
    return obs.cov_rb + Jm @ map_cov[obs.landmark_index] @ Jm.transpose(0, 2, 1)


def _meas_cov_full(obs: Observations, Jm: FloatArray, map_cov: FloatArray,
                   same: NDArray[np.bool_]) -> FloatArray:
    """Full (2n, 2n) covariance: a reflector seen twice correlates both observations."""
    n = len(obs)
    B = Jm @ map_cov[obs.landmark_index]  # (n, 2, 2)
    full = np.einsum("iab,jcb->iajc", B, Jm) * same[:, None, :, None]
    full = full.reshape(2 * n, 2 * n)
    ii = np.arange(n)
    full.reshape(n, 2, n, 2)[ii, :, ii, :] += obs.cov_rb
    return full


def _meas_cov(obs: Observations, T: FloatArray, map_cov: FloatArray | None) -> FloatArray:
    n = len(obs)
    _, _, Jm = _residual_jacobians(np.asarray(T, float), obs)
    same = _shared(obs, map_cov)
    if same is not None and map_cov is not None:
        return _meas_cov_full(obs, Jm, map_cov, same)
    Rm = np.zeros((n, 2, n, 2))
    blocks = _meas_cov_blocks(obs, Jm, map_cov)
    ii = np.arange(n)
    Rm[ii, :, ii, :] = blocks
    return Rm.reshape(2 * n, 2 * n)


def refine_pose(obs: Observations, T0: FloatArray, *, map_cov: FloatArray | None = None,
                prior: tuple[FloatArray, FloatArray] | None = None, iterations: int = 10,
                tol: float = 1e-9) -> RefineResult:
    """Gauss-Newton over ranges and bearings of all scanners; optional prior (pose, cov) term.

    Minimises e^T R^-1 e (R the measurement covariance, block diagonal unless a reflector with a
    map covariance is seen twice) plus the prior's Mahalanobis term; returns the pose, its
    covariance (J^T R^-1 J + P^-1)^-1, the residuals and each observation's NIS.
    """
    T = np.asarray(T0, float).copy()
    n = len(obs)
    same = _shared(obs, map_cov)
    Pi = None if prior is None else np.linalg.inv(prior[1])
    it = 0
    converged = False
    res, Jp, Jm = _residual_jacobians(T, obs)
    while True:
        if same is None:
            Wb = _inv2(_meas_cov_blocks(obs, Jm, map_cov))
            WJ = (Wb @ Jp).reshape(2 * n, 3)
            We = np.einsum("nab,nb->na", Wb, res).reshape(2 * n)
        else:
            assert map_cov is not None
            W = np.linalg.inv(_meas_cov_full(obs, Jm, map_cov, same))
            Jf = Jp.reshape(2 * n, 3)
            WJ, We = W @ Jf, W @ res.reshape(2 * n)
        Jf = Jp.reshape(2 * n, 3)
        H = Jf.T @ WJ
        if Pi is not None:
            H = H + Pi
        if converged or it >= iterations:
            break
        g = Jf.T @ We
        if prior is not None and Pi is not None:
            dp = np.asarray(prior[0], float) - T
            dp[2] = (dp[2] + np.pi) % (2 * np.pi) - np.pi
            g = g + Pi @ dp
        step = np.linalg.solve(H + 1e-12 * np.eye(3), g)
        T = T + step
        T[2] = (T[2] + np.pi) % (2 * np.pi) - np.pi
        it += 1
        converged = bool(step @ step < tol * tol)
        res, Jp, Jm = _residual_jacobians(T, obs)
    if same is None:
        blocks = _meas_cov_blocks(obs, Jm, map_cov)
        Wb = _inv2(blocks)
        nis = np.einsum("na,nab,nb->n", res, Wb, res)
        chi2 = float(nis.sum())
    else:
        ii = np.arange(n)
        Rm = _meas_cov_full(obs, Jm, map_cov, same)  # type: ignore[arg-type]
        blocks = Rm.reshape(n, 2, n, 2)[ii, :, ii, :]
        nis = np.einsum("na,nab,nb->n", res, _inv2(blocks), res)
        e = res.reshape(2 * n)
        chi2 = float(e @ We)
    cov = np.asarray(np.linalg.pinv(H), dtype=float)
    return RefineResult(T_map_base=T, cov=cov, residuals=res, nis=nis, chi2=chi2,
                        iterations=it, J_pose=Jp)
