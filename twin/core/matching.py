"""Data association: global triangle matching (Eqs. 14-18) and gated tracking association.

Global matching works on detection centres already in the BASE frame (both scanners merged through
their extrinsics). Map triangles are indexed once per map in a ``cKDTree`` over their side lengths,
limited to triangles whose sides are all below ``max_side_m``. Each candidate correspondence gives a
rigid 2D transform (Kabsch, no scale) that is VERIFIED against all other detections; the hypothesis
with most inliers and lowest residual wins, and two distinct poses that fit equally well give
``"ambiguous"``.

Notes on the paper: Eq. 14/18 compare two sides and the included angle (SAS); we index all three
sides (equivalent, symmetric in the vertex order) and also check Eq. 18's angle. Side lengths alone
cannot tell a triangle from its mirror image, so the vertex orientation must match too. Eq. 18 takes
"the minimum difference" but does not say what happens when several map triangles pass: here every
passing triangle is a hypothesis and the verification decides.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from twin.core.geometry import rot2, wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
_PERMS = np.array(list(itertools.permutations(range(3))))


@dataclass(frozen=True)
class MatchingConfig:
    side_tol_m: float = 0.3  # Eq. 18 Delta_d
    angle_tol_rad: float = float(np.deg2rad(10.0))  # Eq. 18 Delta_theta
    max_side_m: float = 30.0  # only triangles the scanners can see at once are indexed
    min_height_m: float = 0.3  # skip near-degenerate detection triangles
    max_triangle_points: int = 12  # nearest detections used to form triangles
    inlier_gate_m: float = 0.2
    pose_gate_m: float = 0.3  # two hypotheses closer than this are the same pose
    pose_gate_rad: float = float(np.deg2rad(5.0))
    ambiguity_factor: float = 3.0
    ambiguity_floor_m: float = 0.01
    min_inliers: int = 3
    max_hypotheses_refined: int = 30


def _features(P: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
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
    f, _, _ = _features(xy[tri])
    tri = np.take_along_axis(tri, np.argsort(f, axis=1, kind="stable"), axis=1)
    f, sign, ang = _features(xy[tri])
    return tri, f, sign, ang


def map_triangles(xy: FloatArray, max_side_m: float | None) -> IntArray:
    """Index triples of map reflectors; all C(k, 3) when ``max_side_m`` is None (brute force)."""
    k = xy.shape[0]
    if max_side_m is None:
        return np.array(list(itertools.combinations(range(k), 3)), dtype=np.intp).reshape(-1, 3)
    nbrs: list[set[int]] = [set() for _ in range(k)]
    for i, j in cKDTree(xy).query_pairs(max_side_m):
        nbrs[min(i, j)].add(max(i, j))
    out = [(i, j, m) for i in range(k) for j in nbrs[i] for m in nbrs[i] & nbrs[j] if m > j]
    return np.array(out, dtype=np.intp).reshape(-1, 3)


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

    def candidates(self, f: FloatArray, sign: FloatArray, ang: FloatArray) -> list[IntArray]:
        """Map triangle rows passing Eq. 18 (all sides within side_tol, angle within angle_tol)."""
        tol = self.cfg.side_tol_m
        if len(self.tri) == 0:
            return [np.zeros(0, dtype=np.intp) for _ in range(len(f))]
        if self.tree is not None:
            balls = self.tree.query_ball_point(f, tol, p=np.inf)  # Chebyshev: every side
            hits = [np.asarray(h, dtype=np.intp) for h in balls]
        else:
            ok = np.all(np.abs(self.feat[None, :, :] - f[:, None, :]) <= tol, axis=2)
            hits = [np.flatnonzero(row) for row in ok]
        return [np.sort(h[(self.sign[h] == sign[q]) &
                          (np.abs(self.angle[h] - ang[q]) <= self.cfg.angle_tol_rad)])
                for q, h in enumerate(hits)]


@dataclass(frozen=True)
class MatchResult:
    status: Literal["ok", "ambiguous", "none"]
    T_map_base: FloatArray  # NaN unless status == "ok"
    pairs: tuple[tuple[int, int], ...]  # (detection index, map index)
    rms_m: float
    n_hypotheses: int
    alternatives: tuple[tuple[float, float, float, int, float], ...] = ()  # (x, y, yaw, n, rms)


def kabsch_2d(P: FloatArray, Q: FloatArray) -> FloatArray:
    """Batch rigid fit Q ~ R P + t for (c, m, 2) point sets; returns (c, 3) poses (x, y, yaw)."""
    pc, qc = P.mean(axis=1), Q.mean(axis=1)
    p, q = P - pc[:, None], Q - qc[:, None]
    yaw = np.arctan2(np.sum(p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0], axis=1),
                     np.sum(p[..., 0] * q[..., 0] + p[..., 1] * q[..., 1], axis=1))
    c, s = np.cos(yaw), np.sin(yaw)
    t = qc - np.stack([c * pc[:, 0] - s * pc[:, 1], s * pc[:, 0] + c * pc[:, 1]], axis=1)
    return np.concatenate([t, yaw[:, None]], axis=1)


def _transform(T: FloatArray, pts: FloatArray) -> FloatArray:
    """(c, 3) poses applied to (n, 2) points -> (c, n, 2)."""
    c, s = np.cos(T[:, 2])[:, None], np.sin(T[:, 2])[:, None]
    return np.stack([c * pts[:, 0] - s * pts[:, 1] + T[:, :1],
                     s * pts[:, 0] + c * pts[:, 1] + T[:, 1:2]], axis=2)


def _unique_pairs(d: FloatArray, j: IntArray, gate: float) -> list[tuple[int, int]]:
    """Nearest-neighbour pairs within gate, each map reflector used once (closest detection)."""
    best: dict[int, tuple[float, int]] = {}
    for i in np.flatnonzero(d <= gate):
        if int(j[i]) not in best or d[i] < best[int(j[i])][0]:
            best[int(j[i])] = (float(d[i]), int(i))
    return sorted((i, m) for m, (_, i) in best.items())


def _verify(T: FloatArray, pts: FloatArray, index: TriangleIndex,
            gate: float) -> tuple[FloatArray, list[tuple[int, int]], float]:
    """Refit on all unique inliers twice; returns pose, pairs, rms."""
    pairs: list[tuple[int, int]] = []
    for _ in range(2):
        d, j = index.point_tree.query(_transform(T[None], pts)[0])
        pairs = _unique_pairs(d, j, gate)
        if len(pairs) < 3:
            break
        di, mi = np.array(pairs).T
        T = kabsch_2d(pts[di][None], index.map_xy[mi][None])[0]
    if not pairs:
        return T, pairs, np.inf
    di, mi = np.array(pairs).T
    r = np.linalg.norm(_transform(T[None], pts[di])[0] - index.map_xy[mi], axis=1)
    return T, pairs, float(np.sqrt(np.mean(r**2)))


def match_global(points_base: FloatArray, index: TriangleIndex) -> MatchResult:
    """Global relocalization from (n, 2) detection centres in the base frame."""
    cfg = index.cfg
    pts = np.asarray(points_base, float).reshape(-1, 2)
    nan3 = np.full(3, np.nan)
    order = np.argsort(np.linalg.norm(pts, axis=1), kind="stable")[:cfg.max_triangle_points]
    triples = np.array(list(itertools.combinations(np.sort(order), 3)), dtype=np.intp)
    triples = triples.reshape(-1, 3)
    if len(triples) == 0:
        return MatchResult("none", nan3, (), np.inf, 0)
    det = np.take_along_axis(np.repeat(triples, 6, axis=0), np.tile(_PERMS, (len(triples), 1)), 1)
    f, sign, ang = _features(pts[det])
    e1, e2 = pts[det[:, 1]] - pts[det[:, 0]], pts[det[:, 2]] - pts[det[:, 0]]
    area2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    usable = (f.max(axis=1) <= cfg.max_side_m) & (area2 / f.max(axis=1) >= cfg.min_height_m)
    cands = index.candidates(f[usable], sign[usable], ang[usable])
    det_rows = np.repeat(det[usable], [len(c) for c in cands], axis=0)
    map_rows = index.tri[np.concatenate(cands)] if cands else np.zeros((0, 3), dtype=np.intp)
    if len(det_rows) == 0:
        return MatchResult("none", nan3, (), np.inf, 0)
    T = kabsch_2d(pts[det_rows], index.map_xy[map_rows])
    count = np.empty(len(T), dtype=np.intp)
    sse = np.empty(len(T))
    for s in range(0, len(T), 20000):  # vectorised verification of all hypotheses
        d, _ = index.point_tree.query(_transform(T[s:s + 20000], pts))
        inl = d <= cfg.inlier_gate_m
        count[s:s + 20000] = inl.sum(axis=1)
        sse[s:s + 20000] = np.where(inl, d**2, 0.0).sum(axis=1)
    rank = np.lexsort((T[:, 2], T[:, 1], T[:, 0], sse, -count))
    hyps: list[tuple[FloatArray, list[tuple[int, int]], float]] = []
    for h in rank:
        if count[h] < cfg.min_inliers or len(hyps) >= cfg.max_hypotheses_refined:
            break
        if any(_same(T[h], g[0], cfg) for g in hyps):
            continue
        Th, pairs, rms = _verify(T[h], pts, index, cfg.inlier_gate_m)
        if len(pairs) >= cfg.min_inliers and not any(_same(Th, g[0], cfg) for g in hyps):
            hyps.append((Th, pairs, rms))
    if not hyps:
        return MatchResult("none", nan3, (), np.inf, len(T))
    hyps.sort(key=lambda g: (-len(g[1]), g[2], tuple(g[0])))
    alts = tuple((float(g[0][0]), float(g[0][1]), float(g[0][2]), len(g[1]), g[2])
                 for g in hyps[:5])
    best = hyps[0]
    limit = cfg.ambiguity_factor * max(best[2], cfg.ambiguity_floor_m)
    if any(len(g[1]) == len(best[1]) and g[2] <= limit for g in hyps[1:]):
        return MatchResult("ambiguous", nan3, (), best[2], len(T), alts)
    return MatchResult("ok", best[0], tuple(best[1]), best[2], len(T), alts)


def _same(a: FloatArray, b: FloatArray, cfg: MatchingConfig) -> bool:
    return bool(np.hypot(a[0] - b[0], a[1] - b[1]) <= cfg.pose_gate_m and
                abs(float(wrap_angle(a[2] - b[2]))) <= cfg.pose_gate_rad)


def associate_tracking(points_base: FloatArray, cov_base: FloatArray, T_map_base: FloatArray,
                       P: FloatArray, map_xy: FloatArray, gate_chi2: float,
                       map_cov: FloatArray | None = None,
                       groups: NDArray[np.intp] | None = None) -> list[tuple[int, int]]:
    """Gated nearest neighbour on the Mahalanobis distance, unique assignment (Hungarian).

    A map reflector is used at most once per group (one group = one scan); the same reflector
    seen by both scanners, or in repeated scans, is kept once per scan.
    """
    n, k = len(points_base), len(map_xy)
    if n == 0 or k == 0:
        return []
    Rt = rot2(float(T_map_base[2])).T
    dRt = np.array([[-np.sin(T_map_base[2]), np.cos(T_map_base[2])],
                    [-np.cos(T_map_base[2]), -np.sin(T_map_base[2])]])
    cost = np.full((n, k), np.inf)
    for m in range(k):
        dm = map_xy[m] - T_map_base[:2]
        H = np.concatenate([-Rt, (dRt @ dm)[:, None]], axis=1)
        S0 = H @ P @ H.T + (0.0 if map_cov is None else Rt @ map_cov[m] @ Rt.T)
        nu = points_base - Rt @ dm
        S = S0[None] + cov_base
        cost[:, m] = np.einsum("ni,ni->n", nu, np.linalg.solve(S, nu[..., None])[..., 0])
    g = np.zeros(n, dtype=np.intp) if groups is None else np.asarray(groups, dtype=np.intp)
    out: list[tuple[int, int]] = []
    for grp in np.unique(g):
        rows_g = np.flatnonzero(g == grp)
        sub = cost[rows_g]
        rows, cols = linear_sum_assignment(np.where(sub <= gate_chi2, sub, 1e9))
        out += [(int(rows_g[r]), int(c)) for r, c in zip(rows, cols, strict=True)
                if sub[r, c] <= gate_chi2]
    return sorted(out)
