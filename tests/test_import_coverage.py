"""Exact coverage (issue 30): the units' solids tile the walls' bodies less their doors, with
no hole and no overlap thicker than the importer's few-mm tolerance (COVER_TOL_M), at L- and
T-joints, on the FZK-Haus and on small IFC files written here (a rotated, offset house in
millimetres; a curved wall with a door), so the rule is not tuned to one file."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ifcopenshell")
shapely = pytest.importorskip("shapely")
import ifcopenshell  # noqa: E402
import ifcopenshell.api  # noqa: E402
import ifcopenshell.geom  # noqa: E402
from ifc_build import arc_wall, new_file  # noqa: E402
from shapely.geometry import LineString, MultiPoint  # noqa: E402
from shapely.ops import unary_union  # noqa: E402

from twin.building.coverage import COVER_TOL_M, site_coverage  # noqa: E402
from twin.building.ifc import read_ifc  # noqa: E402
from twin.building.joints import join_walls  # noqa: E402
from twin.building.pieces import wall_pieces  # noqa: E402
from twin.tools.shared import shared_data_dir  # noqa: E402
from twin.world.units import unit_geometry  # noqa: E402

_DATA = shared_data_dir()
FZK = None if _DATA is None else _DATA / "ifc" / "AC20-FZK-Haus.ifc"


def _pieces(path):
    b = read_ifc(path)
    walls, joints = join_walls(b.walls)
    h = max(w.height_m for w in walls)
    dropped: list = []
    return b, walls, joints, [p for w in walls for p in wall_pieces(w, 0.05, h, dropped)], \
        dropped


def _solid(piece):
    """A unit's plan solid as the twin prints it (flush ends: the path buffered with flat caps;
    arcs sampled every 0.2 deg, 0.2 mm of chord sag on a 4 m radius)."""
    prm = piece.params()
    poly = unit_geometry(prm.pop("type"), prm, arc_step_deg=0.2).polylines[0]
    return LineString(poly).buffer(0.5 * piece.wall.thickness_m, cap_style="flat",
                                   join_style="mitre")


def _bodies_less_doors(path):
    """The storey's wall bodies in plan at floor level (ifcopenshell's geometry, openings not
    cut) less their door openings' plan hulls."""
    f = ifcopenshell.open(str(path))
    st = ifcopenshell.geom.settings()
    st.set("use-world-coords", True)

    def hull(el):
        v = np.asarray(ifcopenshell.geom.create_shape(st, el).geometry.verts).reshape(-1, 3)
        return MultiPoint(v[:, :2]).convex_hull

    b = read_ifc(path)
    walls = [f.by_guid(w.entity) for w in b.walls]
    doors = [rel.RelatedOpeningElement for w in walls for rel in w.HasOpenings
             if any(x.RelatedBuildingElement.is_a("IfcDoor")
                    for x in rel.RelatedOpeningElement.HasFillings)]
    return unary_union([hull(w) for w in walls]).difference(unary_union([hull(d) for d in doors]))


def _thin(geom) -> bool:
    """Nothing of ``geom`` is thicker than COVER_TOL_M (it vanishes under half of it)."""
    return geom.is_empty or geom.buffer(-0.5 * COVER_TOL_M).is_empty


def _assert_tiles(path):
    _, walls, _, pieces, dropped = _pieces(path)
    assert not dropped
    solids = [_solid(p) for p in pieces]
    union = unary_union(solids)
    overlaps = unary_union([a.intersection(b) for i, a in enumerate(solids)
                            for b in solids[i + 1:]])
    body = _bodies_less_doors(path)
    assert _thin(overlaps), overlaps.area
    assert _thin(body.difference(union)), body.difference(union).area  # no hole
    assert _thin(union.difference(body)), union.difference(body).area  # nothing outside
    for c in site_coverage(walls, pieces):
        assert not c.holes and not c.overlaps, c.wall.name
        assert c.covered_m == pytest.approx(c.target_m, abs=COVER_TOL_M), c.wall.name


@pytest.mark.skipif(FZK is None or not FZK.is_file(), reason="shared/data not found")
def test_fzk_units_tile_the_walls_less_the_doors():
    _, walls, joints, pieces, _ = _pieces(FZK)
    _assert_tiles(FZK)
    kinds = sorted(j.kind for j in joints if abs(j.moved_m) > 1e-6)
    # four exterior corners and the interior L (Wand-Int-ERDG-2 / -4): one through, one butting
    assert kinds == ["L-butting"] * 5 + ["L-through"] * 5
    assert sum(p.length_m for p in pieces) == pytest.approx(66.86 - 5.675, abs=0.01)


def _project(run):
    f, project, body, axis = new_file(run)
    storey = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="EG")
    run("aggregate.assign_object", f, products=[storey], relating_object=project)
    return f, body, axis, storey


def _matrix(origin_m, yaw_rad, x, y, yaw, z=0.0):
    """Placement of a local (x, y, yaw) [m] in a house turned by yaw_rad, then offset."""
    c, s = math.cos(yaw_rad + yaw), math.sin(yaw_rad + yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    cg, sg = math.cos(yaw_rad), math.sin(yaw_rad)
    m[:2, 3] = np.asarray(origin_m) + (cg * x - sg * y, sg * x + cg * y)
    m[2, 3] = z
    return m


def _write_rotated(path, yaw_rad):
    """An L of two 250 mm walls (A 6 m, B 4 m; the boxes overlap at the corner, as
    ``add_wall_representation`` draws them) and a 200 mm wall C butting A's middle (T), a
    1 m door in A, a 0.9 m door in C, a window in B; turned by yaw_rad and offset."""
    run = ifcopenshell.api.run
    f, body, axis, storey = _project(run)
    o = (12.0, -3.0)  # metres: the API converts to the file's millimetres

    def wall(name, x, y, yaw, length, t):
        w = run("root.create_entity", f, ifc_class="IfcWall", name=name)
        run("geometry.edit_object_placement", f, product=w, matrix=_matrix(o, yaw_rad, x, y, yaw))
        run("geometry.assign_representation", f, product=w, representation=run(
            "geometry.add_wall_representation", f, context=body, length=length, height=2.7,
            thickness=t))
        run("geometry.assign_representation", f, product=w, representation=run(
            "geometry.add_axis_representation", f, context=axis, axis=[(0.0, 0.0), (length, 0.0)]))
        run("spatial.assign_container", f, products=[w], relating_structure=storey)
        return w

    def opening(w, cls, x, y, yaw, z, width, height):
        op = run("root.create_entity", f, ifc_class="IfcOpeningElement")
        run("geometry.edit_object_placement", f, product=op,
            matrix=_matrix(o, yaw_rad, x, y, yaw, z))
        run("geometry.assign_representation", f, product=op, representation=run(
            "geometry.add_wall_representation", f, context=body, length=width, height=height,
            thickness=0.6))
        run("feature.add_feature", f, feature=op, element=w)
        run("feature.add_filling", f, opening=op,
            element=run("root.create_entity", f, ifc_class=cls))

    a = wall("A", 0.0, 0.0, 0.0, 6.0, 0.25)  # body y in [0, 0.25]
    b = wall("B", 6.0, 0.0, math.pi / 2, 4.0, 0.25)  # body x in [5.75, 6]
    c = wall("C", 3.0, 0.25, math.pi / 2, 3.0, 0.2)  # from A's face; x in [2.8, 3]
    opening(a, "IfcDoor", 1.0, -0.2, 0.0, 0.0, 1.0, 2.1)
    opening(c, "IfcDoor", 3.2, 1.5, math.pi / 2, 0.0, 0.9, 2.1)
    opening(b, "IfcWindow", 6.2, 1.0, math.pi / 2, 0.9, 1.5, 1.2)
    f.write(str(path))


@pytest.mark.parametrize("yaw_deg", [0.0, 33.0])
def test_rotated_house_units_tile_its_walls_less_the_doors(tmp_path, yaw_deg):
    p = tmp_path / "rotated.ifc"
    _write_rotated(p, math.radians(yaw_deg))
    b, walls, joints, pieces, _ = _pieces(p)
    _assert_tiles(p)
    by = {j.wall + " " + j.kind: j.moved_m for j in joints}
    # A (longer) runs through the L to B's far face (its box already does), B stops at A's
    # near face; C butts A at A's face (T) where its box starts
    assert by["A L-through"] == pytest.approx(0.0, abs=1e-6)
    assert by["B L-butting"] == pytest.approx(-0.25, abs=1e-6)
    assert by["C T"] == pytest.approx(0.0, abs=1e-6)
    # walls 6 + 3.75 + 3 m minus the doors 1 + 0.9 m (the window's span has its sill)
    assert sum(q.length_m for q in pieces) == pytest.approx(6.0 + 3.75 + 3.0 - 1.9, abs=1e-6)


def test_curved_wall_door_is_cut_where_its_axis_runs_through_it(tmp_path):
    """An arc wall (centre (2, 3) m, r 4 m, 10..80 deg, 0.2 m) with a 1 m straight door box
    tangent at 45 deg: the door's faces cross the centreline at +-asin(0.5 / 4) about it."""
    run = ifcopenshell.api.run
    f, body, axis, storey = _project(run)
    cx, cy, r = 2000.0, 3000.0, 4000.0
    w = arc_wall(run, f, body, axis, storey, np.eye(4), (cx, cy), r, 200.0, (10.0, 80.0), 351)
    # the door box: local x along the tangent at 45 deg, 1 m wide, 0.6 m deep about the axis
    a45 = math.radians(45.0)
    tx, ty = -math.sin(a45), math.cos(a45)
    corner = (cx + r * math.cos(a45) - 500.0 * tx + 300.0 * math.cos(a45),
              cy + r * math.sin(a45) - 500.0 * ty + 300.0 * math.sin(a45))
    m = np.eye(4)
    m[:2, :2] = [[tx, -ty], [ty, tx]]
    m[:2, 3] = np.asarray(corner) / 1000.0  # the API takes metres; the box spans local y in
    # [0, 0.6]: from 0.3 m outside the centreline to 0.3 m inside
    op = run("root.create_entity", f, ifc_class="IfcOpeningElement")
    run("geometry.edit_object_placement", f, product=op, matrix=m)
    run("geometry.assign_representation", f, product=op, representation=run(
        "geometry.add_wall_representation", f, context=body, length=1.0, height=2.1,
        thickness=0.6))
    run("feature.add_feature", f, feature=op, element=w)
    run("feature.add_filling", f, opening=op, element=run("root.create_entity", f,
                                                          ifc_class="IfcDoor"))
    p = tmp_path / "round.ifc"
    f.write(str(p))
    _, walls, _, pieces, dropped = _pieces(p)
    (wall,) = walls
    (door,) = wall.openings
    assert door.kind == "door" and not dropped
    half = math.asin(0.5 / 4.0) * 4.0  # along the 4 m centreline, each side of 45 deg
    mid = math.radians(45.0 - 10.0) * 4.0
    np.testing.assert_allclose([door.s0_m, door.s1_m], [mid - half, mid + half],
                               atol=COVER_TOL_M)
    spans = sorted((q.s0_m, q.s1_m) for q in pieces)
    assert len(spans) == 2 and spans[0][0] == 0.0 and spans[1][1] == pytest.approx(
        wall.length_m)
    assert spans[1][0] - spans[0][1] == pytest.approx(2 * half, abs=COVER_TOL_M)
