"""The per-reflector consistency monitor in the mission (issue 16, item 1): after every station's
repeated measurement the robot feeds :class:`~twin.core.consistency.ReflectorMonitor` with what
its localizer accepted (the NIS of each used reflector), what it rejected (the reflectors it
excluded as inconsistent or moved) and what it expected to see, so that a moved or missing
reflector is named over time in the station report, with what the robot did about it.

Robot-side knowledge only: "expected visible" is predicted from the ESTIMATED pose, the map,
the scanners' mounts, and the walls and objects as planned (the printed units at their nominal
place, as the planner knows them, :func:`twin.mission.drive.site_planner`): a mapped reflector
is expected when a scanner has a free line of sight to it (past the walls, the objects and the
robot's own body, the footprint rectangle) and it is no farther than the farthest reflector this
fix did use (the range at which this robot detects reflectors now). The caller passes only the
walls that reach the scan plane (a reduced print of one layer hides nothing).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.consistency import ReflectorMonitor
from twin.core.geometry import inverse, transform_points
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import PoseEstimate
from twin.mission.planner import Obstacle
from twin.world.schema import World

FloatArray = NDArray[np.float64]
# Assumption: a sight line that passes an obstacle point closer than its radius plus 2 cm
# (half a beam's spread at a few metres, and the plan's sampling) is blocked.
SIGHT_MARGIN_M = 0.02
# Assumption: a corner scanner sits in a pocket of the body within 0.3 m of it (0.15 m in the
# paper robot's model); past that, a sight line that enters the footprint grown by the sight
# margin is blocked by the robot itself. Beams leaving along an edge are thus not expected
# within asin(0.02 / 0.3) = 4 degrees of it (conservative: no false "missing").
OWN_POCKET_M = 0.3


def blocked(a_xy: FloatArray, b_xy: FloatArray, points: FloatArray, radius_m: FloatArray
            ) -> NDArray[np.bool_]:
    """For segments ``a[i] -> b[i]``: does any disc (``points``, ``radius_m``) cut it? The
    discs within 5 cm of either end (the target's own pole, the robot) do not count."""
    if points.shape[0] == 0:
        return np.zeros(len(a_xy), bool)
    d = b_xy - a_xy  # (s, 2)
    L2 = np.maximum((d**2).sum(1), 1e-12)
    rel = points[None, :, :] - a_xy[:, None, :]  # (s, p, 2)
    t = np.clip((rel * d[:, None, :]).sum(2) / L2[:, None], 0.0, 1.0)
    gap = np.linalg.norm(rel - t[..., None] * d[:, None, :], axis=2)
    L = np.sqrt(L2)[:, None]
    inner = (t * L > 0.05) & ((1.0 - t) * L > 0.05)
    return np.any(inner & (gap < radius_m[None, :] + SIGHT_MARGIN_M), axis=1)


def sight_units(world: World, printed_units: Sequence[str], height_m: Callable[[str], float],
                scanners: Sequence[str]) -> list[str]:
    """The printed units tall enough to hide a reflector: their top (``height_m(uid)``, as
    printed) above the lowest scan plane of ``scanners`` (a one-layer print hides nothing)."""
    plane_m = min((world.scanner_for(n).height_m for n in scanners),
                  default=world.scanner.height_m)
    return [u for u in printed_units if height_m(u) > plane_m]


def body_blocked(scan_xy: FloatArray, targets_xy: FloatArray, half_xy: Sequence[float],
                 margin_m: float = SIGHT_MARGIN_M, pocket_m: float = OWN_POCKET_M
                 ) -> NDArray[np.bool_]:
    """In the base frame: do the sight lines ``scan_xy -> targets_xy[i]`` cross the robot's
    footprint (centred rectangle of half sides ``half_xy`` grown by ``margin_m``) farther than
    ``pocket_m`` from the scanner? (Liang-Barsky clipping of each segment to the rectangle.)"""
    d = targets_xy - scan_xy[None, :]
    L = np.linalg.norm(d, axis=1)
    t0 = np.minimum(pocket_m / np.maximum(L, 1e-12), 1.0)
    t1 = np.ones(len(d))
    for k in range(2):
        h = float(half_xy[k]) + margin_m
        p, q = d[:, k], scan_xy[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (-h - q) / p, (h - q) / p
        lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
        par = p == 0.0  # parallel to this pair of sides: inside the slab or never
        inside = abs(q) <= h
        lo = np.where(par, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(par, np.where(inside, np.inf, -np.inf), hi)
        t0, t1 = np.maximum(t0, lo), np.minimum(t1, hi)
    return (t0 < t1) & (L > pocket_m)


class MissionMonitor:
    """Feeds the reflector monitor once per station; ``faults()`` names what it found."""

    def __init__(self, landmarks: LandmarkMap, T_base_scanner: Sequence[Sequence[float]],
                 min_range_m: float, scanner_names: Sequence[str] = (),
                 footprint_m: Sequence[float] | None = None) -> None:
        self.landmarks = landmarks
        self.T_base_scanner = [np.asarray(t, float) for t in T_base_scanner]
        self.names = tuple(scanner_names) or tuple(str(i) for i in range(len(T_base_scanner)))
        self.min_range_m = min_range_m
        # the robot's own body in the scan plane (None: a robot that hides nothing)
        self.half_body_m = None if footprint_m is None else (0.5 * float(footprint_m[0]),
                                                             0.5 * float(footprint_m[1]))
        self.monitor = ReflectorMonitor(tuple(landmarks.ids))

    def expected_visible(self, est: PoseEstimate, obstacles: Sequence[Obstacle],
                         silent: Sequence[str] = ()) -> list[str]:
        """Mapped reflectors a scanner that returns data (not in ``silent``) must see."""
        lm, ids = self.landmarks.xy_m, self.landmarks.ids
        used = [ids.index(r) for r in est.used]
        live = [t[:2] for t, n in zip(self.T_base_scanner, self.names, strict=True)
                if n not in silent]
        if not used or not live or not np.all(np.isfinite(est.pose)):
            return []
        scan_xy = transform_points(est.pose, np.array(live))
        lm_base = transform_points(inverse(est.pose), lm)
        pts = [o.points_xy for o in obstacles]
        rad = [np.full(len(o.points_xy), o.radius_m) for o in obstacles]
        P = np.concatenate(pts) if pts else np.zeros((0, 2))
        R = np.concatenate(rad) if rad else np.zeros(0)
        out: set[int] = set()
        for s, s_base in zip(scan_xy, live, strict=True):
            r = np.linalg.norm(lm - s, axis=1)
            reach = float(r[used].max())
            cand = np.flatnonzero((r >= self.min_range_m) & (r <= reach))
            if cand.size and self.half_body_m is not None:
                cand = cand[~body_blocked(s_base, lm_base[cand], self.half_body_m)]
            if cand.size:
                free = ~blocked(np.repeat(s[None], cand.size, 0), lm[cand], P, R)
                out.update(int(m) for m in cand[free])
        return [ids[m] for m in sorted(out)]

    def observe(self, est: PoseEstimate, obstacles: Sequence[Obstacle],
                unexplained_map_m: FloatArray | None, silent: Sequence[str] = ()
                ) -> tuple[str, ...]:
        """One station's measurement (``silent``: scanners without a return, which expect
        nothing); returns the faults named so far, each with what the robot did."""
        if est.status == "lost":
            return self.faults(est)
        seen_decoy = set(est.decoys)  # seen, doubled: neither missing nor moved
        expected = [r for r in self.expected_visible(est, obstacles, silent)
                    if r not in seen_decoy]
        self.monitor.update(dict(est.reflector_nis), expected, est.excluded, unexplained_map_m)
        return self.faults(est)

    def faults(self, est: PoseEstimate | None = None) -> tuple[str, ...]:
        left_out = set(est.excluded) | set(est.decoys) if est is not None else set()
        out = []
        for rid in self.monitor.moved():
            did = "excluded from the fix" if rid in left_out else "not in the fix"
            out.append(f"reflector {rid} moved (innovations above the gate): {did}")
        for rid in self.monitor.missing():
            out.append(f"reflector {rid} missing (not seen where it must be visible)")
        for rid in sorted(set(est.decoys) if est is not None else ()):
            out.append(f"reflector {rid}: a second target beside it (decoy?): excluded")
        out += [f"unmapped reflective target at ({x:.2f}, {y:.2f}) m: not used"
                for x, y in self.monitor.unmapped()]
        return tuple(out)
