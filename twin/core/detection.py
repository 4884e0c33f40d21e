"""Reflector detection: flagged beams -> clusters -> cylinder centres in the scanner frame.

Two centre estimators, both using the known reflector diameter D_r:
  * ``"range"``: Eq. 19's model, centre = (h + D_r / 2) along the mean bearing, h = mean range
    of the central third of the cluster's beams (the paper does not say which beam's range is h);
  * ``"circle_fit"`` (default): Gauss-Newton fit of a circle of known radius D_r / 2 to the hit
    points. ``tests/test_detection.py`` measures both over 2-15 m; the fit has lower bias and RMSE.
Clusters whose angular width does not fit a cylinder of diameter D_r at the fitted range are
rejected, so a shiny flat surface (wall, vest) is not taken for a reflector.

Everything runs on all clusters of all scans at once (:func:`detect_batch`): flagged beams are
split with ``np.diff``, per-cluster sums use ``np.add.reduceat`` and the circle fits of all
clusters iterate together with closed-form 2x2 solves, so there is no Python loop over beams or
clusters. :func:`detect_reflectors` wraps the batch into :class:`Detection` records.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
_TWO_PI = 2.0 * np.pi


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


@dataclass(frozen=True)
class DetectionBatch:
    """All detections of several scans as arrays (row i = one detection, scanner frame).

    ``scan_index`` (n,) says which of the input scans it came from; ``cov_rb`` (n, 2, 2) is the
    covariance of (range to centre [m], bearing [rad]).
    """

    scan_index: IntArray
    centre_scanner_m: FloatArray
    range_m: FloatArray
    bearing_rad: FloatArray
    cov_rb: FloatArray
    mean_intensity: FloatArray
    n_hits: IntArray
    width_rad: FloatArray

    def __len__(self) -> int:
        return int(self.range_m.shape[0])


def _empty_batch() -> DetectionBatch:
    z = np.zeros(0)
    return DetectionBatch(np.zeros(0, dtype=np.intp), np.zeros((0, 2)), z, z.copy(),
                          np.zeros((0, 2, 2)), z.copy(), np.zeros(0, dtype=np.intp), z.copy())


def _scan_clusters(scan: Scan, cfg: DetectionConfig) -> tuple[IntArray, IntArray, float]:
    """Flagged beam indices in cluster order and the cluster start positions in that order.

    A cluster ends at a gap of more than ``max_gap_beams`` missing beams or a range jump; the
    last and first cluster merge across the 0/2pi seam.
    """
    a, r = scan.angles_rad, scan.ranges_m
    n = a.shape[0]
    spacing = _TWO_PI / n if n > 1 else 1.0
    with np.errstate(invalid="ignore"):  # NaN ranges compare False: no return, no detection
        ok = scan.flag & ~scan.self_hit & (r >= cfg.min_range_m) & (r <= cfg.max_range_m)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return idx, idx, spacing
    rr = r[idx]
    brk = np.flatnonzero((np.diff(idx) > cfg.max_gap_beams + 1)
                         | (np.abs(np.diff(rr)) > cfg.max_range_jump_m)) + 1
    if brk.size:
        seam = (a[idx[0]] + _TWO_PI - a[idx[-1]]) / spacing
        if seam <= cfg.max_gap_beams + 1.01 and abs(rr[0] - rr[-1]) <= cfg.max_range_jump_m:
            s = int(brk[-1])  # the last cluster moves in front of the first one
            idx = np.concatenate([idx[s:], idx[:s]])
            brk = brk[:-1] + (idx.size - s)
    return idx, np.concatenate([[0], brk]).astype(np.intp), spacing


def detect_batch(scans: Sequence[Scan], cfg: DetectionConfig) -> DetectionBatch:
    """Detections of all ``scans``, vectorised over every cluster of every scan."""
    angs, rngs, ints, starts, spac, sidx = [], [], [], [], [], []
    total = 0
    for k, scan in enumerate(scans):
        idx, st, spacing = _scan_clusters(scan, cfg)
        if idx.size == 0:
            continue
        angs.append(scan.angles_rad[idx])
        rngs.append(scan.ranges_m[idx])
        ints.append(scan.intensity[idx])
        starts.append(st + total)
        spac.append(np.full(st.size, spacing))
        sidx.append(np.full(st.size, k, dtype=np.intp))
        total += idx.size
    if total == 0:
        return _empty_batch()
    ang = np.concatenate(angs) if len(angs) > 1 else angs[0]
    rr = np.concatenate(rngs) if len(rngs) > 1 else rngs[0]
    inten = np.concatenate(ints) if len(ints) > 1 else ints[0]
    st = np.concatenate(starts) if len(starts) > 1 else starts[0]
    spacing = np.concatenate(spac) if len(spac) > 1 else spac[0]
    scan_index = np.concatenate(sidx) if len(sidx) > 1 else sidx[0]
    nc = st.size
    size = np.diff(np.append(st, total))
    cid = np.repeat(np.arange(nc), size)
    R = 0.5 * cfg.diameter_m
    sigma = cfg.range_sigma_m

    ca, sa = np.cos(ang), np.sin(ang)
    fin = np.isfinite(inten)
    sums = np.add.reduceat(np.stack([sa, ca, np.where(fin, inten, 0.0), fin, rr], axis=1), st,
                           axis=0)
    bearing0 = np.arctan2(sums[:, 0], sums[:, 1])  # circular mean of the beam angles
    rel = (ang - bearing0[cid] + np.pi) % _TWO_PI - np.pi
    width = np.maximum.reduceat(rel, st) - np.minimum.reduceat(rel, st) + spacing
    absrel = np.abs(rel)
    # Eq. 19 model: h = surface range of the central beams, centre at h + D_r / 2.
    central = absrel <= np.maximum(width / 6.0, 0.5 * spacing)[cid]
    n_central = np.add.reduceat(central, st)
    if not n_central.all():  # a missing beam right at the centre: the nearest beams instead
        closest = absrel == np.minimum.reduceat(absrel, st)[cid]
        central = central | ((n_central == 0)[cid] & closest)
        n_central = np.add.reduceat(central, st)
    h = np.add.reduceat(np.where(central, rr, 0.0), st) / n_central
    rc = h + R
    cb0, sb0 = np.cos(bearing0), np.sin(bearing0)
    centre = np.stack([rc * cb0, rc * sb0], axis=1)
    rng_c, bearing = rc, bearing0
    cov_rb = np.zeros((nc, 2, 2))
    cov_rb[:, 0, 0] = sigma**2 / n_central
    cov_rb[:, 1, 1] = spacing**2 / 24.0 + (sigma / rc) ** 2 / size

    if cfg.method == "circle_fit":
        px, py = rr * ca, rr * sa
        fit = _fit_circles(px, py, ca, sa, cid, st, size, centre, R, sigma, cfg.fit_iterations,
                           np.minimum.reduceat(rr, st))
        if fit is not None:
            use, c_fit, cov_xy = fit
            rf = np.hypot(c_fit[:, 0], c_fit[:, 1])
            G = np.empty((nc, 2, 2))  # d(range, bearing) / d(x, y)
            G[:, 0, 0], G[:, 0, 1] = c_fit[:, 0] / rf, c_fit[:, 1] / rf
            G[:, 1, 0], G[:, 1, 1] = -c_fit[:, 1] / rf**2, c_fit[:, 0] / rf**2
            cov_fit = G @ cov_xy @ G.transpose(0, 2, 1)
            cov_fit[:, 1, 1] += (0.05 * spacing) ** 2
            centre = np.where(use[:, None], c_fit, centre)
            rng_c = np.where(use, rf, rc)
            bearing = np.where(use, np.arctan2(c_fit[:, 1], c_fit[:, 0]), bearing0)
            cov_rb = np.where(use[:, None, None], cov_fit, cov_rb)

    with np.errstate(invalid="ignore"):
        expected = 2.0 * np.arcsin(np.minimum(1.0, R / rng_c))
    tol = spacing * (1.0 + cfg.width_tolerance_beams) + cfg.width_tolerance_frac * expected
    keep = (size >= cfg.min_hits) & (rng_c > R) & (np.abs(width - expected) <= tol)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_int = sums[:, 2] / sums[:, 3]
    return DetectionBatch(scan_index[keep], centre[keep], rng_c[keep], bearing[keep],
                          cov_rb[keep], mean_int[keep], size[keep].astype(np.intp), width[keep])


def _fit_circles(px: FloatArray, py: FloatArray, ux: FloatArray, uy: FloatArray, cid: IntArray,
                 st: IntArray, size: IntArray, c0: FloatArray, radius: float, sigma: float,
                 iters: int, min_range: FloatArray
                 ) -> tuple[NDArray[np.bool_], FloatArray, FloatArray] | None:
    """Known-radius circle fits of all clusters at once, min sum (|p - c| - R)^2 per cluster.

    Returns (usable mask, centres (c, 2), centre covariances (c, 2, 2)); a fit is unusable when
    its normal matrix is ill-conditioned, it collapsed behind the arc or it left the range-model
    centre by more than the diameter (then the caller keeps the range model).
    """
    cx, cy = c0[:, 0].copy(), c0[:, 1].copy()
    ok = size >= 2
    if not ok.any():
        return None
    done = ~ok
    for _ in range(iters):
        dx, dy = cx[cid] - px, cy[cid] - py
        nrm = np.hypot(dx, dy)
        jx, jy = dx / nrm, dy / nrm
        res = nrm - radius
        q = res / nrm  # Newton term: d^2 |p - c| / dc^2 = (I - J J^T) / |p - c|
        s = np.add.reduceat(np.stack([jx * jx * (1 - q), jx * jy * (1 - q), jy * jy * (1 - q), q,
                                      jx * res, jy * res], axis=1), st, axis=0)
        a11, a12, a22, qs, g1, g2 = s.T
        # Newton's Hessian (quadratic convergence; GN converges only linearly on a short arc);
        # where it is not positive definite, damp it (Levenberg-like) instead
        damp = np.where((a11 + qs > 0) & ((a11 + qs) * (a22 + qs) - a12 * a12 > 0), qs,
                        np.abs(qs))
        a11, a22 = a11 + damp, a22 + damp
        det = a11 * a22 - a12 * a12
        half_tr = 0.5 * (a11 + a22)
        disc = np.sqrt(np.maximum(half_tr**2 - det, 0.0))
        singular = (half_tr - disc) * 1e8 < (half_tr + disc)  # cond(J^T J) > 1e8
        ok &= ~(singular & ~done)
        done |= ~ok
        with np.errstate(invalid="ignore", divide="ignore"):
            stx = -(a22 * g1 - a12 * g2) / det
            sty = -(a11 * g2 - a12 * g1) / det
        stx, sty = np.where(done, 0.0, stx), np.where(done, 0.0, sty)
        cx, cy = cx + stx, cy + sty
        done |= np.hypot(stx, sty) < 2e-5  # m: Newton's next step would be ~1e-9 m (measured)
        if done.all():
            break
    # sandwich covariance: a range error sigma along beam u moves the residual by sigma * (u . J)
    dx, dy = cx[cid] - px, cy[cid] - py
    nrm = np.hypot(dx, dy)
    jx, jy = dx / nrm, dy / nrm
    w = sigma**2 * (ux * jx + uy * jy) ** 2
    s = np.add.reduceat(np.stack([jx * jx, jx * jy, jy * jy, w * jx * jx, w * jx * jy,
                                  w * jy * jy], axis=1), st, axis=0)
    A = s[:, [0, 1, 1, 2]].reshape(-1, 2, 2)
    B = s[:, [3, 4, 4, 5]].reshape(-1, 2, 2)
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        Ai = np.stack([A[:, 1, 1], -A[:, 0, 1], -A[:, 0, 1], A[:, 0, 0]], axis=1).reshape(
            -1, 2, 2) / det[:, None, None]
    cov = Ai @ B @ Ai
    c = np.stack([cx, cy], axis=1)
    # a centre behind the arc (fit collapsed onto the wrong side) is not plausible
    use = (ok & (np.hypot(cx, cy) >= min_range) & np.isfinite(cov).all(axis=(1, 2))
           & (np.hypot(cx - c0[:, 0], cy - c0[:, 1]) < 2 * radius))
    return use, c, cov


def detect_reflectors(scan: Scan, cfg: DetectionConfig) -> tuple[Detection, ...]:
    """All reflector detections of one scan, in beam order."""
    b = detect_batch([scan], cfg)
    return tuple(
        Detection(scanner=scan.scanner, centre_scanner_m=b.centre_scanner_m[i].copy(),
                  range_m=float(b.range_m[i]), bearing_rad=float(b.bearing_rad[i]),
                  cov_rb=b.cov_rb[i].copy(), mean_intensity=float(b.mean_intensity[i]),
                  n_hits=int(b.n_hits[i]), width_rad=float(b.width_rad[i]))
        for i in range(len(b)))
