"""Plan geometry of a wall's body: its footprint hull in the wall's own (s, n) frame.

A wall body (any solid: a box, a mitred trapezoid, a polygon) seen from above is reduced to
the convex hull of its vertices. In the frame of its axis (s along, n to the left) the
centreline is the line n = (n_min + n_max) / 2 and its printable length is where that line
runs inside the hull: for a mitred corner this is the mid-length of the two faces, which is
how BIM tools measure a wall's ``Length`` (Qto_WallBaseQuantities).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

FloatArray = NDArray[np.float64]


def hull_polygon(points_xy: FloatArray) -> FloatArray:
    """Convex hull (k, 2) of plan points, counter-clockwise."""
    pts = np.unique(np.round(np.asarray(points_xy, float), 9), axis=0)
    try:
        return np.asarray(pts[ConvexHull(pts).vertices])
    except (QhullError, ValueError):
        raise ValueError("a body with an area in plan (its vertices are collinear)") from None


def line_span(poly_sn: FloatArray, n_line: float) -> tuple[float, float]:
    """[s_min, s_max] where the line n = n_line runs inside a convex polygon (s, n)."""
    s_hits = []
    k = len(poly_sn)
    for i in range(k):
        (s0, n0), (s1, n1) = poly_sn[i], poly_sn[(i + 1) % k]
        if (n0 - n_line) * (n1 - n_line) <= 0 and n0 != n1:
            s_hits.append(s0 + (n_line - n0) * (s1 - s0) / (n1 - n0))
    if not s_hits:
        raise ValueError("a centreline inside the body")
    return min(s_hits), max(s_hits)


def min_area_rectangle(points_xy: FloatArray) -> tuple[FloatArray, float]:
    """Direction (unit, along the long side) and width of the smallest enclosing rectangle."""
    hull = hull_polygon(points_xy)
    best: tuple[float, FloatArray, float] | None = None
    for i in range(len(hull)):
        e = hull[(i + 1) % len(hull)] - hull[i]
        d = e / np.linalg.norm(e)
        nrm = np.array([-d[1], d[0]])
        s, n = hull @ d, hull @ nrm
        ls, ln = float(np.ptp(s)), float(np.ptp(n))
        if best is None or ls * ln < best[0]:
            best = (ls * ln, d if ls >= ln else nrm, min(ls, ln))
    assert best is not None
    d = best[1]
    if d[0] < -1e-12 or (abs(d[0]) <= 1e-12 and d[1] < 0):
        d = -d  # a stable orientation: +x (or +y) first
    return d, best[2]


def to_frame(points_xy: FloatArray, origin: FloatArray, direction: FloatArray) -> FloatArray:
    """Plan points in the (s, n) frame of a line (n: to the left of ``direction``)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    nrm = np.array([-d[1], d[0]])
    rel = np.asarray(points_xy, float) - origin
    return np.stack([rel @ d, rel @ nrm], axis=1)


def polar(points_xy: FloatArray, center: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Radius and angle (rad) of plan points about a centre."""
    rel = np.asarray(points_xy, float) - center
    return np.hypot(rel[:, 0], rel[:, 1]), np.arctan2(rel[:, 1], rel[:, 0])


def unwrap_to(angle_rad: FloatArray, ref_rad: float) -> FloatArray:
    """Angles shifted by multiples of 2 pi into (ref - pi, ref + pi]."""
    return np.asarray(ref_rad + (angle_rad - ref_rad + math.pi) % (2 * math.pi) - math.pi)


def axis_span(o_sn: FloatArray, n_line: float) -> tuple[float, float]:
    """Where the wall's centreline (n = ``n_line``) runs through an opening's plan hull
    (points in the wall's (s, n) frame): the cut at the axis, exact for an opening skewed to
    the wall; an opening that does not reach the centreline: its extent along the wall."""
    try:
        return line_span(hull_polygon(o_sn), n_line)
    except ValueError:
        return float(o_sn[:, 0].min()), float(o_sn[:, 0].max())


def arc_span(ov_xy: FloatArray, centre: FloatArray, rc: float, ref: float) -> FloatArray:
    """Angles (rad, unwrapped to ``ref``) where the centreline circle of radius ``rc`` runs
    through an opening's plan hull (1 mm steps along the circle); empty if it does not."""
    _, ang = polar(ov_xy, centre)
    a = unwrap_to(ang, ref)
    step = 1e-3 / rc
    t = np.arange(float(a.min()) - 0.1, float(a.max()) + 0.1 + step, step)
    pts = centre + rc * np.stack([np.cos(t), np.sin(t)], axis=1)
    hull = hull_polygon(ov_xy)
    e = np.roll(hull, -1, axis=0) - hull  # CCW edges: inside is left of every edge
    rel = pts[:, None, :] - hull[None, :, :]
    inside = (e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= -1e-12).all(axis=1)
    return np.asarray(t[inside])
