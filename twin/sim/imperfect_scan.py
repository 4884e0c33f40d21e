"""An R2000 scan with the scanner imperfections of ``docs/imperfections.md``.

:meth:`twin.sim.scanner.ScannerSim.scan` calls :func:`imperfect_scan` only when some scanner
term is on; the ideal path stays the old one (same numbers, same speed).

Per scan, in this order:
  1. true beam directions: reported angle + encoder zero + jitter, rotated by the true mount
     (nominal + ``mount_error``, roll/pitch ``mount_tilt_rad``) and the floor tilt of the
     platform (about the base origin);
  2. per-beam time: beam i is acquired at ``tau_i = beam_time_s[i] - time_offset_s`` relative to
     now (the scan ends now; the stamp is late by ``time_offset_s``); the scanner pose at
     tau follows the base's current world twist (constant over the 20 ms of a scan). Each
     beam's direction turns with the base exactly; the origins are shared by chunks of beams
     (mj_multiRay has one origin per call), as few as keep every origin within
     ``ORIGIN_TOL_M`` of the true one, at most ``motion_chunks``;
  3. footprint: beams next to an edge (another geom or a range jump on either side) of a
     retro-reflective surface are recast as ``sub_beams`` rays across the footprint
     ``exit_diameter_m + divergence_rad * r``; the return is their echo-weighted mean range and
     their mean echo (partial cover: weaker). Edges between dull surfaces only (a geom whose
     echo cannot reach the flag threshold even head-on, concrete) are not recast: their mixed
     range is an unflagged beam, which nothing in the twin uses (the localizer clusters
     flagged beams; ROS bags then show concrete corners without mixed pixels). That keeps the
     sub-beams to the few reflector edges (tens of rays per scan instead of ~1500);
  4. range noise sigma ``range_sigma_m + range_sigma_per_m * r``, intensity noise, range walk
     ``range_walk_m * (amp - 32) / (4095 - 32)``, ``r (1 + range_scale) + range_offset_m``;
  5. dropouts (no return) and spurious weak echoes in front of the true surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.scan import Scan
from twin.sim.r2000_output import wire_amplitudes, wire_ranges
from twin.sim.raycast import RayHits
from twin.world.imperfections import ScannerModel, ScannerTerms

FloatArray = NDArray[np.float64]
_A = TypeVar("_A", NDArray[np.float64], NDArray[np.int32], NDArray[np.bool_])
AMP_MIN, AMP_MAX = 32.0, 4095.0
EDGE_JUMP_M = 0.02  # neighbouring ranges further apart: the footprint may straddle an edge
# a moving scanner's beams share an origin per chunk, short enough that the shared origin is
# within this of each beam's true one; the range is corrected on the hit's tangent plane, so
# what remains is the hit sliding along the surface (assumption: 2 mm, a 20th of a pole radius)
ORIGIN_TOL_M = 2e-3


@dataclass(frozen=True)
class ScanContext:
    """What the scanner needs from the plant beyond its own kinematics."""

    twist_world: tuple[float, float, float] = (0.0, 0.0, 0.0)  # base (vx, vy, wz), world
    floor_tilt_rad: tuple[float, float] = (0.0, 0.0)  # platform about world x, y


def _rx(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rz(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


#: cast(origin, directions (m, 3)) -> first hits (distances, geom ids, surface normals)
Caster = Callable[[FloatArray, FloatArray], RayHits]


def beam_times(samples: int, rate_hz: float) -> FloatArray:
    """Acquisition time of each beam relative to the end of the scan (last beam at 0)."""
    return (np.arange(samples) - (samples - 1)) / (samples * rate_hz)


@dataclass(frozen=True, eq=False)
class ImperfectScanner:
    """What :func:`imperfect_scan` needs of one scanner: where it sits in the model, its
    beams, its nominal noise and range limits, its imperfection model and its own terms."""

    name: str
    site_id: int  # the scanner's site in the model cast against
    base_body: int  # the robot's root body (the floor tilt turns about it)
    angles_rad: FloatArray  # (n,) reported beam angles
    is_robot: NDArray[np.bool_]  # per geom: part of the robot (self hits)
    range_sigma_m: float  # nominal range noise, 1 sigma (faults' extra noise included)
    rate_hz: float
    range_lim_m: tuple[float, float]
    threshold: float  # reflector flag threshold on the echo amplitude
    noise_rel: float  # relative echo noise, 1 sigma
    model: ScannerModel
    terms: ScannerTerms


#: amplitude(gid, dist, cos_inc) -> noise-free echo of each beam
Amplitude = Callable[[NDArray[np.int32], FloatArray, FloatArray], FloatArray]


def imperfect_scan(sc: ImperfectScanner, data: mujoco.MjData, cast: Caster,
                   amplitude: Amplitude, ctx: ScanContext, t_s: float,
                   rng: np.random.Generator) -> Scan:
    """One imperfect scan (see the module docstring) at the kinematics of ``data``.
    ``cast(origin, dirs)`` gives the rays' first hits (:class:`twin.sim.raycast.RayHits`);
    ``amplitude(gid, dist, cos_inc)`` the noise-free echo."""
    mdl, terms = sc.model, sc.terms
    n = sc.angles_rad.shape[0]
    r_min, r_max = sc.range_lim_m
    # the ideal scanner's draws first, in its order (range, then echo noise): every case of the
    # error budget then sees the same noise, whatever other random terms are on
    z_range = rng.standard_normal(n)
    z_amp = rng.standard_normal(n)
    jitter = rng.normal(0.0, mdl.angle_jitter_rad, n) if mdl.angle_jitter_rad else 0.0
    a_true = sc.angles_rad + terms.angle_offset_rad + jitter
    R_b = data.xmat[sc.base_body].reshape(3, 3)
    p_b = data.xpos[sc.base_body].copy()
    dx, dy, dyaw = terms.mount_error
    roll, pitch = terms.mount_tilt_rad
    p_s = data.site_xpos[sc.site_id] + R_b @ np.array([dx, dy, 0.0])
    R_s = data.site_xmat[sc.site_id].reshape(3, 3) @ _rz(dyaw) @ _ry(pitch) @ _rx(roll)
    fx, fy = ctx.floor_tilt_rad
    if fx or fy:
        R_f = _ry(fy) @ _rx(fx)
        p_s = p_b + R_f @ (p_s - p_b)
        R_s = R_f @ R_s
    bt = beam_times(n, sc.rate_hz) if mdl.per_beam_time else np.zeros(n)
    tau = bt - terms.time_offset_s
    vx, vy, wz = ctx.twist_world
    moving = bool((vx or vy or wz) and (mdl.per_beam_time or terms.time_offset_s))
    lever = p_s - p_b
    n_groups = 1
    if moving:  # origins: as many as keep each within ORIGIN_TOL_M of its beams' true one
        speed = math.hypot(vx - wz * lever[1], vy + wz * lever[0])
        span = float(tau.max() - tau.min())
        n_groups = int(min(mdl.motion_chunks, max(1, math.ceil(
            speed * span / (2.0 * ORIGIN_TOL_M)))))
    groups = np.array_split(np.arange(n), n_groups)

    def origin_at(t: float) -> FloatArray:
        return np.asarray(p_b + np.array([vx * t, vy * t, 0.0]) + _rz(wz * t) @ lever)

    def directions(a: FloatArray, t: FloatArray) -> FloatArray:
        """World directions of beams at true angles ``a`` taken at times ``t``: the head
        turns with the base, exactly per beam (only the origins are shared per chunk)."""
        ca, sa = np.cos(a), np.sin(a)
        v = np.empty((a.size, 3))
        for j in range(3):  # R_s [cos a, sin a, 0]
            v[:, j] = R_s[j, 0] * ca + R_s[j, 1] * sa
        if moving and wz:
            c, sn = np.cos(wz * t), np.sin(wz * t)
            vx0 = v[:, 0].copy()
            v[:, 0] = c * vx0 - sn * v[:, 1]
            v[:, 1] = sn * vx0 + c * v[:, 1]
        return v

    t_groups = [float(tau[g].mean()) if moving else float(tau[-1]) for g in groups]
    origins = [(g, origin_at(t), t) for g, t in zip(groups, t_groups, strict=True)]
    v_o = np.array([vx - wz * lever[1], vy + wz * lever[0], 0.0])  # origin velocity
    dist, gid, cos_inc = _cast_grouped(cast, origins, directions(a_true, tau), tau, v_o, moving)
    amp0 = amplitude(gid, dist, cos_inc)
    width = mdl.exit_diameter_m + mdl.divergence_rad * np.where(np.isfinite(dist), dist, 0.0)
    if mdl.exit_diameter_m or mdl.divergence_rad:
        # the head-on echo of each geom (evaluated per geom id, then looked up per beam)
        g_all = np.arange(int(gid.max()) + 1 if gid.size else 1, dtype=np.int32)
        peak = amplitude(g_all, np.full(g_all.size, 1e-3), np.ones(g_all.size))
        bright = (peak[np.maximum(gid, 0)] >= sc.threshold) & (gid >= 0)
        _footprint(dist, gid, amp0, bright, a_true=a_true, tau=tau, width=width,
                   origins=origins, cast=cast, directions=directions, amplitude=amplitude,
                   k=mdl.sub_beams, v_o=v_o, moving=moving)
    hit = np.isfinite(dist) & (dist <= r_max) & (dist >= r_min)
    dd = np.where(hit, dist, 0.0)
    noisy = dd + z_range * (sc.range_sigma_m + mdl.range_sigma_per_m * dd)
    amp = np.clip(amp0 * (1.0 + sc.noise_rel * z_amp), AMP_MIN, AMP_MAX)
    noisy += mdl.range_walk_m * (amp - AMP_MIN) / (AMP_MAX - AMP_MIN)
    noisy = noisy * (1.0 + terms.range_scale) + terms.range_offset_m
    self_hit = hit & sc.is_robot[np.maximum(gid, 0)]
    if mdl.dropout_prob:
        hit &= rng.random(n) >= mdl.dropout_prob
    if mdl.spurious_prob:
        spur = np.asarray(rng.random(n) < mdl.spurious_prob, bool)
        far = np.where(hit, dist, r_max)
        noisy = np.where(spur, rng.random(n) * (far - r_min) + r_min, noisy)
        amp = np.where(spur, rng.uniform(AMP_MIN, 200.0, n), amp)
        self_hit = self_hit & ~spur
        hit = hit | spur
    o_last = origin_at(float(tau[-1]))
    R_last = _rz(wz * float(tau[-1]) if moving else 0.0) @ R_s
    pose = np.array([o_last[0], o_last[1], np.arctan2(R_last[1, 0], R_last[0, 0])])
    amp = wire_amplitudes(amp)
    return Scan(scanner=sc.name, t_s=float(t_s), angles_rad=sc.angles_rad.copy(),
                ranges_m=wire_ranges(np.where(hit, noisy, np.nan)),
                intensity=np.where(hit, amp, np.nan),
                flag=hit & (amp >= sc.threshold), self_hit=self_hit, pose_world=pose,
                beam_time_s=bt if mdl.per_beam_time else None)


def _cast_grouped(cast: Caster, origins: list[tuple[NDArray[np.intp], FloatArray, float]],
                  d: FloatArray, tau: FloatArray, v_o: FloatArray, moving: bool
                  ) -> tuple[FloatArray, NDArray[np.int32], FloatArray]:
    """Cast beams ``d`` (rows in the index order of ``origins``' groups) from their group's
    shared origin; beam i truly left from o + v_o (tau_i - t_group). Its distance is corrected
    to first order on the hit surface's tangent plane, t' = t - n . (v_o dt) / (n . d) (exact on
    planes; on a 4 cm pole the origin offset of at most ORIGIN_TOL_M leaves ~1e-5 m), except at
    grazing incidence. One mj_multiRay per group, the correction over all beams at once."""
    m = d.shape[0]
    dist = np.empty(m)
    gid = np.empty(m, np.int32)
    normal = np.empty((m, 3))
    t_group = np.empty(m)
    for g, o, t_g in origins:
        hits = cast(o, d[g])
        dist[g], gid[g], normal[g] = hits.dist_m, hits.geom_id, hits.normal_world
        t_group[g] = t_g
    nd = np.einsum("ij,ij->i", normal, d)
    if moving:
        shift = (normal @ v_o) * (tau - t_group)
        ok = np.isfinite(dist) & (np.abs(nd) > 0.05)
        dist = np.where(ok, dist - shift / np.where(ok, nd, 1.0), dist)
    return dist, gid, np.abs(nd)


def _next(x: _A) -> _A:
    """``x[i + 1]`` round the scan (``np.roll(x, -1)`` without its generality)."""
    out = np.empty_like(x)
    out[:-1] = x[1:]
    out[-1:] = x[:1]
    return out


def _prev(x: _A) -> _A:
    """``x[i - 1]`` round the scan (``np.roll(x, 1)``)."""
    out = np.empty_like(x)
    out[1:] = x[:-1]
    out[:1] = x[-1:]
    return out


def _footprint(dist: FloatArray, gid: NDArray[np.int32], amp: FloatArray,
               bright: NDArray[np.bool_], *, a_true: FloatArray, tau: FloatArray,
               width: FloatArray, origins: list[tuple[NDArray[np.intp], FloatArray, float]],
               cast: Caster, directions: Callable[[FloatArray, FloatArray], FloatArray],
               amplitude: Amplitude, k: int, v_o: FloatArray, moving: bool) -> None:
    """Recast the beams next to an edge of a ``bright`` geom as ``k`` sub-beams across their
    footprint and store the mixed return in place (echo-weighted mean range, mean echo,
    strongest sub-beam's geom); all groups' sub-beams in one :func:`_cast_grouped`."""
    fin = np.where(np.isfinite(dist), dist, 1e9)
    fin_next = _next(fin)
    jump = np.abs(fin_next - fin) > EDGE_JUMP_M
    jump |= gid != _next(gid)
    jump &= bright | _next(bright)  # the pair (i, i + 1) borders a reflective surface
    edge = jump | _prev(jump)
    r_ref = np.minimum(fin, np.minimum(_prev(fin), fin_next))
    edge &= r_ref < 1e8
    u = (np.arange(k) + 0.5) / k - 0.5  # sub-beam positions across the footprint
    sub = [(g[edge[g]], o, t_g) for g, o, t_g in origins]
    idx = np.concatenate([i for i, _, _ in sub])
    if idx.size == 0:
        return
    half = width[idx] / np.maximum(r_ref[idx], 1e-3)  # angular footprint (full width)
    a = (a_true[idx, None] + u[None, :] * half[:, None]).ravel()
    t_sub = np.repeat(tau[idx], k)
    rows, start = [], 0  # each group's sub-beam rows in the stacked arrays
    for i, o, t_g in sub:
        rows.append((np.arange(start * k, (start + i.size) * k), o, t_g))
        start += i.size
    d, gi, ci = _cast_grouped(cast, [r for r in rows if r[0].size], directions(a, t_sub),
                              t_sub, v_o, moving)
    am = amplitude(gi, d, ci)
    am = np.where(np.isfinite(d), am, 0.0).reshape(idx.size, k)
    d = d.reshape(idx.size, k)
    tot = am.sum(axis=1)
    ok = tot > 0
    best = np.argmax(am, axis=1)
    sel = idx[ok]
    dist[sel] = (np.where(np.isfinite(d), d, 0.0) * am).sum(axis=1)[ok] / tot[ok]
    amp[sel] = tot[ok] / k
    gid[sel] = gi.reshape(idx.size, k)[np.arange(idx.size), best][ok]
    lost = idx[~ok]
    dist[lost] = np.inf
    gid[lost] = -1
