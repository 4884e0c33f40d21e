"""The covariance of range/bearing observations and the weights made of it, for the pose
refinement (:func:`twin.core.trilateration.refine_pose`): the scanner noise alone (each
observation whitened on its own), or with the map's error folded in through the landmark
Jacobian (observations of one reflector correlated; with the joint map covariance, all of
them), and its inverse by reflector group.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from twin.core.smallmat import inv_sym3

if TYPE_CHECKING:
    from twin.core.trilateration import Observations

FloatArray = NDArray[np.float64]


def inv2(A: FloatArray) -> FloatArray:
    """Batched closed-form inverse of (n, 2, 2) matrices."""
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    out = np.empty_like(A)
    out[:, 0, 0], out[:, 1, 1] = A[:, 1, 1] / det, A[:, 0, 0] / det
    out[:, 0, 1], out[:, 1, 0] = -A[:, 0, 1] / det, -A[:, 1, 0] / det
    return out


def whitener(cov: FloatArray) -> FloatArray:
    """(n, 2, 2) M with M^T M = cov^-1 (inverse Cholesky factor), closed form."""
    c00 = np.sqrt(cov[:, 0, 0])
    c10 = cov[:, 1, 0] / c00
    c11 = np.sqrt(cov[:, 1, 1] - c10 * c10)
    M = np.empty_like(cov)
    M[:, 0, 1] = 0.0
    M[:, 0, 0], M[:, 1, 1] = 1.0 / c00, 1.0 / c11
    M[:, 1, 0] = -c10 / (c00 * c11)
    return M


def shared_mask(obs: Observations, map_cov: FloatArray | None) -> NDArray[np.bool_] | None:
    """(n, n) mask of observations of the same map reflector, None when they are independent."""
    if map_cov is None:
        return None
    li = obs.landmark_index
    same = li[:, None] == li[None, :]
    return same if int(np.count_nonzero(same)) > len(li) else None


def meas_cov_full(obs: Observations, Jm: FloatArray, map_cov: FloatArray,
                   same: NDArray[np.bool_]) -> FloatArray:
    """Full (2n, 2n) covariance: a reflector seen twice correlates both observations."""
    n = len(obs)
    Bm = Jm @ map_cov[obs.landmark_index]  # (n, 2, 2)
    full = np.einsum("iab,jcb->iajc", Bm, Jm) * same[:, None, :, None]
    ii = np.arange(n)
    full[ii, :, ii, :] += obs.cov_rb
    return full.reshape(2 * n, 2 * n)


def inv_by_reflector(R: FloatArray, landmark_index: NDArray[np.intp]) -> FloatArray:
    """Inverse of the full (2n, 2n) measurement covariance one reflector at a time.

    Observations of different reflectors are independent (``meas_cov_full`` is exactly zero
    between them), so R^-1 is block diagonal in the reflector groups: each group's block
    (2k x 2k, k its observations, e.g. 5 scans x 2 scanners) is inverted on its own
    (:func:`inv_or_pinv`, so a singular or non-finite group loses its own weight only).
    O(sum k^3) instead of O(n^3): a station's repeated measurement (n ~ 70) inverted a
    140 x 140 matrix per Gauss-Newton iteration, which a multi-threaded BLAS on a busy host
    turned into a tenth of a second.
    """
    W = np.zeros_like(R)
    li = np.asarray(landmark_index)
    for m in np.unique(li).tolist():
        rows = np.flatnonzero(li == m)
        ix = np.empty(2 * rows.size, dtype=np.intp)
        ix[0::2], ix[1::2] = 2 * rows, 2 * rows + 1
        blk = np.ix_(ix, ix)
        W[blk] = inv_or_pinv(R[blk])
    return W


def meas_cov_joint(obs: Observations, Jm: FloatArray, joint: FloatArray) -> FloatArray:
    """Full (2n, 2n) covariance with the map's joint covariance: every pair of observations is
    correlated through the cross terms of their reflectors' map errors."""
    n = len(obs)
    k = joint.shape[0] // 2
    li = obs.landmark_index
    S = joint.reshape(k, 2, k, 2)[li][:, :, li]  # (n, 2, n, 2)
    full = np.einsum("iab,ibjc,jdc->iajd", Jm, S, Jm)
    ii = np.arange(n)
    full[ii, :, ii, :] += obs.cov_rb
    return full.reshape(2 * n, 2 * n)


def inv_or_pinv(A: FloatArray) -> FloatArray:
    """Inverse of a symmetric matrix; its pseudo-inverse when singular (a zero-variance prior
    or measurement carries no usable weight), NaN/inf entries replaced by zero weight."""
    if not np.all(np.isfinite(A)):
        return np.zeros_like(A)
    try:
        return inv_sym3(A) if A.shape == (3, 3) else np.asarray(np.linalg.inv(A), float)
    except np.linalg.LinAlgError:
        return np.asarray(np.linalg.pinv(A), float)
