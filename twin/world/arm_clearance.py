"""The nozzle-down arm's links against the walls, and the loader's print check.

Clearance: the links are capsules in the arm's vertical plane (:mod:`twin.world.arm`; ``LINKS``:
upper arm, A3 housing, forearm, wrist, radii from the model's collision geoms); the print head
below the wrist is visual only
(the nozzle touches the wall it prints). A wall is a vertical column of radius half its
thickness over each of its centreline points (every ``REACH_SPACING_M``) up to the height it
stands. Conflict: a link comes closer to a column than ``CLEARANCE_M``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.world.arm import (
    ArmGeometry,
    Vec,
    a1_path_rad,
    a1_shift_rad,
    a1_world_xy,
    planar_ik,
)

FloatArray = NDArray[np.float64]
#: Link-to-wall gap required (assumption: 2 cm for the arm's tracking error and the sampled
#: wall columns, which are up to 6 mm thinner than the wall between samples).
CLEARANCE_M = 0.02


#: (name, start, end, radius_m): capsules along the links, positions as fractions: "upper"
#: from A2 to A3; "housing" (a3_housing_collision, box 0.6 x 0.4 x 0.4 m) and "forearm"
#: (a4_forearm_collision, r 0.11 m) along the forearm in metres from A3; "wrist"
#: (a5_wrist_collision, r 0.1 m, half length 0.12 m: taken as a 0.12 m ball) at A5.
LINKS: tuple[tuple[str, float, float, float], ...] = (
    ("upper", 0.0, 1.0, 0.14), ("housing", -0.25, 0.35, 0.2), ("forearm", 0.5, 1.3, 0.11),
    ("wrist", 1.4, 1.4, 0.12))


def link_segments(arm: ArmGeometry, elbow: FloatArray, wrist: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """Ends (.., 4, 2, 2) of the link capsules' axes in the (r, z) plane and their radii (4,)
    (``LINKS`` order) for postures with the given elbow and wrist positions (.., 2)."""
    S = np.broadcast_to(np.array(arm.shoulder_rz_m), elbow.shape)
    fx, fz = arm.forearm_xz_m
    u = wrist - elbow
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)  # along the A3-A5 line
    scale = math.hypot(fx, fz) / fx  # metres along A3's x axis -> along the A3-A5 line
    ends = []
    for name, a, b, _ in LINKS:
        if name == "upper":
            ends.append(np.stack([S + a * (elbow - S), S + b * (elbow - S)], -2))
        else:
            ends.append(np.stack([elbow + a * scale * u, elbow + b * scale * u], -2))
    return np.stack(ends, -3), np.array([rho for *_, rho in LINKS])


def _column_distance(A: FloatArray, B: FloatArray, r_q: FloatArray, top: FloatArray
                     ) -> FloatArray:
    """In the (r, z) plane: distance of the segments A-B (.., 2) to the vertical half-lines
    {r = r_q, z <= top} (the wall column's axis), elementwise."""
    dr, dz = B[..., 0] - A[..., 0], B[..., 1] - A[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_cross = np.where(dz != 0, (top - A[..., 1]) / dz, np.where(A[..., 1] <= top, -np.inf,
                                                                   np.inf))
    # parameter interval below the top: [lo1, hi1]; above it: [lo2, hi2]
    rising = dz > 0
    lo1 = np.where(rising, 0.0, np.clip(s_cross, 0.0, 1.0))
    hi1 = np.where(rising, np.clip(s_cross, 0.0, 1.0), 1.0)
    below = np.where(rising, s_cross >= 0, s_cross <= 1)
    below &= np.where(dz == 0, A[..., 1] <= top, True)
    lo2, hi2 = np.where(rising, hi1, 0.0), np.where(rising, 1.0, lo1)
    above = np.where(dz == 0, A[..., 1] > top, True)
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = np.clip(np.where(dr != 0, (r_q - A[..., 0]) / dr, lo1), lo1, hi1)
        L2 = dr * dr + dz * dz
        s2 = np.where(L2 > 0, ((r_q - A[..., 0]) * dr + (top - A[..., 1]) * dz) / L2, lo2)
    s2 = np.clip(s2, lo2, hi2)
    d1 = np.where(below, np.abs(A[..., 0] + s1 * dr - r_q), np.inf)
    d2 = np.where(above, np.hypot(A[..., 0] + s2 * dr - r_q, A[..., 1] + s2 * dz - top),
                  np.inf)
    return np.asarray(np.minimum(d1, d2))


# -- links against walls ----------------------------------------------------------------------
@dataclass(frozen=True)
class WallColumns:
    """A wall as columns: centreline points (q, 2), half thickness, the height it stands to
    at each checked layer (k,)."""

    name: str
    points_xy: FloatArray
    half_t_m: float
    top_m: FloatArray


@dataclass(frozen=True)
class ArmConflict:
    wall: str
    target_xy: tuple[float, float]  # the nozzle target (world) the arm reaches for
    nozzle_z_m: float
    link: str
    gap_m: float  # link surface to wall surface (negative: inside)


def arm_conflict(arm: ArmGeometry, T_world_base: Vec, arm_base_xy: Vec,
                 path_xy: FloatArray, nozzle_z_m: FloatArray, walls: Sequence[WallColumns],
                 clearance_m: float = CLEARANCE_M) -> ArmConflict | None:
    """The first place where a link of the nozzle-down arm, reaching for the path points
    (p, 2) at the nozzle heights (k,), comes closer than ``clearance_m`` to a wall (the
    module docstring's model), or None. Unreachable targets are not judged here."""
    a1 = a1_world_xy(T_world_base, arm_base_xy)
    d = np.asarray(path_xy, float) - a1
    r_p = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(r_p, 1e-9)[:, None]  # (p, 2) arm plane directions
    z = np.asarray(nozzle_z_m, float)
    _, elbow, wrist, _ = planar_ik(arm, r_p[:, None], z[None, :])  # (p, k, 2)
    seg, rad = link_segments(arm, elbow, wrist)  # (p, k, 4, 2, 2), (4,)
    reach = float(rad.max())
    low = (seg[..., 1].min(axis=-1) - rad).min(axis=-1)  # (p, k) the posture's lowest point
    for w in walls:
        near = (low < w.top_m[None, :] + w.half_t_m + clearance_m).any(axis=1)  # (p,)
        if not near.any():
            continue  # every posture passes above this wall
        q = w.points_xy - a1
        r_q = q @ u.T  # (q, p) along each plane
        l_q = np.abs(q[:, :1] * u[:, 1] - q[:, 1:] * u[:, 0])  # (q, p) off the plane
        band = reach + w.half_t_m + clearance_m
        iq, ip = np.nonzero((l_q < band) & (r_q > -band) & (r_q < r_p[None, :] + band)
                            & near[None, :])
        if iq.size == 0:
            continue
        S = seg[ip]  # (pairs, k, 4, 2, 2)
        top = np.broadcast_to(w.top_m[None, :, None], S.shape[:3])
        d = _column_distance(S[..., 0, :], S[..., 1, :], r_q[iq, ip][:, None, None], top)
        gap = np.hypot(d, l_q[iq, ip][:, None, None]) - rad - w.half_t_m
        n = np.unravel_index(int(np.argmin(gap)), gap.shape)
        if gap[n] < clearance_m:
            p = int(ip[n[0]])
            return ArmConflict(w.name, (float(path_xy[p, 0]), float(path_xy[p, 1])),
                               float(z[n[1]]), LINKS[int(n[2])][0], float(gap[n]))
    return None


#: Layers at which the links are checked against the unit's own wall (first, last and evenly
#: between; assumption: the posture changes smoothly with the nozzle height between them).
CLEAR_CHECK_LAYERS = 6


def print_check(arm: ArmGeometry, T_world_base: Vec, arm_base_xy: Vec,
                path_xy: FloatArray, layer_height_m: float, n_layers: int, half_t_m: float
                ) -> tuple[str, FloatArray | tuple[int, int] | ArmConflict] | None:
    """Whether the nozzle-down arm prints a unit (path (n, 2) in print order, ``n_layers``
    layers) from a base pose: None, or the first problem: ("a1", the A1 path) when it does not
    fit A1's range, ("reach", (point, layer)) for a target out of reach, ("own", conflict) for
    a link that meets the unit's own wall as it stands while printed."""
    a1 = a1_path_rad(T_world_base, arm_base_xy, path_xy)
    if a1_shift_rad(a1, arm.a1_range_rad) is None:
        return "a1", a1
    a1_xy = a1_world_xy(T_world_base, arm_base_xy)
    dist = np.asarray(np.linalg.norm(np.asarray(path_xy, float) - a1_xy, axis=1), float)
    z = np.asarray((np.arange(n_layers) + 0.5) * layer_height_m, float)  # nozzle heights
    ok = planar_ik(arm, dist[:, None], z[None, :])[0]
    if not ok.all():
        i, k = (int(v[0]) for v in np.nonzero(~ok))
        return "reach", (i, k)
    kk = np.unique(np.linspace(0, n_layers - 1, CLEAR_CHECK_LAYERS).round().astype(int))
    own = WallColumns("own", np.asarray(path_xy, float), half_t_m, (kk + 1) * layer_height_m)
    # targets: every other path point and the last (the posture changes by cm between them)
    targets = np.asarray(path_xy, float)[np.unique(np.r_[0:len(path_xy):2, len(path_xy) - 1])]
    hit = arm_conflict(arm, T_world_base, arm_base_xy, targets, z[kk], [own])
    return ("own", hit) if hit is not None else None
