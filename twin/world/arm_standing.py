"""The arm printing a unit against the walls standing beside it, with the tool tilted as the
printer tilts it (:mod:`twin.world.tool_tilt`): the importer's and the heading search's link
model, the same lean the printer's MuJoCo IK is given.

Model: the nozzle tip on the path at each checked layer's nozzle height, the spherical wrist
(the A5 origin, where the A4, A5 and A6 axes meet) at ``tip + (lean, sqrt(tool_m^2 -
|lean|^2))``; A1 to A3 place the wrist (the planar chain of :mod:`twin.world.arm` in the
vertical plane through A1 and the wrist, elbow up) and A4 to A6 turn the tool, so A5 is the
angle between the forearm's A4 axis and the tool (checked against its range). The links are
capsules along their axes (:data:`twin.world.arm_clearance.LINKS`: upper arm, A3 housing,
forearm) and the wrist is its cylinder's circumscribed ball (``WRIST_ENVELOPE_M``); each axis
is sampled every ``AXIS_STEP_M`` and every sample's distance to every standing wall's box (flat
at flush ends, as the simulator's collision boxes) less the link's radius is the gap. The
print head and nozzle below the wrist are not checked (visual only in the MJCF, as in the
mission); the approach and leave moves are checked in MuJoCo by
:mod:`twin.mission.arm_contacts`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import wrap_angle
from twin.world.arm import (
    A1_MARGIN_RAD,
    JOINT_MARGIN_RAD,
    ArmGeometry,
    Vec,
    a1_path_rad,
    a1_shift_rad,
    a1_world_xy,
    planar_ik,
)
from twin.world.arm_clearance import CLEARANCE_M, LINKS, ArmConflict, link_segments
from twin.world.tool_tilt import WRIST_ENVELOPE_M, WallBox, box_distance, tool_leans

FloatArray = NDArray[np.float64]
AXIS_STEP_M = 0.02  # link axis sampling (assumption: within the 2 cm clearance)


def wrist_points(path_xy: FloatArray, nozzle_z_m: FloatArray, lean: FloatArray,
                 tool_m: float) -> FloatArray:
    """The wrist centre (k, p, 3) for the tips (p, 2) at the heights (k,) and leans (k, p, 2)."""
    p = np.asarray(path_xy, float)
    z = np.asarray(nozzle_z_m, float)
    up = np.sqrt(np.maximum(tool_m * tool_m - np.sum(lean * lean, axis=-1), 0.0))
    return np.concatenate([p[None] + lean, (z[:, None] + up)[..., None]], axis=-1)


def arm_meets_boxes(arm: ArmGeometry, T_world_base: Vec, arm_base_xy: Vec,
                    path_xy: FloatArray, nozzle_z_m: FloatArray, boxes: Sequence[WallBox],
                    tilt_from: Sequence[WallBox], clearance_m: float = CLEARANCE_M
                    ) -> ArmConflict | None:
    """The first (smallest-gap) place where the arm, reaching for the path points (p, 2) at
    the nozzle heights (k,) with the tool tilted away from ``tilt_from``, comes closer than
    ``clearance_m`` to a box of ``boxes``, or a posture the tilted arm cannot take (link
    ``"a1"``: the wrist's A1 path leaves A1's range less its margin, ``"reach"``, ``"a5"``;
    gap NaN); None when every posture clears."""
    p = np.asarray(path_xy, float)
    z = np.asarray(nozzle_z_m, float)
    lean = tool_leans(p, z, tilt_from, arm.tool_m)
    W = wrist_points(p, z, lean, arm.tool_m)  # (k, p, 3)
    a1 = a1_world_xy(T_world_base, arm_base_xy)
    d = W[..., :2] - a1
    r = np.hypot(d[..., 0], d[..., 1])
    u = d / np.maximum(r, 1e-9)[..., None]
    # A1: the bearing of the wrist (not the tip), on the branch of the tip's path
    ref = a1_path_rad(T_world_base, arm_base_xy, p)  # (p,)
    yaw = float(np.asarray(T_world_base, float)[2])
    a1_w = ref[None] + wrap_angle(yaw - np.arctan2(d[..., 1], d[..., 0]) - ref[None])
    if a1_shift_rad(np.concatenate([ref, a1_w.ravel()]), arm.a1_range_rad,
                    A1_MARGIN_RAD) is None:
        kw, iw = np.unravel_index(int(np.argmax(np.abs(a1_w - ref[None]))), a1_w.shape)
        return ArmConflict("", (float(p[iw, 0]), float(p[iw, 1])), float(z[kw]), "a1",
                           math.nan)
    ok, elbow, wrist_rz, _ = planar_ik(arm, r, W[..., 2] - arm.tool_m)
    # A5: the A4 axis (the elbow-wrist line turned by the forearm offset) against the tool
    fx, fz = arm.forearm_xz_m
    beta = np.arctan2(wrist_rz[..., 1] - elbow[..., 1], wrist_rz[..., 0] - elbow[..., 0]) \
        - math.atan2(fz, fx)
    f3 = np.concatenate([np.cos(beta)[..., None] * u, np.sin(beta)[..., None]], axis=-1)
    tool = np.concatenate([p[None] - W[..., :2], (z[:, None] - W[..., 2])[..., None]], -1)
    tool /= np.linalg.norm(tool, axis=-1, keepdims=True)
    a5 = np.arccos(np.clip(np.sum(f3 * tool, axis=-1), -1.0, 1.0))
    ok &= a5 <= arm.a5_range_rad[1] - JOINT_MARGIN_RAD
    if not ok.all():
        bad = np.nonzero(~ok)
        k, i = int(bad[0][0]), int(bad[1][0])
        link = "a5" if a5[k, i] > arm.a5_range_rad[1] - JOINT_MARGIN_RAD else "reach"
        return ArmConflict("", (float(p[i, 0]), float(p[i, 1])), float(z[k]), link, math.nan)
    if not boxes:
        return None
    seg, rad = link_segments(arm, elbow, wrist_rz)  # (k, p, 4, 2, 2) in (r, z)
    best: ArmConflict | None = None
    for li, (name, a, b, _) in enumerate(LINKS):
        ln = (b - a) * (arm.upper_m if name == "upper" else 1.0)
        s = np.linspace(0.0, 1.0, max(2, math.ceil(abs(ln) / AXIS_STEP_M) + 1))
        A, B = seg[..., li, 0, :], seg[..., li, 1, :]  # (k, p, 2)
        rz = A[..., None, :] + s[:, None] * (B - A)[..., None, :]  # (k, p, m, 2)
        xyz = np.concatenate([a1 + rz[..., :1] * u[..., None, :], rz[..., 1:]], axis=-1)
        radius = WRIST_ENVELOPE_M if name == "wrist" else float(rad[li])
        for bx in boxes:
            gap = box_distance(bx, xyz).min(axis=-1) - radius  # (k, p)
            kk, ii = np.unravel_index(int(np.argmin(gap)), gap.shape)
            g = float(gap[kk, ii])
            if g < clearance_m and (best is None or g < best.gap_m):
                best = ArmConflict(bx.name, (float(p[ii, 0]), float(p[ii, 1])), float(z[kk]),
                                   name, g)
    return best
