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

from twin.core.consistency import DECOY_RADIUS_M, ReflectorMonitor
from twin.core.footprint import footprint_blocks
from twin.core.geometry import inverse, transform_points
from twin.core.landmarks import LandmarkMap
from twin.core.localizer import PoseEstimate
from twin.core.map_store import MapStore, as_store
from twin.robot.occupancy import Obstacle
from twin.world.scanners import OWN_POCKET_M
from twin.world.schema import World

FloatArray = NDArray[np.float64]
# Assumption: a sight line that passes an obstacle point closer than its radius plus 2 cm
# (half a beam's spread at a few metres, and the plan's sampling) is blocked.
SIGHT_MARGIN_M = 0.02
# A corner scanner sits in a pocket of the body within OWN_POCKET_M (0.3 m, the world
# loader's check of the footprint); past that, a sight line that enters the footprint grown by
# the sight margin is blocked by the robot itself. Beams leaving along an edge are thus not
# expected within asin(0.02 / 0.3) = 4 degrees of it (conservative: no false "missing").
# Assumption: a reflector knocked or re-set on site lands within 1 m of its mapped place (a
# pole's footing, a tripod's spread); an unmapped target that keeps appearing that near a
# reflector no longer seen there is that reflector, moved; farther away it is a new target.
MOVED_RADIUS_M = 1.0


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
    """The monitor's sight lines through the robot's footprint: grown by the sight margin,
    the scanner's own pocket free (:func:`twin.core.footprint.footprint_blocks`)."""
    return footprint_blocks(scan_xy, targets_xy, half_xy, margin_m=margin_m, pocket_m=pocket_m)


class MissionMonitor:
    """Feeds the reflector monitor once per station; ``faults()`` names what it found."""

    def __init__(self, landmarks: LandmarkMap | MapStore,
                 T_base_scanner: Sequence[Sequence[float]],
                 min_range_m: float, scanner_names: Sequence[str] = (),
                 footprint_m: Sequence[float] | None = None) -> None:
        self.store = as_store(landmarks)  # the map's owner (read, never copied)
        self.T_base_scanner = [np.asarray(t, float) for t in T_base_scanner]
        self.names = tuple(scanner_names) or tuple(str(i) for i in range(len(T_base_scanner)))
        self.min_range_m = min_range_m
        # the robot's own body in the scan plane (None: a robot that hides nothing)
        self.half_body_m = None if footprint_m is None else (0.5 * float(footprint_m[0]),
                                                             0.5 * float(footprint_m[1]))
        self.monitor = ReflectorMonitor(tuple(self.landmarks.ids))
        # evidence for the cause of a fault: the scanners that returned data at each mapped
        # reflector's latest sighting; the reflectors seen doubled (a decoy beside) lately
        self.live_when_seen: dict[str, frozenset[str]] = {}
        self.silent_explains: dict[str, tuple[str, ...]] = {}
        self.decoy_fixes: dict[str, int] = {}


    @property
    def landmarks(self) -> LandmarkMap:
        return self.store.landmarks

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
        live = frozenset(self.names) - set(silent)
        seen = set(est.used) | set(est.excluded) | seen_decoy
        for rid in seen:
            self.live_when_seen[rid] = live
            self.silent_explains.pop(rid, None)
        w = self.monitor.config.window
        for rid in list(self.decoy_fixes):  # a decoy is remembered for one NIS window
            self.decoy_fixes[rid] -= 1
            if self.decoy_fixes[rid] <= 0:
                del self.decoy_fixes[rid]
        for rid in seen_decoy:
            self.decoy_fixes[rid] = w
        expected = []
        for r in self.expected_visible(est, obstacles, silent):
            if r in seen:
                expected.append(r)
                continue
            # not seen: if a scanner now silent was live at its latest sighting, that scanner
            # may have been the only one to see it: the dead scanner explains it, not "missing"
            dead = sorted(self.live_when_seen.get(r, frozenset()) & set(silent))
            if dead:
                self.silent_explains[r] = tuple(dead)
            else:
                expected.append(r)
        excluded = [r for r in est.excluded if r not in seen_decoy]
        self.monitor.update(dict(est.reflector_nis), expected, excluded, unexplained_map_m)
        return self.faults(est)

    def _moved_to(self, rid: str) -> tuple[float, float] | None:
        """The unmapped target nearest ``rid``'s mapped place within MOVED_RADIUS_M, if any."""
        xy = self.landmarks.xy_m[self.landmarks.ids.index(rid)]
        near = [(float(np.hypot(x - xy[0], y - xy[1])), (x, y))
                for x, y in self.monitor.unmapped()]
        near = [n for n in near if n[0] <= MOVED_RADIUS_M]
        return min(near)[1] if near else None

    def faults(self, est: PoseEstimate | None = None) -> tuple[str, ...]:
        left_out = set(est.excluded) | set(est.decoys) if est is not None else set()
        out = []
        decoys = set(est.decoys) if est is not None else set()
        beside = decoys | set(self.decoy_fixes)  # a second target seen beside it lately
        for rid in self.monitor.moved():
            if rid in beside:
                continue  # its high innovations have a cause with evidence: the decoy
            did = "excluded from the fix" if rid in left_out else "not in the fix"
            out.append(f"reflector {rid} moved (innovations above the gate): {did}")
        moved_to: list[tuple[float, float]] = []
        for rid in self.monitor.missing():
            to = self._moved_to(rid)
            if to is None:
                out.append(f"reflector {rid} missing (not seen where it must be visible)")
                continue
            moved_to.append(to)
            xy = self.landmarks.xy_m[self.landmarks.ids.index(rid)]
            out.append(f"reflector {rid} moved {float(np.hypot(to[0] - xy[0], to[1] - xy[1])):.2f}"
                       f" m (not seen at its place, a target at ({to[0]:.2f}, {to[1]:.2f}) m "
                       "instead): not in the fix")
        for rid, dead in sorted(self.silent_explains.items()):
            out.append(f"reflector {rid} unseen since scanner {', '.join(dead)} went silent "
                       "(the scanner live when it was last seen): explained by the scanner")
        for rid in sorted(beside & (decoys | set(self.monitor.moved()))):
            out.append(f"reflector {rid}: decoy beside it (a second target within "
                       f"{DECOY_RADIUS_M} m): excluded")
        out += [f"unmapped reflective target at ({x:.2f}, {y:.2f}) m: not used"
                for x, y in self.monitor.unmapped() if (x, y) not in moved_to]
        return tuple(out)
