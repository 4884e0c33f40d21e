"""The two centre estimators of reflector detection (:mod:`twin.core.detection`), run on
all clusters of all scans at once: Eq. 19's range model and the known-radius circle fit.

A cluster is a run of flagged beams; :class:`ClusterIndex` says where each starts in the
concatenated beam arrays, which cluster each beam belongs to and how many beams it has.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
CArray = NDArray[Any]  # complex128: planar points as x + iy


@dataclass(frozen=True)
class ClusterIndex:
    starts: IntArray  # (c,) first beam of each cluster
    cluster_of_beam: IntArray  # (n,) cluster of each beam
    size: IntArray  # (c,) beams per cluster


def angle_of(z: CArray) -> FloatArray:
    """``np.angle`` without its Python wrapper (the same arctan2 of the same parts)."""
    return np.arctan2(z.imag, z.real)


def range_model(rr: FloatArray, rel: FloatArray, width: FloatArray, spacing: FloatArray,
                idx: ClusterIndex, u0: CArray, R: float, sigma: float | FloatArray
                ) -> tuple[CArray, FloatArray, FloatArray]:
    """Eq. 19 model: h = surface range of the central beams, centre at h + D_r / 2 along the
    mean bearing; returns centres, their ranges and (range, bearing) covariances."""
    st, cid, size = idx.starts, idx.cluster_of_beam, idx.size
    absrel = np.abs(rel)
    central = absrel <= np.maximum(width / 6.0, 0.5 * spacing)[cid]
    n_central = np.add.reduceat(central, st)
    if not n_central.all():  # a missing beam right at the centre: the nearest beams instead
        closest = absrel == np.minimum.reduceat(absrel, st)[cid]
        central = central | ((n_central == 0)[cid] & closest)
        n_central = np.add.reduceat(central, st)
    rc = np.add.reduceat(np.where(central, rr, 0.0), st) / n_central + R
    cov_rb = np.zeros((st.size, 2, 2))
    cov_rb[:, 0, 0] = sigma**2 / n_central
    cov_rb[:, 1, 1] = spacing**2 / 24.0 + (sigma / rc) ** 2 / size
    return rc * u0, rc, cov_rb


def fit_circles(P: CArray, U: CArray, idx: ClusterIndex, c0: CArray, radius: float,
                sigma: float | FloatArray, min_range: FloatArray, *, iters: int, tol_m: float
                ) -> tuple[NDArray[np.bool_], CArray, FloatArray]:
    """Known-radius circle fits of all clusters at once, min sum (|p - c| - R)^2 per cluster.

    ``P`` hit points and ``U`` beam directions (complex, scanner frame). Newton iterations
    (quadratic convergence; Gauss-Newton converges only linearly on a short arc) with the
    2x2 systems solved in complex form: a symmetric H = a I + M(b), M(b) = [[Re b, Im b],
    [Im b, -Re b]], acts as ``a z + b conj(z)``. Returns (usable mask, centres, covariance of
    (range, bearing) of each centre); a fit is unusable when its normal matrix is
    ill-conditioned, it collapsed behind the arc or it left its start by more than the diameter
    (then the caller keeps the range model).
    """
    st, cid, size = idx.starts, idx.cluster_of_beam, idx.size
    c = c0.copy()
    X = np.empty((P.size, 3), dtype=complex)
    single = size < 2
    any_single = bool(single.any())
    half_n: FloatArray = 0.5 * size.astype(float)
    for _ in range(max(1, iters)):
        d = c[cid] - P
        nrm = np.abs(d)
        J = d / nrm
        res = nrm - radius
        q = res / nrm  # Newton term: d^2 |p - c| / dc^2 = (I - J J^T) / |p - c|
        X[:, 0] = q
        X[:, 1] = (1.0 - q) * (J * J)
        X[:, 2] = J * res
        s = np.add.reduceat(X, st, axis=0)
        # H = sum (1 - q) J J^T + q I = a I + M(b), a = sum (1 - q) / 2 + sum q
        a = half_n + 0.5 * s[:, 0].real
        b = 0.5 * s[:, 1]
        ab = np.abs(b)
        if not (a > ab).all():  # not positive definite: damp (Levenberg)
            a = np.where(a > ab, a, ab + half_n)
        g = s[:, 2]
        step = (b * g.conj() - a * g) / (a * a - ab * ab)  # H step = -g
        if any_single:
            step[single] = 0.0
        c += step
        if np.abs(step).max() < tol_m:
            break
    # sandwich covariance in the (radial, tangential) frame of each centre: a range error sigma
    # along beam u moves the residual by sigma * (u . J); cov = A^-1 B A^-1 with A = sum J J^T,
    # B = sum w J J^T
    rng = np.abs(c)
    d = c[cid] - P
    J = d / np.abs(d)
    Jr = J * (c.conj() / rng)[cid]
    w = sigma**2 * (U.conj() * J).real ** 2  # (u . J)^2 does not depend on the frame
    X = X[:, :3]
    JJ = Jr * Jr
    X[:, 0] = JJ
    X[:, 1] = w
    X[:, 2] = w * JJ
    s = np.add.reduceat(X, st, axis=0)
    a = half_n  # A = a I + M(b), A^-1 = (a I - M(b)) / (a^2 - |b|^2)
    b = 0.5 * s[:, 0]
    ab = np.abs(b)
    ab2 = ab * ab
    det = a * a - ab2
    ok = (size >= 2) & (a - ab > 1e-8 * (a + ab))  # cond(J^T J) = (a + |b|) / (a - |b|) < 1e8
    # det^2 cov = (a I - M(b)) (b0 I + M(b1)) (a I - M(b)) = c I + M(z) in closed form, with
    # M(u) M(v) acting as multiplication by u conj(v): c = b0 (a^2 + |b|^2) - 2 a Re(b conj(b1)),
    # z = a^2 b1 - 2 a b0 b + b^2 conj(b1) (tests/test_detection.py checks it against matrices)
    b0, b1 = 0.5 * s[:, 1].real, 0.5 * s[:, 2]
    bb1 = b * b1.conj()
    cc = b0 * (a * a + ab2) - 2.0 * a * bb1.real
    z = a * a * b1 - 2.0 * a * b0 * b + b * bb1
    k = 1.0 / np.where(ok, det, 1.0) ** 2  # 1 / det^2
    kt = k / rng  # tangential m -> bearing rad
    cov = np.empty((c.size, 2, 2))  # (range, bearing)
    cov[:, 0, 0] = (cc + z.real) * k
    cov[:, 0, 1] = cov[:, 1, 0] = z.imag * kt
    cov[:, 1, 1] = (cc - z.real) * kt / rng
    # a centre behind the arc (fit collapsed onto the wrong side) is not plausible
    use = ok & (rng >= min_range) & (np.abs(c - c0) < 2 * radius) & np.isfinite(rng)
    return use, c, cov
