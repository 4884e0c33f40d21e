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
clusters. :func:`detect_reflectors` wraps the batch into :class:`Detection` records. The two
centre estimators themselves: :mod:`twin.core.centre_fit`.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from twin.core.centre_fit import (
    ClusterIndex,
    FloatArray,
    IntArray,
    angle_of,
    fit_circles,
    range_model,
)
from twin.core.scan import Scan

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
    # The range noise measured on each scanner's own wall beams (twin.core.range_noise): its
    # upper confidence bound, when above the nominal model, scales that scanner's detection
    # covariances (the fix, the EKF update and the protection level all read them; issue 27,
    # the scanner-noise fault mode). Off: the nominal noise is assumed.
    noise_check: bool = True
    noise_confidence: float = 0.95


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
    idx = ClusterIndex(st, cid, size)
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
    rel = angle_of(U * u0.conj()[cid])
    width = np.maximum.reduceat(rel, st) - np.minimum.reduceat(rel, st) + spacing
    if cfg.method == "circle_fit" and (size >= 2).any():
        # start: mean hit range + pi R / 4 (mean depth of a half circle seen from afar)
        c_start = (sums[:, 2].real / size + 0.25 * np.pi * R) * u0
        use, centre, cov_rb = fit_circles(rr * U, U, idx, c_start, R, sigma,
                                          np.minimum.reduceat(rr, st),
                                          iters=cfg.fit_iterations, tol_m=cfg.fit_tol_m)
        cov_rb[:, 1, 1] += (0.05 * spacing) ** 2
        rng_c = np.abs(centre)
        bearing = angle_of(centre)
        if not use.all():  # keep Eq. 19's range model where the fit is not usable
            c0, rc, cov0 = range_model(rr, rel, width, spacing, idx, u0, R, sigma_cl)
            centre = np.where(use, centre, c0)
            rng_c = np.where(use, rng_c, rc)
            bearing = np.where(use, bearing, angle_of(u0))
            cov_rb = np.where(use[:, None, None], cov_rb, cov0)
    else:
        centre, rng_c, cov_rb = range_model(rr, rel, width, spacing, idx, u0, R, sigma_cl)
        bearing = angle_of(u0)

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


def detect_reflectors(scan: Scan, cfg: DetectionConfig) -> tuple[Detection, ...]:
    """All reflector detections of one scan, in beam order."""
    b = detect_batch([scan], cfg)
    return tuple(
        Detection(scanner=scan.scanner, centre_scanner_m=b.centre_scanner_m[i].copy(),
                  range_m=float(b.range_m[i]), bearing_rad=float(b.bearing_rad[i]),
                  cov_rb=b.cov_rb[i].copy(), mean_intensity=float(b.mean_intensity[i]),
                  n_hits=int(b.n_hits[i]), width_rad=float(b.width_rad[i]))
        for i in range(len(b)))
