"""The walls a piece's station must let the arm clear: the pieces touching it, standing.

Stations are chosen before the print order (:mod:`twin.building.order`), so a piece's station
is checked against every piece near it (an end-to-end, L or T joint) standing at full height,
the tool tilted away from them as the printer tilts it (:mod:`twin.world.tool_tilt`,
:func:`twin.world.arm_standing.arm_meets_boxes`): a pose that passes is clear in any order.
At a T-joint the through wall's path passes the butting wall's end; at its lowest layers the
elbow housing stands almost straight above the wrist and meets the butting wall when the
station is near the middle of the reach band, so a farther pose (the forearm sloping, the
elbow behind the wrist) is taken. What no candidate clears is left to the order's check
(``twin.building.contacts``, the ``ARM`` lines).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from twin.building.footprint import FloatArray
from twin.building.pieces import LAYER_HEIGHT_M, Piece
from twin.world.arm import ArmGeometry
from twin.world.arm_standing import arm_meets_boxes
from twin.world.tool_tilt import RAMP_M, WallBox, box_distance, tilt_from, wall_boxes

#: layers of a piece checked (first, last and evenly between), as twin.world.reach
CHECK_LAYERS = 6


def piece_boxes(p: Piece, wall_height_m: float, name: str = "") -> list[WallBox]:
    """A piece's solid at its full height as boxes (flush ends, as imported units)."""
    top = p.height_m if p.height_m is not None else wall_height_m
    half = 0.5 * p.wall.thickness_m
    pts = p.points(0.05) if p.wall.center is not None else \
        np.array([p.wall.point_at(p.s0_m), p.wall.point_at(p.s1_m)])
    return wall_boxes(name or p.wall.name, [pts], half, top, True)


def near_boxes(piece: Piece, others: Sequence[Piece], wall_height_m: float) -> list[WallBox]:
    """The boxes of the ``others`` (not the piece itself) within ``RAMP_M`` of its path."""
    pts = piece.points(0.05)
    xyz = np.concatenate([pts, np.zeros((len(pts), 1))], axis=1)
    out: list[WallBox] = []
    for k, o in enumerate(others):
        if o is piece:
            continue
        out.extend(b for b in piece_boxes(o, wall_height_m, f"piece{k}")
                   if float(box_distance(b, xyz).min()) < RAMP_M)
    return out


def clears_standing(arm: ArmGeometry, pose: tuple[float, float, float],
                    arm_base_xy: tuple[float, float], pts: FloatArray, n_layers: int,
                    boxes: Sequence[WallBox]) -> bool:
    """Whether the arm at ``pose`` prints the piece (path ``pts``) clear of ``boxes``."""
    if not boxes:
        return True
    z = np.asarray((np.arange(n_layers) + 0.5) * LAYER_HEIGHT_M, float)
    kk = np.unique(np.linspace(0, n_layers - 1, CHECK_LAYERS).round().astype(int))
    tilt = tilt_from(pts, z, boxes, arm.tool_m)
    return arm_meets_boxes(arm, pose, arm_base_xy, pts, z[kk], boxes, tilt) is None


def replan_in_order(pieces: Sequence[Piece], poses: list[Any], sequence: Sequence[int],
                    robot: Any, wall_height_m: float,
                    find: Callable[[Piece, Sequence[WallBox]], Any]) -> list[Any]:
    """Once the order is known: every station whose arm meets the pieces printed before it
    (``clears_standing`` with the actual standing set, whose tilt can differ from the all-
    neighbours check's) gets ``find(piece, standing boxes)``'s pose instead, if it finds one
    (``poses`` indexed like ``pieces``; a new list)."""
    out = list(poses)
    for k, i in enumerate(sequence):
        p, st = pieces[i], out[i]
        boxes = near_boxes(p, [pieces[j] for j in sequence[:k]], wall_height_m)
        n_layers = max(1, int(round((p.height_m or wall_height_m) / LAYER_HEIGHT_M)))
        pose = (st.xy[0], st.xy[1], math.radians(st.yaw_deg))
        if clears_standing(robot.arm, pose, robot.arm_base_xy_m, p.points(0.05), n_layers,
                           boxes):
            continue
        new = find(p, boxes)
        if new is not None:
            out[i] = new
    return out
