"""Closed-form 2x2 and 3x3 symmetric matrix helpers for the per-scan hot path.

On matrices this small ``numpy.linalg`` spends 5-15 us per call in its generic wrapper (type
checks, error-state contexts, LAPACK dispatch) for a few dozen flops; a tracking update calls it
several times. These work on Python floats, are exact up to rounding for well-conditioned
input and are checked against ``numpy.linalg`` in ``tests/test_smallmat.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def inv_sym3(A: FloatArray) -> FloatArray:
    """Inverse of a symmetric 3x3 matrix by its adjugate; ``LinAlgError`` when singular."""
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if det == 0.0 or not math.isfinite(det):
        raise np.linalg.LinAlgError("singular 3x3 matrix")
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    k = 1.0 / det
    return np.array([[c00 * k, c01 * k, c02 * k],
                     [c01 * k, c11 * k, c12 * k],
                     [c02 * k, c12 * k, c22 * k]])


def solve_sym3(A: FloatArray, b: FloatArray, ridge: float = 0.0) -> FloatArray:
    """``(A + ridge I) x = b`` for a symmetric 3x3 ``A`` by its adjugate, on Python floats;
    ``LinAlgError`` when singular or not finite."""
    (a, b01, c), (_, d, e), (_, _, f) = A.tolist()
    a, d, f = a + ridge, d + ridge, f + ridge
    c00, c01, c02 = d * f - e * e, c * e - b01 * f, b01 * e - c * d
    det = a * c00 + b01 * c01 + c * c02
    g0, g1, g2 = b.tolist()
    if det == 0.0 or not math.isfinite(det + g0 + g1 + g2):
        raise np.linalg.LinAlgError("singular or non-finite 3x3 system")
    c11, c12, c22 = a * f - c * c, b01 * c - a * e, a * d - b01 * b01
    k = 1.0 / det
    return np.array([(c00 * g0 + c01 * g1 + c02 * g2) * k,
                     (c01 * g0 + c11 * g1 + c12 * g2) * k,
                     (c02 * g0 + c12 * g1 + c22 * g2) * k])


def eigvalsh_sym2(A: FloatArray) -> tuple[float, float]:
    """(smallest, largest) eigenvalue of the symmetric 2x2 matrix ``A[:2, :2]``."""
    (a, b), (_, d) = A[:2, :2].tolist()
    m, r = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    return m - r, m + r


def eigvalsh_sym3_min(A: FloatArray) -> float:
    """Smallest eigenvalue of a symmetric 3x3 matrix.

    Trigonometric closed form; near a repeated eigenvalue its error grows to ~sqrt(eps) of the
    matrix scale, so a result within 1e-6 of the scale of zero (a rank test's range) is
    recomputed by LAPACK.
    """
    (a, b, c), (_, d, e), (_, _, f) = A.tolist()
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 == 0.0:
        return min(a, d, f)
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    # B = (A - q I) / p; r = det(B) / 2 in [-1, 1]
    ba, bd, bf = (a - q) / p, (d - q) / p, (f - q) / p
    bb, bc, be = b / p, c / p, e / p
    r = 0.5 * (ba * (bd * bf - be * be) - bb * (bb * bf - be * bc) + bc * (bb * be - bd * bc))
    phi = math.acos(max(-1.0, min(1.0, r))) / 3.0
    lam = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    if abs(lam) <= 1e-6 * (abs(a) + abs(d) + abs(f) + 2.0 * math.sqrt(p1)):
        return float(np.linalg.eigvalsh(A)[0])
    return lam
