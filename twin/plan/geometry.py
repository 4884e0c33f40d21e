"""Geometry of a chosen layout at many poses at once, and its matching margin (plain numpy).

GDOP and CRLB use the estimator's measurement model (:mod:`twin.core.crlb`): range and bearing
from each scanner (extrinsics ``T_base_scanner``) to each visible reflector centre, state
(x, y, yaw). Per pose the rows of every (scanner, visible reflector) pair are summed into
``H^T H`` (ranges, unit variance: GDOP) and the Fisher information ``J^T R^-1 J`` (ranges and
bearings, Eqs. 19-23's noise), batched over poses; tests check both against the single-pose
functions of :mod:`twin.core.crlb`.

Matching margin: the map triangles the matcher indexes (:class:`twin.core.matching.
TriangleIndex`, sides up to ``max_side_m``) must be pairwise farther apart in feature space
than Eq. 18's tolerances (sides within ``side_tol_m`` AND included angle within
``angle_tol_rad`` AND the same orientation = confusable), and no triangle may match itself in
another vertex order (near-equilateral). The margin is the smallest normalised distance
``max(|side diff|_inf / side_tol, |angle diff| / angle_tol)`` over same-orientation pairs:
above 1 the layout's triangles can never be confused.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from twin.core.matching import MatchingConfig, TriangleIndex

FloatArray = NDArray[np.float64]
_EPS = 1e-9  # the rank tolerance of twin.core.crlb.gdop_from_jacobian


def jacobian_rows(T_world_base: FloatArray, T_base_scanner: FloatArray, xy: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """Range rows h and bearing rows g, each (P, S, m, 3): d(range|bearing)/d(x, y, yaw)."""
    T = np.asarray(T_world_base, float).reshape(-1, 3)
    c, s = np.cos(T[:, 2]), np.sin(T[:, 2])
    tx, ty = T_base_scanner[:, 0], T_base_scanner[:, 1]
    ox = c[:, None] * tx[None] - s[:, None] * ty[None]  # scanner offset in world (P, S)
    oy = s[:, None] * tx[None] + c[:, None] * ty[None]
    qx, qy = T[:, 0, None] + ox, T[:, 1, None] + oy
    dx = xy[None, None, :, 0] - qx[..., None]  # (P, S, m)
    dy = xy[None, None, :, 1] - qy[..., None]
    r2 = np.maximum(dx * dx + dy * dy, 1e-18)
    r = np.sqrt(r2)
    # dq/dyaw = (-oy, ox)
    h = np.stack([-dx / r, -dy / r, (dx * oy[..., None] - dy * ox[..., None]) / r], axis=-1)
    gb = np.stack([dy / r2, -dx / r2,
                   (-dy * oy[..., None] - dx * ox[..., None]) / r2 - 1.0], axis=-1)
    return h, gb


def _pos_trace_inv(M: FloatArray) -> FloatArray:
    """trace of the xy block of inv(M) per pose; position-only 2x2 when M is singular (as
    :func:`twin.core.crlb.gdop_from_jacobian`), inf when that is singular too."""
    out = np.full(len(M), np.inf)
    ev = np.linalg.eigvalsh(M)
    full = ev[:, 0] > _EPS
    if full.any():
        inv = np.linalg.inv(M[full])
        out[full] = inv[:, 0, 0] + inv[:, 1, 1]
    a, b, d = M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]
    det = a * d - b * b
    ev2 = 0.5 * (a + d) - np.sqrt(np.maximum(0.25 * (a - d) ** 2 + b * b, 0.0))
    part = ~full & (ev2 > _EPS)
    out[part] = (a[part] + d[part]) / det[part]
    return out


def batch_gdop(T_world_base: FloatArray, T_base_scanner: FloatArray, xy: FloatArray,
               visible: NDArray[np.bool_]) -> FloatArray:
    """(P,) position GDOP of the visible (P, S, m) rows; inf with fewer than two rows."""
    h, _ = jacobian_rows(T_world_base, T_base_scanner, xy)
    w = visible.astype(float)[..., None, None]
    HtH = (w * h[..., :, None] * h[..., None, :]).sum(axis=(1, 2))
    out = np.sqrt(_pos_trace_inv(HtH))
    out[visible.sum(axis=(1, 2)) < 2] = np.inf
    return out


def batch_crlb_sigma(T_world_base: FloatArray, T_base_scanner: FloatArray, xy: FloatArray,
                     visible: NDArray[np.bool_], sigma_range_m: float,
                     sigma_bearing_rad: float, landmark_cov: FloatArray | None = None
                     ) -> FloatArray:
    """(P,) sqrt(C_xx + C_yy) of the CRLB; inf where the pose is unobservable (rank < 3).

    ``landmark_cov`` (m, 2, 2): map covariances folded into each observation's noise, as
    :func:`twin.core.crlb.fisher_information` does (correlations ignored)."""
    h, g = jacobian_rows(T_world_base, T_base_scanner, xy)
    J = np.stack([h, g], axis=-2)  # (P, S, m, 2, 3)
    R = np.zeros(J.shape[:-2] + (2, 2))
    R[..., 0, 0] = sigma_range_m**2
    R[..., 1, 1] = sigma_bearing_rad**2
    if landmark_cov is not None:
        Jm = -J[..., :2]  # d(range, bearing)/d(landmark xy) = -d/d(scanner xy)
        R = R + Jm @ landmark_cov[None, None] @ np.swapaxes(Jm, -1, -2)
    a, b, d = R[..., 0, 0], R[..., 0, 1], R[..., 1, 1]
    det = a * d - b * b
    Ri = np.stack([np.stack([d, -b], -1), np.stack([-b, a], -1)], -2) / det[..., None, None]
    w = visible.astype(float)[..., None, None]
    F = (w * (np.swapaxes(J, -1, -2) @ Ri @ J)).sum(axis=(1, 2))
    out = np.full(len(F), np.inf)
    scale = np.maximum(1.0, np.abs(F).max(axis=(1, 2)))
    ok = np.linalg.eigvalsh(F)[:, 0] > 1e-9 * scale
    if ok.any():
        C = np.linalg.inv(F[ok])
        out[ok] = np.sqrt(np.maximum(C[:, 0, 0] + C[:, 1, 1], 0.0))
    return out


def triangle_conflicts(xy: FloatArray, cfg: MatchingConfig) -> list[tuple[int, ...]]:
    """Index triples of reflectors involved in confusable triangles: for each conflicting pair
    the union of both triangles' vertices; a self-symmetric triangle alone."""
    if len(xy) < 3:
        return []
    idx = TriangleIndex(np.asarray(xy, float), cfg)
    out: list[tuple[int, ...]] = []
    hits = idx.candidates(idx.feat, idx.sign, idx.angle)
    for t, h in enumerate(hits):
        for u in h[h > t]:
            out.append(tuple(sorted(set(idx.tri[t].tolist()) | set(idx.tri[u].tolist()))))
    P = idx.map_xy[idx.tri]  # (T, 3, 2) canonical vertex order
    for perm in itertools.permutations(range(3)):
        if perm == (0, 1, 2):
            continue
        Q = P[:, list(perm)]
        f = np.stack([np.linalg.norm(Q[:, 1] - Q[:, 2], axis=1),
                      np.linalg.norm(Q[:, 0] - Q[:, 2], axis=1),
                      np.linalg.norm(Q[:, 0] - Q[:, 1], axis=1)], axis=1)
        e1, e2 = Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]
        sign = np.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        cosang = (f[:, 0] ** 2 + f[:, 1] ** 2 - f[:, 2] ** 2) / np.maximum(
            2 * f[:, 0] * f[:, 1], 1e-12)
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        same = (np.all(np.abs(f - idx.feat) <= cfg.side_tol_m, axis=1) & (sign == idx.sign)
                & (np.abs(ang - idx.angle) <= cfg.angle_tol_rad))
        out += [tuple(int(i) for i in idx.tri[t]) for t in np.flatnonzero(same)]
    return out


def matching_margin(xy: FloatArray, cfg: MatchingConfig, reach: float = 3.0) -> float:
    """Smallest normalised feature distance of two same-orientation triangles (see the module
    docstring); ``reach`` when no pair comes closer than ``reach`` tolerances."""
    if len(xy) < 4:
        return reach
    idx = TriangleIndex(np.asarray(xy, float), cfg)
    if len(idx.tri) < 2:
        return reach
    pairs = cKDTree(idx.feat).query_pairs(reach * cfg.side_tol_m, p=np.inf,
                                          output_type="ndarray")
    best = reach
    for a, b in pairs:
        if idx.sign[a] != idx.sign[b]:
            continue
        d_side = float(np.abs(idx.feat[a] - idx.feat[b]).max()) / max(cfg.side_tol_m, 1e-12)
        d_ang = abs(float(idx.angle[a] - idx.angle[b])) / max(cfg.angle_tol_rad, 1e-12)
        best = min(best, max(d_side, d_ang))
    return best
