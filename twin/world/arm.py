"""The arm as the world loader checks it: a planar model of the nozzle-down arm, from the MJCF.

Model (``models/robot/robot.xml``): with the nozzle pointing straight down and A4 = A6 = 0 the
arm lies in the vertical plane through the A1 axis and the nozzle, so A1 is the bearing of the
target from the A1 axis (A1 turns about -z: ``A1 = -atan2(dy, dx)`` in the base frame) and the
rest is a planar two-link chain: the A2 axis at ``shoulder_rz_m`` (radial offset, height above
the floor), the upper arm ``upper_m`` to A3, the forearm vector ``forearm_xz_m`` (A3 to the A5
axis, in the A3 frame), the tool ``tool_m`` straight down from A5 to the nozzle tip. Elbow up
(the posture the printer's IK keeps from ``print_ready``). A target (r, z) is reachable when
this chain closes within the A2, A3 and A5 joint ranges (A5 = 90 deg - A2 - A3 holds the tool
vertical).

One arm, one source, two solvers: this closed form and the simulator's IK (damped least squares
on the compiled model: :func:`twin.sim.ik.solve_ik`, the printer's warm-started
:class:`twin.sim.arm_ik.ArmIK`) come from the same MJCF (read here, compiled there). The loader,
the importer (:mod:`twin.building`) and the printer's choice of the A1 turn
(:func:`a1_path_rad`, :func:`a1_shift_rad`) use the closed form: ``twin.world`` imports no
MuJoCo, and a station's check solves thousands of targets at once (vectorised, milliseconds)
where the MuJoCo IK takes about 1 ms per target; ``tests/test_arm_reach.py`` holds the two
against each other. Link clearance and the whole print check: :mod:`twin.world.arm_clearance`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.etree import ElementTree

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Vec = Sequence[float] | FloatArray  # a pose (x, y, yaw) or a point
#: A1's bearing in the IK differs from the plane model's by the wrist's small out-of-plane
#: moves (A4 != 0 in the nullspace); assumption: 2 deg kept off the stops for that.
A1_MARGIN_RAD = math.radians(2.0)
#: Kept off the A2/A3/A5 stops (assumption: the IK's joint margin is 1e-4 rad; 1 deg leaves
#: room for the localization error moving the target).
JOINT_MARGIN_RAD = math.radians(1.0)
@dataclass(frozen=True)
class ArmGeometry:
    """Planar nozzle-down arm (defaults: models/robot/robot.xml, KR 90 R3100-like)."""

    a1_range_rad: tuple[float, float] = (-3.2289, 3.2289)
    a2_range_rad: tuple[float, float] = (-2.4435, -0.0873)
    a3_range_rad: tuple[float, float] = (-2.0944, 2.7053)
    a5_range_rad: tuple[float, float] = (-2.1380, 2.1380)
    shoulder_rz_m: tuple[float, float] = (0.35, 1.275)  # A2 axis: from A1 axis, above floor
    upper_m: float = 1.35  # A2 -> A3
    forearm_xz_m: tuple[float, float] = (1.4, -0.041)  # A3 -> A5 axis in the A3 frame
    tool_m: float = 0.515  # A5 axis -> nozzle tip (a6 origin + nozzle site)


def _floats(text: str | None, n: int, what: str) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in (text or "").split())
    except ValueError:
        v = ()
    if len(v) != n:
        raise ValueError(f"{what}: {n} numbers")
    return v


def arm_geometry(xml: ElementTree.Element) -> ArmGeometry:
    """The planar arm of an MJCF robot (bodies arm_base_link, a1_link..a6_link, joints
    a1..a5, site nozzle_site); ValueError naming what is missing."""
    bodies = {b.get("name"): b for b in xml.iter("body")}
    joints = {j.get("name"): j for j in xml.iter("joint")}

    def pos(name: str) -> tuple[float, ...]:
        if name not in bodies:
            raise ValueError(f"a body {name!r}")
        return _floats(bodies[name].get("pos", "0 0 0"), 3, f"body {name} pos")

    def rng(name: str) -> tuple[float, float]:
        if name not in joints:
            raise ValueError(f"a joint {name!r}")
        lo, hi = _floats(joints[name].get("range"), 2, f"joint {name} range")
        return lo, hi

    base, a2, a3, a4, a5, a6 = (pos(n) for n in ("arm_base_link", "a2_link", "a3_link",
                                                  "a4_link", "a5_link", "a6_link"))
    site = bodies["a6_link"].find("site[@name='nozzle_site']")
    if site is None:
        raise ValueError("a site 'nozzle_site' in a6_link")
    nozzle = _floats(site.get("pos"), 3, "site nozzle_site pos")
    return ArmGeometry(a1_range_rad=rng("a1_joint"), a2_range_rad=rng("a2_joint"),
                       a3_range_rad=rng("a3_joint"), a5_range_rad=rng("a5_joint"),
                       shoulder_rz_m=(a2[0], base[2] + a2[2]), upper_m=a3[0],
                       forearm_xz_m=(a4[0] + a5[0], a4[2] + a5[2]), tool_m=a6[0] + nozzle[0])


def _base_xy(T_world_base: Vec, points_world: FloatArray
             ) -> tuple[FloatArray, FloatArray]:
    x, y, yaw = (float(v) for v in T_world_base)
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(points_world, float) - np.array([x, y])
    return c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]


def a1_world_xy(T_world_base: Vec, arm_base_xy: Vec) -> FloatArray:
    """The A1 axis in the world for a base pose."""
    x, y, yaw = (float(v) for v in T_world_base)
    c, s = math.cos(yaw), math.sin(yaw)
    ax, ay = float(arm_base_xy[0]), float(arm_base_xy[1])
    return np.array([x + c * ax - s * ay, y + s * ax + c * ay])


# -- A1 -------------------------------------------------------------------------------------
def a1_path_rad(T_world_base: Vec, arm_base_xy: Vec,
                points_world: FloatArray) -> FloatArray:
    """A1 along a print path (n, 2) in print order, unwrapped, starting from the principal
    bearing of its first point (the printer's IK cold start, ``twin.mission.printing.a1_start``)."""
    bx, by = _base_xy(T_world_base, points_world)
    a = -np.arctan2(by - arm_base_xy[1], bx - arm_base_xy[0])
    return np.asarray(np.unwrap(a))


def a1_shift_rad(a1_path: FloatArray, a1_range_rad: tuple[float, float],
                 margin_rad: float = A1_MARGIN_RAD) -> float | None:
    """The turn (0, +2 pi, -2 pi; the first that works) that puts the whole A1 path inside
    the joint range less the margin, or None when its span does not fit."""
    lo, hi = a1_range_rad[0] + margin_rad, a1_range_rad[1] - margin_rad
    a0, a1 = float(np.min(a1_path)), float(np.max(a1_path))
    for k in (0.0, 2.0 * math.pi, -2.0 * math.pi):
        if lo <= a0 + k and a1 + k <= hi:
            return k
    return None


def planar_ik(arm: ArmGeometry, r_m: FloatArray, z_m: FloatArray,
              margin_rad: float = JOINT_MARGIN_RAD
              ) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]:
    """Elbow-up nozzle-down chain for targets at horizontal distance ``r_m`` from A1 and
    nozzle height ``z_m`` (broadcast): (reachable within the joint ranges less
    ``margin_rad``, elbow (.., 2) and
    wrist (.., 2) positions as (r, z), joint angles A2, A3, A5 (.., 3))."""
    r, z = np.broadcast_arrays(np.asarray(r_m, float), np.asarray(z_m, float))
    sr, sz = arm.shoulder_rz_m
    fx, fz = arm.forearm_xz_m
    l1, l2 = arm.upper_m, math.hypot(fx, fz)
    gamma = math.atan2(fz, fx)  # the forearm vector's angle in the A3 frame (rot about +y)
    vr, vz = r - sr, z + arm.tool_m - sz
    d = np.hypot(vr, vz)
    cos_c = (l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-9))
    closes = np.abs(cos_c) <= 1.0
    alpha1 = np.arctan2(vz, vr) + np.arccos(np.clip(cos_c, -1.0, 1.0))  # upper arm, up +
    er, ez = sr + l1 * np.cos(alpha1), sz + l1 * np.sin(alpha1)
    alpha2 = np.arctan2(z + arm.tool_m - ez, r - er)  # elbow -> wrist
    q2 = -alpha1
    phi = gamma - alpha2  # A2 + A3 (rotations about +y turn the plane clockwise)
    q3 = phi - q2
    q5 = 0.5 * math.pi - phi
    m = margin_rad
    ok = closes.copy()
    for q, (lo, hi) in ((q2, arm.a2_range_rad), (q3, arm.a3_range_rad),
                        (q5, arm.a5_range_rad)):
        ok &= (q >= lo + m) & (q <= hi - m)
    return (ok, np.stack([er, ez], -1), np.stack([r, z + arm.tool_m], -1),
            np.stack([q2, q3, q5], -1))


def reach_band_m(arm: ArmGeometry, nozzle_z_m: FloatArray, step_m: float = 0.01,
                 margin_rad: float = JOINT_MARGIN_RAD) -> tuple[float, float]:
    """Horizontal distances from A1 the arm reaches nozzle down at EVERY given height
    (the intersection of the bands; (nan, nan) when empty)."""
    r = np.arange(0.0, 4.0, step_m)
    z = np.asarray(nozzle_z_m, float)[None, :]
    ok = planar_ik(arm, r[:, None], z, margin_rad)[0].all(axis=1)
    return (float(r[ok].min()), float(r[ok].max())) if ok.any() else (math.nan, math.nan)
