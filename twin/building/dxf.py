"""DXF plan -> :class:`~twin.building.model.Building` (ezdxf), and the inverse writer.

Conventions of a plan (layer names configurable with ``--layers``):

- ``WALLS``: wall centrelines. LINE (one wall), LWPOLYLINE (one wall per segment; a bulge
  makes the segment an arc; its constant width is the wall thickness), ARC (a curved wall),
  CIRCLE (a round wall). An entity's DXF ``thickness`` (its extrusion) is the wall height.
  Without them: ``DxfOptions.thickness_m`` / ``height_m``.
- ``DOORS``: a LINE along a wall centreline spanning the door (cut down to the floor).
- ``WINDOWS``: a LINE along a wall spanning the window; its z is the sill, its DXF thickness
  the window's height.
- ``REFLECTORS``: a CIRCLE (diameter = 2 r) or a POINT (``reflector_diameter_m``) each.

Coordinates are scaled to metres by the drawing's ``$INSUNITS`` (0 = unitless is read as
metres: assumption, ezdxf's and most CAD tools' default for a new metric drawing is 6 = m).
Other entities on these layers, and opening lines off every wall, are errors naming the
entity handle; entities on other layers are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from twin.building.model import Building, Opening, Wall
from twin.building.source_checks import check_extent, check_import_file
from twin.errors import InputError

ROLES = ("walls", "doors", "windows", "reflectors")
DEFAULT_LAYERS = {"walls": "WALLS", "doors": "DOORS", "windows": "WINDOWS",
                  "reflectors": "REFLECTORS"}
INSUNITS_M = {0: 1.0, 1: 0.0254, 2: 0.3048, 4: 0.001, 5: 0.01, 6: 1.0, 14: 0.1}
ON_WALL_TOL_M = 0.01  # an opening line within 1 cm of a centreline lies on it (drawing slack)


@dataclass(frozen=True)
class DxfOptions:
    layers: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_LAYERS))
    thickness_m: float = 0.2  # assumption: a common printed-wall thickness when none is drawn
    height_m: float = 2.7  # assumption: one storey's wall height when none is drawn
    door_height_m: float = 2.0  # assumption: a door line without DXF thickness
    reflector_diameter_m: float = 0.08  # as worlds/paper_workshop.yaml's reflector_defaults
    units_m: float | None = None  # metres per drawing unit (None: from $INSUNITS)

    def with_thickness(self, t: float) -> DxfOptions:
        if not 0.01 <= t <= 1.0:
            raise InputError("--thickness", str(t), "a wall thickness in [0.01, 1.0] m")
        return replace(self, thickness_m=t)

    def with_height(self, h: float) -> DxfOptions:
        if not 0.1 <= h <= 5.0:
            raise InputError("--height", str(h), "a wall height in [0.1, 5.0] m")
        return replace(self, height_m=h)


#: ``--units`` names: metres per drawing unit.
UNIT_NAMES = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


def parse_layers(text: str | None) -> dict[str, str]:
    out = dict(DEFAULT_LAYERS)
    for tok in (t.strip() for t in (text or "").split(",") if t.strip()):
        role, _, name = tok.partition("=")
        if role not in ROLES or not name:
            raise InputError("--layers", tok, f"ROLE=LAYER with ROLE one of {', '.join(ROLES)}")
        out[role] = name
    return out


def _ezdxf() -> Any:
    try:
        import ezdxf
    except ModuleNotFoundError:
        raise InputError("--dxf", "ezdxf", "the import extra installed "
                         "(pip install -e '.[import]')") from None
    return ezdxf


#: What ezdxf raises, besides its DXFError, on a malformed file or entity (found by fuzzing:
#: tests/test_fuzz_files.py): each becomes the one-line error naming the file.
_MALFORMED = (ValueError, TypeError, KeyError, IndexError, AttributeError, ArithmeticError,
              StopIteration, UnicodeError, EOFError, RecursionError)


def read_dxf(path: str | Path, options: DxfOptions = DxfOptions()) -> Building:  # noqa: B008
    ezdxf = _ezdxf()
    src = str(path)
    check_import_file(path, "--dxf")
    try:
        doc = ezdxf.readfile(src)
    except OSError:
        raise InputError(src, "<file>", "a readable DXF file") from None
    except (ezdxf.DXFError, *_MALFORMED) as exc:
        raise InputError(src, "<file>", f"a DXF file ({_first_line(exc)})") from None
    try:
        return _building(src, doc, options)
    except InputError:
        raise
    except (ezdxf.DXFError, *_MALFORMED) as exc:
        raise InputError(src, "<file>", f"a well-formed DXF plan ({_first_line(exc)})"
                         ) from None


def _first_line(exc: BaseException) -> str:
    lines = str(exc).splitlines()
    return f"{type(exc).__name__}: {lines[0][:120]}" if lines else type(exc).__name__


def _building(src: str, doc: Any, options: DxfOptions) -> Building:
    try:
        units = int(doc.header.get("$INSUNITS", 0))
    except (TypeError, ValueError):
        units = -1
    if units not in INSUNITS_M:
        raise InputError(src, "$INSUNITS", f"one of {sorted(INSUNITS_M)} (in, ft, mm, cm, m, "
                         f"dm), got {doc.header.get('$INSUNITS')!r:.40}")
    k = options.units_m if options.units_m is not None else INSUNITS_M[units]
    msp = doc.modelspace()
    by_layer: dict[str, list[Any]] = {r: [] for r in ROLES}
    names = {v.upper(): r for r, v in options.layers.items()}
    for e in msp:
        role = names.get(str(e.dxf.get("layer", "0")).upper())
        if role is not None:
            by_layer[role].append(e)
    if not by_layer["walls"]:
        raise InputError(src, f"layer {options.layers['walls']}", "wall entities (LINE, "
                         "LWPOLYLINE, ARC, CIRCLE) on the walls layer")
    walls: list[Wall] = []
    for e in by_layer["walls"]:
        walls.extend(_walls(src, e, k, options))
    for role in ("doors", "windows"):
        for e in by_layer[role]:
            walls = _add_opening(src, e, role, walls, k, options)
    refl = []
    for e in by_layer["reflectors"]:
        t = e.dxftype()
        if t == "CIRCLE":
            c, d = e.dxf.center, 2.0 * e.dxf.radius * k
        elif t == "POINT":
            c, d = e.dxf.location, options.reflector_diameter_m
        else:
            raise InputError(src, _key(e), "a CIRCLE or POINT on the reflectors layer")
        refl.append((str(e.dxf.handle), float(c[0]) * k, float(c[1]) * k, float(d)))
    hint = ("" if options.units_m is not None or units != 0 else
            ": the drawing has no $INSUNITS and is read in metres; a drawing in millimetres "
            "needs $INSUNITS = 4 or --units mm")
    check_extent(src, walls, refl, hint)
    return Building(src, tuple(walls), (), tuple(refl))


def _key(e: Any) -> str:
    return f"handle {e.dxf.handle} ({e.dxftype()} on layer {e.dxf.layer})"


def _height(e: Any, k: float, options: DxfOptions) -> float:
    h = float(e.dxf.get("thickness", 0.0)) * k
    return h if h > 0 else options.height_m


def _walls(src: str, e: Any, k: float, options: DxfOptions) -> list[Wall]:
    t, hd = e.dxftype(), str(e.dxf.handle)
    if t not in ("LINE", "LWPOLYLINE", "ARC", "CIRCLE"):
        raise InputError(src, _key(e), "a LINE, LWPOLYLINE, ARC or CIRCLE on the walls layer")
    h = _height(e, k, options)
    thick = options.thickness_m
    if t == "LINE":
        a, b = e.dxf.start, e.dxf.end
        return [_line_wall(src, e, hd, (a[0] * k, a[1] * k), (b[0] * k, b[1] * k), thick, h)]
    if t == "LWPOLYLINE":
        w = float(e.dxf.get("const_width", 0.0)) * k
        thick = w if w > 0 else thick
        pts = [(x * k, y * k, bulge) for x, y, _, _, bulge in e.get_points("xyseb")]
        if e.closed:
            pts.append(pts[0])
        out = []
        for i, ((x0, y0, bulge), (x1, y1, _)) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
            if abs(bulge) > 1e-12:
                out.append(_bulge_wall(hd, i, (x0, y0), (x1, y1), bulge, thick, h))
            else:
                out.append(_line_wall(src, e, hd, (x0, y0), (x1, y1), thick, h, i))
        return out
    if t in ("ARC", "CIRCLE"):
        c, r = e.dxf.center, float(e.dxf.radius) * k
        a0, a1 = (float(e.dxf.start_angle), float(e.dxf.end_angle)) if t == "ARC" else (0.0, 360.0)
        if a1 <= a0:
            a1 += 360.0
        if r <= 0:
            raise InputError(src, _key(e), "a positive radius")
        return [Wall(hd, f"{t} {hd}", (0.0, 0.0), (0.0, 0.0), thick, h, (),
                     (float(c[0]) * k, float(c[1]) * k), r, a0, a1)]
    raise InputError(src, _key(e), "a LINE, LWPOLYLINE, ARC or CIRCLE on the walls layer")


def _line_wall(src: str, e: Any, handle: str, a: tuple[float, float], b: tuple[float, float],
               thick: float, h: float, seg: int | None = None) -> Wall:
    if math.dist(a, b) < 0.05:
        raise InputError(src, _key(e), "a wall at least 0.05 m long")
    name = f"{e.dxftype()} {handle}" + (f" [{seg + 1}]" if seg is not None else "")
    return Wall(handle, name, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])), thick, h)


def _bulge_wall(handle: str, seg: int, a: tuple[float, float], b: tuple[float, float],
                bulge: float, thick: float, h: float) -> Wall:
    """An LWPOLYLINE arc segment: bulge = tan(included angle / 4), positive counter-clockwise."""
    theta = 4.0 * math.atan(bulge)
    chord = math.dist(a, b)
    r = chord / (2.0 * math.sin(abs(theta) / 2.0))
    mid = np.add(a, b) / 2.0
    d = (np.subtract(b, a)) / chord
    nrm = np.array([-d[1], d[0]])
    off = r * math.cos(abs(theta) / 2.0) * (1.0 if bulge > 0 else -1.0)
    # centre on the left of a->b for a counter-clockwise (bulge > 0) arc shorter than half
    c = mid + nrm * (off if abs(theta) <= math.pi else -off)
    a0 = math.degrees(math.atan2(a[1] - c[1], a[0] - c[0]))
    a1 = a0 + math.degrees(theta)
    return Wall(handle, f"LWPOLYLINE {handle} [{seg + 1}]", (0.0, 0.0), (0.0, 0.0), thick, h, (),
                (float(c[0]), float(c[1])), r, a0, a1)


def _project(w: Wall, p: tuple[float, float]) -> tuple[float, float]:
    """(path length along the wall, distance off its centreline) of a plan point."""
    if w.center is not None:
        ang = math.degrees(math.atan2(p[1] - w.center[1], p[0] - w.center[0]))
        sign = 1.0 if w.end_deg >= w.start_deg else -1.0
        da = ((ang - w.start_deg) * sign) % 360.0
        return math.radians(da) * w.radius_m, abs(math.dist(p, w.center) - w.radius_m)
    a, b = np.asarray(w.start), np.asarray(w.end)
    d = (b - a) / w.length_m
    rel = np.asarray(p) - a
    return float(rel @ d), abs(float(rel[0] * d[1] - rel[1] * d[0]))


def _add_opening(src: str, e: Any, role: str, walls: list[Wall], k: float,
                 options: DxfOptions) -> list[Wall]:
    if e.dxftype() != "LINE":
        raise InputError(src, _key(e), f"a LINE spanning the opening on the {role} layer")
    p0 = (float(e.dxf.start[0]) * k, float(e.dxf.start[1]) * k)
    p1 = (float(e.dxf.end[0]) * k, float(e.dxf.end[1]) * k)
    for i, w in enumerate(walls):
        (s0, d0), (s1, d1) = _project(w, p0), _project(w, p1)
        if max(d0, d1) > ON_WALL_TOL_M or not (-ON_WALL_TOL_M <= min(s0, s1)
                                              and max(s0, s1) <= w.length_m + ON_WALL_TOL_M):
            continue
        lo, hi = max(0.0, min(s0, s1)), min(w.length_m, max(s0, s1))
        h = float(e.dxf.get("thickness", 0.0)) * k
        if role == "doors":
            op = Opening(str(e.dxf.handle), "door", lo, hi, 0.0, h or options.door_height_m)
        else:
            z0 = float(e.dxf.start[2]) * k
            if h <= 0:
                raise InputError(src, _key(e), "a window LINE with its height as DXF thickness")
            op = Opening(str(e.dxf.handle), "window", lo, hi, z0, z0 + h)
        ops = tuple(sorted((*w.openings, op), key=lambda o: o.s0_m))
        return [*walls[:i], replace(w, openings=ops), *walls[i + 1:]]
    raise InputError(src, _key(e), "an opening LINE lying on a wall centreline (within "
                     f"{ON_WALL_TOL_M} m, between its ends)")


def write_dxf(building: Building, path: str | Path, units: int = 6,
              layers: dict[str, str] | None = None) -> None:
    """A plan of the building in the conventions above, in drawing units ``units``
    ($INSUNITS): walls as 2-point LWPOLYLINEs (width = thickness) or ARCs, openings as LINEs,
    reflectors as CIRCLEs."""
    ezdxf = _ezdxf()
    lay = {**DEFAULT_LAYERS, **(layers or {})}
    s = 1.0 / INSUNITS_M[units]
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = units
    for name in lay.values():
        doc.layers.add(name)
    msp = doc.modelspace()
    for w in building.walls:
        if w.center is not None:
            c = (w.center[0] * s, w.center[1] * s)
            a0, a1 = sorted((w.start_deg, w.end_deg))
            msp.add_arc(c, w.radius_m * s, a0, a1, dxfattribs={
                "layer": lay["walls"], "thickness": w.height_m * s})
        else:
            msp.add_lwpolyline([(w.start[0] * s, w.start[1] * s), (w.end[0] * s, w.end[1] * s)],
                               dxfattribs={"layer": lay["walls"], "const_width": w.thickness_m * s,
                                           "thickness": w.height_m * s})
        for o in w.openings:
            p0, p1 = w.point_at(o.s0_m) * s, w.point_at(o.s1_m) * s
            z = 0.0 if o.kind == "door" else o.z0_m * s
            msp.add_line((p0[0], p0[1], z), (p1[0], p1[1], z), dxfattribs={
                "layer": lay["doors" if o.kind == "door" else "windows"],
                "thickness": (o.z1_m - o.z0_m) * s})
    for _, x, y, d in building.reflectors:
        msp.add_circle((x * s, y * s), 0.5 * d * s, dxfattribs={"layer": lay["reflectors"]})
    doc.saveas(str(path))
