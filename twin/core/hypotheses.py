"""Pose hypotheses of global matching checked against every detection: the rigid fit of
point sets (Kabsch, no scale), the inlier count and error of many hypotheses at once, and the
refit of one on its unique inliers (each map reflector used once, by its closest detection).
The map side is the :class:`~twin.core.triangles.TriangleIndex` (its ``point_tree``)."""

from __future__ import annotations

import numpy as np

from twin.core.geometry import transform_points_many
from twin.core.triangles import FloatArray, IntArray, TriangleIndex


def kabsch_2d(P: FloatArray, Q: FloatArray) -> FloatArray:
    """Batch rigid fit Q ~ R P + t for (c, m, 2) point sets; returns (c, 3) poses (x, y, yaw)."""
    pc, qc = P.mean(axis=1), Q.mean(axis=1)
    p, q = P - pc[:, None], Q - qc[:, None]
    yaw = np.arctan2(np.sum(p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0], axis=1),
                     np.sum(p[..., 0] * q[..., 0] + p[..., 1] * q[..., 1], axis=1))
    c, s = np.cos(yaw), np.sin(yaw)
    t = qc - np.stack([c * pc[:, 0] - s * pc[:, 1], s * pc[:, 0] + c * pc[:, 1]], axis=1)
    return np.concatenate([t, yaw[:, None]], axis=1)


def _unique_pairs(d: FloatArray, j: IntArray, gate: float) -> list[tuple[int, int]]:
    """Nearest-neighbour pairs within gate, each map reflector used once (closest detection)."""
    best: dict[int, tuple[float, int]] = {}
    for i in np.flatnonzero(d <= gate):
        if int(j[i]) not in best or d[i] < best[int(j[i])][0]:
            best[int(j[i])] = (float(d[i]), int(i))
    return sorted((i, m) for m, (_, i) in best.items())


def verify_hypothesis(T: FloatArray, pts: FloatArray, index: TriangleIndex,
            gate: float) -> tuple[FloatArray, list[tuple[int, int]], float]:
    """Refit on all unique inliers twice; returns pose, pairs, rms."""
    pairs: list[tuple[int, int]] = []
    for _ in range(2):
        d, j = index.point_tree.query(transform_points_many(T[None], pts)[0])
        pairs = _unique_pairs(d, j, gate)
        if len(pairs) < 3:
            break
        di, mi = np.array(pairs).T
        T = kabsch_2d(pts[di][None], index.map_xy[mi][None])[0]
    if not pairs:
        return T, pairs, np.inf
    di, mi = np.array(pairs).T
    r = np.linalg.norm(transform_points_many(T[None], pts[di])[0] - index.map_xy[mi], axis=1)
    return T, pairs, float(np.sqrt(np.mean(r**2)))


def score_hypotheses(T: FloatArray, pts: FloatArray,
                     index: TriangleIndex) -> tuple[IntArray, FloatArray]:
    """Inlier count and inlier SSE of every hypothesis: all detections against the map tree."""
    gate = index.cfg.inlier_gate_m
    count = np.empty(len(T), dtype=np.intp)
    sse = np.empty(len(T))
    for s in range(0, len(T), 20000):  # vectorised verification of all hypotheses
        d, _ = index.point_tree.query(transform_points_many(T[s:s + 20000], pts),
                                      distance_upper_bound=gate * (1 + 1e-9) + 1e-12)
        inl = d <= gate
        count[s:s + 20000] = inl.sum(axis=1)
        sse[s:s + 20000] = np.where(inl, d**2, 0.0).sum(axis=1)
    return count, sse
