"""Initial reflector positions: the paper's "original" map (Sec. 3.1.1, Eqs. 2-3).

Each reflector from its distances to l1 and l2 (Eq. 2, circle intersection) on the side of
the directed line l1->l2 given by a hint (Eq. 3). Reflectors lacking a gauge distance are
placed incrementally from the best-conditioned pair of placed reflectors, the mirror image
decided by further distances (a generalization for large sites); the errors name the reflector.
Work is linear in the measurements: neighbours and pair distances are arrays built once (no scan
of all pairs), each placement looks at its own neighbours only (1.2 s at 5000 reflectors and
178k distances, 0.4 s at 2000, measured under load by scripts/bench_map.py).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.core.survey import FloatArray, MapError, Measurement, Survey, validate_survey


@dataclass(frozen=True)
class InitialMap:
    """The paper's "original" map: ``xy_m`` rows follow ``ids``; ``anchors[i]`` is the pair
    reflector i was intersected from (None for the gauge)."""

    ids: tuple[str, ...]
    xy_m: FloatArray
    anchors: tuple[tuple[str, str] | None, ...]


def _intersect(pa: Any, pb: Any, da: Any, db: Any) -> tuple[Any, ...]:
    """Eq. 2 for (pairs of) circles: along-baseline x, h^2, baseline b, unit u, left normal n."""
    ab = pb - pa
    b = np.maximum(np.hypot(ab[..., 0], ab[..., 1]), 1e-12)
    u = ab / b[..., None]
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    x = (da**2 - db**2 + b**2) / (2.0 * b)
    return x, da**2 - x**2, b, u, n


def _violates(da: Any, db: Any, b: Any, sig: Any, k: float) -> Any:
    return (np.abs(da - db) > b + k * sig) | (da + db < b - k * sig)


def initial_map(
    survey: Survey,
    sides: Mapping[str, int] | None = None,
    *,
    n_sigma: float = 5.0,
    min_angle_deg: float = 1.0,
    source: str = "survey",
) -> InitialMap:
    """Place every reflector (Eqs. 2-3); ``sides[id]`` = +1 left / -1 right of l1->l2."""
    validate_survey(survey, source)
    ids, (g1, g2) = survey.ids, survey.gauge
    index = {n: i for i, n in enumerate(ids)}
    nbrs: list[dict[int, tuple[float, float]]] = [{} for _ in ids]
    for m in survey.measurements:
        nbrs[index[m.a]][index[m.b]] = (m.distance_m, m.sigma_m)
        nbrs[index[m.b]][index[m.a]] = (m.distance_m, m.sigma_m)
    i1, i2 = index[g1], index[g2]
    for i, name in enumerate(ids):
        if i not in (i1, i2) and len(nbrs[i]) < 2:
            have = ", ".join(ids[j] for j in nbrs[i]) or "none"
            raise MapError(source, name, f"has {len(nbrs[i])} usable distance(s) ({have}); "
                           "needs >= 2 to be placed")
    xy = np.full((len(ids), 2), np.nan)
    xy[i1], xy[i2] = survey.gauge_xy
    placed = np.zeros(len(ids), dtype=bool)
    placed[[i1, i2]] = True
    anchors: list[tuple[str, str] | None] = [None] * len(ids)
    near_line: dict[int, str] = {}
    hints = dict(sides or {})
    for i, name in enumerate(ids):  # Eqs. 2-3: from the gauge distances
        if placed[i] or i1 not in nbrs[i] or i2 not in nbrs[i]:
            continue
        (d1, s1), (d2, s2) = nbrs[i][i1], nbrs[i][i2]
        x, h2, b, u, n = _intersect(xy[i1], xy[i2], np.float64(d1), np.float64(d2))
        if _violates(d1, d2, b, math.hypot(s1, s2), n_sigma):
            raise MapError(source, name, f"distances to {g1} ({d1:.4f} m) and {g2} ({d2:.4f} m) "
                           f"violate the triangle inequality with baseline {b:.4f} m")
        h = math.sqrt(max(float(h2), 0.0))
        elev = max(min(t, math.pi - t) for t in (math.atan2(h, x), math.atan2(h, b - x)))
        sig_h2 = 2.0 * math.hypot(d1 * (b - x) * s1, x * d2 * s2) / b  # std of h^2
        if math.degrees(elev) < min_angle_deg or h2 < 1.5 * sig_h2:  # |h| < ~3 sigma_h
            near_line[i] = (f"is almost on the {g1}-{g2} line (angle {math.degrees(elev):.2f} "
                            f"deg, |y| = {h:.4f} m): its side is ambiguous; measure a distance "
                            "to a reflector off that line")
            continue
        side = hints.get(name, 0)
        if side not in (1, -1):
            continue  # no hint: the general placement below may decide from other distances
        xy[i], placed[i], anchors[i] = xy[i1] + x * u + side * h * n, True, (g1, g2)
    adj = _Adjacency(survey, index)
    count = adj.placed_neighbours(placed)
    heap = [(-int(count[j]), j) for j in range(len(ids)) if not placed[j] and count[j] >= 2]
    heapq.heapify(heap)
    while heap:  # generalization: from any two placed reflectors, best-conditioned pair
        c, j = heapq.heappop(heap)
        if placed[j] or -c != count[j]:
            continue
        got = _place(j, adj, xy, placed, survey, hints.get(ids[j], 0), n_sigma, source)
        if got is None:
            continue  # mirror-ambiguous for now; re-queued when it gets another neighbour
        xy[j], anchors[j], placed[j] = got[0], (ids[got[1]], ids[got[2]]), True
        for q in nbrs[j]:
            if not placed[q]:
                count[q] += 1
                heapq.heappush(heap, (-int(count[q]), q))
    for j in np.flatnonzero(~placed).tolist():
        got_to = [ids[q] for q in nbrs[j] if placed[q]]
        if j in near_line:
            raise MapError(source, ids[j], near_line[j])
        if len(got_to) < 2:
            raise MapError(source, ids[j], f"the measurement graph does not fix it: distances "
                           f"to {len(got_to)} placed reflector(s) ({', '.join(got_to) or 'none'}); "
                           "needs distances to >= 2 placed reflectors")
        raise MapError(source, ids[j], f"distances to {', '.join(got_to)} fix it only up to a "
                       "mirror image; give a side hint or measure a distance to a reflector "
                       "that decides the side")
    return InitialMap(ids=ids, xy_m=xy, anchors=tuple(anchors))


class _Adjacency:
    """Every reflector's measured neighbours as arrays (CSR rows, in measurement order, the
    order of ``nbrs``), and a sorted key table to look up measured pair distances at once."""

    def __init__(self, survey: Survey, index: Mapping[str, int]):
        k = len(survey.ids)
        ia = np.array([index[m.a] for m in survey.measurements], dtype=np.intp)
        ib = np.array([index[m.b] for m in survey.measurements], dtype=np.intp)
        d = np.array([m.distance_m for m in survey.measurements], dtype=float)
        s = np.array([m.sigma_m for m in survey.measurements], dtype=float)
        src, dst = np.concatenate([ia, ib]), np.concatenate([ib, ia])
        d2, s2 = np.tile(d, 2), np.tile(s, 2)
        order = np.lexsort((np.tile(np.arange(len(ia)), 2), src))  # by node, then measurement
        self.dst, self.d, self.s = dst[order], d2[order], s2[order]
        self.src = src[order]
        self.start = np.searchsorted(self.src, np.arange(k + 1))
        keys = src * k + dst
        by_key = np.argsort(keys, kind="stable")
        self.keys, self.key_d, self.key_s = keys[by_key], d2[by_key], s2[by_key]
        self.k = k

    def placed_neighbours(self, placed: NDArray[np.bool_]) -> NDArray[np.intp]:
        return np.bincount(self.src, weights=placed[self.dst], minlength=self.k).astype(np.intp)

    def row(self, j: int) -> slice:
        return slice(int(self.start[j]), int(self.start[j + 1]))

    def pair(self, a: NDArray[np.intp], b: NDArray[np.intp]) -> FloatArray:
        """(len(a), 2) measured (distance, sigma) of the pairs a-b, (nan, 1) if unmeasured."""
        q = a * self.k + b
        pos = np.minimum(np.searchsorted(self.keys, q), len(self.keys) - 1)
        found = self.keys[pos] == q if len(self.keys) else np.zeros(len(q), dtype=bool)
        return np.stack([np.where(found, self.key_d[pos], np.nan),
                         np.where(found, self.key_s[pos], 1.0)], axis=1)


_PAIRS = [np.triu_indices(k, k=1) for k in range(9)]  # the <= 8 best neighbours, pairwise


def _place(
    j: int, adj: _Adjacency, xy: FloatArray, placed: NDArray[np.bool_], survey: Survey,
    hint: int, n_sigma: float, source: str,
) -> tuple[FloatArray, int, int] | None:
    """Position of reflector j from its placed neighbours, or None while mirror-ambiguous."""
    row = adj.row(j)
    on = placed[adj.dst[row]]
    p, d, s = adj.dst[row][on], adj.d[row][on], adj.s[row][on]
    top = np.argsort(s, kind="stable")[:8]
    ia, ib = (top[t] for t in _PAIRS[len(top)])
    x, h2, b, u, n = _intersect(xy[p[ia]], xy[p[ib]], d[ia], d[ib])
    # Triangle inequality on measured distances only (placed positions carry their own errors).
    dpq = adj.pair(p[ia], p[ib])
    sig3 = np.sqrt(s[ia] ** 2 + s[ib] ** 2 + dpq[:, 1] ** 2)
    bad = np.isfinite(dpq[:, 0]) & _violates(d[ia], d[ib], dpq[:, 0], sig3, n_sigma)
    if bad.any():
        k = int(np.argmax(bad))
        pa, pb = survey.ids[p[ia[k]]], survey.ids[p[ib[k]]]
        raise MapError(source, survey.ids[j], f"distances to {pa} ({d[ia[k]]:.4f} m) and {pb} "
                       f"({d[ib[k]]:.4f} m) violate the triangle inequality with the measured "
                       f"{pa}-{pb} distance {dpq[k, 0]:.4f} m")
    h = np.sqrt(np.maximum(h2, 0.0))
    k = int(np.argmax(b * h / (d[ia] * d[ib])))  # largest sine of the intersection angle
    cands = xy[p[ia[k]]] + x[k] * u[k] + np.array([[1.0], [-1.0]]) * h[k] * n[k]
    res = (np.hypot(*(cands[:, None, :] - xy[p][None]).transpose(2, 0, 1)) - d) / s
    chi2 = np.sum(res**2, axis=1)
    (gx1, gy1), (gx2, gy2) = survey.gauge_xy
    left = (gx2 - gx1) * (cands[:, 1] - gy1) - (gy2 - gy1) * (cands[:, 0] - gx1)
    left = left / survey.baseline_m  # signed distance, + left of l1->l2
    if abs(chi2[0] - chi2[1]) > n_sigma**2:
        c = cands[int(np.argmin(chi2))]
    elif hint in (1, -1) and left[0] * left[1] < 0 and np.min(np.abs(left)) > n_sigma * s.max():
        c = cands[int(np.argmax(hint * left))]
    else:
        return None
    if len(p) >= 3:  # refine on (up to 24 of) the placed neighbours: Gauss-Newton steps
        c = _refine(c, xy[p[:24]], d[:24], s[:24])
    return c, int(p[ia[k]]), int(p[ib[k]])


def _refine(c: FloatArray, q: FloatArray, dq: FloatArray, sq: FloatArray,
            steps: int = 3) -> FloatArray:
    """Gauss-Newton on sum(((|c - q_i| - d_i) / s_i)^2): each step solves the 2x2 normal
    equations in closed form (least squares when they are singular: collinear neighbours)."""
    for _ in range(steps):
        diff = c - q
        dist = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-12)
        jac = diff / (dist * sq)[:, None]
        (a00, a01), (_, a11) = (jac.T @ jac).tolist()
        b0, b1 = (jac.T @ ((dist - dq) / sq)).tolist()
        det = a00 * a11 - a01 * a01
        if det > 1e-12 * a00 * a11:
            c = c - np.array([(a11 * b0 - a01 * b1) / det, (a00 * b1 - a01 * b0) / det])
        else:
            a = np.array([[a00, a01], [a01, a11]])
            c = c - np.linalg.lstsq(a, np.array([b0, b1]), rcond=None)[0]
    return c


def unfixable(survey: Survey, measurements: Sequence[Measurement]) -> list[str]:
    """Reflectors an incremental placement (>= 2 placed neighbours each) cannot reach."""
    index = {n: i for i, n in enumerate(survey.ids)}
    nbrs: list[set[int]] = [set() for _ in survey.ids]
    for m in measurements:
        nbrs[index[m.a]].add(index[m.b])
        nbrs[index[m.b]].add(index[m.a])
    placed = {index[g] for g in survey.gauge}
    grew = True
    while grew:
        new = {j for j in range(len(survey.ids)) if j not in placed and len(nbrs[j] & placed) >= 2}
        placed |= new
        grew = bool(new)
    return [n for i, n in enumerate(survey.ids) if i not in placed]
