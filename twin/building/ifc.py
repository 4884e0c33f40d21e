"""IFC walls of one storey -> :class:`~twin.building.model.Building` (ifcopenshell).

Each IfcWall / IfcWallStandardCase of the storey gives its direction from its ``Axis``
representation (an IfcPolyline, or an IfcTrimmedCurve on an IfcCircle for curved walls),
placed through the wall's full ObjectPlacement chain and scaled by the file's length unit. Its
thickness, centreline offset, extent and height come from the footprint of its ``Body`` (the
solid, without the openings cut, in world coordinates from ifcopenshell.geom): see
:mod:`twin.building.footprint`. A wall without an Axis takes its direction from the body's
footprint (the smallest enclosing rectangle). Openings (IfcRelVoidsElement) are projected
onto the centreline; one that starts at the wall's base is a door-like gap, the others are
windows (from their sill up).

Everything else is listed as skipped with the reason (slabs, roofs, stairs, members, walls of
other storeys). Errors are one line: the file, ``#id Class GlobalId`` and what was expected.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from twin.building.footprint import (
    FloatArray,
    arc_span,
    axis_span,
    hull_polygon,
    line_span,
    min_area_rectangle,
    polar,
    to_frame,
    unwrap_to,
)
from twin.building.model import FLOOR_TOL_M, Building, Opening, Skipped, Wall
from twin.building.source_checks import check_extent, check_import_file, check_step_complete
from twin.errors import InputError

WALL_CLASSES = ("IfcWall", "IfcWallStandardCase", "IfcWallElementedCase")
FILLINGS = ("IfcDoor", "IfcWindow")


def _ifc() -> Any:
    try:
        import ifcopenshell
        import ifcopenshell.geom
        import ifcopenshell.util.element
        import ifcopenshell.util.placement
        import ifcopenshell.util.unit
    except ModuleNotFoundError:
        raise InputError("--ifc", "ifcopenshell", "the IFC extra installed "
                         "(pip install -e '.[import]')") from None
    return ifcopenshell


def entity_key(e: Any) -> str:
    gid = getattr(e, "GlobalId", None)
    return f"#{e.id()} {e.is_a()}" + (f" {gid}" if gid else "")


def read_ifc(path: str | Path, storey: str | None = None) -> Building:
    """The walls of ``storey`` (default: the lowest storey) with their openings."""
    ios = _ifc()
    src = str(path)
    check_step_complete(check_import_file(path, "--ifc"))
    try:
        f = ios.open(src)
    except Exception as exc:  # ifcopenshell raises its own and plain errors on bad STEP
        raise InputError(src, "<file>", f"an IFC (STEP) file ({str(exc).splitlines()[0]})"
                         ) from None
    scale = float(ios.util.unit.calculate_unit_scale(f))  # metres per file length unit
    storeys = sorted(f.by_type("IfcBuildingStorey"), key=lambda s: _elevation(ios, s, scale))
    if not storeys:
        raise InputError(src, "IfcBuildingStorey", "at least one storey")
    if storey is None:
        chosen = storeys[0]
    else:
        hits = [s for s in storeys if s.Name == storey]
        if not hits:
            names = ", ".join(repr(s.Name) for s in storeys)
            raise InputError(src, "--storey", f"one of the storeys {names}, got {storey!r}")
        chosen = hits[0]
    z_floor = _elevation(ios, chosen, scale)
    settings = ios.geom.settings()
    settings.set("use-world-coords", True)
    settings.set("disable-opening-subtractions", True)
    walls: list[Wall] = []
    skipped: list[Skipped] = []
    for el in f.by_type("IfcElement"):
        if el.is_a("IfcOpeningElement") or el.is_a("IfcFeatureElement"):
            continue
        host = ios.util.element.get_container(el)
        if any(el.is_a(c) for c in FILLINGS) and _fills_opening(el):
            continue  # doors and windows are the openings of their walls
        is_wall = any(el.is_a(c) for c in WALL_CLASSES)
        if is_wall and host is not None and host.id() == chosen.id():
            walls.extend(_wall(ios, src, el, settings, scale, z_floor))
            continue
        where = host.Name if host is not None and host.is_a("IfcBuildingStorey") else None
        if is_wall:
            z = _elevation(ios, host, scale) if where else math.nan
            reason = (f"on storey {where!r}, above the first storey: the robot prints from the "
                      "ground" if z > z_floor else f"on storey {where!r}, not the one imported")
        else:
            reason = f"{el.is_a()} is not a wall (only walls are printed)"
        skipped.append(Skipped(entity_key(el), el.is_a(), str(el.Name or ""), reason))
    if not walls:
        raise InputError(src, f"storey {chosen.Name!r}", "at least one IfcWall on the storey")
    check_extent(src, walls, (), f" in metres, with the file's length unit of {scale:g} m")
    return Building(src, tuple(walls), tuple(skipped), storey=str(chosen.Name or ""))


def _elevation(ios: Any, st: Any, scale: float) -> float:
    if getattr(st, "Elevation", None) is not None:
        return float(st.Elevation) * scale
    if st.ObjectPlacement is not None:
        return float(ios.util.placement.get_local_placement(st.ObjectPlacement)[2, 3]) * scale
    return 0.0


def _fills_opening(el: Any) -> bool:
    return bool(getattr(el, "FillsVoids", ()))


def _verts(ios: Any, src: str, el: Any, settings: Any) -> FloatArray:
    try:
        shape = ios.geom.create_shape(settings, el)
    except Exception:  # the geometry kernel raises RuntimeError or its own types
        raise InputError(src, entity_key(el), "a Body representation ifcopenshell can "
                         "triangulate") from None
    v = np.asarray(shape.geometry.verts, float).reshape(-1, 3)  # metres (geom's own unit)
    if len(v) < 4:
        raise InputError(src, entity_key(el), "a Body with a solid")
    return v


def _axis_item(el: Any) -> Any:
    for rep in getattr(el.Representation, "Representations", None) or ():
        if rep.RepresentationIdentifier == "Axis" and rep.Items:
            return rep.Items[0]
    return None


def _wall(ios: Any, src: str, el: Any, settings: Any, scale: float,
          z_floor: float) -> list[Wall]:
    key = entity_key(el)
    if el.ObjectPlacement is None or el.Representation is None:
        raise InputError(src, key, "a wall with an ObjectPlacement and a representation")
    M = np.asarray(ios.util.placement.get_local_placement(el.ObjectPlacement), float)
    M[:3, 3] *= scale  # placement in file units -> metres
    v = _verts(ios, src, el, settings)
    z0, z1 = float(v[:, 2].min()), float(v[:, 2].max())
    if z1 - z0 < 0.05:
        raise InputError(src, key, f"a wall body taller than 5 cm (got {z1 - z0:.3f} m)")
    common: dict[str, Any] = {"entity": str(el.GlobalId), "name": str(el.Name or ""),
              "height_m": z1 - z0}
    openings = [_opening_verts(ios, src, rel.RelatedOpeningElement, settings)
                for rel in getattr(el, "HasOpenings", ())]
    item = _axis_item(el)

    def place(p: Any) -> FloatArray:
        q = np.asarray(p.Coordinates, float) * scale
        return (M @ np.array([q[0], q[1], q[2] if len(q) > 2 else 0.0, 1.0]))[:2]

    if item is not None and item.is_a("IfcTrimmedCurve") and item.BasisCurve.is_a("IfcCircle"):
        return [_arc_wall(ios, src, el, item, M, scale, v=v, openings=openings, z0=z0,
                          common=common)]
    if item is not None and item.is_a("IfcPolyline"):
        pts = [place(p) for p in item.Points]
    elif item is not None and item.is_a("IfcIndexedPolyCurve") and not any(
            sg.is_a("IfcArcIndex") for sg in (item.Segments or ())):
        coords = [np.asarray(c, float) * scale for c in item.Points.CoordList]
        idx = ([int(i) - 1 for sg in item.Segments for i in sg.wrappedValue]
               if item.Segments else list(range(len(coords))))
        pts = [(M @ np.array([coords[i][0], coords[i][1], 0.0, 1.0]))[:2] for i in idx]
        pts = [p for j, p in enumerate(pts) if j == 0 or np.linalg.norm(p - pts[j - 1]) > 1e-9]
    elif item is None:
        d, _ = min_area_rectangle(v[:, :2])
        c = v[:, :2].mean(axis=0)
        pts = [c, c + d]
    else:
        raise InputError(src, key, f"an Axis that is an IfcPolyline, a straight "
                         f"IfcIndexedPolyCurve or an IfcTrimmedCurve of an IfcCircle (got "
                         f"{item.is_a()})")
    out = []
    segs = [(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True) if np.linalg.norm(b - a) > 1e-6]
    if not segs:
        raise InputError(src, key, "an Axis with two distinct points")
    for i, (a, b) in enumerate(segs):
        sv = v if len(segs) == 1 else _near_segment(v, a, b)
        sn = to_frame(sv[:, :2], a, b - a)
        hull = hull_polygon(sn)
        n0, n1 = float(hull[:, 1].min()), float(hull[:, 1].max())
        nc = 0.5 * (n0 + n1)
        try:
            s0, s1 = line_span(hull, nc)
        except ValueError as exc:
            raise InputError(src, key, str(exc)) from None
        d = (b - a) / np.linalg.norm(b - a)
        nrm = np.array([-d[1], d[0]])
        start, end = a + s0 * d + nc * nrm, a + s1 * d + nc * nrm
        ops = []
        for oid, ov in openings:
            o_sn = to_frame(ov[:, :2], a, b - a)
            lo, hi = (v - s0 for v in axis_span(o_sn, nc))
            if hi <= 0 or lo >= s1 - s0 or (len(segs) > 1 and not _within(o_sn, n0, n1)):
                continue
            ops.append(_classify(oid, max(lo, 0.0), min(hi, s1 - s0), ov, z0))
        name = common["name"] + (f" [{i + 1}]" if len(segs) > 1 else "")
        out.append(Wall(common["entity"], name, (float(start[0]), float(start[1])),
                        (float(end[0]), float(end[1])), n1 - n0, float(common["height_m"]),
                        tuple(sorted(ops, key=lambda o: o.s0_m))))
    del z_floor  # heights are measured from the body's own base
    return out


def _near_segment(v: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Body vertices that belong to one segment of a polyline axis (by projection)."""
    sn = to_frame(v[:, :2], a, b - a)
    L = float(np.linalg.norm(b - a))
    keep = (sn[:, 0] >= -1.0) & (sn[:, 0] <= L + 1.0) & (np.abs(sn[:, 1]) <= 1.0)
    return v[keep] if keep.sum() >= 4 else v


def _within(o_sn: FloatArray, n0: float, n1: float) -> bool:
    c = float(o_sn[:, 1].mean())
    return n0 - 0.5 <= c <= n1 + 0.5


def _opening_verts(ios: Any, src: str, op: Any, settings: Any) -> tuple[Any, FloatArray]:
    return op, _verts(ios, src, op, settings)


def _classify(op: Any, s0: float, s1: float, ov: FloatArray, wall_z0: float) -> Opening:
    oz0, oz1 = float(ov[:, 2].min()), float(ov[:, 2].max())
    kind = "door" if oz0 - wall_z0 <= FLOOR_TOL_M else "window"
    return Opening(str(op.GlobalId), kind, s0, s1, max(0.0, oz0 - wall_z0), oz1 - wall_z0)


def _arc_wall(ios: Any, src: str, el: Any, item: Any, M: FloatArray, scale: float, *,
              v: FloatArray, openings: list[tuple[Any, FloatArray]], z0: float,
              common: dict[str, Any]) -> Wall:
    """A curved wall: centreline radius and angles from the body's footprint about the
    circle's centre (the axis gives centre and sense)."""
    key = entity_key(el)
    circ = item.BasisCurve
    pos = circ.Position
    c_loc = np.asarray(pos.Location.Coordinates, float) * scale
    centre = (M @ np.array([c_loc[0], c_loc[1], 0.0, 1.0]))[:2]
    r, ang = polar(v[:, :2], centre)
    r0, r1 = float(r.min()), float(r.max())
    if r0 <= 1e-6:
        raise InputError(src, key, "a curved wall whose body lies off its circle's centre")
    # The body's angular extent: at the centreline radius the ends are where the body's
    # vertices at mid-radius lie; a mitre-free body has its end faces radial.
    ref = float(np.arctan2(*(v[:, :2].mean(axis=0) - centre)[::-1]))
    a = unwrap_to(ang, ref)
    a0, a1 = float(a.min()), float(a.max())
    ccw = bool(item.SenseAgreement)
    if M[:3, :3][2, 2] < 0:  # a mirrored placement turns the sense
        ccw = not ccw
    start_deg, end_deg = (math.degrees(a0), math.degrees(a1)) if ccw else \
        (math.degrees(a1), math.degrees(a0))
    rc = 0.5 * (r0 + r1)
    wall = Wall(common["entity"], common["name"], (0.0, 0.0), (0.0, 0.0), r1 - r0,
                float(common["height_m"]), (), (float(centre[0]), float(centre[1])), rc,
                start_deg, end_deg)
    ops = []
    for op, ov in openings:
        cut = arc_span(ov[:, :2], centre, rc, ref)
        oa = np.degrees(cut if len(cut) else unwrap_to(polar(ov[:, :2], centre)[1], ref))
        s = np.abs(oa - start_deg) * math.pi / 180 * rc
        lo, hi = float(s.min()), float(s.max())
        if hi <= 0 or lo >= wall.length_m:
            continue
        ops.append(_classify(op, max(lo, 0.0), min(hi, wall.length_m), ov, z0))
    del ios
    return Wall(**{**wall.__dict__, "openings": tuple(sorted(ops, key=lambda o: o.s0_m))})
