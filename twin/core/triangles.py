"""The map's triangles for global matching (Eqs. 14-18): features and their index.

A triangle's features are its three sides (each opposite a vertex), its orientation sign and
the angle at its third vertex. Map triangles are indexed once per map in a ``cKDTree`` over
their side lengths, limited to triangles whose sides are all below ``max_side_m``; the matcher
(:mod:`twin.core.matching`) looks its detection triangles up here.

Notes on the paper: Eq. 14/18 compare two sides and the included angle (SAS); we index all three
sides (equivalent, symmetric in the vertex order) and also check Eq. 18's angle. Side lengths alone
cannot tell a triangle from its mirror image, so the vertex orientation must match too. Eq. 18 takes
"the minimum difference" but does not say what happens when several map triangles pass: here every
passing triangle is a hypothesis and the verification decides. A detection triangle is looked up
once with its sorted sides (if some vertex order is within the Chebyshev tolerance of a map
triangle, the sorted sides are too), then all 6 vertex orders are checked against the hits.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: the 6 vertex orders of a triangle
VERTEX_ORDERS = np.array(list(itertools.permutations(range(3))))


@dataclass(frozen=True)
class MatchingConfig:
    side_tol_m: float = 0.3  # Eq. 18 Delta_d
    angle_tol_rad: float = float(np.deg2rad(10.0))  # Eq. 18 Delta_theta
    max_side_m: float = 30.0  # only triangles the scanners can see at once are indexed
    min_height_m: float = 0.3  # skip near-degenerate detection triangles
    max_triangle_points: int = 12  # best detections used to form triangles
    inlier_gate_m: float = 0.2
    pose_gate_m: float = 0.3  # two hypotheses closer than this are the same pose
    pose_gate_rad: float = float(np.deg2rad(5.0))
    ambiguity_factor: float = 3.0
    ambiguity_floor_m: float = 0.01
    min_inliers: int = 3
    max_hypotheses_refined: int = 30
    refine_count_slack: int = 2  # refine hypotheses with at least (best unique inliers - slack)
    max_triangles: int = 60  # upper limit of detection triangles tried by match_global


def triangle_features(P: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(m, 3, 2) ordered triangles -> sides opposite each vertex, orientation sign, angle at v2."""
    f = np.stack([np.linalg.norm(P[:, 1] - P[:, 2], axis=1),
                  np.linalg.norm(P[:, 0] - P[:, 2], axis=1),
                  np.linalg.norm(P[:, 0] - P[:, 1], axis=1)], axis=1)
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    sign = np.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    cosang = (f[:, 0] ** 2 + f[:, 1] ** 2 - f[:, 2] ** 2) / np.maximum(2 * f[:, 0] * f[:, 1], 1e-12)
    return f, sign, np.arccos(np.clip(cosang, -1.0, 1.0))  # Eq. 14's included angle


def _canonical(xy: FloatArray,
               tri: IntArray) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
    """Order each triangle's vertices by ascending length of the opposite side."""
    if tri.shape[0] == 0:
        return tri, np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    f, _, _ = triangle_features(xy[tri])
    tri = np.take_along_axis(tri, np.argsort(f, axis=1, kind="stable"), axis=1)
    f, sign, ang = triangle_features(xy[tri])
    return tri, f, sign, ang


def map_triangles(xy: FloatArray, max_side_m: float | None) -> IntArray:
    """Index triples i < j < m of map reflectors (lexicographic order) whose sides are all at
    most ``max_side_m``; all C(k, 3) when ``max_side_m`` is None (brute force)."""
    k = xy.shape[0]
    if max_side_m is None:
        return np.array(list(itertools.combinations(range(k), 3)), dtype=np.intp).reshape(-1, 3)
    pairs = cKDTree(xy).query_pairs(max_side_m, output_type="ndarray").astype(np.intp)
    if pairs.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.intp)
    pairs = np.sort(pairs, axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    keys = pairs[:, 0] * k + pairs[:, 1]  # sorted edge keys
    starts = np.searchsorted(pairs[:, 0], np.arange(k + 1))
    out = []
    for i in range(k):
        nb = pairs[starts[i]:starts[i + 1], 1]  # upper neighbours of i, ascending
        if nb.size < 2:
            continue
        a, b = np.triu_indices(nb.size, 1)
        q = nb[a] * k + nb[b]
        pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
        hit = keys[pos] == q
        if hit.any():
            out.append(np.stack([np.full(int(hit.sum()), i), nb[a[hit]], nb[b[hit]]], axis=1))
    if not out:
        return np.zeros((0, 3), dtype=np.intp)
    return np.concatenate(out).astype(np.intp)


class TriangleIndex:
    """Triangle features of a map, built once; ``brute_force`` keeps all C(k,3) without a tree."""

    def __init__(self, map_xy: FloatArray, cfg: MatchingConfig, *, brute_force: bool = False):
        self.map_xy = np.asarray(map_xy, float)
        self.cfg = cfg
        self.brute_force = brute_force
        tri = map_triangles(self.map_xy, None if brute_force else cfg.max_side_m)
        self.tri, self.feat, self.sign, self.angle = _canonical(self.map_xy, tri)
        self.tree = None if brute_force or len(self.tri) == 0 else cKDTree(self.feat)
        self.point_tree = cKDTree(self.map_xy)

    @classmethod
    def from_triangles(cls, map_xy: FloatArray, cfg: MatchingConfig,
                       triangles: IntArray) -> TriangleIndex:
        """Brute-force (no tree) index over the given triples only, e.g. a random sample of
        C(k, 3) to time brute-force enumeration on maps too large to enumerate."""
        self = cls.__new__(cls)
        self.map_xy = np.asarray(map_xy, float)
        self.cfg = cfg
        self.brute_force = True
        self.tri, self.feat, self.sign, self.angle = _canonical(
            self.map_xy, np.asarray(triangles, dtype=np.intp).reshape(-1, 3))
        self.tree = None
        self.point_tree = cKDTree(self.map_xy)
        return self

    def query(self, f: FloatArray) -> list[IntArray]:
        """Rows whose sides are all within ``side_tol_m`` of ``f`` (q, 3) (Chebyshev ball)."""
        tol = self.cfg.side_tol_m
        if len(self.tri) == 0:
            return [np.zeros(0, dtype=np.intp) for _ in range(len(f))]
        if self.tree is not None:
            return [np.asarray(h, dtype=np.intp)
                    for h in self.tree.query_ball_point(f, tol, p=np.inf)]
        out = []
        step = max(1, 4_000_000 // max(1, len(f)))  # bounded memory on large brute-force maps
        for q in np.asarray(f, float).reshape(-1, 3):
            hits = [s + np.flatnonzero(np.all(np.abs(self.feat[s:s + step] - q) <= tol, axis=1))
                    for s in range(0, len(self.tri), step)]
            out.append(np.concatenate(hits).astype(np.intp))
        return out

    def candidates(self, f: FloatArray, sign: FloatArray, ang: FloatArray) -> list[IntArray]:
        """Map triangle rows passing Eq. 18 (all sides within side_tol, angle within angle_tol)."""
        return [np.sort(h[(self.sign[h] == sign[q]) &
                          (np.abs(self.angle[h] - ang[q]) <= self.cfg.angle_tol_rad)])
                for q, h in enumerate(self.query(f))]
