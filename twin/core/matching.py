"""Data association: global triangle matching (Eqs. 14-18) and gated tracking association.

Global matching works on detection centres already in the BASE frame (both scanners merged through
their extrinsics). Map triangles are indexed once per map in a ``cKDTree`` over their side lengths,
limited to triangles whose sides are all below ``max_side_m``. Each candidate correspondence gives a
rigid 2D transform (Kabsch, no scale) that is VERIFIED against all other detections (nearest map
reflector from a ``cKDTree`` over the map xy); the hypothesis with most inliers and lowest residual
wins, and two distinct poses that fit equally well give ``"ambiguous"``.

Which detection triangles are tried (:func:`match_global`): like the paper (3 or 4 detected
reflectors), only a few. Triangles of the best detections (``quality``, e.g. hit counts) are
ranked by their smallest height (well spread) and taken vertex-disjoint first. Matching stops
once ``o + 1`` vertex-disjoint triangles were tried, ``o`` = detections the best hypothesis leaves
unexplained: any hypothesis explaining as many detections leaves at most ``o`` out, so one of the
tried triangles lies entirely among its inliers and its pose is among the candidates already
verified (for inliers within ``side_tol_m / 2`` of their reflectors, far beyond the scanner
noise). With every detection explained (o = 0) one triangle settles it: a second, distinct pose
explaining everything would have been found too. :func:`match_global_exhaustive` is the
reference that tries every triangle of the nearest ``max_triangle_points`` detections.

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
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from twin.core.geometry import transform_points_many, wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
_PERMS = np.array(list(itertools.permutations(range(3))))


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


@dataclass(frozen=True)
class MatchResult:
    status: Literal["ok", "ambiguous", "none"]
    T_map_base: FloatArray  # NaN unless status == "ok"
    pairs: tuple[tuple[int, int], ...]  # (detection index, map index)
    rms_m: float
    n_hypotheses: int
    alternatives: tuple[tuple[float, float, float, int, float], ...] = ()  # (x, y, yaw, n, rms)
    n_triangles: int = 0  # detection triangles looked up in the index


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


def _verify(T: FloatArray, pts: FloatArray, index: TriangleIndex,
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


def _score(T: FloatArray, pts: FloatArray, index: TriangleIndex) -> tuple[IntArray, FloatArray]:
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


def _usable(f: FloatArray, P: FloatArray, cfg: MatchingConfig) -> tuple[NDArray[np.bool_],
                                                                        FloatArray]:
    """Eq. 18 pre-filter of detection triangles: every side visible at once, not degenerate;
    also returns each triangle's smallest height (its spread)."""
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    area2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    fmax = f.max(axis=1)
    height = area2 / np.maximum(fmax, 1e-12)
    return (fmax <= cfg.max_side_m) & (height >= cfg.min_height_m), height


def _hypotheses(pts: FloatArray, tri: IntArray, index: TriangleIndex) -> FloatArray:
    """(h, 3) poses of every (vertex order, map triangle) pair passing Eq. 18 for the detection
    triangles ``tri`` (t, 3): one index lookup per triangle, 6 vertex orders checked on the hits."""
    cfg = index.cfg
    f, _, _ = _features(pts[tri])
    hits = index.query(np.sort(f, axis=1))
    sizes = np.array([len(h) for h in hits])
    if sizes.sum() == 0:
        return np.zeros((0, 3))
    rows = np.concatenate(hits)
    t_of = np.repeat(np.arange(len(tri)), sizes)
    det = tri[t_of][:, _PERMS]  # (h, 6, 3) detection vertex orders
    fd, sd, ad = _features(pts[det.reshape(-1, 3)])
    fd, sd, ad = fd.reshape(-1, 6, 3), sd.reshape(-1, 6), ad.reshape(-1, 6)
    ok = (np.all(np.abs(fd - index.feat[rows][:, None, :]) <= cfg.side_tol_m, axis=2)
          & (sd == index.sign[rows][:, None])
          & (np.abs(ad - index.angle[rows][:, None]) <= cfg.angle_tol_rad))
    h, p = np.nonzero(ok)
    if h.size == 0:
        return np.zeros((0, 3))
    return kabsch_2d(pts[det[h, p]], index.map_xy[index.tri[rows[h]]])


def _decide(T: FloatArray, count: IntArray, sse: FloatArray, pts: FloatArray,
            index: TriangleIndex, n_tri: int) -> MatchResult:
    """Refine the best distinct hypotheses on their unique inliers; ok / ambiguous / none."""
    cfg = index.cfg
    nan3 = np.full(3, np.nan)
    if len(T) == 0:
        return MatchResult("none", nan3, (), np.inf, 0, n_triangles=n_tri)
    rank = np.lexsort((T[:, 2], T[:, 1], T[:, 0], sse, -count))
    hyps: list[tuple[FloatArray, list[tuple[int, int]], float]] = []
    best_unique = 0
    for h in rank:
        if (count[h] < cfg.min_inliers or len(hyps) >= cfg.max_hypotheses_refined
                or count[h] < best_unique - cfg.refine_count_slack):
            break
        if any(_same(T[h], g[0], cfg) for g in hyps):
            continue
        Th, pairs, rms = _verify(T[h], pts, index, cfg.inlier_gate_m)
        if len(pairs) >= cfg.min_inliers and not any(_same(Th, g[0], cfg) for g in hyps):
            hyps.append((Th, pairs, rms))
            best_unique = max(best_unique, len(pairs))
    if not hyps:
        return MatchResult("none", nan3, (), np.inf, len(T), n_triangles=n_tri)
    hyps.sort(key=lambda g: (-len(g[1]), g[2], tuple(g[0])))
    alts = tuple((float(g[0][0]), float(g[0][1]), float(g[0][2]), len(g[1]), g[2])
                 for g in hyps[:5])
    best = hyps[0]
    limit = cfg.ambiguity_factor * max(best[2], cfg.ambiguity_floor_m)
    if any(len(g[1]) == len(best[1]) and g[2] <= limit for g in hyps[1:]):
        return MatchResult("ambiguous", nan3, (), best[2], len(T), alts, n_tri)
    return MatchResult("ok", best[0], tuple(best[1]), best[2], len(T), alts, n_tri)


def _triangle_order(pts: FloatArray, pool: IntArray,
                    cfg: MatchingConfig) -> tuple[IntArray, int]:
    """Usable triangles of the ``pool`` detections: vertex-disjoint ones first (greedy, widest
    first), then the others by decreasing smallest height. Returns (t, 3) and the disjoint count."""
    triples = np.array(list(itertools.combinations(np.sort(pool), 3)), dtype=np.intp)
    triples = triples.reshape(-1, 3)
    if len(triples) == 0:
        return triples, 0
    f, _, _ = _features(pts[triples])
    usable, height = _usable(f, pts[triples], cfg)
    triples, height = triples[usable], height[usable]
    order = np.argsort(-height, kind="stable")
    triples = triples[order]
    taken = np.zeros(len(triples), dtype=bool)
    used: set[int] = set()
    for i, t in enumerate(triples.tolist()):
        if not used.intersection(t):
            taken[i] = True
            used.update(t)
    return np.concatenate([triples[taken], triples[~taken]]), int(taken.sum())


def match_global(points_base: FloatArray, index: TriangleIndex,
                 quality: FloatArray | None = None) -> MatchResult:
    """Global relocalization from (n, 2) detection centres in the base frame.

    ``quality`` (n,) ranks the detections that may form triangles (e.g. their hit counts); by
    default the nearest ones. See the module docstring for which triangles are tried and when
    matching stops.
    """
    cfg = index.cfg
    pts = np.asarray(points_base, float).reshape(-1, 2)
    n = len(pts)
    q = -np.linalg.norm(pts, axis=1) if quality is None else np.asarray(quality, float)
    pool = np.argsort(-q, kind="stable")[:cfg.max_triangle_points]
    tris, n_disjoint = _triangle_order(pts, pool, cfg)
    Ts, counts, sses = [], [], []
    best = 0
    tried = 0
    for t in tris[:cfg.max_triangles]:
        T = _hypotheses(pts, t[None], index)
        tried += 1
        if len(T):
            c, s = _score(T, pts, index)
            Ts.append(T)
            counts.append(c)
            sses.append(s)
            best = max(best, int(c.max()))
        if best >= cfg.min_inliers and tried <= n_disjoint and tried >= n - best + 1:
            break
    if not Ts:
        return MatchResult("none", np.full(3, np.nan), (), np.inf, 0, n_triangles=tried)
    return _decide(np.concatenate(Ts), np.concatenate(counts), np.concatenate(sses), pts, index,
                   tried)


def match_global_exhaustive(points_base: FloatArray, index: TriangleIndex) -> MatchResult:
    """Reference: every triangle (all 6 vertex orders) of the nearest ``max_triangle_points``
    detections against the index, all hypotheses verified. With ``TriangleIndex(...,
    brute_force=True)`` this is brute-force triangle enumeration (Eqs. 14-18 as printed)."""
    cfg = index.cfg
    pts = np.asarray(points_base, float).reshape(-1, 2)
    order = np.argsort(np.linalg.norm(pts, axis=1), kind="stable")[:cfg.max_triangle_points]
    triples = np.array(list(itertools.combinations(np.sort(order), 3)), dtype=np.intp)
    triples = triples.reshape(-1, 3)
    if len(triples) == 0:
        return MatchResult("none", np.full(3, np.nan), (), np.inf, 0)
    det = np.take_along_axis(np.repeat(triples, 6, axis=0), np.tile(_PERMS, (len(triples), 1)), 1)
    f, sign, ang = _features(pts[det])
    usable, _ = _usable(f, pts[det], cfg)
    cands = index.candidates(f[usable], sign[usable], ang[usable])
    det_rows = np.repeat(det[usable], [len(c) for c in cands], axis=0)
    map_rows = index.tri[np.concatenate(cands)] if cands else np.zeros((0, 3), dtype=np.intp)
    if len(det_rows) == 0:
        return MatchResult("none", np.full(3, np.nan), (), np.inf, 0)
    T = kabsch_2d(pts[det_rows], index.map_xy[map_rows])
    count, sse = _score(T, pts, index)
    return _decide(T, count, sse, pts, index, int(usable.sum()))


def _same(a: FloatArray, b: FloatArray, cfg: MatchingConfig) -> bool:
    return bool(np.hypot(a[0] - b[0], a[1] - b[1]) <= cfg.pose_gate_m and
                abs(float(wrap_angle(a[2] - b[2]))) <= cfg.pose_gate_rad)


def mahalanobis_costs(points_base: FloatArray, cov_base: FloatArray, T_map_base: FloatArray,
                      P: FloatArray, map_xy: FloatArray,
                      map_cov: FloatArray | None = None) -> FloatArray:
    """(n, k) squared Mahalanobis distance of each detection to each map reflector predicted
    in the base frame, with the pose covariance ``P`` and optional map covariances."""
    c, s = np.cos(T_map_base[2]), np.sin(T_map_base[2])
    dx, dy = map_xy[:, 0] - T_map_base[0], map_xy[:, 1] - T_map_base[1]
    px, py = c * dx + s * dy, -s * dx + c * dy  # R^T (m - t): the reflector in the base frame
    k = map_xy.shape[0]
    H = np.empty((k, 2, 3))  # d(prediction)/d(x, y, yaw)
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = -c, -s, py
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = s, -c, -px
    S0 = H @ P @ H.transpose(0, 2, 1)
    if map_cov is not None:
        Rt = np.array([[c, s], [-s, c]])
        S0 = S0 + Rt @ map_cov @ Rt.T
    S = S0[None] + cov_base[:, None]  # (n, k, 2, 2)
    nx = points_base[:, 0, None] - px[None]
    ny = points_base[:, 1, None] - py[None]
    a, b, d = S[..., 0, 0], S[..., 0, 1] + S[..., 1, 0], S[..., 1, 1]
    return (d * nx * nx - b * nx * ny + a * ny * ny) / (a * d - 0.25 * b * b)


def associate_tracking(points_base: FloatArray, cov_base: FloatArray, T_map_base: FloatArray,
                       P: FloatArray, map_xy: FloatArray, gate_chi2: float,
                       map_cov: FloatArray | None = None,
                       groups: NDArray[np.intp] | None = None) -> list[tuple[int, int]]:
    """Gated nearest neighbour on the Mahalanobis distance, unique assignment (Hungarian).

    A map reflector is used at most once per group (one group = one scan); the same reflector
    seen by both scanners, or in repeated scans, is kept once per scan. When every detection
    gates to at most one reflector and no reflector twice, that is the assignment already.
    """
    n, k = len(points_base), len(map_xy)
    if n == 0 or k == 0:
        return []
    cost = mahalanobis_costs(np.asarray(points_base, float), np.asarray(cov_base, float),
                             np.asarray(T_map_base, float), np.asarray(P, float), map_xy, map_cov)
    gated = cost <= gate_chi2
    g = np.zeros(n, dtype=np.intp) if groups is None else np.asarray(groups, dtype=np.intp)
    n_gated = gated.sum(axis=1)
    col = np.argmax(gated, axis=1)
    if int(n_gated.max()) <= 1:
        rows1 = np.flatnonzero(n_gated)
        cols1 = col[rows1].tolist()
        if len(set(zip(g[rows1].tolist(), cols1, strict=True))) == len(cols1):
            return list(zip(rows1.tolist(), cols1, strict=True))
    out: list[tuple[int, int]] = []
    for grp in np.unique(g):
        rows_g = np.flatnonzero((g == grp) & (n_gated > 0))
        if rows_g.size == 0:
            continue
        cols_g = np.flatnonzero(gated[rows_g].any(axis=0))
        sub = cost[np.ix_(rows_g, cols_g)]
        rows, cols = linear_sum_assignment(np.where(sub <= gate_chi2, sub, 1e9))
        out += [(int(rows_g[r]), int(cols_g[c])) for r, c in zip(rows, cols, strict=True)
                if sub[r, c] <= gate_chi2]
    return sorted(out)
