"""The recorder's ``visualization_msgs/MarkerArray`` displays: the reflector map, the
detections of a scan instant and the walls of a printed unit."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from twin.core.detection import DetectionConfig, detect_batch
from twin.core.landmarks import LandmarkMap
from twin.core.scan import Scan
from twin.ros import conventions as C
from twin.ros import messages as M
from twin.world.schema import World

REFLECTOR_MARKER_HEIGHT_M = 1.0  # display only (assumption: the paper's reflector posts)
WALL_MARKER_COLOR = (0.6, 0.6, 0.6, 0.8)


def reflector_markers(ns: int, lm: LandmarkMap) -> Any:
    h = REFLECTOR_MARKER_HEIGHT_M
    ms = []
    for i, (rid, xy, d) in enumerate(zip(lm.ids, lm.xy_m, lm.diameter_m, strict=True)):
        T = (float(xy[0]), float(xy[1]), 0.0)
        ms.append(M.marker(ns, C.FRAME_MAP, "reflectors", i, M.MARKER_CYLINDER, T,
                           (float(d), float(d), h), M.color(1.0, 0.85, 0.0), z_m=0.5 * h))
        ms.append(M.marker(ns, C.FRAME_MAP, "reflector_ids", i, M.MARKER_TEXT, T,
                           (0.2, 0.2, 0.2), M.color(1.0, 1.0, 1.0), z_m=h + 0.15, text=rid))
    return M.marker_array(ms)


def detection_markers(ns: int, scans: Sequence[Scan], cfg: DetectionConfig,
                      lifetime_s: float) -> Any:
    b = detect_batch(scans, cfg)
    ms = []
    for k, s in enumerate(scans):
        pts = [(float(p[0]), float(p[1]), 0.0) for p in b.centre_scanner_m[b.scan_index == k]]
        d = cfg.diameter_m
        ms.append(M.marker(ns, s.scanner, "detections", k, M.MARKER_SPHERE_LIST,
                           (0.0, 0.0, 0.0), (2 * d, 2 * d, 2 * d), M.color(0.1, 1.0, 0.2),
                           points=pts, lifetime_s=lifetime_s))
    return M.marker_array(ms)


def wall_markers(ns: int, world: World, station: str) -> Any:
    """The printed unit's walls where they were meant to stand (nominal, map frame)."""
    uid = world.station(station).unit
    ms = []
    k = 0
    unit = world.unit(uid)
    t, h = unit.wall_thickness_m(world.walls), unit.wall_height_m(world.walls)
    for poly in unit.geometry.polylines:
        P = np.asarray(poly, float)
        for a, b in zip(P[:-1], P[1:], strict=True):
            d = b - a
            T = (float(0.5 * (a[0] + b[0])), float(0.5 * (a[1] + b[1])),
                 math.atan2(float(d[1]), float(d[0])))
            ms.append(M.marker(ns, C.FRAME_MAP, f"walls/{uid}", k, M.MARKER_CUBE, T,
                               (float(np.hypot(*d)) + t, t, h),
                               M.color(*WALL_MARKER_COLOR), z_m=0.5 * h))
            k += 1
    return M.marker_array(ms)
