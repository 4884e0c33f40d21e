"""Printed walls that grow: preallocated layer chunks toggled at runtime.

Every unit's wall is cut into layers (``walls.layer_height_m``; as many as its height holds,
``Unit.n_layers``: its own ``height_m``, e.g. a window's sill, or ``walls.height_m``) and each
layer along its print path into chunks of at most ``chunk_m``. All chunks are compiled into
the model at their nominal pose, as mesh geoms made with trimesh, and hidden (alpha 0: rays
and renders skip them). Printing reveals chunks in path order; a whole unit can be moved
rigidly to where the robot really printed it (a localization error shows as a misplaced
wall), and each chunk on its own to where the nozzle really laid it (``place_chunk``: its
geoms' pose in the unit's body, in both bound models, no recompile).

Ray culling: the scanners' beams are horizontal at the scan height (the base moves in the
plane, see models/robot), so a beam can only hit a layer whose z-range contains the scan
height. Chunks of other layers live in geom group ``GROUP_OFF_PLANE``, which scans leave out
of their group mask; the result is identical (``tests/test_walls.py`` compares both) and the
cost of a scan no longer grows with the wall height. Collisions with the base use one box
per path segment (group ``GROUP_COLLISION``), enabled once the unit's first layer is printed.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import compose, inverse
from twin.sim.wall_chunks import (
    WALL_CONAFFINITY,
    WALL_CONTYPE,
    Chunk,
    layer_chunks,
    segments,
    unit_body_name,
)
from twin.world.schema import World


def _refresh_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Recompute bounding volumes after geoms moved or changed size (collisions use them).

    mj_setConst overwrites qpos (notes section 3) and recomputes the equality constraints'
    data from qpos0 (it would move the support legs' weld target to the origin): both are
    saved and restored around it, and the kinematics recomputed at the restored state.
    """
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, state, kind)
    eq_data = model.eq_data.copy()
    mujoco.mj_setConst(model, data)
    model.eq_data[:] = eq_data
    mujoco.mj_setState(model, data, state, kind)
    # mj_setConst left the derived quantities (site_xpos, ...) at qpos0: recompute them for
    # whoever reads them before the next step (the nozzle error sampled 3 m off once a layer)
    mujoco.mj_kinematics(model, data)


class _Binding:
    """Geom ids of the wall chunks and collision boxes inside one compiled model."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, world: World,
                 chunk_m: float) -> None:
        self.model, self.data = model, data
        self.chunks: dict[str, list[tuple[list[int], Chunk]]] = {}
        self.cols: dict[str, list[int]] = {}
        names = {model.geom(g).name: g for g in range(model.ngeom)}
        # a chunk is one mesh geom (view model), its boxes "<chunk>_pNN" (scan model) or
        # nothing (the stepped model: collision boxes only)
        by_chunk: dict[str, list[int]] = {}
        for nm, g in names.items():
            if nm.startswith("wall_"):
                piece = len(nm) > 4 and nm[-4:-2] == "_p" and nm[-2:].isdigit()
                by_chunk.setdefault(nm[:-4] if piece else nm, []).append(g)
        for u in world.units:
            self.chunks[u.id] = [(by_chunk[c.name], c)
                                 for c in layer_chunks(u, u.n_layers(world.walls), chunk_m)
                                 if c.name in by_chunk]
            self.cols[u.id] = [names[f"wallcol_{u.id}_{i:02d}"] for i in range(len(segments(u)))
                               if f"wallcol_{u.id}_{i:02d}" in names]
        self.bodies = {u.id: model.body(unit_body_name(u.id)).id for u in world.units}
        # every chunk geom's compiled pose in its unit's body (per-chunk as-built placement)
        self.pos0 = model.geom_pos.copy()
        self.quat0 = model.geom_quat.copy()
        self.by_name = {u.id: {ch.name: np.asarray(gids, dtype=np.intp)
                               for gids, ch in self.chunks[u.id]} for u in world.units}
        self.col_height: dict[str, float] = {}
        # per unit: every chunk geom id and the printed length at which it is complete
        self.chunk_gids: dict[str, NDArray[np.intp]] = {}
        self.chunk_done_m: dict[str, NDArray[np.float64]] = {}
        for u in world.units:
            L = u.geometry.length_m
            pairs = [(g, ch.layer * L + ch.s1_m) for gids, ch in self.chunks[u.id] for g in gids]
            self.chunk_gids[u.id] = np.array([g for g, _ in pairs], dtype=np.intp)
            self.chunk_done_m[u.id] = np.array([m for _, m in pairs], dtype=float)


class WallState:
    """Which chunks of which unit are printed, and where each unit really stands.

    Works in place on the geom tables (alpha, collision bits, pose) of every model it is
    bound to (the stepped model, the view model and the lighter scan twin): no recompile.
    """

    def __init__(self, world: World, chunk_m: float,
                 models: list[tuple[mujoco.MjModel, mujoco.MjData]]) -> None:
        self.world = world
        self.length_m = {u.id: u.geometry.length_m for u in world.units}
        #: layers of each unit (its own height_m, else the world's wall height)
        self.n_layers = {u.id: u.n_layers(world.walls) for u in world.units}
        self.chunk_m = chunk_m
        self._bind = [_Binding(m, d, world, chunk_m) for m, d in models]
        self._printed_m = dict.fromkeys(self.length_m, 0.0)
        self._offset = {u.id: np.zeros(3) for u in world.units}
        #: per unit, chunk name -> (dx, dy, dyaw, dz): where the nozzle really laid it
        self._chunk_T: dict[str, dict[str, NDArray[np.float64]]] = {u.id: {}
                                                                    for u in world.units}
        self.chunks = {u.id: layer_chunks(u, self.n_layers[u.id], chunk_m) for u in world.units}
        for u in world.units:
            self.set_progress(u.id, 0.0)

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Bind one more compiled model (built later, e.g. the view model on its first use)
        and bring it to the walls' present state: offsets, laid chunks, progress."""
        new = _Binding(model, data, self.world, self.chunk_m)
        bound, self._bind = self._bind, [new]  # replay through the public methods, on it only
        try:
            for uid in self.length_m:
                placed = dict(self._chunk_T[uid])
                self.set_offset(uid, self._offset[uid])  # (clears the unit's laid chunks)
                for name, T in placed.items():
                    self.place_chunk(uid, name, T[:3], float(T[3]))
                self.set_progress(uid, self._printed_m[uid])
        finally:
            self._bind = bound + [new]

    @property
    def unit_ids(self) -> tuple[str, ...]:
        return tuple(self.length_m)

    def printed_m(self, unit_id: str) -> float:
        """Total printed path length of a unit, all layers together."""
        return self._printed_m[unit_id]

    def printed_layers(self, unit_id: str) -> float:
        return self._printed_m[unit_id] / self.length_m[unit_id]

    def set_progress(self, unit_id: str, printed_m: float) -> None:
        """Show every chunk the nozzle has completed after ``printed_m`` of path.

        The unit's collision boxes stand as high as the layers begun so far (the layer
        under the nozzle counts), so the arm and the base meet the wall as it really is.
        """
        L, n = self.length_m[unit_id], self.n_layers[unit_id]
        printed_m = min(max(float(printed_m), 0.0), L * n)  # (np.clip: 20 us on a float)
        self._printed_m[unit_id] = printed_m
        begun = min(n, math.ceil(printed_m / L - 1e-9))
        height = begun * self.world.walls.layer_height_m
        for b in self._bind:
            done = printed_m >= b.chunk_done_m[unit_id] - 1e-9
            b.model.geom_rgba[b.chunk_gids[unit_id], 3] = done
            if not b.cols[unit_id] or b.col_height.get(unit_id) == height:
                continue
            b.col_height[unit_id] = height
            for gid in b.cols[unit_id]:
                b.model.geom_contype[gid] = WALL_CONTYPE if begun else 0
                b.model.geom_conaffinity[gid] = WALL_CONAFFINITY if begun else 0
                if begun:
                    b.model.geom_size[gid, 2] = 0.5 * height
                    b.model.geom_pos[gid, 2] = 0.5 * height
            if begun:
                _refresh_bounds(b.model, b.data)

    def set_layers(self, unit_id: str, layers: float | None) -> None:
        """Print ``layers`` whole (or fractional) layers of a unit (None: fully printed; more
        than the unit has are clipped to its height)."""
        n = self.n_layers[unit_id] if layers is None else layers
        self.set_progress(unit_id, n * self.length_m[unit_id])

    def set_all(self, layers: float | None) -> None:
        """Every unit to ``layers`` layers (None: fully printed)."""
        for uid in self.unit_ids:
            self.set_layers(uid, layers)

    def offset(self, unit_id: str) -> NDArray[np.float64]:
        return self._offset[unit_id].copy()

    def set_offset(self, unit_id: str, T_true_nominal: NDArray[np.float64]) -> None:
        """Move a unit rigidly: its geoms go to ``T_true_nominal * nominal`` (x, y, yaw).

        The mission calls this with ``T_world_base_true * inv(T_world_base_estimated)``:
        the arm printed the nominal path in the frame the robot believed it stood in.
        """
        dx, dy, dyaw = (float(v) for v in T_true_nominal)
        self._chunk_T[unit_id] = {}
        for b in self._bind:
            bid = b.bodies[unit_id]
            for gids in b.by_name[unit_id].values():  # every chunk back to the rigid pose
                b.model.geom_pos[gids] = b.pos0[gids]
                b.model.geom_quat[gids] = b.quat0[gids]
            b.model.body_pos[bid] = (dx, dy, 0.0)
            b.model.body_quat[bid] = (np.cos(dyaw / 2), 0.0, 0.0, np.sin(dyaw / 2))
            if b.cols[unit_id]:
                _refresh_bounds(b.model, b.data)
            mujoco.mj_kinematics(b.model, b.data)
        self._offset[unit_id] = np.array([dx, dy, dyaw])

    def place_chunk(self, unit_id: str, chunk: str, T_world_design: NDArray[np.float64],
                    dz_m: float) -> None:
        """Lay one chunk where the nozzle really went: its design solid moved by the plan
        transform ``T_world_design`` (x, y, yaw) and raised by ``dz_m``.

        Works on the preallocated geoms' pose in their unit's body (its rigid offset is
        undone first): no recompile, no bounds refresh (a geom's bounding box lives in its own
        frame; the collision boxes, which do not move, are the only geoms collisions use).
        The scan model's boxes move with the view model's mesh (both bound here).
        """
        T = np.array([*(float(v) for v in T_world_design), float(dz_m)])
        self._chunk_T[unit_id][chunk] = T
        T_rel = compose(inverse(self._offset[unit_id]), T[:3])
        c, s = math.cos(float(T_rel[2])), math.sin(float(T_rel[2]))
        qw, qz = math.cos(0.5 * float(T_rel[2])), math.sin(0.5 * float(T_rel[2]))
        for b in self._bind:
            gids = b.by_name[unit_id].get(chunk)
            if gids is None:
                continue
            p0, q0 = b.pos0[gids], b.quat0[gids]
            pos = b.model.geom_pos
            pos[gids, 0] = c * p0[:, 0] - s * p0[:, 1] + T_rel[0]
            pos[gids, 1] = s * p0[:, 0] + c * p0[:, 1] + T_rel[1]
            pos[gids, 2] = p0[:, 2] + T[3]
            # yaw quaternion (qw, 0, 0, qz) times the compiled one (Hamilton product)
            b.model.geom_quat[gids] = np.stack(
                [qw * q0[:, 0] - qz * q0[:, 3], qw * q0[:, 1] - qz * q0[:, 2],
                 qw * q0[:, 2] + qz * q0[:, 1], qw * q0[:, 3] + qz * q0[:, 0]], axis=1)

    def chunk_transform(self, unit_id: str, chunk: str) -> NDArray[np.float64]:
        """(dx, dy, dyaw, dz) of a chunk from its design: its own placement when the nozzle
        laid it (:meth:`place_chunk`), else the unit's rigid offset at the design height."""
        T = self._chunk_T[unit_id].get(chunk)
        return T.copy() if T is not None else np.array([*self._offset[unit_id], 0.0])

    def printed_chunks(self, unit_id: str) -> list[Chunk]:
        """The chunks of a unit shown so far (completed by the nozzle), in print order."""
        L = self.length_m[unit_id]
        done = self._printed_m[unit_id] + 1e-9
        return [ch for ch in self.chunks[unit_id] if ch.layer * L + ch.s1_m <= done]
