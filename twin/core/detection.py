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

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
CArray = NDArray[Any]  # complex128: planar points as x + iy
_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class DetectionConfig:
    diameter_m: float = 0.08
    range_sigma_m: float = 0.005  # assumption: R2000 range noise not published (sensors notes)
    range_sigma_per_m: float = 0.0  # noise sigma grows by this per metre (docs/imperfections.md)
    max_gap_beams: int = 1  # missing beams tolerated inside a cluster
    max_range_jump_m: float = 0.3  # neighbouring beams further apart in range split the cluster
    min_hits: int = 2
    width_tolerance_beams: float = 1.5  # on top of the +-1 beam quantisation
    width_tolerance_frac: float = 0.3  # relative slack (grazing edge beams may lose the flag)
    min_range_m: float = 0.2
    max_range_m: float = 30.0
    method: Literal["circle_fit", "range"] = "circle_fit"
    fit_iterations: int = 6
    # Newton stops after a step below this: the remaining centre error is then below 1.3e-5 m,
    # 2 % of the centre's range sigma (measured at 0.5-25 m, 800 synthetic scans)
    fit_tol_m: float = 1e-3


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


def _clusters(scans: Sequence[Scan], cfg: DetectionConfig
              ) -> tuple[IntArray, IntArray, int, FloatArray, FloatArray, FloatArray,
                         FloatArray] | None:
    """Flagged beams of all scans split into clusters in one pass.

    Returns (cluster starts, scan of each cluster, flagged beam count, beam angles, ranges and
    intensities in cluster order, beam spacing of each cluster), or None without flagged beams.
    A cluster ends at a gap of more than ``max_gap_beams`` missing beams or a range jump and
    never spans two scans (their beam numbers are set apart by more than that gap); a scan's
    last cluster continues its first one across the seam of the beam order (it is moved to the
    front of its scan) when no more than ``max_gap_beams`` beams lie between them, whatever the
    angles of that seam (it is bearing 0 in the simulator's order, +-pi in a -pi..pi scan).
    """
    if not scans:
        return None
    sel = [(s.flag > s.self_hit).nonzero()[0] for s in scans]  # flagged, not the robot itself
    sizes = [s.angles_rad.shape[0] for s in scans]
    edges = [0]  # first beam number of each scan, then one past the last scan's
    for n in sizes:
        edges.append(edges[-1] + n + cfg.max_gap_beams + 2)
    if len(scans) == 1:
        beam, s0 = sel[0], scans[0]
        rr, a, inten = s0.ranges_m[beam], s0.angles_rad[beam], s0.intensity[beam]
    else:
        rr = np.concatenate([s.ranges_m[i] for s, i in zip(scans, sel, strict=True)])
        a = np.concatenate([s.angles_rad[i] for s, i in zip(scans, sel, strict=True)])
        inten = np.concatenate([s.intensity[i] for s, i in zip(scans, sel, strict=True)])
        beam = np.concatenate([i + e for i, e in zip(sel, edges, strict=False)])
    inside = (rr >= cfg.min_range_m) & (rr <= cfg.max_range_m)  # NaN (no return) is False
    if not inside.all():
        beam, rr, a, inten = beam[inside], rr[inside], a[inside], inten[inside]
    m = beam.size
    if m == 0:
        return None
    brk = ((((beam[1:] - beam[:-1]) > cfg.max_gap_beams + 1)
            | (np.abs(rr[1:] - rr[:-1]) > cfg.max_range_jump_m)).nonzero()[0] + 1).tolist()
    bounds = np.searchsorted(beam, edges).tolist()  # each scan's flagged beams: [lo, hi)
    perm = None
    for k, n_beams in enumerate(sizes):
        lo, hi = bounds[k], bounds[k + 1]
        j0, j1 = bisect.bisect_right(brk, lo), bisect.bisect_left(brk, hi)
        if j1 <= j0:  # one cluster or none in this scan
            continue
        # angular gap from the scan's last flagged beam round to its first: the angles may wrap
        # anywhere in the beam order (the simulator's at beam n/2, so its last beam is at
        # -2 pi / n and its first at 0; a -pi..pi scan's at beam 0), so modulo 2 pi
        gap = (float(a[lo]) - float(a[hi - 1])) % _TWO_PI * n_beams / _TWO_PI
        if gap <= cfg.max_gap_beams + 1.01 and \
                abs(float(rr[lo]) - float(rr[hi - 1])) <= cfg.max_range_jump_m:
            s_last = brk[j1 - 1]  # seam: the last cluster goes first and absorbs the first one
            if perm is None:
                perm = np.arange(m)
            perm[lo:hi] = np.concatenate([perm[s_last:hi], perm[lo:s_last]])
            brk[j0:j1] = [b + (hi - s_last) for b in brk[j0:j1 - 1]]
    if perm is not None:
        a, rr, inten = a[perm], rr[perm], inten[perm]
    starts = np.array([0, *brk], dtype=np.intp)
    cscan = np.searchsorted(np.array(bounds[:-1]), starts, side="right") - 1
    spacing = np.array([_TWO_PI / max(2, n) for n in sizes])[cscan]
    return starts, cscan, m, a, rr, inten, spacing


def detect_batch(scans: Sequence[Scan], cfg: DetectionConfig) -> DetectionBatch:
    """Detections of all ``scans``, vectorised over every cluster of every scan.

    Points are complex numbers ``x + iy`` in the scanner frame, which halves the array
    operations of the per-cluster sums and of the circle fits.
    """
    cl = _clusters(scans, cfg)
    if cl is None:
        return _empty_batch()
    st, scan_index, total, ang, rr, inten, spacing = cl
    nc = st.size
    size = np.empty(nc, dtype=np.intp)
    size[:-1] = st[1:] - st[:-1]
    size[-1] = total - st[-1]
    cid = np.repeat(np.arange(nc), size)
    R = 0.5 * cfg.diameter_m
    sigma: float | FloatArray = cfg.range_sigma_m
    sigma_cl: float | FloatArray = sigma
    if cfg.range_sigma_per_m:  # per beam in the fits, at the cluster's mean range in Eq. 19
        sigma = cfg.range_sigma_m + cfg.range_sigma_per_m * rr
        sigma_cl = cfg.range_sigma_m + cfg.range_sigma_per_m * np.add.reduceat(rr, st) / size

    U = np.exp(1j * ang)  # beam directions
    X = np.empty((total, 3), dtype=complex)
    X[:, 0] = U
    X[:, 1] = inten
    X[:, 2] = rr
    sums = np.add.reduceat(X, st, axis=0)
    mean_int = sums[:, 1].real / size
    if not np.isfinite(mean_int).all():  # a flagged beam without intensity (real data)
        fin = np.isfinite(inten)
        mean_int = (np.add.reduceat(np.where(fin, inten, 0.0), st)
                    / np.add.reduceat(fin.astype(float), st))
    u0 = sums[:, 0] / np.abs(sums[:, 0])  # circular mean of the beam angles
    rel = _angle(U * u0.conj()[cid])
    width = np.maximum.reduceat(rel, st) - np.minimum.reduceat(rel, st) + spacing
    if cfg.method == "circle_fit" and (size >= 2).any():
        # start: mean hit range + pi R / 4 (mean depth of a half circle seen from afar)
        c_start = (sums[:, 2].real / size + 0.25 * np.pi * R) * u0
        use, centre, cov_rb = _fit_circles(rr * U, U, cid, st, size, c_start, R, sigma,
                                           cfg.fit_iterations, np.minimum.reduceat(rr, st),
                                           cfg.fit_tol_m)
        cov_rb[:, 1, 1] += (0.05 * spacing) ** 2
        rng_c = np.abs(centre)
        bearing = _angle(centre)
        if not use.all():  # keep Eq. 19's range model where the fit is not usable
            c0, rc, cov0 = _range_model(rr, rel, width, spacing, st, cid, size, u0, R, sigma_cl)
            centre = np.where(use, centre, c0)
            rng_c = np.where(use, rng_c, rc)
            bearing = np.where(use, bearing, _angle(u0))
            cov_rb = np.where(use[:, None, None], cov_rb, cov0)
    else:
        centre, rng_c, cov_rb = _range_model(rr, rel, width, spacing, st, cid, size, u0, R,
                                             sigma_cl)
        bearing = _angle(u0)

    expected = 2.0 * np.arcsin(np.minimum(1.0, R / rng_c))
    tol = spacing * (1.0 + cfg.width_tolerance_beams) + cfg.width_tolerance_frac * expected
    keep = (size >= cfg.min_hits) & (rng_c > R) & (np.abs(width - expected) <= tol)
    if not keep.all():
        centre, rng_c, bearing = centre[keep], rng_c[keep], bearing[keep]
        scan_index, cov_rb, mean_int = scan_index[keep], cov_rb[keep], mean_int[keep]
        size, width = size[keep], width[keep]
    xy = np.empty((centre.size, 2))
    xy[:, 0], xy[:, 1] = centre.real, centre.imag
    return DetectionBatch(scan_index, xy, rng_c, bearing, cov_rb, mean_int, size, width)


def _angle(z: CArray) -> FloatArray:
    """``np.angle`` without its Python wrapper (the same arctan2 of the same parts)."""
    return np.arctan2(z.imag, z.real)


def _range_model(rr: FloatArray, rel: FloatArray, width: FloatArray, spacing: FloatArray,
                 st: IntArray, cid: IntArray, size: IntArray, u0: CArray,
                 R: float, sigma: float | FloatArray
                 ) -> tuple[CArray, FloatArray, FloatArray]:
    """Eq. 19 model: h = surface range of the central beams, centre at h + D_r / 2 along the
    mean bearing; returns centres, their ranges and (range, bearing) covariances."""
    absrel = np.abs(rel)
    central = absrel <= np.maximum(width / 6.0, 0.5 * spacing)[cid]
    n_central = np.add.reduceat(central, st)
    if not n_central.all():  # a missing beam right at the centre: the nearest beams instead
        closest = absrel == np.minimum.reduceat(absrel, st)[cid]
        central = central | ((n_central == 0)[cid] & closest)
        n_central = np.add.reduceat(central, st)
    rc = np.add.reduceat(np.where(central, rr, 0.0), st) / n_central + R
    cov_rb = np.zeros((st.size, 2, 2))
    cov_rb[:, 0, 0] = sigma**2 / n_central
    cov_rb[:, 1, 1] = spacing**2 / 24.0 + (sigma / rc) ** 2 / size
    return rc * u0, rc, cov_rb


def _fit_circles(P: CArray, U: CArray, cid: IntArray,
                 st: IntArray, size: IntArray, c0: CArray, radius: float,
                 sigma: float | FloatArray, iters: int, min_range: FloatArray, tol_m: float
                 ) -> tuple[NDArray[np.bool_], CArray, FloatArray]:
    """Known-radius circle fits of all clusters at once, min sum (|p - c| - R)^2 per cluster.

    ``P`` hit points and ``U`` beam directions (complex, scanner frame). Newton iterations
    (quadratic convergence; Gauss-Newton converges only linearly on a short arc) with the
    2x2 systems solved in complex form: a symmetric H = a I + M(b), M(b) = [[Re b, Im b],
    [Im b, -Re b]], acts as ``a z + b conj(z)``. Returns (usable mask, centres, covariance of
    (range, bearing) of each centre); a fit is unusable when its normal matrix is
    ill-conditioned, it collapsed behind the arc or it left its start by more than the diameter
    (then the caller keeps the range model).
    """
    c = c0.copy()
    X = np.empty((P.size, 3), dtype=complex)
    single = size < 2
    any_single = bool(single.any())
    half_n: FloatArray = 0.5 * size.astype(float)
    for _ in range(max(1, iters)):
        d = c[cid] - P
        nrm = np.abs(d)
        J = d / nrm
        res = nrm - radius
        q = res / nrm  # Newton term: d^2 |p - c| / dc^2 = (I - J J^T) / |p - c|
        X[:, 0] = q
        X[:, 1] = (1.0 - q) * (J * J)
        X[:, 2] = J * res
        s = np.add.reduceat(X, st, axis=0)
        # H = sum (1 - q) J J^T + q I = a I + M(b), a = sum (1 - q) / 2 + sum q
        a = half_n + 0.5 * s[:, 0].real
        b = 0.5 * s[:, 1]
        ab = np.abs(b)
        if not (a > ab).all():  # not positive definite: damp (Levenberg)
            a = np.where(a > ab, a, ab + half_n)
        g = s[:, 2]
        step = (b * g.conj() - a * g) / (a * a - ab * ab)  # H step = -g
        if any_single:
            step[single] = 0.0
        c += step
        if np.abs(step).max() < tol_m:
            break
    # sandwich covariance in the (radial, tangential) frame of each centre: a range error sigma
    # along beam u moves the residual by sigma * (u . J); cov = A^-1 B A^-1 with A = sum J J^T,
    # B = sum w J J^T
    rng = np.abs(c)
    d = c[cid] - P
    J = d / np.abs(d)
    Jr = J * (c.conj() / rng)[cid]
    w = sigma**2 * (U.conj() * J).real ** 2  # (u . J)^2 does not depend on the frame
    X = X[:, :3]
    JJ = Jr * Jr
    X[:, 0] = JJ
    X[:, 1] = w
    X[:, 2] = w * JJ
    s = np.add.reduceat(X, st, axis=0)
    a = half_n  # A = a I + M(b), A^-1 = (a I - M(b)) / (a^2 - |b|^2)
    b = 0.5 * s[:, 0]
    ab = np.abs(b)
    ab2 = ab * ab
    det = a * a - ab2
    ok = (size >= 2) & (a - ab > 1e-8 * (a + ab))  # cond(J^T J) = (a + |b|) / (a - |b|) < 1e8
    # det^2 cov = (a I - M(b)) (b0 I + M(b1)) (a I - M(b)) = c I + M(z) in closed form, with
    # M(u) M(v) acting as multiplication by u conj(v): c = b0 (a^2 + |b|^2) - 2 a Re(b conj(b1)),
    # z = a^2 b1 - 2 a b0 b + b^2 conj(b1) (tests/test_detection.py checks it against matrices)
    b0, b1 = 0.5 * s[:, 1].real, 0.5 * s[:, 2]
    bb1 = b * b1.conj()
    cc = b0 * (a * a + ab2) - 2.0 * a * bb1.real
    z = a * a * b1 - 2.0 * a * b0 * b + b * bb1
    k = 1.0 / np.where(ok, det, 1.0) ** 2  # 1 / det^2
    kt = k / rng  # tangential m -> bearing rad
    cov = np.empty((c.size, 2, 2))  # (range, bearing)
    cov[:, 0, 0] = (cc + z.real) * k
    cov[:, 0, 1] = cov[:, 1, 0] = z.imag * kt
    cov[:, 1, 1] = (cc - z.real) * kt / rng
    # a centre behind the arc (fit collapsed onto the wrong side) is not plausible
    use = ok & (rng >= min_range) & (np.abs(c - c0) < 2 * radius) & np.isfinite(rng)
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
