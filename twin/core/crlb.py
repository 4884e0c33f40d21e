"""Cramer-Rao lower bound and GDOP of the base pose for a set of visible reflectors.

Same measurement model as the estimator (``trilateration.predict``): range and bearing to each
reflector centre from each scanner, scanner extrinsics applied. Gaussian independent noise, so
the Fisher information is ``J^T R^-1 J`` (optionally with the map covariance folded into R
per observation, which ignores correlations of a reflector seen by both scanners).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twin.core.footprint import footprint_blocks
from twin.core.geometry import compose, inverse, transform_points
from twin.core.robot_dims import FOOTPRINT_M
from twin.core.scan import ScannerExtrinsics
from twin.core.smallmat import eigvalsh_sym2, eigvalsh_sym3_min, inv_sym3
from twin.core.trilateration import jacobians

FloatArray = NDArray[np.float64]


def fisher_information(T_map_base: ArrayLike, T_base_scanner: FloatArray, landmark_xy: FloatArray,
                       sigma_range_m: ArrayLike, sigma_bearing_rad: ArrayLike,
                       landmark_cov: FloatArray | None = None) -> FloatArray:
    """3x3 Fisher information of (x, y, yaw); sigmas are scalars or (n,) arrays."""
    n = landmark_xy.shape[0]
    if n == 0:
        return np.zeros((3, 3))
    Jp, Jm = jacobians(np.asarray(T_map_base, float), T_base_scanner, landmark_xy)
    sr = np.broadcast_to(np.asarray(sigma_range_m, float), (n,))
    sb = np.broadcast_to(np.asarray(sigma_bearing_rad, float), (n,))
    info = np.zeros((3, 3))
    for i in range(n):
        R = np.diag([sr[i] ** 2, sb[i] ** 2])
        if landmark_cov is not None:
            R = R + Jm[i] @ landmark_cov[i] @ Jm[i].T
        info += Jp[i].T @ np.linalg.solve(R, Jp[i])
    return info


def crlb(T_map_base: ArrayLike, T_base_scanner: FloatArray, landmark_xy: FloatArray,
         sigma_range_m: ArrayLike, sigma_bearing_rad: ArrayLike,
         landmark_cov: FloatArray | None = None) -> FloatArray:
    """3x3 lower bound on the pose covariance; inf-filled when the pose is unobservable."""
    info = fisher_information(T_map_base, T_base_scanner, landmark_xy, sigma_range_m,
                              sigma_bearing_rad, landmark_cov)
    if np.linalg.matrix_rank(info, tol=1e-9 * max(1.0, float(np.abs(info).max()))) < 3:
        return np.full((3, 3), np.inf)
    return np.asarray(np.linalg.inv(info))


def gdop(T_map_base: ArrayLike, T_base_scanner: FloatArray, landmark_xy: FloatArray) -> float:
    """Position GDOP from unit-variance ranges: sqrt(trace of the xy block of (H^T H)^-1).

    Classical range-only definition (bearings would mix units); heading is kept in the
    state so a scanner offset from the base is accounted for. inf if unobservable.
    """
    if landmark_xy.shape[0] < 2:
        return float("inf")
    Jp, _ = jacobians(np.asarray(T_map_base, float), T_base_scanner, landmark_xy)
    return gdop_from_jacobian(Jp)


def gdop_from_jacobian(J_pose: FloatArray) -> float:
    """:func:`gdop` from the (n, 2, 3) d(range, bearing)/d(pose) Jacobian already at hand."""
    if J_pose.shape[0] < 2:
        return float("inf")
    H = J_pose[:, 0, :]
    HtH = H.T @ H
    if eigvalsh_sym3_min(HtH) <= 1e-9:  # symmetric PSD: rank test on the eigenvalues
        # position-only GDOP when heading is not observable from ranges alone (one scanner)
        if eigvalsh_sym2(HtH)[0] <= 1e-9:
            return float("inf")
        (a, b), (_, d) = HtH[:2, :2].tolist()
        return math.sqrt((a + d) / (a * d - b * b))  # trace of the 2x2 inverse
    try:
        Ci = inv_sym3(HtH)
    except np.linalg.LinAlgError:  # singular (or not finite) geometry: no dilution bound
        return float("inf")
    v = float(Ci[0, 0] + Ci[1, 1])
    return math.sqrt(v) if v >= 0.0 and math.isfinite(v) else float("inf")


def visible_observations(T_map_base: ArrayLike, extrinsics: Sequence[ScannerExtrinsics],
                         landmark_xy: FloatArray, *, min_range_m: float = 0.2,
                         max_range_m: float = 30.0,
                         chassis_m: tuple[float, float] | None = FOOTPRINT_M,
                         chassis_inset_m: float = 0.02) -> tuple[FloatArray, NDArray[np.intp]]:
    """(T_base_scanner (n, 3), landmark index (n,)) of reflectors each scanner can see.

    Only range limits and the robot's own chassis rectangle occlude; reflectors do not occlude
    each other (the sweep tool may pass its own visibility instead).
    """
    T = np.asarray(T_map_base, float)
    pts_base = transform_points(inverse(T), landmark_xy)
    rows: list[tuple[float, float, float]] = []
    idx: list[int] = []
    for e in extrinsics:
        s_xy = np.asarray(e.T_base_scanner[:2], float)
        T_map_scanner = compose(T, e.T_base_scanner)
        r = np.linalg.norm(transform_points(inverse(T_map_scanner), landmark_xy), axis=1)
        for m in np.flatnonzero((r >= min_range_m) & (r <= max_range_m)):
            if chassis_m is not None and footprint_blocks(
                    s_xy, pts_base[m][None], (chassis_m[0] / 2, chassis_m[1] / 2),
                    margin_m=-chassis_inset_m, pocket_m=0.0)[0]:
                continue
            rows.append(e.T_base_scanner)
            idx.append(int(m))
    return np.array(rows, float).reshape(-1, 3), np.array(idx, dtype=np.intp)
