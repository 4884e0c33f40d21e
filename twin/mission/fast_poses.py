"""Fast mode's arm postures (:func:`twin.mission.print_modes.print_fast`): every layer at a
few IK poses along the path at its own nozzle height, the nozzle tilted away from standing
walls (:class:`twin.mission.printing.Tilt`); beside them the approach, the leave and the moves
between the poses pass postures that keep the arm off the walls. No MuJoCo here (the IK is
the simulator's :class:`twin.sim.arm_ik.ArmIK`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import transform_points
from twin.mission.printing import Tilt, a1_start, layer_z_m
from twin.sim.arm_ik import ArmIK
from twin.world.units import resample

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FastPoses:
    """Fast mode's arm postures: per layer (k, 3, 6) at the start, middle and end of the path
    at the layer's nozzle height, and above the first point (before) and the last (after)."""

    layers: FloatArray
    above_start: FloatArray
    above_end: FloatArray
    ik_errors_m: FloatArray  # (k, 3): each posture's IK miss of its target
    #: beside standing walls (a tilt): the postures passed on the way to ``above_start``
    #: (A1 turned first, folded, then reaching), along the path before layer k's posture
    #: where it moves to the next pick (the path's own tilts), and from ``above_end`` back
    #: (pulled in towards A1, folded, then turned); empty without a tilt
    approach: tuple[FloatArray, ...] = ()
    sweeps: tuple[tuple[int, tuple[FloatArray, ...]], ...] = ()
    leave: tuple[FloatArray, ...] = ()

    def entry(self) -> tuple[FloatArray, ...]:
        """The postures on the way in: to above the first layer's start, then down the first
        layer's own sweep (the wrist turned on the way, as fast mode goes)."""
        return (*self.approach, self.above_start, *dict(self.sweeps).get(0, ()))

    def exit(self) -> tuple[FloatArray, ...]:
        """The postures on the way out, from above the top layer's end."""
        return (self.above_end, *self.leave)


def fast_poses(ik: ArmIK, polylines_world: Sequence[FloatArray], *, layers: int,
               layer_height_m: float, q_ready: FloatArray, T_map_base_est: FloatArray,
               arm_base_xy: FloatArray, approach_m: float, leave_m: float,
               tilt: Tilt = Tilt(),  # noqa: B008 (frozen dataclass)
               q_stow: FloatArray | None = None) -> FastPoses:
    """The postures fast mode visits: every layer at its own nozzle height (the arm rises
    with the wall, so the wrist stays above what is printed), approached ``approach_m``
    above the first layer's start and left ``leave_m`` above the top layer's end; the
    nozzle tilted away from standing walls (``tilt``; then approached and left through the
    stowed posture ``q_stow`` turned to the path, ``FastPoses.approach``)."""
    pts = np.concatenate([np.asarray(p, float) for p in polylines_world], axis=0)
    picks = [pts[0], pts[len(pts) // 2], pts[-1]]
    out = np.zeros((layers, len(picks), 6))
    errs = np.zeros((layers, len(picks)))
    zs = layer_z_m(np.arange(layers), layer_height_m)
    axes = tilt.axes(np.array(picks), zs)  # (layers, 3, 3)
    for k in range(layers):
        for j, p in enumerate(picks):
            target = np.array([p[0], p[1], zs[k]])
            if k == 0 and j == 0:
                q0 = a1_start(ik, q_ready, polylines_world, T_map_base_est, arm_base_xy)
                out[k, j], _, errs[k, j] = ik.first(target, q0, axes[k, j])
            elif k:
                out[k, j], _, errs[k, j] = ik.solve(target, out[k - 1, j], axes[k, j])
            else:  # to the next pick: beside a wall the wrist's roll is kept within a turn
                warm = _wrist_turn(out[k, j - 1]) if tilt.boxes else out[k, j - 1]
                out[k, j], _, errs[k, j] = ik.solve(target, warm, axes[k, j])
                if tilt.boxes:
                    out[k, j] = _wrist_turn(out[k, j])
    z0, z1 = zs[0] + approach_m, zs[-1] + leave_m
    above_start = ik.solve(np.array([*picks[0], z0]), out[0, 0],
                           tilt.axes(picks[0], np.array([z0]))[0, 0])[0]
    above_end = ik.solve(np.array([*picks[-1], z1]), out[-1, -1],
                         tilt.axes(picks[-1], np.array([z1]))[0, 0])[0]
    if not (tilt.boxes or tilt.tall) or q_stow is None:
        return FastPoses(out, above_start, above_end, errs)
    via = _vias(ik, tilt, pts, zs, out) if tilt.boxes else ()
    if tilt.boxes:  # the descent to the first layer in steps (a joint ramp bows off a line)
        down, q = [], above_start
        for dz in DESCENT_M:
            zz = np.array([zs[0] + dz])
            q = ik.solve(np.array([*picks[0], zz[0]]), q, tilt.axes(picks[0], zz)[0, 0])[0]
            down.append(q)
        via = ((0, tuple(down)), *via)
    a1_xy = transform_points(T_map_base_est, np.asarray(arm_base_xy, float)[None])[0]
    pull_s, pull_e = (_pulled(ik, p, z, a1_xy, q) for p, z, q in
                      ((picks[0], z0, above_start), (picks[-1], z1, above_end)))
    fold_s, fold_e = np.array(q_stow, float), np.array(q_stow, float)
    fold_s[0], fold_e[0] = pull_s[0], pull_e[0]
    return FastPoses(out, above_start, above_end, errs, approach=(fold_s, pull_s),
                     sweeps=via, leave=(pull_e, fold_e))


def _wrist_turn(q: FloatArray) -> FloatArray:
    """``q`` with A4 and A6 within half a turn of 0 (the same posture): tilted towards the
    forearm (A5 small, near the wrist singularity) the IK turns A4 and A6 freely, and
    reaching a pick from the previous one it wound A4 by 270 deg, then into its 350 deg stop
    at a higher layer (a 90 mm miss, FZK-Haus S28)."""
    out = np.array(q, float)
    out[[3, 5]] -= 2.0 * np.pi * np.round(out[[3, 5]] / (2.0 * np.pi))
    return out


#: beside standing walls: the approach and the leave pass a posture this far nearer A1
#: (assumption: 0.6 m takes the wrist off the walls at the path's end)
PULL_IN_M = 0.6
VIA_SPACING_M = 0.2  # the sweep along the path between fast mode's picks
DESCENT_M = (0.9, 0.6, 0.3, 0.1)  # above the first layer: the descent's postures


def _pulled(ik: ArmIK, p: FloatArray, z: float, a1_xy: FloatArray, q0: FloatArray
            ) -> FloatArray:
    d = np.asarray(p, float) - a1_xy
    r = float(np.linalg.norm(d))
    xy = a1_xy + d * max(r - PULL_IN_M, 0.5 * r) / max(r, 1e-9)
    return ik.solve(np.array([xy[0], xy[1], z]), q0)[0]


def _vias(ik: ArmIK, tilt: Tilt, pts: FloatArray, zs: FloatArray, out: FloatArray
          ) -> tuple[tuple[int, tuple[FloatArray, ...]], ...]:
    """Postures along the path (tilted) where fast mode's layer posture moves to the next
    pick (``print_fast``: layer k at pick ``k * n // layers``)."""
    n, layers = out.shape[1], out.shape[0]
    path = resample(pts, VIA_SPACING_M)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s_pick = np.array([0.0, s[len(s) // 2] if len(pts) > 2 else s[-1], s[-1]])
    res = []
    for k in range(1, layers):
        j0, j1 = min(n - 1, (k - 1) * n // layers), min(n - 1, k * n // layers)
        if j0 == j1:
            continue
        inner = [i for i in range(len(path)) if s_pick[j0] < s[i] < s_pick[j1]]
        axes = tilt.axes(path[inner], zs[k:k + 1])[0] if inner else np.zeros((0, 3))
        q, vq = out[k - 1, j0], []
        for i, ax in zip(inner, axes, strict=True):
            q = ik.solve(np.array([path[i, 0], path[i, 1], zs[k]]), q, ax)[0]
            vq.append(q)
        res.append((k, tuple(vq)))
    return tuple(res)
