"""Stations for printable pieces: a pose per piece from which the arm reaches all of it.

A station is valid when (``twin.world.loader`` checks the same on load):
- every point of its piece lies in the arm's horizontal reach band ``reach_m`` from the A1
  axis, shrunk by ``reach_margin_m`` on both sides;
- the 2.4 x 1.4 m footprint keeps ``clearance_m + clearance_margin_m`` from every wall of the
  building, printed or still to come (all pieces);
- the footprint lies inside the plan rectangle.
- the arm prints it (``twin.world.arm_clearance.print_check``, what the loader checks too): its
  A1 path fits A1's +-185 deg from the heading, every point is reached nozzle down at every layer
  and the links clear the piece's own wall as it rises (``wall_height_m``: the world's wall
  height, which full-height pieces are printed to).

Candidates: the first heading of ``yaws_deg`` for every piece when it can (no turning
between stations: the mission turns on the spot, which next to a wall is a collision), the
others only for a piece no split covers at the first; positions on a grid around the piece.
The best is the one with the largest reach margin, and a pose outside the finished building
(``outside``: in the free region of home once every wall stands) beats any other: exterior
walls are printed from outside, so the rooms stay reachable through the walls still open and
no room has to be entered through a door once the shell stands. A piece no station covers is
split into more parts (up to ``max_split`` more); what still fails is reported with the
constraint that failed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from twin.building.footprint import FloatArray
from twin.building.pieces import LAYER_HEIGHT_M, Piece, split
from twin.building.standing import clears_standing, near_boxes
from twin.world.arm import ArmGeometry
from twin.world.arm_clearance import print_check
from twin.world.tool_tilt import WallBox

#: assumption: 10 cm off the reach band's ends: the top layers of 2.7 m walls are printed
#: at a nozzle height where the measured reach (models/robot/README.md) differs by cm, and
#: the robot stands within its localization error of the planned pose.
REACH_MARGIN_M = 0.1
#: assumption: 5 cm on top of the world's clearance for the stopping tolerance and the map.
CLEARANCE_MARGIN_M = 0.05
GRID_M = 0.1  # candidate position spacing (assumption: 1/14 of the footprint width)
#: The best-scored candidates per heading tried against the arm check (cost: a few ms each).
MAX_ARM_CHECKS = 40


@dataclass(frozen=True)
class RobotGeometry:
    footprint_m: tuple[float, float]
    arm_base_xy_m: tuple[float, float]
    reach_m: tuple[float, float]
    clearance_m: float
    arm: ArmGeometry = ArmGeometry()  # the planar arm (twin.world.arm), models/robot


@dataclass(frozen=True)
class StationPose:
    xy: tuple[float, float]
    yaw_deg: float
    reach_margin_m: float


@dataclass(frozen=True)
class Coverage:
    pieces: tuple[Piece, ...]  # covered pieces, one station each
    stations: tuple[StationPose, ...]
    uncovered: tuple[tuple[Piece, str], ...]  # piece and why no station covers it


def footprint_gaps(points: FloatArray, centres: FloatArray, yaw_rad: float,
                   length_m: float, width_m: float) -> FloatArray:
    """Smallest distance (m,) of the points (n, 2) to a footprint at each centre (m, 2)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    R = np.array([[c, -s], [s, c]])
    local = (points[None, :, :] - centres[:, None, :]) @ R  # world -> base frame
    q = np.abs(local) - np.array([0.5 * length_m, 0.5 * width_m])
    return np.asarray(np.linalg.norm(np.maximum(q, 0.0), axis=2).min(axis=1))


def a1_positions(centres: FloatArray, yaw_rad: float, arm_xy: tuple[float, float]) -> FloatArray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ax, ay = arm_xy
    return np.asarray(centres + np.array([c * ax - s * ay, s * ax + c * ay]))


def find_station(piece: Piece, walls_pts: list[tuple[FloatArray, float]], robot: RobotGeometry,
                 plan_lo: FloatArray, plan_hi: FloatArray, yaws_deg: tuple[float, ...],
                 outside: Callable[[FloatArray], NDArray[np.bool_]] | None = None,
                 wall_height_m: float = 0.0, *, standing: Sequence[WallBox] = (),
                 strict: bool = False) -> tuple[StationPose | None, str]:
    """The best station for one piece, or None and the reason (``wall_height_m`` > 0: only
    poses from which the arm prints it, see the module docstring; of those the best that
    also clears the ``standing`` boxes, :mod:`twin.building.standing`, if any does; with
    ``strict`` only such a pose)."""
    pts = piece.points(0.05)
    L, W = robot.footprint_m
    lo, hi = robot.reach_m[0] + REACH_MARGIN_M, robot.reach_m[1] - REACH_MARGIN_M
    mid = pts.mean(axis=0)
    R = hi + math.hypot(*robot.arm_base_xy_m)
    g = np.arange(-R, R + 1e-9, GRID_M)
    X, Y = np.meshgrid(g, g, indexing="ij")
    centres = np.stack([X.ravel(), Y.ravel()], axis=1) + mid
    need = robot.clearance_m + CLEARANCE_MARGIN_M
    best: tuple[float, StationPose] | None = None
    n_reach = n_clear = 0
    for k, yaw_deg in enumerate(yaws_deg):
        yaw = math.radians(yaw_deg)
        a1 = a1_positions(centres, yaw, robot.arm_base_xy_m)
        r = np.linalg.norm(pts[None, :, :] - a1[:, None, :], axis=2)
        margin = np.minimum(r.min(axis=1) - lo, hi - r.max(axis=1))
        ok = margin >= 0.0
        n_reach += int(ok.sum())
        cand = centres[ok]
        if not len(cand):
            continue
        half = 0.5 * np.array([L, W])
        corners = np.abs(np.array([[math.cos(yaw), -math.sin(yaw)],
                                   [math.sin(yaw), math.cos(yaw)]])) @ half
        inside = np.all((cand - corners >= plan_lo) & (cand + corners <= plan_hi), axis=1)
        keep = inside.copy()
        for wp, half_t in walls_pts:
            idx = np.nonzero(keep)[0]
            if not len(idx):
                break
            near = np.linalg.norm(wp - mid, axis=1) < R + math.hypot(L, W)
            if near.any():
                gap = footprint_gaps(wp[near], cand[idx], yaw, L, W) - half_t
                keep[idx[gap < need]] = False
        n_clear += int(keep.sum())
        if not keep.any():
            continue
        # prefer the first heading (no turning) unless another gives far more reach margin
        score = margin[ok][keep] - 0.05 * k
        if outside is not None:
            score = score + 10.0 * outside(cand[keep])
        order = np.argsort(-score, kind="stable")[:MAX_ARM_CHECKS]
        if wall_height_m > 0:
            h = piece.height_m if piece.height_m is not None else wall_height_m
            n_layers = max(1, int(round(h / LAYER_HEIGHT_M)))
            half_t = 0.5 * piece.wall.thickness_m
            printable = [int(j) for j in order if print_check(
                robot.arm, (*cand[keep][j], yaw), robot.arm_base_xy_m, pts, LAYER_HEIGHT_M,
                n_layers, half_t) is None]
            if not printable:
                continue
            first = next((j for j in printable if clears_standing(
                robot.arm, (*cand[keep][j], yaw), robot.arm_base_xy_m, pts, n_layers,
                standing)), None if strict else printable[0])
            if first is None:
                continue
            order = np.array([first])
        j = int(order[0])
        if best is None or score[j] > best[0]:
            c = cand[keep][j]
            best = (float(score[j]), StationPose((round(float(c[0]), 3), round(float(c[1]), 3)),
                                                 yaw_deg, float(margin[ok][keep][j])))
    if best is not None:
        return best[1], ""
    if n_reach == 0:
        return None, (f"no pose reaches all of its {piece.length_m:.2f} m within "
                      f"[{lo:.2f}, {hi:.2f}] m of A1")
    if n_clear:
        return None, ("no pose within reach and clear of the walls lets the arm print it "
                      "(A1 range, reach at the top layers or the links against its own wall)")
    return None, (f"no pose within reach keeps the {L} x {W} m footprint {need:.2f} m clear "
                  "of every wall and inside the plan")


def cover(pieces: list[Piece], robot: RobotGeometry, plan_lo: FloatArray, plan_hi: FloatArray,
          yaws_deg: tuple[float, ...], *, max_split: int = 4,
          outside: Callable[[FloatArray], NDArray[np.bool_]] | None = None,
          wall_height_m: float = 0.0, progress: bool = False) -> Coverage:
    """A station for every piece (splitting pieces that one station cannot print;
    ``progress``: a progress bar on stderr)."""
    walls_pts = [(p.points(0.05), 0.5 * p.wall.thickness_m) for p in pieces]
    done: list[Piece] = []
    poses: list[StationPose] = []
    failed: list[tuple[Piece, str]] = []
    reach_len = 2.0 * math.sqrt(max(0.0, (robot.reach_m[1] - REACH_MARGIN_M) ** 2
                                    - (robot.footprint_m[1] / 2 + robot.clearance_m) ** 2))
    for piece in tqdm(pieces, desc="stations", unit="piece", disable=not progress, leave=False):
        n0 = max(1, math.ceil(piece.length_m / reach_len))
        tries = [(yaws_deg[:1], n) for n in range(n0, n0 + max_split)] + \
            [(yaws_deg, n) for n in range(n0, n0 + max_split)]
        # first a split and pose whose arm clears the pieces this one touches (standing, the
        # tool tilted: twin.building.standing), else the first the arm prints at all
        for strict, (yaws, n) in [(True, t) for t in tries] + [(False, t) for t in tries]:
            if strict and wall_height_m <= 0:
                continue
            parts = split(piece, n)
            others = [q for q in pieces if q is not piece] + parts
            found = [find_station(p, walls_pts, robot, plan_lo, plan_hi, yaws, outside,
                                  wall_height_m,
                                  standing=near_boxes(p, others, wall_height_m)
                                  if wall_height_m > 0 else (), strict=strict)
                     for p in parts]
            if all(f[0] is not None for f in found):
                done.extend(parts)
                poses.extend(f[0] for f in found if f[0] is not None)
                break
        else:
            failed.extend((p, why) for p, (st, why) in zip(parts, found, strict=True)
                          if st is None)
            for p, (st, _) in zip(parts, found, strict=True):
                if st is not None:
                    done.append(p)
                    poses.append(st)
    return Coverage(tuple(done), tuple(poses), tuple(failed))
