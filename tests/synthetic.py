"""Pure-numpy scan synthesizer for the estimation-core tests (no mujoco).

Exact ray-circle intersection for cylindrical reflectors, ray-segment intersection for walls,
retro-reflective flat patches (shiny walls, vests) and the robot's own chassis; R2000-like angular
sampling (3600 beams per 360 deg); Gaussian range noise from a passed ``np.random.Generator``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from conftest import paper_table
from numpy.typing import NDArray

from twin.core.geometry import compose, rot2
from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan, ScannerExtrinsics

FloatArray = NDArray[np.float64]
INTENSITY_REFLECTOR = 3000.0
INTENSITY_WALL = 300.0
INTENSITY_CHASSIS = 200.0
FLAG_THRESHOLD = 1000.0

EXTRINSICS = (
    ScannerExtrinsics("scanner_front_left", (1.2, 0.7, np.deg2rad(45.0))),
    ScannerExtrinsics("scanner_rear_right", (-1.2, -0.7, np.deg2rad(-135.0))),
)


def _empty_segments() -> FloatArray:
    return np.zeros((0, 2, 2))


@dataclass(frozen=True)
class World:
    """Ground truth: reflector centres (k, 2), diameter, walls and flagged patches (m, 2, 2)."""

    reflectors_xy: FloatArray
    diameter_m: float = 0.08
    walls: FloatArray = field(default_factory=_empty_segments)
    patches: FloatArray = field(default_factory=_empty_segments)


def paper_map(diameter_m: float = 0.08) -> LandmarkMap:
    """Table 2 optimized coordinates as a LandmarkMap."""
    rows = paper_table("table2_reflectors.csv")
    xy = np.array([[float(r["x_optimized_m"]), float(r["y_optimized_m"])] for r in rows])
    ids = tuple(r["reflector"] for r in rows)
    return LandmarkMap(ids=ids, xy_m=xy, diameter_m=np.full(len(ids), diameter_m))


def paper_stations() -> list[tuple[str, float, float]]:
    """Table 3 truth positions ``(name, x_m, y_m)``."""
    rows = paper_table("table3_stations.csv")
    return [(r["station"], float(r["x_truth_m"]), float(r["y_truth_m"])) for r in rows]


def room_walls(x0: float, y0: float, x1: float, y1: float) -> FloatArray:
    c = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


def paper_world(lmap: LandmarkMap | None = None) -> World:
    lm = paper_map() if lmap is None else lmap
    return World(reflectors_xy=lm.xy_m.copy(), diameter_m=float(lm.diameter_m[0]),
                 walls=room_walls(-4.0, -3.0, 10.0, 17.0))


def chassis_segments(T_world_base: FloatArray, length_m: float = 2.4, width_m: float = 1.4,
                     inset_m: float = 0.02) -> FloatArray:
    """Chassis rectangle edges in the world (inset so a corner-mounted scanner sits outside)."""
    hx, hy = length_m / 2 - inset_m, width_m / 2 - inset_m
    c_base = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    c = c_base @ rot2(float(T_world_base[2])).T + T_world_base[:2]
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


def _ray_segments(o: FloatArray, u: FloatArray, seg: FloatArray) -> FloatArray:
    """(n, m) distance along each ray to each segment (inf if missed)."""
    if seg.shape[0] == 0:
        return np.full((u.shape[0], 0), np.inf)
    p, e = seg[:, 0, :], seg[:, 1, :] - seg[:, 0, :]
    w = p - o
    denom = u[:, None, 0] * e[None, :, 1] - u[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denom
        s = (w[None, :, 0] * u[:, None, 1] - w[None, :, 1] * u[:, None, 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-9) & (s >= 0.0) & (s <= 1.0)
    return np.where(ok, t, np.inf)


def _ray_circles(o: FloatArray, u: FloatArray, c: FloatArray, r: float) -> FloatArray:
    """(n, k) distance along each ray to the first intersection with each circle."""
    if c.shape[0] == 0:
        return np.full((u.shape[0], 0), np.inf)
    w = c - o
    b = u @ w.T
    disc = b**2 - (np.sum(w**2, axis=1)[None, :] - r**2)
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    return np.where((disc >= 0.0) & (t > 1e-9), t, np.inf)


def synth_scan(world: World, T_world_scanner: FloatArray, rng: np.random.Generator, *,
               name: str = "scanner", range_sigma_m: float = 0.005, n_beams: int = 3600,
               max_range_m: float = 30.0, occluders: FloatArray | None = None,
               t_s: float = 0.0) -> Scan:
    """One 360-degree scan; beams on reflectors or patches are flagged, chassis beams self_hit."""
    T = np.asarray(T_world_scanner, dtype=float)
    angles = -np.pi + np.arange(n_beams) * (2.0 * np.pi / n_beams)
    u = np.stack([np.cos(angles + T[2]), np.sin(angles + T[2])], axis=1)
    o = T[:2]
    occ = _empty_segments() if occluders is None else occluders
    groups = [
        (_ray_circles(o, u, world.reflectors_xy, world.diameter_m / 2), INTENSITY_REFLECTOR),
        (_ray_segments(o, u, world.patches), INTENSITY_REFLECTOR),
        (_ray_segments(o, u, world.walls), INTENSITY_WALL),
        (_ray_segments(o, u, occ), INTENSITY_CHASSIS),
    ]
    dists = np.concatenate([g[0] for g in groups], axis=1)
    kinds = np.concatenate([np.full(g[0].shape[1], i) for i, g in enumerate(groups)])
    j = np.argmin(dists, axis=1) if dists.shape[1] else np.zeros(n_beams, dtype=int)
    d = dists[np.arange(n_beams), j] if dists.shape[1] else np.full(n_beams, np.inf)
    kind = kinds[j] if dists.shape[1] else np.full(n_beams, -1)
    hit = np.isfinite(d) & (d <= max_range_m)
    ranges = np.where(hit, d + rng.normal(0.0, range_sigma_m, n_beams), np.nan)
    level = np.array([g[1] for g in groups])
    intensity = np.where(hit, level[np.clip(kind, 0, 3)], np.nan)
    flag = hit & (intensity > FLAG_THRESHOLD)
    self_hit = hit & (kind == 3)
    return Scan(scanner=name, t_s=t_s, angles_rad=angles, ranges_m=ranges, intensity=intensity,
                flag=flag, self_hit=self_hit, pose_world=T.copy())


def synth_robot_scans(world: World, T_world_base: Sequence[float], rng: np.random.Generator,
                      extrinsics: Sequence[ScannerExtrinsics] = EXTRINSICS, *,
                      t_s: float = 0.0, **kwargs: float) -> list[Scan]:
    """Scans of all scanners on a robot whose chassis (2.4 x 1.4 m) occludes their beams."""
    Tb = np.asarray(T_world_base, dtype=float)
    occ = chassis_segments(Tb)
    return [synth_scan(world, compose(Tb, e.T_base_scanner), rng, name=e.name, occluders=occ,
                       t_s=t_s, **kwargs)  # type: ignore[arg-type]
            for e in extrinsics]


def fd_pose_jacobian(T_map_base: FloatArray, T_base_scanner: FloatArray,
                     landmark_xy: FloatArray, h: float = 1e-6) -> FloatArray:
    """(n, 2, 3) central differences of ``trilateration.predict`` in the pose (bearing
    differences wrapped): the reference every analytic Jacobian is checked against."""
    from twin.core.geometry import wrap_angle
    from twin.core.trilateration import predict

    T = np.asarray(T_map_base, float)
    out = np.empty((len(landmark_xy), 2, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        diff = predict(T + d, T_base_scanner, landmark_xy) - predict(T - d, T_base_scanner,
                                                                     landmark_xy)
        diff[:, 1] = wrap_angle(diff[:, 1])
        out[:, :, k] = diff / (2 * h)
    return out
