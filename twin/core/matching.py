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

The map's triangle features and their index: :mod:`twin.core.triangles`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.core.hypotheses import kabsch_2d as kabsch_2d  # users import it from here
from twin.core.hypotheses import score_hypotheses, verify_hypothesis
from twin.core.triangles import (
    VERTEX_ORDERS,
    FloatArray,
    IntArray,
    MatchingConfig,
    TriangleIndex,
    triangle_features,
)
from twin.core.triangles import map_triangles as map_triangles  # its home before the split


@dataclass(frozen=True)
class MatchResult:
    status: Literal["ok", "ambiguous", "none"]
    T_map_base: FloatArray  # NaN unless status == "ok"
    pairs: tuple[tuple[int, int], ...]  # (detection index, map index)
    rms_m: float
    n_hypotheses: int
    alternatives: tuple[tuple[float, float, float, int, float], ...] = ()  # (x, y, yaw, n, rms)
    n_triangles: int = 0  # detection triangles looked up in the index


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
    f, _, _ = triangle_features(pts[tri])
    hits = index.query(np.sort(f, axis=1))
    sizes = np.array([len(h) for h in hits])
    if sizes.sum() == 0:
        return np.zeros((0, 3))
    rows = np.concatenate(hits)
    t_of = np.repeat(np.arange(len(tri)), sizes)
    det = tri[t_of][:, VERTEX_ORDERS]  # (h, 6, 3) detection vertex orders
    fd, sd, ad = triangle_features(pts[det.reshape(-1, 3)])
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
        Th, pairs, rms = verify_hypothesis(T[h], pts, index, cfg.inlier_gate_m)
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
    f, _, _ = triangle_features(pts[triples])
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
            c, s = score_hypotheses(T, pts, index)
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
    det = np.take_along_axis(np.repeat(triples, 6, axis=0),
                             np.tile(VERTEX_ORDERS, (len(triples), 1)), 1)
    f, sign, ang = triangle_features(pts[det])
    usable, _ = _usable(f, pts[det], cfg)
    cands = index.candidates(f[usable], sign[usable], ang[usable])
    det_rows = np.repeat(det[usable], [len(c) for c in cands], axis=0)
    map_rows = index.tri[np.concatenate(cands)] if cands else np.zeros((0, 3), dtype=np.intp)
    if len(det_rows) == 0:
        return MatchResult("none", np.full(3, np.nan), (), np.inf, 0)
    T = kabsch_2d(pts[det_rows], index.map_xy[map_rows])
    count, sse = score_hypotheses(T, pts, index)
    return _decide(T, count, sse, pts, index, int(usable.sum()))


def _same(a: FloatArray, b: FloatArray, cfg: MatchingConfig) -> bool:
    return bool(np.hypot(a[0] - b[0], a[1] - b[1]) <= cfg.pose_gate_m and
                abs(float(wrap_angle(a[2] - b[2]))) <= cfg.pose_gate_rad)
