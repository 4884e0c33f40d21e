"""As-built QA (issue 17, item 3): the printed chunks against the design, like a scan-vs-BIM report.

Each printed chunk stands where the nozzle laid it: its design solid moved by a plan transform
(x, y, yaw) and raised by dz (:meth:`twin.sim.walls.WallState.chunk_transform`). Along every
chunk's stretch of the design centreline, points every ``SPACING_M`` are mapped to where they
were built; per unit:

* ``mean_dev_m`` / ``max_dev_m``: lateral deviation, the as-built point's distance from the
  design centreline measured across the wall (the line of the nearest design segment), all
  printed layers;
* ``mean_disp_m``: the mean point-to-point displacement (comparable to the station report's
  ``placement_error_m``, which is that of the rigid placement);
* ``max_disp_m`` against ``tolerance_m``: the largest displacement of a point of the unit
  from its design position, judged against the unit's permissible deviation from the site
  reference (DIN 18202, :meth:`twin.world.schema.World.unit_tolerance_m`): ``within_tolerance``;
* ``height_err_m``: the mean top of the highest printed layer minus the height asked for: the
  design height, or ``layers`` x the layer height when the mission printed fewer layers
  (``MissionConfig.layers``, ``twin run --layers N``), so only a stopped print shows as a wall
  too low (:func:`requested_height_m`).

Joints: two units whose design path ends lie within a wall thickness of each other. At each
layer both printed, the ends' as-built displacements are projected on the first unit's outward
end tangent ``d``: ``gap_m`` = (disp_b - disp_a) . d, positive the joint opened, negative the
beads overlap more than designed; ``step_m`` the same across ``d`` (a misaligned joint).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from twin.core.geometry import transform_points
from twin.sim.wall_chunks import Chunk, chunk_pieces, segments
from twin.sim.walls import WallState
from twin.world.schema import Unit, World

FloatArray = NDArray[np.float64]
SPACING_M = 0.02  # centreline sampling along every chunk


@dataclass(frozen=True)
class ChunkAsBuilt:
    unit: str
    layer: int
    s0_m: float
    s1_m: float
    T: tuple[float, float, float, float]  # (dx, dy, dyaw, dz) from the design
    footprint: tuple[tuple[tuple[float, float], ...], ...]  # as-built plan quads of its boxes
    max_dev_m: float


@dataclass(frozen=True)
class UnitAsBuilt:
    unit: str
    station: str
    n_layers: int  # layers with at least one printed chunk
    n_chunks: int
    mean_dev_m: float
    max_dev_m: float
    mean_disp_m: float
    height_err_m: float
    max_disp_m: float = float("nan")
    tolerance_m: float = float("nan")  # DIN 18202 permissible deviation of the unit

    @property
    def within_tolerance(self) -> bool:
        return bool(self.max_disp_m <= self.tolerance_m)


@dataclass(frozen=True)
class JointAsBuilt:
    unit_a: str
    end_a: str  # "start" | "end"
    station_a: str
    unit_b: str
    end_b: str
    station_b: str
    n_layers: int  # layers both units printed
    gap_m: float  # mean over those layers; > 0 opened, < 0 overlap
    step_m: float
    max_abs_gap_m: float


@dataclass(frozen=True)
class AsBuiltReport:
    units: tuple[UnitAsBuilt, ...]
    joints: tuple[JointAsBuilt, ...]
    chunks: tuple[ChunkAsBuilt, ...]
    design: tuple[tuple[str, tuple[FloatArray, ...]], ...]  # unit -> design polylines (plot)


def _segments(unit: Unit) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(a (n, 2), b (n, 2), s_at_a (n,)) of every design segment in print order (the walls'
    own segments, :func:`twin.sim.wall_chunks.segments`, as arrays)."""
    segs = segments(unit)
    return (np.array([a for a, _, _ in segs]), np.array([b for _, b, _ in segs]),
            np.array([s for _, _, s in segs]))


def centreline_points(unit: Unit, s0_m: float, s1_m: float,
                      spacing_m: float = SPACING_M) -> FloatArray:
    """Design centreline points at path positions in [s0, s1] (ends included)."""
    a, b, sa = _segments(unit)
    lengths = np.linalg.norm(b - a, axis=1)
    n = max(2, int(np.ceil((s1_m - s0_m) / spacing_m)) + 1)
    s = np.linspace(s0_m, s1_m, n)
    i = np.clip(np.searchsorted(sa, s, side="right") - 1, 0, len(a) - 1)
    u = np.clip((s - sa[i]) / np.maximum(lengths[i], 1e-12), 0.0, 1.0)
    return a[i] + u[:, None] * (b[i] - a[i])


def lateral_deviation_m(unit: Unit, pts: FloatArray) -> FloatArray:
    """Distance of each point from the design centreline across the wall (the line of its
    nearest design segment), so a shift along the wall does not count."""
    a, b, _ = _segments(unit)
    d = b - a
    L2 = np.maximum(np.sum(d * d, axis=1), 1e-24)
    rel = pts[:, None, :] - a[None, :, :]  # (m, n, 2)
    u = np.clip(np.sum(rel * d[None], axis=2) / L2[None], 0.0, 1.0)
    near = a[None] + u[..., None] * d[None]
    k = np.argmin(np.sum((pts[:, None, :] - near) ** 2, axis=2), axis=1)
    dk = d[k] / np.sqrt(L2[k])[:, None]
    r = pts - a[k]
    return np.abs(r[:, 0] * dk[:, 1] - r[:, 1] * dk[:, 0])


def _footprint(unit: Unit, ch: Chunk, thickness_m: float, T: FloatArray
               ) -> tuple[tuple[tuple[float, float], ...], ...]:
    quads = []
    for c, yaw, length in chunk_pieces(unit, ch, thickness_m):
        e = np.array([np.cos(yaw), np.sin(yaw)])
        n = np.array([-e[1], e[0]])
        hl, ht = 0.5 * length, 0.5 * thickness_m
        corners = np.array([c - hl * e - ht * n, c + hl * e - ht * n, c + hl * e + ht * n,
                            c - hl * e + ht * n])
        q = transform_points(T[:3], corners)
        quads.append(tuple((float(x), float(y)) for x, y in q))
    return tuple(quads)


def requested_height_m(world: World, unit: Unit, layers: int | None) -> float:
    """Height [m] the unit was asked to reach: its design height, or ``layers`` layers when
    that cap is below its design's layer count (``layers`` None: the whole design)."""
    wc = world.walls
    if layers is None or layers >= unit.n_layers(wc):
        return unit.wall_height_m(wc)
    return layers * wc.layer_height_m


def _unit_report(world: World, walls: WallState, unit: Unit, station: str,
                 layers: int | None = None) -> tuple[UnitAsBuilt, list[ChunkAsBuilt]] | None:
    chunks = walls.printed_chunks(unit.id)
    if not chunks:
        return None
    wc = world.walls
    t = unit.wall_thickness_m(wc)
    devs, disps, out = [], [], []
    for ch in chunks:
        T = walls.chunk_transform(unit.id, ch.name)
        P = centreline_points(unit, ch.s0_m, ch.s1_m)
        Q = transform_points(T[:3], P)
        dev = lateral_deviation_m(unit, Q)
        devs.append(dev)
        disps.append(np.linalg.norm(Q - P, axis=1))
        out.append(ChunkAsBuilt(unit.id, ch.layer, ch.s0_m, ch.s1_m,
                                (float(T[0]), float(T[1]), float(T[2]), float(T[3])),
                                _footprint(unit, ch, t, T), float(dev.max())))
    top = max(ch.layer for ch in chunks)
    dz = [walls.chunk_transform(unit.id, ch.name)[3] for ch in chunks if ch.layer == top]
    asked = requested_height_m(world, unit, layers if station else None)
    height = (top + 1) * wc.layer_height_m + float(np.mean(dz)) - asked
    dev_all, disp_all = np.concatenate(devs), np.concatenate(disps)
    row = UnitAsBuilt(unit.id, station, len({ch.layer for ch in chunks}), len(chunks),
                      float(dev_all.mean()), float(dev_all.max()), float(disp_all.mean()),
                      float(height), float(disp_all.max()), world.unit_tolerance_m(unit.id))
    return row, out


def _ends(unit: Unit) -> list[tuple[str, FloatArray, FloatArray, float]]:
    """(name, point, outward tangent, path position) of the unit's two path ends."""
    a, b, sa = _segments(unit)
    L = unit.geometry.length_m
    d0 = (a[0] - b[0]) / np.linalg.norm(a[0] - b[0])
    d1 = (b[-1] - a[-1]) / np.linalg.norm(b[-1] - a[-1])
    return [("start", a[0], d0, 0.0), ("end", b[-1], d1, L)]


def _end_displacement(walls: WallState, unit: Unit, layer: int, point: FloatArray,
                      s_m: float) -> FloatArray | None:
    """As-built displacement of a path end at one layer (None: that chunk not printed)."""
    for ch in walls.printed_chunks(unit.id):
        if ch.layer == layer and ch.s0_m - 1e-9 <= s_m <= ch.s1_m + 1e-9:
            T = walls.chunk_transform(unit.id, ch.name)
            return transform_points(T[:3], point[None])[0] - point
    return None


def _joints(world: World, walls: WallState, stations: Mapping[str, str]) -> list[JointAsBuilt]:
    units = [u for u in world.units if walls.printed_chunks(u.id)]
    out = []
    for i, ua in enumerate(units):
        for ub in units[i + 1:]:
            reach = max(ua.wall_thickness_m(world.walls), ub.wall_thickness_m(world.walls))
            for ea, pa, da, sa in _ends(ua):
                for eb, pb, _, sb in _ends(ub):
                    if float(np.linalg.norm(pb - pa)) > reach + 1e-9:
                        continue
                    gaps, steps = [], []
                    n_a = np.array([-da[1], da[0]])
                    for layer in range(max(walls.n_layers[ua.id], walls.n_layers[ub.id])):
                        disp_a = _end_displacement(walls, ua, layer, pa, sa)
                        disp_b = _end_displacement(walls, ub, layer, pb, sb)
                        if disp_a is None or disp_b is None:
                            continue
                        rel = disp_b - disp_a
                        gaps.append(float(rel @ da))
                        steps.append(float(rel @ n_a))
                    if gaps:
                        out.append(JointAsBuilt(
                            ua.id, ea, stations.get(ua.id, ""), ub.id, eb,
                            stations.get(ub.id, ""), len(gaps), float(np.mean(gaps)),
                            float(np.mean(steps)), float(np.max(np.abs(gaps)))))
    return out


def measure_asbuilt(world: World, walls: WallState, stations: Mapping[str, str],
                    layers: int | None = None) -> AsBuiltReport:
    """QA of every unit with printed chunks (``stations``: unit -> the station that printed
    it, "" for walls standing before the mission, which stand whole). ``layers``: the
    mission's cap on the layers printed per unit (None: all), the height its units are judged
    against."""
    rows, chunks = [], []
    for u in world.units:
        r = _unit_report(world, walls, u, stations.get(u.id, ""), layers)
        if r is not None:
            rows.append(r[0])
            chunks += r[1]
    design = tuple((u.id, tuple(np.asarray(p, float) for p in u.geometry.polylines))
                   for u in world.units)
    return AsBuiltReport(tuple(rows), tuple(_joints(world, walls, stations)), tuple(chunks),
                         design)


def measure_unit(world: World, walls: WallState, unit_id: str, station: str,
                 layers: int | None = None) -> UnitAsBuilt | None:
    """QA of one unit right after it was printed (None: nothing printed); ``layers`` as in
    :func:`measure_asbuilt`."""
    r = _unit_report(world, walls, world.unit(unit_id), station, layers)
    return None if r is None else r[0]
