"""FZK-Haus -> world: units with door gaps, stations covering every unit in reach, a print
order that walls nobody in, the world loader's checks; its DXF twin gives the same world;
`twin import` errors are one line with exit code 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from twin.cli.main import main
from twin.tools.shared import shared_data_dir

pytest.importorskip("ifcopenshell")
pytest.importorskip("ezdxf")

from twin.building.coverage import COVER_TOL_M  # noqa: E402
from twin.building.dxf import write_dxf  # noqa: E402
from twin.building.ifc import read_ifc  # noqa: E402
from twin.building.order import OrderItem, check_order  # noqa: E402
from twin.building.plan import plan_site  # noqa: E402
from twin.building.stations import REACH_MARGIN_M  # noqa: E402
from twin.building.worldfile import write_world  # noqa: E402

_DATA = shared_data_dir()
FZK = None if _DATA is None else _DATA / "ifc" / "AC20-FZK-Haus.ifc"
pytestmark = pytest.mark.skipif(FZK is None or not FZK.is_file(), reason="shared/data not found")


@pytest.fixture(scope="module")
def house(tmp_path_factory):
    b = read_ifc(FZK)
    site = plan_site(b)
    out = tmp_path_factory.mktemp("house") / "house.yaml"
    return b, site, write_world(site, out), out


def _wall_units(world, wall):
    return [u for u in world.units if u.source is not None and u.source.entity == wall.entity]


def _fillings_m(f, wall, cls):
    """Each door or window (``cls``) of the wall: its centre and its width along the wall, from
    ifcopenshell's own geometry of the IfcDoor / IfcWindow (not the importer's opening)."""
    import ifcopenshell.geom

    st = ifcopenshell.geom.settings()
    st.set("use-world-coords", True)
    d = np.subtract(wall.end, wall.start) / wall.length_m
    out = []
    for rel in f.by_guid(wall.entity).HasOpenings:
        for fill in rel.RelatedOpeningElement.HasFillings:
            el = fill.RelatedBuildingElement
            if el.is_a(cls):
                v = np.asarray(ifcopenshell.geom.create_shape(st, el).geometry.verts)
                s = (v.reshape(-1, 3)[:, :2] - wall.start) @ d
                out.append((0.5 * (s.min() + s.max()), float(np.ptp(s))))
    return out


def test_units_cover_the_walls_minus_the_doors(house):
    """The issue's check: the units' total length is the BaseQuantities' wall length minus the
    doors' widths, each door is a gap as wide as the door and each window's sill spans the
    window (ifcopenshell's geometry of every IfcDoor and IfcWindow), within the importer's
    few-mm coverage tolerance."""
    import ifcopenshell
    import ifcopenshell.util.element as ue

    b, site, world, _ = house
    assert not site.uncovered
    f = ifcopenshell.open(str(FZK))
    walls_m = sum((ue.get_psets(f.by_guid(w.entity), qtos_only=True).get("BaseQuantities")
                   or {}).get("Length", 0.0) for w in b.walls)
    doors_m = sum(float(fill.RelatedBuildingElement.OverallWidth) for w in b.walls
                  for rel in f.by_guid(w.entity).HasOpenings
                  for fill in rel.RelatedOpeningElement.HasFillings
                  if fill.RelatedBuildingElement.is_a("IfcDoor"))
    total = sum(u.geometry.length_m for u in world.units)
    assert walls_m == pytest.approx(66.86, abs=0.01) and doors_m == pytest.approx(5.675)
    assert total == pytest.approx(walls_m - doors_m, abs=COVER_TOL_M * len(b.walls))
    n_doors = n_windows = 0
    for w in (w for w in site.walls if not w.is_arc):
        units = _wall_units(world, w)
        d = np.subtract(w.end, w.start) / w.length_m
        spans = sorted(tuple(sorted(((u.geometry.polylines[0] - w.start) @ d).tolist()))
                       for u in units)
        for centre, width in _fillings_m(f, w, "IfcDoor"):
            left = max(e for s, e in spans if e <= centre)
            right = min(s for s, e in spans if s >= centre)
            assert right - left == pytest.approx(width, abs=COVER_TOL_M), (w.name, centre)
            n_doors += 1
        for centre, width in _fillings_m(f, w, "IfcWindow"):
            # the sill spans the window exactly, the full-height units stop at its edges
            (sill,) = [(s, e) for s, e in spans if s < centre < e]
            np.testing.assert_allclose(sill, [centre - width / 2, centre + width / 2],
                                       atol=COVER_TOL_M, err_msg=w.name)
            n_windows += 1
    assert (n_doors, n_windows) == (5, 9)


def test_units_rise_to_their_own_walls_height(house):
    b, _, world, _ = house
    heights = {w.entity: w.height_m for w in b.walls}
    assert world.walls.height_m == pytest.approx(2.7)
    for u in world.units:
        h = u.wall_height_m(world.walls)
        assert h <= heights[u.source.entity] + 1e-9, u.id
        if u.source.entity in {w.entity for w in b.walls if w.name.startswith("Wand-Int")}:
            assert h == pytest.approx(2.5) and u.n_layers(world.walls) == 50, u.id


def _ifc_sill_m(f, opening_gid, wall_gid):
    """The window's own sill in metres: its placement's z above its wall's (ifcopenshell)."""
    import ifcopenshell.util.placement as up
    import ifcopenshell.util.unit

    win = f.by_guid(opening_gid).HasFillings[0].RelatedBuildingElement
    z = up.get_local_placement(win.ObjectPlacement)[2, 3]
    z_wall = up.get_local_placement(f.by_guid(wall_gid).ObjectPlacement)[2, 3]
    return float(z - z_wall) * ifcopenshell.util.unit.calculate_unit_scale(f)


def test_every_window_is_a_gap_with_a_sill_piece_below(house):
    import ifcopenshell

    b, _, world, out = house
    f = ifcopenshell.open(str(FZK))
    windows = [(w, o) for w in b.walls for o in w.openings if o.kind == "window"]
    assert len(windows) == 9  # the ground floor's (tests/test_import_ifc.py)
    for w, o in windows:
        units = _wall_units(world, w)
        mid = w.point_at(0.5 * (o.s0_m + o.s1_m))
        half = 0.5 * o.width_m
        near = [u for u in units
                if np.linalg.norm(u.geometry.points(0.01) - mid, axis=1).min() < half - 1e-3]
        # a gap in the full-height pieces: only the sill stands in the opening's span
        assert len(near) == 1 and near[0].height_m is not None, (w.name, o.entity)
        sill = near[0]
        np.testing.assert_allclose(sill.geometry.length_m, o.width_m, atol=1e-3)
        sill_ifc = _ifc_sill_m(f, o.entity, w.entity)
        assert sill.height_m == pytest.approx(sill_ifc, abs=0.01), (w.name, o.entity)
        assert sill.n_layers(world.walls) == round(sill_ifc / world.walls.layer_height_m)
        assert f"lintel over window {o.entity}: place a precast lintel" in out.read_text()


def test_every_unit_is_covered_in_reach_from_its_station(house):
    _, site, world, _ = house
    assert len(world.stations) == len(world.units) == len(site.pieces)
    lo, hi = world.robot.reach_m
    ax, ay = world.robot.arm_base_xy_m
    for s in world.stations:
        c, sn = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        a1 = np.array([s.xy[0] + c * ax - sn * ay, s.xy[1] + sn * ax + c * ay])
        r = np.linalg.norm(world.unit(s.unit).geometry.points(0.02) - a1, axis=1)
        # the planner's own margin, less the 1 mm of the file's rounding
        assert r.min() >= lo + REACH_MARGIN_M - 1e-3 and r.max() <= hi - REACH_MARGIN_M + 1e-3


def test_print_order_walls_nobody_in(house):
    _, site, world, _ = house
    assert not site.order_problems
    items = [OrderItem(s.xy, math.degrees(s.yaw_rad), world.unit(s.unit).geometry.polylines[0],
                       0.5 * world.unit(s.unit).wall_thickness_m(world.walls))
             for s in world.stations]
    b = (-8.0, -8.0, 20.0, 18.0)
    assert check_order(items, range(len(items)), world.home[:2], math.degrees(world.home[2]), b,
                       world.robot.footprint_m, world.robot.clearance_m) == []
    # and the reverse order does wall someone in: the check can fail
    assert check_order(items, range(len(items))[::-1], world.home[:2],
                       math.degrees(world.home[2]), b, world.robot.footprint_m,
                       world.robot.clearance_m) != []


def test_dxf_twin_imports_to_the_same_world(house, tmp_path):
    b, _, _, out = house
    dxf = tmp_path / "fzk.dxf"
    write_dxf(b, dxf, units=4)  # millimetres
    out2 = tmp_path / "house.yaml"
    assert main(["import", "--dxf", str(dxf), "--out", str(out2)]) == 0
    a, c = yaml.safe_load(out.read_text()), yaml.safe_load(out2.read_text())
    for d in (a, c):
        d.pop("description")
        for u in d["units"]:
            u.pop("source")
    assert a["units"] == c["units"] and a["stations"] == c["stations"]
    assert a == c


def test_import_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.ifc"
    bad.write_text("ISO-10303-21;\nnonsense\n")
    out = tmp_path / "w.yaml"
    assert main(["import", "--ifc", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    # (a file without its END-ISO-10303-21; is refused as cut short before it is parsed)
    assert err.startswith(f"twin import: error: {bad}: <file>: a complete IFC file") \
        and "\n" not in err
    assert main(["import", "--ifc", str(FZK), "--storey", "Keller", "--out", str(out)]) == 2
    assert "--storey: one of the storeys" in capsys.readouterr().err
    assert not out.exists()


def test_the_rising_house_hides_reflectors(house):
    """Walls only occlude: no station sees more once walls stand (2 flagged beams make a
    sighting, so noise can add a marginal one: +1 allowed); once the shell is closed the last
    station, outside it, loses the reflectors inside."""
    from dataclasses import replace

    from twin.building.visibility import reflectors_in_view

    _, _, world, _ = house
    w = replace(world, scanner=replace(world.scanner, samples=720))
    rows = reflectors_in_view(w, seed=3)
    for r in rows:
        assert len(r.arrival) <= len(r.empty) + 1 and len(r.printed) <= len(r.arrival) + 1
    last = rows[-1]
    inside = [i for i in last.empty if i.startswith("i")]
    assert inside and not [i for i in last.printed if i.startswith("i")]
    assert sum(len(r.arrival) for r in rows) < sum(len(r.empty) for r in rows)


def test_inside_reflectors_stand_out_of_the_arms_way(house):
    """No reflector in the plan area the arm sweeps at any station (A1 -> its unit), nor
    under a station's footprint: the mission's arm would hit a 1.2 m post there."""
    from twin.building.reflectors import ARM_GAP_M, STATION_GAP_M
    from twin.building.stations import a1_positions, footprint_gaps

    _, site, world, _ = house
    refl = np.array([r.xy for r in world.reflectors])
    for p, st in zip(site.pieces, site.stations, strict=True):
        a1 = a1_positions(np.array([st.xy]), math.radians(st.yaw_deg),
                          world.robot.arm_base_xy_m)[0]
        path = p.points(0.05)
        for t in np.linspace(0.0, 1.0, 41):
            d = np.linalg.norm(refl[:, None, :] - (a1 + t * (path - a1))[None], axis=2)
            assert d.min() >= ARM_GAP_M - 0.05  # fan sampled at 0.2 m x 1/15 when planned
        g = footprint_gaps(np.array([st.xy]), refl, math.radians(st.yaw_deg),
                           *world.robot.footprint_m)
        assert g.min() >= STATION_GAP_M - 1e-3


def test_inside_reflectors_unsurveyed_or_installed_mid_build(house, tmp_path):
    """``InsideReflectors`` (``twin import --inside-unsurveyed / --inside-installed-at``): the
    inside reflectors (ids i*) carry ``surveyed: false`` and ``installed_at``; the ring keeps
    none (it is the survey and the gauge); an unknown station is the option's error, nothing
    written."""
    from twin.building.worldfile import InsideReflectors
    from twin.errors import InputError

    _, site, _, _ = house
    w = write_world(site, tmp_path / "a.yaml", inside=InsideReflectors(installed_at="S2"))
    inside = [r for r in w.reflectors if r.id.startswith("i")]
    assert inside and all(not r.surveyed and r.installed_at == "S2" for r in inside)
    assert all(r.surveyed and r.installed_at is None for r in w.reflectors
               if not r.id.startswith("i"))
    w = write_world(site, tmp_path / "b.yaml", inside=InsideReflectors(surveyed=False))
    assert all(not r.surveyed and r.installed_at is None for r in w.reflectors
               if r.id.startswith("i"))
    with pytest.raises(InputError, match="--inside-installed-at"):
        write_world(site, tmp_path / "c.yaml", inside=InsideReflectors(installed_at="S99"))
    assert not (tmp_path / "c.yaml").exists()
