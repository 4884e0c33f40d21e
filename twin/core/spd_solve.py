"""Solvers for the damped normal equations of Levenberg-Marquardt (paper Eq. 12).

``(J^T W J + lambda D) dx = -J^T W e`` is symmetric positive definite for a fixed map.
:class:`DenseSpdSolver`: LAPACK Cholesky (small maps). :class:`SparseSpdSolver`: large maps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg import lapack
from scipy.sparse.linalg import LinearOperator, cg, splu

FloatArray = NDArray[np.float64]
SINGULAR = "information matrix is singular: the map is not fixed"


class DenseSpdSolver:
    """One LAPACK ``posv`` (Cholesky factor and solve) per step."""

    factorizations = 0

    def solve(self, a: FloatArray, b: FloatArray, lam: float) -> FloatArray:
        _, x, info = lapack.dposv(a, b)
        if info != 0:
            raise np.linalg.LinAlgError(SINGULAR)
        self.factorizations += 1
        return np.asarray(x)


class SparseSpdSolver:
    """Steps of Eq. 12 by PCG, preconditioned by a sparse direct factorization of an earlier
    damped matrix (SuperLU, minimum-degree ordering of A^T + A: fill-reducing; symmetric mode,
    no pivoting, as A is SPD). Near the optimum J^T W J barely changes, so one factorization
    serves several steps in ~6 PCG iterations (measured); it is refreshed when PCG needs more than
    ``refresh_after`` iterations (assumption: a fresh factorization costs ~10-20 of them) or
    the damping grew (a rejected step)."""

    def __init__(self, refresh_after: int = 8):
        self.refresh_after = refresh_after
        self._lu: Any = None
        self._lam = 0.0
        self.factorizations = 0

    def solve(self, a: sp.csr_matrix, b: FloatArray, lam: float) -> FloatArray:
        if self._lu is None or lam > self._lam:
            self._factor(a, lam)
        done = [0]

        def count(_: FloatArray) -> None:
            done[0] += 1

        m = LinearOperator(a.shape, matvec=self._lu.solve, dtype=float)
        x, _ = cg(a, b, x0=self._lu.solve(b), rtol=1e-12, maxiter=200, M=m, callback=count)
        if done[0] > self.refresh_after:
            self._lu = None  # the next step factors the new matrix
        return np.asarray(x)

    def _factor(self, a: sp.csr_matrix, lam: float) -> None:
        try:
            self._lu = splu(a.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options={"SymmetricMode": True})
        except RuntimeError as e:  # SuperLU: "Factor is exactly singular"
            raise np.linalg.LinAlgError(SINGULAR) from e
        self._lam, self.factorizations = lam, self.factorizations + 1
