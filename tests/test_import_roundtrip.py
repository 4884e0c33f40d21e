"""Round trips: a small IFC written with ifcopenshell's API and a DXF written with ezdxf are
read back exactly (tolerance: float noise of the unit scaling, 1e-9 m)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.building.model import Building, Opening, Wall
from twin.errors import InputError

pytest.importorskip("ifcopenshell")
pytest.importorskip("ezdxf")
import ezdxf  # noqa: E402
import ifcopenshell.api  # noqa: E402
from ifc_build import arc_wall, new_file  # noqa: E402

from twin.building.dxf import DxfOptions, parse_layers, read_dxf, write_dxf  # noqa: E402
from twin.building.ifc import read_ifc  # noqa: E402

EXACT = 1e-9
OFFSET = np.array([10.0, 20.0])  # the walls' placement: exercises the placement chain


def _placement(x: float, y: float, yaw_rad: float) -> np.ndarray:
    m = np.eye(4)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:2, 3] = OFFSET + (x, y)
    return m


def _write_ifc(path):
    run = ifcopenshell.api.run
    f, project, body, axis = new_file(run)
    site = run("root.create_entity", f, ifc_class="IfcSite")
    building = run("root.create_entity", f, ifc_class="IfcBuilding")
    ground = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="EG")
    upper = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="OG")
    upper.Elevation = 2800.0
    run("aggregate.assign_object", f, products=[site], relating_object=project)
    run("aggregate.assign_object", f, products=[building], relating_object=site)
    run("aggregate.assign_object", f, products=[ground, upper], relating_object=building)

    def wall(name, x, y, yaw, length, storey, z=0.0):
        w = run("root.create_entity", f, ifc_class="IfcWall", name=name)
        m = _placement(x, y, yaw)
        m[2, 3] = z
        run("geometry.edit_object_placement", f, product=w, matrix=m)
        rep = run("geometry.add_wall_representation", f, context=body, length=length,
                  height=2.5, thickness=0.2)
        run("geometry.assign_representation", f, product=w, representation=rep)
        ax = run("geometry.add_axis_representation", f, context=axis,
                 axis=[(0.0, 0.0), (length, 0.0)])
        run("geometry.assign_representation", f, product=w, representation=ax)
        run("spatial.assign_container", f, products=[w], relating_structure=storey)
        return w

    def opening(w, filling_class, x, y, yaw, z, width, height):
        o = run("root.create_entity", f, ifc_class="IfcOpeningElement")
        m = _placement(x, y, yaw)
        m[2, 3] = z
        run("geometry.edit_object_placement", f, product=o, matrix=m)
        rep = run("geometry.add_wall_representation", f, context=body, length=width,
                  height=height, thickness=0.6)
        run("geometry.assign_representation", f, product=o, representation=rep)
        run("feature.add_feature", f, feature=o, element=w)
        el = run("root.create_entity", f, ifc_class=filling_class)
        run("feature.add_filling", f, opening=o, element=el)
        return o

    a = wall("A", 0.0, 0.0, 0.0, 5.0, ground)
    b = wall("B", 5.0, 0.0, math.pi / 2, 4.0, ground)
    wall("C", 0.0, 0.0, 0.0, 5.0, upper, z=2.8)
    door = opening(a, "IfcDoor", 2.0, -0.2, 0.0, 0.0, 1.0, 2.1)
    # wall B's local x runs along world +y; its body lies at local y in [0, 0.2] (world -x)
    win = opening(b, "IfcWindow", 5.2, 1.0, math.pi / 2, 0.9, 1.5, 1.2)
    run("root.create_entity", f, ifc_class="IfcSlab", name="floor")
    f.write(str(path))
    return a.GlobalId, b.GlobalId, door.GlobalId, win.GlobalId


def test_ifc_written_with_ifcopenshell_reads_back_exactly(tmp_path):
    p = tmp_path / "small.ifc"
    ga, gb, gdoor, gwin = _write_ifc(p)
    b = read_ifc(p)
    assert b.storey == "EG"
    walls = {w.entity: w for w in b.walls}
    assert set(walls) == {ga, gb}
    wa, wb = walls[ga], walls[gb]
    # the body spans local y in [0, 0.2]: the centreline is 0.1 to the left of the axis
    np.testing.assert_allclose([*wa.start, *wa.end], [10.0, 20.1, 15.0, 20.1], atol=EXACT)
    np.testing.assert_allclose([*wb.start, *wb.end], [14.9, 20.0, 14.9, 24.0], atol=EXACT)
    for w in (wa, wb):
        np.testing.assert_allclose([w.thickness_m, w.height_m], [0.2, 2.5], atol=EXACT)
    assert [(o.entity, o.kind) for o in wa.openings] == [(gdoor, "door")]
    np.testing.assert_allclose([wa.openings[0].s0_m, wa.openings[0].s1_m, wa.openings[0].z1_m],
                               [2.0, 3.0, 2.1], atol=EXACT)
    (ow,) = wb.openings
    assert (ow.entity, ow.kind) == (gwin, "window")
    np.testing.assert_allclose([ow.s0_m, ow.s1_m, ow.z0_m, ow.z1_m], [1.0, 2.5, 0.9, 2.1],
                               atol=EXACT)
    reasons = {s.kind: s.reason for s in b.skipped}
    assert "above the first storey" in reasons["IfcWall"] and "IfcSlab" in reasons


SMALL = Building("x", (
    Wall("", "a", (0.0, 0.0), (6.0, 0.0), 0.25, 2.4,
         (Opening("", "door", 1.0, 2.2, 0.0, 2.1), Opening("", "window", 3.0, 4.5, 0.9, 2.1))),
    Wall("", "b", (6.0, 0.0), (6.0, 5.0), 0.25, 2.4),
    Wall("", "c", (0.0, 0.0), (0.0, 0.0), 0.2, 2.4, (), (3.0, 5.0), 3.0, 0.0, 90.0),
), (), (("", 8.0, -2.0, 0.1), ("", -3.0, 4.0, 0.08)))


def _same(a: Building, b: Building) -> None:
    assert len(a.walls) == len(b.walls) and len(a.reflectors) == len(b.reflectors)
    for wa, wb in zip(a.walls, b.walls, strict=True):
        assert wa.is_arc == wb.is_arc
        np.testing.assert_allclose(
            [*wa.start, *wa.end, wa.thickness_m, wa.height_m, wa.radius_m, wa.start_deg,
             wa.end_deg, *(wa.center or (0, 0))],
            [*wb.start, *wb.end, wb.thickness_m, wb.height_m, wb.radius_m, wb.start_deg,
             wb.end_deg, *(wb.center or (0, 0))], atol=EXACT)
        assert [o.kind for o in wa.openings] == [o.kind for o in wb.openings]
        np.testing.assert_allclose([(o.s0_m, o.s1_m, o.z0_m, o.z1_m) for o in wa.openings],
                                   [(o.s0_m, o.s1_m, o.z0_m, o.z1_m) for o in wb.openings],
                                   atol=EXACT)
    np.testing.assert_allclose([r[1:] for r in a.reflectors], [r[1:] for r in b.reflectors],
                               atol=EXACT)


@pytest.mark.parametrize("units", [6, 5, 4, 1])  # m, cm, mm, inch ($INSUNITS)
def test_dxf_written_with_ezdxf_reads_back_exactly(tmp_path, units):
    p = tmp_path / "plan.dxf"
    write_dxf(SMALL, p, units=units)
    back = read_dxf(p)
    _same(SMALL, back)
    assert all(w.entity for w in back.walls)  # DXF handles as entities


def test_dxf_layers_lines_circles_and_points(tmp_path):
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4  # mm
    msp = doc.modelspace()
    msp.add_line((0, 0), (4000, 0), dxfattribs={"layer": "A-WALL", "thickness": 2500})
    msp.add_circle((10000, 0), 2000, dxfattribs={"layer": "A-WALL"})
    msp.add_line((1000, 0), (2000, 0), dxfattribs={"layer": "A-DOOR"})
    msp.add_point((0, 3000), dxfattribs={"layer": "REFL"})
    msp.add_circle((5000, 3000), 50, dxfattribs={"layer": "REFL"})
    msp.add_line((0, 0), (9, 9), dxfattribs={"layer": "NOTES"})  # ignored
    doc.saveas(str(tmp_path / "p.dxf"))
    opts = DxfOptions(layers=parse_layers("walls=A-WALL,doors=A-DOOR,reflectors=REFL"))
    b = read_dxf(tmp_path / "p.dxf", opts.with_thickness(0.3))
    line, circle = b.walls
    np.testing.assert_allclose([*line.end, line.height_m, line.thickness_m], [4, 0, 2.5, 0.3])
    np.testing.assert_allclose([circle.radius_m, circle.end_deg - circle.start_deg,
                                circle.height_m], [2.0, 360.0, opts.height_m])
    assert [(o.kind, o.s0_m, o.s1_m) for o in line.openings] == [("door", 1.0, 2.0)]
    np.testing.assert_allclose([r[1:] for r in b.reflectors], [[0, 3, 0.08], [5, 3, 0.1]])


@pytest.mark.parametrize("make, expected", [
    (lambda m: m.add_spline([(0, 0), (1, 1), (2, 0)], dxfattribs={"layer": "WALLS"}),
     "a LINE, LWPOLYLINE, ARC or CIRCLE on the walls layer"),
    (lambda m: m.add_line((0, 5), (1, 5), dxfattribs={"layer": "DOORS"}),
     "an opening LINE lying on a wall centreline"),
    (lambda m: m.add_line((0, 0), (1, 0), dxfattribs={"layer": "WINDOWS"}),
     "a window LINE with its height as DXF thickness"),
    (lambda m: m.add_text("x", dxfattribs={"layer": "REFLECTORS"}),
     "a CIRCLE or POINT on the reflectors layer"),
])
def test_dxf_errors_name_file_handle_and_expectation(tmp_path, make, expected):
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_line((0, 0), (4, 0), dxfattribs={"layer": "WALLS"})
    e = make(msp)
    p = tmp_path / "bad.dxf"
    doc.saveas(str(p))
    with pytest.raises(InputError) as err:
        read_dxf(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: handle {e.dxf.handle} (") and expected in msg
    assert "\n" not in msg


def test_ifc_wall_without_geometry_is_one_line_error_naming_the_entity(tmp_path):
    run = ifcopenshell.api.run
    f = run("project.create_file", version="IFC4")
    project = run("root.create_entity", f, ifc_class="IfcProject")
    run("unit.assign_unit", f)
    storey = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="EG")
    run("aggregate.assign_object", f, products=[storey], relating_object=project)
    w = run("root.create_entity", f, ifc_class="IfcWall", name="bare")
    run("spatial.assign_container", f, products=[w], relating_structure=storey)
    p = tmp_path / "bare.ifc"
    f.write(str(p))
    with pytest.raises(InputError) as err:
        read_ifc(p)
    assert str(err.value) == (f"{p}: #{w.id()} IfcWall {w.GlobalId}: a wall with an "
                              "ObjectPlacement and a representation")


def test_shared_data_is_found_through_twin_shared(tmp_path, monkeypatch):
    from twin.tools.shared import shared_data, shared_data_dir

    (tmp_path / "shared" / "data" / "ifc").mkdir(parents=True)
    (tmp_path / "shared" / "data" / "ifc" / "a.ifc").write_text("x")
    monkeypatch.setenv("TWIN_SHARED", str(tmp_path / "shared"))
    assert shared_data_dir() == (tmp_path / "shared" / "data").resolve()
    assert shared_data("ifc/a.ifc").read_text() == "x"
    with pytest.raises(InputError, match="shared/data: ifc/b.ifc: an existing file"):
        shared_data("ifc/b.ifc")


def test_ifc_curved_wall_becomes_an_arc(tmp_path):
    """A wall whose Axis is a trimmed IfcCircle (centre (2, 3) m, r 4 m, 10..80 deg) with an
    annular-sector body 0.2 m thick, in millimetres, placed at OFFSET."""
    run = ifcopenshell.api.run
    f, project, body, axis = new_file(run)
    storey = run("root.create_entity", f, ifc_class="IfcBuildingStorey", name="EG")
    run("aggregate.assign_object", f, products=[storey], relating_object=project)
    arc_wall(run, f, body, axis, storey, _placement(0.0, 0.0, 0.0), (2000.0, 3000.0), 4000.0,
             200.0, (10.0, 80.0), 71)
    p = tmp_path / "round.ifc"
    f.write(str(p))
    (wall,) = read_ifc(p).walls
    assert wall.is_arc
    np.testing.assert_allclose([*wall.center, wall.radius_m, wall.start_deg, wall.end_deg,
                                wall.thickness_m, wall.height_m],
                               [*(OFFSET + (2.0, 3.0)), 4.0, 10.0, 80.0, 0.2, 2.5], atol=1e-6)
