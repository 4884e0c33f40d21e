"""Scan-based as-built QA (issue 17, item 3, optional part): measure the printed walls as a site
would, with a virtual terrestrial laser scanner at given positions, and fit the points to the
design, so the result can be set against the true as-built (:mod:`twin.mission.asbuilt`).

The scanner casts a horizontal fan of ``n_beams`` at ``height_m`` (:mod:`twin.sim.raycast` in the
full model, wall chunks only) with Gaussian range noise ``range_sigma_m`` (default 2 mm: assumption,
the order of a terrestrial scanner's range noise at a few metres). A hit on a unit's wall face
lies ``t/2 + delta`` from the design centreline when the wall stands ``delta`` off it towards
or away from the scanner: each point's deviation is ``| |s| - t/2 |`` (``s`` its distance across
the nearest design segment); points near segment ends (end faces, corners) are left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.sim.raycast import GROUP_OFF_PLANE, GROUP_SCAN_PLANE, MujocoRayCaster, group_mask
from twin.sim.simulation import Simulation
from twin.sim.wall_chunks import unit_body_name
from twin.world.schema import Unit, World

FloatArray = NDArray[np.float64]
END_MARGIN_M = 0.1  # points within this of a segment's end are not judged (end faces, corners)


@dataclass(frozen=True)
class ScanQA:
    unit: str
    n_points: int
    mean_dev_m: float  # from the scan: the scanned faces' lateral deviation
    max_dev_m: float


def scan_walls(sim: Simulation, positions_xy: Sequence[tuple[float, float]], height_m: float,
               rng: np.random.Generator, n_beams: int = 3600, range_sigma_m: float = 0.002,
               range_max_m: float = 30.0) -> tuple[FloatArray, list[str]]:
    """Hit points (n, 2) on the printed walls from every position, and the unit of each."""
    m = sim.view_model
    caster = MujocoRayCaster(m, sim.view())  # view(): the view model's kinematics refreshed
    groups = group_mask(GROUP_SCAN_PLANE, GROUP_OFF_PLANE)
    body_unit = {m.body(unit_body_name(u.id)).id: u.id for u in sim.world.units}
    a = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    vec = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    pts, units = [], []
    for x, y in positions_xy:
        hits = caster.cast(np.array([x, y, height_m], float), vec, groups=groups,
                           cutoff_m=range_max_m)
        ok = hits.hit
        r = hits.dist_m[ok] + rng.normal(0.0, range_sigma_m, int(ok.sum()))
        pts.append(np.array([x, y]) + r[:, None] * vec[ok, :2])
        units += [body_unit.get(int(m.geom_bodyid[g]), "") for g in hits.geom_id[ok]]
    return (np.concatenate(pts) if pts else np.zeros((0, 2))), units


def _face_deviation(unit: Unit, thickness_m: float, pts: FloatArray) -> FloatArray:
    """Each point's ``| |s| - t/2 |`` across its nearest design segment (NaN near ends)."""
    out = np.full(len(pts), np.nan)
    best = np.full(len(pts), np.inf)
    for poly in unit.geometry.polylines:
        p = np.asarray(poly, float)
        for a, b in zip(p[:-1], p[1:], strict=True):
            L = float(np.linalg.norm(b - a))
            e = (b - a) / L
            rel = pts - a
            u = rel @ e
            s = rel[:, 0] * e[1] - rel[:, 1] * e[0]
            dist = np.hypot(np.clip(u, 0.0, L) - u, s)
            take = dist < best
            best[take] = dist[take]
            inner = (u > END_MARGIN_M) & (u < L - END_MARGIN_M)
            out[take] = np.where(inner[take], np.abs(np.abs(s[take]) - 0.5 * thickness_m),
                                 np.nan)
    return out


def scan_qa(world: World, pts: FloatArray, units: Sequence[str]) -> tuple[ScanQA, ...]:
    """Per scanned unit: the scanned faces' mean and max lateral deviation from the design."""
    ids = np.array(units)
    out = []
    for u in world.units:
        sel = ids == u.id
        if not sel.any():
            continue
        dev = _face_deviation(u, u.wall_thickness_m(world.walls), pts[sel])
        dev = dev[np.isfinite(dev)]
        if dev.size:
            out.append(ScanQA(u.id, int(dev.size), float(dev.mean()), float(dev.max())))
    return tuple(out)
