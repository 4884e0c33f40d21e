"""The survey as a least-squares problem (paper Eqs. 4-5, 9, with the gauge of Eq. 7): whitened
distance residuals over the free reflector coordinates, their Jacobian sparse and dense. Used
by the map optimization (:mod:`twin.core.mapping`) and the SLAM back end's survey factors."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from twin.core.survey import Measurement, Survey

FloatArray = NDArray[np.float64]


class DistanceGraph:
    """Whitened distance residuals (Eqs. 4-5, 9) over the free coordinates x (Eq. 7)."""

    def __init__(self, survey: Survey, measurements: Sequence[Measurement] | None = None):
        ms = survey.measurements if measurements is None else tuple(measurements)
        index = {n: i for i, n in enumerate(survey.ids)}
        self.ids = survey.ids
        self.fixed_xy = np.zeros((len(self.ids), 2))
        self.var = np.full(len(self.ids), -1, dtype=np.intp)
        for g, gxy in zip(survey.gauge, survey.gauge_xy, strict=True):
            self.fixed_xy[index[g]] = gxy
        free = [i for i, n in enumerate(self.ids) if n not in survey.gauge]
        self.var[free] = np.arange(len(free))
        self.n_free = len(free)
        ms = tuple(m for m in ms if not (m.a in survey.gauge and m.b in survey.gauge))
        self.measurements = ms
        self.ia = np.array([index[m.a] for m in ms], dtype=np.intp)
        self.ib = np.array([index[m.b] for m in ms], dtype=np.intp)
        self.d = np.array([m.distance_m for m in ms], dtype=float)
        self.s = np.array([m.sigma_m for m in ms], dtype=float)
        # CSR structure: per row [xa, ya, xb, yb] for the free ends only.
        va, vb = self.var[self.ia], self.var[self.ib]
        cols = np.stack([2 * va, 2 * va + 1, 2 * vb, 2 * vb + 1], axis=1)
        self._mask = np.stack([va >= 0, va >= 0, vb >= 0, vb >= 0], axis=1)
        self._indices = cols[self._mask].astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(self._mask.sum(axis=1))]).astype(np.int32)
        self._rows = np.repeat(np.arange(len(ms)), self._mask.sum(axis=1))

    def pack(self, xy_m: FloatArray) -> FloatArray:
        return np.asarray(xy_m, dtype=float)[self.var >= 0].ravel()

    def unpack(self, x: FloatArray) -> FloatArray:
        xy = self.fixed_xy.copy()
        xy[self.var >= 0] = np.asarray(x).reshape(-1, 2)
        return xy

    def _diff(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        xy = self.unpack(x)
        diff = xy[self.ia] - xy[self.ib]
        return diff, np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-12)

    def residuals(self, x: FloatArray) -> FloatArray:
        """e_k = (|p_a - p_b| - d_k) / sigma_k (geometric form of Eq. 5)."""
        _, dist = self._diff(x)
        return np.asarray((dist - self.d) / self.s)

    def jacobian(self, x: FloatArray) -> sp.csr_matrix:
        """de_k/dp_a = (p_a - p_b) / (|p_a - p_b| sigma_k) = -de_k/dp_b (J of Eqs. 10-12)."""
        diff, dist = self._diff(x)
        g = diff / (dist * self.s)[:, None]
        vals = np.concatenate([g, -g], axis=1)[self._mask]
        shape = (len(self.d), 2 * self.n_free)
        return sp.csr_matrix((vals, self._indices, self._indptr), shape=shape)

    def jacobian_dense(self, x: FloatArray) -> FloatArray:
        """:meth:`jacobian` as a dense array (small maps: no sparse-matrix overhead)."""
        diff, dist = self._diff(x)
        g = diff / (dist * self.s)[:, None]
        out = np.zeros((len(self.d), 2 * self.n_free))
        out[self._rows, self._indices] = np.concatenate([g, -g], axis=1)[self._mask]
        return out
