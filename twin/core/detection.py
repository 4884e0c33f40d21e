"""Reflector detection: flagged beams -> clusters -> cylinder centres in the scanner frame.

Two centre estimators, both using the known reflector diameter D_r:
  * ``"range"``: Eq. 19's model, centre = (h + D_r / 2) along the mean bearing, h = mean range
    of the central third of the cluster's beams (the paper does not say which beam's range is h);
  * ``"circle_fit"`` (default): Gauss-Newton fit of a circle of known radius D_r / 2 to the hit
    points. ``tests/test_detection.py`` measures both over 2-15 m; the fit has lower bias and RMSE.
Clusters whose angular width does not fit a cylinder of diameter D_r at the fitted range are
rejected, so a shiny flat surface (wall, vest) is not taken for a reflector.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import circular_mean
from twin.core.scan import Scan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DetectionConfig:
    diameter_m: float = 0.08
    range_sigma_m: float = 0.005  # assumption: R2000 range noise not published (sensors notes)
    max_gap_beams: int = 1  # missing beams tolerated inside a cluster
    max_range_jump_m: float = 0.3  # neighbouring beams further apart in range split the cluster
    min_hits: int = 2
    width_tolerance_beams: float = 1.5  # on top of the +-1 beam quantisation
    width_tolerance_frac: float = 0.3  # relative slack (grazing edge beams may lose the flag)
    min_range_m: float = 0.2
    max_range_m: float = 30.0
    method: Literal["circle_fit", "range"] = "circle_fit"
    fit_iterations: int = 6


@dataclass(frozen=True)
class Detection:
    """One reflector seen by one scanner; geometry in that scanner's frame.

    ``cov_rb`` is the 2x2 covariance of (range to centre [m], bearing [rad]).
    """

    scanner: str
    centre_scanner_m: FloatArray
    range_m: float
    bearing_rad: float
    cov_rb: FloatArray
    mean_intensity: float
    n_hits: int
    width_rad: float


def _clusters(idx: NDArray[np.intp], ranges: FloatArray, angles: FloatArray, spacing: float,
              cfg: DetectionConfig) -> list[NDArray[np.intp]]:
    """Split sorted flagged beam indices into clusters; merge across the 0/2pi seam."""
    if idx.size == 0:
        return []
    gap = np.diff(idx) > cfg.max_gap_beams + 1
    jump = np.abs(np.diff(ranges[idx])) > cfg.max_range_jump_m
    parts = np.split(idx, np.flatnonzero(gap | jump) + 1)
    if len(parts) > 1:
        first, last = parts[0], parts[-1]
        seam = (angles[first[0]] + 2 * np.pi - angles[last[-1]]) / spacing
        if seam <= cfg.max_gap_beams + 1.01 and abs(ranges[first[0]] - ranges[last[-1]]) <= \
                cfg.max_range_jump_m:
            parts = [np.concatenate([last, first])] + parts[1:-1]
    return parts


def _fit_circle(pts: FloatArray, radius: float, c0: FloatArray, iters: int,
                sigma: float) -> tuple[FloatArray, FloatArray]:
    """Known-radius circle fit, min sum (|p - c| - R)^2; returns centre and its 2x2 covariance."""
    c = c0.copy()
    JtJ = np.eye(2)
    for _ in range(iters):
        d = c[None, :] - pts
        n = np.linalg.norm(d, axis=1)
        J = d / n[:, None]
        res = n - radius
        JtJ = J.T @ J
        if np.linalg.cond(JtJ) > 1e8:
            break
        step = np.linalg.solve(JtJ, -J.T @ res)
        c = c + step
        if np.linalg.norm(step) < 1e-7:
            break
    # a centre behind the arc (fit collapsed onto the wrong side) is not plausible
    if np.linalg.norm(c) < np.min(np.linalg.norm(pts, axis=1)):
        return c0, np.full((2, 2), np.nan)
    # sandwich covariance: a range error sigma along beam u moves the residual by sigma * (u . J)
    d = c[None, :] - pts
    J = d / np.linalg.norm(d, axis=1)[:, None]
    u = pts / np.linalg.norm(pts, axis=1)[:, None]
    w = sigma**2 * np.sum(u * J, axis=1) ** 2
    Ji = np.linalg.pinv(J.T @ J)
    return c, Ji @ (J.T * w) @ J @ Ji


def detect_reflectors(scan: Scan, cfg: DetectionConfig) -> tuple[Detection, ...]:
    """All reflector detections of one scan, in beam order."""
    a, r = scan.angles_rad, scan.ranges_m
    n = a.shape[0]
    spacing = 2.0 * np.pi / n if n > 1 else 1.0
    with np.errstate(invalid="ignore"):
        in_range = (r >= cfg.min_range_m) & (r <= cfg.max_range_m)
    ok = scan.flag & ~scan.self_hit & np.isfinite(r) & in_range
    R = cfg.diameter_m / 2.0
    out: list[Detection] = []
    for cl in _clusters(np.flatnonzero(ok), r, a, spacing, cfg):
        if cl.size < cfg.min_hits:
            continue
        ang, rng_m = a[cl], r[cl]
        bearing0 = circular_mean(ang)
        rel = np.angle(np.exp(1j * (ang - bearing0)))
        width = float(rel.max() - rel.min() + spacing)
        # Eq. 19 model: h = surface range of the central beams, centre at h + D_r / 2.
        central = np.abs(rel) <= max(width / 6.0, 0.5 * spacing)
        if not central.any():  # a missing beam right at the centre
            central = np.abs(rel) == np.abs(rel).min()
        h = float(np.mean(rng_m[central]))
        rc = h + R
        c_rng = rc * np.array([np.cos(bearing0), np.sin(bearing0)])
        var_r = cfg.range_sigma_m**2 / int(np.count_nonzero(central))
        var_b = spacing**2 / 24.0 + (cfg.range_sigma_m / rc) ** 2 / cl.size
        cov_rb = np.diag([var_r, var_b])
        centre, rng_c, bearing = c_rng, rc, bearing0
        if cfg.method == "circle_fit" and cl.size >= 2:
            pts = rng_m[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            c_fit, cov_xy = _fit_circle(pts, R, c_rng, cfg.fit_iterations, cfg.range_sigma_m)
            if np.all(np.isfinite(cov_xy)) and np.linalg.norm(c_fit - c_rng) < 2 * R:
                centre = c_fit
                rng_c = float(np.linalg.norm(c_fit))
                bearing = float(np.arctan2(c_fit[1], c_fit[0]))
                G = np.array([[c_fit[0] / rng_c, c_fit[1] / rng_c],
                              [-c_fit[1] / rng_c**2, c_fit[0] / rng_c**2]])
                cov_rb = G @ cov_xy @ G.T + np.diag([0.0, (0.05 * spacing) ** 2])
        if rng_c <= R:
            continue
        expected = 2.0 * np.arcsin(min(1.0, R / rng_c))
        tol = spacing * (1.0 + cfg.width_tolerance_beams) + cfg.width_tolerance_frac * expected
        if abs(width - expected) > tol:
            continue
        out.append(Detection(
            scanner=scan.scanner, centre_scanner_m=np.asarray(centre, dtype=float),
            range_m=float(rng_c), bearing_rad=float(bearing), cov_rb=np.asarray(cov_rb),
            mean_intensity=float(np.nanmean(scan.intensity[cl])), n_hits=int(cl.size),
            width_rad=width))
    return tuple(out)
