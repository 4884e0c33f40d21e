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


class JointWeights:
    """Products with ``R^-1`` for ``R`` of :func:`meas_cov_joint`, never forming it.

    ``R = D + G S G^T``: D block diagonal (each observation's ``cov_rb``), G (2n, 2m) the
    landmark Jacobians placed at their reflector's columns, S (2m, 2m) the joint map
    covariance of the m reflectors seen (PSD, zero in the gauge's rows). Woodbury in its
    push-through form, valid for a singular S: ``R^-1 = D^-1 - D^-1 G C G^T D^-1`` with ``C =
    S (I + K S)^-1``, ``K = G^T D^-1 G``. Cost O(n m + m^3) per product instead of the dense
    inverse's O(n^3): a station's repeated measurement sees tens of reflectors (the FZK-Haus
    at 1440 beams: 90 s a fix, almost all in the dense inverses of its fault-mode subsets).
    """

    def __init__(self, obs: Observations, Jm: FloatArray, joint: FloatArray) -> None:
        uniq, self.group = np.unique(obs.landmark_index, return_inverse=True)
        self.m = int(uniq.size)
        cols = (2 * uniq[:, None] + np.arange(2)).ravel()
        self.S = joint[np.ix_(cols, cols)]
        self.Jm = Jm
        self.Dinv = inv2(obs.cov_rb)
        blk = np.einsum("iba,ibc,icd->iad", Jm, self.Dinv, Jm)  # Jm^T D^-1 Jm
        K4 = np.zeros((self.m, self.m, 2, 2))
        np.add.at(K4, (self.group, self.group), blk)
        K = K4.transpose(0, 2, 1, 3).reshape(2 * self.m, 2 * self.m)
        A = np.eye(2 * self.m) + K @ self.S
        self.C = np.linalg.solve(A.T, self.S.T).T  # S A^-1 (S symmetric)
        self.cov_rb = obs.cov_rb

    def _gt_dinv(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(D^-1 X as (n, 2, p), G^T D^-1 X as (2m, p)) for X (2n, p)."""
        n = self.Dinv.shape[0]
        DX = self.Dinv @ X.reshape(n, 2, -1)
        per = np.einsum("iba,ibp->iap", self.Jm, DX)
        out = np.zeros((self.m, 2, per.shape[2]))
        np.add.at(out, self.group, per)
        return DX, out.reshape(2 * self.m, -1)

    def quad(self, X: FloatArray, Y: FloatArray) -> FloatArray:
        """``X^T R^-1 Y`` for X (2n, p), Y (2n, q): (p, q)."""
        n = self.Dinv.shape[0]
        _, GX = self._gt_dinv(X)
        DY, GY = self._gt_dinv(Y)
        direct = np.einsum("iap,iaq->pq", X.reshape(n, 2, -1), DY)
        return np.asarray(direct - GX.T @ self.C @ GY, dtype=np.float64)

    def diagonal_blocks(self) -> FloatArray:
        """(n, 2, 2) each observation's own block of R."""
        Sd = self.S.reshape(self.m, 2, self.m, 2)[self.group, :, self.group, :]
        return np.asarray(self.cov_rb + np.einsum("iab,ibc,idc->iad", self.Jm, Sd, self.Jm),
                          dtype=np.float64)


def inv_or_pinv(A: FloatArray) -> FloatArray:
    """Inverse of a symmetric matrix; its pseudo-inverse when singular (a zero-variance prior
    or measurement carries no usable weight), NaN/inf entries replaced by zero weight."""
    if not np.all(np.isfinite(A)):
        return np.zeros_like(A)
    try:
        return inv_sym3(A) if A.shape == (3, 3) else np.asarray(np.linalg.inv(A), float)
    except np.linalg.LinAlgError:
        return np.asarray(np.linalg.pinv(A), float)
