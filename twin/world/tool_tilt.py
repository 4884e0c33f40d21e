"""The print head's tilt beside a standing wall: one model for the printer's IK and the importer.

A unit ends flush against a wall printed before it (an end-to-end, L or T joint) or passes the
end of one that butts into it. With the nozzle vertical the wrist (``a5_wrist_collision``, a
cylinder r 0.1 m, half length 0.12 m, centred on the spherical wrist 0.515 m above the tip,
models/robot) stands over the joint and meets that wall. The 6-axis arm tilts the tool
instead: the tip stays on the bead's target (the bead is where the tip is) and the wrist leans
away from the standing wall, by the horizontal **lean** vector ``w`` (the wrist centre at
``tip + (w, sqrt(tool_m^2 - |w|^2))``, tilt ``asin(|w| / tool_m)``).

Rule (per path point p and nozzle height z): for every standing wall's box (a straight piece of
its solid, flat at flush ends), ``d`` = the distance from the untilted wrist centre
``(p, z + tool_m)`` to the box, ``n`` = the horizontal unit vector from the box's nearest
point to p; the full lean ``F = WRIST_NEED_M + (REACH_M - WRIST_NEED_M) |n . t|`` (t the
path's direction: ``REACH_M`` where the path ends flush against the wall, ``WRIST_NEED_M``
where it passes the end of a wall butting into it); ``w . n >= F g(d) / REACH_M`` for every
wall combined so that ``w . n >= g(d)`` for every wall (cyclic projections), capped at
``MAX_LEAN_M``, with ``g(d) = REACH_M *
smoothstep(1 - d / RAMP_M)``: the full lean ``REACH_M`` at the wall (35 deg; the wrist's
circumscribed ball ``hypot(0.1, 0.12) = 0.156 m`` plus ``CLEARANCE_M`` needs 0.176 m, 20 deg,
the elbow housing more, ``REACH_M``'s comment), none a ramp ``RAMP_M`` away, smooth (C1)
between; ``g(d) + d >= REACH_M`` for every d because ``RAMP_M >= 1.125 REACH_M`` (``max 3x -
2x^2 = 9/8``). A unit whose vertical tool keeps its wrist ``WRIST_NEED_M`` from every wall
(at every point and layer) is printed untilted. Walls on opposite sides
cancel: no tilt clears both, which the link model
(:mod:`twin.world.arm_standing`) reports. No standing wall near: no tilt (the paper's worlds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.world.arm_clearance import CLEARANCE_M
from twin.world.schema import World

FloatArray = NDArray[np.float64]
#: a5_wrist_collision (cylinder r 0.1 m, half length 0.12 m): its circumscribed ball's radius
WRIST_ENVELOPE_M = math.hypot(0.1, 0.12)
#: what the vertical tool's wrist needs: a wall closer than this to its centre calls for tilt
WRIST_NEED_M = WRIST_ENVELOPE_M + CLEARANCE_M  # 0.176 m (20.0 deg of tilt)
#: the lean at a wall face: 35 deg (0.295 m). The wrist alone needs 20 deg; reaching obliquely
#: for a joint at the lowest layers the elbow housing (a3_housing_collision, box 0.6 x 0.4 x
#: 0.4 m) stands almost straight above the wrist and needs ~0.3 m (measured on the FZK-Haus's
#: S3 and S7 with tests/test_tool_tilt.py's MuJoCo check: 0.25 m left contacts, 0.30 m none)
REACH_M = 0.515 * math.sin(math.radians(35.0))
#: assumption: the lean ramps in over 0.4 m (>= 1.125 REACH_M, module docstring), ~4 s at
#: the 0.1 m/s print speed, so the wrist's extra joint speed stays small
RAMP_M = 0.4
PROJECTIONS = 8  # rounds of the cyclic projections (two walls at a right angle: exact in 1)
#: the largest lean (0.364 m: 45 deg; assumption: A5 stays off its stops, checked by the link
#: model), reached where two walls meet at the joint (an L or T corner)
MAX_LEAN_M = 0.515 * math.sin(math.radians(45.0))


@dataclass(frozen=True)
class WallBox:
    """One straight piece of a standing wall's solid: axis from ``p0`` to ``p1`` (plan),
    half thickness, top height (from the floor)."""

    name: str
    p0: tuple[float, float]
    p1: tuple[float, float]
    half_t_m: float
    top_m: float


def wall_boxes(name: str, polylines: Sequence[FloatArray], half_t_m: float, top_m: float,
               flush_ends: bool) -> list[WallBox]:
    """The boxes of a unit's polylines (each (n, 2)), as the simulator's collision boxes
    (``twin.sim.wall_chunks.add_walls``): every segment overhung by half the thickness at both
    ends (closing the corners between segments), none at a flush unit's two path ends."""
    segs = [(np.asarray(p[i], float), np.asarray(p[i + 1], float))
            for p in polylines for i in range(len(p) - 1)]
    out = []
    for i, (a, b) in enumerate(segs):
        u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
        lo = 0.0 if flush_ends and i == 0 else half_t_m
        hi = 0.0 if flush_ends and i == len(segs) - 1 else half_t_m
        a, b = a - lo * u, b + hi * u
        out.append(WallBox(name, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])),
                           half_t_m, top_m))
    return out


def box_local(box: WallBox, xy: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray,
                                                      FloatArray, float, float]:
    """Points (.., 2) in the box's frame: along (from its centre), across, the axis and
    normal unit vectors, half length, half thickness."""
    a, b = np.asarray(box.p0, float), np.asarray(box.p1, float)
    L = max(float(np.linalg.norm(b - a)), 1e-12)
    u = (b - a) / L
    nrm = np.array([-u[1], u[0]])
    d = np.asarray(xy, float) - 0.5 * (a + b)
    return d @ u, d @ nrm, u, nrm, 0.5 * L, box.half_t_m


def box_distance(box: WallBox, xyz: FloatArray) -> FloatArray:
    """Distance (..,) of points (.., 3) to the box (0 inside)."""
    s, t, *_, hl, hw = box_local(box, xyz[..., :2])
    dx = np.maximum(np.abs(s) - hl, 0.0)
    dy = np.maximum(np.abs(t) - hw, 0.0)
    dz = np.maximum(xyz[..., 2] - box.top_m, 0.0)
    return np.asarray(np.sqrt(dx * dx + dy * dy + dz * dz), float)


def _away(box: WallBox, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Plan distance (n,) of points (n, 2) to the box and the horizontal unit vector (n, 2)
    from its nearest point to them (on a face: the face's outward normal)."""
    s, t, u, nrm, hl, hw = box_local(box, xy)
    ex, ey = np.abs(s) - hl, np.abs(t) - hw
    dx, dy = np.maximum(ex, 0.0), np.maximum(ey, 0.0)
    dist = np.hypot(dx, dy)
    # on or inside the box: the face with the larger excess (the nearer face from inside)
    fx = np.where(dist > 1e-9, dx, (ex >= ey).astype(float))
    fy = np.where(dist > 1e-9, dy, (ex < ey).astype(float))
    v = (np.sign(s) + (s == 0))[:, None] * fx[:, None] * u + \
        (np.sign(t) + (t == 0))[:, None] * fy[:, None] * nrm
    return dist, v / np.maximum(np.linalg.norm(v, axis=1), 1e-12)[:, None]


def smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return np.asarray(x * x * (3.0 - 2.0 * x), float)


def path_tangents(path_xy: FloatArray) -> FloatArray:
    """Unit tangents (n, 2) of a densely sampled path (n, 2) in print order."""
    p = np.asarray(path_xy, float)
    t = np.gradient(p, axis=0) if len(p) > 1 else np.array([[1.0, 0.0]])
    return np.asarray(t / np.maximum(np.linalg.norm(t, axis=1), 1e-12)[:, None], float)


def tool_leans(path_xy: FloatArray, nozzle_z_m: FloatArray, boxes: Sequence[WallBox],
               tool_m: float, tangents: FloatArray | None = None) -> FloatArray:
    """The wrist's horizontal lean (k, n, 2) for the path points (n, 2) at the nozzle
    heights (k,) (module docstring's rule; ``tangents`` (n, 2): the path's direction there,
    default from the points, densely sampled); zeros where no standing wall is near."""
    p = np.asarray(path_xy, float)
    z = np.asarray(nozzle_z_m, float)
    tan = path_tangents(p) if tangents is None else np.asarray(tangents, float)
    need, away = [], []
    for b in boxes:
        dist, n = _away(b, p)
        if float(dist.min()) >= RAMP_M:
            continue
        dz = np.maximum(z + tool_m - b.top_m, 0.0)  # (k,) the wrist above the wall's top
        d3 = np.hypot(dist[None, :], dz[:, None])  # (k, n)
        ahead = np.abs(np.sum(n * tan, axis=1))  # 1: the wall ahead (flush end), 0: beside
        full = WRIST_NEED_M + (REACH_M - WRIST_NEED_M) * ahead  # (n,)
        need.append(full[None, :] * smoothstep(1.0 - d3 / RAMP_M))
        away.append(np.broadcast_to(n[None], (len(z), len(p), 2)))
    w = np.zeros((len(z), len(p), 2))
    # the lean that meets every wall's need along its own direction (w . n_j >= g_j):
    # cyclic projections onto the half-planes (continuous in the inputs: a smooth path)
    for _ in range(PROJECTIONS if len(need) > 1 else 1):
        for g, n in zip(need, away, strict=True):
            short = np.where(g > 0.0, np.maximum(g - np.sum(w * n, axis=-1), 0.0), 0.0)
            w = w + short[..., None] * n
    m = np.linalg.norm(w, axis=-1, keepdims=True)
    return np.asarray(np.where(m > MAX_LEAN_M, w * (MAX_LEAN_M / np.maximum(m, 1e-12)), w),
                      float)


def tool_axis(lean: FloatArray, tool_m: float) -> FloatArray:
    """The nozzle's z axis (.., 3): from the wrist towards the tip (straight down: no lean)."""
    w = np.asarray(lean, float) / tool_m
    c = np.sqrt(np.maximum(1.0 - np.sum(w * w, axis=-1), 0.0))
    return np.concatenate([-w, -c[..., None]], axis=-1)


def tilt_deg(lean: FloatArray, tool_m: float) -> FloatArray:
    return np.degrees(np.arcsin(np.clip(np.linalg.norm(lean, axis=-1) / tool_m, 0.0, 1.0)))


def unit_boxes(world: World, unit_id: str, top_m: float | None = None) -> list[WallBox]:
    """A unit's wall standing to ``top_m`` (default: its full height) as boxes."""
    u = world.unit(unit_id)
    top = u.wall_height_m(world.walls) if top_m is None else top_m
    return wall_boxes(u.id, u.geometry.polylines, 0.5 * u.wall_thickness_m(world.walls), top,
                      u.flush_ends)


def wrist_gap_m(path_xy: FloatArray, nozzle_z_m: FloatArray, boxes: Sequence[WallBox],
                tool_m: float) -> float:
    """The smallest distance from the vertical tool's wrist centre to a box (inf: none)."""
    p = np.asarray(path_xy, float)
    z = np.asarray(nozzle_z_m, float)
    gap = math.inf
    for b in boxes:
        dz = np.maximum(z + tool_m - b.top_m, 0.0)
        gap = min(gap, float(np.hypot(_away(b, p)[0][None, :], dz[:, None]).min()))
    return gap


def tilt_from(path_xy: FloatArray, nozzle_z_m: FloatArray, boxes: Sequence[WallBox],
              tool_m: float) -> tuple[WallBox, ...]:
    """The standing boxes a unit's tool tilts away from: the near ones (``RAMP_M`` from its
    path, (n, 2) densely sampled) when the vertical tool's wrist comes within
    ``WRIST_NEED_M`` of one at some point and layer, else none (printed untilted)."""
    p = np.asarray(path_xy, float)
    near = tuple(b for b in boxes if float(_away(b, p)[0].min()) < RAMP_M)
    if wrist_gap_m(p, nozzle_z_m, near, tool_m) >= WRIST_NEED_M:
        return ()
    return near


def tilt_boxes(world: World, unit_id: str, boxes: Sequence[WallBox]) -> tuple[WallBox, ...]:
    """:func:`tilt_from` for a unit of a world (its path every 5 cm, every layer)."""
    u = world.unit(unit_id)
    z = np.asarray((np.arange(u.n_layers(world.walls)) + 0.5) * world.walls.layer_height_m,
                   float)
    return tilt_from(u.geometry.points(0.05), z, boxes, world.robot.arm.tool_m)


#: the stowed wrist's height (models/robot keyframe ``home``: nozzle 1.28 m + tool 0.515 m);
#: a wall as tall within the arm's reach can be swept by a joint-space ramp from the stow
STOWED_WRIST_Z_M = 1.8


def tall_walls_near(world: World, unit_id: str, boxes: Sequence[WallBox],
                    within_m: float = 3.0) -> bool:
    """Whether the unit's own wall or a standing one within ``within_m`` of its path rises
    above the stowed wrist (``STOWED_WRIST_Z_M``)."""
    u = world.unit(unit_id)
    if u.wall_height_m(world.walls) >= STOWED_WRIST_Z_M:
        return True
    p = u.geometry.points(0.05)
    return any(b.top_m >= STOWED_WRIST_Z_M and float(_away(b, p)[0].min()) < within_m
               for b in boxes)
