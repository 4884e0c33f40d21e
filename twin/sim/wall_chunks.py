"""The printed walls' pieces: every unit cut into layer chunks, each chunk's boxes and mesh, and
the geoms of all chunks and collision boxes added to a model spec (:func:`add_walls`).

Geometry of the runtime state in :mod:`twin.sim.walls` (its module docstring: chunks compiled
hidden, revealed as printed; ray culling by geom group, :mod:`twin.sim.raycast`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from twin.sim.raycast import GROUP_COLLISION, GROUP_OFF_PLANE, GROUP_SCAN_PLANE
from twin.world.schema import Unit, World

WALL_RGBA = (0.72, 0.70, 0.66, 1.0)
WALL_CONTYPE, WALL_CONAFFINITY = 4, 2  # collision bits (see models/robot/robot.xml)


@dataclass(frozen=True)
class Chunk:
    """One preallocated piece of one layer: the path interval [s0, s1] it covers."""

    name: str
    layer: int
    s0_m: float
    s1_m: float


def unit_body_name(unit_id: str) -> str:
    return f"unit_{unit_id}"


def chunk_name(unit_id: str, layer: int, k: int) -> str:
    return f"wall_{unit_id}_L{layer:02d}_C{k:02d}"


def segments(unit: Unit) -> list[tuple[NDArray[np.float64], NDArray[np.float64], float]]:
    """Segments (a, b, s_at_a) in print order, s = path length from the unit's start."""
    out = []
    s = 0.0
    for poly in unit.geometry.polylines:
        for a, b in zip(poly[:-1], poly[1:], strict=True):
            out.append((a, b, s))
            s += float(np.linalg.norm(b - a))
    return out


def layer_chunks(unit: Unit, n_layers: int, chunk_m: float) -> list[Chunk]:
    """Cut every layer's path into chunks of roughly equal length <= chunk_m."""
    length = unit.geometry.length_m
    n = max(1, int(np.ceil(length / chunk_m - 1e-9)))
    edges = np.linspace(0.0, length, n + 1)
    return [Chunk(chunk_name(unit.id, k, c), k, float(edges[c]), float(edges[c + 1]))
            for k in range(n_layers) for c in range(n)]


def chunk_pieces(unit: Unit, chunk: Chunk, thickness_m: float
                 ) -> list[tuple[NDArray[np.float64], float, float]]:
    """Boxes (centre_xy, yaw_rad, length_m) that make up one chunk in plan view.

    The bead is as wide as the wall: it overhangs each piece's ends by half the thickness,
    which also closes the corners between pieces; a unit with ``flush_ends`` ends flush at
    its path's two ends (no overhang there).
    """
    out = []
    total = unit.geometry.length_m
    for a, b, s_a in segments(unit):
        seg_len = float(np.linalg.norm(b - a))
        lo, hi = max(chunk.s0_m, s_a), min(chunk.s1_m, s_a + seg_len)
        if hi - lo <= 1e-9:
            continue
        d = (b - a) / seg_len
        if not unit.flush_ends:  # (kept bit for bit: the closed loop is chaotic)
            centre = a + d * (0.5 * (lo + hi) - s_a)
            out.append((centre, float(np.arctan2(d[1], d[0])), hi - lo + thickness_m))
            continue
        o_lo, o_hi = _overhangs(unit, lo, hi, total, thickness_m)
        centre = a + d * (0.5 * (lo + hi) - s_a + 0.5 * (o_hi - o_lo))
        out.append((centre, float(np.arctan2(d[1], d[0])), hi - lo + o_lo + o_hi))
    return out


def _overhangs(unit: Unit, lo: float, hi: float, total_m: float, thickness_m: float
               ) -> tuple[float, float]:
    """The bead's overhang past a box's two ends: half the thickness, none at a flush unit's
    path ends."""
    half = 0.5 * thickness_m
    if not unit.flush_ends:
        return half, half
    return (0.0 if lo <= 1e-9 else half), (0.0 if hi >= total_m - 1e-9 else half)


_UNIT_BOX = trimesh.creation.box(extents=(1.0, 1.0, 1.0))  # template: outward-wound faces
_BOX_VERTS = np.asarray(_UNIT_BOX.vertices, float)  # (8, 3) corners of the unit cube
_BOX_FACES = np.asarray(_UNIT_BOX.faces, np.int64)  # (12, 3)


def chunk_mesh(unit: Unit, chunk: Chunk, thickness_m: float, z0_m: float, z1_m: float
               ) -> trimesh.Trimesh:
    """The solid of one chunk as one trimesh mesh (its boxes concatenated).

    Each box is the unit-cube template scaled, turned and moved in numpy: building ~1000
    chunks through ``trimesh.creation.box`` and ``util.concatenate`` took ~1 s per model.
    """
    verts, faces = [], []
    zc, h = 0.5 * (z0_m + z1_m), z1_m - z0_m
    for k, (centre, yaw, length) in enumerate(chunk_pieces(unit, chunk, thickness_m)):
        c, s = np.cos(yaw), np.sin(yaw)
        v = _BOX_VERTS * (length, thickness_m, h)
        verts.append(np.stack([c * v[:, 0] - s * v[:, 1] + centre[0],
                               s * v[:, 0] + c * v[:, 1] + centre[1], v[:, 2] + zc], axis=1))
        faces.append(_BOX_FACES + 8 * k)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def add_walls(spec: mujoco.MjSpec, world: World, chunk_m: float,
              scan_plane_only: bool = False, band_m: float = 0.0, chunks: bool = True) -> None:
    """Add every unit's chunks (hidden) and collision boxes (disabled) to the spec.

    ``chunks=False``: the collision boxes only (the stepped model: no camera, no ray).
    ``scan_plane_only``: only the chunks of the layer that spans the scan height, no
    collision boxes (the lighter model scans are cast in). ``band_m``: those chunks stand
    at least +-band_m high around the scan plane (tilted scan planes, docs/imperfections.md;
    the wall there counts as printed once its scan-height layer is).
    """
    wc = world.walls
    h_scan = world.scanner.height_m
    for unit in world.units:
        # One static body per unit: ray casts test a body's bounding sphere before its geoms
        # (so a beam skips whole units it cannot meet), and a misplaced unit moves as one.
        body = spec.worldbody.add_body(name=unit_body_name(unit.id))
        t = unit.wall_thickness_m(wc)
        for ch in layer_chunks(unit, unit.n_layers(wc), chunk_m):
            z0, z1 = ch.layer * wc.layer_height_m, (ch.layer + 1) * wc.layer_height_m
            on_plane = z0 <= h_scan < z1
            if not chunks or (scan_plane_only and not on_plane):
                continue
            if scan_plane_only:
                # Primitive boxes: exact ray tests, far cheaper than mesh triangles. They are
                # centred on the scan height, so a beam never grazes a layer's face (a scan
                # height on a layer boundary counts as inside the layer above it).
                for j, (c, yaw, length) in enumerate(chunk_pieces(unit, ch, t)):
                    body.add_geom(
                        name=f"{ch.name}_p{j:02d}", type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[0.5 * length, 0.5 * t, max(0.5 * (z1 - z0), band_m)],
                        pos=[c[0], c[1], h_scan], quat=_yaw_quat(yaw),
                        rgba=[*WALL_RGBA[:3], 0.0], contype=0, conaffinity=0,
                        group=GROUP_SCAN_PLANE)
                continue
            mesh = chunk_mesh(unit, ch, t, z0, z1)
            centre = mesh.bounds.mean(axis=0)
            spec.add_mesh(name=ch.name, uservert=(mesh.vertices - centre).ravel().tolist(),
                          userface=mesh.faces.ravel().tolist())
            body.add_geom(
                name=ch.name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=ch.name,
                pos=centre.tolist(), rgba=[*WALL_RGBA[:3], 0.0], contype=0, conaffinity=0,
                group=GROUP_SCAN_PLANE if on_plane else GROUP_OFF_PLANE,
            )
        if scan_plane_only:
            continue
        h = unit.wall_height_m(wc)
        total = unit.geometry.length_m
        for i, (a, b, s_a) in enumerate(segments(unit)):
            d = b - a
            L = float(np.linalg.norm(d))
            o_lo, o_hi = _overhangs(unit, s_a, s_a + L, total, t)
            c = 0.5 * (a + b)
            half_len = 0.5 * L + 0.5 * t  # (kept bit for bit when not flush)
            if unit.flush_ends:
                c = c + d / L * 0.5 * (o_hi - o_lo)
                half_len = 0.5 * (L + o_lo + o_hi)
            yaw = float(np.arctan2(d[1], d[0]))
            body.add_geom(
                name=f"wallcol_{unit.id}_{i:02d}", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[half_len, 0.5 * t, 0.5 * h],
                pos=[c[0], c[1], 0.5 * h],
                quat=_yaw_quat(yaw),
                rgba=[0.5, 0.5, 0.5, 0.0], contype=WALL_CONTYPE, conaffinity=WALL_CONAFFINITY,
                group=GROUP_COLLISION,
            )
